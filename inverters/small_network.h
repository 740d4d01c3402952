// The fused small-network step for inverter banks (network/small_step.h; issue 16, point 4).
//
// Criterion (makeSmallNetworkStep, decided once when the Solver is built):
//   - the solver steps on one thread;
//   - the network has exactly one InverterBank, of 1 to kMaxInverters inverters, every one at
//     switching fidelity with a hysteresis (SMC, SSMC) controller or at averaged fidelity (any
//     controller), with no dead time, its filter node either the bus node (no coupling) or
//     eliminated inside the bank (a coupling impedance, InverterBank::setLocalElimination);
//   - every other element (the passive bank's loads and lines, sources, switches) is stepped
//     through its own Element methods, whatever its kind.
// and per step (ready(), network/small_step.h): the factored system is diagonal after
// permutation (every BTF block 1x1, no off-diagonal block: one bus, or buses joined only
// through eliminated inverters) and its next solve is not the checked one. A topology change
// (a switch), the damping half steps and the first solve after a factorisation take the general
// loop; the fused step resumes at the next step that qualifies.
// Not fused: PWM and ideal inverters, dead time, more than kMaxInverters (the bank's lane loops
// are vectorised from 24 lanes on), several threads; the general loop runs them.
//
// The step, in one pass and in the general loop's order: per inverter the bank's beginStep
// (dc ramp, reference rotation, the sampled controller through the bank's own sampleAndControl,
// bridge, current limit, transitions) and the trapezoidal history of its three lanes; the rhs
// (the bank's node sums and the other elements' stampRhs, in element order); the diagonal solve
// inline (KluSolver::singletonRows()); the divergence guard; the updates (the bank's lanes, its
// per-inverter dc link and powers). The arithmetic is the bank's own (inverters/
// inverter_bank.cpp beginRun, historyLane, updateLane, updateInverters), restated here for
// one inverter at a time: tests/inverters/small_network_test.cpp runs every qualifying kind
// both ways (SolverOptions::fused_small_network) and compares every node voltage and every
// saved state bit for bit, so a change to the bank's kernels that this copy misses fails there.
#pragma once

#include <memory>

#include "network/network.h"
#include "network/small_step.h"

namespace mg::inv {

// More inverters than this run in the general loop (24 lanes: the bank's SIMD threshold).
inline constexpr int kSmallNetworkMaxInverters = 8;

// network/small_step.h's factory for networks holding an InverterBank (offered by the bank's
// constructor): a fused step, or null when the network does not qualify (criterion above).
std::unique_ptr<net::FusedStep> makeSmallNetworkStep(net::Network& network,
                                                     const net::LinearSystem& system, int threads);

}  // namespace mg::inv
