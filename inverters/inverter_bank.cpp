#include "inverters/inverter_bank.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <functional>
#include <numbers>

#include "inverters/current_limit.h"
#include "inverters/dc_link.h"
#include "inverters/modulation.h"
#include "inverters/pwm.h"
#include "inverters/small_network.h"
#include "network/companion.h"

namespace mg::inv {
namespace {

constexpr double kInvSqrt3 = 0.5773502691896258;

double sign(double x) { return x > 0.0 ? 1.0 : (x < 0.0 ? -1.0 : 0.0); }

bool isSliding(ControllerKind c) { return c == ControllerKind::kSmc || c == ControllerKind::kSsmc; }

}  // namespace

const char* toString(LaneIsa isa) { return isa == LaneIsa::kAvx2 ? "avx2" : "sse2"; }

bool cpuHasAvx2() {
#if MG_LANE_AVX2
  return __builtin_cpu_supports("avx2");
#else
  return false;
#endif
}

LaneIsa parseLaneIsa(const std::string& value, bool have_avx2) {
  if (value.empty() || value == "auto") return have_avx2 ? LaneIsa::kAvx2 : LaneIsa::kSse2;
  if (value == "sse2") return LaneIsa::kSse2;
  if (value == "avx2") {
    if (!have_avx2)
      throw InputError("MICROGRID_SIMD=avx2: this CPU has no AVX2 (use sse2 or auto)");
    return LaneIsa::kAvx2;
  }
  throw InputError("MICROGRID_SIMD='" + value + "': expected sse2, avx2 or auto");
}

LaneIsa defaultLaneIsa() {
  static const LaneIsa isa = [] {
    const char* env = std::getenv("MICROGRID_SIMD");
    return parseLaneIsa(env ? env : "", cpuHasAvx2());
  }();
  return isa;
}

InverterBank::InverterBank(net::Network& net, double dt_s, std::string name)
    : net::Element(std::move(name)), net_(net), dt_s_(dt_s), isa_(defaultLaneIsa()) {
  MG_ASSERT(dt_s > 0.0);
  net.offerFusedStep(&makeSmallNetworkStep);  // small_network.h
}

void InverterBank::setLaneIsa(LaneIsa isa) {
  if (isa == LaneIsa::kAvx2 && !cpuHasAvx2())
    throw InputError("inverter bank '" + name() +
                     "': AVX2 lane kernels asked for on a CPU "
                     "without AVX2");
  isa_ = isa;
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
  u.delay_samples = p.sampling.delay_samples;
  u.f_carrier_Hz = p.pwm.f_carrier_Hz;
  u.dead_time_s = p.sampling.dead_time_s;
  u.pwm = !isSliding(p.controller);
  // Regular-sampled PWM controllers sample and update at the carrier peaks and valleys only
  // (the textbook DSP arrangement: the sampled current is then the ripple-free average), at
  // switching fidelity: there is no carrier at averaged fidelity, whose controllers run every
  // t_di (beginRun), so their discrete gains (ki Ts) are computed from t_di.
  u.t_control_s = u.pwm && p.pwm.regular_sampled && p.fidelity == Fidelity::kSwitching
                      ? std::max(p.sampling.t_di_s, 0.5 / p.pwm.f_carrier_Hz)
                      : p.sampling.t_di_s;
  u.v_nominal_V = p.dc.v_nominal_V;
  u.node_bus = net_.bus(p.bus).nodes;
  const FilterParams& f = p.filter;
  u.has_coupling = hasCoupling(f);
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
  const FilterCompanion fc = filterCompanion(f, u.ideal, dt);
  u.y_f = fc.y_f;
  u.k_f_trap = fc.k_f_trap;
  u.k_f_be = fc.k_f_be;
  u.a_c = fc.a_c;
  u.g_c = u.ideal ? 0.0 : fc.g_c;
  if (u.has_coupling) {
    u.coupling_algebraic = f.l_coupling_H == 0.0;
    u.y_cpl = fc.y_cpl;
    u.k_cpl_trap = fc.k_cpl_trap;
    u.k_cpl_be = fc.k_cpl_be;
    const double y_shunt = u.y_f + u.g_c;
    u.inv_y_ff = 1.0 / (y_shunt + u.y_cpl);
    u.y_eq = u.y_cpl * y_shunt * u.inv_y_ff;
    u.c_in = u.y_cpl * u.inv_y_ff;
  }
  if (u.ideal) {  // C_f integrated exactly (idealCapacitor), not through a companion
    u.c_f = f.c_f_F;
    u.tau_c = (kIdealSourceR_ohm + f.r_cf_ohm) * f.c_f_F;
    u.decay_c = std::exp(-dt / u.tau_c);
    u.decay_c_half = std::exp(-0.5 * dt / u.tau_c);
  }
  u.smc = makeSmcCoeffs(p.smc, f);
  if (p.controller == ControllerKind::kSsmc)
    u.ssmc = makeSsmcCoeffs(p.smc, p.ssmc, f, p.sampling.t_di_s);
  u.pi = makePiDqCoeffs(p.pi, f, p.current_limit, p.dc.v_nominal_V, u.t_control_s);
  u.precision =
      makePrecisionCoeffs(p.precision, p.smc, f, u.t_control_s, p.sampling.delay_samples, !u.pwm);
  u.dc = DcLinkCoeffs{p.dc.c_dc_F, p.dc.r_source_ohm, p.dc.p_max_W};

  Hot h;
  h.dc_capacitor = p.dc.kind == DcLinkKind::kCapacitor;
  h.regular_sampled = p.pwm.regular_sampled;
  h.steps_per_sample =
      static_cast<int>(std::max<long long>(1, std::llround(p.sampling.t_di_s / dt)));
  h.dead_steps = static_cast<int>(std::llround(p.sampling.dead_time_s / dt));
  h.steps_per_half_carrier = static_cast<int>(
      std::clamp<long long>(std::llround(0.5 / (p.pwm.f_carrier_Hz * dt)), 1, 1 << 30));
  h.limit = CurrentLimitCoeffs{p.current_limit.i_peak_A, dt / f.l_f_H};
  Cold cd;
  cd.ref = makeReference(p.reference.v_rms_V, p.reference.f_Hz, p.reference.phase_rad);
  h.amplitude_V = cd.ref.amplitude_V;
  h.rot_c = std::cos(cd.ref.omega_rad_s * dt);
  h.rot_s = std::sin(cd.ref.omega_rad_s * dt);
  h.vdc_src_from = h.vdc_src_to = p.dc.v_dc_V;
  h.dc.v_dc_V = p.dc.v_dc_V;
  for (auto& x : cd.smc) x.t = 1.0;
  for (auto& x : cd.ssmc) x.smc.t = 1.0;

  const int k = size();
  index_.emplace(p.name, k);
  params_.push_back(p);
  units_.push_back(u);
  hot_.push_back(h);
  cold_.push_back(cd);
  for (int j = 0; j < 3; ++j) {
    transitions_.push_back(0);
    outside_samples_.push_back(0);
    limiter_transitions_.push_back(0);
    limited_prev_.push_back(0);
  }
  limited_steps_.push_back(0);
  samples_taken_.push_back(0);
  return k;
}

void InverterBank::layOutLanes() const {
  const int n = size();
  // 3 lanes per inverter, the stride rounded up to 8 doubles (a cache line) so every array
  // starts aligned like the first.
  const std::size_t stride = (3 * static_cast<std::size_t>(n) + 7) / 8 * 8;
  std::vector<double> fresh(stride * kLaneVarCount, 0.0);
  const std::size_t old_lanes = 3 * static_cast<std::size_t>(lane_inverters_);
  for (int v = 0; v < kLaneVarCount; ++v)
    std::copy_n(lanes_.data() + v * lane_stride_, old_lanes, fresh.data() + v * stride);
  lanes_.swap(fresh);
  lane_stride_ = stride;
  for (int k = lane_inverters_; k < n; ++k) {
    const Unit& u = units_[k];
    const double c[] = {u.y_f,   u.k_f_trap,   u.k_f_be,   u.g_c,      u.a_c,
                        u.y_cpl, u.k_cpl_trap, u.k_cpl_be, u.inv_y_ff, u.c_in};
    for (int v = kCyF; v <= kCcIn; ++v)
      for (int j = 0; j < 3; ++j) lanes_[v * stride + 3 * k + j] = c[v - kCyF];
  }
  lane_inverters_ = n;
  for (int v = 0; v < kLaneVarCount; ++v) lp_[v] = lanes_.data() + v * stride;
  node_bus_lane_.resize(3 * n);
  node_f_lane_.resize(3 * n);
  for (int k = 0; k < n; ++k) {
    for (int j = 0; j < 3; ++j) {
      node_bus_lane_[3 * k + j] = units_[k].node_bus[j];
      node_f_lane_[3 * k + j] = units_[k].eliminated ? 0 : units_[k].node_f[j];
    }
  }
  layOutRhs();
  runs_.clear();
  for (int k = 0; k < n; ++k) {
    const Unit& u = units_[k];
    const BridgeMode mode = u.ideal                              ? BridgeMode::kIdeal
                            : u.fidelity != Fidelity::kSwitching ? BridgeMode::kAveraged
                            : u.pwm                              ? BridgeMode::kPwm
                                                                 : BridgeMode::kHysteresis;
    Run r{k, k + 1, mode, u.has_coupling && !u.coupling_algebraic, u.eliminated, u.has_coupling};
    if (!runs_.empty()) {
      Run& last = runs_.back();
      if (last.bridge == r.bridge && last.dyn_cpl == r.dyn_cpl && last.eliminated == r.eliminated &&
          last.has_coupling == r.has_coupling) {
        last.end = k + 1;
        continue;
      }
    }
    runs_.push_back(r);
  }
}

// What the bank adds to the right-hand side, by node: its terms in lane order (per lane the
// filter or bus node's I_f term, then the bus node's coupling term), the nodes in order of first
// appearance.
void InverterBank::layOutRhs() const {
  const int n = size();
  std::vector<std::pair<int, std::size_t>> terms;  // (node, offset into lanes_)
  terms.reserve(6 * static_cast<std::size_t>(n));
  for (int k = 0; k < n; ++k) {
    const Unit& u = units_[k];
    for (int j = 0; j < 3; ++j) {
      const std::size_t l = 3 * static_cast<std::size_t>(k) + j;
      if (u.eliminated) {
        terms.emplace_back(u.node_bus[j], kLjInject * lane_stride_ + l);
        continue;
      }
      terms.emplace_back(u.node_f[j], kLjInject * lane_stride_ + l);
      if (u.has_coupling) terms.emplace_back(u.node_bus[j], kLjCpl * lane_stride_ + l);
    }
  }
  std::unordered_map<int, int> slot;
  rhs_node_.clear();
  for (const auto& t : terms)
    if (slot.emplace(t.first, static_cast<int>(rhs_node_.size())).second)
      rhs_node_.push_back(t.first);
  const std::size_t nodes = rhs_node_.size();
  rhs_begin_.assign(nodes + 1, 0);
  for (const auto& t : terms) ++rhs_begin_[slot[t.first] + 1];
  for (std::size_t i = 0; i < nodes; ++i) rhs_begin_[i + 1] += rhs_begin_[i];
  rhs_term_.resize(terms.size());
  std::vector<int> fill(rhs_begin_.begin(), rhs_begin_.end() - 1);
  rhs_first_inv_.assign(nodes, 0);
  rhs_last_inv_.assign(nodes, 0);
  for (const auto& t : terms) {  // stable: a node's terms keep their order
    const int i = slot[t.first];
    rhs_term_[fill[i]++] = t.second;
    const int inv = static_cast<int>((t.second % lane_stride_) / 3);
    if (fill[i] - 1 == rhs_begin_[i]) rhs_first_inv_[i] = inv;
    rhs_last_inv_[i] = inv;
  }
  rhs_sum_.assign(nodes, 0.0);
  rhs_owner_.assign(nodes, 0);
  rhs_chunks_ = 1;
  // The nodes with several terms by last inverter, for sumRhs (a node with one term needs no
  // sum: stampRhs reads the term).
  auto several = [&](std::size_t i) { return rhs_begin_[i + 1] - rhs_begin_[i] > 1; };
  rhs_by_last_.assign(static_cast<std::size_t>(n) + 1, 0);
  for (std::size_t i = 0; i < nodes; ++i)
    if (several(i)) ++rhs_by_last_[rhs_last_inv_[i] + 1];
  for (int k = 0; k < n; ++k) rhs_by_last_[k + 1] += rhs_by_last_[k];
  rhs_order_.resize(rhs_by_last_[n]);
  std::vector<int> at(rhs_by_last_.begin(), rhs_by_last_.end() - 1);
  for (std::size_t i = 0; i < nodes; ++i)
    if (several(i)) rhs_order_[at[rhs_last_inv_[i]]++] = static_cast<int>(i);
}

// Which chunk of `chunks` (partition chunkBegin(.., lighter)) sums each node: the one holding all
// its inverters, or -1 (the node straddles a chunk boundary: stampRhs sums it). Recomputed only
// when the partition changes.
void InverterBank::assignRhsOwners(int chunks, std::int64_t lighter) {
  if (chunks == 1) lighter = 0;  // one partition
  if (chunks == rhs_chunks_ && lighter == rhs_lighter_) return;
  rhs_chunks_ = chunks;
  rhs_lighter_ = lighter;
  auto chunkOf = [&](int inv) {  // c with chunkBegin(c) <= inv < chunkBegin(c + 1)
    int c = 0;
    while (c + 1 < chunks && chunkBegin(c + 1, chunks, lighter) <= inv) ++c;
    return c;
  };
  for (std::size_t i = 0; i < rhs_node_.size(); ++i) {
    const int a = chunkOf(rhs_first_inv_[i]), b = chunkOf(rhs_last_inv_[i]);
    rhs_owner_[i] = a == b ? a : -1;
  }
}

// Node i's sum of its terms, in term order.
[[gnu::always_inline]] inline double InverterBank::rhsSum(int i) const {
  const double* base = lanes_.data();
  double acc = base[rhs_term_[rhs_begin_[i]]];
  for (int t = rhs_begin_[i] + 1; t < rhs_begin_[i + 1]; ++t) acc += base[rhs_term_[t]];
  return acc;
}

// The sums of the nodes with several terms that all lie in inverters [b, e) (one chunk, after
// its history terms): the nodes whose last inverter is in [b, e) and whose first is not before b.
void InverterBank::sumRhs(int b, int e) {
  for (int q = rhs_by_last_[b]; q < rhs_by_last_[e]; ++q) {
    const int i = rhs_order_[q];
    if (rhs_first_inv_[i] >= b) rhs_sum_[i] = rhsSum(i);
  }
}

// The lane arrays and the per-inverter step state are touched every step; the constants, the
// controller state and coefficients at samples (and the constants of stampMatrix) only.
std::size_t InverterBank::hotBytesPerInverter() {
  return 3 * kLaneVarCount * sizeof(double) + sizeof(Hot);
}
std::size_t InverterBank::bytesPerInverter() {
  return hotBytesPerInverter() + 3 * (3 * sizeof(std::int64_t) + sizeof(std::int32_t)) +
         2 * sizeof(std::int64_t) + sizeof(Unit) + sizeof(Cold) + sizeof(InverterParams);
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
  cold_[inv].ref.amplitude_V = std::sqrt(2.0) * v_rms_V;  // (sin, cos) unchanged
  hot_[inv].amplitude_V = cold_[inv].ref.amplitude_V;
}

void InverterBank::setPhase(int inv, double phase_rad) {
  cold_[inv].ref.phase_rad = phase_rad;
  hot_[inv].ref_changed = true;
}

void InverterBank::setFrequency(int inv, double f_Hz, double t_s) {
  Hot& h = hot_[inv];
  ReferenceState& ref = cold_[inv].ref;
  inv::setFrequency(ref, 2.0 * std::numbers::pi * f_Hz, t_s);
  h.rot_c = std::cos(ref.omega_rad_s * dt_s_);
  h.rot_s = std::sin(ref.omega_rad_s * dt_s_);
  h.ref_changed = true;
}

double InverterBank::referenceAngle(int inv, double t_s) const {
  return angle(cold_[inv].ref, t_s);
}

double InverterBank::dcSourceAt(const Hot& h, double t_s) const {
  if (h.vdc_ramp_len <= 0.0 || t_s >= h.vdc_ramp_t0 + h.vdc_ramp_len)
    return t_s < h.vdc_ramp_t0 ? h.vdc_src_from : h.vdc_src_to;
  if (t_s <= h.vdc_ramp_t0) return h.vdc_src_from;
  const double x = (t_s - h.vdc_ramp_t0) / h.vdc_ramp_len;
  return h.vdc_src_from + (h.vdc_src_to - h.vdc_src_from) * x;
}

void InverterBank::setDcVoltage(int inv, double v_dc_V) {
  Hot& h = hot_[inv];
  h.vdc_src_from = h.vdc_src_to = v_dc_V;
  h.vdc_ramp_len = 0.0;
  h.vdc_ramp_t0 = 0.0;
  h.vdc_ramp = false;
  if (!h.dc_capacitor) h.dc.v_dc_V = v_dc_V;
}

void InverterBank::rampDcVoltage(int inv, double v_dc_end_V, double t_start_s, double duration_s) {
  Hot& h = hot_[inv];
  const double from = dcSourceAt(h, t_start_s);
  h.vdc_src_from = from;
  h.vdc_src_to = v_dc_end_V;
  h.vdc_ramp_t0 = t_start_s;
  h.vdc_ramp_len = std::max(0.0, duration_s);
  h.vdc_ramp = true;
}

const double* InverterBank::signal(int inv, Signal s, int phase) const {
  MG_ASSERT(inv >= 0 && inv < size() && phase >= 0 && phase < 3);
  ensureLanes();
  const int l = 3 * inv + phase;
  const Hot& h = hot_[inv];
  switch (s) {
    case Signal::kUo:
      return lane(kLuO) + l;
    case Signal::kUd:
      return lane(kLudEnd) + l;  // u_d at t1, written by beginStep; read after the step
    case Signal::kE:
      return lane(kLe) + l;
    case Signal::kIf:
      return lane(kLiF) + l;
    case Signal::kIo:
      return lane(kLiO) + l;
    case Signal::kS:
      return lane(kLs) + l;
    case Signal::kSerr:
      return lane(kLserr) + l;
    case Signal::kBridge:
      return lane(kLbridge) + l;
    case Signal::kEmf:
      return lane(kLemf) + l;
    case Signal::kMargin:
      return lane(kLmargin) + l;
    case Signal::kVdc:
      return &h.dc.v_dc_V;
    case Signal::kIdc:
      return &h.dc.i_dc_A;
    case Signal::kP:
      return &h.p;
    case Signal::kQ:
      return &h.q;
    case Signal::kCount:
      break;
  }
  MG_ASSERT(false);
  return nullptr;
}

void InverterBank::stampMatrix(net::MatrixStamper& g) const {
  built_ = true;
  ensureLanes();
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
// Per inverter (controller, reference, dc link, bridge): the unit's kind is decided once per
// inverter (template instance), its constants held in locals. Per lane (history terms and the
// update of the filter branches): flat loops over the lanes of a run of inverters of the same
// kind, vectorised (`omp simd`: element-wise, so the results do not depend on the vector width,
// the chunking or the thread count). The arithmetic is the same expression for expression as
// the general form in the header comment.

template <InverterBank::BridgeMode kMode>
void InverterBank::beginRun(int b, int e, double t0, double t1) {
  beginRunBody<kMode, false>(b, e, t0, t1);
}

template <InverterBank::BridgeMode kMode>
MG_TARGET_AVX2 void InverterBank::beginRunAvx2(int b, int e, double t0, double t1) {
  beginRunBody<kMode, true>(b, e, t0, t1);
}

namespace {

// Inverters per block of the lane-wise hysteresis bridge (beginRunBody): the block's per-lane
// v_dc and limiter constants are gathered on the stack, and its lanes are still in L1 when the
// bridge pass reads them.
constexpr int kBridgeBlock = 64;

// Lane-wise hysteresis bridge without dead time over lanes [lb, le): the per-phase code of
// beginRunBody (limitBridge, the transition count, the limiter's bookkeeping) as selects, one
// lane an element (`omp simd`: the operations are element-wise and the same as the scalar
// path's, so the bits are too). vdc, i_peak, dtl: per lane from lb. kLimit false: no inverter
// of the block limits (limitBridge returns the command).
struct HysteresisLanes {
  const double* command;
  const double* i_f;
  const double* u_o;
  double* last_sign;
  double* bridge;
  double* emf;
  std::int64_t* transitions;
  std::int64_t* limiter_transitions;
  std::int32_t* limited_prev;
};

template <bool kLimit>
[[gnu::always_inline]] inline void hysteresisLanes(const HysteresisLanes& x, int lb, int le,
                                                   const double* vdc, const double* i_peak,
                                                   const double* dtl) {
  const double* command = x.command;
  const double* i_f_lane = x.i_f;
  const double* u_o = x.u_o;
  double* last_sign = x.last_sign;
  double* bridge = x.bridge;
  double* emf = x.emf;
  std::int64_t* transitions = x.transitions;
  std::int64_t* limiter_transitions = x.limiter_transitions;
  std::int32_t* limited_prev = x.limited_prev;
#pragma omp simd
  for (int l = lb; l < le; ++l) {
    const double br = command[l], v_dc = vdc[l - lb];
    double limited = br;
    bool overrode = false, limiting = false;
    if constexpr (kLimit) {
      const double i_f = i_f_lane[l], i_pk = i_peak[l - lb];
      limiting = i_pk > 0.0;
      const bool acts = limiterTest(i_pk, dtl[l - lb], br, i_f, u_o[l], v_dc).acts;
      limited = acts ? switchingOverride(br, i_f) : br;
      overrode = limited != br;
    }
    const double sg = sign(limited);
    const std::int64_t edge = sg * last_sign[l] < 0.0 ? 1 : 0;
    transitions[l] += edge;
    last_sign[l] = sg;
    if constexpr (kLimit) {
      const std::int32_t prev = limited_prev[l];
      limiter_transitions[l] += limiting && (overrode || prev != 0) ? edge : 0;
      limited_prev[l] = limiting ? (overrode ? 1 : 0) : prev;
    }
    bridge[l] = limited;
    emf[l] = limited * v_dc;
  }
}

}  // namespace

template <InverterBank::BridgeMode kMode, bool kAvx2>
[[gnu::always_inline]] inline void InverterBank::beginRunBody(int b, int e, double t0, double t1) {
  double* const* L = lp_.data();
  constexpr bool switching = kMode == BridgeMode::kPwm || kMode == BridgeMode::kHysteresis;
  const double* command = L[kLcommand];
  const double* i_f_lane = L[kLiF];
  const double* u_o = L[kLuO];
  double* last_sign = L[kLlastSign];
  double* bridge = L[kLbridge];
  double* emf = L[kLemf];
  double* ud_end = L[kLudEnd];
  std::int64_t* transitions = transitions_.data();
  std::int64_t* limiter_transitions = limiter_transitions_.data();
  std::int64_t* limited_steps = limited_steps_.data();
  std::int32_t* limited_prev = limited_prev_.data();
  // Per inverter up to the bridge: dc source, reference, sample countdowns and the sampled
  // controller, the reference's rotation and u_d at t1.
  auto front = [&](int k) __attribute__((always_inline)) {
    Hot& h = hot_[k];
    if (h.vdc_ramp && !h.dc_capacitor) h.dc.v_dc_V = dcSourceAt(h, t0);
    // sin, cos of the reference angle at t0: carried from step to step by rotation, taken
    // afresh after a change of the reference and every kExactAngleEvery steps (rounding drift
    // ~1e-16 per step), so no transcendental function runs per step.
    if (h.ref_changed || h.steps_since_exact >= kExactAngleEvery) [[unlikely]] {
      const double th = angle(cold_[k].ref, t0);
      h.ref_sn = std::sin(th);
      h.ref_cs = std::cos(th);
      h.ref_changed = false;
      h.steps_since_exact = 0;
    }
    ++h.steps_since_exact;
    if constexpr (kMode != BridgeMode::kIdeal) {
      // Countdowns equal to n mod (t_di / dt) == 0 and n mod (1 / (2 f_c dt)) == 0 (beginStep
      // runs once per step from step 0), without an integer division per inverter and step.
      const bool sample = h.to_sample == 0;
      h.to_sample = (sample ? h.steps_per_sample : h.to_sample) - 1;
      const bool latch = h.to_latch == 0;
      h.to_latch = (latch ? h.steps_per_half_carrier : h.to_latch) - 1;
      if (sample && (latch || !h.regular_sampled || kMode != BridgeMode::kPwm))
        kAvx2 ? sampleAndControlAvx2(k, t0) : sampleAndControl(k, t0);
    }
    // (sin, cos) from t0 to t1 = t0 + dt, and u_d at t1 for the recorded u_d and e (continuous;
    // the controllers use exact values at their samples).
    const double sn0 = h.ref_sn, cs0 = h.ref_cs;
    rotateReference(h, ud_end, k);
    if constexpr (kMode == BridgeMode::kIdeal) {
      // E1 of the algebraic branch, u_d(t1), and C_f over [t0, t1] (sn0, cs0: at t0)
      const double v_dc = h.dc.v_dc_V;
      idealCapacitor(k, sn0, cs0, h.ref_sn, h.ref_cs, units_[k].decay_c);
      const int l0 = 3 * k;
      for (int j = 0; j < 3; ++j) bridge[l0 + j] = v_dc > 0.0 ? emf[l0 + j] / v_dc : 0.0;
    }
  };
  // Per inverter, the bridge of each phase (any mode but ideal).
  auto bridgeOf = [&](int k) __attribute__((always_inline)) {
    const Hot& h = hot_[k];
    const double v_dc = h.dc.v_dc_V;
    const int l0 = 3 * k;
    const CurrentLimitCoeffs limit = h.limit;
    const int dead_steps = h.dead_steps;
    const bool limiting = limit.i_peak_A > 0.0;
    bool any_limited = false;
    for (int j = 0; j < 3; ++j) {
      const int l = l0 + j;
      const double cmd = command[l], i_f = i_f_lane[l];
      double br;
      int edges = 0;
      if constexpr (kMode == BridgeMode::kPwm) {
        const PwmStep ps =
            pwmStep(cmd, t0, t1, units_[k].f_carrier_Hz, units_[k].dead_time_s, sign(i_f));
        br = ps.average;
        edges = ps.edges;
      } else if constexpr (kMode == BridgeMode::kHysteresis) {
        br = cmd;
        if (dead_steps > 0) {
          Cold& cd = cold_[k];
          if (br != cd.dead_from[j]) {
            cd.dead_left[j] = dead_steps;
            cd.dead_from[j] = br;
          }
          if (cd.dead_left[j] > 0) {
            --cd.dead_left[j];
            if (i_f != 0.0) br = -sign(i_f);  // the conducting diode sets the leg
          }
        }
      } else {
        br = std::clamp(cmd, -1.0, 1.0);
      }
      const double limited = limitBridge(limit, br, i_f, u_o[l], v_dc, switching);
      const std::int64_t before = transitions[l];
      if constexpr (kMode == BridgeMode::kPwm) {
        const double f_c = units_[k].f_carrier_Hz;
        if (limited == br) {
          const double start = pwmStateBefore(cmd, t0, f_c);
          if (last_sign[l] != 0.0 && start != last_sign[l]) ++transitions[l];
          transitions[l] += edges;
          last_sign[l] = pwmStateBefore(cmd, t1, f_c);
        } else {
          const double sg = sign(limited);
          if (last_sign[l] != 0.0 && sg != last_sign[l]) ++transitions[l];
          last_sign[l] = sg;
        }
      } else if constexpr (kMode == BridgeMode::kHysteresis) {
        // The leg holds +-1 (0 only before the first command): a transition is a sign change.
        const double sg = sign(limited);
        transitions[l] += sg * last_sign[l] < 0.0 ? 1 : 0;
        last_sign[l] = sg;
      }
      if (limiting) {  // the limiter's bookkeeping (inverter_bank.h), only where it can act
        const bool overrode = limited != br;
        if (overrode || limited_prev[l] != 0) limiter_transitions[l] += transitions[l] - before;
        limited_prev[l] = overrode ? 1 : 0;
        any_limited = any_limited || overrode;
      }
      bridge[l] = limited;
      emf[l] = limited * v_dc;
    }
    if (any_limited) ++limited_steps[k];
  };
  if constexpr (kAvx2 && kMode == BridgeMode::kHysteresis) {
    // AVX2, hysteresis: per block of inverters, the part up to the bridge per inverter, then
    // the bridge lane-wise over the block's lanes (hysteresisLanes) unless an inverter of the
    // block has dead time (then per inverter, as above). The bridge of inverter k reads only
    // what its own front part wrote, so the order of the two passes changes no result.
    const HysteresisLanes x{command,     i_f_lane, u_o,         last_sign,
                            bridge,      emf,      transitions, limiter_transitions,
                            limited_prev};
    double vdc[3 * kBridgeBlock], i_peak[3 * kBridgeBlock], dtl[3 * kBridgeBlock];
    for (int k0 = b; k0 < e; k0 += kBridgeBlock) {
      const int k1 = std::min(e, k0 + kBridgeBlock);
      bool dead = false, limit = false;
      for (int k = k0; k < k1; ++k) {
        front(k);
        const Hot& h = hot_[k];
        dead = dead || h.dead_steps > 0;
        limit = limit || h.limit.i_peak_A > 0.0;
        const int m = 3 * (k - k0);
        for (int j = 0; j < 3; ++j) {
          vdc[m + j] = h.dc.v_dc_V;
          i_peak[m + j] = h.limit.i_peak_A;
          dtl[m + j] = h.limit.dt_over_l_per_H;
        }
      }
      if (dead) {
        for (int k = k0; k < k1; ++k) bridgeOf(k);
      } else if (limit) {
        hysteresisLanes<true>(x, 3 * k0, 3 * k1, vdc, i_peak, dtl);
        for (int k = k0; k < k1; ++k) {
          const int l0 = 3 * k;
          if (hot_[k].limit.i_peak_A > 0.0 &&
              (limited_prev[l0] != 0 || limited_prev[l0 + 1] != 0 || limited_prev[l0 + 2] != 0))
            ++limited_steps[k];
        }
      } else {
        hysteresisLanes<false>(x, 3 * k0, 3 * k1, vdc, i_peak, dtl);
      }
    }
  } else {
    for (int k = b; k < e; ++k) {
      front(k);
      if constexpr (kMode != BridgeMode::kIdeal) bridgeOf(k);
    }
  }
}

// One lane's history terms for the interval (the general form of the header comment).
template <bool kTrap, bool kIdeal, bool kDynCpl, bool kElim>
[[gnu::always_inline]] inline void InverterBank::historyLane(double* const* L, int i) {
  namespace cp = net::companion;  // the equations (network/companion.h)
  double j_f;
  if constexpr (kIdeal) {
    j_f = L[kCyF][i] * L[kLemf][i];
  } else if constexpr (kTrap) {
    j_f = cp::rlTrapHistory(L[kCyF][i] * (2.0 * L[kLemf][i] - L[kLuO][i]),
                            L[kCkFtrap][i] * L[kLiF][i]);
  } else {
    j_f = cp::rlBeHistory(L[kCyF][i], L[kLemf][i], L[kCkFbe][i], L[kLiF][i]);
  }
  const double q_c = cp::rcHistory<kTrap>(L[kLuC][i], L[kCaC][i], L[kLiC][i]);
  double j_cpl = 0.0;
  if constexpr (kDynCpl) {
    j_cpl = kTrap ? cp::rlTrapHistory(L[kCyCpl][i] * (L[kLuO][i] - L[kLuBus][i]),
                                      L[kCkCplTrap][i] * L[kLiCpl][i])
                  : cp::rlBeHistory(L[kCkCplBe][i], L[kLiCpl][i]);
  }
  // (ideal: G = 0, and C_f's exact current leaves the node)
  const double i_node = j_f + L[kCgC][i] * q_c - j_cpl - (kIdeal ? L[kLicEnd][i] : 0.0);
  L[kLjF][i] = j_f;
  L[kLqC][i] = q_c;
  L[kLjCpl][i] = j_cpl;
  L[kLiNode][i] = i_node;
  L[kLjInject][i] = kElim ? j_cpl + L[kCcIn][i] * i_node : i_node;
}

// One lane's filter branches at t1 from the solution v; the dc-side products b i_f at both ends.
template <bool kTrap, bool kIdeal, bool kElim, bool kCpl>
[[gnu::always_inline]] inline void InverterBank::updateLane(double* const* L, const int* node_bus,
                                                            const int* node_f, int i,
                                                            const double* v) {
  // Bus and (not eliminated) filter nodes are network nodes, never ground.
  const double vb = kCpl ? v[node_bus[i]] : 0.0;
  double u1;
  if constexpr (kElim) {
    u1 = (L[kLiNode][i] + L[kCyCpl][i] * vb) * L[kCinvYff][i];
  } else {
    u1 = v[node_f[i]];
  }
  const double i_f0 = L[kLiF][i], br = L[kLbridge][i];
  namespace cp = net::companion;
  // (the bridge branch runs ground -> f: its voltage is -u1, Y (-u1) + J = J - Y u1 exactly)
  const double i_f1 = cp::current(-(L[kCyF][i] * u1), L[kLjF][i]);
  double i_c1;
  if constexpr (kIdeal) {
    i_c1 = L[kLicEnd][i];
    L[kLuC][i] = L[kLucEnd][i];
  } else {
    i_c1 = cp::rcCurrent(L[kCgC][i], u1, L[kLqC][i]);
    L[kLuC][i] = cp::rcVoltage<kTrap>(L[kLuC][i], L[kCaC][i], L[kLiC][i], i_c1);
  }
  if constexpr (kCpl) {
    L[kLuBus][i] = vb;
    L[kLiCpl][i] = cp::current(L[kCyCpl][i] * (u1 - vb), L[kLjCpl][i]);
  } else {
    L[kLuBus][i] = u1;
  }
  L[kLpf0][i] = br * i_f0;
  L[kLpf1][i] = br * i_f1;
  L[kLiF][i] = i_f1;
  L[kLiC][i] = i_c1;
  L[kLuO][i] = u1;
  L[kLiO][i] = i_f1 - i_c1;
  L[kLe][i] = u1 - L[kLudEnd][i];
}

// Lanes [lb, le) of one kind: a plain loop for a few lanes, a vectorised one (`omp simd`: the
// lanes are independent and the operations element-wise, so the result is the same either way,
// bit for bit) for many.
template <bool kTrap, bool kIdeal, bool kDynCpl, bool kElim>
[[gnu::always_inline]] inline void InverterBank::historyLoop(double* const* L, int lb, int le) {
#pragma omp simd
  for (int i = lb; i < le; ++i) historyLane<kTrap, kIdeal, kDynCpl, kElim>(L, i);
}

template <bool kTrap, bool kIdeal, bool kDynCpl, bool kElim>
MG_TARGET_AVX2 void InverterBank::historyLoopAvx2(double* const* L, int lb, int le) {
  historyLoop<kTrap, kIdeal, kDynCpl, kElim>(L, lb, le);
}

template <bool kTrap, bool kIdeal, bool kDynCpl, bool kElim>
void InverterBank::historyKernel(int lb, int le) {
  double* const* L = lp_.data();
  if (le - lb < kSimdMinLanes) {
    for (int i = lb; i < le; ++i) historyLane<kTrap, kIdeal, kDynCpl, kElim>(L, i);
    return;
  }
#if MG_LANE_AVX2
  if (isa_ == LaneIsa::kAvx2) return historyLoopAvx2<kTrap, kIdeal, kDynCpl, kElim>(L, lb, le);
#endif
  historyLoop<kTrap, kIdeal, kDynCpl, kElim>(L, lb, le);
}

// Inverters [b, e) of run r.
template <bool kTrap>
void InverterBank::historyRun(const Run& r, int b, int e) {
  const bool ideal = r.bridge == BridgeMode::kIdeal;
  const int kind = (ideal ? 4 : 0) | (r.dyn_cpl ? 2 : 0) | (r.eliminated ? 1 : 0);
  switch (kind) {
#define MG_HIST(K)                                                                \
  case K:                                                                         \
    historyKernel<kTrap, ((K)&4) != 0, ((K)&2) != 0, ((K)&1) != 0>(3 * b, 3 * e); \
    break;
    MG_HIST(0) MG_HIST(1) MG_HIST(2) MG_HIST(3) MG_HIST(4) MG_HIST(5) MG_HIST(6) MG_HIST(7)
#undef MG_HIST
  }
}

template <bool kTrap>
void InverterBank::historyLanes(int begin, int end) {
  for (const Run& r : runs_) {
    const int b = std::max(begin, r.begin), e = std::min(end, r.end);
    if (b < e) historyRun<kTrap>(r, b, e);
  }
}

template <bool kTrap, bool kIdeal, bool kElim, bool kCpl>
[[gnu::always_inline]] inline void InverterBank::updateLoop(double* const* L, const int* node_bus,
                                                            const int* node_f, int lb, int le,
                                                            const double* v) {
#pragma omp simd
  for (int i = lb; i < le; ++i) updateLane<kTrap, kIdeal, kElim, kCpl>(L, node_bus, node_f, i, v);
}

template <bool kTrap, bool kIdeal, bool kElim, bool kCpl>
MG_TARGET_AVX2 void InverterBank::updateLoopAvx2(double* const* L, const int* node_bus,
                                                 const int* node_f, int lb, int le,
                                                 const double* v) {
  updateLoop<kTrap, kIdeal, kElim, kCpl>(L, node_bus, node_f, lb, le, v);
}

template <bool kTrap, bool kIdeal, bool kElim, bool kCpl>
void InverterBank::updateKernel(int lb, int le, const double* v) {
  double* const* L = lp_.data();
  const int* node_bus = node_bus_lane_.data();
  const int* node_f = node_f_lane_.data();
  if (le - lb < kSimdMinLanes) {
    for (int i = lb; i < le; ++i) updateLane<kTrap, kIdeal, kElim, kCpl>(L, node_bus, node_f, i, v);
    return;
  }
#if MG_LANE_AVX2
  if (isa_ == LaneIsa::kAvx2)
    return updateLoopAvx2<kTrap, kIdeal, kElim, kCpl>(L, node_bus, node_f, lb, le, v);
#endif
  updateLoop<kTrap, kIdeal, kElim, kCpl>(L, node_bus, node_f, lb, le, v);
}

// Inverters [begin, end): each run's lanes, then its inverters (dc link, powers).
template <bool kTrap>
void InverterBank::updateRuns(int begin, int end, const double* v, const net::StepContext& step) {
  for (const Run& r : runs_) {
    const int b = std::max(begin, r.begin), e = std::min(end, r.end);
    if (b >= e) continue;
    const bool ideal = r.bridge == BridgeMode::kIdeal;
    if (r.eliminated) {
      ideal ? updateKernel<kTrap, true, true, true>(3 * b, 3 * e, v)
            : updateKernel<kTrap, false, true, true>(3 * b, 3 * e, v);
    } else if (r.has_coupling) {
      ideal ? updateKernel<kTrap, true, false, true>(3 * b, 3 * e, v)
            : updateKernel<kTrap, false, false, true>(3 * b, 3 * e, v);
    } else {
      ideal ? updateKernel<kTrap, true, false, false>(3 * b, 3 * e, v)
            : updateKernel<kTrap, false, false, false>(3 * b, 3 * e, v);
    }
    updateInverters(b, e, step);
  }
}

// Per inverter after its lanes: the dc link and the instantaneous powers.
void InverterBank::updateInverters(int b, int e, const net::StepContext& step) {
  double* const* L = lp_.data();
  const double* pf0 = L[kLpf0];
  const double* pf1 = L[kLpf1];
  const double* uo_lane = L[kLuO];
  const double* io_lane = L[kLiO];
  const double t1 = step.t1_s, h_s = step.h_s;
  for (int k = b; k < e; ++k) {
    Hot& h = hot_[k];
    const int l0 = 3 * k;
    const double i_dc0 = ((0.0 + pf0[l0]) + pf0[l0 + 1]) + pf0[l0 + 2];
    const double i_dc1 = ((0.0 + pf1[l0]) + pf1[l0 + 1]) + pf1[l0 + 2];
    if (h.dc_capacitor) {
      inv::step(units_[k].dc, h.dc, h_s, dcSourceAt(h, t1), i_dc0, i_dc1);
    } else {
      if (h.vdc_ramp) h.dc.v_dc_V = dcSourceAt(h, t1);
      h.dc.i_dc_A = i_dc1;
    }
    const double* uo = uo_lane + l0;
    const double* io = io_lane + l0;
    h.p = uo[0] * io[0] + uo[1] * io[1] + uo[2] * io[2];
    h.q = kInvSqrt3 * ((uo[1] - uo[2]) * io[0] + (uo[2] - uo[0]) * io[1] + (uo[0] - uo[1]) * io[2]);
  }
}

// An ideal inverter's C_f over one interval whose reference angle has sine and cosine sn0, cs0
// at its start and sn1, cs1 at its end: the exact solution of tau du_c/dt = u_d - u_c for the
// sinusoidal u_d (amplitude a, angular frequency w), the steady state
//     u_ss = (u_d - tau du_d/dt) / (1 + (w tau)^2),  i_ss = C_f (du_d/dt + w^2 tau u_d) / (1 + (w
//     tau)^2)
// plus the transient u_c0 - u_ss(t0), decayed by `decay` = exp(-interval / tau). Writes u_d at
// the end (the emf of the algebraic bridge branch) and C_f's current and voltage there.
void InverterBank::idealCapacitor(int k, double sn0, double cs0, double sn1, double cs1,
                                  double decay) {
  constexpr double kHalfSqrt3 = 0.8660254037844386;
  const Unit& u = units_[k];
  const double a = hot_[k].amplitude_V, w = cold_[k].ref.omega_rad_s, tau = u.tau_c;
  const double den = 1.0 / (1.0 + w * w * tau * tau);
  // sin and cos of the angles of phases a, b, c (theta, theta - 2 pi / 3, theta + 2 pi / 3)
  auto phase = [&](double sn, double cs, int j, double& s, double& c) {
    s = j == 0 ? sn : j == 1 ? -0.5 * sn - kHalfSqrt3 * cs : -0.5 * sn + kHalfSqrt3 * cs;
    c = j == 0 ? cs : j == 1 ? -0.5 * cs + kHalfSqrt3 * sn : -0.5 * cs - kHalfSqrt3 * sn;
  };
  double* const* L = lp_.data();
  for (int j = 0; j < 3; ++j) {
    const int l = 3 * k + j;
    double s0, c0, s1, c1;
    phase(sn0, cs0, j, s0, c0);
    phase(sn1, cs1, j, s1, c1);
    const double u_ss0 = a * (s0 - tau * w * c0) * den;
    const double u_ss1 = a * (s1 - tau * w * c1) * den;
    const double i_ss1 = u.c_f * a * (w * c1 + w * w * tau * s1) * den;
    const double x1 = decay * (L[kLuC][l] - u_ss0);
    L[kLemf][l] = a * s1;
    L[kLucEnd][l] = u_ss1 + x1;
    L[kLicEnd][l] = i_ss1 - u.c_f / tau * x1;
  }
}

// A damping half step of the ideal inverters in [b, e): u_d at the half step's end and C_f
// over the half step (the first from t0, the second from the first's solution).
void InverterBank::idealHalfStep(int b, int e, const net::StepContext& step) {
  for (const Run& r : runs_) {
    if (r.bridge != BridgeMode::kIdeal) continue;
    for (int k = std::max(b, r.begin); k < std::min(e, r.end); ++k) {
      const ReferenceState& ref = cold_[k].ref;
      const double th0 = angle(ref, step.t0_s), th1 = angle(ref, step.t1_s);
      idealCapacitor(k, std::sin(th0), std::cos(th0), std::sin(th1), std::cos(th1),
                     units_[k].decay_c_half);
    }
  }
}

void InverterBank::beginStep(const net::StepContext& step, const double* v) {
  ensureLanes();
  update_lighter_ = 0;  // the next update where this beginStep ran (each core's own inverters)
  assignRhsOwners(chunksFor(step, parallel_threshold_), 0);
  forChunks(step, parallel_threshold_,
            [&](int begin, int end) { beginRange(begin, end, step.t0_s, step.t1_s); });
}

// The solver's fused phase (element.h, Solver::runSteps): chunk c of beginStep on the thread
// and the partition of updateChunk(c, chunks).
void InverterBank::prepareBeginStepChunks(const net::StepContext& next, int chunks) {
  ensureLanes();
  update_lighter_ = lead_lighter_;
  assignRhsOwners(chunks, lead_lighter_);
}

void InverterBank::setLeadChunkWork(double ns) {
  const double inverters = ns / kInverterWorkNs;
  lead_lighter_ = inverters > 0.0 ? static_cast<int>(std::min(std::round(inverters), 1e9)) : 0;
}

void InverterBank::beginStepChunk(const net::StepContext& next, const double* v, int chunk,
                                  int chunks) {
  const int b = chunkBegin(chunk, chunks), e = chunkBegin(chunk + 1, chunks);
  if (b < e) beginRange(b, e, next.t0_s, next.t1_s);
}

// beginStep's work on inverters [begin, end): t0, t1 always a full trapezoidal step.
void InverterBank::beginRange(int begin, int end, double t0, double t1) {
  const bool avx2 = MG_LANE_AVX2 && isa_ == LaneIsa::kAvx2;
  for (const Run& r : runs_) {
    const int b = std::max(begin, r.begin), e = std::min(end, r.end);
    if (b >= e) continue;
    switch (r.bridge) {
      case BridgeMode::kPwm:
        avx2 ? beginRunAvx2<BridgeMode::kPwm>(b, e, t0, t1)
             : beginRun<BridgeMode::kPwm>(b, e, t0, t1);
        break;
      case BridgeMode::kHysteresis:
        avx2 ? beginRunAvx2<BridgeMode::kHysteresis>(b, e, t0, t1)
             : beginRun<BridgeMode::kHysteresis>(b, e, t0, t1);
        break;
      case BridgeMode::kAveraged:
        avx2 ? beginRunAvx2<BridgeMode::kAveraged>(b, e, t0, t1)
             : beginRun<BridgeMode::kAveraged>(b, e, t0, t1);
        break;
      case BridgeMode::kIdeal:
        avx2 ? beginRunAvx2<BridgeMode::kIdeal>(b, e, t0, t1)
             : beginRun<BridgeMode::kIdeal>(b, e, t0, t1);
        break;
    }
    historyRun<true>(r, b, e);
  }
  sumRhs(begin, end);
}

// The per-phase part of a sample, one instance per controller kind (and fidelity for the
// sliding controllers), so the phase loop carries no switch.
template <ControllerKind kC, bool kSwitching>
[[gnu::always_inline]] inline void InverterBank::controlKernel(int k, const ReferenceSample& r,
                                                               const Vec3& di_o, double v_dc,
                                                               Vec3& cmd) {
  constexpr bool pwm = !(kC == ControllerKind::kSmc || kC == ControllerKind::kSsmc);
  const Unit& u = units_[k];
  Cold& cd = cold_[k];
  const int l0 = 3 * k;
  const double* u_o = lane(kLuO) + l0;
  const double* i_f = lane(kLiF) + l0;
  const double* i_o = lane(kLiO) + l0;
  double* s_out = lane(kLs) + l0;
  double* serr_out = lane(kLserr) + l0;
  double* margin_out = lane(kLmargin) + l0;
  for (int j = 0; j < 3; ++j) {
    PhaseSample x;
    x.u_o_V = u_o[j];
    x.i_f_A = i_f[j];
    x.i_o_A = i_o[j];
    x.v_dc_V = v_dc;
    x.u_d_V = r.u_V[j];
    x.du_d_V_per_s = r.du_V_per_s[j];
    x.d2u_d_V_per_s2 = r.d2u_V_per_s2[j];
    x.di_o_A_per_s = di_o[j];
    double s = 0.0, serr = 0.0;
    if constexpr (kC == ControllerKind::kSmc) {
      const SmcOutput o = step(u.smc, cd.smc[j], x);
      s = o.s_V_per_s;
      cmd[j] = kSwitching ? o.t : o.u_eq_V / std::max(v_dc, 1.0);
    } else if constexpr (kC == ControllerKind::kSsmc) {
      const SsmcOutput o = step(u.ssmc, cd.ssmc[j], x);
      s = o.smc.s_V_per_s;
      serr = o.s_err_V_per_s;
      cmd[j] = kSwitching ? o.smc.t : o.smc.u_eq_V / std::max(v_dc, 1.0);
    } else if constexpr (kC == ControllerKind::kDm) {
      cmd[j] = directModulation(x.u_d_V, u.v_nominal_V);
    } else if constexpr (kC == ControllerKind::kCm) {
      cmd[j] = compensatedModulation(x.u_d_V, v_dc);
    }
    if constexpr (pwm) {  // s as a diagnostic: the sliding variable these controllers do not use
      s = slidingVariable(u.smc, x).s_V_per_s;
    }
    s_out[j] = s;
    serr_out[j] = serr;
    const PrecisionInputs pin{v_dc, x.u_o_V, x.di_o_A_per_s, x.d2u_d_V_per_s2, s};
    const double margin = inv::step(u.precision, cd.precision[j], pin);
    margin_out[j] = margin;
    if (margin < 0.0) ++outside_samples_[l0 + j];
  }
}

void InverterBank::sampleAndControl(int k, double t_s) { sampleAndControlBody(k, t_s); }

MG_TARGET_AVX2 void InverterBank::sampleAndControlAvx2(int k, double t_s) {
  sampleAndControlBody(k, t_s);
}

[[gnu::always_inline]] inline void InverterBank::sampleAndControlBody(int k, double t_s) {
  const Unit& u = units_[k];
  Hot& h = hot_[k];
  Cold& cd = cold_[k];
  const double t_di = u.t_control_s;
  const double v_dc = h.dc.v_dc_V;
  const bool switching = u.fidelity == Fidelity::kSwitching;
  const ReferenceSample r = fromSinCos(cd.ref, h.ref_sn, h.ref_cs);  // at t_s
  const Vec3 i_o = laneVec(kLiO, k);
  ++samples_taken_[k];
  Vec3 cmd = Vec3::Zero();
  Vec3 di_o = Vec3::Zero();
  if (cd.have_prev_sample) di_o = (i_o - cd.io_prev) / t_di;

  if (u.controller == ControllerKind::kPi) {
    const PiDqInputs in{laneVec(kLuO, k), laneVec(kLiF, k),   i_o, cd.ref.amplitude_V, r.sin_angle,
                        r.cos_angle,      cd.ref.omega_rad_s, v_dc};
    cmd = step(u.pi, cd.pi, in);
  }
  switch (u.controller) {
    case ControllerKind::kSmc:
      switching ? controlKernel<ControllerKind::kSmc, true>(k, r, di_o, v_dc, cmd)
                : controlKernel<ControllerKind::kSmc, false>(k, r, di_o, v_dc, cmd);
      break;
    case ControllerKind::kSsmc:
      switching ? controlKernel<ControllerKind::kSsmc, true>(k, r, di_o, v_dc, cmd)
                : controlKernel<ControllerKind::kSsmc, false>(k, r, di_o, v_dc, cmd);
      break;
    case ControllerKind::kDm:
      controlKernel<ControllerKind::kDm, true>(k, r, di_o, v_dc, cmd);
      break;
    case ControllerKind::kCm:
      controlKernel<ControllerKind::kCm, true>(k, r, di_o, v_dc, cmd);
      break;
    case ControllerKind::kPi:
      controlKernel<ControllerKind::kPi, true>(k, r, di_o, v_dc, cmd);
      break;
  }
  cd.io_prev = i_o;
  cd.have_prev_sample = true;

  double* command = lane(kLcommand) + 3 * k;
  if (u.delay_samples == 1) {
    for (int j = 0; j < 3; ++j) command[j] = cd.command_delayed[j];
    cd.command_delayed = cmd;
  } else {
    for (int j = 0; j < 3; ++j) command[j] = cmd[j];
  }
}

void InverterBank::stampRhs(const net::StepContext& step, double* rhs) {
  if (step.method != net::Integration::kTrapezoidal) {
    // Damping half steps: the history terms of beginStep were for the trapezoidal rule.
    assignRhsOwners(chunksFor(step, updateThreshold()), 0);
    forChunks(step, updateThreshold(), [&](int b, int e) {
      idealHalfStep(b, e, step);
      historyLanes<false>(b, e);
      sumRhs(b, e);
    });
  }
  // Each node's sum was taken by the chunk that holds its inverters (on that thread, from data
  // in its cache), except where a node's inverters straddle two chunks: summed here. One add per
  // node, whatever the thread count.
  const int nodes = static_cast<int>(rhs_node_.size());
  const double* base = lanes_.data();
  for (int i = 0; i < nodes; ++i) {
    const int t = rhs_begin_[i];
    const double v = rhs_begin_[i + 1] - t == 1 ? base[rhs_term_[t]]  // one term: itself
                     : rhs_owner_[i] < 0        ? rhsSum(i)
                                                : rhs_sum_[i];
    rhs[rhs_node_[i]] += v;
  }
}

// The solver runs the update through updateChunk (chunkedUpdate(): its one update fork-join).
void InverterBank::update(const net::StepContext& step, const double* v) {
  updateChunk(step, v, 0, 1);
}

void InverterBank::updateChunk(const net::StepContext& step, const double* v, int chunk,
                               int chunks) {
  // (One chunk: no 64-bit divide, ~40 cycles, on the small-network path.)
  const int b = chunks == 1 ? 0 : chunkBegin(chunk, chunks, update_lighter_);
  const int e = chunks == 1 ? size() : chunkBegin(chunk + 1, chunks, update_lighter_);
  if (b >= e) return;
  const bool trap = step.method == net::Integration::kTrapezoidal;
  trap ? updateRuns<true>(b, e, v, step) : updateRuns<false>(b, e, v, step);
}

// The lanes and the hot records are the per-inverter state updateChunk and beginStepChunk write
// (inverter i in chunk c when chunkBegin(c) <= i < chunkBegin(c + 1), the fused phase's
// partition); the rest is written between steps or never.
int InverterBank::chunkWriting(const double* p, int chunks) const {
  const std::less_equal<const void*> le;
  const std::less<const void*> lt;
  int inv = -1;
  ensureLanes();
  if (!lanes_.empty() && le(lanes_.data(), p) && lt(p, lanes_.data() + lanes_.size())) {
    inv = static_cast<int>(static_cast<std::size_t>(p - lanes_.data()) % lane_stride_) / 3;
  } else if (!hot_.empty()) {
    const auto* b = reinterpret_cast<const char*>(hot_.data());
    const auto* q = reinterpret_cast<const char*>(p);
    if (le(b, q) && lt(q, b + hot_.size() * sizeof(Hot)))
      inv = static_cast<int>(static_cast<std::size_t>(q - b) / sizeof(Hot));
  }
  if (inv < 0) return kNotMine;
  const std::int64_t n = size();
  inv = std::min<int>(inv, static_cast<int>(n) - 1);  // a lane's padding: the last chunk's
  // The fused phase's partition: lead_lighter_ where its beginStep is chunked (after
  // prepareBeginStepChunks), else the equal one of the beginStep after the join.
  const std::int64_t lighter = chunkedBeginStep() ? lead_lighter_ : 0;
  for (int c = 0; c < chunks; ++c)
    if (inv < chunkBegin(c + 1, chunks, lighter)) return c;
  return chunks - 1;
}

void InverterBank::setSteadyState(int inv, const std::array<net::Complex, 3>& u_o,
                                  const std::array<net::Complex, 3>& i_o,
                                  const std::array<net::Complex, 3>& u_bus,
                                  const net::PhasorSolution& s) {
  using net::Complex;
  ensureLanes();
  const FilterParams& f = params_[inv].filter;
  const Unit& u = units_[inv];
  Hot& h = hot_[inv];
  Cold& cd = cold_[inv];
  const double w = s.omega_eff_rad_s;
  const Complex z_c = Complex(f.r_cf_ohm, -1.0 / (w * f.c_f_F));
  const Complex z_f = u.ideal ? Complex(kIdealSourceR_ohm) : Complex(f.r_lf_ohm, w * f.l_f_H);
  // i_o one controller period before t0, for the first sample's di_o/dt.
  const Complex back = std::polar(1.0, -s.omega_rad_s * u.t_control_s);
  const int l0 = 3 * inv;
  for (int j = 0; j < 3; ++j) {
    const Complex ic = u_o[j] / z_c, uc = u_o[j] - f.r_cf_ohm * ic, i_f = i_o[j] + ic;
    const Complex e = u_o[j] + z_f * i_f;
    const int l = l0 + j;
    lane(kLiF)[l] = s.instant(i_f);
    lane(kLuO)[l] = s.instant(u_o[j]);
    lane(kLiC)[l] = s.instant(ic);
    lane(kLuC)[l] = s.instant(uc);
    lane(kLiCpl)[l] = u.has_coupling ? s.instant(i_o[j]) : 0.0;
    lane(kLuBus)[l] = s.instant(u_bus[j]);
    lane(kLiO)[l] = s.instant(i_o[j]);
    lane(kLemf)[l] = s.instant(e);
    lane(kLudEnd)[l] = s.instant(u_o[j]);
    lane(kLe)[l] = 0.0;
    const double v_dc = std::max(h.dc.v_dc_V, 1.0);
    lane(kLbridge)[l] = std::clamp(s.instant(e) / v_dc, -1.0, 1.0);
    lane(kLcommand)[l] = u.fidelity == Fidelity::kAveraged ? lane(kLbridge)[l] : 0.0;
    cd.io_prev[j] = s.instant(i_o[j] * back);
    cd.command_delayed[j] = lane(kLcommand)[l];
    cd.smc[j] = SmcState{};
    cd.ssmc[j] = SsmcState{};
    cd.precision[j] = PrecisionState{};
  }
  cd.have_prev_sample = true;
  double p = 0.0, q = 0.0;
  const double* uo = lane(kLuO) + l0;
  const double* io = lane(kLiO) + l0;
  p = uo[0] * io[0] + uo[1] * io[1] + uo[2] * io[2];
  q = kInvSqrt3 * ((uo[1] - uo[2]) * io[0] + (uo[2] - uo[0]) * io[1] + (uo[0] - uo[1]) * io[2]);
  h.p = p;
  h.q = q;
  // The dc link: its capacitor at the voltage that carries the bridge's mean power from the
  // source through r_source (v (v_src - v) / r = P_bridge, the larger root).
  Complex s_bridge = 0.0;
  for (int j = 0; j < 3; ++j) {
    const Complex ic = u_o[j] / z_c, i_f = i_o[j] + ic;
    s_bridge += (u_o[j] + z_f * i_f) * std::conj(i_f);
  }
  if (h.dc_capacitor && !u.ideal) {
    const double vs = dcSourceAt(h, s.t0_s), r = units_[inv].dc.r_source_ohm;
    const double disc = vs * vs - 4.0 * r * s_bridge.real();
    if (disc > 0.0) {
      h.dc.v_dc_V = 0.5 * (vs + std::sqrt(disc));
      h.dc.i_src_A = (vs - h.dc.v_dc_V) / r;
    }
  }
  h.dc.i_dc_A = h.dc.v_dc_V > 0.0 ? s_bridge.real() / h.dc.v_dc_V : 0.0;
  if (u.controller == ControllerKind::kPi) {
    // At the reference's angle at t0 (set before this call), as the first sample sees it.
    const double th = angle(cd.ref, s.t0_s);
    const PiDqInputs in{laneVec(kLuO, inv), laneVec(kLiF, inv), laneVec(kLiO, inv),
                        cd.ref.amplitude_V, std::sin(th),       std::cos(th),
                        cd.ref.omega_rad_s, h.dc.v_dc_V};
    initSteadyState(u.pi, cd.pi, in, laneVec(kLemf, inv));
  }
}

double InverterBank::storedEnergy() const {
  ensureLanes();
  double e = 0.0;
  const double* i_f = lane(kLiF);
  const double* u_c = lane(kLuC);
  const double* i_cpl = lane(kLiCpl);
  for (int k = 0; k < size(); ++k) {
    const FilterParams& f = params_[k].filter;
    const int l = 3 * k;
    const Vec3 iF(i_f[l], i_f[l + 1], i_f[l + 2]), uC(u_c[l], u_c[l + 1], u_c[l + 2]),
        iC(i_cpl[l], i_cpl[l + 1], i_cpl[l + 2]);
    if (!units_[k].ideal) e += 0.5 * f.l_f_H * iF.squaredNorm();
    e += 0.5 * f.c_f_F * uC.squaredNorm() + 0.5 * f.l_coupling_H * iC.squaredNorm();
  }
  return e;
}

namespace {

void writeVec3(StateWriter& w, const Eigen::Vector3d& x) {
  for (int k = 0; k < 3; ++k) w.f64(x[k]);
}
void readVec3(StateReader& r, Eigen::Vector3d& x) {
  for (int k = 0; k < 3; ++k) x[k] = r.f64();
}

}  // namespace

// The state of a Hot, not its per-step constants (a sweep may change the parameters).
template <class F>
void InverterBank::hotFields(Hot& h, const F& f) {
  f(h.to_sample);
  f(h.to_latch);
  f(h.steps_since_exact);
  f(h.ref_changed);
  f(h.vdc_ramp);
  for (double* x :
       {&h.ref_sn, &h.ref_cs, &h.rot_c, &h.rot_s, &h.amplitude_V, &h.dc.v_dc_V, &h.dc.i_src_A,
        &h.dc.i_dc_A, &h.p, &h.q, &h.vdc_src_from, &h.vdc_src_to, &h.vdc_ramp_t0, &h.vdc_ramp_len})
    f(*x);
}

void InverterBank::saveState(StateWriter& w) const {
  ensureLanes();
  const std::size_t lanes = 3 * static_cast<std::size_t>(size());
  w.i64(static_cast<std::int64_t>(lanes));
  for (int v = kLiF; v <= kLpf1; ++v)
    w.bytes(lane(static_cast<LaneVar>(v)), lanes * sizeof(double));
  const StateSave save{w};
  for (const Hot& h : hot_) hotFields(const_cast<Hot&>(h), save);
  for (const Cold& c : cold_) {
    w.pod(c.smc);
    w.pod(c.ssmc);
    w.pod(c.pi);
    w.pod(c.precision);
    writeVec3(w, c.io_prev);
    w.boolean(c.have_prev_sample);
    writeVec3(w, c.command_delayed);
    for (int k = 0; k < 3; ++k) w.i64(c.dead_left[k]);
    writeVec3(w, c.dead_from);
    w.pod(c.ref);
  }
  w.i64s(transitions_);
  w.i64s(outside_samples_);
  w.i64s(limiter_transitions_);
  w.i64s(limited_steps_);
  w.i64s(samples_taken_);
  for (const std::int32_t l : limited_prev_) w.i64(l);
}

void InverterBank::restoreState(StateReader& r) {
  ensureLanes();
  const std::size_t lanes = 3 * static_cast<std::size_t>(size());
  r.expect(lanes, "inverter phase lanes");
  for (int v = kLiF; v <= kLpf1; ++v)
    r.bytes(lane(static_cast<LaneVar>(v)), lanes * sizeof(double));
  const StateLoad load{r};
  for (Hot& h : hot_) hotFields(h, load);  // its per-step constants stay the case's own
  for (Cold& c : cold_) {
    r.pod(c.smc);
    r.pod(c.ssmc);
    r.pod(c.pi);
    r.pod(c.precision);
    readVec3(r, c.io_prev);
    c.have_prev_sample = r.boolean();
    readVec3(r, c.command_delayed);
    for (int k = 0; k < 3; ++k) load(c.dead_left[k]);
    readVec3(r, c.dead_from);
    r.pod(c.ref);
  }
  r.i64s(transitions_);
  r.i64s(outside_samples_);
  r.i64s(limiter_transitions_);
  r.i64s(limited_steps_);
  r.i64s(samples_taken_);
  for (std::int32_t& l : limited_prev_) l = r.i64() != 0 ? 1 : 0;
}

}  // namespace mg::inv
