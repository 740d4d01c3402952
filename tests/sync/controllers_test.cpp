// The same checks for every outer-loop controller (STYLE.md "Registry sweep"): a step does not
// allocate, is deterministic (two runs bit-identical), never produces NaN, and makeCoeffs rejects
// a bad sample time naming it. A new controller gets them by adding a harness to the list.
#include <cmath>
#include <cstring>
#include <vector>

#include <gtest/gtest.h>

#include "core/error.h"
#include "sync/droop.h"
#include "sync/isochronous.h"
#include "sync/pll.h"
#include "sync/power_meter.h"
#include "sync/secondary.h"
#include "sync/synchroniser.h"
#include "sync/vsm.h"
#include "tests/support/alloc_counter.h"
#include "tests/sync/sync_test_util.h"

namespace mg::sync {
namespace {

using test::kTwoPi;
constexpr double kTs = 1e-4;

// Voltages and currents of a wandering operating point: sample n.
void signals(int n, double* u, double* i) {
  const double t = n * kTs;
  test::balanced(110.0 + 5.0 * std::sin(3.0 * t), kTwoPi * 50.1 * t, u);
  test::balanced(10.0 + 3.0 * std::sin(7.0 * t), kTwoPi * 50.1 * t - 0.4, i);
  test::addNegative(2.0, kTwoPi * 50.1 * t, u);
}

OuterInputs outerInputs(int n) {
  OuterInputs in;
  in.p_W = 1000.0 + 800.0 * std::sin(n * 1e-3);
  in.q_var = 300.0 * std::cos(n * 2e-3);
  in.df_Hz = 0.1 * std::sin(n * 5e-4);
  return in;
}

// Each harness: stepOnce(n, out) runs sample n and writes three outputs.
struct PowerMeterHarness {
  static constexpr const char* kName = "PowerMeter";
  PowerMeterCoeffs c = makeCoeffs(PowerMeterParams{}, kTs);
  PowerMeterState s;
  static void makeBad() { makeCoeffs(PowerMeterParams{}, -kTs); }
  void stepOnce(int n, double* out) {
    PowerMeterInputs in;
    signals(n, in.u_V, in.i_A);
    const PowerMeterOutputs o = step(c, s, in);
    out[0] = o.p_W, out[1] = o.q_var, out[2] = o.u_rms_V;
  }
};

template <class Coeffs, class State, class Params, const char* Name>
struct OuterHarness {
  static constexpr const char* kName = Name;
  Coeffs c = makeCoeffs(Params{}, kTs);
  State s{rotorAt(0.2, kTwoPi * 50.0)};
  static void makeBad() { makeCoeffs(Params{}, 0.0); }
  void stepOnce(int n, double* out) {
    const VoltageCommand o = step(c, s, outerInputs(n));
    out[0] = o.e_V, out[1] = o.w_rad_s, out[2] = o.theta_rad;
  }
};
constexpr char kDroopName[] = "Droop", kVsmName[] = "Vsm", kIsoName[] = "Isochronous";
using DroopHarness = OuterHarness<DroopCoeffs, DroopState, DroopParams, kDroopName>;
using VsmHarness = OuterHarness<VsmCoeffs, VsmState, VsmParams, kVsmName>;
using IsochronousHarness =
    OuterHarness<IsochronousCoeffs, IsochronousState, IsochronousParams, kIsoName>;

struct SecondaryHarness {
  static constexpr const char* kName = "Secondary";
  SecondaryCoeffs c = makeCoeffs(SecondaryParams{}, kTs);
  SecondaryState s;
  static void makeBad() { makeCoeffs(SecondaryParams{}, 0.0); }
  void stepOnce(int n, double* out) {
    out[0] = step(c, s, 49.9 + 0.01 * std::sin(n * 1e-3));
    out[1] = out[2] = s.pi.integral;
  }
};

struct PllHarness {
  static constexpr const char* kName = "Pll";
  PllCoeffs c = makeCoeffs(PllParams{}, kTs);
  PllState s = makePllState(c);
  static void makeBad() { makeCoeffs(PllParams{}, 0.0); }
  void stepOnce(int n, double* out) {
    PllInputs in;
    double i[3];
    signals(n, in.u_V, i);
    const PllOutputs o = step(c, s, in);
    out[0] = o.theta_rad, out[1] = o.w_rad_s, out[2] = o.locked ? 1.0 : 0.0;
  }
};

struct SynchroniserHarness {
  static constexpr const char* kName = "Synchroniser";
  SynchroniserCoeffs c = makeCoeffs(SynchroniserParams{}, kTs);
  SynchroniserState s;
  static void makeBad() { makeCoeffs(SynchroniserParams{}, 0.0); }
  void stepOnce(int n, double* out) {
    PllOutputs g, l;
    g.theta_rad = wrapToPi(kTwoPi * 50.2 * n * kTs);
    l.theta_rad = wrapToPi(kTwoPi * 50.0 * n * kTs);
    g.locked = l.locked = true;
    g.u_rms_V = 112.0;
    l.u_rms_V = 110.0;
    const SynchroniserOutputs o = step(c, s, g, l);
    out[0] = o.df_Hz, out[1] = o.de_V, out[2] = o.ready ? 1.0 : 0.0;
  }
};

template <class H>
class ControllerSweep : public ::testing::Test {};
using Controllers =
    ::testing::Types<PowerMeterHarness, DroopHarness, VsmHarness, IsochronousHarness,
                     SecondaryHarness, PllHarness, SynchroniserHarness>;
TYPED_TEST_SUITE(ControllerSweep, Controllers);

TYPED_TEST(ControllerSweep, StepDoesNotAllocate) {
  TypeParam h;
  double out[3];
  const auto before = mg::test::allocationCount();
  for (int n = 0; n < 20000; ++n) h.stepOnce(n, out);
  EXPECT_EQ(mg::test::allocationCount() - before, 0) << TypeParam::kName;
}

TYPED_TEST(ControllerSweep, DeterministicAndFinite) {
  TypeParam a, b;
  constexpr std::size_t kSamples = 30000;
  std::vector<double> ra(3 * kSamples), rb(3 * kSamples);
  for (std::size_t n = 0; n < kSamples; ++n) {
    a.stepOnce(static_cast<int>(n), &ra[3 * n]);
    b.stepOnce(static_cast<int>(n), &rb[3 * n]);
  }
  EXPECT_EQ(std::memcmp(ra.data(), rb.data(), ra.size() * sizeof(double)), 0) << TypeParam::kName;
  for (double x : ra) ASSERT_TRUE(std::isfinite(x)) << TypeParam::kName;
}

TYPED_TEST(ControllerSweep, BadSampleTimeIsNamed) {
  try {
    TypeParam::makeBad();
    FAIL() << TypeParam::kName << ": expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(std::string(TypeParam::kName) + " sample time Ts [s]"),
              std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace mg::sync
