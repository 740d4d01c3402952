// Three-phase four-wire nodal network: buses with phases a, b, c over a grounded reference,
// internal nodes, elements, switches and timed events.
//
// Builders turn three-phase data into the items of the network's one PassiveBank
// (passive_bank.h), created at the first builder call that needs it, and into elements:
//   line:   coupled series R-L from sequence data, Zs = (2 Z1 + Z0)/3, Zm = (Z0 - Z1)/3 (its
//           companion computed per sequence, PassiveBank::addRl3), and half the shunt
//           capacitance matrix (Cs = (2 C1 + C0)/3, Cm = (C0 - C1)/3) at each end;
//   load:   constant impedance from P, Q at a nominal line-to-line voltage, series or parallel,
//           star (grounded, through a neutral resistance, or floating) or delta, on all three
//           phases or on chosen ones (a leg per phase of a star, per phase pair of a delta), with
//           optionally a ZIP law on top (network/zip_load.h);
//   source: three-phase Thevenin source e_k = sqrt(2/3) V_ll sin(theta(t) + phi - k 2 pi/3)
//           behind R-L, amplitude, frequency and phase changed by events (theta continuous);
//   breaker, switch and fault poles: resistive switches that refactor the matrix when they
//           change state.
#pragma once

#include <array>
#include <functional>
#include <memory>
#include <string>
#include <unordered_map>
#include <vector>

#include "network/element.h"
#include "network/passive_bank.h"
#include "network/small_step.h"
#include "network/transformer.h"
#include "network/zip_load.h"

namespace mg::net {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using Nodes3 = std::array<NodeId, 3>;
constexpr Nodes3 kGround3{kGround, kGround, kGround};

struct Bus {
  std::string name;
  Nodes3 nodes;
};

struct LineParams {
  double r1_ohm = 0.0;  // [ohm] positive-sequence series resistance, whole line
  double l1_H = 0.0;    // [H]
  double r0_ohm = 0.0;  // [ohm] zero sequence
  double l0_H = 0.0;    // [H]
  double c1_F = 0.0;    // [F] positive-sequence shunt capacitance, whole line (0: no shunt)
  double c0_F = 0.0;    // [F] zero sequence
};

enum class LoadConnection { kStarGrounded, kStarFloating, kDelta };
enum class LoadArrangement { kParallel, kSeries };

struct LoadParams {
  double p_W = 0.0;         // [W] three-phase active power at nominal voltage
  double q_var = 0.0;       // [var] three-phase reactive power (> 0 inductive, < 0 capacitive)
  double v_ll_rms_V = 400;  // [V] nominal line-to-line rms voltage
  double f_Hz = 50.0;       // [Hz] frequency at which Q is given
  LoadConnection connection = LoadConnection::kStarGrounded;
  LoadArrangement arrangement = LoadArrangement::kParallel;
  double neutral_r_ohm = 0.0;  // [ohm] star point to ground (grounded star only)
  // The legs. A star: any non-empty subset of a, b, c in that order ("a", "bc", "abc"), each a
  // leg from its phase to the star point (at least two for a floating star). A delta: "ab",
  // "bc" or "ca" (one leg between the two phases) or "abc" (the legs ab, bc, ca).
  std::string phases = "abc";
  // false: p_W and q_var are the total of the legs, split equally. true: leg_p_W[j] and
  // leg_q_var[j] are leg j's [W] and [var] (j in the order of the legs; p_W, q_var unused).
  bool per_leg = false;
  std::array<double, 3> leg_p_W{};
  std::array<double, 3> leg_q_var{};
  // A ZIP law on the legs (network/zip_load.h); false: constant impedance.
  bool has_zip = false;
  ZipParams zip{};
};

// One phase's leg of a load as the builder makes it (addLoad): parallel, a resistance r (if
// p > 0), an inductance l (if q > 0) or a capacitance c (if q < 0) side by side; series, r in
// series with l (q >= 0) or with c (q < 0). 0: no such item. Per phase of the star, or per
// phase pair of the delta.
struct LoadLeg {
  double r_ohm = 0.0;
  double l_H = 0.0;
  double c_F = 0.0;
};
LoadLeg loadLeg(const LoadParams& p);  // a balanced three-phase load's leg (p_W / 3, q_var / 3)

// The legs of a load as addLoad builds them: leg j runs from phase phase[j] to the star point
// (star) or to phase (phase[j] + 1) % 3 (delta: 0 ab, 1 bc, 2 ca), with impedances leg[j] from
// its P and Q at its voltage (v_ll / sqrt 3 for a star, v_ll for a delta). count 0: phases not
// valid for the connection (legPhases).
struct LoadLegs {
  int count = 0;
  std::array<int, 3> phase{};
  std::array<LoadLeg, 3> leg{};
  std::array<double, 3> p_W{};    // [W] each leg's P at its nominal voltage
  std::array<double, 3> q_var{};  // [var]
};
LoadLegs loadLegs(const LoadParams& p);
// The legs' phases of `phases` for a star or a delta (as above); 0 if not valid.
int legPhases(const std::string& phases, bool delta, std::array<int, 3>& phase);

// One sequence of a line as the builder makes it (addLine): series R-L and the shunt
// capacitance of the whole line (half of it at each end). Zero-sequence series data left at 0
// are the positive sequence's (uncoupled phases), as is a zero-sequence capacitance of 0.
struct LineSequence {
  double r_ohm = 0.0;
  double l_H = 0.0;
  double c_F = 0.0;
};
struct LineSequences {
  LineSequence positive, zero;
};
LineSequences lineSequences(const LineParams& p);

// The smallest companion impedance [ohm] (R + 2L/dt of a series R-L, dt/(2C) of a capacitor, a
// switch's resistance) per volt of the peak phase voltage at its nodes, for which the solve
// resolves the item's current (issue 12). A branch current is the voltage across the branch
// times its conductance, and the solve gives the node voltages to a few 1e-16 of their size, so
// through an impedance z next to a peak phase voltage V the current carries an error of about
// 3e-16 V / z however accurate the rest is. The criterion is an error below 1e-5 A; measured
// (tests/network/network_test.cpp, SourceCurrentErrorIsTheVoltageRoundingOverTheImpedance, a
// 400 V source behind r feeding 55 A rms): the error is 1.7 to 2.9 times 1e-16 V / r from
// r = 1e-3 to 1e-21 ohm (4.2e6 A at 1e-20 ohm), so 1e-5 A is reached at 2.9e-11 ohm per volt;
// the bound, a factor 3.4 above, gives 2.1e-6 A (3.3e-8 ohm at 400 V, 9e-5 ohm at 1.1 MV: below
// the default breaker's 1e-4 ohm at any grid voltage in use).
inline constexpr double kMinImpedanceOhmPerVolt = 1e-10;

// The largest ratio between a line's zero- and positive-sequence companion impedances (and
// between its sequence capacitances) whose weaker sequence the phase-domain matrices still hold
// (issue 12). Y = sequenceToPhase(Y1, Y0) stamps self (2 Y1 + Y0)/3 and mutual (Y0 - Y1)/3, and
// the solve recovers the weaker sequence from their difference, to a few 1e-16 of the stronger.
// The criterion is a relative error of 1e-6 in the weaker sequence's current; measured
// (tests/network/network_test.cpp, SlgFaultCurrentErrorGrowsWithTheSequenceRatio, an SLG fault
// behind a line with r0 = ratio r1): the error is up to 2.7e-16 times the ratio (1.2e-10 at 1e6,
// 1.5e-6 at 1e10, 15 % at 1e15), so 1e-6 is reached at 4e9, a factor 4000 beyond the bound.
// Real lines and cables have Z0/Z1 between about 1 and 10 and C0/C1 between 0.3 and 1.
inline constexpr double kMaxSequenceRatio = 1e6;

struct SourceParams {
  double v_ll_rms_V = 400.0;  // [V] line-to-line rms emf
  double f_Hz = 50.0;         // [Hz]
  double phase_rad = 0.0;     // [rad] phase of phase a at t = 0
  double r_ohm = 1e-3;        // [ohm] series resistance per phase
  double l_H = 0.0;           // [H] series inductance per phase
};

struct FaultParams {
  enum class Kind { kSlg, kLl, kLlg, kThreePhase, kThreePhaseGround };
  Kind kind = Kind::kSlg;
  std::string phases = "a";   // SLG: one phase; LL and LLG: two; three-phase: "abc"
  double r_fault_ohm = 1e-3;  // [ohm] per faulted phase
  bool interrupt_at_zero = true;
};

// Three-phase Thevenin source: a coupled R-L branch from ground to the bus with its emf.
class ThreePhaseSource : public RlBranch<3> {
 public:
  ThreePhaseSource(std::string name, const Nodes3& bus, const SourceParams& p, double dt_s);
  // Changes at time t keep the angle continuous; a phase step is a jump of phi.
  void setAmplitude(double v_ll_rms_V) { amplitude_ = std::sqrt(2.0 / 3.0) * v_ll_rms_V; }
  void setFrequency(double f_Hz, double t_s);
  void setPhase(double phase_rad) { phase_ = phase_rad; }
  double angle(double t_s) const { return theta_ref_ + omega_ * (t_s - t_ref_) + phase_; }
  Vec3 emfAt(double t_s) const;
  double omega_rad_s() const { return omega_; }
  double amplitude_V() const { return amplitude_; }  // [V] phase peak
  void saveState(StateWriter& w) const override;
  void restoreState(StateReader& r) override;

 protected:
  void emf(const StepContext& step, Vec& e0, Vec& e1) const override;
  // The emf's phasors at its own frequency (the load flow runs the network at it).
  Eigen::Matrix<Complex, 3, 1> emfPhasor(const PhasorSolution& at) const override;

 private:
  double amplitude_, omega_, phase_;
  double theta_ref_ = 0.0, t_ref_ = 0.0;
};

// A three-pole switching device between two buses (breaker), or the poles of a fault.
struct SwitchGroup {
  std::string name;
  std::vector<Switch*> poles;
  void command(bool close) {
    for (Switch* s : poles) s->command(close);
  }
};

class Network {
 public:
  explicit Network(double dt_s) : dt_s_(dt_s) {}
  double dt_s() const { return dt_s_; }

  // Nodes and buses. Names are unique; a bus's phase nodes are "<bus>.a" etc.
  NodeId addNode(const std::string& name);
  const Bus& addBus(const std::string& name);
  const Bus& bus(const std::string& name) const;  // throws InputError if unknown
  bool hasBus(const std::string& name) const { return bus_index_.count(name) > 0; }
  int nodeCount() const { return static_cast<int>(node_names_.size()); }
  const std::string& nodeName(NodeId n) const { return node_names_[n]; }
  NodeId node(const std::string& name) const;  // throws InputError if unknown
  const std::vector<Bus>& buses() const { return buses_; }

  // Takes ownership; returns the element for probing and control.
  template <class E>
  E* add(std::unique_ptr<E> e) {
    E* raw = e.get();
    elements_.push_back(std::move(e));
    if constexpr (std::is_base_of_v<Switch, E>) switches_.push_back(raw);
    return raw;
  }
  const std::vector<std::unique_ptr<Element>>& elements() const { return elements_; }
  const std::vector<Switch*>& switches() const { return switches_; }

  // Three-phase builders. Lines and loads become items of the passive bank.
  LineProbe addLine(const std::string& name, const std::string& from_bus, const std::string& to_bus,
                    const LineParams& p);
  // The ZIP element of a load with has_zip, else null.
  ZipLoad* addLoad(const std::string& name, const std::string& bus, const LoadParams& p);
  ThreePhaseSource* addSource(const std::string& name, const std::string& bus,
                              const SourceParams& p);
  // A two-winding transformer, winding 1 at bus1, winding 2 at bus2 (transformer.h); a YYN0's
  // winding-1 star point is a node of its own, "<name>.n1".
  Transformer* addTransformer(const std::string& name, const std::string& bus1,
                              const std::string& bus2, const TransformerParams& p);
  SwitchGroup* addBreaker(const std::string& name, const std::string& from_bus,
                          const std::string& to_bus, const SwitchParams& p);
  SwitchGroup* addFault(const std::string& name, const std::string& bus, const FaultParams& p);
  SwitchGroup* switchGroup(const std::string& name);  // throws InputError if unknown
  // The bank holding the lines and loads; null until a builder needed it.
  PassiveBank* passiveBank() { return passive_; }
  const PassiveBank* passiveBank() const { return passive_; }

  // Timed events: run at the start of the first step whose time is >= t (to half a step).
  void schedule(double t_s, std::string label, std::function<void(double t_s)> action);
  struct Event {
    std::int64_t step;
    std::string label;
    std::function<void(double)> action;
  };
  std::vector<Event>& events() { return events_; }

  // Fused small-network steps offered by higher layers (small_step.h); the Solver asks them in
  // order of offer and takes the first that accepts the network. Offering twice is one offer.
  void offerFusedStep(FusedStepFactory f) {
    for (FusedStepFactory g : fused_steps_)
      if (g == f) return;
    fused_steps_.push_back(f);
  }
  const std::vector<FusedStepFactory>& fusedSteps() const { return fused_steps_; }

 private:
  PassiveBank& passives();  // creates and adds the bank at the first call
  double dt_s_;
  std::vector<std::string> node_names_;
  std::unordered_map<std::string, NodeId> node_index_;
  std::vector<Bus> buses_;
  std::unordered_map<std::string, std::size_t> bus_index_;
  std::vector<std::unique_ptr<Element>> elements_;
  std::vector<Switch*> switches_;
  PassiveBank* passive_ = nullptr;  // owned by elements_
  std::vector<std::unique_ptr<SwitchGroup>> groups_;
  std::vector<Event> events_;
  std::vector<FusedStepFactory> fused_steps_;
};

}  // namespace mg::net
