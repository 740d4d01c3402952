// The fused small-network step (issue 16, point 4): the hook through which a higher layer steps a
// small network in one kernel instead of the Solver's general loop.
//
// For one inverter and its load at dt = 1 us a general step is dominated by fixed costs: a
// virtual call and a run dispatch per element and phase, three-lane loops, the rhs bookkeeping
// of a bank built for thousands of inverters and the solver's own loops. A layer that knows its
// elements (inverters/small_network.h) can offer, through Network::offerFusedStep, a factory
// that inspects the network once and returns a FusedStep when the network qualifies (the
// factory states its criterion). The Solver (solver.h, SolverOptions::fused_small_network)
// takes the first offer that accepts the network and then, for every step that is a plain
// trapezoidal step (no topology change in that step, no damping half steps) with a factored
// system that is diagonal after permutation and needs no residual check (ready()), calls
// step() instead of its general loop. Everything else (events, switches, the clock, damping
// steps, snapshots, steady-state start) stays the Solver's.
//
// Contract: step() gives the same bits as the general loop would, in every value the elements
// hold and in the solution: the same operations in the same order (tests/inverters/
// small_network_test.cpp runs every qualifying kind both ways and compares every state bit).
#pragma once

#include <cstddef>
#include <memory>

#include "network/element.h"
#include "network/sparse.h"

namespace mg::net {

class Network;

class FusedStep {
 public:
  virtual ~FusedStep() = default;
  // Whether the next step may be fused: the system is factored, diagonal after permutation
  // (KluSolver::singletonsDiagonal()) and its next solve is not the checked one.
  virtual bool ready() const = 0;
  // One full trapezoidal step over [step.t0_s, step.t1_s] on the solution x (node voltages at
  // t0 on entry, at t1 on return): every element's beginStep, the rhs, the solve, the
  // divergence guard (|x[n]| <= limit[n], NaN failing) and the updates. Returns the first node
  // that failed the guard (the updates not run, as in the general loop), or -1.
  virtual std::ptrdiff_t step(const StepContext& step, double* x, const double* limit) = 0;
};

// Returns a FusedStep for `network` (whose system is `system`, stepped on `threads` threads),
// or null when the network does not qualify.
using FusedStepFactory = std::unique_ptr<FusedStep> (*)(Network& network,
                                                        const LinearSystem& system, int threads);

}  // namespace mg::net
