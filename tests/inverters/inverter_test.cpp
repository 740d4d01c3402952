#include "inverters/inverter.h"

#include <gtest/gtest.h>

namespace mg::inv {
namespace {

std::vector<std::string> problemsOf(const InverterParams& p, double dt_s) {
  ProblemList problems;
  validate(p, dt_s, problems);
  return problems.items();
}

TEST(InverterParams, DefaultsAreTableIAndValidate) {
  const InverterParams p;
  EXPECT_TRUE(problemsOf(p, 1e-6).empty());
  EXPECT_EQ(p.filter.l_f_H, 0.3e-3);
  EXPECT_EQ(p.filter.c_f_F, 330e-6);
  EXPECT_EQ(p.reference.v_rms_V, 110.0);
  EXPECT_EQ(p.reference.f_Hz, 50.0);
  EXPECT_EQ(p.dc.v_nominal_V, 290.0);
  EXPECT_EQ(p.smc.lambda_per_s, 4480.0);
  EXPECT_EQ(p.smc.h_V_per_s, 20000.0);
  EXPECT_EQ(p.ssmc.w0_rad_per_s, 314.16);
  EXPECT_EQ(p.ssmc.zeta, 2.0);
  EXPECT_EQ(p.sampling.t_di_s, 10e-6);
}

// Every problem is listed, each naming the inverter and the field (messages pinned).
TEST(InverterParams, ValidationListsEveryProblemWithItsField) {
  InverterParams p;
  p.name = "inv7";
  p.filter.l_f_H = -1.0;
  p.smc.h_V_per_s = 0.0;
  p.sampling.delay_samples = 2;
  const auto items = problemsOf(p, 1e-6);
  ASSERT_EQ(items.size(), 3u);
  EXPECT_EQ(items[0], "inverter 'inv7': filter.l_f_H = -1 is invalid: must be > 0");
  EXPECT_EQ(items[1], "inverter 'inv7': smc.h_V_per_s = 0 is invalid: must be > 0");
  EXPECT_EQ(items[2], "inverter 'inv7': sampling.delay_samples = 2 is invalid: must be 0 or 1");
}

TEST(InverterParams, DecisionIntervalMustBeAMultipleOfDt) {
  InverterParams p;
  p.sampling.t_di_s = 2.4e-6;
  const auto items = problemsOf(p, 1e-6);
  ASSERT_EQ(items.size(), 1u);
  EXPECT_EQ(items[0],
            "inverter 'inv1': sampling.t_di_s = 2.4e-06 is invalid: must be a whole multiple of "
            "the network step dt = 1e-06 s (nearest: 2e-06 s)");
  p.sampling.t_di_s = 0.5e-6;
  EXPECT_EQ(problemsOf(p, 1e-6).size(), 1u);
  p.sampling.t_di_s = 4e-6;
  EXPECT_TRUE(problemsOf(p, 2e-6).empty());
}

// Checks that involve several structs and dt: each names the field to change and the bound.
TEST(InverterParams, CrossFieldChecks) {
  InverterParams p;
  p.fidelity = Fidelity::kAveraged;
  p.sampling.t_di_s = 100e-6;  // k_eq t_di = 2
  auto items = problemsOf(p, 1e-6);
  ASSERT_EQ(items.size(), 1u);
  EXPECT_NE(items[0].find("smc.k_eq_per_s = 20000 is invalid: must be <= 1 / t_di = 10000"),
            std::string::npos)
      << items[0];

  p = InverterParams{};
  p.controller = ControllerKind::kCm;
  p.pwm.regular_sampled = false;
  p.pwm.f_carrier_Hz = 100000.0;  // above 1 / (2 t_di) = 50 kHz
  items = problemsOf(p, 1e-6);
  ASSERT_EQ(items.size(), 1u);
  EXPECT_NE(
      items[0].find("pwm.f_carrier_Hz = 100000 is invalid: must be <= 1 / (2 t_di) = 50000 Hz"),
      std::string::npos)
      << items[0];

  p.pwm.f_carrier_Hz = 30000.0;  // half period 16.7 us, not a multiple of 10 us
  p.pwm.regular_sampled = true;
  items = problemsOf(p, 1e-6);
  ASSERT_EQ(items.size(), 1u);
  EXPECT_NE(items[0].find("whole multiple of t_di for regular sampling"), std::string::npos);

  p = InverterParams{};
  p.sampling.dead_time_s = 1.5e-6;  // SSMC decides on the step grid
  EXPECT_EQ(problemsOf(p, 1e-6).size(), 1u);
  p.sampling.dead_time_s = 10e-6;  // not below t_di
  EXPECT_EQ(problemsOf(p, 1e-6).size(), 1u);

  p = InverterParams{};
  p.sampling.t_di_s = 0.02;  // w0 t_di = 6.3 > pi
  items = problemsOf(p, 1e-3);
  ASSERT_EQ(items.size(), 1u);
  EXPECT_NE(items[0].find("ssmc.w0_rad_per_s = 314.16 is invalid: must be below Nyquist"),
            std::string::npos);
}

// Issue 12: the filter's companion impedances at dt against net::kMinImpedanceOhmPerVolt times
// the largest voltage (here v_dc = v_nominal = 290 V: 2.9e-8 ohm), the field named; the bound
// moves with the voltage.
TEST(InverterParams, FilterImpedancesTooSmallToResolveAreRefused) {
  InverterParams p;
  p.filter.l_f_H = 1.5e-14;  // 2 L / dt = 3e-8 ohm at dt = 1e-6
  EXPECT_TRUE(problemsOf(p, 1e-6).empty());
  p.filter.l_f_H = 1.4e-14;
  auto items = problemsOf(p, 1e-6);
  ASSERT_EQ(items.size(), 1u);
  EXPECT_EQ(items[0].rfind("inverter 'inv1': filter.l_f_H = 1.4e-14 is invalid: must be such that "
                           "the bridge branch's impedance at the network step, r_lf_ohm + 2 "
                           "l_f_H / dt = 2.8e-08 ohm is at least 2.9e-08 ohm",
                           0),
            0u)
      << items[0];
  p.filter.r_lf_ohm = 1e-3;  // the ESR counts
  EXPECT_TRUE(problemsOf(p, 1e-6).empty());
  p = InverterParams{};
  p.dc.v_dc_V = 1e6;       // the dc link sets the bound: 1e-4 ohm
  p.filter.c_f_F = 0.004;  // dt / (2 C) = 1.25e-4 ohm
  EXPECT_TRUE(problemsOf(p, 1e-6).empty());
  p.filter.c_f_F = 0.006;  // 8.3e-5 ohm
  items = problemsOf(p, 1e-6);
  ASSERT_EQ(items.size(), 1u);
  EXPECT_NE(items[0].find("filter.c_f_F = 0.006 is invalid"), std::string::npos) << items[0];
  p = InverterParams{};
  p.filter.l_coupling_H = 1e-20;
  items = problemsOf(p, 1e-6);
  ASSERT_EQ(items.size(), 1u);
  EXPECT_NE(items[0].find("filter.l_coupling_H = 1e-20 is invalid"), std::string::npos);
  // `ideal`: the reference behind kIdealSourceR_ohm, at most 1e-4 / (1e-10 sqrt 2) V rms.
  p = InverterParams{};
  p.fidelity = Fidelity::kIdeal;
  p.reference.v_rms_V = 7e5;
  EXPECT_TRUE(problemsOf(p, 1e-6).empty());
  p.reference.v_rms_V = 7.1e5;
  items = problemsOf(p, 1e-6);
  ASSERT_GE(items.size(), 1u);
  EXPECT_NE(items[0].find("reference.v_rms_V = 710000 is invalid: must be at most 707107 V for "
                          "fidelity IDEAL"),
            std::string::npos)
      << items[0];
}

// The bank counts a decision interval in int steps: at most 1e9.
TEST(InverterParams, DecisionIntervalOfAtMost1e9Steps) {
  InverterParams p;
  p.controller = ControllerKind::kSmc;
  p.sampling.t_di_s = 1e3;
  EXPECT_TRUE(problemsOf(p, 1e-6).empty());
  p.sampling.t_di_s = 1.1e3;
  const auto items = problemsOf(p, 1e-6);
  ASSERT_EQ(items.size(), 1u);
  EXPECT_EQ(items[0],
            "inverter 'inv1': sampling.t_di_s = 1100 is invalid: must be at most 1e+09 "
            "network steps (1000 s)");
  // A PWM controller's half carrier period likewise (its regular-sampled latch): at 1e-30 Hz it
  // was 5e35 steps, clamped to 2^30 by the bank while its PI loops used 5e29 s.
  p = InverterParams{};
  p.controller = ControllerKind::kPi;
  p.pwm.regular_sampled = false;
  p.pwm.f_carrier_Hz = 5e-4;  // half period 1e3 s = 1e9 steps
  EXPECT_TRUE(problemsOf(p, 1e-6).empty());
  p.pwm.f_carrier_Hz = 1e-30;
  const auto pwm = problemsOf(p, 1e-6);
  ASSERT_EQ(pwm.size(), 1u);
  EXPECT_EQ(pwm[0],
            "inverter 'inv1': pwm.f_carrier_Hz = 1e-30 is invalid: must be >= 1 / (2 * "
            "1e+09 dt) = 0.0005 Hz (a half carrier period of at most 1e+09 network steps)");
}

TEST(InverterParams, SignalNamesAndColumns) {
  EXPECT_EQ(signalColumn("inv1", Signal::kUo, 0), "inv1_uo_a_V");
  EXPECT_EQ(signalColumn("inv1", Signal::kS, 2), "inv1_s_c_V_per_s");
  EXPECT_EQ(signalColumn("inv1", Signal::kVdc, 1), "inv1_vdc_V");
  EXPECT_EQ(signalColumn("g", Signal::kQ, 0), "g_q_var");
  for (int k = 0; k < static_cast<int>(Signal::kCount); ++k) {
    const Signal s = static_cast<Signal>(k);
    EXPECT_EQ(signalFromName(signalName(s)), s);
  }
  try {
    signalFromName("vo");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()),
              "unknown inverter signal 'vo' (valid: uo, ud, e, if, io, s, serr, bridge, emf, "
              "margin, vdc, idc, p, q)");
  }
}

}  // namespace
}  // namespace mg::inv
