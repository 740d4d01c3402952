// Companion models against analytic and exact solutions.
#include "network/element.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <unsupported/Eigen/MatrixFunctions>

#include "network/network.h"
#include "network/solver.h"

namespace mg::net {
namespace {

using M1 = Eigen::Matrix<double, 1, 1>;
M1 s(double x) { return M1::Constant(x); }
const std::array<NodeId, 1> kG{kGround};

// RL step: E behind L into R. i(t) = E/R (1 - exp(-t R/L)).
// Trapezoidal's per-step decay (1 - a/2)/(1 + a/2) differs from exp(-a) by a^3/12 (a = R dt/L),
// so the relative error after t/tau time constants is about (t/tau) a^2 / 12 ~ 1e-7 here.
TEST(Companion, RlStepMatchesAnalytic) {
  const double dt = 1e-6, E = 100.0, R = 10.0, L = 10e-3;
  Network net(dt);
  const NodeId n1 = net.addNode("n1");
  auto* src =
      net.add(std::make_unique<ControlledSource<1>>("src", kG, std::array{n1}, s(0), s(L), dt));
  net.add(std::make_unique<RlBranch<1>>("r", std::array{n1}, kG, s(R), s(0), dt));
  src->setEmf(s(E));
  Solver solver(net);
  double worst = 0.0;
  for (int k = 1; k <= 5000; ++k) {
    solver.step();
    const double exact = E / R * (1.0 - std::exp(-solver.t_s() * R / L));
    worst = std::max(worst, std::abs(src->current()[0] - exact) / (E / R));
  }
  EXPECT_LE(worst, 1e-4);
  EXPECT_GT(worst, 0.0);  // not a tautology: trapezoidal is not exact for exp
}

// RC charge: E behind R into C. v(t) = E (1 - exp(-t/RC)).
TEST(Companion, RcChargeMatchesAnalytic) {
  const double dt = 1e-6, E = 50.0, R = 2.0, C = 500e-6;  // tau = 1 ms
  Network net(dt);
  const NodeId n1 = net.addNode("n1");
  auto* src =
      net.add(std::make_unique<ControlledSource<1>>("src", kG, std::array{n1}, s(R), s(0), dt));
  auto* cap = net.add(std::make_unique<Capacitor<1>>("c", std::array{n1}, kG, s(C), dt));
  src->setEmf(s(E));
  Solver solver(net);
  double worst = 0.0;
  for (int k = 1; k <= 5000; ++k) {
    solver.step();
    const double exact = E * (1.0 - std::exp(-solver.t_s() / (R * C)));
    worst = std::max(worst, std::abs(cap->voltage()[0] - exact) / E);
  }
  EXPECT_LE(worst, 1e-4);
}

// Series RLC step response: v_C = E (1 - e^{-a t} (cos wd t + a/wd sin wd t)), a = R/2L,
// wd = sqrt(1/LC - a^2). Checked pointwise, and the ring frequency and decay are measured from
// the zero crossings and successive peaks of v_C - E. Trapezoidal warps frequency by
// (w dt)^2/12 ~ 8e-6 relative at w = 1e4 rad/s, dt = 1 us.
TEST(Companion, SeriesRlcRingDownFrequencyAndDamping) {
  const double dt = 1e-6, E = 10.0, R = 2.0, L = 1e-3, C = 10e-6;
  const double a = R / (2 * L), wd = std::sqrt(1.0 / (L * C) - a * a);
  Network net(dt);
  const NodeId n1 = net.addNode("n1");
  auto* src =
      net.add(std::make_unique<ControlledSource<1>>("src", kG, std::array{n1}, s(R), s(L), dt));
  auto* cap = net.add(std::make_unique<Capacitor<1>>("c", std::array{n1}, kG, s(C), dt));
  src->setEmf(s(E));
  Solver solver(net);
  double worst = 0.0, prev = -E, t_prev = 0.0;
  std::vector<double> crossings, peaks;
  double prev2 = 0.0;
  for (int k = 1; k <= 8000; ++k) {
    solver.step();
    const double t = solver.t_s();
    const double exact =
        E * (1 - std::exp(-a * t) * (std::cos(wd * t) + a / wd * std::sin(wd * t)));
    const double y = cap->voltage()[0] - E;
    worst = std::max(worst, std::abs(y + E - exact) / E);
    if ((prev < 0 && y >= 0) || (prev > 0 && y <= 0))
      crossings.push_back(t_prev + (t - t_prev) * (-prev) / (y - prev));  // linear interpolation
    if (k > 2 && std::abs(prev) > std::abs(prev2) && std::abs(prev) >= std::abs(y))
      peaks.push_back(std::abs(prev));
    prev2 = prev;
    prev = y;
    t_prev = t;
  }
  EXPECT_LE(worst, 1e-4);
  ASSERT_GE(crossings.size(), 6u);
  const double half_period = (crossings[5] - crossings[1]) / 4.0;
  EXPECT_NEAR(std::numbers::pi / half_period, wd, 1e-4 * wd);
  ASSERT_GE(peaks.size(), 4u);
  // Successive |extrema| of a damped sinusoid shrink by exp(-a pi / wd).
  EXPECT_NEAR(peaks[3] / peaks[2], std::exp(-a * std::numbers::pi / wd), 1e-3);
}

// The paper's LC filter (0.3 mH, 330 uF) with an R-L load, driven by +/- v_dc switched on a
// 10 us decision grid (a sine-triangle sequence). Reference: the exact zero-order-hold
// solution x(k+1) = e^{A tau} x(k) + (int_0^tau e^{A s} ds) B u(k) from the augmented matrix
// exponential. A source value taken from the wrong half step (the average of the old and new
// bridge voltage) is first order in dt and fails both checks.
struct LcRun {
  double rel_error;
};

LcRun runSwitchedLc(double dt) {
  const double Lf = 0.3e-3, Cf = 330e-6, Rl = 18.2, Ll = 29e-3, vdc = 400.0, tau = 10e-6;
  const int intervals = 1000;  // 10 ms
  auto bridge = [&](int k) {   // T in {-1, +1} for decision interval k
    const double t = k * tau;
    const double ref = 0.8 * std::sin(2 * std::numbers::pi * 50 * t);
    const double phase = std::fmod(t * 5e3, 1.0);  // 5 kHz triangle in [-1, 1]
    const double tri = phase < 0.5 ? 4 * phase - 1 : 3 - 4 * phase;
    return ref > tri ? 1.0 : -1.0;
  };
  // Exact ZOH reference: x = [i_f, u_o, i_load].
  Eigen::Matrix<double, 4, 4> aug = Eigen::Matrix<double, 4, 4>::Zero();
  aug(0, 1) = -1 / Lf;
  aug(0, 3) = vdc / Lf;  // input column: u = T
  aug(1, 0) = 1 / Cf;
  aug(1, 2) = -1 / Cf;
  aug(2, 1) = 1 / Ll;
  aug(2, 2) = -Rl / Ll;
  const Eigen::Matrix<double, 4, 4> phi = (aug * tau).exp();
  Eigen::Vector3d x = Eigen::Vector3d::Zero();
  std::vector<double> ref_uo;
  for (int k = 0; k < intervals; ++k) {
    Eigen::Vector4d xa;
    xa << x, bridge(k);
    x = (phi * xa).head<3>();
    ref_uo.push_back(x[1]);
  }
  // Engine.
  Network net(dt);
  const NodeId uo = net.addNode("uo");
  auto* leg =
      net.add(std::make_unique<ControlledSource<1>>("leg", kG, std::array{uo}, s(0), s(Lf), dt));
  net.add(std::make_unique<Capacitor<1>>("cf", std::array{uo}, kG, s(Cf), dt));
  net.add(std::make_unique<RlBranch<1>>("load", std::array{uo}, kG, s(Rl), s(Ll), dt));
  Solver solver(net);
  const int per = static_cast<int>(std::llround(tau / dt));
  double err = 0.0, peak = 0.0;
  for (int k = 0; k < intervals; ++k) {
    leg->setEmf(s(bridge(k) * vdc));
    for (int j = 0; j < per; ++j) solver.step();
    err = std::max(err, std::abs(solver.voltage(uo) - ref_uo[k]));
    peak = std::max(peak, std::abs(ref_uo[k]));
  }
  return {err / peak};
}

TEST(Companion, SwitchedLcFilterMatchesExactZeroOrderHold) {
  const double e2 = runSwitchedLc(2e-6).rel_error;
  const double e1 = runSwitchedLc(1e-6).rel_error;
  const double e05 = runSwitchedLc(0.5e-6).rel_error;
  EXPECT_LE(e1, 1e-3);
  // Second order: halving dt divides the error by 4 (3.5 to 4.5 allows the higher-order terms).
  EXPECT_GT(e2 / e1, 3.5);
  EXPECT_LT(e2 / e1, 4.5);
  EXPECT_GT(e1 / e05, 3.5);
  EXPECT_LT(e1 / e05, 4.5);
}

// A lossless LC ladder fed by a source behind L. The trapezoidal rule is the implicit midpoint
// rule for a linear system, which conserves quadratic energy exactly, and the energy a held
// source delivers over a step is E (i0 + i1)/2 dt exactly. So stored energy equals delivered
// energy to rounding, while driven and over 2000 free cycles afterwards. The bound, 1e-9
// relative, is rounding accumulated over 2e4 (2e6) steps; any O(dt) defect in the companion
// models would show as ~w dt ~ 1e-3.
TEST(Companion, LosslessLcNetworkConservesEnergy) {
  const double dt = 1e-6;
  Network net(dt);
  const NodeId n1 = net.addNode("n1"), n2 = net.addNode("n2");
  auto* src =
      net.add(std::make_unique<ControlledSource<1>>("src", kG, std::array{n1}, s(0), s(1e-3), dt));
  net.add(std::make_unique<Capacitor<1>>("c1", std::array{n1}, kG, s(20e-6), dt));
  net.add(std::make_unique<RlBranch<1>>("l2", std::array{n1}, std::array{n2}, s(0), s(2e-3), dt));
  net.add(std::make_unique<Capacitor<1>>("c2", std::array{n2}, kG, s(10e-6), dt));
  SolverOptions pure_trapezoidal;
  pure_trapezoidal.damp_discontinuities = false;
  Solver solver(net, pure_trapezoidal);
  auto stored = [&] {
    double w = 0;
    for (const auto& e : net.elements()) w += e->storedEnergy();
    return w;
  };
  double delivered = 0.0;
  for (int k = 0; k < 20000; ++k) {  // driven for 20 ms
    const double e = 100.0 * std::sin(2 * std::numbers::pi * 300 * k * dt);
    src->setEmf(s(e));
    const double i0 = src->current()[0];
    solver.step();
    delivered += e * 0.5 * (i0 + src->current()[0]) * dt;
  }
  const double w_driven = stored();
  EXPECT_GT(w_driven, 1e-3);
  EXPECT_NEAR(w_driven, delivered, 1e-9 * delivered);
  src->setEmf(s(0));
  for (int k = 0; k < 2000000; ++k) solver.step();  // 2 s, ~2000 cycles of the slow mode
  EXPECT_NEAR(stored(), w_driven, 1e-9 * w_driven);
}

}  // namespace
}  // namespace mg::net
