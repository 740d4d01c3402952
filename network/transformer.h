// Three-phase two-winding transformer (issue 18, point 1): three single-phase two-winding units,
// one per core leg, connected as the vector group says.
//
// One unit (leg k), its winding-1 port (p1, q1) with voltage u1 = v_p1 - v_q1 and its winding-2
// port (p2, q2) with u2 = v_p2 - v_q2, is the approximate (cantilever) equivalent circuit:
//
//     p1 o---+-------------+      n : 1      R_s    L_s
//            |             |   +--------+   +---+  +----+
//           R_m           L_m  | ideal  |---|   |--|    |---o p2     e = u1 / n
//            |             |   +--------+   +---+  +----+
//     q1 o---+-------------+-------+-----------------------o q2
//
//     magnetising branch across winding 1:  i_Rm = u1 / R_m,  L_m di_m/dt = u1
//     series branch referred to winding 2:  L_s di_s/dt = u1/n - u2 - R_s i_s
//     currents drawn from the network:      I1 = i_s/n + i_Rm + i_m  (into p1, out of q1)
//                                           I2 = -i_s               (into p2, out of q2)
// (i_s flows out of p2: the unit delivers it to the winding-2 side.)
//
// Companion (trapezoidal, or backward Euler at dt/2 for the damping half steps; the equations of
// network/companion.h, R-L with Y = 1/(R_s + 2L_s/dt), and L_m with R = 0):
//     i_s = Y (u1/n - u2) + J_s,   i_m = Y_m u1 + J_m,   Y_m = dt/(2 L_m)
// so each unit stamps the symmetric 2x2 port conductance
//     [ Y/n^2 + 1/R_m + Y_m   -Y/n ]
//     [ -Y/n                    Y  ]
// This ideal-transformer-plus-leakage form is used rather than the branch admittance of the two
// coupled inductances [[L11, M], [M, L22]]: that matrix has det = L11 L22 (1 - k^2) with 1 - k^2
// about uk i0 (1e-4 for uk 6 %, i0 0.2 %), so inverting it loses about four digits and it is
// singular for i0 -> 0. Here every entry is a sum of positive terms or a single product; a small
// i0 only makes Y_m small, and L_m may be infinite (i0 = p0 = 0: no magnetising branch).
//
// Nameplate to circuit (per unit on the leg's own base, S/3 and its winding's rated voltage
// u_w = V_ll for a delta winding, V_ll/sqrt3 for a star):
//     z = uk/100, r = (pcu/S), x = sqrt(z^2 - r^2)        R_s + j w L_s = (r + j x) u_w2^2/(S/3)
//     g0 = p0/S, y0 = i0/100, b0 = sqrt(y0^2 - g0^2)       1/R_m = g0 (S/3)/u_w1^2,
//                                                           1/(w L_m) = b0 (S/3)/u_w1^2
//     n = tap u_w1 / u_w2
// Assumptions: the series impedance is referred to winding 2 whole (the open-circuit test then
// sees the magnetising branch alone and the short-circuit test sees the series branch plus the
// magnetising branch at uk/100 of rated voltage, a share (uk/100)^2 p0 of its power); the tap
// changes the ratio only (the tapped turns' share of leakage and magnetising impedance is
// neglected, as is their change with the tap); the core is linear (no saturation, no hysteresis),
// its losses a constant resistance; the three legs are identical and uncoupled (three single-phase
// units: a three-limb core's zero-sequence magnetising path is not modelled); no winding
// capacitances. f_Hz is the frequency at which i0 sets L_m.
//
// Vector groups (A, B, C the winding-1 bus, a, b, c the winding-2 bus, N, n star points):
//     DYN11  leg k: winding 1 across (A_k, A_k+1) (delta), winding 2 from a_k to ground (yn).
//            V_a = V_AB / n leads V_A by 30 degrees (positive sequence); zero sequence from the
//            LV side circulates in the delta and does not reach the HV lines.
//     YNYN0  winding 1 from A_k to ground, winding 2 from a_k to ground.
//     YYN0   winding 1 from A_k to a floating star point (a node of its own), winding 2 yn.
//     DD0    winding 1 across (A_k, A_k+1), winding 2 across (a_k, a_k+1). Neither side has a
//            ground path through the transformer: the network connected to the winding-2 side
//            must give it one (a grounded load, an earthing resistor), else its common-mode
//            voltage is undefined and the matrix singular.
#pragma once

#include <array>
#include <string>

#include <Eigen/Core>

#include "network/element.h"

namespace mg::net {

enum class VectorGroup { kDyn11, kYnyn0, kYyn0, kDd0 };

struct TransformerParams {
  double s_rated_VA = 100e3;   // [VA] three-phase rated power
  double v1_ll_rms_V = 10e3;   // [V] winding-1 rated line-to-line rms voltage (at tap_pu = 1)
  double v2_ll_rms_V = 400.0;  // [V] winding-2 rated line-to-line rms voltage
  double uk_pct = 4.0;         // [%] short-circuit voltage at rated current
  double pcu_W = 1.75e3;       // [W] copper losses at rated current, three phases
  double i0_pct = 1.0;         // [%] no-load current, of rated current (0: no magnetising L)
  double p0_W = 0.2e3;         // [W] no-load losses at rated voltage, three phases (0: no R_m)
  double tap_pu = 1.0;         // [pu] off-load tap of winding 1: the ratio is tap_pu v1/v2
  double f_Hz = 50.0;          // [Hz] rated frequency (sets L_s and L_m from the reactances)
  VectorGroup group = VectorGroup::kDyn11;
};

// The circuit of one leg (see the header comment). l_m_H = 0 and r_m_ohm = 0 mean absent.
struct TransformerLeg {
  double n = 1.0;        // ratio u1/u2 of the ideal transformer (tap included)
  double r_s_ohm = 0.0;  // [ohm] series resistance referred to winding 2
  double l_s_H = 0.0;    // [H] series (leakage) inductance referred to winding 2
  double r_m_ohm = 0.0;  // [ohm] core-loss resistance across winding 1 (0: none)
  double l_m_H = 0.0;    // [H] magnetising inductance across winding 1 (0: none)
};
// The leg circuit from the nameplate; throws InputError naming `name` and the field on bad data.
TransformerLeg transformerLeg(const std::string& name, const TransformerParams& p);

class Transformer : public Element {
 public:
  using Ports = std::array<NodeId, 3>;
  // Leg k's winding-1 port (p1[k], q1[k]) and winding-2 port (p2[k], q2[k]), as the builder
  // (Network::addTransformer) connects them for the vector group.
  Transformer(std::string name, const Ports& p1, const Ports& q1, const Ports& p2, const Ports& q2,
              const TransformerLeg& leg, double dt_s);

  void stampMatrix(MatrixStamper& g) const override;
  void stampRhs(const StepContext& step, double* rhs) override;
  void update(const StepContext& step, const double* v) override;
  // 1/2 L_s i_s^2 + 1/2 L_m i_m^2 over the legs [J].
  double storedEnergy() const override;
  bool hasPhasorModel() const override { return true; }
  void stampPhasor(PhasorStamper& y, const PhasorSolution& at) const override;
  void setSteadyState(const PhasorSolution& s) override;
  void saveState(StateWriter& w) const override;
  void restoreState(StateReader& r) override;

  const TransformerLeg& leg() const { return leg_; }
  // Leg k's port currents at the last solve [A]: drawn into p1 (out of q1), into p2 (out of q2).
  double winding1Current(int k) const { return i1_[k]; }
  double winding2Current(int k) const { return i2_[k]; }
  double seriesCurrent(int k) const { return i_s_[k]; }  // [A] i_s, out of p2
  // The line currents at the last solve [A], phase k: drawn from node p1[k] of the winding-1 bus,
  // and delivered into node p2[k] of the winding-2 bus. A star winding's is its leg's port
  // current; a delta winding's the difference of the two legs at the node (Dyn11:
  // i_A = I1_leg_A - I1_leg_C, leg k being across (A_k, A_k+1)).
  const double* lineCurrent1Ptr(int k) const { return &line1_[k]; }
  const double* lineCurrent2Ptr(int k) const { return &line2_[k]; }
  const Ports& p1() const { return p1_; }
  const Ports& q1() const { return q1_; }
  const Ports& p2() const { return p2_; }
  const Ports& q2() const { return q2_; }

 private:
  // The series branch's and the magnetising inductance's admittances at omega_eff.
  struct LegAdmittances {
    Complex series, magnetising;
  };
  LegAdmittances legAdmittances(double omega_eff) const;
  Eigen::Matrix2cd portAdmittance(double omega_eff) const;
  void lineCurrents();  // line1_, line2_ from the port currents i1_, i2_
  Ports p1_, q1_, p2_, q2_;
  TransformerLeg leg_;
  double g_m_ = 0.0;                                  // [S] 1/R_m (0: none)
  bool series_algebraic_ = false;                     // L_s = 0: no history
  double y_s_ = 0.0, k_s_trap_ = 0.0, k_s_be_ = 0.0;  // series R-L companion
  double y_m_ = 0.0, k_m_trap_ = 0.0, k_m_be_ = 0.0;  // L_m companion (all 0: none)
  Eigen::Matrix2d y_port_;                            // the 2x2 port conductance of one leg
  // State per leg: series and magnetising currents at the last solve, their histories for the
  // next interval (trapezoidal, set by update), and the port quantities.
  std::array<double, 3> i_s_{}, i_m_{}, j_s_{}, j_m_{}, u1_{}, u2_{}, i1_{}, i2_{};
  std::array<double, 3> line1_{}, line2_{};  // derived from i1_, i2_ (not saved)
};

}  // namespace mg::net
