// The bank's lane kernels for SSE2 and for AVX2 (inverter_bank.h, LaneIsa): the same bits on
// banks whose runs are long enough for the vector loops (kSimdMinLanes), every kind of run, the
// limiter, dead time and hysteresis acting, trapezoidal and damping steps, one and two threads;
// and MICROGRID_SIMD's parsing. (The whole bank suite also runs under MICROGRID_SIMD=sse2, as
// `inverters.sse2.*`, tests/inverters/CMakeLists.txt.)
#include <bit>
#include <cstdint>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/error.h"
#include "inverters/inverter_bank.h"
#include "tests/inverters/rig.h"

namespace mg::inv {
namespace {

using test::Rig;
using test::RigOptions;

constexpr int kBlock = 9;  // inverters per run: 27 lanes, above kSimdMinLanes

// Six runs of kBlock inverters of one kind each (the bank groups consecutive inverters of one
// kind into a run): switching SSMC behind a coupling inductance with a current limit low enough
// to act at start-up and through the fault, averaged SMC on the bus with the limit, switching
// DM behind a resistive coupling with dead time, switching SSMC with dead time and a dc
// capacitor, ideal behind a coupling inductance, averaged PI.
std::vector<InverterParams> groupedInverters() {
  std::vector<InverterParams> ps;
  for (int block = 0; block < 6; ++block) {
    for (int m = 0; m < kBlock; ++m) {
      const int k = block * kBlock + m;
      InverterParams p;
      p.name = "inv" + std::to_string(k);
      p.reference.phase_rad = 1e-3 * k;
      switch (block) {
        case 0:
          p.controller = ControllerKind::kSsmc;
          p.filter.l_coupling_H = 1e-3 + 1e-5 * m;
          p.filter.r_coupling_ohm = 0.05;
          p.current_limit.i_peak_A = 25.0;
          break;
        case 1:
          p.controller = ControllerKind::kSmc;
          p.fidelity = Fidelity::kAveraged;
          p.current_limit.i_peak_A = 25.0;
          break;
        case 2:
          p.controller = ControllerKind::kDm;
          p.filter.r_coupling_ohm = 0.1;
          p.sampling.dead_time_s = 2e-6;
          break;
        case 3:
          p.controller = ControllerKind::kSsmc;
          p.sampling.dead_time_s = 2e-6;
          p.dc.kind = DcLinkKind::kCapacitor;
          break;
        case 4:
          p.fidelity = Fidelity::kIdeal;
          p.filter.l_coupling_H = 0.5e-3;
          p.filter.r_coupling_ohm = 0.02;
          break;
        default:
          p.controller = ControllerKind::kPi;
          p.fidelity = Fidelity::kAveraged;
          break;
      }
      ps.push_back(p);
    }
  }
  return ps;
}

struct SimdRun {
  std::vector<double> values;  // every lane signal, per-inverter signal and bus voltage
  std::vector<std::int64_t> counts;
  std::int64_t limited_steps = 0, transitions = 0, limiter_transitions = 0;
};

// One run of kLongRun switching SSMC inverters (hysteresis bridge, coupling inductance): the
// AVX2 bridge's blocks of 64 inverters (inverter_bank.cpp, kBridgeBlock), the first with the
// limiter on every other inverter (acting at start-up and through the fault), the second
// without limiter or dead time, the third (22 inverters, 66 lanes: not a multiple of the vector
// width) with the limiter and, on one inverter, dead time (that block's bridge per inverter).
constexpr int kLongRun = 150;
std::vector<InverterParams> longHysteresisRun() {
  std::vector<InverterParams> ps;
  for (int k = 0; k < kLongRun; ++k) {
    InverterParams p;
    p.name = "inv" + std::to_string(k);
    p.reference.phase_rad = 1e-3 * k;
    p.controller = ControllerKind::kSsmc;
    p.filter.l_coupling_H = 1e-3 + 1e-5 * (k % 7);
    p.filter.r_coupling_ohm = 0.05;
    if ((k < 64 && k % 2 == 0) || k >= 128) p.current_limit.i_peak_A = 25.0;
    if (k == 140) p.sampling.dead_time_s = 2e-6;
    ps.push_back(p);
  }
  return ps;
}

SimdRun runGrouped(LaneIsa isa, int threads, bool eliminate,
                   const std::vector<InverterParams>& ps = groupedInverters()) {
  RigOptions o;
  o.load_p_W = 4800.0 * ps.size() / 4;
  o.load_q_var = 2400.0 * ps.size() / 4;
  o.threads = threads;
  o.local_elimination = eliminate;
  Rig rig(ps, o);
  rig.bank->setLaneIsa(isa);
  rig.bank->setParallelThreshold(1);
  net::FaultParams fp;
  fp.kind = net::FaultParams::Kind::kThreePhaseGround;
  fp.phases = "abc";
  fp.r_fault_ohm = 0.05;
  auto* fault = rig.net->addFault("f1", "bus1", fp);
  rig.net->schedule(0.002, "fault", [fault](double) { fault->command(true); });
  rig.net->schedule(0.003, "clear", [fault](double) { fault->command(false); });
  SimdRun r;
  const Signal lane_signals[] = {Signal::kUo,     Signal::kIf, Signal::kIo,  Signal::kS,
                                 Signal::kSerr,   Signal::kE,  Signal::kEmf, Signal::kBridge,
                                 Signal::kMargin, Signal::kUd};
  const Signal inverter_signals[] = {Signal::kVdc, Signal::kIdc, Signal::kP, Signal::kQ};
  auto take = [&](double) {
    for (int k = 0; k < rig.bank->size(); ++k) {
      for (int j = 0; j < 3; ++j)
        for (Signal s : lane_signals) r.values.push_back(*rig.sig(s, j, k));
      for (Signal s : inverter_signals) r.values.push_back(*rig.sig(s, 0, k));
    }
    for (int j = 0; j < 3; ++j)
      r.values.push_back(rig.solver->voltage(rig.net->bus("bus1").nodes[j]));
  };
  int step = 0;
  rig.runUntil(0.004, [&](double t) {
    if (step++ % 97 == 0) take(t);  // a sample of the whole state every 97 steps
  });
  take(0.0);
  for (int k = 0; k < rig.bank->size(); ++k) {
    r.limited_steps += rig.bank->limitedSteps(k);
    r.counts.push_back(rig.bank->limitedSteps(k));
    r.counts.push_back(rig.bank->samplesTaken(k));
    for (int j = 0; j < 3; ++j) {
      r.transitions += rig.bank->transitions(k, j);
      r.limiter_transitions += rig.bank->limiterTransitions(k, j);
      r.counts.push_back(rig.bank->transitions(k, j));
      r.counts.push_back(rig.bank->limiterTransitions(k, j));
      r.counts.push_back(rig.bank->samplesOutsideRegion(k, j));
    }
  }
  return r;
}

void expectSameBits(const SimdRun& a, const SimdRun& b, const std::string& what) {
  ASSERT_EQ(a.values.size(), b.values.size()) << what;
  for (std::size_t k = 0; k < a.values.size(); ++k)
    ASSERT_EQ(std::bit_cast<std::uint64_t>(a.values[k]), std::bit_cast<std::uint64_t>(b.values[k]))
        << what << " value " << k << ": " << a.values[k] << " vs " << b.values[k];
  EXPECT_EQ(a.counts, b.counts) << what;
}

TEST(InverterBankSimd, Avx2AndSse2KernelsGiveTheSameBits) {
  if (!cpuHasAvx2()) GTEST_SKIP() << "this CPU has no AVX2";
  for (bool eliminate : {true, false}) {
    const SimdRun sse2 = runGrouped(LaneIsa::kSse2, 1, eliminate);
    // The comparison is between states where everything acts: the limiter and the legs switch.
    EXPECT_GT(sse2.limited_steps, 1000);
    EXPECT_GT(sse2.transitions, 10000);
    double peak = 0.0;
    for (double x : sse2.values) peak = std::max(peak, std::abs(x));
    EXPECT_GT(peak, 100.0);
    const std::string what = eliminate ? "eliminated" : "filter nodes kept";
    expectSameBits(sse2, runGrouped(LaneIsa::kAvx2, 1, eliminate), what + ", avx2, 1 thread");
    expectSameBits(sse2, runGrouped(LaneIsa::kAvx2, 2, eliminate), what + ", avx2, 2 threads");
    expectSameBits(sse2, runGrouped(LaneIsa::kSse2, 2, eliminate), what + ", sse2, 2 threads");
  }
}

// The AVX2 hysteresis bridge (lane-wise over blocks of a run) against the scalar one (SSE2).
TEST(InverterBankSimd, Avx2HysteresisBridgeGivesTheScalarBits) {
  if (!cpuHasAvx2()) GTEST_SKIP() << "this CPU has no AVX2";
  const auto ps = longHysteresisRun();
  const SimdRun sse2 = runGrouped(LaneIsa::kSse2, 1, true, ps);
  EXPECT_GT(sse2.limited_steps, 1000);
  EXPECT_GT(sse2.transitions, 10000);
  EXPECT_GT(sse2.limiter_transitions, 100);
  expectSameBits(sse2, runGrouped(LaneIsa::kAvx2, 1, true, ps), "avx2, 1 thread");
  expectSameBits(sse2, runGrouped(LaneIsa::kAvx2, 2, true, ps), "avx2, 2 threads");
}

TEST(InverterBankSimd, SetLaneIsaRefusesAvx2WithoutIt) {
  net::Network net(1e-6);
  InverterBank bank(net, 1e-6);
  bank.setLaneIsa(LaneIsa::kSse2);
  EXPECT_EQ(bank.laneIsa(), LaneIsa::kSse2);
  if (cpuHasAvx2()) {
    bank.setLaneIsa(LaneIsa::kAvx2);
    EXPECT_EQ(bank.laneIsa(), LaneIsa::kAvx2);
  } else {
    EXPECT_THROW(bank.setLaneIsa(LaneIsa::kAvx2), InputError);
    EXPECT_EQ(bank.laneIsa(), LaneIsa::kSse2);
  }
}

TEST(InverterBankSimd, ParsesMicrogridSimd) {
  EXPECT_EQ(parseLaneIsa("", true), LaneIsa::kAvx2);
  EXPECT_EQ(parseLaneIsa("", false), LaneIsa::kSse2);
  EXPECT_EQ(parseLaneIsa("auto", true), LaneIsa::kAvx2);
  EXPECT_EQ(parseLaneIsa("auto", false), LaneIsa::kSse2);
  EXPECT_EQ(parseLaneIsa("sse2", true), LaneIsa::kSse2);
  EXPECT_EQ(parseLaneIsa("avx2", true), LaneIsa::kAvx2);
  for (const char* bad : {"AVX2", "avx", "avx512", "sse2 ", "1", "none"}) {
    try {
      parseLaneIsa(bad, true);
      ADD_FAILURE() << "accepted '" << bad << "'";
    } catch (const InputError& e) {
      const std::string m = e.what();
      EXPECT_NE(m.find("MICROGRID_SIMD"), std::string::npos) << m;
      EXPECT_NE(m.find(std::string("'") + bad + "'"), std::string::npos) << m;
    }
  }
  try {
    parseLaneIsa("avx2", false);
    ADD_FAILURE() << "accepted avx2 without AVX2";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("no AVX2"), std::string::npos) << e.what();
  }
  // The process's choice is one of the two, AVX2 only where the CPU has it.
  EXPECT_TRUE(defaultLaneIsa() == LaneIsa::kSse2 || cpuHasAvx2());
  EXPECT_STREQ(toString(LaneIsa::kSse2), "sse2");
  EXPECT_STREQ(toString(LaneIsa::kAvx2), "avx2");
}

}  // namespace
}  // namespace mg::inv
