#include "network/element.h"

#include <cstdint>
#include <string>
#include <typeinfo>

#include <Eigen/LU>

#include "core/error.h"

namespace mg::net {

template <int N>
RlBranch<N>::RlBranch(std::string name, std::array<NodeId, N> from, std::array<NodeId, N> to,
                      const Mat& r_ohm, const Mat& l_H, double dt_s)
    : Element(std::move(name)),
      from_(from),
      to_(to),
      r_(r_ohm),
      l_(l_H),
      algebraic_(l_H.isZero(0.0)) {
  const Mat z = r_ + (2.0 / dt_s) * l_;
  // Builders check R > 0 or L > 0; z is then symmetric positive definite.
  MG_ASSERT(z.determinant() > 0.0);
  y_ = z.inverse();
  k_trap_ = y_ * ((2.0 / dt_s) * l_ - r_);
  k_be_ = y_ * ((2.0 / dt_s) * l_);
}

template <int N>
void RlBranch<N>::stampMatrix(MatrixStamper& g) const {
  plain_ = typeid(*this) == typeid(RlBranch<N>);
  g.admittance<N>(from_.data(), to_.data(), y_);
}

template <int N>
void RlBranch<N>::stampRhs(const StepContext& step, double* rhs) {
  if (plain_) {
    // The same arithmetic as below with E0 = E1 = 0 (the adds of zero kept: they are not
    // no-ops for -0), without the virtual call.
    const Vec z = Vec::Zero();
    if (algebraic_) {
      j_hist_ = y_ * z;
    } else if (step.method == Integration::kTrapezoidal) {
      j_hist_ = y_ * (v_ + z + z) + k_trap_ * current_;
    } else {
      j_hist_ = y_ * z + k_be_ * current_;
    }
    for (int k = 0; k < N; ++k) {
      inject(rhs, from_[k], -j_hist_[k]);
      inject(rhs, to_[k], j_hist_[k]);
    }
    return;
  }
  Vec e0, e1;
  emf(step, e0, e1);
  if (algebraic_) {
    j_hist_ = y_ * e1;
  } else if (step.method == Integration::kTrapezoidal) {
    j_hist_ = y_ * (v_ + e0 + e1) + k_trap_ * current_;
  } else {
    j_hist_ = y_ * e1 + k_be_ * current_;
  }
  for (int k = 0; k < N; ++k) {
    inject(rhs, from_[k], -j_hist_[k]);
    inject(rhs, to_[k], j_hist_[k]);
  }
}

template <int N>
void RlBranch<N>::update(const StepContext&, const double* v) {
  for (int k = 0; k < N; ++k) v_[k] = nodeValue(v, from_[k]) - nodeValue(v, to_[k]);
  current_ = y_ * v_ + j_hist_;
}

template <int N>
Eigen::Matrix<Complex, N, N> RlBranch<N>::phasorAdmittance(double omega_eff) const {
  const Eigen::Matrix<Complex, N, N> z =
      r_.template cast<Complex>() + Complex(0.0, omega_eff) * l_.template cast<Complex>();
  return z.inverse();
}

template <int N>
void RlBranch<N>::stampPhasor(PhasorStamper& y, const PhasorSolution& at) const {
  const Eigen::Matrix<Complex, N, N> ya = phasorAdmittance(at.omega_eff_rad_s);
  y.admittance<N>(from_.data(), to_.data(), ya);
  // i (f -> t) = Y (v_f - v_t + E): the emf is a Norton source Y E from f into t.
  const Eigen::Matrix<Complex, N, 1> j = ya * emfPhasor(at);
  for (int k = 0; k < N; ++k) {
    y.inject(from_[k], -j[k]);
    y.inject(to_[k], j[k]);
  }
}

template <int N>
void RlBranch<N>::saveState(StateWriter& w) const {
  for (int k = 0; k < N; ++k) {
    w.f64(current_[k]);
    w.f64(v_[k]);
    w.f64(j_hist_[k]);
  }
}

template <int N>
Eigen::Matrix<Complex, N, 1> RlBranch<N>::currentPhasor(const PhasorSolution& s) const {
  Eigen::Matrix<Complex, N, 1> u;
  for (int k = 0; k < N; ++k) u[k] = s.at(from_[k]) - s.at(to_[k]);
  return phasorAdmittance(s.omega_eff_rad_s) * (u + emfPhasor(s));
}

template <int N>
void RlBranch<N>::setSteadyState(const PhasorSolution& s) {
  const Eigen::Matrix<Complex, N, 1> i = currentPhasor(s);
  for (int k = 0; k < N; ++k) {
    v_[k] = s.voltage(from_[k]) - s.voltage(to_[k]);
    current_[k] = s.instant(i[k]);
  }
  j_hist_.setZero();  // recomputed by the next stampRhs
}

template <int N>
void Capacitor<N>::stampPhasor(PhasorStamper& y, const PhasorSolution& at) const {
  const Eigen::Matrix<Complex, N, N> yc =
      Complex(0.0, at.omega_eff_rad_s) * c_.template cast<Complex>();
  y.admittance<N>(from_.data(), to_.data(), yc);
}

template <int N>
void Capacitor<N>::setSteadyState(const PhasorSolution& s) {
  Eigen::Matrix<Complex, N, 1> u;
  for (int k = 0; k < N; ++k) u[k] = s.at(from_[k]) - s.at(to_[k]);
  const Eigen::Matrix<Complex, N, 1> i =
      (Complex(0.0, s.omega_eff_rad_s) * c_.template cast<Complex>()) * u;
  for (int k = 0; k < N; ++k) {
    v_[k] = s.instant(u[k]);
    current_[k] = s.instant(i[k]);
  }
  j_hist_.setZero();
}

template <int N>
void RlBranch<N>::restoreState(StateReader& r) {
  for (int k = 0; k < N; ++k) {
    current_[k] = r.f64();
    v_[k] = r.f64();
    j_hist_[k] = r.f64();
  }
}

template <int N>
Capacitor<N>::Capacitor(std::string name, std::array<NodeId, N> from, std::array<NodeId, N> to,
                        const Mat& c_F, double dt_s)
    : Element(std::move(name)), from_(from), to_(to), c_(c_F), gc_((2.0 / dt_s) * c_F) {}

template <int N>
void Capacitor<N>::stampMatrix(MatrixStamper& g) const {
  g.admittance<N>(from_.data(), to_.data(), gc_);
}

template <int N>
void Capacitor<N>::stampRhs(const StepContext& step, double* rhs) {
  if (step.method == Integration::kTrapezoidal) {
    j_hist_ = -(gc_ * v_) - current_;
  } else {
    j_hist_ = -(gc_ * v_);
  }
  for (int k = 0; k < N; ++k) {
    inject(rhs, from_[k], -j_hist_[k]);
    inject(rhs, to_[k], j_hist_[k]);
  }
}

template <int N>
void Capacitor<N>::update(const StepContext&, const double* v) {
  for (int k = 0; k < N; ++k) v_[k] = nodeValue(v, from_[k]) - nodeValue(v, to_[k]);
  current_ = gc_ * v_ + j_hist_;
}

template <int N>
void Capacitor<N>::saveState(StateWriter& w) const {
  for (int k = 0; k < N; ++k) {
    w.f64(current_[k]);
    w.f64(v_[k]);
    w.f64(j_hist_[k]);
  }
}

template <int N>
void Capacitor<N>::restoreState(StateReader& r) {
  for (int k = 0; k < N; ++k) {
    current_[k] = r.f64();
    v_[k] = r.f64();
    j_hist_[k] = r.f64();
  }
}

template class RlBranch<1>;
template class RlBranch<3>;
template class Capacitor<1>;
template class Capacitor<3>;

Switch::Switch(std::string name, NodeId from, NodeId to, const SwitchParams& params)
    : Element(std::move(name)), from_(from), to_(to), params_(params), closed_(params.closed) {}

void Switch::stampMatrix(MatrixStamper& g) const {
  g.conductance(from_, to_, 1.0 / (closed_ ? params_.r_closed_ohm : params_.r_open_ohm));
}

void Switch::update(const StepContext&, const double* v) {
  previous_current_ = current_;
  current_ = (nodeValue(v, from_) - nodeValue(v, to_)) /
             (closed_ ? params_.r_closed_ohm : params_.r_open_ohm);
}

void Switch::stampPhasor(PhasorStamper& y, const PhasorSolution&) const {
  y.admittance(from_, to_, Complex(1.0 / (closed_ ? params_.r_closed_ohm : params_.r_open_ohm)));
}

void Switch::setSteadyState(const PhasorSolution& s) {
  const Complex i =
      (s.at(from_) - s.at(to_)) / (closed_ ? params_.r_closed_ohm : params_.r_open_ohm);
  current_ = s.instant(i);
  // The step before t0, for an opening that waits for the current's zero.
  previous_current_ = s.instant(i * std::polar(1.0, -s.omega_rad_s * s.dt_s));
}

void Switch::saveState(StateWriter& w) const {
  w.boolean(closed_);
  w.boolean(pending_);
  w.boolean(target_);
  w.f64(current_);
  w.f64(previous_current_);
  w.i64(operations_);
}

void Switch::restoreState(StateReader& r) {
  closed_ = r.boolean();
  pending_ = r.boolean();
  target_ = r.boolean();
  current_ = r.f64();
  previous_current_ = r.f64();
  const std::int64_t ops = r.i64();
  if (ops < 0 || ops > INT32_MAX)
    throw StateFormatError("a switch operation count of " + std::to_string(ops));
  operations_ = static_cast<int>(ops);
}

void Switch::command(bool close) {
  pending_ = close != closed_;
  target_ = close;
}

bool Switch::advance() {
  if (!pending_) return false;
  if (!target_ && closed_ && params_.interrupt_at_zero) {
    // Open at the first step boundary after the current has crossed (or reached) zero.
    const bool crossed = previous_current_ * current_ <= 0.0;
    if (!crossed) return false;
  }
  closed_ = target_;
  pending_ = false;
  ++operations_;
  return true;
}

}  // namespace mg::net
