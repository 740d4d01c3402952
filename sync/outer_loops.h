// The outer loops of a microgrid as one network element: for each grid-forming inverter a power
// meter and a droop, VSM or isochronous controller producing (E, w, theta), optional central
// secondary frequency restoration, and an optional PCC synchroniser (two SRF-PLLs and the
// matching loop, synchroniser.h) that closes a breaker onto a grid.
//
// Timing. The element has no conductances; it runs in beginStep at its own Rate (every
// ts_s / dt network steps, core/tasks.h), reading the state at t0 = n dt (the last solution,
// probes of the target) and giving each inverter the reference held over [t0, t0 + Ts):
//     u_a(t) = sqrt2 E sin(theta + w (t - t0))     (GfmTarget::setReference)
// Ordering rule: the element must come BEFORE the element that samples the reference in its own
// beginStep (the inverter bank) in the network's element list, so that the bank's controllers
// due at t0 already see the new reference: create the bank, add its inverters, create the outer
// loops on it, Network::add the outer loops, then Network::add the bank. checkOrder() verifies
// it (InputError otherwise). Sources that evaluate the reference in stampRhs (ideal_gfm.h) have
// no constraint.
//
// Per sample, in this order:
//   1. supervisory, serial: secondary PI on the mean frequency of the participating units at
//      the previous sample (fixed order, secondary.h); PCC PLLs on both sides of the breaker and
//      the synchroniser; when it reports ready (and auto_close), the breaker is commanded closed
//      (it acts at the next step, network/solver.h) and the offsets are released;
//   2. units, in parallel (the solver's executor, from kParallelMinUnits units on): meter ->
//   controller with
//      the supervisory offsets; each iteration writes only its own unit's state;
//   3. references written to the target, serial, in unit order.
// Results are bit-identical for any number of threads: no reductions in parallel.
// Mode changes (setMode) are bumpless in angle and frequency: the new controller continues from
// the last command (angle.h Rotor).
#pragma once

#include <complex>

#include <cstdint>
#include <string>
#include <vector>

#include "core/tasks.h"
#include "network/network.h"
#include "sync/droop.h"
#include "sync/isochronous.h"
#include "sync/pll.h"
#include "sync/power_meter.h"
#include "sync/secondary.h"
#include "sync/synchroniser.h"
#include "sync/target.h"
#include "sync/vsm.h"

namespace mg::sync {

enum class OuterMode { kDroop, kVsm, kIsochronous };
const char* toString(OuterMode m);  // "droop", "vsm", "isochronous"

// One inverter's outer loop.
struct OuterLoopParams {
  int inverter = 0;  // index in the target
  OuterMode mode = OuterMode::kDroop;
  PowerMeterParams meter;
  DroopParams droop;
  VsmParams vsm;
  Setpoints setpoints;
  double theta0_rad = 0.0;  // [rad] reference angle at the first sample
  bool secondary = true;    // receives (and is measured by) secondary control, when enabled
  bool synchronise = true;  // receives the PCC synchroniser's offsets, when there is one
};

struct OuterLoopsParams {
  double ts_s = 100e-6;            // [s] outer-loop period, a whole multiple of dt
  std::int64_t offset_steps = 0;   // [steps] the samples fall at (offset + m every) dt
  bool secondary_enabled = false;  // secondary frequency restoration on from t = 0
  SecondaryParams secondary;
};

// Point of common coupling: the breaker between the microgrid (local side) and the grid.
struct PccParams {
  net::Nodes3 grid_nodes{net::kGround, net::kGround, net::kGround};   // grid side, a b c
  net::Nodes3 local_nodes{net::kGround, net::kGround, net::kGround};  // microgrid side
  PllParams pll;                                                      // both PLLs
  SynchroniserParams sync;
  bool matching = true;    // true: synchronising from t = 0 (breaker open); false: released
  bool auto_close = true;  // close the breaker when ready
};

enum class OuterSignal {
  kP,      // [W] filtered active power
  kQ,      // [var] filtered reactive power
  kPinst,  // [W] instantaneous p
  kQinst,  // [var] instantaneous q
  kU,      // [V] filtered phase rms terminal voltage
  kE,      // [V] reference magnitude (phase rms)
  kF,      // [Hz] reference frequency
  kTheta,  // [rad] reference angle at the last sample
  kCount
};
const char* signalName(OuterSignal s);  // "P", "Q", "p", "q", "U", "E", "f", "theta"
const char* signalUnit(OuterSignal s);  // "W", "var", "W", "var", "V", "V", "Hz", "rad"

enum class PccSignal {
  kGridF,        // [Hz] grid-side PLL frequency
  kGridU,        // [V] grid-side phase rms
  kLocalF,       // [Hz] local-side PLL frequency
  kLocalU,       // [V] local-side phase rms
  kAngleError,   // [rad] wrap(theta_grid - theta_local)
  kDf,           // [Hz] synchroniser frequency offset
  kDe,           // [V] synchroniser magnitude offset
  kReady,        // [-] 1 when ready to close
  kGridLocked,   // [-] 1 when the grid-side PLL is locked
  kSecondaryDf,  // [Hz] secondary-control offset (not PCC, but supervisory too)
  kCount
};

class OuterLoops : public net::Element {
 public:
  static constexpr int kParallelMinUnits = 64;

  // Throws InputError if ts_s is not a whole multiple of dt_s or the secondary parameters are
  // invalid. `target` must outlive the element.
  OuterLoops(std::string name, GfmTarget& target, double dt_s, const OuterLoopsParams& p);

  // Validates (every problem, naming the unit), writes the initial reference (E*, f*, theta0)
  // to the target and returns the unit index. All units are added before the first step.
  int add(const OuterLoopParams& p);
  int size() const { return static_cast<int>(units_.size()); }
  const OuterLoopParams& params(int unit) const { return units_[unit].params; }
  int unitOf(int inverter) const;  // -1 if no unit drives it

  // A PCC synchroniser; `breaker` (may be nullptr) is closed automatically when ready.
  void setPcc(const PccParams& p, net::SwitchGroup* breaker);
  bool hasPcc() const { return has_pcc_; }
  const PccParams& pcc() const { return pcc_; }
  // True while every pole of the PCC breaker is closed (false without a PCC or a breaker).
  bool pccClosed() const;
  // solver.init STEADY_STATE (sync/load_flow.h): both PCC PLLs locked at w onto the positive-
  // sequence phasor of their side (rms, phase-a angle at t = 0; their first sample reads the
  // angle at the first sample time) and the synchroniser's offsets and integrals at zero (the
  // operating point of a breaker closed at t = 0, which the load flow solved without offsets).
  void setPccSteadyState(std::complex<double> grid_V, std::complex<double> local_V, double w_rad_s);

  // Between steps (Network::schedule actions, cases):
  void setSetpoints(int unit, const Setpoints& sp) { states_[unit].setpoints = sp; }
  const Setpoints& setpoints(int unit) const { return states_[unit].setpoints; }
  // Throws InputError if the new mode's parameters are invalid (only the first mode's are
  // checked by add).
  void setMode(int unit, OuterMode mode);
  OuterMode mode(int unit) const { return states_[unit].mode; }
  // Off freezes the secondary offset at its present value (the integrator holds); on resumes.
  void setSecondaryEnabled(bool on) { secondary_on_ = on; }
  bool secondaryEnabled() const { return secondary_on_; }
  // Steady-state initialisation (sync/load_flow.h), apart from any save/restore: the unit runs
  // in a steady state at t0_s with these filtered powers and |u|, reference magnitude e_V,
  // frequency w and angle theta (at t0): meter filters holding P, Q, U, every mode's rotor at
  // the angle of the first sample turning at w, the recorded signals, and the target's
  // reference. Call before the first step.
  struct UnitSteadyState {
    double p_W = 0.0, q_var = 0.0, u_V = 0.0, e_V = 0.0, w_rad_s = 0.0, theta_rad = 0.0;
  };
  void setSteadyState(int unit, const UnitSteadyState& s, double t0_s);
  // The element's whole-network form stays visible (not hidden by the per-unit one).
  using net::Element::setSteadyState;
  void startSynchronising();   // matching again (after islanding), from the present offsets
  void releaseSynchroniser();  // offsets decay (the breaker was closed by someone else)
  bool synchronised() const { return pcc_out_.ready; }
  double lastCloseTime() const { return close_time_s_; }  // [s] of the last auto-close, or -1
  const Rate& rate() const { return rate_; }

  // Probes (stable once all units are added).
  const double* signal(int unit, OuterSignal s) const;
  const double* pccSignal(PccSignal s) const;
  const VoltageCommand& command(int unit) const { return states_[unit].cmd; }

  // Throws InputError if this element is not in `net` or comes after the target's reader.
  void checkOrder(const net::Network& net) const;

  // net::Element
  void stampMatrix(net::MatrixStamper&) const override {}
  void beginStep(const net::StepContext& step, const double* v) override;
  // Reads the bank's measurements and forks when due: never fused with the update before it
  // (Solver::runSteps, element.h).
  bool fusedBeginStep(const net::StepContext& next) const override;
  void stampRhs(const net::StepContext&, double*) override {}
  void update(const net::StepContext&, const double*) override {}
  // Its signals are written in beginStep only, after a fused phase's join: any chunk may read
  // them inside the phase.
  int chunkWriting(const double* p, int chunks) const override;
  // Each unit's mode, setpoints, meter, controller and outputs; the secondary control and the
  // PCC (PLLs, synchroniser, close time).
  void saveState(StateWriter& w) const override;
  void restoreState(StateReader& r) override;

 private:
  struct Unit {
    OuterLoopParams params;
    std::string label;
    PowerMeterCoeffs meter;
    DroopCoeffs droop;
    VsmCoeffs vsm;
    IsochronousCoeffs iso;
    bool ready[3] = {};  // by OuterMode: its coefficients are built (add, setMode)
    Probe u[3], i[3];
  };
  struct UnitState {
    OuterMode mode = OuterMode::kDroop;
    Setpoints setpoints;
    PowerMeterState meter;
    DroopState droop;
    VsmState vsm;
    IsochronousState iso;
    VoltageCommand cmd;
    bool sampled = false;
    // recorded: P, Q, p, q, U, E, f, theta (OuterSignal order)
    double out[static_cast<int>(OuterSignal::kCount)] = {};
  };

  void stepUnit(int k, double df_Hz, double de_V, const double* v);
  template <class F>
  static void unitFields(UnitState& st, const F& f);
  template <class F>
  void supervisoryFields(const F& f);
  Rotor rotorForMode(int k) const;

  GfmTarget& target_;
  double dt_s_;
  OuterLoopsParams params_;
  Rate rate_;
  std::vector<Unit> units_;
  std::vector<UnitState> states_;
  std::vector<int> unit_of_inverter_;

  bool secondary_on_ = false;
  SecondaryCoeffs secondary_;
  SecondaryState secondary_state_;
  double secondary_df_Hz_ = 0.0;

  bool has_pcc_ = false;
  PccParams pcc_;
  net::SwitchGroup* breaker_ = nullptr;
  PllCoeffs pll_;
  PllState grid_pll_, local_pll_;
  SynchroniserCoeffs sync_;
  SynchroniserState sync_state_;
  SynchroniserOutputs pcc_out_;
  double close_time_s_ = -1.0;
  double pcc_signals_[static_cast<int>(PccSignal::kCount)] = {};
};

}  // namespace mg::sync
