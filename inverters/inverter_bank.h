// All inverters of a network as ONE network element. Layout (structure of arrays): every
// per-phase quantity (state, history terms, recorded signals, companion constants) is an array
// over phase lanes, lane 3 k + j for phase j of inverter k, so the per-step filter arithmetic is
// a flat, vectorised loop over lanes; the per-inverter work (reference rotation, dc link, bridge
// logic, the sampled controllers) runs over runs of inverters of the same kind, the kind decided
// once (template instances, no per-phase branch on it). Controller state and coefficients, only
// touched at samples, are kept apart. The loops run in parallel (the solver's Executor,
// StepContext::executor, from kDefaultParallelThreshold inverters on) over static chunks of
// inverters, each writing only its own lanes; what the bank adds to a node of the shared
// right-hand side is the sum of its terms in a fixed order (lane order), taken by the thread that
// holds all the node's inverters (or serially when they straddle two chunks) and added once, so
// results are bit-identical for any thread count (and for any vector width: the lane loops are
// element-wise).
//
// Per phase, the companion models (Dommel, element.h conventions) at the network step dt:
//   bridge leg + L_f, R_lf: branch ground -> filter node f, series emf E (held over the step):
//     trapezoidal  i_f1 = Y (E0 + E1 - u_0 - u_1) + Y (2L/dt - R) i_f0,   Y = 1/(R + 2L/dt)
//     BE (dt/2)    i_f1 = Y (E1 - u_1) + Y (2L/dt) i_f0
//     ideal        i_f1 = (u_d(t1) - u_1) / kIdealSourceR_ohm             (algebraic; in a
//                  damping half step u_d at that half step's end)
//   C_f with damping R_cf, node f -> ground (u_c the capacitor voltage), G = 1/(R_cf + dt/(2C)):
//     trapezoidal  i_c1 = G (u_1 - u_c0 - dt/(2C) i_c0),  u_c1 = u_c0 + dt/(2C) (i_c0 + i_c1)
//     BE (dt/2)    i_c1 = G (u_1 - u_c0),                 u_c1 = u_c0 + dt/(2C) i_c1
//     ideal        no companion (G = 0 in the matrix): C_f charged from u_d through
//                  tau = (kIdealSourceR_ohm + R_cf) C_f, integrated exactly for the sinusoidal
//                  u_d between events (idealCapacitor), i_c1 a known current out of node f.
//                  tau is 33 ns for Table I, far below any dt: through a companion this stiff
//                  mode rings at (1 - dt/2tau)/(1 + dt/2tau), close to -1, after every
//                  discontinuity (a restart, an energisation from zero, a phase jump), hundreds
//                  of amperes in i_f; exactly it decays by exp(-dt/tau) per step. Neglected:
//                  the drop kIdealSourceR_ohm i_o in the voltage that charges C_f (a few
//                  mV; an error w C_f R i_o in i_c, 4e-4 A at 40 A, 1e-5 of i_f).
//   coupling R-L, node f -> bus node (as RlBranch<1>), when present.
// Local elimination (default, setLocalElimination): with a coupling impedance the filter node f
// is not a network node. Its nodal equation, per phase,
//     Y_ff u_f - y_cpl u_bus = I_f,   Y_ff = y_f + G + y_cpl,   I_f = j_f + G q_c - j_cpl
// is solved for u_f inside the bank (parallel over inverters), and the bus sees the Norton
// equivalent: conductance y_cpl (y_f + G) / Y_ff to ground and injection j_cpl + y_cpl I_f / Y_ff;
// after the solve u_f = (I_f + y_cpl u_bus) / Y_ff. The network matrix is then only the buses'
// (a bordered block-diagonal / Schur-complement solve done by hand), and the results equal the
// un-eliminated network's to rounding.
// Step order (network/solver.h): beginStep runs the controllers due at t0 = n dt (every
// t_di / dt steps), sets the bridge emf held over [t0, t0 + dt] and precomputes the trapezoidal
// history terms and their node sums (parallel); stampRhs adds the sums (serial); update reads the
// solution at t1 and advances the branch states and the dc link (parallel).
//
// The bridge emf over a step: switching hysteresis (SMC, SSMC): T v_dc with T decided at the
// last sample; switching PWM (DM, CM, PI): v_dc times the exact average of sign(m - carrier(t))
// over the step (volt-seconds exact, so edges need not fall on the step grid; a step that holds
// an edge has |E| < v_dc); averaged: d v_dc; v_dc is the dc-link voltage at t0.
//
// Fidelity `ideal`: no controller, no current limit, no dc link effect; s, s_err and the margin
// stay 0 (the bridge is not modelled), u_d and e are recorded as for the others.
// Current limiting (CurrentLimitParams.i_peak_A > 0), every step, like a hardware comparator:
// if the filter current predicted at the end of the step, i_f + (E - u_o) dt / L_f, would leave
// [-i_peak, i_peak], the leg is forced to -sign(i_f) (switching) or the emf is clamped so that
// the prediction lands on the limit (averaged). The controller keeps running; it takes over again
// as soon as its own command stays inside the limit. The PI baseline also clamps its current
// reference to i_peak (the textbook limit) with anti-windup.
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <unordered_map>
#include <vector>

#include <Eigen/Core>

#include "core/filters.h"
#include "inverters/current_limit.h"
#include "inverters/dc_link.h"
#include "inverters/inverter.h"
#include "inverters/pi_dq.h"
#include "inverters/precision.h"
#include "inverters/reference.h"
#include "inverters/smc.h"
#include "inverters/ssmc.h"
#include "network/element.h"
#include "network/network.h"

// The bank's step kernels are built twice on x86-64, for SSE2 (every x86-64 CPU) and for AVX2
// (GCC target attribute on the kernel functions only; not FMA): the history and update lane
// loops (4 lanes a vector instead of 2) and the per-inverter bridge and sampled controllers
// (scalar, VEX three-operand code: about a sixth fewer instructions). A bank picks one set when
// it is constructed (a member, tested once per run of inverters, outside the inner loops). The
// lane loops are element-wise, the scalar code is the same operations in the same order, and the
// build has no FMA contraction (-ffp-contract=off), so both give the same bits.
#if defined(__GNUC__) && (defined(__x86_64__) || defined(__i386__))
#define MG_LANE_AVX2 1
#define MG_TARGET_AVX2 __attribute__((target("avx2")))
#else
#define MG_LANE_AVX2 0
#define MG_TARGET_AVX2
#endif

namespace mg::inv {

enum class LaneIsa { kSse2, kAvx2 };
const char* toString(LaneIsa isa);  // "sse2", "avx2"
bool cpuHasAvx2();                  // the running CPU (false off x86)
// MICROGRID_SIMD's value: "sse2", "avx2" or "auto" (or empty: the CPU's best). Anything else, or
// "avx2" on a CPU without it, is an InputError naming the variable.
LaneIsa parseLaneIsa(const std::string& value, bool have_avx2);
// What a new bank uses: MICROGRID_SIMD if set, else AVX2 where the CPU has it; read once per
// process (InputError, every time it is asked, if the variable is bad).
LaneIsa defaultLaneIsa();

class InverterBank : public net::Element {
 public:
  using Vec3 = Eigen::Vector3d;

  // Loops run in parallel (when the solver has more than one thread) from this many inverters
  // on (beginStep; the lighter update from twice as many): a fork-join of the solver's pool
  // costs 0.5-1 us on the 2-vCPU project machine (BM_ForkJoin/2; a bare cache-line ping-pong
  // between its two vCPUs takes 0.5-0.6 us), an inverter's beginStep about 20 ns and its update
  // about 8 ns, so below about a hundred (beginStep) and two hundred (update) inverters one
  // thread is faster. setParallelThreshold changes it (tests force small banks parallel to check
  // bit-identity).
  static constexpr int kDefaultParallelThreshold = 128;
  // Steps between exact evaluations of the reference angle's sin and cos (rotation between).
  static constexpr int kExactAngleEvery = 4096;
  void setParallelThreshold(int min_inverters) { parallel_threshold_ = min_inverters; }
  int parallelThreshold() const { return parallel_threshold_; }
  int updateThreshold() const {
    return parallel_threshold_ > (1 << 29) ? parallel_threshold_ : 2 * parallel_threshold_;
  }
  // Local elimination of the filter nodes of inverters with a coupling impedance (on by
  // default); call before the first add().
  void setLocalElimination(bool on);
  bool localElimination() const { return eliminate_; }

  // `net` must outlive the bank; dt_s must be the network's step. The lane kernels are
  // defaultLaneIsa()'s (InputError if MICROGRID_SIMD is bad).
  InverterBank(net::Network& net, double dt_s, std::string name = "inverters");
  // Forces the lane kernels' instruction set (tests and benches run both); InputError for AVX2
  // on a CPU without it. Results do not depend on it.
  void setLaneIsa(LaneIsa isa);
  LaneIsa laneIsa() const { return isa_; }

  // Validates (every problem, InputError), creates the filter nodes "<name>.f.a" ... when a
  // coupling impedance is given (else the filter node is the bus node) and returns the index.
  // All inverters are added before the bank is handed to the network (Network::add) and before
  // the Solver is built.
  int add(const InverterParams& p);
  int size() const { return static_cast<int>(units_.size()); }
  int index(const std::string& name) const;  // throws InputError if unknown
  const InverterParams& params(int inv) const { return params_[inv]; }
  double dt_s() const { return dt_s_; }

  // Events and outer loops; call between steps (from Network::schedule actions or the sync
  // layer). Changes act from the next sample on; the angle stays continuous across a frequency
  // change at time t_s; a phase change is a jump.
  void setReference(int inv, double v_rms_V, double phase_rad, double f_Hz, double t_s);
  void setMagnitude(int inv, double v_rms_V);
  void setPhase(int inv, double phase_rad);
  void setFrequency(int inv, double f_Hz, double t_s);
  double referenceAngle(int inv, double t_s) const;  // [rad] theta + phase of phase a
  // DC source voltage: a step now, or a ramp from its value at t_start_s to v_dc_end_V over
  // duration_s (a sweep is a sequence of ramps and steps). Ideal link: the dc-link voltage itself;
  // capacitor link: the emf behind r_source_ohm.
  void setDcVoltage(int inv, double v_dc_V);
  void rampDcVoltage(int inv, double v_dc_end_V, double t_start_s, double duration_s);

  // Probes for the recorder and metrics. Pointers stay valid for the life of the bank once all
  // inverters are added. `phase` is 0, 1, 2 for a, b, c (ignored for per-inverter signals).
  const double* signal(int inv, Signal s, int phase = 0) const;
  static const char* signalName(Signal s) { return inv::signalName(s); }
  static const char* signalUnit(Signal s) { return inv::signalUnit(s); }
  // Bridge leg transitions so far (f_sw = transitions / (2 t)).
  std::int64_t transitions(int inv, int phase) const { return transitions_[3 * inv + phase]; }
  // Of those, the transitions the current limiter caused: at a step where it overrode the
  // controller's command, or the step after (its release back to the command). The limiter acts
  // at every network step (current_limit.h, cycle by cycle), so under limiting a leg can switch
  // up to 1 / (2 dt), above the controller's 1 / (2 t_di).
  std::int64_t limiterTransitions(int inv, int phase) const {
    return limiter_transitions_[3 * inv + phase];
  }
  // Steps at which the limiter overrode the command of at least one phase, per inverter.
  std::int64_t limitedSteps(int inv) const { return limited_steps_[inv]; }
  // Samples at which the precision margin was negative, per phase.
  std::int64_t samplesOutsideRegion(int inv, int phase) const {
    return outside_samples_[3 * inv + phase];
  }
  // Controller samples taken so far, per inverter (the margin's samples).
  std::int64_t samplesTaken(int inv) const { return samples_taken_[inv]; }
  // Bytes per inverter held by the bank. Hot: the lane arrays (state, history terms, recorded
  // signals and companion constants of the three phases) and the per-inverter step state, all
  // touched every step. All: plus the transition and precision counters, the unit's constants
  // and the controllers' state (touched at samples) and the full parameters (kept for queries).
  static std::size_t hotBytesPerInverter();
  static std::size_t bytesPerInverter();
  double predictedMinVdc(int inv) const { return inv::predictedMinVdc(params_[inv]); }
  // The filter nodes in the network; kGround when the node is eliminated (read u_o with
  // signal(inv, Signal::kUo) instead).
  const net::Nodes3& filterNodes(int inv) const { return units_[inv].node_f; }
  const net::Nodes3& busNodes(int inv) const { return units_[inv].node_bus; }

  // Steady-state initialisation (sync/load_flow.h), apart from any save/restore: inverter `inv`
  // as if it had run at s.omega_rad_s with the rms phasors u_o (its filter node), i_o (out of it)
  // and u_bus (network/phasor.h) up to s.t0_s: i_c, u_c from C_f (+ R_cf), i_f = i_o + i_c, the
  // bridge emf E = u_o + (R_lf + j X_f) i_f (for the record), the coupling current, i_o at the
  // previous sample (for di_o/dt), the sliding controllers inside their band (s = 0, band-pass
  // at rest, hysteresis memory +1), the PI integrators holding the steady-state references, the
  // dc link at its steady voltage and the instantaneous powers. The reference is set apart
  // (setReference, or the outer loop's setSteadyState).
  void setSteadyState(int inv, const std::array<net::Complex, 3>& u_o,
                      const std::array<net::Complex, 3>& i_o,
                      const std::array<net::Complex, 3>& u_bus, const net::PhasorSolution& s);
  // The element's whole-network form stays visible (not hidden by the per-unit one).
  using net::Element::setSteadyState;
  // net::Element
  void stampMatrix(net::MatrixStamper& g) const override;
  void beginStep(const net::StepContext& step, const double* v) override;
  bool chunkedBeginStep() const override { return size() >= parallel_threshold_; }
  void prepareBeginStepChunks(const net::StepContext& next, int chunks) override;
  void beginStepChunk(const net::StepContext& next, const double* v, int chunk,
                      int chunks) override;
  void stampRhs(const net::StepContext& step, double* rhs) override;
  void update(const net::StepContext& step, const double* v) override;
  bool chunkedUpdate() const override { return true; }
  bool parallelUpdate() const override { return size() >= updateThreshold(); }
  // An inverter's update and beginStep per step [ns] (switching SSMC: about 24 of the 37 us of
  // a BM_SwitchingRun/n:1000/threads:1 step; BENCHMARKS.md, sixth round).
  static constexpr double kInverterWorkNs = 24.0;
  double updateWork() const override { return kInverterWorkNs * size(); }
  void setLeadChunkWork(double ns) override;
  // The first inverter of chunk c of `chunks` (c = chunks: size()) when chunk 0 carries
  // `lighter` inverters' worth of other work: of the total n + lighter, each chunk an equal
  // share, chunk 0's less `lighter`. lighter = 0: forChunks' partition, equal chunks.
  // chunkBegin(c, chunks): the fused phase's partition where its beginStep is chunked
  // (beginStepChunk, chunkWriting, and updateChunk after prepareBeginStepChunks; where it is not,
  // equal chunks), chunk 0 lighter by leadChunkLighter() =
  // setLeadChunkWork's ns / kInverterWorkNs, rounded. An update after beginStep() (the unfused
  // step, no serial work beside it) takes equal chunks, as beginStep did.
  int chunkBegin(int c, int chunks, std::int64_t lighter) const {
    const std::int64_t n = size();
    if (c <= 0) return 0;
    if (c >= chunks) return static_cast<int>(n);
    return static_cast<int>(std::clamp<std::int64_t>(c * (n + lighter) / chunks - lighter, 0, n));
  }
  int chunkBegin(int c, int chunks) const { return chunkBegin(c, chunks, lead_lighter_); }
  int leadChunkLighter() const { return lead_lighter_; }
  void updateChunk(const net::StepContext& step, const double* v, int chunk, int chunks) override;
  int chunkWriting(const double* p, int chunks) const override;
  double storedEnergy() const override;
  // The lanes' state (kLiF .. kLpf1), each inverter's step and controller state, the counters.
  void saveState(StateWriter& w) const override;
  void restoreState(StateReader& r) override;

 private:
  // The fused small-network step (small_network.h) reads and writes the lanes and runs the
  // bank's per-inverter functions directly.
  friend class SmallNetworkStep;

  // Constants of one inverter used while stepping, computed at add() (the full parameters are
  // kept apart, in params_). The filter companion constants are held per phase lane as well
  // (lane arrays below), where the per-step loops read them.
  struct Unit {
    Fidelity fidelity = Fidelity::kSwitching;
    ControllerKind controller = ControllerKind::kSsmc;
    int delay_samples = 0;
    double f_carrier_Hz = 0, dead_time_s = 0, v_nominal_V = 0;
    double t_control_s = 0;  // controller period: t_di, or 1/(2 f_carrier) for regular-sampled
                             // PWM at switching fidelity
    net::Nodes3 node_f{}, node_bus{};
    bool has_coupling = false, coupling_algebraic = true, ideal = false, pwm = false;
    bool eliminated = false;                   // filter node solved locally (coupling present)
    double y_f = 0, k_f_trap = 0, k_f_be = 0;  // bridge branch companion
    double g_c = 0, a_c = 0;                   // C_f (+ R_cf) companion, a_c = dt/(2 C_f)
    double y_cpl = 0, k_cpl_trap = 0, k_cpl_be = 0;
    double inv_y_ff = 0, y_eq = 0, c_in = 0;  // 1/Y_ff, Norton conductance, y_cpl / Y_ff
    // ideal: C_f charged through kIdealSourceR_ohm + R_cf, tau = (R + R_cf) C_f, and its decay
    // over a step and over a damping half step
    double c_f = 0, tau_c = 0, decay_c = 0, decay_c_half = 0;
    DcLinkCoeffs dc;
    SmcCoeffs smc;
    SsmcCoeffs ssmc;
    PiDqCoeffs pi;
    PrecisionCoeffs precision;
  };

  // Per-inverter state read or written every step.
  struct Hot {
    // per-step constants, kept with the state they drive
    bool dc_capacitor = false, regular_sampled = false;
    int steps_per_sample = 1;        // t_di / dt
    int steps_per_half_carrier = 1;  // 1 / (2 f_carrier dt), regular-sampled PWM
    int dead_steps = 0;
    CurrentLimitCoeffs limit;
    // steps to the next sample and to the next carrier extremum (counted down, 0: now)
    int to_sample = 0, to_latch = 0;
    int steps_since_exact = 0;
    bool ref_changed = true;  // a setter ran: take sin, cos afresh
    bool vdc_ramp = false;    // a dc ramp is programmed (else the source is vdc_src_to)
    // (ref_sn, ref_cs) = sin, cos of the reference angle at the end of the current step,
    // advanced by the rotation (rot_c, rot_s) = cos, sin(w dt) between samples
    double ref_sn = 0, ref_cs = 1, rot_c = 1, rot_s = 0;
    double amplitude_V = 0;  // the reference's, mirrored from ref for the per-step rotation
    DcLinkState dc{};
    double p = 0, q = 0;
    double vdc_src_from = 0, vdc_src_to = 0, vdc_ramp_t0 = 0, vdc_ramp_len = 0;
  };
  // The reference's rotation over one step ((sin, cos) from t0 to t1 = t0 + dt) and u_d at t1
  // into ud_end[3k .. 3k + 2]: the one place of these equations (the bank's bridge and the fused
  // small-network step, inverters/small_network.cpp).
  [[gnu::always_inline]] static inline void rotateReference(Hot& h, double* ud_end, int k) {
    constexpr double kHalfSqrt3 = 0.8660254037844386;
    const double sn = h.ref_sn * h.rot_c + h.ref_cs * h.rot_s;
    const double cs = h.ref_cs * h.rot_c - h.ref_sn * h.rot_s;
    h.ref_sn = sn;
    h.ref_cs = cs;
    const double a = h.amplitude_V;
    ud_end[3 * k] = a * sn;
    ud_end[3 * k + 1] = a * (-0.5 * sn - kHalfSqrt3 * cs);
    ud_end[3 * k + 2] = a * (-0.5 * sn + kHalfSqrt3 * cs);
  }

  // Per-inverter controller state, touched at samples only.
  struct Cold {
    std::array<SmcState, 3> smc{};
    std::array<SsmcState, 3> ssmc{};
    PiDqState pi{};
    std::array<PrecisionState, 3> precision{};
    Vec3 io_prev = Vec3::Zero();  // [A] i_o at the previous sample, for di_o/dt
    bool have_prev_sample = false;
    Vec3 command_delayed = Vec3::Zero();
    Eigen::Array3i dead_left = Eigen::Array3i::Zero();  // steps of blanking left
    Vec3 dead_from = Vec3::Zero();                      // command before the blanking
    ReferenceState ref{};
  };

  // Structure of arrays over phase lanes, lane 3 k + j for phase j of inverter k: the per-step
  // filter arithmetic runs as flat (vectorised) loops over lanes.
  enum LaneVar {
    // state at the last solution
    kLiF,
    kLuO,
    kLiC,
    kLuC,
    kLiCpl,
    kLuBus,
    kLiO,
    // bridge over the current step, controller command, sign of the applied bridge
    kLemf,
    kLbridge,
    kLcommand,
    kLlastSign,
    // history terms of the current interval; I_f and what the bank scatters into the rhs
    kLjF,
    kLqC,
    kLjCpl,
    kLiNode,
    kLjInject,
    // u_d at the end of the current step (the recorded u_d); recorded e, s, s_err, margin
    kLudEnd,
    // ideal only: C_f's current and voltage at the end of the interval (exact, idealCapacitor)
    kLicEnd,
    kLucEnd,
    kLe,
    kLs,
    kLserr,
    kLmargin,
    // dc-side products b i_f at the start and end of the step (summed per inverter)
    kLpf0,
    kLpf1,
    // companion constants
    kCyF,
    kCkFtrap,
    kCkFbe,
    kCgC,
    kCaC,
    kCyCpl,
    kCkCplTrap,
    kCkCplBe,
    kCinvYff,
    kCcIn,
    kLaneVarCount
  };
  double* lane(LaneVar v) { return lanes_.data() + static_cast<std::size_t>(v) * lane_stride_; }
  const double* lane(LaneVar v) const {
    return lanes_.data() + static_cast<std::size_t>(v) * lane_stride_;
  }

  enum class BridgeMode { kPwm, kHysteresis, kAveraged, kIdeal };
  // Inverters of the same kind (bridge, history and update arithmetic), contiguous in index.
  struct Run {
    int begin = 0, end = 0;  // inverters
    BridgeMode bridge = BridgeMode::kHysteresis;
    bool dyn_cpl = false, eliminated = false, has_coupling = false;
  };

  // The chunks forChunks makes.
  int chunksFor(const net::StepContext& step, int min_inverters) const {
    return size() >= min_inverters && step.executor && step.executor->threads() > 1
               ? step.executor->threads()
               : 1;
  }
  // Runs f(begin, end) over inverter ranges: split in static chunks over the solver's threads
  // from min_inverters on (Executor::parallelFor: chunk c = [n c / T, n (c + 1) / T), equal:
  // beginStep outside a fused phase has no serial work beside it; BM_Switching/n:1000/threads:2
  // was 4 % slower with chunk 0 lighter there), else once over all.
  void beginRange(int begin, int end, double t0, double t1);
  template <class F>
  void forChunks(const net::StepContext& step, int min_inverters, F&& f) {
    const int count = size();
    if (chunksFor(step, min_inverters) > 1) {
      step.executor->parallelFor(count, [&](int b, int e) { f(b, e); });
    } else if (count > 0) {
      f(0, count);
    }
  }

  // Lane loops shorter than this run plain (a vector loop's set-up costs more than it saves).
  static constexpr int kSimdMinLanes = 24;
  template <bool kTrap, bool kIdeal, bool kDynCpl, bool kElim>
  static void historyLane(double* const* lanes, int i);
  template <bool kTrap, bool kIdeal, bool kElim, bool kCpl>
  static void updateLane(double* const* lanes, const int* node_bus, const int* node_f, int i,
                         const double* v);
  template <BridgeMode kMode>
  void beginRun(int b, int e, double t0, double t1);
  template <BridgeMode kMode>
  MG_TARGET_AVX2 void beginRunAvx2(int b, int e, double t0, double t1);
  template <BridgeMode kMode, bool kAvx2>
  void beginRunBody(int b, int e, double t0, double t1);
  // The vectorised lane loops, inlined into the kernels (SSE2) and into their AVX2 siblings.
  template <bool kTrap, bool kIdeal, bool kDynCpl, bool kElim>
  static void historyLoop(double* const* lanes, int lane_begin, int lane_end);
  template <bool kTrap, bool kIdeal, bool kDynCpl, bool kElim>
  MG_TARGET_AVX2 static void historyLoopAvx2(double* const* lanes, int lane_begin, int lane_end);
  template <bool kTrap, bool kIdeal, bool kElim, bool kCpl>
  static void updateLoop(double* const* lanes, const int* node_bus, const int* node_f,
                         int lane_begin, int lane_end, const double* v);
  template <bool kTrap, bool kIdeal, bool kElim, bool kCpl>
  MG_TARGET_AVX2 static void updateLoopAvx2(double* const* lanes, const int* node_bus,
                                            const int* node_f, int lane_begin, int lane_end,
                                            const double* v);
  template <bool kTrap, bool kIdeal, bool kDynCpl, bool kElim>
  void historyKernel(int lane_begin, int lane_end);
  template <bool kTrap>
  void historyRun(const Run& r, int b, int e);
  template <bool kTrap>
  void historyLanes(int begin, int end);  // inverters [begin, end)
  template <bool kTrap, bool kIdeal, bool kElim, bool kCpl>
  void updateKernel(int lane_begin, int lane_end, const double* v);
  template <bool kTrap>
  void updateRuns(int begin, int end, const double* v, const net::StepContext& step);
  void updateInverters(int b, int e, const net::StepContext& step);
  void idealCapacitor(int k, double sn0, double cs0, double sn1, double cs1, double decay);
  void idealHalfStep(int b, int e, const net::StepContext& step);
  template <ControllerKind kC, bool kSwitching>
  void controlKernel(int k, const ReferenceSample& r, const Vec3& di_o, double v_dc, Vec3& cmd);
  double dcSourceAt(const Hot& h, double t_s) const;
  template <class F>
  static void hotFields(Hot& h, const F& f);
  void sampleAndControl(int k, double t_s);
  MG_TARGET_AVX2 void sampleAndControlAvx2(int k, double t_s);
  void sampleAndControlBody(int k, double t_s);
  Vec3 laneVec(LaneVar v, int k) const {
    const double* p = lane(v) + 3 * k;
    return Vec3(p[0], p[1], p[2]);
  }
  // Lays out the lane storage and the runs for the inverters added so far (keeping the lanes'
  // content); called before the first step and by signal(), again only after a later add().
  void ensureLanes() const {
    if (lane_inverters_ != size() || lanes_.empty()) layOutLanes();
  }
  void layOutLanes() const;
  // The rhs by node (stampRhs): the chunk that computed a node's history terms sums them.
  void layOutRhs() const;
  void assignRhsOwners(int chunks, std::int64_t lighter);
  double rhsSum(int node_slot) const;
  void sumRhs(int b, int e);

  net::Network& net_;
  double dt_s_;
  int parallel_threshold_ = kDefaultParallelThreshold;
  int lead_lighter_ = 0;  // setLeadChunkWork's share taken from chunk 0 [inverters]
  // updateChunk's partition: that of the last beginStep (0 after beginStep, lead_lighter_ after
  // prepareBeginStepChunks), so that each thread updates the inverters whose lanes its beginStep
  // wrote (a partition that moved them cost BM_Switching/n:1000/threads:2 its second thread).
  int update_lighter_ = 0;
  LaneIsa isa_ = LaneIsa::kSse2;
  bool eliminate_ = true;
  mutable bool built_ = false;  // the matrix has been stamped: no more inverters
  std::vector<InverterParams> params_;
  std::vector<Unit> units_;
  std::vector<Hot> hot_;
  std::vector<Cold> cold_;
  // Lane storage: kLaneVarCount arrays of lane_stride_ doubles (3 per inverter, rounded up to a
  // cache line), laid out by ensureLanes(), so pointers into it are valid once every inverter
  // is added.
  mutable std::vector<double> lanes_;
  mutable std::size_t lane_stride_ = 0;
  mutable std::array<double*, kLaneVarCount> lp_{};       // start of each lane array
  mutable int lane_inverters_ = 0;                        // inverters the lanes hold
  mutable std::vector<int> node_bus_lane_, node_f_lane_;  // network nodes per lane
  // Rhs terms by node: rhs_node_[i] the network node, its terms rhs_term_[rhs_begin_[i] ..
  // rhs_begin_[i + 1]) (offsets into lanes_), its first and last inverter; rhs_order_ the slots
  // by last inverter (rhs_by_last_[k] .. rhs_by_last_[k + 1] for inverter k); rhs_owner_ the
  // chunk of rhs_chunks_ (the partition chunkBegin(.., rhs_lighter_)) that sums the node, -1 if
  // it straddles two; rhs_sum_ the sums.
  mutable std::vector<int> rhs_node_, rhs_begin_, rhs_first_inv_, rhs_last_inv_;
  mutable std::vector<std::size_t> rhs_term_;
  mutable std::vector<int> rhs_order_, rhs_by_last_, rhs_owner_;
  mutable std::vector<double> rhs_sum_;
  mutable int rhs_chunks_ = 1;
  mutable std::int64_t rhs_lighter_ = 0;
  std::vector<std::int64_t> transitions_, outside_samples_, limiter_transitions_;  // per lane
  // Per lane: 1 when the limiter overrode at the last step (int, not a char type, so that its
  // stores do not alias everything the step loop reads).
  std::vector<std::int32_t> limited_prev_;
  std::vector<std::int64_t> limited_steps_, samples_taken_;  // per inverter
  mutable std::vector<Run> runs_;
  std::unordered_map<std::string, int> index_;
};

}  // namespace mg::inv
