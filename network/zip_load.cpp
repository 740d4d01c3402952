#include "network/zip_load.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "core/error.h"

namespace mg::net {

ZipLoad::ZipLoad(std::string name, const PassiveBank* bank, const ZipParams& zip, double f0_Hz,
                 double dt_s)
    : Element(std::move(name)), bank_(bank), zip_(zip), dt_s_(dt_s) {
  steps_ = 1.0 / (f0_Hz * dt_s);
  c2_ = 2.0 * std::cos(2.0 * std::numbers::pi * f0_Hz * dt_s);
  // A period a whole number of steps to rounding is one.
  if (std::abs(steps_ - std::round(steps_)) <= 1e-9 * steps_) steps_ = std::round(steps_);
  const int m = static_cast<int>(std::floor(steps_));
  frac_ = steps_ - m;
  ring_ = m + 1;
}

void ZipLoad::addLeg(const LegSpec& leg) {
  legs_.push_back(Leg{leg});
  u2_.assign(legs_.size() * static_cast<size_t>(ring_), 0.0);
}

double ZipLoad::factor(double v_rms_V, double v0_rms_V) const {
  const double r = v0_rms_V / std::max(v_rms_V, zip_.v_min_pu * v0_rms_V);
  return zip_.z + zip_.i * r + zip_.p * r * r;
}

double ZipLoad::meanSquare(int j) const {
  const double* ring = u2_.data() + static_cast<size_t>(j) * ring_;
  const int oldest = (head_ + 1) % ring_;
  return (legs_[j].sum + frac_ * ring[oldest]) / steps_;
}

double ZipLoad::legRms(int j) const { return std::sqrt(std::max(meanSquare(j), 0.0)); }

// Called for every leg with the same head_ advance (beginStep advances it once).
void ZipLoad::push(int j, double u2) {
  double* ring = u2_.data() + static_cast<size_t>(j) * ring_;
  Leg& leg = legs_[j];
  // head_ already points at the slot of the new sample (it held the sample M + 1 back); the
  // sample that leaves the newest M is the one after it, now the oldest.
  const int leaving = (head_ + 1) % ring_;
  ring[head_] = u2;
  if (head_ == 0) {
    // Re-summed once per ring, so the running sum's rounding never accumulates.
    leg.sum = 0.0;
    for (int n = 0; n < ring_; ++n)
      if (n != leaving) leg.sum += ring[n];
  } else {
    leg.sum += u2 - ring[leaving];
  }
}

void ZipLoad::beginStep(const StepContext&, const double* v) {
  const double k_max = factor(0.0, 1.0);  // k(v_min): the legs' impedances in the matrix
  head_ = (head_ + 1) % ring_;
  if (filled_ < ring_) ++filled_;
  if (filled_ == ring_) primed_ = true;
  for (int j = 0; j < legs(); ++j) {
    Leg& leg = legs_[j];
    const double u = nodeValue(v, leg.spec.f) - nodeValue(v, leg.spec.t);
    push(j, u * u);
    double i_nom = 0.0;
    for (int n = 0; n < leg.spec.item_count; ++n) i_nom += bank_->current(leg.spec.items[n]);
    leg.k = primed_ ? factor(legRms(j), leg.spec.v0_rms_V) : 1.0;
    leg.i_comp = (leg.k / k_max - 1.0) * (c2_ * i_nom - leg.i_prev);
    leg.i_prev = i_nom;
  }
}

void ZipLoad::stampRhs(const StepContext&, double* rhs) {
  for (const Leg& leg : legs_) {
    inject(rhs, leg.spec.f, -leg.i_comp);
    inject(rhs, leg.spec.t, leg.i_comp);
  }
}

Complex ZipLoad::nominalAdmittance(int j, double w) const {
  const LegSpec& s = legs_[j].spec;
  const Complex jw(0.0, w);
  if (s.series) {
    Complex z = s.r_ohm;
    if (s.l_H > 0) z += jw * s.l_H;
    if (s.c_F > 0) z += 1.0 / (jw * s.c_F);
    return 1.0 / z;
  }
  Complex y = 0.0;
  if (s.r_ohm > 0) y += 1.0 / s.r_ohm;
  if (s.l_H > 0) y += 1.0 / (jw * s.l_H);
  if (s.c_F > 0) y += jw * s.c_F;
  return y;
}

void ZipLoad::stampPhasor(PhasorStamper& y, const PhasorSolution& at) const {
  const double k_max = factor(0.0, 1.0);
  for (int j = 0; j < legs(); ++j)
    y.admittance(legs_[j].spec.f, legs_[j].spec.t,
                 (legs_[j].k / k_max - 1.0) * nominalAdmittance(j, at.omega_eff_rad_s));
}

double ZipLoad::setFactorsFrom(const PhasorSolution& s) {
  double change = 0.0;
  for (Leg& leg : legs_) {
    const double v = std::abs(s.at(leg.spec.f) - s.at(leg.spec.t));
    const double k = factor(v, leg.spec.v0_rms_V);
    change = std::max(change, std::abs(k - leg.k));
    leg.k = k;
  }
  return change;
}

// As the step loop leaves it before the step from t0 (whose beginStep pushes u(t0) and reads the
// bank's i_nom(t0)): the window holds u^2 at t0 - dt, ..., t0 - (M + 1) dt, the history the nominal
// current at t0 - dt; k is the one the phasors were solved with.
void ZipLoad::setSteadyState(const PhasorSolution& s) {
  head_ = 0;
  filled_ = ring_;
  primed_ = true;
  for (int j = 0; j < legs(); ++j) {
    Leg& leg = legs_[j];
    const Complex u = s.at(leg.spec.f) - s.at(leg.spec.t);
    const Complex i = nominalAdmittance(j, s.omega_eff_rad_s) * u;
    auto at = [&](Complex x, double t) {
      return std::sqrt(2.0) * std::imag(x * std::polar(1.0, s.omega_rad_s * t));
    };
    double* ring = u2_.data() + static_cast<size_t>(j) * ring_;
    // Newest at head_ = 0, then backwards in time at ring_ - 1, ring_ - 2, ...
    leg.sum = 0.0;
    for (int n = 0; n < ring_; ++n) {
      const double un = at(u, s.t0_s - (n + 1) * dt_s_);
      ring[(ring_ - n) % ring_] = un * un;
      if (n < ring_ - 1) leg.sum += un * un;
    }
    leg.i_prev = at(i, s.t0_s - dt_s_);
    leg.i_comp = (leg.k / factor(0.0, 1.0) - 1.0) * at(i, s.t0_s);  // over the step to t0
  }
}

void ZipLoad::saveState(StateWriter& w) const {
  w.i64(head_);
  w.i64(filled_);
  w.boolean(primed_);
  for (const Leg& leg : legs_)
    for (const double x : {leg.k, leg.i_prev, leg.i_comp, leg.sum}) w.f64(x);
  for (const double x : u2_) w.f64(x);
}

void ZipLoad::restoreState(StateReader& r) {
  head_ = static_cast<int>(r.i64());
  filled_ = static_cast<int>(r.i64());
  primed_ = r.boolean();
  if (head_ < 0 || head_ >= ring_ || filled_ < 0 || filled_ > ring_)
    throw StateFormatError("ZIP load '" + name() + "': window index out of range");
  for (Leg& leg : legs_)
    for (double* x : {&leg.k, &leg.i_prev, &leg.i_comp, &leg.sum}) *x = r.f64();
  for (double& x : u2_) x = r.f64();
}

}  // namespace mg::net
