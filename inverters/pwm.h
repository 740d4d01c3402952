// Sine-PWM of one two-level leg against a triangular carrier c(t) in [-1, 1], frequency f_c:
//     c(t) = -1 + 4 phi (phi < 1/2),  3 - 4 phi (phi >= 1/2),   phi = frac(t f_c)
// (valleys at t = k / f_c, peaks half a period later), and the leg state T(t) = +1 if m > c(t),
// else -1: one falling edge of T in each rising half of the carrier and one rising edge in each
// falling half, for |m| < 1.
// The network holds the bridge emf over each step, so a step gets the exact average of T(t)
// over [t0, t1] (volt-seconds exact: the edges need not fall on the step grid).
// Dead time t_d: after each edge both switches are off and the leg follows the current: for
// i_f > 0 (out of the leg) the lower diode conducts (-1), for i_f < 0 the upper one (+1). So an
// edge towards the state the diode imposes happens at once, the other one t_d late; a late
// edge's blanking [t_e, t_e + t_d] is charged to whichever steps it overlaps (edges up to t_d
// before the step are found with the step's m, the modulating signal being held).
#pragma once

#include <algorithm>
#include <cmath>

namespace mg::inv {

struct PwmStep {
  double average = 0.0;  // [-] mean of the leg state over the step, in [-1, 1]
  int edges = 0;         // commanded leg transitions in [t0, t1)
};

inline double carrier(double t_s, double f_c_Hz) {
  const double x = t_s * f_c_Hz;
  const double phi = x - std::floor(x);
  return phi < 0.5 ? -1.0 + 4.0 * phi : 3.0 - 4.0 * phi;
}

// The edge of T in carrier half period k (|m| < 1): in a rising half T falls (+1 -> -1) where
// c = m, in a falling half it rises. One formula for every use, so that steps agree on which
// side of a step boundary an edge falls.
inline double pwmEdgeTime(double m, double k, double half_s, bool carrier_rising) {
  const double h0 = k * half_s;
  return carrier_rising ? h0 + (m + 1.0) * 0.5 * half_s : h0 + (1.0 - m) * 0.5 * half_s;
}

// Calls f(t_edge, rising) for every edge of T(t) in [a, b) for the held m.
template <class F>
void forEachPwmEdge(double m, double a, double b, double f_c_Hz, F&& f) {
  if (!(m > -1.0 && m < 1.0)) return;
  const double half = 0.5 / f_c_Hz;
  for (double k = std::floor(a / half); k * half < b; k += 1.0) {
    const bool carrier_rising = (static_cast<long long>(k) & 1) == 0;
    const double te = pwmEdgeTime(m, k, half, carrier_rising);
    if (te >= a && te < b) f(te, !carrier_rising);
  }
}

// T just before the edges counted from t on (an edge exactly at t is still to come).
inline double pwmStateBefore(double m, double t_s, double f_c_Hz) {
  if (m >= 1.0) return 1.0;
  if (m <= -1.0) return -1.0;
  const double half = 0.5 / f_c_Hz;
  const double k = std::floor(t_s / half);
  const bool carrier_rising = (static_cast<long long>(k) & 1) == 0;
  const bool before_edge = t_s <= pwmEdgeTime(m, k, half, carrier_rising);
  return carrier_rising == before_edge ? 1.0 : -1.0;
}

// Mean leg state over [t0, t1] for a modulating signal m held over the step; i_f_sign is the sign
// of the filter current (0: no dead-time effect), dead_s the dead time.
inline PwmStep pwmStep(double m, double t0_s, double t1_s, double f_c_Hz, double dead_s = 0.0,
                       double i_f_sign = 0.0) {
  PwmStep out;
  const double len = t1_s - t0_s;
  if (m >= 1.0 || m <= -1.0) {
    out.average = m >= 1.0 ? 1.0 : -1.0;
    return out;
  }
  // Integral of T over [t0, t1]: start from T(t0) and add 2 (t1 - t_e) per rising edge, subtract
  // it per falling edge.
  double sum = pwmStateBefore(m, t0_s, f_c_Hz) * len;
  forEachPwmEdge(m, t0_s, t1_s, f_c_Hz, [&](double te, bool rising) {
    sum += (rising ? 2.0 : -2.0) * (t1_s - te);
    ++out.edges;
  });
  if (dead_s > 0.0 && i_f_sign != 0.0) {
    // i > 0: the lower diode holds -1, rising edges are late; i < 0: falling edges are late.
    const bool late_rising = i_f_sign > 0.0;
    forEachPwmEdge(m, t0_s - dead_s, t1_s, f_c_Hz, [&](double te, bool rising) {
      if (rising != late_rising) return;
      const double overlap = std::min(te + dead_s, t1_s) - std::max(te, t0_s);
      if (overlap > 0.0) sum += (rising ? -2.0 : 2.0) * overlap;
    });
  }
  out.average = std::clamp(sum / len, -1.0, 1.0);
  return out;
}

}  // namespace mg::inv
