#include "inverters/inverter_bank.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "inverters/current_limit.h"
#include "inverters/dc_link.h"
#include "inverters/modulation.h"
#include "inverters/pwm.h"

namespace mg::inv {
namespace {

constexpr double kInvSqrt3 = 0.5773502691896258;

double sign(double x) { return x > 0.0 ? 1.0 : (x < 0.0 ? -1.0 : 0.0); }

bool isSliding(ControllerKind c) { return c == ControllerKind::kSmc || c == ControllerKind::kSsmc; }

}  // namespace

InverterBank::InverterBank(net::Network& net, double dt_s, std::string name)
    : net::Element(std::move(name)), net_(net), dt_s_(dt_s) {
  MG_ASSERT(dt_s > 0.0);
}

int InverterBank::add(const InverterParams& p) {
  if (built_)
    throw InputError("inverter '" + p.name +
                     "': added after the solver was built (add every inverter first)");
  ProblemList problems;
  validate(p, dt_s_, problems);
  if (index_.count(p.name)) problems.add("inverter '" + p.name + "' is declared twice");
  if (!p.bus.empty() && !net_.hasBus(p.bus))
    problems.add("inverter '" + p.name + "': bus = '" + p.bus + "' is not a bus of the network");
  problems.throwIfAny();

  Unit u;
  u.fidelity = p.fidelity;
  u.controller = p.controller;
  u.dc_capacitor = p.dc.kind == DcLinkKind::kCapacitor;
  u.regular_sampled = p.pwm.regular_sampled;
  u.delay_samples = p.sampling.delay_samples;
  u.f_carrier_Hz = p.pwm.f_carrier_Hz;
  u.dead_time_s = p.sampling.dead_time_s;
  u.pwm = !isSliding(p.controller);
  // Regular-sampled PWM controllers sample and update at the carrier peaks and valleys only
  // (the textbook DSP arrangement: the sampled current is then the ripple-free average).
  u.t_control_s = u.pwm && p.pwm.regular_sampled
                      ? std::max(p.sampling.t_di_s, 0.5 / p.pwm.f_carrier_Hz)
                      : p.sampling.t_di_s;
  u.v_nominal_V = p.dc.v_nominal_V;
  u.node_bus = net_.bus(p.bus).nodes;
  const FilterParams& f = p.filter;
  u.has_coupling = f.r_coupling_ohm > 0.0 || f.l_coupling_H > 0.0;
  u.eliminated = u.has_coupling && eliminate_;
  if (u.eliminated) {
    u.node_f = net::kGround3;
  } else if (u.has_coupling) {
    for (int j = 0; j < 3; ++j) u.node_f[j] = net_.addNode(p.name + ".f." + "abc"[j]);
  } else {
    u.node_f = u.node_bus;
  }
  u.ideal = p.fidelity == Fidelity::kIdeal;
  const double dt = dt_s_;
  if (u.ideal) {
    u.y_f = 1.0 / kIdealSourceR_ohm;
  } else {
    const double z = f.r_lf_ohm + 2.0 * f.l_f_H / dt;
    u.y_f = 1.0 / z;
    u.k_f_trap = u.y_f * (2.0 * f.l_f_H / dt - f.r_lf_ohm);
    u.k_f_be = u.y_f * (2.0 * f.l_f_H / dt);
  }
  u.a_c = dt / (2.0 * f.c_f_F);
  u.g_c = 1.0 / (f.r_cf_ohm + u.a_c);
  if (u.has_coupling) {
    u.coupling_algebraic = f.l_coupling_H == 0.0;
    u.y_cpl = 1.0 / (f.r_coupling_ohm + 2.0 * f.l_coupling_H / dt);
    u.k_cpl_trap = u.y_cpl * (2.0 * f.l_coupling_H / dt - f.r_coupling_ohm);
    u.k_cpl_be = u.y_cpl * (2.0 * f.l_coupling_H / dt);
    const double y_shunt = u.y_f + u.g_c;
    u.inv_y_ff = 1.0 / (y_shunt + u.y_cpl);
    u.y_eq = u.y_cpl * y_shunt * u.inv_y_ff;
    u.c_in = u.y_cpl * u.inv_y_ff;
  }
  u.steps_per_sample =
      static_cast<int>(std::max<long long>(1, std::llround(p.sampling.t_di_s / dt)));
  u.dead_steps = static_cast<int>(std::llround(p.sampling.dead_time_s / dt));
  u.steps_per_half_carrier = static_cast<int>(
      std::clamp<long long>(std::llround(0.5 / (p.pwm.f_carrier_Hz * dt)), 1, 1 << 30));
  u.limit = CurrentLimitCoeffs{p.current_limit.i_peak_A, dt / f.l_f_H};
  u.smc = makeSmcCoeffs(p.smc, f);
  if (p.controller == ControllerKind::kSsmc)
    u.ssmc = makeSsmcCoeffs(p.smc, p.ssmc, f, p.sampling.t_di_s);
  u.pi = makePiDqCoeffs(p.pi, f, p.current_limit, p.dc.v_nominal_V, u.t_control_s);
  u.precision =
      makePrecisionCoeffs(p.precision, p.smc, f, u.t_control_s, p.sampling.delay_samples, !u.pwm);
  u.dc = DcLinkCoeffs{p.dc.c_dc_F, p.dc.r_source_ohm, p.dc.p_max_W};

  State s;
  s.ref = makeReference(p.reference.v_rms_V, p.reference.f_Hz, p.reference.phase_rad);
  s.rot_c = std::cos(s.ref.omega_rad_s * dt);
  s.rot_s = std::sin(s.ref.omega_rad_s * dt);
  s.vdc_src_from = s.vdc_src_to = p.dc.v_dc_V;
  s.dc.v_dc_V = p.dc.v_dc_V;
  for (auto& c : s.smc) c.t = 1.0;
  for (auto& c : s.ssmc) c.smc.t = 1.0;

  const int k = size();
  index_.emplace(p.name, k);
  params_.push_back(p);
  units_.push_back(std::move(u));
  states_.push_back(s);
  return k;
}

std::size_t InverterBank::hotBytesPerInverter() { return sizeof(Unit) + sizeof(State); }
std::size_t InverterBank::bytesPerInverter() {
  return hotBytesPerInverter() + sizeof(InverterParams);
}

void InverterBank::setLocalElimination(bool on) {
  MG_ASSERT(units_.empty());
  eliminate_ = on;
}

int InverterBank::index(const std::string& name) const {
  auto it = index_.find(name);
  if (it == index_.end()) throw InputError("unknown inverter '" + name + "'");
  return it->second;
}

void InverterBank::setReference(int inv, double v_rms_V, double phase_rad, double f_Hz,
                                double t_s) {
  setFrequency(inv, f_Hz, t_s);
  setMagnitude(inv, v_rms_V);
  setPhase(inv, phase_rad);
}

void InverterBank::setMagnitude(int inv, double v_rms_V) {
  states_[inv].ref.amplitude_V = std::sqrt(2.0) * v_rms_V;  // (sin, cos) unchanged
}

void InverterBank::setPhase(int inv, double phase_rad) {
  states_[inv].ref.phase_rad = phase_rad;
  states_[inv].ref_changed = true;
}

void InverterBank::setFrequency(int inv, double f_Hz, double t_s) {
  State& st = states_[inv];
  inv::setFrequency(st.ref, 2.0 * std::numbers::pi * f_Hz, t_s);
  st.rot_c = std::cos(st.ref.omega_rad_s * dt_s_);
  st.rot_s = std::sin(st.ref.omega_rad_s * dt_s_);
  st.ref_changed = true;
}

double InverterBank::referenceAngle(int inv, double t_s) const {
  return angle(states_[inv].ref, t_s);
}

double InverterBank::dcSourceAt(const State& st, double t_s) const {
  if (st.vdc_ramp_len <= 0.0 || t_s >= st.vdc_ramp_t0 + st.vdc_ramp_len)
    return t_s < st.vdc_ramp_t0 ? st.vdc_src_from : st.vdc_src_to;
  if (t_s <= st.vdc_ramp_t0) return st.vdc_src_from;
  const double x = (t_s - st.vdc_ramp_t0) / st.vdc_ramp_len;
  return st.vdc_src_from + (st.vdc_src_to - st.vdc_src_from) * x;
}

void InverterBank::setDcVoltage(int inv, double v_dc_V) {
  State& st = states_[inv];
  st.vdc_src_from = st.vdc_src_to = v_dc_V;
  st.vdc_ramp_len = 0.0;
  st.vdc_ramp_t0 = 0.0;
  if (!units_[inv].dc_capacitor) st.dc.v_dc_V = v_dc_V;
}

void InverterBank::rampDcVoltage(int inv, double v_dc_end_V, double t_start_s, double duration_s) {
  State& st = states_[inv];
  const double from = dcSourceAt(st, t_start_s);
  st.vdc_src_from = from;
  st.vdc_src_to = v_dc_end_V;
  st.vdc_ramp_t0 = t_start_s;
  st.vdc_ramp_len = std::max(0.0, duration_s);
}

const double* InverterBank::signal(int inv, Signal s, int phase) const {
  MG_ASSERT(inv >= 0 && inv < size() && phase >= 0 && phase < 3);
  const State& st = states_[inv];
  switch (s) {
    case Signal::kUo:
      return &st.u_o[phase];
    case Signal::kUd:
      return &st.ud[phase];
    case Signal::kE:
      return &st.e[phase];
    case Signal::kIf:
      return &st.i_f[phase];
    case Signal::kIo:
      return &st.i_o[phase];
    case Signal::kS:
      return &st.s[phase];
    case Signal::kSerr:
      return &st.serr[phase];
    case Signal::kBridge:
      return &st.bridge[phase];
    case Signal::kEmf:
      return &st.emf[phase];
    case Signal::kMargin:
      return &st.margin[phase];
    case Signal::kVdc:
      return &st.dc.v_dc_V;
    case Signal::kIdc:
      return &st.dc.i_dc_A;
    case Signal::kP:
      return &st.p;
    case Signal::kQ:
      return &st.q;
    case Signal::kCount:
      break;
  }
  MG_ASSERT(false);
  return nullptr;
}

void InverterBank::stampMatrix(net::MatrixStamper& g) const {
  built_ = true;
  for (const Unit& u : units_) {
    for (int j = 0; j < 3; ++j) {
      if (u.eliminated) {
        g.add(u.node_bus[j], u.node_bus[j], u.y_eq);
        continue;
      }
      g.add(u.node_f[j], u.node_f[j], u.y_f + u.g_c);
      if (u.has_coupling) g.conductance(u.node_f[j], u.node_bus[j], u.y_cpl);
    }
  }
}

// ---- per step --------------------------------------------------------------------------------
// Kernels: the unit's kind is decided once per inverter (template instance), its constants are
// held in locals; the arithmetic is the same expression for expression as the general form.

template <InverterBank::BridgeMode kMode>
void InverterBank::bridgeKernel(const Unit& u, State& st, double t0, double t1, double v_dc) {
  constexpr bool switching = kMode != BridgeMode::kAveraged;
  const CurrentLimitCoeffs limit = u.limit;
  const double f_c = u.f_carrier_Hz, dead_time = u.dead_time_s;
  const int dead_steps = u.dead_steps;
  for (int j = 0; j < 3; ++j) {
    const double cmd = st.command[j], i_f = st.i_f[j];
    double b;
    int edges = 0;
    if constexpr (kMode == BridgeMode::kPwm) {
      const PwmStep ps = pwmStep(cmd, t0, t1, f_c, dead_time, sign(i_f));
      b = ps.average;
      edges = ps.edges;
    } else if constexpr (kMode == BridgeMode::kHysteresis) {
      b = cmd;
      if (dead_steps > 0) {
        if (b != st.dead_from[j]) {
          st.dead_left[j] = dead_steps;
          st.dead_from[j] = b;
        }
        if (st.dead_left[j] > 0) {
          --st.dead_left[j];
          if (i_f != 0.0) b = -sign(i_f);  // the conducting diode sets the leg
        }
      }
    } else {
      b = std::clamp(cmd, -1.0, 1.0);
    }
    const double limited = limitBridge(limit, b, i_f, st.u_o[j], v_dc, switching);
    if constexpr (kMode == BridgeMode::kPwm) {
      if (limited == b) {
        const double start = pwmStateBefore(cmd, t0, f_c);
        if (st.last_sign[j] != 0.0 && start != st.last_sign[j]) ++st.transitions[j];
        st.transitions[j] += edges;
        st.last_sign[j] = pwmStateBefore(cmd, t1, f_c);
      } else {
        const double sg = sign(limited);
        if (st.last_sign[j] != 0.0 && sg != st.last_sign[j]) ++st.transitions[j];
        st.last_sign[j] = sg;
      }
    } else if constexpr (kMode == BridgeMode::kHysteresis) {
      const double sg = sign(limited);
      const double last = st.last_sign[j];
      if (last != 0.0 && sg != last) ++st.transitions[j];
      st.last_sign[j] = sg;
    }
    st.bridge[j] = limited;
    st.emf[j] = limited * v_dc;
  }
}

template <bool kTrap, bool kIdeal, bool kDynCpl, bool kElim>
void InverterBank::historyKernel(const Unit& u, State& st) {
  const double y_f = u.y_f, k_f_trap = u.k_f_trap, k_f_be = u.k_f_be, g_c = u.g_c, a_c = u.a_c;
  const double y_cpl = u.y_cpl, k_cpl_trap = u.k_cpl_trap, k_cpl_be = u.k_cpl_be, c_in = u.c_in;
  for (int j = 0; j < 3; ++j) {
    double j_f;
    if constexpr (kIdeal) {
      j_f = y_f * st.emf[j];
    } else if constexpr (kTrap) {
      j_f = y_f * (2.0 * st.emf[j] - st.u_o[j]) + k_f_trap * st.i_f[j];
    } else {
      j_f = y_f * st.emf[j] + k_f_be * st.i_f[j];
    }
    const double q_c = st.u_c[j] + (kTrap ? a_c * st.i_c[j] : 0.0);
    double j_cpl = 0.0;
    if constexpr (kDynCpl) {
      j_cpl = kTrap ? y_cpl * (st.u_o[j] - st.u_bus[j]) + k_cpl_trap * st.i_cpl[j]
                    : k_cpl_be * st.i_cpl[j];
    }
    const double i_node = j_f + g_c * q_c - j_cpl;
    st.j_f[j] = j_f;
    st.q_c[j] = q_c;
    st.j_cpl[j] = j_cpl;
    st.i_node[j] = i_node;
    st.j_inject[j] = kElim ? j_cpl + c_in * i_node : i_node;
  }
}

template <bool kTrap, bool kElim, bool kCpl>
void InverterBank::updateKernel(const Unit& u, State& st, const double* v, double& i_dc0_out,
                                double& i_dc1_out) {
  const double y_f = u.y_f, g_c = u.g_c, a_c = u.a_c, y_cpl = u.y_cpl, inv_y_ff = u.inv_y_ff;
  double i_dc0 = 0.0, i_dc1 = 0.0;
  for (int j = 0; j < 3; ++j) {
    double u1, vb = 0.0;
    if constexpr (kCpl) vb = net::nodeValue(v, u.node_bus[j]);
    if constexpr (kElim) {
      u1 = (st.i_node[j] + y_cpl * vb) * inv_y_ff;
    } else {
      u1 = net::nodeValue(v, u.node_f[j]);
    }
    const double i_f0 = st.i_f[j], i_c0 = st.i_c[j], br = st.bridge[j];
    const double i_f1 = st.j_f[j] - y_f * u1;
    const double i_c1 = g_c * (u1 - st.q_c[j]);
    st.u_c[j] += a_c * (kTrap ? i_c0 + i_c1 : i_c1);
    if constexpr (kCpl) {
      st.u_bus[j] = vb;
      st.i_cpl[j] = y_cpl * (u1 - vb) + st.j_cpl[j];
    } else {
      st.u_bus[j] = u1;
    }
    i_dc0 += br * i_f0;
    i_dc1 += br * i_f1;
    st.i_f[j] = i_f1;
    st.i_c[j] = i_c1;
    st.u_o[j] = u1;
    st.i_o[j] = i_f1 - i_c1;
  }
  i_dc0_out = i_dc0;
  i_dc1_out = i_dc1;
}

void InverterBank::beginStep(const net::StepContext& step, const double* v) {
  forEachInverter(step, [&](int k) { beginStepOne(k, step); });
}

void InverterBank::beginStepOne(int k, const net::StepContext& step) {
  const Unit& u = units_[k];
  State& st = states_[k];
  const double t0 = step.t0_s, t1 = step.t1_s;
  if (!u.dc_capacitor) st.dc.v_dc_V = dcSourceAt(st, t0);
  const double v_dc = st.dc.v_dc_V;
  // sin, cos of the reference angle at t0: carried from step to step by rotation, taken afresh
  // after a change of the reference and every kExactAngleEvery steps (rounding drift ~1e-16 per
  // step), so no transcendental function runs per step.
  if (st.ref_changed || st.steps_since_exact >= kExactAngleEvery) {
    const double th = angle(st.ref, t0);
    st.ref_sn = std::sin(th);
    st.ref_cs = std::cos(th);
    st.ref_changed = false;
    st.steps_since_exact = 0;
  }
  ++st.steps_since_exact;

  if (u.ideal) {
    advanceReference(st);
    st.emf = st.ud_end;  // E1 of the algebraic branch: u_d(t1)
    st.bridge = v_dc > 0.0 ? Vec3(st.emf / v_dc) : Vec3::Zero();
    historyTerms(k, step);
    return;
  }

  // Countdowns equal to n mod (t_di / dt) == 0 and n mod (1 / (2 f_c dt)) == 0 (beginStep runs
  // once per step from step 0), without an integer division per inverter and step.
  const bool sample = st.to_sample == 0;
  st.to_sample = (sample ? u.steps_per_sample : st.to_sample) - 1;
  const bool latch = st.to_latch == 0;
  st.to_latch = (latch ? u.steps_per_half_carrier : st.to_latch) - 1;
  if (sample && (latch || !u.regular_sampled || !u.pwm)) sampleAndControl(k, t0);
  advanceReference(st);

  const bool switching = u.fidelity == Fidelity::kSwitching;
  if (switching && u.pwm)
    bridgeKernel<BridgeMode::kPwm>(u, st, t0, t1, v_dc);
  else if (switching)
    bridgeKernel<BridgeMode::kHysteresis>(u, st, t0, t1, v_dc);
  else
    bridgeKernel<BridgeMode::kAveraged>(u, st, t0, t1, v_dc);
  historyTerms(k, step);
}

// The per-phase part of a sample, one instance per controller kind (and fidelity for the
// sliding controllers), so the phase loop carries no switch.
template <ControllerKind kC, bool kSwitching>
void InverterBank::controlKernel(const Unit& u, State& st, const ReferenceSample& r,
                                 const Vec3& di_o, double v_dc, Vec3& cmd) {
  constexpr bool pwm = !(kC == ControllerKind::kSmc || kC == ControllerKind::kSsmc);
  for (int j = 0; j < 3; ++j) {
    PhaseSample x;
    x.u_o_V = st.u_o[j];
    x.i_f_A = st.i_f[j];
    x.i_o_A = st.i_o[j];
    x.v_dc_V = v_dc;
    x.u_d_V = r.u_V[j];
    x.du_d_V_per_s = r.du_V_per_s[j];
    x.d2u_d_V_per_s2 = r.d2u_V_per_s2[j];
    x.di_o_A_per_s = di_o[j];
    double s = 0.0, serr = 0.0;
    if constexpr (kC == ControllerKind::kSmc) {
      const SmcOutput o = step(u.smc, st.smc[j], x);
      s = o.s_V_per_s;
      cmd[j] = kSwitching ? o.t : o.u_eq_V / std::max(v_dc, 1.0);
    } else if constexpr (kC == ControllerKind::kSsmc) {
      const SsmcOutput o = step(u.ssmc, st.ssmc[j], x);
      s = o.smc.s_V_per_s;
      serr = o.s_err_V_per_s;
      cmd[j] = kSwitching ? o.smc.t : o.smc.u_eq_V / std::max(v_dc, 1.0);
    } else if constexpr (kC == ControllerKind::kDm) {
      cmd[j] = directModulation(x.u_d_V, u.v_nominal_V);
    } else if constexpr (kC == ControllerKind::kCm) {
      cmd[j] = compensatedModulation(x.u_d_V, v_dc);
    }
    if constexpr (pwm) {  // s as a diagnostic: the sliding variable these controllers do not use
      s = (x.i_f_A - x.i_o_A) * u.smc.inv_c_f_per_F - x.du_d_V_per_s +
          u.smc.lambda_per_s * (x.u_o_V - x.u_d_V);
    }
    st.s[j] = s;
    st.serr[j] = serr;
    const PrecisionInputs pin{v_dc, x.u_o_V, x.di_o_A_per_s, x.d2u_d_V_per_s2, s};
    const double margin = inv::step(u.precision, st.precision[j], pin);
    st.margin[j] = margin;
    if (margin < 0.0) ++st.outside_samples[j];
  }
}

void InverterBank::sampleAndControl(int k, double t_s) {
  const Unit& u = units_[k];
  State& st = states_[k];
  const double t_di = u.t_control_s;
  const double v_dc = st.dc.v_dc_V;
  const bool switching = u.fidelity == Fidelity::kSwitching;
  const ReferenceSample r = fromSinCos(st.ref, st.ref_sn, st.ref_cs);  // at t_s
  Vec3 cmd = Vec3::Zero();
  Vec3 di_o = Vec3::Zero();
  if (st.have_prev_sample) di_o = (st.i_o - st.io_prev) / t_di;

  if (u.controller == ControllerKind::kPi) {
    const PiDqInputs in{
        st.u_o, st.i_f, st.i_o, st.ref.amplitude_V, r.sin_angle, r.cos_angle, st.ref.omega_rad_s,
        v_dc};
    cmd = step(u.pi, st.pi, in);
  }
  switch (u.controller) {
    case ControllerKind::kSmc:
      switching ? controlKernel<ControllerKind::kSmc, true>(u, st, r, di_o, v_dc, cmd)
                : controlKernel<ControllerKind::kSmc, false>(u, st, r, di_o, v_dc, cmd);
      break;
    case ControllerKind::kSsmc:
      switching ? controlKernel<ControllerKind::kSsmc, true>(u, st, r, di_o, v_dc, cmd)
                : controlKernel<ControllerKind::kSsmc, false>(u, st, r, di_o, v_dc, cmd);
      break;
    case ControllerKind::kDm:
      controlKernel<ControllerKind::kDm, true>(u, st, r, di_o, v_dc, cmd);
      break;
    case ControllerKind::kCm:
      controlKernel<ControllerKind::kCm, true>(u, st, r, di_o, v_dc, cmd);
      break;
    case ControllerKind::kPi:
      controlKernel<ControllerKind::kPi, true>(u, st, r, di_o, v_dc, cmd);
      break;
  }
  st.io_prev = st.i_o;
  st.have_prev_sample = true;

  if (u.delay_samples == 1) {
    st.command = st.command_delayed;
    st.command_delayed = cmd;
  } else {
    st.command = cmd;
  }
}

// (sin, cos) of the reference angle from t0 to t1 = t0 + dt, and u_d at t1 for the recorded u_d
// and e (continuous; the controllers use exact values at their samples).
void InverterBank::advanceReference(State& st) {
  constexpr double kHalfSqrt3 = 0.8660254037844386;
  const double sn = st.ref_sn * st.rot_c + st.ref_cs * st.rot_s;
  const double cs = st.ref_cs * st.rot_c - st.ref_sn * st.rot_s;
  st.ref_sn = sn;
  st.ref_cs = cs;
  const double a = st.ref.amplitude_V;
  st.ud_end = Vec3(a * sn, a * (-0.5 * sn - kHalfSqrt3 * cs), a * (-0.5 * sn + kHalfSqrt3 * cs));
}

void InverterBank::historyTerms(int k, const net::StepContext& step) {
  const Unit& u = units_[k];
  State& st = states_[k];
  const bool trap = step.method == net::Integration::kTrapezoidal;
  const bool dyn_cpl = u.has_coupling && !u.coupling_algebraic;
  // (trap, ideal, dynamic coupling, eliminated): one kernel per combination
  const int kind = (trap ? 8 : 0) | (u.ideal ? 4 : 0) | (dyn_cpl ? 2 : 0) | (u.eliminated ? 1 : 0);
  switch (kind) {
#define MG_HIST(K) \
  case K: historyKernel<(K & 8) != 0, (K & 4) != 0, (K & 2) != 0, (K & 1) != 0>(u, st); break;
    MG_HIST(0) MG_HIST(1) MG_HIST(2) MG_HIST(3) MG_HIST(4) MG_HIST(5) MG_HIST(6) MG_HIST(7)
    MG_HIST(8) MG_HIST(9) MG_HIST(10) MG_HIST(11) MG_HIST(12) MG_HIST(13) MG_HIST(14) MG_HIST(15)
#undef MG_HIST
  }
}

void InverterBank::stampRhs(const net::StepContext& step, double* rhs) {
  const int count = size();
  if (step.method != net::Integration::kTrapezoidal) {
    // Damping half steps: the history terms of beginStep were for the trapezoidal rule.
    forEachInverter(step, [&](int k) { historyTerms(k, step); });
  }
  // Serial, in inverter order: inverters may share a bus node.
  for (int k = 0; k < count; ++k) {
    const Unit& u = units_[k];
    const State& st = states_[k];
    if (u.eliminated) {
      for (int j = 0; j < 3; ++j) net::inject(rhs, u.node_bus[j], st.j_inject[j]);
      continue;
    }
    for (int j = 0; j < 3; ++j) {
      net::inject(rhs, u.node_f[j], st.j_inject[j]);
      if (u.has_coupling) net::inject(rhs, u.node_bus[j], st.j_cpl[j]);
    }
  }
}

void InverterBank::update(const net::StepContext& step, const double* v) {
  forEachInverter(step, [&](int k) { updateOne(k, step, v); });
}

void InverterBank::updateOne(int k, const net::StepContext& step, const double* v) {
  const Unit& u = units_[k];
  State& st = states_[k];
  const bool trap = step.method == net::Integration::kTrapezoidal;
  double i_dc0 = 0.0, i_dc1 = 0.0;
  const int kind = (trap ? 4 : 0) | (u.eliminated ? 2 : 0) | (u.has_coupling ? 1 : 0);
  switch (kind) {
#define MG_UPD(K) \
  case K: updateKernel<(K & 4) != 0, (K & 2) != 0, (K & 1) != 0>(u, st, v, i_dc0, i_dc1); break;
    MG_UPD(0) MG_UPD(1) MG_UPD(2) MG_UPD(3) MG_UPD(4) MG_UPD(5) MG_UPD(6) MG_UPD(7)
#undef MG_UPD
  }
  if (u.dc_capacitor) {
    inv::step(u.dc, st.dc, step.h_s, dcSourceAt(st, step.t1_s), i_dc0, i_dc1);
  } else {
    st.dc.v_dc_V = dcSourceAt(st, step.t1_s);
    st.dc.i_dc_A = i_dc1;
  }
  st.ud = st.ud_end;
  st.e = st.u_o - st.ud_end;
  const Vec3& uo = st.u_o;
  const Vec3& io = st.i_o;
  st.p = uo.dot(io);
  st.q = kInvSqrt3 * ((uo[1] - uo[2]) * io[0] + (uo[2] - uo[0]) * io[1] + (uo[0] - uo[1]) * io[2]);
}

double InverterBank::storedEnergy() const {
  double e = 0.0;
  for (int k = 0; k < size(); ++k) {
    const FilterParams& f = params_[k].filter;
    const State& st = states_[k];
    if (!units_[k].ideal) e += 0.5 * f.l_f_H * st.i_f.squaredNorm();
    e += 0.5 * f.c_f_F * st.u_c.squaredNorm() + 0.5 * f.l_coupling_H * st.i_cpl.squaredNorm();
  }
  return e;
}

}  // namespace mg::inv
