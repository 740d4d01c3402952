// Mechanics of the OuterLoops element: timing, ordering, validation, bumpless mode changes,
// allocation-free steps and results independent of the number of threads.
#include "sync/outer_loops.h"

#include <cmath>
#include <cstring>
#include <vector>

#include <gtest/gtest.h>

#include "core/error.h"
#include "tests/support/alloc_counter.h"
#include "tests/sync/microgrid_rig.h"

namespace mg::sync {
namespace {

using test::MicrogridRig;
using test::TargetKind;

constexpr double kVll = 110.0 * 1.7320508075688772;

// n ideal inverters, each through its own line (R, L growing with k) to one load bus.
void buildStar(MicrogridRig& rig, int n, double load_W) {
  net::Network& net = rig.net();
  net.addBus("load");
  for (int k = 0; k < n; ++k) {
    const std::string b = "b" + std::to_string(k);
    net.addBus(b);
    net::LineParams lp;
    lp.r1_ohm = 0.1 * (1.0 + 0.01 * k);
    lp.l1_H = 2e-3 * (1.0 + 0.02 * k);
    net.addLine("line" + std::to_string(k), b, "load", lp);
    rig.addInverter("inv" + std::to_string(k), b, 110.0, 50.0, 0.01 * k);
  }
  net::LoadParams ld;
  ld.p_W = load_W, ld.q_var = 0.25 * load_W, ld.v_ll_rms_V = kVll;
  ld.arrangement = net::LoadArrangement::kSeries;
  net.addLoad("load", "load", ld);
}

std::vector<OuterLoopParams> units(int n, OuterMode mode = OuterMode::kDroop) {
  std::vector<OuterLoopParams> u(n);
  for (int k = 0; k < n; ++k) {
    u[k].inverter = k;
    u[k].mode = k % 3 == 2 ? OuterMode::kVsm : mode;
    u[k].theta0_rad = 0.01 * k;
  }
  return u;
}

// 64 inverters (the parallel branch: kParallelMinUnits) with droop and VSM units: every command
// and node voltage after 0.03 s is bit-identical on one thread and on two.
TEST(OuterLoops, BitIdenticalForAnyThreadCount) {
  ASSERT_GE(64, OuterLoops::kParallelMinUnits);
  auto run = [](int threads) {
    MicrogridRig rig(TargetKind::kIdealSource, 20e-6);
    rig.threads = threads;
    buildStar(rig, 64, 64 * 1000.0);
    OuterLoopsParams op;
    op.secondary_enabled = true;
    OuterLoops& loops = rig.addOuterLoops(op, units(64));
    rig.runUntil(0.03);
    std::vector<double> out;
    for (int k = 0; k < 64; ++k) {
      const VoltageCommand& c = loops.command(k);
      out.insert(out.end(), {c.e_V, c.w_rad_s, c.theta_rad, *loops.signal(k, OuterSignal::kP)});
    }
    for (int n = 0; n < rig.net().nodeCount(); ++n) out.push_back(rig.solver().voltage(n));
    return out;
  };
  const std::vector<double> one = run(1), two = run(2);
  ASSERT_EQ(one.size(), two.size());
  EXPECT_EQ(std::memcmp(one.data(), two.data(), one.size() * sizeof(double)), 0);
}

// Its signals are written in beginStep only, after a fused phase's join: a phase sampler may read
// them on any chunk (net::PhaseSampler), and nothing else is claimed.
TEST(OuterLoops, SignalsAreNotWrittenInsideAFusedPhase) {
  MicrogridRig rig(TargetKind::kIdealSource, 20e-6);
  buildStar(rig, 3, 3000.0);
  OuterLoops& loops = rig.addOuterLoops(OuterLoopsParams{}, units(3));
  for (int k = 0; k < 3; ++k)
    for (int s = 0; s < static_cast<int>(OuterSignal::kCount); ++s)
      EXPECT_EQ(loops.chunkWriting(loops.signal(k, static_cast<OuterSignal>(s)), 2),
                net::Element::kNotWrittenInPhase);
  EXPECT_EQ(loops.chunkWriting(loops.pccSignal(PccSignal{}), 2), net::Element::kNotWrittenInPhase);
  const double elsewhere = 0.0;
  EXPECT_EQ(loops.chunkWriting(&elsewhere, 2), net::Element::kNotMine);
}

TEST(OuterLoops, StepsDoNotAllocate) {
  MicrogridRig rig(TargetKind::kIdealSource, 20e-6);
  buildStar(rig, 3, 3000.0);
  OuterLoopsParams op;
  op.secondary_enabled = true;
  rig.addOuterLoops(op, units(3));
  rig.runUntil(0.01);
  const auto before = mg::test::allocationCount();
  rig.runUntil(0.05);
  EXPECT_EQ(mg::test::allocationCount() - before, 0);
}

// The reference reaches the target at every outer sample and nowhere else; before the first
// sample (offset 2 steps) the initial reference already reaches theta0 at that sample.
TEST(OuterLoops, RunsAtItsRateWithOffsetAndInitialReference) {
  MicrogridRig rig(TargetKind::kIdealSource, 20e-6);
  buildStar(rig, 1, 1000.0);
  OuterLoopsParams op;
  op.ts_s = 100e-6;
  op.offset_steps = 2;
  std::vector<OuterLoopParams> u = units(1);
  u[0].theta0_rad = 0.7;
  OuterLoops& loops = rig.addOuterLoops(op, u);
  EXPECT_EQ(loops.rate().every, 5);
  EXPECT_EQ(loops.rate().offset, 2);
  rig.start();
  rig.solver().step();
  rig.solver().step();  // the state at t = 2 dt: the first sample comes with the next step
  const double theta_before = *loops.signal(0, OuterSignal::kTheta);
  EXPECT_EQ(theta_before, 0.0);  // not sampled yet
  rig.solver().step();
  EXPECT_EQ(*loops.signal(0, OuterSignal::kTheta), 0.7);
  for (int k = 0; k < 4; ++k) {
    const double th = *loops.signal(0, OuterSignal::kTheta);
    rig.solver().step();
    EXPECT_EQ(*loops.signal(0, OuterSignal::kTheta), th) << "sampled off its rate";
  }
  rig.solver().step();
  EXPECT_NE(*loops.signal(0, OuterSignal::kTheta), 0.7);
}

TEST(OuterLoops, RejectsAPeriodThatIsNotAMultipleOfTheStep) {
  MicrogridRig rig(TargetKind::kIdealSource, 30e-6);
  buildStar(rig, 1, 1000.0);
  OuterLoopsParams op;
  op.ts_s = 100e-6;
  try {
    rig.addOuterLoops(op, units(1));
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()),
              "task 'outer': period 1e-04 s is not a whole multiple of the network step dt = "
              "3e-05 s; nearest valid periods: 9e-05 s or 0.00012 s");
  }
}

TEST(OuterLoops, ValidationNamesTheUnitAndListsEveryProblem) {
  MicrogridRig rig(TargetKind::kIdealSource, 20e-6);
  buildStar(rig, 2, 1000.0);
  std::vector<OuterLoopParams> u = units(2);
  OuterLoops& loops = rig.addOuterLoops(OuterLoopsParams{}, {u[0]});
  OuterLoopParams bad = u[0];  // inverter 0 is taken
  bad.droop.p_droop_pct = -2.0;
  bad.vsm.inertia_H_s = 0.0;
  bad.meter.cutoff_Hz = 0.0;
  try {
    loops.add(bad);
    FAIL();
  } catch (const InputError& e) {
    const auto& p = e.problems();
    // A droop unit: the VSM's inertia is not its parameter, so it is not a problem.
    ASSERT_EQ(p.size(), 3u) << e.what();
    EXPECT_EQ(p[0], "outer loop of 'inv0': the inverter already has an outer loop (unit 0)");
    EXPECT_EQ(p[1],
              "outer loop of 'inv0': PowerMeterParams.cutoff_Hz = 0 is invalid: must be "
              "finite and > 0");
    EXPECT_EQ(p[2],
              "outer loop of 'inv0': DroopParams.p_droop_pct = -2 is invalid: must be "
              "finite and >= 0");
  }
  bad = u[1];
  bad.inverter = 7;
  EXPECT_THROW(loops.add(bad), InputError);
}

// Only the parameters of the mode in use are checked when a unit is added; switching to another
// mode checks that mode's.
TEST(OuterLoops, ParametersOfTheModeInUseAreCheckedAndSetModeChecksTheNewOnes) {
  MicrogridRig rig(TargetKind::kIdealSource, 20e-6);
  buildStar(rig, 2, 1000.0);
  std::vector<OuterLoopParams> u = units(2);
  u[0].vsm.inertia_H_s = 0.0;  // not used by a droop unit
  OuterLoops& loops = rig.addOuterLoops(OuterLoopsParams{}, {u[0]});
  try {
    loops.setMode(0, OuterMode::kVsm);
    FAIL() << "switched to a VSM with zero inertia";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()),
              "VsmParams.inertia_H_s = 0 is invalid: must be finite and > 0");
  }
  EXPECT_EQ(loops.mode(0), OuterMode::kDroop);
  loops.setMode(0, OuterMode::kIsochronous);
  EXPECT_EQ(loops.mode(0), OuterMode::kIsochronous);
  u[1].mode = OuterMode::kVsm;
  u[1].vsm.inertia_H_s = 0.0;
  EXPECT_THROW(loops.add(u[1]), InputError);
}

// Mode changes keep the reference angle continuous: at every sample theta[n] = theta[n-1] +
// w[n-1] Ts, across droop -> VSM -> isochronous -> droop.
TEST(OuterLoops, ModeChangesAreBumplessInAngle) {
  MicrogridRig rig(TargetKind::kIdealSource, 20e-6);
  buildStar(rig, 1, 1500.0);
  OuterLoops& loops = rig.addOuterLoops(OuterLoopsParams{}, units(1));
  net::Network& net = rig.net();
  net.schedule(0.1, "vsm", [&](double) { loops.setMode(0, OuterMode::kVsm); });
  net.schedule(0.2, "iso", [&](double) { loops.setMode(0, OuterMode::kIsochronous); });
  net.schedule(0.3, "droop", [&](double) { loops.setMode(0, OuterMode::kDroop); });
  const std::int64_t every = loops.rate().every;
  const double ts = 100e-6;
  double worst = 0.0, theta_prev = 0.0, w_prev = 0.0;
  bool have = false;
  rig.runUntil(0.4, [&](double) {
    if (rig.solver().clock().step % every != 1) return;
    const VoltageCommand& c = loops.command(0);
    if (have) worst = std::max(worst, std::abs(wrapToPi(c.theta_rad - theta_prev - w_prev * ts)));
    theta_prev = c.theta_rad;
    w_prev = c.w_rad_s;
    have = true;
  });
  EXPECT_LT(worst, 1e-12);
  EXPECT_EQ(loops.mode(0), OuterMode::kDroop);
}

TEST(OuterLoops, MustPrecedeTheInverterBank) {
  net::Network net(10e-6);
  net.addBus("b");
  inv::InverterParams ip;
  ip.name = "inv1";
  ip.bus = "b";
  ip.fidelity = inv::Fidelity::kIdeal;
  auto bank = std::make_unique<inv::InverterBank>(net, 10e-6);
  bank->add(ip);
  InverterBankTarget target(*bank);
  auto loops = std::make_unique<OuterLoops>("outer", target, 10e-6, OuterLoopsParams{});
  loops->add(OuterLoopParams{});
  net.add(std::move(bank));
  OuterLoops* l = net.add(std::move(loops));
  try {
    l->checkOrder(net);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()),
              "outer loops 'outer' are added to the network after 'inverters', which samples "
              "their reference in the same step: add the outer loops first "
              "(sync/outer_loops.h, ordering rule)");
  }
}

}  // namespace
}  // namespace mg::sync
