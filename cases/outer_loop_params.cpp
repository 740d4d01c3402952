#include "cases/outer_loop_params.h"

#include <cmath>
#include <functional>
#include <map>
#include <numbers>
#include <set>

#include "cases/json.h"
#include "core/error.h"

namespace mg::cases {

namespace {

constexpr double kRadPerDeg = std::numbers::pi / 180.0;

// sync's messages say "DroopParams.p_droop_pct = -1 is invalid: ..."; the case says
// "outer_loop.droop.p_droop_pct". Returns the field below the block and the rest of the text.
std::pair<std::string, std::string> caseField(const std::string& problem) {
  static const std::pair<const char*, const char*> kPrefix[] = {
      {"DroopParams.rating.", "s_rated_VA"},
      {"VsmParams.rating.", "s_rated_VA"},
      {"DroopParams.", "droop."},
      {"VsmParams.", "vsm."},
      {"PowerMeterParams.", "meter."},
      {"SecondaryParams.", ""},
      {"PllParams.", "pll."},
      {"SynchroniserParams.", "synchroniser."},
  };
  const auto eq = problem.find(" = ");
  if (eq == std::string::npos) return {"", problem};
  std::string field = problem.substr(0, eq);
  for (const auto& [from, to] : kPrefix) {
    if (field.rfind(from, 0) != 0) continue;
    const std::string rest = field.substr(std::string(from).size());
    const std::string target = to;
    field = target.empty() || target.back() == '.' ? target + rest : target;
    break;
  }
  if (field == "synchroniser.angle_tol_rad") field = "synchroniser.angle_tol_deg";
  return {field, problem.substr(eq)};
}

template <class F>
void collect(std::vector<OuterLoopProblem>& out, int inverter, const std::string& block,
             const std::string& who, F&& make) {
  try {
    make();
  } catch (const InputError& e) {
    for (const auto& p : e.problems()) {
      auto [field, rest] = caseField(p);
      // Sample-time problems are the period's.
      if (p.find("sample time") != std::string::npos) field = "period_s";
      const std::string shown = block + (field.empty() ? "" : "." + field);
      out.push_back({inverter, block, field, who + ": " + shown + rest});
    }
  }
}

}  // namespace

bool hasOuterLoop(const Inverter& m) {
  return m.has_outer_loop() && m.outer_loop().mode() != OuterLoop::NONE;
}

bool hasOuterLoops(const Case& c) {
  for (const auto& m : c.inverters())
    if (hasOuterLoop(m)) return true;
  return false;
}

bool pccClosedAtStart(const Case& c) {
  if (!c.has_pcc()) return false;
  for (const auto& b : c.breakers())
    if (b.name() == c.pcc().breaker()) return b.closed();
  return false;
}

sync::OuterMode toOuterMode(OuterLoop::Mode m) {
  switch (m) {
    case OuterLoop::VSM:
      return sync::OuterMode::kVsm;
    case OuterLoop::ISOCHRONOUS:
      return sync::OuterMode::kIsochronous;
    case OuterLoop::DROOP:
      return sync::OuterMode::kDroop;
    default:
      MG_ASSERT(false);  // NONE has no unit
  }
  return sync::OuterMode::kDroop;
}

sync::Rating toRating(const Inverter& m, double f_nominal_Hz) {
  sync::Rating r;
  r.s_rated_VA = m.outer_loop().s_rated_va();
  r.f_nominal_Hz = f_nominal_Hz;
  r.e_nominal_V = m.reference().v_rms_v();
  return r;
}

sync::PowerMeterParams toPowerMeterParams(const OuterLoop::Meter& m) {
  sync::PowerMeterParams p;
  p.cutoff_Hz = m.cutoff_hz();
  p.prewarp = m.prewarp();
  return p;
}

sync::DroopParams toDroopParams(const OuterLoop::Droop& m, const sync::Rating& rating) {
  sync::DroopParams p;
  p.rating = rating;
  p.p_droop_pct = m.p_droop_pct();
  p.q_droop_pct = m.q_droop_pct();
  p.f_min_Hz = m.f_min_hz();
  p.f_max_Hz = m.f_max_hz();
  p.e_min_V = m.e_min_v();
  p.e_max_V = m.e_max_v();
  return p;
}

sync::VsmParams toVsmParams(const OuterLoop::Vsm& m, const sync::Rating& rating) {
  sync::VsmParams p;
  p.rating = rating;
  p.inertia_H_s = m.inertia_h_s();
  p.damping_pu = m.damping_pu();
  p.q_droop_pct = m.q_droop_pct();
  p.f_min_Hz = m.f_min_hz();
  p.f_max_Hz = m.f_max_hz();
  p.e_min_V = m.e_min_v();
  p.e_max_V = m.e_max_v();
  return p;
}

sync::Setpoints toSetpoints(const OuterLoop::Setpoints& m) {
  sync::Setpoints s;
  s.p_W = m.p_w();
  s.q_var = m.q_var();
  s.e_V = m.e_v();
  s.f_Hz = m.f_hz();
  return s;
}

sync::OuterLoopParams toOuterLoopParams(const Inverter& m, int inverter, double f_nominal_Hz) {
  const auto& o = m.outer_loop();
  const sync::Rating rating = toRating(m, f_nominal_Hz);
  sync::OuterLoopParams p;
  p.inverter = inverter;
  p.mode = toOuterMode(o.mode());
  p.meter = toPowerMeterParams(o.meter());
  p.droop = toDroopParams(o.droop(), rating);
  p.vsm = toVsmParams(o.vsm(), rating);
  p.setpoints = toSetpoints(o.setpoints());
  p.theta0_rad = m.reference().phase_deg() * kRadPerDeg;
  p.secondary = o.secondary();
  p.synchronise = o.synchronise();
  return p;
}

sync::OuterLoopsParams toOuterLoopsParams(const Case& c) {
  sync::OuterLoopsParams p;
  for (const auto& m : c.inverters()) {
    if (!hasOuterLoop(m)) continue;
    p.ts_s = m.outer_loop().period_s();
    break;
  }
  p.secondary_enabled = c.has_secondary() && c.secondary().enabled();
  if (c.has_secondary()) p.secondary = toSecondaryParams(c.secondary(), c.f_nominal_hz());
  return p;
}

sync::SecondaryParams toSecondaryParams(const Secondary& m, double f_nominal_Hz) {
  sync::SecondaryParams p;
  p.f_nominal_Hz = f_nominal_Hz;
  p.kp = m.kp();
  p.ki_per_s = m.ki_per_s();
  p.df_max_Hz = m.df_max_hz();
  return p;
}

sync::PllParams toPllParams(const Pcc::Pll& m, double f_nominal_Hz) {
  sync::PllParams p;
  p.f_nominal_Hz = f_nominal_Hz;
  p.natural_Hz = m.natural_hz();
  p.zeta = m.zeta();
  p.f_min_Hz = m.f_min_hz();
  p.f_max_Hz = m.f_max_hz();
  p.u_min_V = m.u_min_v();
  p.lock_threshold_rad = m.lock_threshold_rad();
  p.unlock_threshold_rad = m.unlock_threshold_rad();
  p.lock_dwell_s = m.lock_dwell_s();
  p.report_cutoff_Hz = m.report_cutoff_hz();
  return p;
}

sync::SynchroniserParams toSynchroniserParams(const Pcc::Synchroniser& m) {
  sync::SynchroniserParams p;
  p.kp_Hz_per_rad = m.kp_hz_per_rad();
  p.ki_Hz_per_rad_s = m.ki_hz_per_rad_s();
  p.df_max_Hz = m.df_max_hz();
  p.kv_per_s = m.kv_per_s();
  p.de_max_V = m.de_max_v();
  p.angle_tol_rad = m.angle_tol_deg() * kRadPerDeg;
  p.f_tol_Hz = m.f_tol_hz();
  p.v_tol_V = m.v_tol_v();
  p.dwell_s = m.dwell_s();
  p.release_tau_s = m.release_tau_s();
  return p;
}

void fillOuterLoopDefaults(Case& c) {
  const sync::PowerMeterParams meter;
  const sync::DroopParams droop;
  const sync::VsmParams vsm;
  const sync::OuterLoopsParams loops;
  for (auto& m : *c.mutable_inverters()) {
    if (!m.has_outer_loop()) continue;
    auto* o = m.mutable_outer_loop();
    if (!o->has_period_s()) o->set_period_s(loops.ts_s);
    if (!o->has_s_rated_va()) o->set_s_rated_va(std::hypot(m.rating().p_w(), m.rating().q_var()));
    auto* me = o->mutable_meter();
    if (!me->has_cutoff_hz()) me->set_cutoff_hz(meter.cutoff_Hz);
    if (!me->has_prewarp()) me->set_prewarp(meter.prewarp);
    auto* d = o->mutable_droop();
    if (!d->has_p_droop_pct()) d->set_p_droop_pct(droop.p_droop_pct);
    if (!d->has_q_droop_pct()) d->set_q_droop_pct(droop.q_droop_pct);
    if (!d->has_f_min_hz()) d->set_f_min_hz(droop.f_min_Hz);
    if (!d->has_f_max_hz()) d->set_f_max_hz(droop.f_max_Hz);
    if (!d->has_e_min_v()) d->set_e_min_v(droop.e_min_V);
    if (!d->has_e_max_v()) d->set_e_max_v(droop.e_max_V);
    auto* v = o->mutable_vsm();
    if (!v->has_inertia_h_s()) v->set_inertia_h_s(vsm.inertia_H_s);
    if (!v->has_damping_pu()) v->set_damping_pu(vsm.damping_pu);
    if (!v->has_q_droop_pct()) v->set_q_droop_pct(vsm.q_droop_pct);
    if (!v->has_f_min_hz()) v->set_f_min_hz(vsm.f_min_Hz);
    if (!v->has_f_max_hz()) v->set_f_max_hz(vsm.f_max_Hz);
    if (!v->has_e_min_v()) v->set_e_min_v(vsm.e_min_V);
    if (!v->has_e_max_v()) v->set_e_max_v(vsm.e_max_V);
    auto* s = o->mutable_setpoints();
    if (!s->has_p_w()) s->set_p_w(0.0);
    if (!s->has_q_var()) s->set_q_var(0.0);
    if (!s->has_e_v()) s->set_e_v(m.reference().v_rms_v());
    if (!s->has_f_hz()) s->set_f_hz(m.reference().f_hz());
    if (!o->has_secondary()) o->set_secondary(true);
    if (!o->has_synchronise()) o->set_synchronise(true);
  }
  if (c.has_secondary()) {
    const sync::SecondaryParams sp;
    auto* s = c.mutable_secondary();
    if (!s->has_enabled()) s->set_enabled(true);
    if (!s->has_kp()) s->set_kp(sp.kp);
    if (!s->has_ki_per_s()) s->set_ki_per_s(sp.ki_per_s);
    if (!s->has_df_max_hz()) s->set_df_max_hz(sp.df_max_Hz);
  }
  if (c.has_pcc()) {
    auto* p = c.mutable_pcc();
    const sync::PllParams pll;
    auto* l = p->mutable_pll();
    if (!l->has_natural_hz()) l->set_natural_hz(pll.natural_Hz);
    if (!l->has_zeta()) l->set_zeta(pll.zeta);
    if (!l->has_f_min_hz()) l->set_f_min_hz(pll.f_min_Hz);
    if (!l->has_f_max_hz()) l->set_f_max_hz(pll.f_max_Hz);
    if (!l->has_u_min_v()) l->set_u_min_v(pll.u_min_V);
    if (!l->has_lock_threshold_rad()) l->set_lock_threshold_rad(pll.lock_threshold_rad);
    if (!l->has_unlock_threshold_rad()) l->set_unlock_threshold_rad(pll.unlock_threshold_rad);
    if (!l->has_lock_dwell_s()) l->set_lock_dwell_s(pll.lock_dwell_s);
    if (!l->has_report_cutoff_hz()) l->set_report_cutoff_hz(pll.report_cutoff_Hz);
    const sync::SynchroniserParams sy;
    auto* s = p->mutable_synchroniser();
    if (!s->has_kp_hz_per_rad()) s->set_kp_hz_per_rad(sy.kp_Hz_per_rad);
    if (!s->has_ki_hz_per_rad_s()) s->set_ki_hz_per_rad_s(sy.ki_Hz_per_rad_s);
    if (!s->has_df_max_hz()) s->set_df_max_hz(sy.df_max_Hz);
    if (!s->has_kv_per_s()) s->set_kv_per_s(sy.kv_per_s);
    if (!s->has_de_max_v()) s->set_de_max_v(sy.de_max_V);
    if (!s->has_angle_tol_deg()) s->set_angle_tol_deg(sy.angle_tol_rad / kRadPerDeg);
    if (!s->has_f_tol_hz()) s->set_f_tol_hz(sy.f_tol_Hz);
    if (!s->has_v_tol_v()) s->set_v_tol_v(sy.v_tol_V);
    if (!s->has_dwell_s()) s->set_dwell_s(sy.dwell_s);
    if (!s->has_release_tau_s()) s->set_release_tau_s(sy.release_tau_s);
    if (!p->has_matching()) {
      bool open = false;
      for (const auto& b : c.breakers())
        if (b.name() == p->breaker()) open = !b.closed();
      p->set_matching(open);
    }
    if (!p->has_auto_close()) p->set_auto_close(true);
  }
}

namespace {

// The one rate of every outer loop: the first unit's period, and whose it is ("" before any).
struct SharedPeriod {
  double period_s = 0.0;
  std::string owner;
};

// outer_loop.period_s: finite, > 0, a whole multiple of dt, within the run, the same for every
// unit. False if it is not finite and > 0 (nothing else can be checked against it).
bool checkPeriod(const Case& c, const Inverter& m, SharedPeriod& shared,
                 const std::function<void(const std::string&, const std::string&)>& add) {
  const double ts = m.outer_loop().period_s();
  if (!(ts > 0) || !std::isfinite(ts)) {
    add("period_s", "= " + formatNumber(ts) + " is invalid: must be finite and > 0");
    return false;
  }
  const double dt = c.solver().dt_s();
  if (dt > 0) {
    const double ratio = ts / dt;
    if (std::abs(ratio - std::round(ratio)) > 1e-9 * ratio || std::round(ratio) < 1)
      add("period_s", "= " + formatNumber(ts) +
                          " is invalid: must be a whole multiple of "
                          "solver.dt_s (" +
                          formatNumber(dt) + ")");
  }
  // The loops count their period in int64 steps (core/tasks.h): 1e30 s at 1e-6 s did not fit
  // (llround's overflow) and was refused at the build as "a period of -9223372036854775808
  // steps". t_end_s / dt_s is at most 1e11 (Checker), so a period within the run fits.
  const double t_end = c.solver().t_end_s();
  if (t_end > 0 && ts > t_end)
    add("period_s", "= " + formatNumber(ts) + " is invalid: must be at most solver.t_end_s (" +
                        formatNumber(t_end) + ")");
  if (shared.owner.empty()) {
    shared.period_s = ts;
    shared.owner = m.name();
  } else if (ts != shared.period_s) {
    add("period_s", "= " + formatNumber(ts) + " is invalid: every outer loop runs at one rate; '" +
                        shared.owner + "' has " + formatNumber(shared.period_s) + " s");
  }
  return true;
}

// Inverter i's outer loop: its period, rating, the parameters of the mode in use (a DROOP unit
// does not use vsm.damping_pu) and its setpoints.
void checkOuterLoop(const Case& c, int i, SharedPeriod& shared,
                    std::vector<OuterLoopProblem>& out) {
  const auto& m = c.inverters(i);
  const auto& o = m.outer_loop();
  const std::string who = "inverter '" + m.name() + "'";
  auto add = [&](const std::string& field, const std::string& text) {
    out.push_back({i, "outer_loop", field, who + ": outer_loop." + field + " " + text});
  };
  if (!checkPeriod(c, m, shared, add)) return;
  const double ts = o.period_s();
  if (!(o.s_rated_va() > 0))
    add("s_rated_VA", "= " + formatNumber(o.s_rated_va()) + " is invalid: must be > 0");
  const sync::Rating rating = toRating(m, c.f_nominal_hz());
  if (!(rating.s_rated_VA > 0)) return;
  collect(out, i, "outer_loop", who, [&] { sync::makeCoeffs(toPowerMeterParams(o.meter()), ts); });
  if (o.mode() == OuterLoop::DROOP)
    collect(out, i, "outer_loop", who,
            [&] { sync::makeCoeffs(toDroopParams(o.droop(), rating), ts); });
  if (o.mode() == OuterLoop::VSM)
    collect(out, i, "outer_loop", who, [&] { sync::makeCoeffs(toVsmParams(o.vsm(), rating), ts); });
  if (!(o.setpoints().f_hz() > 0))
    add("setpoints.f_Hz", "= " + formatNumber(o.setpoints().f_hz()) + " is invalid: must be > 0");
  if (!(o.setpoints().e_v() >= 0))
    add("setpoints.e_V", "= " + formatNumber(o.setpoints().e_v()) + " is invalid: must be >= 0");
}

// Secondary control and the PCC synchroniser act through the units' outer loops.
void needOuterLoop(const SharedPeriod& shared, const std::string& block,
                   std::vector<OuterLoopProblem>& out) {
  if (shared.owner.empty())
    out.push_back({-1, block, "",
                   block + ": needs at least one inverter with an outer loop (outer_loop.mode "
                           "DROOP, VSM or ISOCHRONOUS)"});
}

// pcc.breaker names a breaker, and pcc.grid_bus is one of its ends.
void checkPccBreaker(const Case& c, std::vector<OuterLoopProblem>& out) {
  const auto& p = c.pcc();
  const Breaker* brk = nullptr;
  std::string names;
  for (const auto& b : c.breakers()) {
    names += (names.empty() ? "" : ", ") + b.name();
    if (b.name() == p.breaker()) brk = &b;
  }
  if (brk == nullptr) {
    out.push_back({-1, "pcc", "breaker",
                   "pcc: field breaker: no breaker '" + p.breaker() +
                       "' (breakers: " + (names.empty() ? "none" : names) + ")"});
  } else if (p.grid_bus() != brk->from() && p.grid_bus() != brk->to()) {
    out.push_back({-1, "pcc", "grid_bus",
                   "pcc: field grid_bus: '" + p.grid_bus() + "' is not an end of breaker '" +
                       brk->name() + "' (" + brk->from() + ", " + brk->to() + ")"});
  }
}

}  // namespace

std::vector<OuterLoopProblem> validateOuterLoops(const Case& c) {
  std::vector<OuterLoopProblem> out;
  SharedPeriod shared;
  for (int i = 0; i < c.inverters_size(); ++i)
    if (hasOuterLoop(c.inverters(i))) checkOuterLoop(c, i, shared, out);
  const double ts = shared.period_s > 0 ? shared.period_s : sync::OuterLoopsParams{}.ts_s;
  if (c.has_secondary()) {
    needOuterLoop(shared, "secondary", out);
    collect(out, -1, "secondary", "secondary",
            [&] { sync::makeCoeffs(toSecondaryParams(c.secondary(), c.f_nominal_hz()), ts); });
  }
  if (c.has_pcc()) {
    const auto& p = c.pcc();
    needOuterLoop(shared, "pcc", out);
    checkPccBreaker(c, out);
    collect(out, -1, "pcc", "pcc",
            [&] { sync::makeCoeffs(toPllParams(p.pll(), c.f_nominal_hz()), ts); });
    collect(out, -1, "pcc", "pcc",
            [&] { sync::makeCoeffs(toSynchroniserParams(p.synchroniser()), ts); });
  }
  return out;
}

}  // namespace mg::cases
