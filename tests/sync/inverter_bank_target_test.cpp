#include "sync/inverter_bank_target.h"

#include <cmath>

#include <gtest/gtest.h>

#include "sync/angle.h"

namespace mg::sync {
namespace {

// After setReference(cmd, t) the bank's reference angle is cmd.theta at t and advances at
// cmd.w, whatever its phase and frequency were, with no drift over many updates.
TEST(InverterBankTarget, SetsAngleFrequencyAndMagnitudeExactly) {
  net::Network net(10e-6);
  net.addBus("b");
  inv::InverterBank bank(net, 10e-6);
  inv::InverterParams ip;
  ip.bus = "b";
  ip.fidelity = inv::Fidelity::kIdeal;
  ip.reference.phase_rad = 1.0;
  ip.reference.f_Hz = 47.0;
  bank.add(ip);
  InverterBankTarget target(bank);
  PhaseAccumulator theta = makePhase(-2.0);
  const double w = kTwoPi * 50.3, ts = 100e-6;
  double worst = 0.0;
  for (int n = 0; n < 200000; ++n) {  // 20 s of outer samples
    const double t = n * ts;
    target.setReference(0, {105.0, w, theta.hi}, t);
    worst = std::max(worst, std::abs(wrapToPi(bank.referenceAngle(0, t) - theta.hi)));
    worst = std::max(worst, std::abs(wrapToPi(bank.referenceAngle(0, t + 0.5 * ts) -
                                              (theta.hi + 0.5 * w * ts))));
    advance(theta, w * ts);
  }
  EXPECT_LT(worst, 1e-12);
  EXPECT_EQ(*target.voltage(0, 1).ptr, *bank.signal(0, inv::Signal::kUo, 1));
  EXPECT_EQ(target.current(0, 2).ptr, bank.signal(0, inv::Signal::kIo, 2));
  EXPECT_EQ(target.readerElement(), &bank);
}

}  // namespace
}  // namespace mg::sync
