// The paper's claims (seed/, sections II-III; DESIGN.md section 1) as checked properties of the
// whole inverter on the network engine: one SMC/SSMC inverter (Table I) on a bus with its load.
// The load is the paper's single-phase 1600 W + 800 var per phase (4.8 kW + 2.4 kvar three-phase;
// S = 1.79 kVA per phase within S_n = 2 kVA).
#include <cmath>
#include <complex>
#include <numbers>
#include <vector>

#include <gtest/gtest.h>

#include "inverters/inverter_bank.h"
#include "tests/inverters/rig.h"

namespace mg::inv {
namespace {

using test::Rig;
using test::RigOptions;
using test::Trace;

constexpr double kPi = std::numbers::pi;

// Line-frequency error of each window: amplitude of the 50 Hz DFT component of e = u_o - u_d
// (phase a, over whole cycles).
struct AsymmetryResult {
  double e50_before = 0, e50_during = 0, e50_after = 0;  // [V]
};

// The simulated scenario of the paper (figs. 4-7): reference 100 % -> 50 % at 0.2 s together with
// v_dc 400 -> 250 V, back to 100 % at 0.3 s. Windows: [0.1, 0.2), [0.22, 0.3), [0.32, 0.4).
AsymmetryResult asymmetryScenario(ControllerKind c, double t_di_s, double sat_limit_h = 5.0) {
  InverterParams p;
  p.controller = c;
  p.sampling.t_di_s = t_di_s;
  p.ssmc.sat_limit_h = sat_limit_h;
  p.dc.v_dc_V = 400.0;
  Rig rig({p});
  rig.net->schedule(0.2, "half", [&](double) {
    rig.bank->setMagnitude(0, 55.0);
    rig.bank->setDcVoltage(0, 250.0);
  });
  rig.net->schedule(0.3, "full", [&](double) { rig.bank->setMagnitude(0, 110.0); });
  Trace before(0.1, 0.2), during(0.22, 0.3), after(0.32, 0.4);
  const double* e = rig.sig(Signal::kE, 0);
  rig.runUntil(0.4, [&](double t) {
    before.take(t, *e);
    during.take(t, *e);
    after.take(t, *e);
  });
  return {std::abs(before.phasor(50)), std::abs(during.phasor(50)), std::abs(after.phasor(50))};
}

// SSMC removes most of the line-frequency error of SMC (at least 80 %, in every window) at both
// decision intervals, and the smaller t_di lowers it (SMC: by at least half).
TEST(PaperClaims, SsmcRemovesTheLineFrequencyErrorAtBothDecisionIntervals) {
  AsymmetryResult r[2][2];  // [t_di 10 us, 2 us][SMC, SSMC]
  const double t_dis[2] = {10e-6, 2e-6};
  for (int i = 0; i < 2; ++i) {
    r[i][0] = asymmetryScenario(ControllerKind::kSmc, t_dis[i]);
    r[i][1] = asymmetryScenario(ControllerKind::kSsmc, t_dis[i]);
    std::printf("t_di %2.0f us: e50 SMC %.3f / %.3f / %.3f V, SSMC %.4f / %.4f / %.4f V\n",
                t_dis[i] * 1e6, r[i][0].e50_before, r[i][0].e50_during, r[i][0].e50_after,
                r[i][1].e50_before, r[i][1].e50_during, r[i][1].e50_after);
    EXPECT_LT(r[i][1].e50_before, 0.2 * r[i][0].e50_before);
    EXPECT_LT(r[i][1].e50_during, 0.2 * r[i][0].e50_during);
    EXPECT_LT(r[i][1].e50_after, 0.2 * r[i][0].e50_after);
  }
  for (int c = 0; c < 2; ++c) {
    const double factor = c == 0 ? 0.5 : 1.0;
    EXPECT_LT(r[1][c].e50_before, factor * r[0][c].e50_before) << c;
    EXPECT_LT(r[1][c].e50_during, factor * r[0][c].e50_during) << c;
    EXPECT_LT(r[1][c].e50_after, factor * r[0][c].e50_after) << c;
  }
}

// The saturation limit of SSMC (in units of h): the compensator sees the bias through the clip's
// describing gain, so a limit below the amplitude s oscillates with (about h + (v_dc + |u_o|)
// t_di/(L_f C_f), 3 h at 400 V and 10 us) leaves part of the error; from 5 h on the clip is
// inactive in steady state and the notch is complete. The default (5 h) is the smallest such.
TEST(PaperClaims, SsmcSaturationLimitStudy) {
  const double limits[] = {1.0, 2.0, 5.0, 10.0};
  double e50[2][4];
  const double t_dis[2] = {10e-6, 2e-6};
  for (int i = 0; i < 2; ++i) {
    for (int k = 0; k < 4; ++k) {
      const AsymmetryResult r = asymmetryScenario(ControllerKind::kSsmc, t_dis[i], limits[k]);
      e50[i][k] = r.e50_before;
      std::printf("t_di %2.0f us, sat %4.1f h: e50 %.4f / %.4f / %.4f V\n", t_dis[i] * 1e6,
                  limits[k], r.e50_before, r.e50_during, r.e50_after);
    }
    EXPECT_GT(e50[i][0], 5.0 * e50[i][2]) << t_dis[i];  // 1 h clips: a shallow notch
    EXPECT_GT(e50[i][0], e50[i][1]) << t_dis[i];
    EXPECT_NEAR(e50[i][3], e50[i][2], 0.1 * e50[i][2] + 1e-3) << t_dis[i];  // 10 h adds nothing
  }
  EXPECT_EQ(InverterParams{}.ssmc.sat_limit_h, 5.0);
}

// Case 1: v_dc swept 150 -> 400 V (plateaus, one ramp). Inside the precision region (200..400 V,
// above predictedMinVdc = 183.3 V) |e| stays within 8 V and the monitored margin is positive;
// at 150 V the output distorts (|e| grows well beyond 8 V, by more than 4x the worst inside) and
// the margin goes negative around the peaks (samples outside the region are counted).
TEST(PaperClaims, Case1DcSweepPrecisionRegion) {
  InverterParams p;  // SSMC, t_di 10 us
  Rig rig({p});
  EXPECT_GT(rig.bank->predictedMinVdc(0), 150.0);
  EXPECT_LT(rig.bank->predictedMinVdc(0), 200.0);
  const double levels[] = {150.0, 200.0, 250.0, 300.0, 400.0};
  const double plateau = 0.06, settle = 0.02;
  rig.bank->setDcVoltage(0, levels[0]);
  for (int i = 1; i < 5; ++i) {
    const double v = levels[i];
    // 150 -> 200 V as a 10 ms ramp, the others as steps.
    if (i == 1) {
      rig.bank->rampDcVoltage(0, v, i * plateau - 0.01, 0.01);
    } else {
      rig.net->schedule(i * plateau, "vdc", [&rig, v](double) { rig.bank->setDcVoltage(0, v); });
    }
  }
  double e_max[5] = {}, margin_min[5], margin_max[5];
  std::int64_t outside_from[5] = {}, outside_to[5] = {};
  for (int i = 0; i < 5; ++i) margin_min[i] = 1e9, margin_max[i] = -1e9;
  auto outside = [&] {
    std::int64_t n = 0;
    for (int k = 0; k < 3; ++k) n += rig.bank->samplesOutsideRegion(0, k);
    return n;
  };
  rig.runUntil(5 * plateau, [&](double t) {
    const int i = std::min(4, static_cast<int>(t / plateau));
    if (t - i * plateau < settle) {
      outside_from[i] = outside();
      return;
    }
    outside_to[i] = outside();
    for (int k = 0; k < 3; ++k) {
      e_max[i] = std::max(e_max[i], std::abs(*rig.sig(Signal::kE, k)));
      margin_min[i] = std::min(margin_min[i], *rig.sig(Signal::kMargin, k));
      margin_max[i] = std::max(margin_max[i], *rig.sig(Signal::kMargin, k));
    }
  });
  double inside = 0.0;
  for (int i = 0; i < 5; ++i) {
    const std::int64_t out = outside_to[i] - outside_from[i];
    std::printf("v_dc %3.0f V: max|e| %6.2f V, margin %7.2f .. %7.2f V, %lld samples outside\n",
                levels[i], e_max[i], margin_min[i], margin_max[i], static_cast<long long>(out));
    if (i > 0) {
      EXPECT_LT(e_max[i], 8.0) << levels[i];
      EXPECT_GT(margin_min[i], 0.0) << levels[i];
      EXPECT_EQ(out, 0) << levels[i];
      inside = std::max(inside, e_max[i]);
    }
  }
  EXPECT_GT(e_max[0], 8.0);
  EXPECT_GT(e_max[0], 4.0 * inside);
  EXPECT_LT(margin_min[0], 0.0);
  EXPECT_GT(outside_to[0] - outside_from[0], 0);
}

// Case 2: a 90 degree phase jump with a 50 % magnitude drop, then recovery to 100 %: |e| is back
// within 8 V (and stays there) well under 1 ms after each step, on every phase.
TEST(PaperClaims, Case2PhaseJumpSettlesWithinAMillisecond) {
  for (ControllerKind c : {ControllerKind::kSsmc, ControllerKind::kSmc}) {
    InverterParams p;
    p.controller = c;
    Rig rig({p});
    const double t_jump = 0.06, t_back = 0.09, t_end = 0.12;
    rig.net->schedule(t_jump, "jump", [&](double) {
      rig.bank->setMagnitude(0, 55.0);
      rig.bank->setPhase(0, kPi / 2);
    });
    rig.net->schedule(t_back, "back", [&](double) { rig.bank->setMagnitude(0, 110.0); });
    double last_out_jump = t_jump, last_out_back = t_back, peak = 0.0;
    rig.runUntil(t_end, [&](double t) {
      for (int k = 0; k < 3; ++k) {
        const double e = std::abs(*rig.sig(Signal::kE, k));
        if (t > t_jump && t < t_back) {
          peak = std::max(peak, e);
          if (e > 8.0) last_out_jump = t;
        }
        if (t > t_back && e > 8.0) last_out_back = t;
      }
    });
    const double settle_jump = last_out_jump - t_jump, settle_back = last_out_back - t_back;
    std::printf("%s: |e| peak %.0f V, within 8 V after %.0f us (jump), %.0f us (recovery)\n",
                toString(c), peak, settle_jump * 1e6, settle_back * 1e6);
    EXPECT_GT(peak, 100.0);  // the step is large: the reference moves by up to 171 V
    EXPECT_LT(settle_jump, 1e-3) << toString(c);
    EXPECT_LT(settle_back, 1e-3) << toString(c);
  }
}

// Case 3: a 1.8 kVA load step on and off (the experiment's 1667.1 W + 795.4 var per phase, on top
// of the rated load): the instantaneous error stays within +/- 8 V throughout, SSMC, and its
// fundamental does not move (0.1 V); DM (open loop, the paper's comparison) leaves the band in the
// transient (the LC resonance the step excites, damped only by the load) and its fundamental
// drops with the load current (by more than 0.5 V).
TEST(PaperClaims, Case3LoadStepStaysWithin8V) {
  double e_max_ssmc = 0.0;
  for (ControllerKind c : {ControllerKind::kSsmc, ControllerKind::kDm}) {
    InverterParams p;
    p.controller = c;
    Rig rig({p});
    double e_max = 0.0;
    rig.net->addBus("bus2");
    net::SwitchParams sp;
    sp.closed = false;
    auto* brk = rig.net->addBreaker("brk", "bus1", "bus2", sp);
    net::LoadParams lp;
    lp.p_W = 3 * 1667.1;
    lp.q_var = 3 * 795.4;
    lp.v_ll_rms_V = 110.0 * std::sqrt(3.0);
    rig.net->addLoad("step", "bus2", lp);
    rig.net->schedule(0.06, "on", [brk](double) { brk->command(true); });
    rig.net->schedule(0.1, "off", [brk](double) { brk->command(false); });
    Trace before(0.02, 0.06), during(0.08, 0.1);
    rig.runUntil(0.14, [&](double t) {
      before.take(t, *rig.sig(Signal::kUo, 0));
      during.take(t, *rig.sig(Signal::kUo, 0));
      if (t > 0.02)
        for (int k = 0; k < 3; ++k) e_max = std::max(e_max, std::abs(*rig.sig(Signal::kE, k)));
    });
    const double drop = std::abs(before.phasor(50)) - std::abs(during.phasor(50));
    std::printf("%s: load step, max|e| %.2f V, fundamental drop %.2f V\n", toString(c), e_max,
                drop);
    if (c == ControllerKind::kSsmc) {
      EXPECT_LT(e_max, 8.0);
      EXPECT_LT(std::abs(drop), 0.1);
      e_max_ssmc = e_max;
    } else {
      EXPECT_GT(e_max, 8.0);
      EXPECT_GT(e_max, 2.0 * e_max_ssmc);
      EXPECT_GT(drop, 0.5);
    }
  }
}

// The delay effect (paper, section II-B): a one-sample computation delay makes the switching of
// s more asymmetric, so SMC's line-frequency error grows (by at least 30 %; measured 3.0 -> 5.3 V
// at 290 V, t_di 10 us); SSMC still removes it (below a tenth of SMC's) and stays within 8 V.
TEST(PaperClaims, ComputationDelayAsymmetryIsCompensatedBySsmc) {
  double e50[2][2], e_max_ssmc_delayed = 0.0;
  for (int c = 0; c < 2; ++c) {
    for (int d = 0; d < 2; ++d) {
      InverterParams p;
      p.controller = c == 0 ? ControllerKind::kSmc : ControllerKind::kSsmc;
      p.sampling.delay_samples = d;
      Rig rig({p});
      Trace e(0.06, 0.1);
      rig.runUntil(0.1, [&](double t) {
        e.take(t, *rig.sig(Signal::kE, 0));
        if (c == 1 && d == 1 && t > 0.06)
          for (int k = 0; k < 3; ++k)
            e_max_ssmc_delayed = std::max(e_max_ssmc_delayed, std::abs(*rig.sig(Signal::kE, k)));
      });
      e50[c][d] = std::abs(e.phasor(50.0));
    }
  }
  std::printf("e50 SMC %.3f -> %.3f V with one-sample delay, SSMC %.4f -> %.4f V\n", e50[0][0],
              e50[0][1], e50[1][0], e50[1][1]);
  EXPECT_GT(e50[0][1], 1.3 * e50[0][0]);
  EXPECT_LT(e50[1][1], 0.1 * e50[0][1]);
  EXPECT_LT(e_max_ssmc_delayed, 8.0);
}

}  // namespace
}  // namespace mg::inv
