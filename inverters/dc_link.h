// DC link of one inverter.
//   ideal:     v_dc(t) = the programmed source voltage (steps and ramps).
//   capacitor: C_dc dv_dc/dt = i_src - i_dc,  i_src = (v_src - v_dc) / r_source,
//              |v_src i_src| <= p_max when p_max > 0 (source power limit),
//              i_dc = sum_k b_k i_f,k, b_k = E_k / v_dc the bridge state of phase k (the dc-side
//              current of the three legs; their return through the mid-point is ideal).
// Trapezoidal over each interval h with the source current implicit (so a small r_source stays
// stable), i_dc known at both ends (the bridge state is held over the step), and v_src held over
// the interval (a step of the source acts from the start of the interval it is set before):
//     v1 (1 + h/(2 C R)) = v0 + h/(2C) (i_src0 - i_dc0 + v_src/R - i_dc1),
//     i_src0 = (v_src - v0)/R (limited)
// If the limit is active at the end of the interval, i_src1 is the limit, explicit.
#pragma once

#include <algorithm>
#include <cmath>

namespace mg::inv {

struct DcLinkCoeffs {
  double c_dc_F = 2e-3;
  double r_source_ohm = 0.1;
  double p_max_W = 0.0;  // 0: no limit
};

struct DcLinkState {
  double v_dc_V = 0.0;
  double i_src_A = 0.0;  // source current at the last step end (reported)
  double i_dc_A = 0.0;
};

inline double sourceCurrent(const DcLinkCoeffs& c, double v_src_V, double v_dc_V) {
  double i = (v_src_V - v_dc_V) / c.r_source_ohm;
  if (c.p_max_W > 0.0 && v_src_V > 0.0) {
    const double i_max = c.p_max_W / v_src_V;
    i = std::clamp(i, -i_max, i_max);
  }
  return i;
}

// Advances over an interval of h_s with the source emf v_src_V and the bridge current i_dc1_A at
// its end (i_dc0 is the state's i_dc_A: pass the value for this step's bridge state).
inline void step(const DcLinkCoeffs& c, DcLinkState& st, double h_s, double v_src_V, double i_dc0_A,
                 double i_dc1_A) {
  const double k = h_s / (2.0 * c.c_dc_F);
  const double v0 = st.v_dc_V;
  const double i_src0 = sourceCurrent(c, v_src_V, v0);
  double v1 = (v0 + k * (i_src0 - i_dc0_A + v_src_V / c.r_source_ohm - i_dc1_A)) /
              (1.0 + k / c.r_source_ohm);
  double i_src1 = (v_src_V - v1) / c.r_source_ohm;
  const double limited = sourceCurrent(c, v_src_V, v1);
  if (limited != i_src1) {
    i_src1 = limited;
    v1 = v0 + k * (i_src0 - i_dc0_A + i_src1 - i_dc1_A);
  }
  st.v_dc_V = v1;
  st.i_src_A = i_src1;
  st.i_dc_A = i_dc1_A;
}

}  // namespace mg::inv
