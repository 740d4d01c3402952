// Three-phase load flow of a microgrid and its use as the initial state (solver.init
// STEADY_STATE, cases/README.md).
//
// The phasor network (network/phasor.h): every element of the network stamps its admittances
// and source currents at the common angular frequency w (lines, cables, loads, breakers and
// faults in their initial state, grid sources as Thevenin sources at their own frequency); each
// inverter is an ideal balanced voltage source at its filter node, u_o = E e^{j delta} (phase a;
// b and c at -120 and +120 degrees), where its inner loop holds it, behind its coupling
// impedance to its bus (C_f and L_f are on the source side of u_o: they set i_f, not the
// network). All three phases are solved, so unbalanced loads, lines and faults are handled; the
// inverters' sources are balanced, as their references are.
//
// The unknowns are the frequency (unless a grid source, an inverter without an outer loop or an
// isochronous unit fixes it), the angle delta and magnitude E of every unit with an outer loop
// (one angle is the reference when nothing fixes one: the first unit's theta0), and each unit
// obeys its outer loop's steady-state law on the power it measures at u_o, i_o
// (sync/power_meter.h: P = sum_k Re(U_k conj I_k), Q = sum_k Re((U_{k+1} - U_{k+2}) conj I_k)
// / sqrt3, the cycle averages of p and q):
//     droop:        f = f* - m_p (P - P*),               E = E* - n_q (Q - Q*)    (droop.h)
//     VSM:          f = f* - (f_n / D) (P - P*) / S_n,   E = E* - n_q (Q - Q*)    (vsm.h)
//     isochronous:  f = f*,                              E = E*
//     no outer loop (fixed reference): f, E and the angle of its reference.
// The network being linear for given w, the inverter currents are a linear function of the
// sources, J_k = sum_j Y_kj V_j + J_k^grid (J_k = sum_p conj(a_p) I_kp, a_p = 1, a^2, a), from
// one sparse LU factorisation (Eigen SparseLU); Newton then solves the 2N real equations with the
// analytic Jacobian in delta and E and a difference quotient in w (one more factorisation per
// iteration), through the reduced network Y_kj (one solve per inverter) or without it
// (LoadFlowMethod below). A case whose Newton does not converge is refused
// with the unit of the largest mismatch (InputError); nothing falls back to the zero state.
//
// A PCC synchroniser is modelled when its breaker is closed (setSteadyState locks both PLLs on
// their sides' positive-sequence phasors, OuterLoops::setPccSteadyState).
// Not modelled (InputError from loadFlow): secondary frequency restoration, a PCC synchroniser
// whose breaker is open (island and grid at two frequencies), frequency or magnitude limits active
// in the solution, a case whose laws do not fix a unique operating point (two isochronous units, an
// isochronous unit beside a grid source).
#pragma once
#include <array>
#include <string>
#include <vector>
#include "inverters/inverter_bank.h"
#include "network/network.h"
#include "network/phasor.h"
#include "network/solver.h"
#include "sync/outer_loops.h"

namespace mg::sync {

// How the Newton solves its linear steps. Dense: the network reduced to the units' terminals
// (an N x N complex admittance, one solve per unit) and a dense Jacobian of the 2N + 1 unknowns,
// O(N^3) time and about 96 N^2 bytes. Sparse: the laws' linearisation and the phasor network in
// one real sparse system (no reduction), O(N) for a radial feeder. Both solve the same equations
// to the same tolerances; they differ by rounding and by the iterate the tolerance stops at.
// Auto: dense up to kDenseLoadFlowUnits units (the shipped cases and their goldens), sparse above.
enum class LoadFlowMethod { kAuto, kDense, kSparse };
inline constexpr int kDenseLoadFlowUnits = 100;

struct LoadFlowOptions {
  LoadFlowMethod method = LoadFlowMethod::kAuto;
  double t0_s = 0.0;     // [s] the instant the state is set at
  bool discrete = true;  // warp the reactances to the trapezoidal rule at dt (network/phasor.h)
  int max_iterations = 40;
  double tol_Hz = 1e-9;   // [Hz] frequency law mismatch
  double tol_pu = 1e-10;  // [-] magnitude law mismatch, per unit of the unit's E*
};

struct LoadFlowInverter {
  std::array<net::Complex, 3> u_o, i_o, u_bus;  // [V], [A] rms phasors at t = 0 of the angle
  double p_W = 0.0, q_var = 0.0;                // as its meter averages them
  double e_V = 0.0;                             // [V] phase rms of its reference
  double theta_rad = 0.0;                       // [rad] its reference angle at t0
};

struct LoadFlowResult {
  double omega_rad_s = 0.0;
  double omega_eff_rad_s = 0.0;  // warped (network/phasor.h)
  std::vector<net::Complex> v;   // node phasors (network nodes, then eliminated filter nodes)
  std::vector<LoadFlowInverter> inverters;  // by bank index
  bool sparse = false;                      // the path that solved it (LoadFlowMethod)
  int iterations = 0;
  // The phasor networks built (one per frequency tried, and per w + h of a fresh Jacobian with
  // the frequency free) and the orderings of their sparse LU: one per pattern, kept while the
  // frequency changes (the same factors as ordering each anew).
  int phasor_systems = 0, phasor_orderings = 0;
  // Each Newton step's largest component (rad, V or rad/s) before the step limit, in order: the
  // convergence history.
  std::vector<double> step_norms;
  double max_mismatch = 0.0;  // the largest law mismatch at the end (Hz or per unit)
};

// Solves the load flow of `net` (its inverters in `bank`, null for none, their outer loops in
// `outer`, null for none). Throws InputError naming the unit or element when it cannot.
LoadFlowResult loadFlow(const net::Network& net, const inv::InverterBank* bank,
                        const OuterLoops* outer, const LoadFlowOptions& options = {});

// Sets every state at options.t0_s from the result: the solver's node voltages, each element's
// (Element::setSteadyState), each inverter's filter and controller states, each outer loop's
// meter, angle and frequency, the PCC PLLs (locked) and synchroniser (offsets at zero).
void setSteadyState(const LoadFlowResult& r, net::Solver& solver, net::Network& net,
                    inv::InverterBank* bank, OuterLoops* outer,
                    const LoadFlowOptions& options = {});

}  // namespace mg::sync
