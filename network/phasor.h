// Phasor (sinusoidal steady-state) model of the network, for the steady-state initialisation
// (sync/load_flow.h) and its tests.
//
// Convention: a quantity x(t) of angular frequency w has the rms phasor X with
//     x(t) = sqrt2 Im(X e^{j w t}),
// so phase a of a set with angle theta, u_a = sqrt2 U sin(theta), has the phasor U e^{j theta(0)}
// (the sine convention of the sources and inverter references, sync/angle.h).
//
// Discrete steady state: the companion models are the trapezoidal rule at the network step dt,
// whose exact sampled sinusoidal solution at w sees an inductance L as the reactance
//     X = L (2/dt) tan(w dt/2)      and a capacitance C as the susceptance  B = C (2/dt) tan(w
//     dt/2)
// (from (v1 + v0)/2 = R (i1 + i0)/2 + L (i1 - i0)/dt with x_n = sqrt2 Im(X e^{j w n dt})). So the
// stamps use w_eff = (2/dt) tan(w dt/2) in place of w: a state set from these phasors is an exact
// steady state of the stepped network (the line at 50 Hz, dt 20 us: w_eff / w - 1 = 3.3e-6).
// warpedOmega(w, 0) = w gives the continuous phasors.
#pragma once
#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <cmath>
#include <complex>
#include <vector>
#include "network/sparse.h"

namespace mg::net {

using Complex = std::complex<double>;

// (2/dt) tan(w dt/2), or w for dt = 0.
inline double warpedOmega(double w_rad_s, double dt_s) {
  return dt_s > 0.0 ? (2.0 / dt_s) * std::tan(0.5 * w_rad_s * dt_s) : w_rad_s;
}

// Complex nodal admittance matrix and current injections over `nodes` nodes (ground dropped),
// assembled from triplets.
class PhasorStamper {
 public:
  explicit PhasorStamper(int nodes) : nodes_(nodes), rhs_(nodes, Complex(0.0)) {}
  int nodes() const { return nodes_; }
  void add(NodeId row, NodeId col, Complex y) {
    if (row >= 0 && col >= 0) triplets_.emplace_back(row, col, y);
  }
  void admittance(NodeId f, NodeId t, Complex y) {
    add(f, f, y);
    add(t, t, y);
    add(f, t, -y);
    add(t, f, -y);
  }
  template <int N>
  void admittance(const NodeId* f, const NodeId* t, const Eigen::Matrix<Complex, N, N>& y) {
    for (int r = 0; r < N; ++r) {
      for (int c = 0; c < N; ++c) {
        add(f[r], f[c], y(r, c));
        add(t[r], t[c], y(r, c));
        add(f[r], t[c], -y(r, c));
        add(t[r], f[c], -y(r, c));
      }
    }
  }
  // A current phasor into node n.
  void inject(NodeId n, Complex i) {
    if (n >= 0) rhs_[n] += i;
  }
  const std::vector<Eigen::Triplet<Complex>>& triplets() const { return triplets_; }
  const std::vector<Complex>& rhs() const { return rhs_; }

 private:
  int nodes_;
  std::vector<Eigen::Triplet<Complex>> triplets_;
  std::vector<Complex> rhs_;
};

// A solved phasor network as the elements read it to set their state at t0.
struct PhasorSolution {
  const std::vector<Complex>* v = nullptr;  // node voltage phasors, indexed by NodeId
  double omega_rad_s = 0.0;                 // the true angular frequency
  double omega_eff_rad_s = 0.0;             // warpedOmega(omega, dt): the stamps' frequency
  double t0_s = 0.0;                        // the instant the states are set at
  double dt_s = 0.0;                        // the network step (0: continuous phasors)

  Complex at(NodeId n) const { return n < 0 ? Complex(0.0) : (*v)[n]; }
  // x(t0) of the phasor X.
  double instant(Complex x) const {
    return std::sqrt(2.0) * std::imag(x * std::polar(1.0, omega_rad_s * t0_s));
  }
  double voltage(NodeId n) const { return instant(at(n)); }
};

}  // namespace mg::net
