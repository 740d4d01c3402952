// The outer-loop parts of a case (case.proto OuterLoop, Secondary, Pcc) mapped onto the sync/
// parameter structs, one function per message, as inverter_params.h does for the inverter; their
// defaults and their validation (sync's own makeCoeffs checks, plus the case's references).
#pragma once

#include <string>
#include <vector>

#include "cases/case.pb.h"
#include "sync/outer_loops.h"

namespace mg::cases {

// True if the inverter has an outer loop other than NONE.
bool hasOuterLoop(const Inverter& m);
// True if any inverter of the case has one.
bool hasOuterLoops(const Case& c);
// True if the case has a pcc whose breaker exists and is closed at t = 0 (solver.init
// STEADY_STATE models a PCC only then).
bool pccClosedAtStart(const Case& c);
sync::OuterMode toOuterMode(OuterLoop::Mode m);  // NONE is not a sync mode: MG_ASSERT

// S_n, E_n, f_n of the percentage gains (OuterLoop.s_rated_VA, reference.v_rms_V, f_nominal).
sync::Rating toRating(const Inverter& m, double f_nominal_Hz);
sync::PowerMeterParams toPowerMeterParams(const OuterLoop::Meter& m);
sync::DroopParams toDroopParams(const OuterLoop::Droop& m, const sync::Rating& rating);
sync::VsmParams toVsmParams(const OuterLoop::Vsm& m, const sync::Rating& rating);
sync::Setpoints toSetpoints(const OuterLoop::Setpoints& m);
// The whole unit; `inverter` is its index in the bank (= in the case).
sync::OuterLoopParams toOuterLoopParams(const Inverter& m, int inverter, double f_nominal_Hz);
// Period of the first inverter with an outer loop; secondary control as in the case.
sync::OuterLoopsParams toOuterLoopsParams(const Case& c);
sync::SecondaryParams toSecondaryParams(const Secondary& m, double f_nominal_Hz);
sync::PllParams toPllParams(const Pcc::Pll& m, double f_nominal_Hz);
sync::SynchroniserParams toSynchroniserParams(const Pcc::Synchroniser& m);

// Fills every optional outer-loop field left out (after the inverters' own defaults).
void fillOuterLoopDefaults(Case& c);

// A problem of the outer-loop parts of a case: where (inverter index, or -1 for Case.secondary
// / Case.pcc), the field path below that message ("droop.p_droop_pct"; "" for the message) and
// the text, which names the element and the field.
struct OuterLoopProblem {
  int inverter = -1;
  std::string block;  // "outer_loop", "secondary" or "pcc"
  std::string field;  // below the block, '.'-separated; may be empty
  std::string message;
};
std::vector<OuterLoopProblem> validateOuterLoops(const Case& c);

}  // namespace mg::cases
