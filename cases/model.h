// The built model of a case (internal to cases/): what Simulation's constructor builds
// (cases/build.cpp) and what the run loop (cases/run.cpp), the summary (cases/summary.cpp) and
// the records (cases/records.cpp) read.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <numbers>
#include <string>
#include <utility>
#include <vector>

#include "cases/build.h"
#include "cases/window_tap.h"
#include "inverters/inverter_bank.h"
#include "network/network.h"
#include "network/solver.h"
#include "sync/inverter_bank_target.h"
#include "sync/outer_loops.h"

namespace mg::cases {

inline constexpr double kRadPerDeg = std::numbers::pi / 180.0;

// Above this the metric windows' in-memory samples (or the COMTRADE record) would be a risk to
// the machine.
inline constexpr double kMaxMetricBytes = 4.0 * 1024 * 1024 * 1024;

// A recorded signal: waveforms.csv column and where its value lives.
struct Channel {
  std::string column;  // <element>_<quantity>_<phase>_<unit>
  const double* source = nullptr;
  std::string element, quantity, phase, unit;
  std::string group;  // plot: one PNG per probe group
};

struct WindowPlan {
  const Window* spec = nullptr;
  Tap tap;
  struct BusTap {
    int bus = 0;                  // index in the case
    std::array<int, 3> v_peak{};  // reductions (peak)
    int stream = 0;               // Tap::bus: f_Hz and the rms over its cycles, streamed
  };
  struct InverterTap {
    int inv = 0;              // index in the bank and the case
    std::array<int, 3> uo{};  // series
    std::array<int, 3> e{};   // reductions (Tap::error)
    std::array<int, 3> i_f_peak{}, margin_min{};
    int p = 0, q = 0;  // sums
    int f_outer = -1;  // the outer loop's f (series), if it has one
    std::array<std::int64_t, 3> transitions_at_t0{}, transitions{};
    // The bank's other counters over the window (inverter_bank.h): transitions the limiter
    // caused, steps it overrode, samples outside the precision region, samples taken.
    std::array<std::int64_t, 3> limiter_at_t0{}, limiter{}, outside_at_t0{}, outside{};
    std::int64_t limited_at_t0 = 0, limited = 0, samples_at_t0 = 0, samples = 0;
    int p_cycles = -1, q_cycles = -1, f_cycles = -1;  // block means (Tap::blockMeans)
    std::int64_t cycle_steps = 0;                     // steps per nominal cycle
  };
  // A line, breaker, source or fault (cases/kinds/branch.cpp): its phase currents and its end
  // buses' voltages kept whole for the window (series), for metrics::branchWindow.
  struct BranchTap {
    const char* kind = "";  // "line", "breaker", "source", "fault"
    std::string name;
    std::array<int, 3> i{-1, -1, -1};           // series of each phase's current; -1: none (0 A)
    std::array<double, 3> sign{1.0, 1.0, 1.0};  // the phase current is sign * the series
    int from = -1, to = -1;  // buses (index in the case); to: lines and transformers only
    std::array<int, 3> i_to{-1, -1, -1};  // series of the to end's current (transformers)
    std::int64_t dc_from = 0;             // samples into the window (the application)
  };
  std::vector<BusTap> buses;
  std::vector<InverterTap> inverters;
  std::vector<BranchTap> branches;
  // The voltage series of the buses the window keeps whole (probed buses, branches' ends).
  std::map<int, std::array<int, 3>> bus_voltages;
};

// The built model of one case: the network with its elements, the solver, the probes resolved to
// typed pointers, the metric windows and the COMTRADE buffers.
struct Model {
  Case spec;
  std::vector<std::string> overrides;
  std::string origin;     // the case file, or "<default case>"
  Shortening shortening;  // what an override of t_end_s dropped or clipped (case_loader.h)
  double dt = 0.0;
  std::int64_t last_step = 0;
  bool ran = false;
  // Snapshots (cases/snapshot.h): the step the run starts from (0, or the restored snapshot's),
  // the snapshot it continues ("" from t = 0), and the step at which it writes one (-1: none).
  std::int64_t start_step = 0;
  std::string continued_from;
  std::int64_t snapshot_step = -1;
  bool snapshot_written = false;
  // Events applied between steps (Simulation::apply), each with the time it acted at as t_s.
  std::vector<Event> applied_events;

  // The outer loops' target refers to the bank; it outlives the network that owns both.
  std::unique_ptr<sync::InverterBankTarget> outer_target;
  std::unique_ptr<net::Network> net;
  std::unique_ptr<net::Solver> solver;
  inv::InverterBank* bank = nullptr;
  sync::OuterLoops* outer = nullptr;  // null without outer loops
  OuterTrace trace;
  std::int64_t trace_every = 0;  // steps; 0: no trace
  std::vector<int> trace_units;  // outer-loop unit of each traced inverter, resolved once
  std::map<std::string, net::ThreePhaseSource*> sources;
  std::map<std::string, net::LineProbe> lines;
  std::map<std::string, net::SwitchGroup*> breakers, faults, load_switches;
  std::map<std::string, net::Transformer*> transformers;
  std::map<std::string, double> transformer_taps;  // tap_pu, the xfmr:<name>:tap channel's value

  std::vector<ProbeSpec> probes;  // spec.probes() parsed once (build), for the windows' plans
  std::vector<Channel> channels;
  std::vector<WindowPlan> windows;
  // The windows' samples split by the chunk of the solver's fused phase that writes each signal,
  // so that the run takes them inside its phases without a stop (net::PhaseSampler); false where
  // the solver cannot tell for some signal: they are taken at stops (planWindows).
  bool windows_in_phase = false;
  // The same for the recorder's rows (run.cpp, splitRecorder), set when the run starts.
  bool rows_in_phase = false;
  struct StateNominal {
    double i_A, vdc_V;                 // [A] filter current, [V] dc link
    std::array<const double*, 3> i_f;  // the signals checked, resolved once
    const double* vdc;
  };
  std::vector<StateNominal> state_nominals;  // per inverter, for checkStates

  // COMTRADE: channels in memory at their own rate, and the switch states, over the steps
  // [ct_first, ct_last] (the run, or comtrade.pre_s / post_s around comtrade.event at step
  // ct_trigger), sampled where (n - ct_first) is a multiple of ct_every. ct_start: the first step
  // recorded (later than ct_first in a run continued from a snapshot), -1 before it.
  std::vector<Channel> ct_channels;
  std::int64_t ct_every = 1;
  std::int64_t ct_first = 0, ct_last = 0, ct_trigger = 0, ct_start = -1;
  std::vector<double> ct_times;
  std::vector<std::vector<double>> ct_values;
  std::vector<std::pair<std::string, net::SwitchGroup*>> ct_switches;
  std::vector<std::vector<std::uint8_t>> ct_status;

  // Build (cases/build.cpp): each element kind's build (cases/kinds.h) in registry order.
  void build(const LoadedCase& loaded);
  void buildNetwork();
  void buildOuterLoops(std::unique_ptr<inv::InverterBank>& bank_owner);  // kinds/outer_loop.cpp
  void scheduleEvents();                                                 // kinds/event.cpp
  void buildSolver(const SourceMap& sources);
  void initialise(const SourceMap& sources);  // solver.init STEADY_STATE (cases/build.cpp)
  std::vector<Channel> resolve(const std::vector<ProbeSpec>& probes) const;  // cases/kinds.cpp
  void planWindows();                                                        // kinds/window.cpp
  void nominalStates();
  void planComtrade();
  // The element that owns network node `column` ("node b3.a of bus 'b3'"), and where it is in
  // the case file, for a singular matrix.
  std::string nodeLabel(int column) const;
  std::string nodeWhere(int column, const SourceMap* sources) const;

  // Run (cases/run.cpp).
  void sample(std::int64_t n);
  void sampleWindows(std::int64_t n);  // sample()'s metric windows
  // Fewer signals sampled in a step than this stay on the calling thread (a fork-join costs
  // about as much as sampling 500 of them).
  static constexpr std::size_t kParallelWindowSignals = 512;
  void snapshotCounters(WindowPlan::InverterTap& t, bool at_t0, bool at_t1) const;
  // DivergenceError at t_s for the first inverter whose filter current or dc-link voltage is not
  // finite or beyond solver.voltage_limit_pu of its nominal (the inverters in order; each one's
  // badState, then throwBadState).
  void checkStates(double t_s) const;
  // Inverter i's first state out of bounds: 0-2 the filter current's phase, 3 the dc link; -1
  // none.
  int badState(int i) const;
  double stateValue(int i, int which) const;
  [[noreturn]] void throwBadState(double t_s, int i, int which, double value) const;

  // Summary (cases/summary.cpp): the windows' metrics, for the steps reached so far (or up to
  // step `reached`, if >= 0).
  Json metricsJson(std::int64_t reached = -1) const;
};

// An event acting at time t_s between steps (Simulation::apply, cases/kinds/event.cpp): checked as
// the case's events are (InputError "apply: event: ..." listing every problem, before it acts),
// then its action run.
void applyEvent(Model& m, const Event& e, double t_s);
// The event as one line of text format, for summary.json's "applied_events".
std::string eventText(const Event& e);

// Adds "clipped": true and "t1_s_case" (its end as the case file wrote it) to a window's entry in
// summary.json if the shortening clipped it to the run's end (cases/kinds/window.cpp).
void markClipped(const Model& m, const WindowPlan& w, Json& entry);

// A metric window as each kind's taps see it (cases/kinds/window.cpp).
struct WindowSpan {
  std::size_t length = 0;  // [steps]
  double dt_s = 0.0;
  double band_V = 0.0;  // the window's band_V, NaN without one
  // Where the metrics' line span (the last whole cycles of f_Hz) starts in the window, or 0 (the
  // whole window) without one.
  std::int64_t lineFrom(double f_Hz) const;
};

// Per window, the droop and VSM units' P, Q and ratings, for the sharing error.
struct Sharing {
  std::vector<std::string> names;
  std::vector<double> p, q, s;
};
using SharingByWindow = std::map<std::string, Sharing>;

// Each kind's window metrics, beside its descriptor: the signals its taps record
// (kinds/window.cpp calls them) and its entries of summary.json (cases/summary.cpp calls them).
void tapBus(const Model& m, WindowPlan& plan, int bus, const WindowSpan& span);  // kinds/bus.cpp
void tapInverter(const Model& m, WindowPlan& plan, int inv,
                 const WindowSpan& span);  // inverter.cpp
// Only windows the run got through (the step `reached`); a failed run reports those it completed.
Json busesJson(const Model& m, std::int64_t reached);
// Branches (cases/kinds/branch.cpp): every fault and each line, breaker and source with a current
// probe, in every window that lists no elements or lists it; their summary.json lists (faults:
// "faults"; the others: "branches"). The bus voltage series a window keeps (probed buses, the
// branches' ends), for their sequence voltages.
// A branch's phase currents as its kind's file gives them (tapLine in kinds/line.cpp, ...): a
// pointer per phase (null: no current in that phase) times a sign, and its end buses.
struct BranchCurrents {
  const char* kind = "";
  std::string name;
  std::array<const double*, 3> i{};
  std::array<double, 3> sign{1.0, 1.0, 1.0};
  std::string from, to;  // to: "" but for lines and transformers
  // A transformer's winding-2 line currents into bus `to` (metrics::BranchSamples::i_to); null:
  // the current at the to end is i.
  std::array<const double*, 3> i_to{};
};
BranchCurrents lineCurrents(const Model& m, const std::string& name);         // kinds/line.cpp
BranchCurrents breakerCurrents(const Model& m, const std::string& name);      // kinds/breaker.cpp
BranchCurrents sourceCurrents(const Model& m, const std::string& name);       // kinds/source.cpp
BranchCurrents faultCurrents(const Model& m, const std::string& name);        // kinds/fault.cpp
BranchCurrents loadCurrents(const Model& m, const std::string& name);         // kinds/load.cpp
BranchCurrents transformerCurrents(const Model& m, const std::string& name);  // transformer.cpp
// summary.json's sequence fields <q>0_<unit>, <q>0_deg, <q>1_..., <q>2_... of s.
void sequenceJson(const metrics::Sequence& s, const char* q, const char* unit, Json& j);
void tapBranches(const Model& m, WindowPlan& plan,
                 const std::function<bool(const std::string&)>& wanted);
Json faultsJson(const Model& m, std::int64_t reached);
Json branchesJson(const Model& m, std::int64_t reached);
const std::array<int, 3>* busVoltageSeries(const WindowPlan& w, int bus);
bool probedBus(const Model& m, const std::string& bus);
Json invertersJson(const Model& m, std::int64_t reached, SharingByWindow& sharing);
Json sharingJson(const Model& m, const SharingByWindow& sharing);

}  // namespace mg::cases
