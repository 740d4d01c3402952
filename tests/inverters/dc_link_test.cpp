#include "inverters/dc_link.h"

#include <cmath>

#include <gtest/gtest.h>

namespace mg::inv {
namespace {

// No bridge current: the capacitor charges through r_source, v = V (1 - e^{-t/RC}); the
// trapezoidal rule's error at h = RC/200 is below 1e-5 V on 100 V.
TEST(DcLink, ChargesThroughTheSourceResistance) {
  const DcLinkCoeffs c{1e-3, 1.0, 0.0};
  DcLinkState st;
  const double h = 5e-6;
  double worst = 0.0;
  for (int n = 1; n <= 2000; ++n) {
    step(c, st, h, 100.0, 0.0, 0.0);
    worst = std::max(worst, std::abs(st.v_dc_V - 100.0 * (1.0 - std::exp(-n * h / 1e-3))));
  }
  EXPECT_LT(worst, 1e-4);
}

// A constant bridge current settles at v = V - R i_dc; a power limit caps the source current.
TEST(DcLink, SteadyDropAndPowerLimit) {
  DcLinkState st;
  st.v_dc_V = 300.0;
  st.i_src_A = 0.0;
  const DcLinkCoeffs c{2e-3, 0.1, 0.0};
  for (int n = 0; n < 200000; ++n) step(c, st, 1e-6, 300.0, 20.0, 20.0);
  EXPECT_NEAR(st.v_dc_V, 300.0 - 0.1 * 20.0, 1e-6);
  EXPECT_NEAR(st.i_src_A, 20.0, 1e-6);

  const DcLinkCoeffs lim{2e-3, 0.1, 3000.0};  // 10 A at 300 V
  DcLinkState s2;
  s2.v_dc_V = 300.0;
  for (int n = 0; n < 1000; ++n) step(lim, s2, 1e-6, 300.0, 20.0, 20.0);
  EXPECT_NEAR(s2.i_src_A, 10.0, 1e-9);
  // The link discharges at (i_dc - i_src) / C = 5000 V/s once the limit holds.
  EXPECT_LT(s2.v_dc_V, 300.0 - 0.1 * 20.0);
}

}  // namespace
}  // namespace mg::inv
