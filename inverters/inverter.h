// Three-phase grid-forming inverter: parameters, validation and the recorded signals.
//
// Per phase k (a, b, c), four-wire: the two-level leg is referred to the dc mid-point, which is
// tied to the filter star point and to ground, so the three phases are independent:
//     L_f di_f/dt = E - R_lf i_f - u_o        E = T v_dc, T in {-1, +1}   (switching)
//                                             E = d v_dc, d in [-1, 1]    (averaged)
//     C_f du_c/dt = i_c,  u_o = u_c + R_cf i_c   (C_f with its optional damping resistor)
//     i_o = i_f - i_c                         (current into the grid side)
//     u_o - u_bus = R_cpl i_o + L_cpl di_o/dt (optional coupling impedance; 0, 0: u_o is the bus)
// Fidelity `ideal` replaces the leg and L_f by the reference u_d behind kIdealSourceR_ohm: the
// perfect inner loop (u_o = u_d up to the drop across that resistance).
// The defaults are the paper's Table I (seed/000_1e127f4278df235a.txt): 50 Hz, 110 V rms per
// phase, C_f 330 uF, L_f 0.3 mH, v_dc 290 V, lambda 4480 1/s, h 20000 V/s, w0 314.16 rad/s,
// zeta 2, t_di 10 us. Loads in this layer are three-phase totals unless a name says otherwise.
//
// Field names are stable: the case schema (cases/) maps onto them one to one.
#pragma once

#include <string>
#include <string_view>

#include "core/error.h"

namespace mg::inv {

// Resistance behind which an `ideal` inverter imposes its reference [ohm].
inline constexpr double kIdealSourceR_ohm = 1e-4;

enum class Fidelity {
  kSwitching,  // T in {-1, +1} decided every t_di
  kAveraged,   // d v_dc, d = clip(u_control / v_dc, -1, 1): the controller's continuous output
  kIdeal,      // terminal voltage = reference
};

enum class ControllerKind {
  kSmc,   // conventional sliding mode, hysteresis on s (smc.h)
  kSsmc,  // symmetric sliding mode: s + band-pass of sat(s) (ssmc.h)
  kDm,    // direct modulation, m = u_d / v_dc_nominal, sine-PWM (modulation.h)
  kCm,    // compensated modulation, m = u_d / v_dc_measured, sine-PWM (modulation.h)
  kPi,    // cascaded dq PI voltage and current loops with feed-forward, sine-PWM (pi_dq.h)
};

enum class DcLinkKind {
  kIdeal,      // programmable source: steps, ramps, sweeps (setDcVoltage / rampDcVoltage)
  kCapacitor,  // C_dc fed from the programmable source through r_source_ohm, carrying the
               // bridge current sum_k E_k i_f,k / v_dc
};

struct FilterParams {
  double l_f_H = 0.3e-3;        // [H] filter inductance per phase, > 0
  double r_lf_ohm = 0.0;        // [ohm] inductor ESR, >= 0
  double c_f_F = 330e-6;        // [F] filter capacitance per phase (to the star point), > 0
  double r_cf_ohm = 0.0;        // [ohm] damping resistor in series with C_f, >= 0
  double r_coupling_ohm = 0.0;  // [ohm] coupling resistance filter node -> bus, >= 0
  double l_coupling_H = 0.0;    // [H] coupling inductance filter node -> bus, >= 0
                                // (both 0: the filter node is the bus node)
};

struct SmcParams {
  double lambda_per_s = 4480.0;  // [1/s] sliding surface s = edot + lambda e, > 0
  double h_V_per_s = 20000.0;    // [V/s] hysteresis half band on s, > 0
  // [1/s] averaged fidelity only: the equivalent control drives s to 0 as ds/dt = -k s;
  // stable for k t_di below about 1 (validated: k t_di <= 1).
  double k_eq_per_s = 20000.0;
};

struct SsmcParams {
  double w0_rad_per_s = 314.16;  // [rad/s] band-pass centre (2 pi f_n), > 0, below pi / t_di
  double zeta = 2.0;             // [-] band-pass damping, > 0
  double sat_limit_h = 5.0;      // [h] sat() clips s to +/- sat_limit_h * h before the band-pass
};

struct PwmParams {
  double f_carrier_Hz = 25000.0;  // [Hz] triangular carrier in [-1, 1]; one leg transition pair
                                  // per carrier period (bipolar two-level leg). Default: close to
                                  // the SMC's own switching rate (lambda = f_sw / 5: 22.4 kHz)
  // true: the PWM controllers sample and update the modulating signal at the carrier peaks and
  // valleys only (asymmetric regular sampling, the textbook DSP arrangement: the sampled current
  // is the ripple-free average; 1/(2 f_carrier) must be a whole multiple of t_di);
  // false: they sample and update every t_di (natural sampling at the decision grid), so the
  // PI loops also see the PWM current ripple (with L_f = 0.3 mH, +/- 13 A at 25 kHz).
  bool regular_sampled = true;
};

// Cascaded dq PI (per inverter, synchronous frame of the reference angle). Outer loop: voltage
// error -> filter-current reference; inner loop: current error -> bridge voltage reference.
// Defaults: current loop crossover 2 kHz (kp_i = w_ci L_f), PI zero a decade below; voltage loop
// crossover 400 Hz (kp_v = w_cv C_f), PI zero a decade below (see pi_dq.h for the design).
struct PiLoopParams {
  double kp_v_A_per_V = 0.8294;   // [A/V] voltage loop proportional gain
  double ki_v_A_per_Vs = 208.4;   // [A/(V s)] voltage loop integral gain
  double kp_i_V_per_A = 3.770;    // [V/A] current loop proportional gain
  double ki_i_V_per_As = 4737.0;  // [V/(A s)] current loop integral gain
  bool feed_forward = true;       // i_o into the current reference, u_o into the bridge voltage
  // [-] F: the gain of the i_o feed-forward into the current reference, in [0, 1] (the PI-
  // controlled microgrid benchmarks, Pogaku et al. 2007 and after, use F = 0.75); ignored
  // without feed_forward. 1: the full feed-forward (the behaviour before the gain existed).
  double feed_forward_gain = 1.0;
  bool decoupling = true;  // cross-coupling terms w C_f u_o and w L_f i_f
};

struct CurrentLimitParams {
  double i_peak_A = 0.0;  // [A] peak filter current allowed per phase; 0: no limiting
};

// Precision region (paper eq. VGCR_final), in volts after multiplying by L_f C_f:
//   margin = v_dc - |L_f C_f u_d'' + u_o + L_f di_o/dt| - L_f C_f (F + 2 eta)
//            - 2 lambda L_f C_f (|s(t0)| - eta (t - t0))+
// Defaults give (F + 2 eta) L_f C_f = 20 sqrt(2) V for Table I (F = 0).
struct PrecisionParams {
  double f_model_V_per_s2 = 0.0;   // [V/s^2] F, bound on the model error, >= 0
  double eta_V_per_s2 = 1.4285e8;  // [V/s^2] eta, the reaching speed asked for, > 0
};

struct DcLinkParams {
  DcLinkKind kind = DcLinkKind::kIdeal;
  double v_dc_V = 290.0;       // [V] source voltage at t = 0 (ideal: the dc-link voltage), > 0
  double v_nominal_V = 290.0;  // [V] nominal dc-link voltage (DM divides by it), > 0
  double c_dc_F = 2e-3;        // [F] dc capacitor (kCapacitor), > 0
  double r_source_ohm = 0.1;   // [ohm] source internal resistance (kCapacitor), > 0
  double p_max_W = 0.0;        // [W] source power limit, |p| <= p_max (kCapacitor); 0: none
};

struct ReferenceParams {
  double v_rms_V = 110.0;  // [V] phase rms of the voltage reference, >= 0
  double f_Hz = 50.0;      // [Hz] > 0
  double phase_rad = 0.0;  // [rad] phase of phase a at t = 0: u_d,a = sqrt2 V sin(theta + phi)
};

struct SamplingParams {
  double t_di_s = 10e-6;     // [s] decision (sampling) interval, a whole multiple of dt
  int delay_samples = 0;     // [-] 0 or 1: computation delay between sampling and acting
  double dead_time_s = 0.0;  // [s] blanking after each commanded leg transition, a whole
                             // multiple of dt, < t_di (switching fidelity only)
};

// Nominal operating point, used for predictedMinVdc only.
struct RatingParams {
  double p_W = 4800.0;    // [W] three-phase active power (Table I: 1600 W per phase)
  double q_var = 2400.0;  // [var] three-phase reactive power (Table I: 800 var per phase)
};

struct InverterParams {
  std::string name = "inv1";  // unique; prefixes signal names ("inv1_uo_a_V")
  std::string bus = "bus1";   // network bus the inverter connects to
  Fidelity fidelity = Fidelity::kSwitching;
  ControllerKind controller = ControllerKind::kSsmc;
  FilterParams filter;
  SmcParams smc;    // SMC and SSMC
  SsmcParams ssmc;  // SSMC only
  PwmParams pwm;    // DM, CM, PI
  PiLoopParams pi;  // PI only
  CurrentLimitParams current_limit;
  PrecisionParams precision;
  DcLinkParams dc;
  ReferenceParams reference;
  SamplingParams sampling;
  RatingParams rating;
};

// The companions of an inverter's filter branches at the network step dt (trapezoidal, as the
// network's, network/element.h): the bridge branch R_lf + L_f (kIdealSourceR_ohm for `ideal`,
// no history), C_f with R_cf (a_c = dt / (2 C_f)), and the coupling R_cpl + L_cpl (0 without
// one). InverterBank stamps them; validate bounds their impedances.
struct FilterCompanion {
  double y_f = 0.0, k_f_trap = 0.0, k_f_be = 0.0;  // 1 / (R_lf + 2 L_f/dt), ...
  double a_c = 0.0, g_c = 0.0;                     // dt / (2 C_f), 1 / (R_cf + a_c)
  double y_cpl = 0.0, k_cpl_trap = 0.0, k_cpl_be = 0.0;
};
bool hasCoupling(const FilterParams& f);  // r_coupling_ohm > 0 or l_coupling_H > 0
FilterCompanion filterCompanion(const FilterParams& f, bool ideal, double dt_s);

// Validation: each adds every problem found to `problems`, each message naming the inverter and
// the field, e.g. "inverter 'inv1': filter.l_f_H = -1 is invalid: must be > 0".
void validate(const FilterParams& p, std::string_view inverter, ProblemList& problems);
void validate(const SmcParams& p, std::string_view inverter, ProblemList& problems);
void validate(const SsmcParams& p, std::string_view inverter, ProblemList& problems);
void validate(const PwmParams& p, std::string_view inverter, ProblemList& problems);
void validate(const PiLoopParams& p, std::string_view inverter, ProblemList& problems);
void validate(const CurrentLimitParams& p, std::string_view inverter, ProblemList& problems);
void validate(const PrecisionParams& p, std::string_view inverter, ProblemList& problems);
void validate(const DcLinkParams& p, std::string_view inverter, ProblemList& problems);
void validate(const ReferenceParams& p, std::string_view inverter, ProblemList& problems);
void validate(const SamplingParams& p, std::string_view inverter, ProblemList& problems);
void validate(const RatingParams& p, std::string_view inverter, ProblemList& problems);
// All of the above plus the checks that involve several structs and the network step dt_s
// (t_di a multiple of dt, SSMC w0 below Nyquist at t_di, k_eq t_di <= 1, carrier vs t_di, the
// filter's companion impedances at least net::kMinImpedanceOhmPerVolt per volt of the largest
// voltage the inverter makes, ...).
void validate(const InverterParams& p, double dt_s, ProblemList& problems);

const char* toString(Fidelity f);        // "switching", "averaged", "ideal"
const char* toString(ControllerKind c);  // "smc", "ssmc", "dm", "cm", "pi"
const char* toString(DcLinkKind k);      // "ideal", "capacitor"

// Minimum dc-link voltage [V] for the precision region at the nominal operating point
// (reference magnitude and frequency, rated load p_W + j q_var, u_o = u_d, steady state so the
// transient term is 0): max over a cycle of |u_o + L_f di_o/dt + L_f C_f u_d''| + L_f C_f (F + 2
// eta).
double predictedMinVdc(const InverterParams& p);

// Recorded signals. Per phase unless perPhase() is false (then `phase` is ignored).
// Continuous ones are the plant at the step ends; sampled ones are held between samples.
enum class Signal {
  kUo,      // [V] filter-node (terminal) voltage u_o, continuous
  kUd,      // [V] voltage reference u_d, continuous
  kE,       // [V] tracking error u_o - u_d, continuous (what a scope shows, ripple included)
  kIf,      // [A] filter (inductor) current i_f, continuous
  kIo,      // [A] output current i_o = i_f - i_c, continuous
  kS,       // [V/s] sliding variable s (SSMC: including s_err), at the last sample
  kSerr,    // [V/s] SSMC compensation s_err = H(sat(s_prev)), at the last sample
  kBridge,  // [-] applied bridge state E / v_dc: T in {-1, +1}, d in [-1, 1] (PWM: the
            //     step average of the carrier comparison), continuous
  kEmf,     // [V] applied bridge emf E, continuous
  kMargin,  // [V] precision-region margin (>= 0: inside), at the last sample
  kVdc,     // [V] dc-link voltage (per inverter)
  kIdc,     // [A] dc-side bridge current sum_k E_k i_f,k / v_dc (per inverter)
  kP,       // [W] instantaneous three-phase power sum_k u_o,k i_o,k (per inverter)
  kQ,  // [var] instantaneous reactive power (u_bc i_a + u_ca i_b + u_ab i_c)/sqrt3 (per inverter)
  kCount
};

const char* signalName(Signal s);  // "uo", "ud", "e", "if", "io", "s", "serr", "bridge", "emf",
                                   // "margin", "vdc", "idc", "p", "q"
const char* signalUnit(Signal s);  // "V", "V", "V", "A", "A", "V_per_s", "V_per_s", "pu", "V",
                                   // "V", "V", "A", "W", "var"
bool perPhase(Signal s);
// Column name for the recorder: "<inverter>_<signal>_<phase>_<unit>" ("inv1_uo_a_V") or
// "<inverter>_<signal>_<unit>" ("inv1_vdc_V") for per-inverter signals.
std::string signalColumn(std::string_view inverter, Signal s, int phase);
// Signal from its name ("uo"); throws InputError listing the valid names.
Signal signalFromName(std::string_view name);

}  // namespace mg::inv
