#include "sync/vsm.h"

#include <cmath>
#include <complex>
#include <cstdio>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Eigenvalues>

#include "core/error.h"
#include "core/filters.h"
#include "tests/sync/sync_test_util.h"

namespace mg::sync {
namespace {

using test::kTwoPi;
constexpr double kTs = 1e-4;
constexpr double kWn = kTwoPi * 50.0;

OuterInputs inputs(double p, const Setpoints& sp = {}) {
  OuterInputs in;
  in.p_W = p;
  in.setpoints = sp;
  return in;
}

// Free acceleration (D = 0): 2 H dw/dt / w_n = dP / S_n, a RoCoF of f_n dP / (2 H S_n) exactly.
TEST(Vsm, FreeAccelerationHasTheSwingEquationRoCoF) {
  VsmParams p;
  p.damping_pu = 0.0;
  const VsmCoeffs c = makeCoeffs(p, kTs);
  VsmState s{rotorAt(0.0, kWn)};
  VoltageCommand out;
  for (int n = 0; n < 1000; ++n) out = step(c, s, inputs(-400.0));  // P* - P = 400 W
  const double rocof_Hz_s = 50.0 * 400.0 / (2.0 * p.inertia_H_s * p.rating.s_rated_VA);  // 2.5
  EXPECT_NEAR((out.w_rad_s - kWn) / kTwoPi, rocof_Hz_s * 1000 * kTs, 1e-10);
}

// Steady state: w - w_ref = -(w_n / D)(P - P*)/S_n, the droop of 100/D percent, at the fixed
// point of the discrete recursion as well.
TEST(Vsm, SteadyStateIsTheEquivalentDroop) {
  VsmParams p;  // D = 50: 2 %
  const VsmCoeffs c = makeCoeffs(p, kTs);
  VsmState s{rotorAt(0.0, kWn)};
  Setpoints sp;
  sp.p_W = 500.0;
  sp.q_var = 100.0;
  OuterInputs in = inputs(1500.0, sp);
  in.q_var = 300.0;
  VoltageCommand out;
  for (int n = 0; n < 40000; ++n) out = step(c, s, in);  // 4 s = 50 time constants 2H/D
  EXPECT_NEAR(out.w_rad_s / kTwoPi, 50.0 - 0.02 * 50.0 * 1000.0 / 2000.0, 1e-9);
  EXPECT_NEAR(out.e_V, 110.0 - 0.04 * 110.0 * 200.0 / 2000.0, 1e-12);
}

// Machine behind a reactance X on a stiff bus (closed-form, algebraic electrical part):
//     P[n] = 3 E V / X sin(theta[n] - w_n t_n)
// after a step of P*: the simulated electromechanical mode against the linearised
//     2 H s^2 + D s + w_n K / S_n = 0,   K = 3 E V / X cos(delta_1)
// about the final angle delta_1. This checks the controller's discretisation as it is used.
struct InfiniteBus {
  double e = 110.0, v = 110.0, x = 1.815;  // 0.1 pu on 2 kVA, 110 V
  double pmax() const { return 3.0 * e * v / x; }
};

struct Mode {
  std::complex<double> s;  // [1/s] the oscillatory eigenvalue
};

std::vector<double> simulateStep(const VsmParams& p, double tau_s, double p0, double p1,
                                 int samples) {
  const InfiniteBus bus;
  const VsmCoeffs c = makeCoeffs(p, kTs);
  const double delta0 = std::asin(p0 / bus.pmax());
  VsmState s{rotorAt(delta0, kWn)};
  LowPass1Coeffs lc;
  LowPass1State ls;
  if (tau_s > 0.0) {
    lc = makeCoeffs(LowPass1Params{tau_s, false}, kTs);
    initSteadyState(lc, ls, p0);
  }
  Setpoints sp;
  sp.p_W = p1;
  std::vector<double> dw;
  for (int n = 0; n < samples; ++n) {
    // The angle at this sample is known before the power is: advance a copy the same way.
    Rotor probe = s.rotor;
    const double theta = advanceRotor(probe, kTs);
    const double pe = bus.pmax() * std::sin(wrapToPi(theta - std::fmod(kWn * n * kTs, kTwoPi)));
    const double pm = tau_s > 0.0 ? mg::step(lc, ls, pe) : pe;
    const VoltageCommand out = step(c, s, inputs(pm, sp));
    EXPECT_EQ(out.theta_rad, theta);
    dw.push_back(out.w_rad_s - kWn);
  }
  return dw;
}

TEST(Vsm, ElectromechanicalModeMatchesLinearisedSwingEquation) {
  const VsmParams p;  // H = 2 s, D = 50
  const InfiniteBus bus;
  const double p0 = 1000.0, p1 = 1100.0;
  const std::vector<double> dw = simulateStep(p, 0.0, p0, p1, 25000);
  const double k = bus.pmax() * std::cos(std::asin(p1 / bus.pmax()));
  const double h = p.inertia_H_s, d = p.damping_pu, sn = p.rating.s_rated_VA;
  const double sigma = -d / (4.0 * h);
  const double wd = std::sqrt(kWn * k / (2.0 * h * sn) - sigma * sigma);
  // The discrete small-signal map of the controller (vsm.h): x = (delta, dw),
  //   delta[n] = delta[n-1] + Ts dw[n-1],  dw[n] = dw[n-1] - a delta[n] - b dw[n-1].
  const double a = kWn * kTs * k / (2.0 * h * sn), b = d * kTs / (2.0 * h);
  Eigen::Matrix2d map;
  map << 1.0, kTs, -a, 1.0 - b - a * kTs;
  const Eigen::EigenSolver<Eigen::Matrix2d> eig(map);
  std::complex<double> z(0.0, 0.0);
  for (int i = 0; i < 2; ++i)
    if (eig.eigenvalues()[i].imag() > 0.0) z = eig.eigenvalues()[i];
  const double wd_discrete = std::arg(z) / kTs, sigma_discrete = std::log(std::abs(z)) / kTs;
  const test::Oscillation o = test::measureOscillation(dw, kTs, 0);
  std::printf(
      "[ measured ] w_d %.6f rad/s (linearised %.6f, discrete map %.6f), sigma %.5f 1/s "
      "(%.5f, %.5f), %d half periods\n",
      o.w_rad_s, wd, wd_discrete, o.sigma_per_s, sigma, sigma_discrete, o.half_periods);
  ASSERT_GE(o.half_periods, 10);
  EXPECT_NEAR(o.w_rad_s, wd, 1e-3 * wd);
  EXPECT_NEAR(o.sigma_per_s, sigma, 0.002 * std::abs(sigma));
  EXPECT_NEAR(o.w_rad_s, wd_discrete, 1e-4 * wd);
  EXPECT_NEAR(o.sigma_per_s, sigma_discrete, 1e-3 * std::abs(sigma));
}

// With the power meter's low-pass 1/(1 + tau s) in the loop the mode is the complex root of
//     2 H tau s^3 + (2 H + D tau) s^2 + D s + w_n K / S_n = 0.
TEST(Vsm, ModeWithPowerFilterMatchesTheCubic) {
  const VsmParams p;
  const InfiniteBus bus;
  const double tau = 1.0 / (kTwoPi * 20.0);
  const double p0 = 1000.0, p1 = 1100.0;
  const std::vector<double> dw = simulateStep(p, tau, p0, p1, 25000);
  const double k = bus.pmax() * std::cos(std::asin(p1 / bus.pmax()));
  const double h = p.inertia_H_s, d = p.damping_pu, sn = p.rating.s_rated_VA;
  const double a3 = 2.0 * h * tau, a2 = 2.0 * h + d * tau, a1 = d, a0 = kWn * k / sn;
  Eigen::Matrix3d companion;
  companion << -a2 / a3, -a1 / a3, -a0 / a3, 1, 0, 0, 0, 1, 0;
  const Eigen::EigenSolver<Eigen::Matrix3d> eig(companion);
  std::complex<double> mode(0.0, 0.0);
  for (int i = 0; i < 3; ++i)
    if (eig.eigenvalues()[i].imag() > 0.0) mode = eig.eigenvalues()[i];
  // Start measuring after the filter's real mode (about -1/tau) has died out.
  const test::Oscillation o = test::measureOscillation(dw, kTs, 500);
  std::printf("[ measured ] w_d %.6f rad/s (cubic %.6f), sigma %.5f 1/s (%.5f)\n", o.w_rad_s,
              mode.imag(), o.sigma_per_s, mode.real());
  EXPECT_NEAR(o.w_rad_s, mode.imag(), 1e-3 * mode.imag());
  EXPECT_NEAR(o.sigma_per_s, mode.real(), 0.005 * std::abs(mode.real()));
}

TEST(Vsm, RejectsUnstableExplicitDamping) {
  VsmParams p;
  p.inertia_H_s = 1e-3;
  p.damping_pu = 100.0;
  try {
    makeCoeffs(p, kTs);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()),
              "VsmParams.damping_pu = 100 is invalid: must be < 2 H / Ts = 20 (the explicit "
              "damping term is unstable beyond)");
  }
}

}  // namespace
}  // namespace mg::sync
