#include "inverters/pwm.h"

#include <gtest/gtest.h>

namespace mg::inv {
namespace {

TEST(Pwm, TriangularCarrier) {
  const double fc = 10000.0;
  EXPECT_DOUBLE_EQ(carrier(0.0, fc), -1.0);
  EXPECT_NEAR(carrier(25e-6, fc), 0.0, 1e-12);
  EXPECT_NEAR(carrier(50e-6, fc), 1.0, 1e-12);
  EXPECT_NEAR(carrier(75e-6, fc), 0.0, 1e-12);
  EXPECT_NEAR(carrier(1.0 + 12.5e-6, fc), -0.5, 1e-9);
}

// Over whole carrier periods the leg's mean is m (volt-seconds exact), whatever the step that
// slices the period, with two edges per period; beyond +/- 1 the PWM saturates.
TEST(Pwm, StepAveragesAddUpToTheModulation) {
  const double fc = 20000.0;
  for (double dt : {1e-6, 0.7e-6, 10e-6, 50e-6}) {
    for (double m : {-0.93, -0.4, 0.0, 0.25, 0.81}) {
      const double t_start = 0.123;  // not on a carrier boundary
      const int periods = 7;
      const double t_end = t_start + periods / fc;
      double sum = 0.0;
      int edges = 0;
      for (double t = t_start; t < t_end - 1e-15;) {
        const double t1 = std::min(t + dt, t_end);
        const PwmStep s = pwmStep(m, t, t1, fc);
        sum += s.average * (t1 - t);
        edges += s.edges;
        t = t1;
      }
      EXPECT_NEAR(sum / (t_end - t_start), m, 1e-9) << "dt " << dt << " m " << m;
      EXPECT_EQ(edges, 2 * periods) << "dt " << dt << " m " << m;
    }
  }
  EXPECT_EQ(pwmStep(1.2, 0.0, 1e-6, fc).average, 1.0);
  EXPECT_EQ(pwmStep(-1.2, 0.0, 1e-6, fc).average, -1.0);
  EXPECT_EQ(pwmStep(1.2, 0.0, 1e-3, fc).edges, 0);
}

// Dead time t_d: one edge per period is late by t_d, the one against the diode's state; the mean
// leg voltage shifts by -sign(i_f) 2 t_d f_c (the classic dead-time error).
TEST(Pwm, DeadTimeShiftsTheMeanAgainstTheCurrent) {
  const double fc = 20000.0, td = 1e-6, dt = 1e-6;
  for (double i_sign : {1.0, -1.0}) {
    double sum = 0.0;
    const double t_end = 10 / fc;
    for (double t = 0.0; t < t_end - 1e-15; t += dt)
      sum += pwmStep(0.3, t, t + dt, fc, td, i_sign).average * dt;
    EXPECT_NEAR(sum / t_end, 0.3 - i_sign * 2.0 * td * fc, 1e-9) << i_sign;
  }
}

}  // namespace
}  // namespace mg::inv
