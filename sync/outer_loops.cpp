#include "sync/outer_loops.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <iterator>

#include "core/error.h"
#include "sync/check.h"

namespace mg::sync {
namespace {

// Runs make() and adds its problems, each prefixed with `who`, to `problems`.
template <class F>
auto collect(ProblemList& problems, const std::string& who, F make) -> decltype(make()) {
  try {
    return make();
  } catch (const InputError& e) {
    for (const std::string& p : e.problems()) problems.add(who + p);
    return {};
  }
}

}  // namespace

const char* toString(OuterMode m) {
  switch (m) {
    case OuterMode::kDroop:
      return "droop";
    case OuterMode::kVsm:
      return "vsm";
    case OuterMode::kIsochronous:
      return "isochronous";
  }
  return "?";
}

const char* signalName(OuterSignal s) {
  static const char* kNames[] = {"P", "Q", "p", "q", "U", "E", "f", "theta"};
  MG_ASSERT(s != OuterSignal::kCount);
  return kNames[static_cast<int>(s)];
}

const char* signalUnit(OuterSignal s) {
  static const char* kUnits[] = {"W", "var", "W", "var", "V", "V", "Hz", "rad"};
  MG_ASSERT(s != OuterSignal::kCount);
  return kUnits[static_cast<int>(s)];
}

OuterLoops::OuterLoops(std::string name, GfmTarget& target, double dt_s, const OuterLoopsParams& p)
    : net::Element(std::move(name)), target_(target), dt_s_(dt_s), params_(p) {
  Clock clock;
  clock.dt_s = dt_s;
  rate_ = rateFor(this->name(), p.ts_s, clock, p.offset_steps);
  ProblemList problems;
  secondary_ = collect(problems, "outer loops '" + this->name() + "': ", [&] {
    return makeCoeffs(p.secondary, p.ts_s);
  });
  problems.throwIfAny();
  secondary_on_ = p.secondary_enabled;
}

int OuterLoops::unitOf(int inverter) const {
  if (inverter < 0 || inverter >= static_cast<int>(unit_of_inverter_.size())) return -1;
  return unit_of_inverter_[inverter];
}

int OuterLoops::add(const OuterLoopParams& p) {
  ProblemList problems;
  const bool index_ok = p.inverter >= 0 && p.inverter < target_.size();
  Unit u;
  u.params = p;
  u.label = "outer loop of '" + (index_ok ? target_.name(p.inverter) : std::to_string(p.inverter)) +
            "': ";
  if (!index_ok) {
    problems.add(u.label + "inverter = " + std::to_string(p.inverter) +
                 " is invalid: must be in [0, " + std::to_string(target_.size() - 1) + "]");
  } else if (unitOf(p.inverter) >= 0) {
    problems.add(u.label + "the inverter already has an outer loop (unit " +
                 std::to_string(unitOf(p.inverter)) + ")");
  }
  const double ts = params_.ts_s;
  u.meter = collect(problems, u.label, [&] { return makeCoeffs(p.meter, ts); });
  // Only the mode in use must have valid parameters (a droop unit does not use the VSM's
  // damping); setMode builds another mode's coefficients when the unit switches to it.
  if (p.mode == OuterMode::kDroop)
    u.droop = collect(problems, u.label, [&] { return makeCoeffs(p.droop, ts); });
  if (p.mode == OuterMode::kVsm)
    u.vsm = collect(problems, u.label, [&] { return makeCoeffs(p.vsm, ts); });
  u.iso = collect(problems, u.label, [&] { return makeCoeffs(IsochronousParams{}, ts); });
  u.ready[static_cast<int>(p.mode)] = true;
  u.ready[static_cast<int>(OuterMode::kIsochronous)] = true;
  detail::requirePositive(problems, u.label + "setpoints.f_Hz", p.setpoints.f_Hz);
  detail::requireNonNegative(problems, u.label + "setpoints.e_V", p.setpoints.e_V);
  problems.throwIfAny();

  for (int k = 0; k < 3; ++k) {
    u.u[k] = target_.voltage(p.inverter, k);
    u.i[k] = target_.current(p.inverter, k);
  }
  UnitState st;
  st.mode = p.mode;
  st.setpoints = p.setpoints;
  const double w0 = kTwoPi * p.setpoints.f_Hz;
  st.droop.rotor = st.vsm.rotor = st.iso.rotor = rotorAt(p.theta0_rad, w0);
  st.cmd = {p.setpoints.e_V, w0, p.theta0_rad};
  // Until the first sample at t = offset dt, the reference that reaches theta0 there.
  const double t_first = static_cast<double>(rate_.offset) * dt_s_;
  target_.setReference(p.inverter, {p.setpoints.e_V, w0, wrapToPi(p.theta0_rad - w0 * t_first)},
                       0.0);
  if (static_cast<int>(unit_of_inverter_.size()) < target_.size())
    unit_of_inverter_.resize(target_.size(), -1);
  unit_of_inverter_[p.inverter] = size();
  units_.push_back(std::move(u));
  states_.push_back(st);
  return size() - 1;
}

void OuterLoops::setSteadyState(int unit, const UnitSteadyState& s, double t0_s) {
  const Unit& u = units_[unit];
  UnitState& st = states_[unit];
  initSteadyState(u.meter, st.meter, s.p_W, s.q_var, s.u_V);
  const double t_first = static_cast<double>(rate_.offset) * dt_s_;
  const double theta_first = wrapToPi(s.theta_rad + s.w_rad_s * (t_first - t0_s));
  st.droop.rotor = st.vsm.rotor = st.iso.rotor = rotorAt(theta_first, s.w_rad_s);
  st.cmd = {s.e_V, s.w_rad_s, theta_first};
  double* out = st.out;
  out[static_cast<int>(OuterSignal::kP)] = s.p_W;
  out[static_cast<int>(OuterSignal::kQ)] = s.q_var;
  out[static_cast<int>(OuterSignal::kPinst)] = s.p_W;
  out[static_cast<int>(OuterSignal::kQinst)] = s.q_var;
  out[static_cast<int>(OuterSignal::kU)] = s.u_V;
  out[static_cast<int>(OuterSignal::kE)] = s.e_V;
  out[static_cast<int>(OuterSignal::kF)] = s.w_rad_s / kTwoPi;
  out[static_cast<int>(OuterSignal::kTheta)] = wrapToPi(s.theta_rad);
  target_.setReference(u.params.inverter, {s.e_V, s.w_rad_s, wrapToPi(s.theta_rad)}, t0_s);
}

void OuterLoops::setPcc(const PccParams& p, net::SwitchGroup* breaker) {
  ProblemList problems;
  const std::string who = "outer loops '" + name() + "' PCC: ";
  pll_ = collect(problems, who, [&] { return makeCoeffs(p.pll, params_.ts_s); });
  sync_ = collect(problems, who, [&] { return makeCoeffs(p.sync, params_.ts_s); });
  problems.throwIfAny();
  pcc_ = p;
  breaker_ = breaker;
  has_pcc_ = true;
  grid_pll_ = makePllState(pll_);
  local_pll_ = makePllState(pll_);
  sync_state_ = SynchroniserState{};
  if (!p.matching) release(sync_state_);
}

bool OuterLoops::pccClosed() const {
  if (!has_pcc_ || breaker_ == nullptr || breaker_->poles.empty()) return false;
  for (const net::Switch* sw : breaker_->poles)
    if (!sw->closed()) return false;
  return true;
}

void OuterLoops::setPccSteadyState(std::complex<double> grid_V, std::complex<double> local_V,
                                   double w_rad_s) {
  if (!has_pcc_) return;
  const double t_first = static_cast<double>(rate_.offset) * dt_s_;
  setLocked(pll_, grid_pll_, std::arg(grid_V) + w_rad_s * t_first, w_rad_s, std::abs(grid_V));
  setLocked(pll_, local_pll_, std::arg(local_V) + w_rad_s * t_first, w_rad_s, std::abs(local_V));
  const SyncPhase phase = sync_state_.phase;
  sync_state_ = SynchroniserState{};
  sync_state_.phase = phase;
  pcc_out_ = SynchroniserOutputs{};
}

void OuterLoops::startSynchronising() {
  if (has_pcc_) start(sync_, sync_state_);
}

void OuterLoops::releaseSynchroniser() {
  if (has_pcc_) release(sync_state_);
}

Rotor OuterLoops::rotorForMode(int k) const {
  const UnitState& st = states_[k];
  if (!st.sampled) return rotorAt(units_[k].params.theta0_rad, kTwoPi * st.setpoints.f_Hz);
  return rotorContinuing(st.cmd.theta_rad, st.cmd.w_rad_s);
}

void OuterLoops::setMode(int unit, OuterMode mode) {
  UnitState& st = states_[unit];
  if (st.mode == mode) return;
  Unit& u = units_[unit];
  if (!u.ready[static_cast<int>(mode)]) {  // InputError if that mode's parameters are invalid
    if (mode == OuterMode::kDroop) u.droop = makeCoeffs(u.params.droop, params_.ts_s);
    if (mode == OuterMode::kVsm) u.vsm = makeCoeffs(u.params.vsm, params_.ts_s);
    u.ready[static_cast<int>(mode)] = true;
  }
  const Rotor r = rotorForMode(unit);
  switch (mode) {
    case OuterMode::kDroop:
      st.droop.rotor = r;
      break;
    case OuterMode::kVsm:
      st.vsm.rotor = r;
      break;
    case OuterMode::kIsochronous:
      st.iso.rotor = r;
      break;
  }
  st.mode = mode;
}

namespace {

// The state structs' fields, once for saving and restoring (core/state_io.h StateSave, StateLoad).
template <class E, class F>
void enumField(E& e, int count, const F& f) {
  int k = static_cast<int>(e);
  f(k);
  if (k < 0 || k >= count) throw StateFormatError("an enumerator of " + std::to_string(k));
  e = static_cast<E>(k);
}
template <class F>
void rotorFields(Rotor& r, const F& f) {
  f(r.theta.hi);
  f(r.theta.lo);
  f(r.w_rad_s);
  f(r.started);
}
template <class F>
void pllFields(PllState& p, const F& f) {
  rotorFields(p.rotor, f);
  f(p.pi.integral);
  f(p.f_lp.s);
  f(p.u_lp.s);
  f(p.within);
  f(p.locked);
}
template <class F>
void syncFields(SynchroniserState& s, SynchroniserOutputs& o, const F& f) {
  enumField(s.phase, 2, f);
  f(s.angle.integral);
  f(s.voltage.integral);
  f(s.df_Hz);
  f(s.de_V);
  f(s.within);
  f(s.ready);
  for (double* x : {&o.df_Hz, &o.de_V, &o.angle_error_rad, &o.f_error_Hz, &o.v_error_V}) f(*x);
  f(o.ready);
}

}  // namespace

template <class F>
void OuterLoops::unitFields(UnitState& st, const F& f) {
  enumField(st.mode, 3, f);
  for (double* x : {&st.setpoints.p_W, &st.setpoints.q_var, &st.setpoints.e_V, &st.setpoints.f_Hz,
                    &st.meter.p.s, &st.meter.q.s, &st.meter.u.s, &st.cmd.e_V, &st.cmd.w_rad_s,
                    &st.cmd.theta_rad})
    f(*x);
  rotorFields(st.droop.rotor, f);
  rotorFields(st.vsm.rotor, f);
  rotorFields(st.iso.rotor, f);
  f(st.sampled);
  for (double& x : st.out) f(x);
}

template <class F>
void OuterLoops::supervisoryFields(const F& f) {
  f(secondary_on_);
  f(secondary_state_.pi.integral);
  f(secondary_df_Hz_);
  pllFields(grid_pll_, f);
  pllFields(local_pll_, f);
  syncFields(sync_state_, pcc_out_, f);
  f(close_time_s_);
  for (double& x : pcc_signals_) f(x);
}

void OuterLoops::saveState(StateWriter& w) const {
  // The fields are read only: the visitors are shared with restoreState.
  auto& self = const_cast<OuterLoops&>(*this);
  const StateSave f{w};
  w.i64(size());
  for (UnitState& st : self.states_) unitFields(st, f);
  w.boolean(has_pcc_);
  self.supervisoryFields(f);
}

void OuterLoops::restoreState(StateReader& r) {
  r.expect(static_cast<std::size_t>(size()), "outer-loop units");
  const StateLoad f{r};
  for (int k = 0; k < size(); ++k) {
    UnitState st = states_[k];
    unitFields(st, f);
    setMode(k, st.mode);  // that mode's coefficients, as the event that set it built them
    states_[k] = st;
  }
  if (r.boolean() != has_pcc_)
    throw StateFormatError("a PCC synchroniser where the case has none, or none where it has one");
  supervisoryFields(f);
}

const double* OuterLoops::signal(int unit, OuterSignal s) const {
  MG_ASSERT(unit >= 0 && unit < size() && s != OuterSignal::kCount);
  return &states_[unit].out[static_cast<int>(s)];
}

int OuterLoops::chunkWriting(const double* p, int) const {
  const std::less_equal<const void*> le;
  const std::less<const void*> lt;
  const void* b = states_.data();
  const void* e = states_.data() + states_.size();
  const bool unit = !states_.empty() && le(b, p) && lt(p, e);
  const bool pcc = le(std::begin(pcc_signals_), p) && lt(p, std::end(pcc_signals_));
  return unit || pcc ? kNotWrittenInPhase : kNotMine;
}

const double* OuterLoops::pccSignal(PccSignal s) const {
  MG_ASSERT(s != PccSignal::kCount);
  return &pcc_signals_[static_cast<int>(s)];
}

void OuterLoops::checkOrder(const net::Network& net) const {
  const auto& elements = net.elements();
  auto index = [&](const net::Element* e) -> long {
    for (std::size_t k = 0; k < elements.size(); ++k)
      if (elements[k].get() == e) return static_cast<long>(k);
    return -1;
  };
  const long self = index(this);
  if (self < 0) throw InputError("outer loops '" + name() + "' are not in the network");
  const net::Element* reader = target_.readerElement();
  if (reader == nullptr) return;
  const long other = index(reader);
  if (other >= 0 && other < self) {
    throw InputError("outer loops '" + name() + "' are added to the network after '" +
                     reader->name() +
                     "', which samples their reference in the same step: add "
                     "the outer loops first (sync/outer_loops.h, ordering rule)");
  }
}

void OuterLoops::stepUnit(int k, double df_Hz, double de_V, const double* v) {
  const Unit& u = units_[k];
  UnitState& st = states_[k];
  PowerMeterInputs mi;
  for (int j = 0; j < 3; ++j) {
    mi.u_V[j] = u.u[j].read(v);
    mi.i_A[j] = u.i[j].read(v);
  }
  const PowerMeterOutputs m = step(u.meter, st.meter, mi);
  OuterInputs in;
  in.p_W = m.p_W;
  in.q_var = m.q_var;
  in.setpoints = st.setpoints;
  in.df_Hz = df_Hz;
  in.de_V = de_V;
  switch (st.mode) {
    case OuterMode::kDroop:
      st.cmd = step(u.droop, st.droop, in);
      break;
    case OuterMode::kVsm:
      st.cmd = step(u.vsm, st.vsm, in);
      break;
    case OuterMode::kIsochronous:
      st.cmd = step(u.iso, st.iso, in);
      break;
  }
  st.sampled = true;
  double* o = st.out;
  o[static_cast<int>(OuterSignal::kP)] = m.p_W;
  o[static_cast<int>(OuterSignal::kQ)] = m.q_var;
  o[static_cast<int>(OuterSignal::kPinst)] = m.p_inst_W;
  o[static_cast<int>(OuterSignal::kQinst)] = m.q_inst_var;
  o[static_cast<int>(OuterSignal::kU)] = m.u_rms_V;
  o[static_cast<int>(OuterSignal::kE)] = st.cmd.e_V;
  o[static_cast<int>(OuterSignal::kF)] = st.cmd.w_rad_s / kTwoPi;
  o[static_cast<int>(OuterSignal::kTheta)] = st.cmd.theta_rad;
}

bool OuterLoops::fusedBeginStep(const net::StepContext& next) const {
  return !rate_.due(std::llround(next.t0_s / dt_s_));
}

void OuterLoops::beginStep(const net::StepContext& step, const double* v) {
  const std::int64_t n = std::llround(step.t0_s / dt_s_);
  if (!rate_.due(n)) return;
  const double t0 = step.t0_s;

  // 1. Supervisory, serial.
  if (secondary_on_) {
    double sum = 0.0;
    int count = 0;
    for (int k = 0; k < size(); ++k) {
      if (units_[k].params.secondary && states_[k].sampled) {
        sum += states_[k].cmd.w_rad_s;
        ++count;
      }
    }
    if (count > 0)
      secondary_df_Hz_ = sync::step(secondary_, secondary_state_, sum / count / kTwoPi);
  }
  pcc_signals_[static_cast<int>(PccSignal::kSecondaryDf)] = secondary_df_Hz_;
  double sync_df = 0.0, sync_de = 0.0;
  if (has_pcc_) {
    PllInputs gi, li;
    for (int j = 0; j < 3; ++j) {
      gi.u_V[j] = net::nodeValue(v, pcc_.grid_nodes[j]);
      li.u_V[j] = net::nodeValue(v, pcc_.local_nodes[j]);
    }
    const PllOutputs go = sync::step(pll_, grid_pll_, gi);
    const PllOutputs lo = sync::step(pll_, local_pll_, li);
    pcc_out_ = sync::step(sync_, sync_state_, go, lo);
    if (pcc_out_.ready && pcc_.auto_close && breaker_ != nullptr) {
      breaker_->command(true);
      close_time_s_ = t0;
      release(sync_state_);
    }
    sync_df = pcc_out_.df_Hz;
    sync_de = pcc_out_.de_V;
    double* s = pcc_signals_;
    s[static_cast<int>(PccSignal::kGridF)] = go.f_Hz;
    s[static_cast<int>(PccSignal::kGridU)] = go.u_rms_V;
    s[static_cast<int>(PccSignal::kLocalF)] = lo.f_Hz;
    s[static_cast<int>(PccSignal::kLocalU)] = lo.u_rms_V;
    s[static_cast<int>(PccSignal::kAngleError)] = pcc_out_.angle_error_rad;
    s[static_cast<int>(PccSignal::kDf)] = pcc_out_.df_Hz;
    s[static_cast<int>(PccSignal::kDe)] = pcc_out_.de_V;
    s[static_cast<int>(PccSignal::kReady)] = pcc_out_.ready ? 1.0 : 0.0;
    s[static_cast<int>(PccSignal::kGridLocked)] = go.locked ? 1.0 : 0.0;
  }

  // 2. Units, in parallel: each iteration touches only its own state.
  const int count = size();
  const double sec_df = secondary_df_Hz_;  // frozen while disabled
  auto units = [&](int begin, int end) {
    for (int k = begin; k < end; ++k) {
      const OuterLoopParams& p = units_[k].params;
      const double df = (p.secondary ? sec_df : 0.0) + (p.synchronise ? sync_df : 0.0);
      const double de = p.synchronise ? sync_de : 0.0;
      stepUnit(k, df, de, v);
    }
  };
  // The solver's executor (static chunks): no second thread pool competing for the cores.
  if (step.executor != nullptr && count >= kParallelMinUnits)
    step.executor->parallelFor(count, units);
  else
    units(0, count);

  // 3. References, serial, in unit order.
  for (int k = 0; k < count; ++k)
    target_.setReference(units_[k].params.inverter, states_[k].cmd, t0);
}

}  // namespace mg::sync
