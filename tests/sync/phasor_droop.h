// Steady state of N droop inverters feeding one load bus through their own lines, from the
// phasor equations at the common frequency w (what the EMT must settle to):
//     I_k = (E_k e^{j delta_k} - V_L) / Z_k(w),  V_L = sum(E_k e^{j delta_k}/Z_k) / (sum 1/Z_k +
//     Y_L(w))
// (rms phasors of phase a; a balanced four-wire network is three such circuits)
//     S_k = 3 (E_k e^{j delta_k} - r_k I_k) conj(I_k)   (measured behind the source resistance r_k)
//     w = 2 pi (f* - m_p,k (P_k - P*_k)),  E_k = E* - n_q,k (Q_k - Q*_k)   for every k
// Unknowns w, delta_2..N (delta_1 = 0), E_1..N; Newton with a finite-difference Jacobian.
#pragma once

#include <complex>
#include <vector>

#include <Eigen/Dense>

namespace mg::sync::test {

struct DroopUnit {
  double r_line_ohm, l_line_H;  // line to the load bus (plus any source impedance)
  double r_meas_ohm = 1e-4;     // resistance between the emf and the measuring point
  double mp_Hz_per_W, nq_V_per_var;
  double p_set_W = 0.0, q_set_var = 0.0, e_set_V = 110.0, f_set_Hz = 50.0;
};

// Constant-impedance star load per phase: R and L in series, or in parallel.
struct RlLoad {
  double r_ohm;
  double l_H;
  bool series = true;
  std::complex<double> admittance(double w) const {
    const std::complex<double> zl(0.0, w * l_H);
    if (series) return 1.0 / (r_ohm + zl);
    return 1.0 / r_ohm + (l_H > 0.0 ? 1.0 / zl : 0.0);
  }
};

struct DroopSolution {
  double f_Hz = 0.0;
  std::vector<double> p_W, q_var, e_V, delta_rad;
  std::complex<double> v_load;  // phase rms phasor
};

inline DroopSolution solveDroop(const std::vector<DroopUnit>& units, const RlLoad& load) {
  const int n = static_cast<int>(units.size());
  const int m = 2 * n;
  using C = std::complex<double>;
  auto evaluate = [&](const Eigen::VectorXd& x, DroopSolution* out) {
    const double w = 6.283185307179586 * x[0];
    std::vector<C> e(n), z(n);
    C num = 0.0, den = load.admittance(w);
    for (int k = 0; k < n; ++k) {
      const double delta = k == 0 ? 0.0 : x[k];
      e[k] = std::polar(x[n + k], delta);
      z[k] = C(units[k].r_line_ohm + units[k].r_meas_ohm, w * units[k].l_line_H);
      num += e[k] / z[k];
      den += 1.0 / z[k];
    }
    const C v = num / den;
    Eigen::VectorXd r(m);
    if (out) {
      out->f_Hz = x[0];
      out->v_load = v;
      out->p_W.assign(n, 0);
      out->q_var.assign(n, 0);
      out->e_V.assign(n, 0);
      out->delta_rad.assign(n, 0);
    }
    for (int k = 0; k < n; ++k) {
      const C i = (e[k] - v) / z[k];
      const C s = 3.0 * (e[k] - units[k].r_meas_ohm * i) * std::conj(i);
      const DroopUnit& u = units[k];
      r[k] = x[0] - (u.f_set_Hz - u.mp_Hz_per_W * (s.real() - u.p_set_W));
      r[n + k] = x[n + k] - (u.e_set_V - u.nq_V_per_var * (s.imag() - u.q_set_var));
      if (out) {
        out->p_W[k] = s.real();
        out->q_var[k] = s.imag();
        out->e_V[k] = x[n + k];
        out->delta_rad[k] = k == 0 ? 0.0 : x[k];
      }
    }
    return r;
  };
  Eigen::VectorXd x(m);
  x[0] = units[0].f_set_Hz;
  for (int k = 1; k < n; ++k) x[k] = 0.0;
  for (int k = 0; k < n; ++k) x[n + k] = units[k].e_set_V;
  for (int it = 0; it < 50; ++it) {
    const Eigen::VectorXd r = evaluate(x, nullptr);
    if (r.norm() < 1e-13) break;
    Eigen::MatrixXd j(m, m);
    for (int c = 0; c < m; ++c) {
      Eigen::VectorXd xp = x, xm = x;
      const double h = 1e-7 * std::max(1.0, std::abs(x[c]));
      xp[c] += h;
      xm[c] -= h;
      j.col(c) = (evaluate(xp, nullptr) - evaluate(xm, nullptr)) / (2.0 * h);
    }
    x -= j.fullPivLu().solve(r);
  }
  DroopSolution s;
  evaluate(x, &s);
  return s;
}

}  // namespace mg::sync::test
