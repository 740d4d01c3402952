#include "inverters/inverter.h"

#include <algorithm>
#include <cmath>
#include <complex>
#include <cstdio>
#include <numbers>

#include "core/format.h"
#include "inverters/precision.h"
#include "network/companion.h"
#include "network/network.h"

namespace mg::inv {
namespace {

// The shortest text that reads back to v; whole numbers below 1e9 in plain digits ("100000",
// not "1e+05"). These messages have always written -0 as "0".
std::string number(double v) { return shortest(v == 0.0 ? 0.0 : v, 1e9); }

// A derived bound, to 6 significant digits (1 / (2 t_di) reads 50000, not 49999.99999999999).
std::string pretty(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

// Adds "inverter '<inv>': <field> = <value> is invalid: must be <valid>" unless ok.
void require(ProblemList& problems, bool ok, std::string_view inverter, const char* field,
             double value, const std::string& valid) {
  if (ok) return;
  problems.add("inverter '" + std::string(inverter) + "': " + field + " = " + number(value) +
               " is invalid: must be " + valid);
}

// The bank counts a decision interval in int network steps.
constexpr double kMaxStepsPerSample = 1e9;

bool finite(double x) { return std::isfinite(x); }
bool positive(double x) { return std::isfinite(x) && x > 0.0; }
bool nonNegative(double x) { return std::isfinite(x) && x >= 0.0; }

}  // namespace

bool hasCoupling(const FilterParams& f) { return f.r_coupling_ohm > 0.0 || f.l_coupling_H > 0.0; }

FilterCompanion filterCompanion(const FilterParams& f, bool ideal, double dt) {
  FilterCompanion c;
  // The companion kernel's constants (network/companion.h). 2L/dt as 2 L / dt, not the
  // network's (2/dt) L: the two differ in the last bit for some L, and the goldens pin this one.
  if (ideal) {
    c.y_f = 1.0 / kIdealSourceR_ohm;
  } else {
    const net::companion::RlConstants b =
        net::companion::rlConstants(f.r_lf_ohm, 2.0 * f.l_f_H / dt);
    c.y_f = b.y;
    c.k_f_trap = b.k_trap;
    c.k_f_be = b.k_be;
  }
  const net::companion::RcConstants rc = net::companion::rcConstants(f.r_cf_ohm, f.c_f_F, dt);
  c.a_c = rc.a;
  c.g_c = rc.g;
  if (hasCoupling(f)) {
    const net::companion::RlConstants k =
        net::companion::rlConstants(f.r_coupling_ohm, 2.0 * f.l_coupling_H / dt);
    c.y_cpl = k.y;
    c.k_cpl_trap = k.k_trap;
    c.k_cpl_be = k.k_be;
  }
  return c;
}

void validate(const FilterParams& p, std::string_view inv, ProblemList& problems) {
  require(problems, positive(p.l_f_H), inv, "filter.l_f_H", p.l_f_H, "> 0");
  require(problems, nonNegative(p.r_lf_ohm), inv, "filter.r_lf_ohm", p.r_lf_ohm, ">= 0");
  require(problems, positive(p.c_f_F), inv, "filter.c_f_F", p.c_f_F, "> 0");
  require(problems, nonNegative(p.r_cf_ohm), inv, "filter.r_cf_ohm", p.r_cf_ohm, ">= 0");
  require(problems, nonNegative(p.r_coupling_ohm), inv, "filter.r_coupling_ohm", p.r_coupling_ohm,
          ">= 0");
  require(problems, nonNegative(p.l_coupling_H), inv, "filter.l_coupling_H", p.l_coupling_H,
          ">= 0");
}

void validate(const SmcParams& p, std::string_view inv, ProblemList& problems) {
  require(problems, positive(p.lambda_per_s), inv, "smc.lambda_per_s", p.lambda_per_s, "> 0");
  require(problems, positive(p.h_V_per_s), inv, "smc.h_V_per_s", p.h_V_per_s, "> 0");
  require(problems, positive(p.k_eq_per_s), inv, "smc.k_eq_per_s", p.k_eq_per_s, "> 0");
}

void validate(const SsmcParams& p, std::string_view inv, ProblemList& problems) {
  require(problems, positive(p.w0_rad_per_s), inv, "ssmc.w0_rad_per_s", p.w0_rad_per_s, "> 0");
  require(problems, positive(p.zeta), inv, "ssmc.zeta", p.zeta, "> 0");
  require(problems, positive(p.sat_limit_h), inv, "ssmc.sat_limit_h", p.sat_limit_h,
          "> 0 (in units of h)");
}

void validate(const PwmParams& p, std::string_view inv, ProblemList& problems) {
  require(problems, positive(p.f_carrier_Hz), inv, "pwm.f_carrier_Hz", p.f_carrier_Hz, "> 0");
}

void validate(const PiLoopParams& p, std::string_view inv, ProblemList& problems) {
  require(problems, nonNegative(p.kp_v_A_per_V), inv, "pi.kp_v_A_per_V", p.kp_v_A_per_V, ">= 0");
  require(problems, nonNegative(p.ki_v_A_per_Vs), inv, "pi.ki_v_A_per_Vs", p.ki_v_A_per_Vs, ">= 0");
  require(problems, nonNegative(p.kp_i_V_per_A), inv, "pi.kp_i_V_per_A", p.kp_i_V_per_A, ">= 0");
  require(problems, nonNegative(p.ki_i_V_per_As), inv, "pi.ki_i_V_per_As", p.ki_i_V_per_As, ">= 0");
  require(problems, nonNegative(p.feed_forward_gain) && p.feed_forward_gain <= 1.0, inv,
          "pi.feed_forward_gain", p.feed_forward_gain, "in [0, 1]");
}

void validate(const CurrentLimitParams& p, std::string_view inv, ProblemList& problems) {
  require(problems, nonNegative(p.i_peak_A), inv, "current_limit.i_peak_A", p.i_peak_A,
          ">= 0 (0: no limit)");
}

void validate(const PrecisionParams& p, std::string_view inv, ProblemList& problems) {
  require(problems, nonNegative(p.f_model_V_per_s2), inv, "precision.f_model_V_per_s2",
          p.f_model_V_per_s2, ">= 0");
  require(problems, positive(p.eta_V_per_s2), inv, "precision.eta_V_per_s2", p.eta_V_per_s2, "> 0");
}

void validate(const DcLinkParams& p, std::string_view inv, ProblemList& problems) {
  require(problems, positive(p.v_dc_V), inv, "dc.v_dc_V", p.v_dc_V, "> 0");
  require(problems, positive(p.v_nominal_V), inv, "dc.v_nominal_V", p.v_nominal_V, "> 0");
  if (p.kind == DcLinkKind::kCapacitor) {
    require(problems, positive(p.c_dc_F), inv, "dc.c_dc_F", p.c_dc_F, "> 0 for a capacitor link");
    require(problems, positive(p.r_source_ohm), inv, "dc.r_source_ohm", p.r_source_ohm,
            "> 0 for a capacitor link");
    require(problems, nonNegative(p.p_max_W), inv, "dc.p_max_W", p.p_max_W, ">= 0 (0: no limit)");
  }
}

void validate(const ReferenceParams& p, std::string_view inv, ProblemList& problems) {
  require(problems, nonNegative(p.v_rms_V), inv, "reference.v_rms_V", p.v_rms_V, ">= 0");
  require(problems, positive(p.f_Hz), inv, "reference.f_Hz", p.f_Hz, "> 0");
  require(problems, finite(p.phase_rad), inv, "reference.phase_rad", p.phase_rad, "finite");
}

void validate(const SamplingParams& p, std::string_view inv, ProblemList& problems) {
  require(problems, positive(p.t_di_s), inv, "sampling.t_di_s", p.t_di_s, "> 0");
  require(problems, p.delay_samples == 0 || p.delay_samples == 1, inv, "sampling.delay_samples",
          p.delay_samples, "0 or 1");
  require(problems, nonNegative(p.dead_time_s), inv, "sampling.dead_time_s", p.dead_time_s, ">= 0");
}

void validate(const RatingParams& p, std::string_view inv, ProblemList& problems) {
  require(problems, nonNegative(p.p_W), inv, "rating.p_W", p.p_W, ">= 0");
  require(problems, finite(p.q_var), inv, "rating.q_var", p.q_var, "finite");
}

namespace {

// The filter's companion impedances at the step dt against net::kMinImpedanceOhmPerVolt (issue
// 12): the bank computes i_f = j_f - y_f u (and i_c likewise), so through an impedance tiny next
// to the inverter's voltages the currents, and the controllers that use them, are rounding. The
// voltage is the largest the inverter makes: its dc link (the bridge emf) or its reference peak;
// for `ideal`, the reference peak behind kIdealSourceR_ohm.
void validateImpedances(const InverterParams& p, double dt_s, ProblemList& problems) {
  const FilterParams& f = p.filter;
  if (!positive(f.l_f_H) || !positive(f.c_f_F) || !nonNegative(f.r_lf_ohm) ||
      !nonNegative(f.r_cf_ohm) || !nonNegative(f.r_coupling_ohm) || !nonNegative(f.l_coupling_H))
    return;  // reported by validate(FilterParams)
  const std::string_view inv = p.name;
  const bool ideal = p.fidelity == Fidelity::kIdeal;
  const double v_reference = std::sqrt(2.0) * p.reference.v_rms_V;
  const double v_peak =
      ideal ? v_reference : std::max({p.dc.v_dc_V, p.dc.v_nominal_V, v_reference});
  if (!positive(v_peak)) return;
  const double z_min = net::kMinImpedanceOhmPerVolt * v_peak;
  const std::string why = " ohm, " + pretty(net::kMinImpedanceOhmPerVolt) +
                          " ohm per volt of the inverter's largest voltage, " + pretty(v_peak) +
                          " V" +
                          (ideal ? " (its reference peak)" : " (dc link or reference peak)") +
                          ": its current's rounding error is about 3e-16 V / z, 3e-6 A at the "
                          "bound";
  const FilterCompanion c = filterCompanion(f, ideal, dt_s);
  auto atLeast = [&](double y, const char* field, double value, const char* what) {
    require(problems, !(1.0 / y < z_min), inv, field, value,
            std::string("such that ") + what + " = " + pretty(1.0 / y) + " ohm is at least " +
                pretty(z_min) + why);
  };
  if (ideal) {
    require(problems, !(kIdealSourceR_ohm < z_min), inv, "reference.v_rms_V", p.reference.v_rms_V,
            "at most " +
                pretty(kIdealSourceR_ohm / (net::kMinImpedanceOhmPerVolt * std::sqrt(2.0))) +
                " V for fidelity IDEAL (the reference acts behind " + pretty(kIdealSourceR_ohm) +
                " ohm, and " + pretty(net::kMinImpedanceOhmPerVolt) +
                " ohm per volt of its peak is the smallest impedance whose current the solver "
                "resolves)");
  } else {
    atLeast(c.y_f, "filter.l_f_H", f.l_f_H,
            "the bridge branch's impedance at the network step, r_lf_ohm + 2 l_f_H / dt");
  }
  atLeast(c.g_c, "filter.c_f_F", f.c_f_F,
          "the capacitor branch's impedance at the network step, r_cf_ohm + dt / (2 c_f_F)");
  if (hasCoupling(f))
    atLeast(c.y_cpl, f.l_coupling_H > 0.0 ? "filter.l_coupling_H" : "filter.r_coupling_ohm",
            f.l_coupling_H > 0.0 ? f.l_coupling_H : f.r_coupling_ohm,
            "the coupling's impedance at the network step, r_coupling_ohm + 2 l_coupling_H / dt");
}

}  // namespace

void validate(const InverterParams& p, double dt_s, ProblemList& problems) {
  const std::string_view inv = p.name;
  if (p.name.empty()) problems.add("inverter: name must not be empty");
  if (p.bus.empty()) problems.add("inverter '" + p.name + "': bus must not be empty");
  validate(p.filter, inv, problems);
  validate(p.smc, inv, problems);
  validate(p.ssmc, inv, problems);
  validate(p.pwm, inv, problems);
  validate(p.pi, inv, problems);
  validate(p.current_limit, inv, problems);
  validate(p.precision, inv, problems);
  validate(p.dc, inv, problems);
  validate(p.reference, inv, problems);
  validate(p.sampling, inv, problems);
  validate(p.rating, inv, problems);
  if (!positive(dt_s) || !positive(p.sampling.t_di_s)) return;

  const double k = p.sampling.t_di_s / dt_s;
  const bool whole = k >= 1.0 - 1e-9 && std::abs(k - std::round(k)) <= 1e-9 * k;
  require(problems, whole, inv, "sampling.t_di_s", p.sampling.t_di_s,
          "a whole multiple of the network step dt = " + number(dt_s) +
              " s (nearest: " + pretty(std::max(1.0, std::round(k)) * dt_s) + " s)");
  require(problems, k <= kMaxStepsPerSample, inv, "sampling.t_di_s", p.sampling.t_di_s,
          "at most " + pretty(kMaxStepsPerSample) + " network steps (" +
              pretty(kMaxStepsPerSample * dt_s) + " s)");
  const double t_di = p.sampling.t_di_s;
  if (p.sampling.dead_time_s > 0.0) {
    const double kd = p.sampling.dead_time_s / dt_s;
    const bool hysteresis =
        p.controller == ControllerKind::kSmc || p.controller == ControllerKind::kSsmc;
    require(problems, !hysteresis || std::abs(kd - std::round(kd)) <= 1e-9 * std::max(1.0, kd), inv,
            "sampling.dead_time_s", p.sampling.dead_time_s,
            "a whole multiple of dt = " + number(dt_s) + " s for SMC/SSMC");
    require(problems, p.sampling.dead_time_s < t_di, inv, "sampling.dead_time_s",
            p.sampling.dead_time_s, "< sampling.t_di_s = " + number(t_di) + " s");
  }
  const bool sliding =
      p.controller == ControllerKind::kSmc || p.controller == ControllerKind::kSsmc;
  if (sliding && p.fidelity == Fidelity::kAveraged && positive(p.smc.k_eq_per_s)) {
    require(problems, p.smc.k_eq_per_s * t_di <= 1.0, inv, "smc.k_eq_per_s", p.smc.k_eq_per_s,
            "<= 1 / t_di = " + pretty(1.0 / t_di) +
                " 1/s (the sampled s-loop of the averaged "
                "equivalent control)");
  }
  if (p.controller == ControllerKind::kSsmc && positive(p.ssmc.w0_rad_per_s)) {
    require(problems, p.ssmc.w0_rad_per_s * t_di < std::numbers::pi, inv, "ssmc.w0_rad_per_s",
            p.ssmc.w0_rad_per_s,
            "below Nyquist pi / t_di = " + pretty(std::numbers::pi / t_di) + " rad/s");
  }
  const bool pwm = p.controller == ControllerKind::kDm || p.controller == ControllerKind::kCm ||
                   p.controller == ControllerKind::kPi;
  if (pwm && positive(p.pwm.f_carrier_Hz)) {
    const double half = 0.5 / p.pwm.f_carrier_Hz;
    // The bank counts a half carrier period in int steps too (the regular-sampled latch).
    require(
        problems, half / dt_s <= kMaxStepsPerSample, inv, "pwm.f_carrier_Hz", p.pwm.f_carrier_Hz,
        ">= 1 / (2 * " + pretty(kMaxStepsPerSample) + " dt) = " +
            pretty(0.5 / (kMaxStepsPerSample * dt_s)) + " Hz (a half carrier period of at most " +
            pretty(kMaxStepsPerSample) + " network steps)");
    require(problems, t_di <= half * (1.0 + 1e-9), inv, "pwm.f_carrier_Hz", p.pwm.f_carrier_Hz,
            "<= 1 / (2 t_di) = " + pretty(0.5 / t_di) +
                " Hz (the modulating signal is updated at least twice per carrier period)");
    if (p.pwm.regular_sampled) {
      const double kh = half / t_di;
      require(problems, std::abs(kh - std::round(kh)) <= 1e-9 * kh, inv, "pwm.f_carrier_Hz",
              p.pwm.f_carrier_Hz,
              "such that 1 / (2 f_carrier) is a whole multiple of t_di for regular sampling");
    }
  }
  validateImpedances(p, dt_s, problems);
}

const char* toString(Fidelity f) {
  switch (f) {
    case Fidelity::kSwitching:
      return "switching";
    case Fidelity::kAveraged:
      return "averaged";
    case Fidelity::kIdeal:
      return "ideal";
  }
  return "?";
}

const char* toString(ControllerKind c) {
  switch (c) {
    case ControllerKind::kSmc:
      return "smc";
    case ControllerKind::kSsmc:
      return "ssmc";
    case ControllerKind::kDm:
      return "dm";
    case ControllerKind::kCm:
      return "cm";
    case ControllerKind::kPi:
      return "pi";
  }
  return "?";
}

const char* toString(DcLinkKind k) {
  switch (k) {
    case DcLinkKind::kIdeal:
      return "ideal";
    case DcLinkKind::kCapacitor:
      return "capacitor";
  }
  return "?";
}

double peakDemandedBridgeVoltage(const FilterParams& f, double v_rms_V, double f_Hz, double p_W,
                                 double q_var) {
  // Phasors of peak values: U = sqrt2 V, I_o = conj(S_phase / U_rms) sqrt2, I_f = I_o + j w C U,
  // E = U + (R_lf + j w L_f) I_f. The peak of a sinusoid over a cycle is its phasor's modulus.
  using C = std::complex<double>;
  const double w = 2.0 * std::numbers::pi * f_Hz;
  const C u(std::sqrt(2.0) * v_rms_V, 0.0);
  const C s_phase(p_W / 3.0, q_var / 3.0);
  const C i_o = v_rms_V > 0.0 ? std::conj(s_phase / C(v_rms_V, 0.0)) * std::sqrt(2.0) : C(0.0);
  const C i_f = i_o + C(0.0, w * f.c_f_F) * u;
  return std::abs(u + C(f.r_lf_ohm, w * f.l_f_H) * i_f);
}

double predictedMinVdc(const InverterParams& p) {
  const double lc = p.filter.l_f_H * p.filter.c_f_F;
  return peakDemandedBridgeVoltage(p.filter, p.reference.v_rms_V, p.reference.f_Hz, p.rating.p_W,
                                   p.rating.q_var) +
         lc * (p.precision.f_model_V_per_s2 + 2.0 * p.precision.eta_V_per_s2);
}

namespace {
struct SignalInfo {
  const char* name;
  const char* unit;
  bool per_phase;
};
constexpr SignalInfo kSignals[] = {
    {"uo", "V", true},  {"ud", "V", true},      {"e", "V", true},          {"if", "A", true},
    {"io", "A", true},  {"s", "V_per_s", true}, {"serr", "V_per_s", true}, {"bridge", "pu", true},
    {"emf", "V", true}, {"margin", "V", true},  {"vdc", "V", false},       {"idc", "A", false},
    {"p", "W", false},  {"q", "var", false},
};
static_assert(sizeof(kSignals) / sizeof(kSignals[0]) == static_cast<int>(Signal::kCount));
}  // namespace

const char* signalName(Signal s) { return kSignals[static_cast<int>(s)].name; }
const char* signalUnit(Signal s) { return kSignals[static_cast<int>(s)].unit; }
bool perPhase(Signal s) { return kSignals[static_cast<int>(s)].per_phase; }

std::string signalColumn(std::string_view inverter, Signal s, int phase) {
  std::string out(inverter);
  out += '_';
  out += signalName(s);
  if (perPhase(s)) {
    out += '_';
    out += "abc"[phase];
  }
  out += '_';
  out += signalUnit(s);
  return out;
}

Signal signalFromName(std::string_view name) {
  for (int k = 0; k < static_cast<int>(Signal::kCount); ++k)
    if (name == kSignals[k].name) return static_cast<Signal>(k);
  std::string valid;
  for (const auto& s : kSignals) {
    if (!valid.empty()) valid += ", ";
    valid += s.name;
  }
  throw InputError("unknown inverter signal '" + std::string(name) + "' (valid: " + valid + ")");
}

}  // namespace mg::inv
