#include "sync/ideal_gfm.h"

#include <cmath>

#include <gtest/gtest.h>

#include "core/error.h"
#include "network/solver.h"
#include "sync/angle.h"

namespace mg::sync {
namespace {

// The source imposes its reference at the terminal (up to the drop across r_ohm), evaluated at
// both ends of every step; its probes read the terminal voltage and the current into the bus.
TEST(IdealGfm, TerminalVoltageIsTheReferenceAndProbesReadIt) {
  const double dt = 20e-6;
  net::Network net(dt);
  net.addBus("b");
  net::LoadParams ld;
  ld.p_W = 3000.0, ld.v_ll_rms_V = 110.0 * std::sqrt(3.0);
  net.addLoad("r", "b", ld);  // 12.1 ohm per phase
  IdealGfmBank bank(net);
  IdealGfmParams p;
  p.name = "g";
  p.bus = "b";
  bank.add(p);
  const VoltageCommand cmd{100.0, kTwoPi * 49.0, 0.4};
  bank.setReference(0, cmd, 0.0);
  net::Solver solver(net);
  double worst_u = 0.0, worst_i = 0.0;
  for (int n = 0; n < 2000; ++n) {
    solver.step();
    const double t = solver.t_s();
    for (int k = 0; k < 3; ++k) {
      const double e = kSqrt2 * 100.0 * std::sin(0.4 + cmd.w_rad_s * t - k * kTwoPi / 3.0);
      const double i = e / (12.1 + p.r_ohm);
      worst_u = std::max(worst_u,
                         std::abs(bank.voltage(0, k).read(solver.voltages()) - (e - p.r_ohm * i)));
      worst_i = std::max(worst_i, std::abs(bank.current(0, k).read(solver.voltages()) - i));
    }
  }
  EXPECT_LT(worst_u, 1e-9);
  EXPECT_LT(worst_i, 1e-9);  // 12 A through a 1e4 S conductance: rounding of the solve
}

TEST(IdealGfm, InvalidParametersAreReported) {
  net::Network net(1e-6);
  net.addBus("b");
  IdealGfmBank bank(net);
  IdealGfmParams p;
  p.bus = "b";
  p.r_ohm = 0.0;
  try {
    bank.add(p);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()),
              "ideal GFM 'gfm1': needs r_ohm > 0 or l_H > 0 (an ideal source has no Norton form)");
  }
  p.r_ohm = 1e-4;
  p.bus = "nowhere";
  EXPECT_THROW(bank.add(p), InputError);
}

}  // namespace
}  // namespace mg::sync
