// The verdict on a run (health.h): the health fields of the inverter windows, the findings and
// the design warnings of `validate`.
#include "cases/health.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <numbers>

#include "cases/inverter_params.h"
#include "cases/kinds.h"
#include "cases/model.h"
#include "cases/window_health.h"
#include "core/format.h"

namespace mg::cases {

namespace {

constexpr double kSqrt2 = std::numbers::sqrt2;

double ratedVaOf(const Inverter& spec, const inv::InverterParams& p) {
  if (spec.has_outer_loop() && spec.outer_loop().mode() != OuterLoop::NONE &&
      spec.outer_loop().s_rated_va() > 0)
    return spec.outer_loop().s_rated_va();
  return std::hypot(p.rating.p_W, p.rating.q_var);
}

double ratedPeakA(const inv::InverterParams& p, double s_va) {
  return p.reference.v_rms_V > 0 ? kSqrt2 * s_va / (3.0 * p.reference.v_rms_V) : metrics::kNaN;
}

bool hysteresis(const inv::InverterParams& p) {
  return p.controller == inv::ControllerKind::kSmc || p.controller == inv::ControllerKind::kSsmc;
}

// Peak-to-peak i_f ripple [A]: a hysteresis leg holds for at least t_di, a sine-PWM leg for half
// a carrier period, with about v_dc across L_f near the zero crossing of u_o.
double rippleA(const inv::InverterParams& p) {
  const double held = hysteresis(p) ? p.sampling.t_di_s : 0.5 / p.pwm.f_carrier_Hz;
  return p.dc.v_dc_V * held / p.filter.l_f_H;
}

// One signal's settle test as JSON; appends "<name> trend" / "<name> oscillation" to `failed`.
Json settleJson(const char* name, std::span<const double> y, double tolerance, Json& failed,
                bool& all_defined) {
  const metrics::SettleTest t = metrics::settleTest(y, tolerance);
  Json j = Json::object();
  j["change"] = numberOrNull(t.change);
  j["oscillation"] = numberOrNull(t.oscillation);
  j["tolerance"] = tolerance;
  if (!t.defined) all_defined = false;
  if (!t.trend_ok) failed.push_back(std::string(name) + " trend");
  if (!t.oscillation_ok) failed.push_back(std::string(name) + " oscillation");
  return j;
}

Json settledJson(const Model& m, const WindowPlan& w, const WindowPlan::InverterTap& t,
                 double s_va) {
  const inv::InverterParams& p = m.bank->params(t.inv);
  const auto block = static_cast<std::size_t>(t.cycle_steps);
  std::array<std::span<const double>, 3> uo;
  for (int k = 0; k < 3; ++k) uo[k] = w.tap.span(t.uo[k]);
  const std::vector<double> mag = metrics::magnitudeBlockMeans(uo, block);
  Json failed = Json::array(), tests = Json::object();
  bool defined = true;
  tests["P"] =
      settleJson("P", w.tap.blockMeans(t.p_cycles), health::kSettleShare * s_va, failed, defined);
  tests["Q"] =
      settleJson("Q", w.tap.blockMeans(t.q_cycles), health::kSettleShare * s_va, failed, defined);
  if (t.f_outer >= 0) {
    const std::vector<double> f = metrics::blockMeans(w.tap.span(t.f_outer), block);
    tests["f"] = settleJson("f", f, health::kSettleFrequencyHz, failed, defined);
  }
  tests["u"] = settleJson("u", mag, health::kSettleMagnitudeShare * kSqrt2 * p.reference.v_rms_V,
                          failed, defined);
  Json j = Json::object();
  j["ok"] = defined ? Json(failed.empty()) : Json(nullptr);
  j["failed"] = std::move(failed);
  j["cycles"] = w.tap.blockMeans(t.p_cycles).size();
  j["tests"] = std::move(tests);
  return j;
}

// The slow mode of P's cycle means and its swing around the trend.
Json modeJson(const WindowPlan& w, const WindowPlan::InverterTap& t, double cycle_s, double s_va) {
  const auto y = w.tap.blockMeans(t.p_cycles);
  const metrics::SettleTest st = metrics::settleTest(y, 0.0);
  const metrics::DampedMode mode = metrics::dampedMode(y, cycle_s);
  Json j = Json::object();
  j["swing_W"] = numberOrNull(st.oscillation);
  j["swing_pu"] = numberOrNull(st.oscillation / s_va);
  j["f_Hz"] = mode.found ? numberOrNull(mode.f_Hz) : Json(nullptr);
  j["damping_ratio"] = mode.found ? numberOrNull(mode.zeta) : Json(nullptr);
  j["phase_deg"] =
      mode.found ? numberOrNull(metrics::modePhaseDeg(y, cycle_s, mode.f_Hz)) : Json(nullptr);
  return j;
}

double fraction(std::int64_t part, std::int64_t whole) {
  return whole > 0 ? static_cast<double>(part) / static_cast<double>(whole) : metrics::kNaN;
}

}  // namespace

double health::ratedVa(const Model& m, int inverter) {
  return ratedVaOf(m.spec.inverters(inverter), m.bank->params(inverter));
}

void addWindowHealth(const Model& m, const WindowPlan& w, int tap, Json& wj) {
  const WindowPlan::InverterTap& t = w.inverters[static_cast<std::size_t>(tap)];
  const double s_va = health::ratedVa(m, t.inv);
  const double len_s = static_cast<double>(w.tap.n1 - w.tap.n0) * m.dt;
  wj["steady"] = steadyWindow(m.spec, m.applied_events, *w.spec);
  wj["current_limited_fraction"] = numberOrNull(fraction(t.limited, w.tap.n1 - w.tap.n0));
  std::int64_t outside = 0;
  for (int k = 0; k < 3; ++k) outside += t.outside[k];
  wj["precision_margin_negative_fraction"] = numberOrNull(fraction(outside, 3 * t.samples));
  for (int k = 0; k < 3; ++k) {
    Json& ph = wj["phases"][static_cast<std::size_t>(k)];
    const double limiter = len_s > 0 ? static_cast<double>(t.limiter[k]) / 2.0 / len_s : 0.0;
    const double all = len_s > 0 ? static_cast<double>(t.transitions[k]) / 2.0 / len_s : 0.0;
    ph["fsw_controller_Hz"] = numberOrNull(len_s > 0 ? all - limiter : metrics::kNaN);
    ph["fsw_limiter_Hz"] = numberOrNull(len_s > 0 ? limiter : metrics::kNaN);
  }
  wj["settled"] = settledJson(m, w, t, s_va);
  wj["p_mode"] = modeJson(w, t, static_cast<double>(t.cycle_steps) * m.dt, s_va);
}

}  // namespace mg::cases

namespace mg::cases {

namespace {

Json finding(const std::string& kind, const std::string& window, const std::string& inverter,
             const std::string& message) {
  Json f = Json::object();
  // A unique key (one finding per kind, window and inverter; an oscillation per window).
  f["name"] =
      kind + (window.empty() ? "" : ":" + window) + (inverter.empty() ? "" : ":" + inverter);
  f["kind"] = kind;
  if (!window.empty()) f["window"] = window;
  Json names = Json::array();
  if (!inverter.empty()) names.push_back(inverter);
  f["inverters"] = std::move(names);
  f["message"] = message;
  return f;
}

double num(const Json& j, const char* key) {
  const auto it = j.find(key);
  return it != j.end() && it->is_number() ? it->get<double>() : metrics::kNaN;
}

std::string pct(double share) { return formatNumber(std::round(share * 1000.0) / 10.0) + " %"; }

// A steady window's findings of one inverter.
void steadyFindings(const std::string& name, const Json& w, Json& out) {
  const std::string win = w["name"].get<std::string>();
  const std::string at = "inverter '" + name + "', window '" + win + "': ";
  const double limited = num(w, "current_limited_fraction");
  if (limited > health::kLimitedFraction) {
    Json f = finding("current_limited", win, name,
                     at + "current-limited in " + pct(limited) + " of a steady window (above " +
                         pct(health::kLimitedFraction) + ")");
    f["current_limited_fraction"] = limited;
    out.push_back(std::move(f));
  }
  const Json& settled = w["settled"];
  if (settled["ok"].is_boolean() && !settled["ok"].get<bool>()) {
    std::string what;
    for (const auto& s : settled["failed"])
      what += (what.empty() ? "" : ", ") + s.get<std::string>();
    Json f = finding("not_settled", win, name, at + "not settled (" + what + ")");
    f["failed"] = settled["failed"];
    out.push_back(std::move(f));
  }
  const double negative = num(w, "precision_margin_negative_fraction");
  if (negative > 0) {
    Json f = finding("precision_margin", win, name,
                     at + "precision margin below zero in " + pct(negative) +
                         " of the samples of a steady window");
    f["precision_margin_negative_fraction"] = negative;
    out.push_back(std::move(f));
  }
}

void switchingFindings(const Model& m, int i, const Json& w, Json& out) {
  const inv::InverterParams& p = m.bank->params(i);
  if (p.fidelity != inv::Fidelity::kSwitching) return;
  const double f_max = 0.5 / p.sampling.t_di_s;
  double fsw = 0.0, by_limiter = 0.0;
  for (const auto& ph : w["phases"]) {
    if (num(ph, "fsw_Hz") > fsw) {
      fsw = num(ph, "fsw_Hz");
      by_limiter = num(ph, "fsw_limiter_Hz");
    }
  }
  if (!(fsw > f_max * (1.0 + 1e-9))) return;
  const std::string win = w["name"].get<std::string>();
  Json f = finding("switching_frequency", win, p.name,
                   "inverter '" + p.name + "', window '" + win + "': switching at " +
                       formatNumber(std::round(fsw)) +
                       " Hz, above 1/(2 t_di) = " + formatNumber(std::round(f_max)) + " Hz (" +
                       formatNumber(std::round(fsw - by_limiter)) + " Hz from the controller, " +
                       formatNumber(std::round(by_limiter)) +
                       " Hz from the current limiter, which acts at every network step)");
  f["fsw_Hz"] = fsw;
  f["fsw_limiter_Hz"] = by_limiter;
  f["fsw_max_Hz"] = f_max;
  out.push_back(std::move(f));
}

// Per window: the units whose P swings with a poorly damped mode; the mode of the largest swing.
void oscillationFindings(const Json& inverters, Json& out) {
  std::map<std::string, std::vector<std::pair<std::string, const Json*>>> by_window;
  std::vector<std::string> order;
  for (const auto& inv : inverters) {
    for (const auto& w : inv["windows"]) {
      const Json& pm = w["p_mode"];
      const double zeta = num(pm, "damping_ratio");
      if (!(num(pm, "swing_pu") > health::kOscillationShare) || !(zeta < health::kPoorDamping))
        continue;
      const std::string win = w["name"].get<std::string>();
      if (by_window.find(win) == by_window.end()) order.push_back(win);
      by_window[win].emplace_back(inv["name"].get<std::string>(), &pm);
    }
  }
  for (const auto& win : order) {
    const auto& units = by_window[win];
    const Json* top = units.front().second;
    for (const auto& u : units)
      if (num(*u.second, "swing_pu") > num(*top, "swing_pu")) top = u.second;
    Json list = Json::array();
    std::string names;
    bool against = false;
    for (const auto& [n, pm] : units) {
      // Phase relative to the largest swing, in (-180, 180].
      double rel = std::remainder(num(*pm, "phase_deg") - num(*top, "phase_deg"), 360.0);
      if (rel <= -180.0) rel += 360.0;
      against = against || std::abs(rel) > 90.0;
      Json u = Json::object();
      u["name"] = n;
      u["swing_pu"] = num(*pm, "swing_pu");
      u["phase_deg"] = numberOrNull(rel);
      list.push_back(std::move(u));
      names += (names.empty() ? "'" : ", '") + n + "' (" + formatNumber(std::round(rel)) + " deg)";
    }
    Json f = finding("oscillation", win, "",
                     "window '" + win + "': poorly damped oscillation of " +
                         formatNumber(std::round(num(*top, "f_Hz") * 100) / 100) +
                         " Hz, damping ratio " +
                         formatNumber(std::round(num(*top, "damping_ratio") * 1000) / 1000) +
                         " (below " + formatNumber(health::kPoorDamping) + "), P of " + names +
                         (against ? ", units swinging against each other" : ", swinging together") +
                         ", up to " + pct(num(*top, "swing_pu")) + " of a rating peak to peak");
    Json in = Json::array();
    for (const auto& u : units) in.push_back(u.first);
    f["inverters"] = std::move(in);
    f["f_Hz"] = num(*top, "f_Hz");
    f["damping_ratio"] = num(*top, "damping_ratio");
    f["units"] = std::move(list);
    out.push_back(std::move(f));
  }
}

}  // namespace

Json healthJson(const Model& m, const Json& inverters) {
  Json findings = Json::array();
  for (int i = 0; i < m.spec.inverters_size(); ++i) {
    const inv::InverterParams& p = m.bank->params(i);
    if (p.fidelity == inv::Fidelity::kIdeal) continue;
    const double ripple = rippleA(p), rated = ratedPeakA(p, health::ratedVa(m, i));
    if (ripple > health::kRippleShare * rated) {
      Json f = finding("switching_ripple", "", p.name,
                       "inverter '" + p.name + "': switching ripple of about " +
                           formatNumber(std::round(ripple * 10) / 10) + " A peak to peak, " +
                           pct(ripple / rated) + " of the rated peak current " +
                           formatNumber(std::round(rated * 10) / 10) + " A (above " +
                           pct(health::kRippleShare) + ")" +
                           (p.fidelity == inv::Fidelity::kAveraged
                                ? "; the hardware ripples, the averaged model does not"
                                : ""));
      f["ripple_A"] = ripple;
      f["rated_peak_A"] = rated;
      findings.push_back(std::move(f));
    }
  }
  for (std::size_t i = 0; i < inverters.size(); ++i) {
    const Json& inv = inverters[i];
    for (const auto& w : inv["windows"]) {
      if (w["steady"].get<bool>()) steadyFindings(inv["name"].get<std::string>(), w, findings);
      switchingFindings(m, static_cast<int>(i), w, findings);
    }
  }
  oscillationFindings(inverters, findings);
  Json h = Json::object();
  h["verdict"] = findings.empty() ? "ok" : "suspect";
  h["findings"] = std::move(findings);
  return h;
}

std::vector<std::string> designWarnings(const Case& c) {
  std::vector<std::string> out;
  const double dt = c.solver().dt_s();
  double tau_min = metrics::kNaN;
  std::string tau_what;
  auto consider = [&](double tau, const std::string& what) {
    if (tau > 0 && std::isfinite(tau) && !(tau >= tau_min)) {
      tau_min = tau;
      tau_what = what;
    }
  };
  for (int i = 0; i < c.inverters_size(); ++i) {
    const inv::InverterParams p = toInverterParams(c.inverters(i));
    const std::string at = "inverter '" + p.name + "': ";
    const auto& fl = p.filter;
    const double f_r = 1.0 / (2.0 * std::numbers::pi * std::sqrt(fl.l_f_H * fl.c_f_F));
    if (fl.r_lf_ohm > 0) consider(fl.l_f_H / fl.r_lf_ohm, at + "L_f / R_lf");
    if (fl.r_cf_ohm > 0) consider(fl.r_cf_ohm * fl.c_f_F, at + "R_cf C_f");
    if (fl.r_coupling_ohm > 0 && fl.l_coupling_H > 0)
      consider(fl.l_coupling_H / fl.r_coupling_ohm, at + "L_coupling / R_coupling");
    consider(1.0 / (2.0 * std::numbers::pi * f_r), at + "sqrt(L_f C_f)");
    if (p.fidelity == inv::Fidelity::kIdeal) continue;
    const double ripple = rippleA(p);
    const std::string how = hysteresis(p) ? "v_dc t_di / L_f" : "v_dc / (2 L_f f_carrier)";
    if (p.current_limit.i_peak_A > 0 && ripple > health::kRippleShare * p.current_limit.i_peak_A)
      out.push_back(at + "switching ripple " + how + " = " +
                    formatNumber(std::round(ripple * 10) / 10) + " A peak to peak is " +
                    pct(ripple / p.current_limit.i_peak_A) +
                    " of current_limit.i_peak_A = " + formatNumber(p.current_limit.i_peak_A) +
                    " A (above " + pct(health::kRippleShare) + "): raise L_f or lower t_di");
    const double f_s = 1.0 / p.sampling.t_di_s;
    if (f_r > 0.1 * f_s)
      out.push_back(
          at + "LC resonance 1 / (2 pi sqrt(L_f C_f)) = " + formatNumber(std::round(f_r)) +
          " Hz is above a tenth of the sampling rate 1 / t_di = " + formatNumber(std::round(f_s)) +
          " Hz: the controller sees it with fewer than "
          "10 samples per period");
  }
  const double w_n = 2.0 * std::numbers::pi * c.f_nominal_hz();
  for (const auto& l : c.lines()) {
    double r = l.r1_ohm_per_km(), x = l.x1_ohm_per_km();
    for (const auto& t : c.line_types())
      if (!l.line_type().empty() && t.name() == l.line_type()) {
        r = t.r1_ohm_per_km();
        x = t.x1_ohm_per_km();
      }
    if (r > 0 && x > 0) consider(x / w_n / r, "line '" + l.name() + "': L / R");
  }
  if (dt > 0 && tau_min < 10.0 * dt)
    out.push_back("solver: dt_s = " + formatNumber(dt) +
                  " s is more than a tenth of the smallest " + "time constant found, " + tau_what +
                  " = " + forPeople(tau_min) + " s: it is resolved by fewer than 10 steps");
  return out;
}

}  // namespace mg::cases
