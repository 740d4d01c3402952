// ZIP law on top of a load's impedance legs (Network::addLoad with LoadParams::has_zip).
//
// Per leg j, the ZIP law at the leg's rms voltage V (nominal V0, P0, Q0, nominal impedance Z0):
//     k(V) = z + i (V0/Vc) + p (V0/Vc)^2,   Vc = max(V, v_min_pu V0),   i_leg = k(V) u / Z0,
// so that at a steady V, P = k (V/V0)^2 P0 = (z (V/V0)^2 + i (V/V0) + p) P0, and the same law for
// Q (one k per leg for both). Below v_min_pu V0, k is frozen at k_max = k(v_min): the
// constant-current and constant-power parts are constant impedances, and a fault draws at most
// k_max times the current of the nominal impedance.
//
// The matrix stays constant: the leg's impedance in it is Z0 / k_max (the load at k_max P0, k_max
// Q0: network.cpp loadLegs), the most the law asks for, and this element adds beside it a current
// source from the leg's f to its t node that gives back what the law does not draw,
//     i_comp(t1) = (k(V)/k_max - 1) i_mat^(t1),
//     i_mat^(t1) = 2 cos(w0 dt) i_mat(t0) - i_mat(t0 - dt),
// i_mat the current of the leg's matrix impedance (read from the passive bank at beginStep, after
// every update: the solver runs a plain beginStep after the fused phase), extrapolated to t1 by
// the recurrence of a sinusoid at the nominal w0 = 2 pi f0 (exact for one: the stepped network's
// steady state at w0 is a sampled sinusoid at w0, its warping being in the impedances only).
// Why the legs at k_max and not at Z0 (with i_comp = (k - 1) i_nom): the explicit source
// closes a loop through the impedance the network presents at the step's scale (a source's
// 2L/dt, 100 ohm for 0.5 mH at 10 us) over the leg's; with i_nom(n+1) = -a (2 i_nom(n) -
// i_nom(n-1)), a = (k - 1) Zeq/Z0, the roots of z^2 + 2 a z - a leave the unit circle at a = 1/3,
// and a constant-power load behind 0.5 mH diverged 4 ms after a fault cleared (k = 2.04, a = 0.7).
// With the legs at k_max the factor k/k_max - 1 lies in [z/k_max - 1, 0]: a = -b, b = (1 -
// k/k_max) Zeq/(Z0/k_max) < 1 for any passive network beside the leg (Zeq includes the leg's own
// impedance), and z^2 - 2 b z + b has its roots inside the unit circle (|z|^2 = b) for b < 1.
// At a fault the source is exactly 0 (k = k_max). tests/network/zip_load_test.cpp:
// StableAtABoltedFaultAndRecovers, StableBehindAWeakSource.
//
// Lag and error: the source is one step behind; its extrapolation is exact for a sinusoid at w0
// and errs by 2 (cos(w0 dt) - cos(w dt)) = (w0 dt)^2 (w - w0)/w0 of i_mat at w (6e-7 at 49.6 Hz,
// 20 us), times |k/k_max - 1| <= 1. (A linear extrapolation, 2 i(t0) - i(t0 - dt), erred by
// (w dt)^2 = 4e-5 at 50 Hz and 20 us: the steady start of the CIGRE LV case then drifted off its
// load flow by 3e-6 pu.) The 0.9, 1.0 and 1.1 pu tests measure P and Q within 7e-7 of P0 of the
// law (5e-6 with the linear extrapolation). k follows V over its one-cycle window: a voltage step
// reaches the law after one cycle (and below v_min after one cycle of the fault).
//
// V is the rms of the leg voltage u = v_f - v_t over the last nominal cycle T = 1/f0 of the
// solutions at the step boundaries: a ring of M + 1 samples of u^2, M = floor(T/dt), preallocated
// at build, V^2 = (sum of the newest M + (T/dt - M) times the oldest) / (T/dt). When T/dt is a
// whole number (50 Hz at 10 us: 2000) this is exact for a sampled sinusoid at f0; otherwise the
// fractional weight's rectangle rule errs by less than dt/T of V^2 (measured: 1.4e-7 at T/dt =
// 2857.14). At a frequency f off f0 the window's V ripples at 2f by sin(w T)/(2 w T) (0.6 % at
// 49.4 Hz), which biases P by a fraction of that (0.2 % at 49.4 Hz, tests/cases/
// steady_state_test.cpp ZipLoadsStaySettled). Until the window holds a whole cycle (a run from
// the zero state) k stays 1: the nominal impedance.
//
// Phasor model (load flow, steady start): an admittance (k/k_max - 1) Y_mat per leg at the k it
// holds (sync/load_flow.cpp iterates k to the solved voltages); setSteadyState fills the window
// and the current history from the phasors, so a run starts settled.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "network/element.h"
#include "network/passive_bank.h"

namespace mg::net {

struct ZipParams {
  double z = 1.0;         // [-] constant-impedance share
  double i = 0.0;         // [-] constant-current share
  double p = 0.0;         // [-] constant-power share (z + i + p = 1)
  double v_min_pu = 0.7;  // [-] below v_min_pu V0 the I and P parts are constant impedances
};

class ZipLoad : public Element {
 public:
  ZipLoad(std::string name, const PassiveBank* bank, const ZipParams& zip, double f0_Hz,
          double dt_s);

  // A leg from f to t of nominal rms voltage v0_rms_V whose current is the sum of the bank's
  // `items` (its R, L, C side by side, or its series item), of impedances r, l, c (the matrix's,
  // at k_max).
  struct LegSpec {
    NodeId f = kGround, t = kGround;
    double v0_rms_V = 0.0;
    std::array<PassiveBank::Item, 3> items{};
    int item_count = 0;
    double r_ohm = 0.0, l_H = 0.0, c_F = 0.0;  // the leg's impedances (network.h LoadLeg)
    bool series = false;
  };
  void addLeg(const LegSpec& leg);
  int legs() const { return static_cast<int>(legs_.size()); }

  void stampMatrix(MatrixStamper&) const override {}
  void beginStep(const StepContext& step, const double* v) override;
  void stampRhs(const StepContext& step, double* rhs) override;
  void update(const StepContext&, const double*) override {}
  bool hasPhasorModel() const override { return true; }
  void stampPhasor(PhasorStamper& y, const PhasorSolution& at) const override;
  void setSteadyState(const PhasorSolution& s) override;
  void saveState(StateWriter& w) const override;
  void restoreState(StateReader& r) override;

  // k(V) for a leg rms voltage V [V] of nominal V0.
  double factor(double v_rms_V, double v0_rms_V) const;
  // The load flow's k per leg: the factor at the leg's solved phasor voltage; returns the largest
  // change.
  double setFactorsFrom(const PhasorSolution& s);
  double legFactor(int j) const { return legs_[j].k; }
  double legRms(int j) const;                                      // [V] over its window
  double compensation(int j) const { return legs_[j].i_comp; }     // [A] over this step
  Complex nominalAdmittance(int j, double omega_eff_rad_s) const;  // [S] Y0 of leg j

 private:
  struct Leg {
    LegSpec spec;
    double k = 1.0;       // the factor of the step
    double i_prev = 0.0;  // [A] nominal current at t0 - dt
    double i_comp = 0.0;  // [A] source over the step
    double sum = 0.0;     // [V^2] the newest M samples of u^2
  };
  void push(int j, double u2);
  double meanSquare(int j) const;

  const PassiveBank* bank_;
  ZipParams zip_;
  double dt_s_;
  int ring_ = 0;         // samples per leg: floor(T/dt) + 1
  double steps_ = 0.0;   // T/dt
  double c2_ = 2.0;      // 2 cos(w0 dt): the extrapolation's coefficient
  double frac_ = 0.0;    // weight of the oldest sample
  int head_ = 0;         // index of the newest sample (the same for every leg)
  bool primed_ = false;  // the window holds a whole cycle (set by setSteadyState, or after T)
  int filled_ = 0;       // samples pushed since the start, up to ring_
  std::vector<Leg> legs_;
  std::vector<double> u2_;  // ring_ samples per leg
};

}  // namespace mg::net
