// The verdict on a run (summary.json "health"; cases/README.md, "Health"): what each inverter
// window adds to summary.json, the findings drawn from them, and the warnings `validate` gives
// before a run from the case alone.
//
// A finding is one of (a window's kinds only in steady windows, case.proto Window.steady):
//   current_limited     steady window, the limiter overrode the controller in more than
//                       kLimitedFraction of the window's steps;
//   not_settled         steady window, a trend or oscillation test of P, Q, f or |u| failed;
//   precision_margin    steady window, the precision margin was negative at some sample;
//   oscillation         any window: the P cycle means of some units swing by more than
//                       kOscillationShare of their rating around their trend, with a mode of
//                       damping ratio below kPoorDamping (its frequency, damping, the units);
//   switching_frequency any window: a phase switched faster than 1 / (2 t_di) (the fastest the
//                       controller can), with the share the current limiter caused;
//   switching_ripple    per inverter: the estimated peak-to-peak ripple of i_f (hysteresis
//                       controllers v_dc t_di / L_f, sine-PWM v_dc / (2 L_f f_carrier)) above
//                       kRippleShare of the rated peak current sqrt2 S / (3 V_rms).
// Each finding has a name, "<kind>[:<window>][:<inverter>]", unique in the run. The verdict is
// "suspect" with any finding, else "ok".
#pragma once

#include <string>
#include <vector>

#include "cases/json.h"

namespace mg::cases {

struct Model;
struct WindowPlan;
class Case;

namespace health {

inline constexpr double kLimitedFraction = 0.05;
inline constexpr double kSettleShare = 0.01;            // P, Q: of the rating S
inline constexpr double kSettleFrequencyHz = 0.005;     // f
inline constexpr double kSettleMagnitudeShare = 0.005;  // |u|: of the reference's peak
inline constexpr double kOscillationShare = 0.02;       // of the rating S, peak to peak
inline constexpr double kPoorDamping = 0.05;
inline constexpr double kRippleShare = 0.5;

// The inverter's rating S [VA]: its outer loop's s_rated_VA, else |rating.p_W + j rating.q_var|.
double ratedVa(const Model& m, int inverter);

}  // namespace health

// The health fields of inverter window `t` of window `w`, added to `wj` (summary.json).
void addWindowHealth(const Model& m, const WindowPlan& w, int tap, Json& wj);
// summary.json "health" from the summary's inverters (their windows' health fields).
Json healthJson(const Model& m, const Json& inverters);
// Design warnings from the case alone (validate): ripple against the current limit, the LC
// resonance against the sampling rate, dt against the smallest time constant found.
std::vector<std::string> designWarnings(const Case& c);

}  // namespace mg::cases
