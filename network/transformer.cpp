#include "network/transformer.h"

#include <cmath>
#include <numbers>

#include "core/error.h"
#include "network/companion.h"

namespace mg::net {

namespace {
bool isDelta1(VectorGroup g) { return g == VectorGroup::kDyn11 || g == VectorGroup::kDd0; }
bool isDelta2(VectorGroup g) { return g == VectorGroup::kDd0; }
}  // namespace

TransformerLeg transformerLeg(const std::string& name, const TransformerParams& p) {
  const std::string who = "transformer '" + name + "': ";
  ProblemList problems;
  if (!(p.s_rated_VA > 0)) problems.add(who + "s_rated_VA must be > 0");
  if (!(p.v1_ll_rms_V > 0)) problems.add(who + "v1_ll_rms_V must be > 0");
  if (!(p.v2_ll_rms_V > 0)) problems.add(who + "v2_ll_rms_V must be > 0");
  if (!(p.uk_pct > 0)) problems.add(who + "uk_pct must be > 0");
  if (!(p.pcu_W >= 0)) problems.add(who + "pcu_W must be >= 0");
  if (!(p.i0_pct >= 0)) problems.add(who + "i0_pct must be >= 0");
  if (!(p.p0_W >= 0)) problems.add(who + "p0_W must be >= 0");
  if (!(p.tap_pu > 0)) problems.add(who + "tap_pu must be > 0");
  if (!(p.f_Hz > 0)) problems.add(who + "f_Hz must be > 0");
  problems.throwIfAny();
  // Per unit on S (three phases), hence on S/3 per leg.
  const double z = p.uk_pct / 100.0, r = p.pcu_W / p.s_rated_VA;
  const double y0 = p.i0_pct / 100.0, g0 = p.p0_W / p.s_rated_VA;
  if (r > z)
    problems.add(who + "pcu_W must be <= uk_pct/100 s_rated_VA (the copper losses at rated " +
                 "current cannot exceed the short-circuit apparent power)");
  if (g0 > y0)
    problems.add(who + "p0_W must be <= i0_pct/100 s_rated_VA (the no-load losses cannot " +
                 "exceed the no-load apparent power)");
  problems.throwIfAny();
  const double w = 2.0 * std::numbers::pi * p.f_Hz;
  const double u_w1 = isDelta1(p.group) ? p.v1_ll_rms_V : p.v1_ll_rms_V / std::sqrt(3.0);
  const double u_w2 = isDelta2(p.group) ? p.v2_ll_rms_V : p.v2_ll_rms_V / std::sqrt(3.0);
  const double s_leg = p.s_rated_VA / 3.0;
  const double z_base2 = u_w2 * u_w2 / s_leg, y_base1 = s_leg / (u_w1 * u_w1);
  const double x = std::sqrt(z * z - r * r), b0 = std::sqrt(y0 * y0 - g0 * g0);
  TransformerLeg leg;
  leg.n = p.tap_pu * u_w1 / u_w2;
  leg.r_s_ohm = r * z_base2;
  leg.l_s_H = x * z_base2 / w;
  leg.r_m_ohm = g0 > 0 ? 1.0 / (g0 * y_base1) : 0.0;
  leg.l_m_H = b0 > 0 ? 1.0 / (b0 * y_base1 * w) : 0.0;
  return leg;
}

Transformer::Transformer(std::string name, const Ports& p1, const Ports& q1, const Ports& p2,
                         const Ports& q2, const TransformerLeg& leg, double dt_s)
    : Element(std::move(name)), p1_(p1), q1_(q1), p2_(p2), q2_(q2), leg_(leg) {
  // The builder checked the nameplate: R_s + 2 L_s/dt > 0 (uk > 0), L_m >= 0, R_m >= 0.
  MG_ASSERT(leg.n > 0 && leg.r_s_ohm + leg.l_s_H > 0);
  const companion::RlConstants s = companion::rlConstants(leg.r_s_ohm, leg.l_s_H, dt_s);
  y_s_ = s.y;
  // An algebraic series branch (x = 0: pcu at its bound) has no history of its own.
  series_algebraic_ = !(leg.l_s_H > 0);
  k_s_trap_ = series_algebraic_ ? 0.0 : s.k_trap;
  k_s_be_ = series_algebraic_ ? 0.0 : s.k_be;
  if (leg.l_m_H > 0) {
    const companion::RlConstants m = companion::rlConstants(0.0, leg.l_m_H, dt_s);
    y_m_ = m.y;  // dt/(2 L_m)
    k_m_trap_ = m.k_trap;
    k_m_be_ = m.k_be;
  }
  g_m_ = leg.r_m_ohm > 0 ? 1.0 / leg.r_m_ohm : 0.0;
  const double n = leg.n;
  y_port_ << y_s_ / (n * n) + g_m_ + y_m_, -y_s_ / n, -y_s_ / n, y_s_;
}

void Transformer::stampMatrix(MatrixStamper& g) const {
  for (int k = 0; k < 3; ++k) {
    const NodeId f[2] = {p1_[k], p2_[k]}, t[2] = {q1_[k], q2_[k]};
    g.admittance<2>(f, t, y_port_);
  }
}

void Transformer::stampRhs(const StepContext& step, double* rhs) {
  for (int k = 0; k < 3; ++k) {
    // The trapezoidal history was set by the last update (or setSteadyState); a backward-Euler
    // half step recomputes it from the state.
    if (step.method == Integration::kBackwardEuler) {
      j_s_[k] = companion::rlBeHistory(k_s_be_, i_s_[k]);
      j_m_[k] = companion::rlBeHistory(k_m_be_, i_m_[k]);
    }
    // The history currents drawn into p1 and p2 (I1 = ... + J_s/n + J_m, I2 = ... - J_s).
    const double h1 = j_s_[k] / leg_.n + j_m_[k], h2 = -j_s_[k];
    inject(rhs, p1_[k], -h1);
    inject(rhs, q1_[k], h1);
    inject(rhs, p2_[k], -h2);
    inject(rhs, q2_[k], h2);
  }
}

void Transformer::update(const StepContext&, const double* v) {
  for (int k = 0; k < 3; ++k) {
    const double u1 = companion::across(v, p1_[k], q1_[k]);
    const double u2 = companion::across(v, p2_[k], q2_[k]);
    const double yu = y_s_ * (u1 / leg_.n - u2);
    const double i_s = companion::current(yu, j_s_[k]);
    const double ym = y_m_ * u1;
    const double i_m = companion::current(ym, j_m_[k]);
    j_s_[k] = companion::rlTrapHistory(yu, k_s_trap_ * i_s);
    j_m_[k] = companion::rlTrapHistory(ym, k_m_trap_ * i_m);
    if (series_algebraic_) j_s_[k] = 0.0;
    i_s_[k] = i_s;
    i_m_[k] = i_m;
    u1_[k] = u1;
    u2_[k] = u2;
    i1_[k] = i_s / leg_.n + g_m_ * u1 + i_m;
    i2_[k] = -i_s;
  }
  lineCurrents();
}

// Each node's current is the sum over the legs that start (p) or end (q) at it, whatever the
// vector group: a star leg ends at ground or at its star point, never at a bus node.
void Transformer::lineCurrents() {
  for (int k = 0; k < 3; ++k) {
    double drawn1 = 0.0, drawn2 = 0.0;
    for (int j = 0; j < 3; ++j) {
      if (p1_[j] == p1_[k]) drawn1 += i1_[j];
      if (q1_[j] == p1_[k]) drawn1 -= i1_[j];
      if (p2_[j] == p2_[k]) drawn2 += i2_[j];
      if (q2_[j] == p2_[k]) drawn2 -= i2_[j];
    }
    line1_[k] = drawn1;
    line2_[k] = -drawn2;
  }
}

double Transformer::storedEnergy() const {
  double e = 0.0;
  for (int k = 0; k < 3; ++k)
    e += 0.5 * leg_.l_s_H * i_s_[k] * i_s_[k] + 0.5 * leg_.l_m_H * i_m_[k] * i_m_[k];
  return e;
}

Transformer::LegAdmittances Transformer::legAdmittances(double omega_eff) const {
  return {1.0 / Complex(leg_.r_s_ohm, omega_eff * leg_.l_s_H),
          leg_.l_m_H > 0 ? 1.0 / Complex(0.0, omega_eff * leg_.l_m_H) : Complex(0.0)};
}

Eigen::Matrix2cd Transformer::portAdmittance(double omega_eff) const {
  const auto [ys, ym] = legAdmittances(omega_eff);
  const double n = leg_.n;
  Eigen::Matrix2cd y;
  y << ys / (n * n) + g_m_ + ym, -ys / n, -ys / n, ys;
  return y;
}

void Transformer::stampPhasor(PhasorStamper& y, const PhasorSolution& at) const {
  const Eigen::Matrix2cd ya = portAdmittance(at.omega_eff_rad_s);
  for (int k = 0; k < 3; ++k) {
    const NodeId f[2] = {p1_[k], p2_[k]}, t[2] = {q1_[k], q2_[k]};
    y.admittance<2>(f, t, ya);
  }
}

void Transformer::setSteadyState(const PhasorSolution& s) {
  const auto [ys, ym] = legAdmittances(s.omega_eff_rad_s);
  for (int k = 0; k < 3; ++k) {
    const Complex u1 = s.at(p1_[k]) - s.at(q1_[k]), u2 = s.at(p2_[k]) - s.at(q2_[k]);
    const Complex is = ys * (u1 / leg_.n - u2), im = ym * u1;
    u1_[k] = s.instant(u1);
    u2_[k] = s.instant(u2);
    i_s_[k] = s.instant(is);
    i_m_[k] = s.instant(im);
    i1_[k] = i_s_[k] / leg_.n + g_m_ * u1_[k] + i_m_[k];
    i2_[k] = -i_s_[k];
    // The history of the next (trapezoidal) interval, as an update at t0 would leave it.
    j_s_[k] = series_algebraic_
                  ? 0.0
                  : companion::rlTrapHistoryOf(y_s_, k_s_trap_, u1_[k] / leg_.n - u2_[k], i_s_[k]);
    j_m_[k] = companion::rlTrapHistoryOf(y_m_, k_m_trap_, u1_[k], i_m_[k]);
  }
  lineCurrents();
}

void Transformer::saveState(StateWriter& w) const {
  for (int k = 0; k < 3; ++k)
    for (const double x : {i_s_[k], i_m_[k], j_s_[k], j_m_[k], u1_[k], u2_[k], i1_[k], i2_[k]})
      w.f64(x);
}

void Transformer::restoreState(StateReader& r) {
  for (int k = 0; k < 3; ++k)
    for (double* x : {&i_s_[k], &i_m_[k], &j_s_[k], &j_m_[k], &u1_[k], &u2_[k], &i1_[k], &i2_[k]})
      *x = r.f64();
  lineCurrents();
}

}  // namespace mg::net
