#include "inverters/pi_dq.h"

#include <cmath>
#include <numbers>

#include <gtest/gtest.h>

namespace mg::inv {
namespace {

constexpr double kPi = std::numbers::pi;

Eigen::Vector3d balanced(double amp, double th) {
  return amp *
         Eigen::Vector3d(std::sin(th), std::sin(th - 2 * kPi / 3), std::sin(th + 2 * kPi / 3));
}

TEST(PiDq, ParkOfTheReferenceIsItsAmplitude) {
  const double th = 0.7;
  const DqPair x = park(balanced(155.0, th), std::sin(th), std::cos(th));
  EXPECT_NEAR(x.d, 155.0, 1e-9);
  EXPECT_NEAR(x.q, 0.0, 1e-9);
  const Eigen::Vector3d back = inversePark(DqPair{3.0, -2.0}, std::sin(th), std::cos(th));
  const DqPair again = park(back, std::sin(th), std::cos(th));
  EXPECT_NEAR(again.d, 3.0, 1e-12);
  EXPECT_NEAR(again.q, -2.0, 1e-12);
}

// At the operating point (u_o = reference, i_f = i_o + C du/dt, zero integrators) the loops
// output the feed-forward bridge voltage u_o + j w L_f i_f: the voltage the filter needs.
TEST(PiDq, FeedForwardGivesTheSteadyBridgeVoltage) {
  const FilterParams f;
  const PiDqCoeffs c = makePiDqCoeffs(PiLoopParams{}, f, CurrentLimitParams{}, 290.0, 10e-6);
  PiDqState st;
  const double w = 2 * kPi * 50, th = 0.4, amp = 155.0;
  PiDqInputs x;
  x.u_o_V = balanced(amp, th);
  x.i_o_A = balanced(20.0, th - 0.3);
  // i_f = i_o + C du/dt = i_o + w C A cos(theta)
  x.i_f_A = x.i_o_A + balanced(w * f.c_f_F * amp, th + kPi / 2);
  x.amplitude_V = amp;
  x.sin_theta = std::sin(th);
  x.cos_theta = std::cos(th);
  x.omega_rad_s = w;
  x.v_dc_V = 290.0;
  const Eigen::Vector3d m = step(c, st, x);
  // u_o + L_f di_f/dt, each sinusoid's derivative a quarter period ahead
  const Eigen::Vector3d e_expected =
      x.u_o_V +
      f.l_f_H * w * (balanced(20.0, th - 0.3 + kPi / 2) + balanced(w * f.c_f_F * amp, th + kPi));
  EXPECT_NEAR((m * 290.0 - e_expected).cwiseAbs().maxCoeff(), 0.0, 1e-6);
}

// The current reference is clamped to i_peak: with a huge voltage error the bridge voltage is
// what drives i_f towards i_peak, not beyond.
TEST(PiDq, CurrentReferenceClamp) {
  const FilterParams f;
  CurrentLimitParams lim;
  lim.i_peak_A = 30.0;
  PiLoopParams p;
  p.kp_i_V_per_A = 1.0;
  p.ki_i_V_per_As = 0.0;
  p.feed_forward = false;
  p.decoupling = false;
  const PiDqCoeffs c = makePiDqCoeffs(p, f, lim, 290.0, 10e-6);
  PiDqState st;
  PiDqInputs x;
  x.u_o_V.setZero();
  x.i_f_A.setZero();
  x.i_o_A.setZero();
  x.amplitude_V = 1e4;  // error 1e4 V: unclamped i* = 8294 A
  x.sin_theta = 0.0;
  x.cos_theta = 1.0;
  x.omega_rad_s = 314.16;
  x.v_dc_V = 1.0;
  const Eigen::Vector3d v = step(c, st, x);  // = kp_i * i* with kp_i = 1, v_dc = 1
  const DqPair vd = park(v, 0.0, 1.0);
  EXPECT_NEAR(std::hypot(vd.d, vd.q), 30.0, 1e-9);
}

// The feed-forward gain F scales the i_o feed-forward into the current reference only (Pogaku
// et al.'s F, 0.75 in the published benchmarks): with the voltage PI and decoupling off, u_o = 0
// and i_f = 0, the current loop (kp_i = 1 V/A, v_dc = 1) outputs v = F i_o exactly, in d and q;
// without feed_forward F is ignored (v = 0). The u_o feed-forward is tested at F = 0.75 too:
// with u_o = the reference and i_o = 0 the output is u_o whatever F.
TEST(PiDq, FeedForwardGainScalesTheOutputCurrentFeedForward) {
  const FilterParams f;
  for (const bool on : {true, false}) {
    for (const double gain : {1.0, 0.75, 0.0}) {
      PiLoopParams p;
      p.kp_v_A_per_V = 0.0;
      p.ki_v_A_per_Vs = 0.0;
      p.kp_i_V_per_A = 1.0;
      p.ki_i_V_per_As = 0.0;
      p.decoupling = false;
      p.feed_forward = on;
      p.feed_forward_gain = gain;
      const PiDqCoeffs c = makePiDqCoeffs(p, f, CurrentLimitParams{}, 290.0, 10e-6);
      const double th = 0.9;
      PiDqInputs x;
      x.u_o_V.setZero();
      x.i_f_A.setZero();
      x.i_o_A = balanced(20.0, th - 0.3);  // dq (20 cos 0.3, -20 sin 0.3)
      x.amplitude_V = 0.0;
      x.sin_theta = std::sin(th);
      x.cos_theta = std::cos(th);
      x.omega_rad_s = 314.16;
      x.v_dc_V = 1.0;
      PiDqState st;
      const DqPair v = park(step(c, st, x), x.sin_theta, x.cos_theta);
      const double k = on ? gain : 0.0;
      EXPECT_NEAR(v.d, k * 20.0 * std::cos(0.3), 1e-12) << on << " " << gain;
      EXPECT_NEAR(v.q, -k * 20.0 * std::sin(0.3), 1e-12) << on << " " << gain;
      // u_o feed-forward: the bridge voltage is u_o (i_o = 0, u_o = reference: no error)
      x.i_o_A.setZero();
      x.u_o_V = balanced(155.0, th);
      x.amplitude_V = 155.0;
      PiDqState st2;
      const DqPair vu = park(step(c, st2, x), x.sin_theta, x.cos_theta);
      EXPECT_NEAR(vu.d, on ? 155.0 : 0.0, 1e-9) << on << " " << gain;
    }
  }
}

// F outside [0, 1] (or not finite) is a validation error naming the field.
TEST(PiDq, FeedForwardGainValidated) {
  for (const double bad : {-0.1, 1.5, std::nan("")}) {
    InverterParams p;
    p.name = "inv1";
    p.pi.feed_forward_gain = bad;
    ProblemList problems;
    validate(p.pi, p.name, problems);
    ASSERT_EQ(problems.items().size(), 1u) << bad;
    EXPECT_NE(problems.items().front().find("pi.feed_forward_gain"), std::string::npos);
  }
  ProblemList ok;
  PiLoopParams p;
  p.feed_forward_gain = 0.75;
  validate(p, "inv1", ok);
  EXPECT_TRUE(ok.empty());
}

}  // namespace
}  // namespace mg::inv
