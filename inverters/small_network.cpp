#include "inverters/small_network.h"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include "inverters/current_limit.h"
#include "inverters/dc_link.h"
#include "inverters/inverter_bank.h"

namespace mg::inv {
namespace {

// inverter_bank.cpp's sign().
double sign(double x) { return x > 0.0 ? 1.0 : (x < 0.0 ? -1.0 : 0.0); }

}  // namespace

class SmallNetworkStep final : public net::FusedStep {
 public:
  using Bank = InverterBank;
  static std::unique_ptr<net::FusedStep> make(net::Network& network,
                                              const net::LinearSystem& system, int threads);

  bool ready() const override {
    const net::KluSolver& klu = system_.solver();
    return !system_.checkPending() && klu.singletonsDiagonal() &&
           klu.solveMethod() == net::KluSolver::SolveMethod::kFast && klu.size() == nodes_;
  }
  std::ptrdiff_t step(const net::StepContext& step, double* x, const double* limit) override;

 private:
  // One inverter's kind: the bridge (hysteresis or averaged) and its coupling branch.
  enum Kind : unsigned char {
    kHystPlain,    // switching hysteresis, filter node = bus node
    kHystElim,     // switching hysteresis, coupling eliminated, algebraic coupling
    kHystElimDyn,  // ... coupling R-L with an inductance
    kAvgPlain,     // averaged
    kAvgElim,
    kAvgElimDyn,
  };
  SmallNetworkStep(net::Network& network, const net::LinearSystem& system, Bank& bank)
      : network_(network), system_(system), bank_(bank), nodes_(network.nodeCount()) {}

  template <Bank::BridgeMode kMode>
  void begin(int k, double t0, double t1);
  template <bool kDynCpl, bool kElim>
  void history(int k);
  template <bool kElim>
  void updateLanes(int k, const double* v);
  void dcAndPowers(int k, const net::StepContext& step);

  net::Network& network_;
  const net::LinearSystem& system_;
  Bank& bank_;
  int nodes_;
  std::vector<Kind> kind_;              // per inverter
  std::vector<net::Element*> before_;   // other elements before the bank, in element order
  std::vector<net::Element*> after_;    // ... after it
  std::vector<net::Element*> chunked_;  // other elements updated by updateChunk(.., 0, 1)
  std::vector<net::Element*> serial_;   // ... by update()
};

std::unique_ptr<net::FusedStep> makeSmallNetworkStep(net::Network& network,
                                                     const net::LinearSystem& system, int threads) {
  return SmallNetworkStep::make(network, system, threads);
}

std::unique_ptr<net::FusedStep> SmallNetworkStep::make(net::Network& network,
                                                       const net::LinearSystem& system,
                                                       int threads) {
  if (threads != 1 || network.nodeCount() == 0) return nullptr;
  Bank* bank = nullptr;
  for (const auto& e : network.elements()) {
    if (auto* b = dynamic_cast<Bank*>(e.get())) {
      if (bank) return nullptr;  // one bank only
      bank = b;
    }
  }
  if (!bank || bank->size() < 1 || bank->size() > kSmallNetworkMaxInverters) return nullptr;
  std::unique_ptr<SmallNetworkStep> s(new SmallNetworkStep(network, system, *bank));
  for (int k = 0; k < bank->size(); ++k) {
    const Bank::Unit& u = bank->units_[k];
    const Bank::Hot& h = bank->hot_[k];
    const bool avg = u.fidelity != Fidelity::kSwitching;
    // (InverterBank::layOutLanes' bridge modes: averaged whatever the controller.)
    if (u.ideal || (u.pwm && !avg) || h.dead_steps != 0) return nullptr;
    if (u.has_coupling && !u.eliminated) return nullptr;
    const bool dyn = u.has_coupling && !u.coupling_algebraic;
    const int kind = (avg ? 3 : 0) + (u.eliminated ? (dyn ? 2 : 1) : 0);
    s->kind_.push_back(static_cast<Kind>(kind));
  }
  bool seen_bank = false;
  for (const auto& e : network.elements()) {
    if (e.get() == bank) {
      seen_bank = true;
      continue;
    }
    (seen_bank ? s->after_ : s->before_).push_back(e.get());
    (e->chunkedUpdate() ? s->chunked_ : s->serial_).push_back(e.get());
  }
  return s;
}

// InverterBank::beginRun<kMode> for inverter k, kMode kHysteresis or kAveraged, no dead time
// (the criterion).
template <InverterBank::BridgeMode kMode>
[[gnu::always_inline]] inline void SmallNetworkStep::begin(int k, double t0, double t1) {
  static_assert(kMode == Bank::BridgeMode::kHysteresis || kMode == Bank::BridgeMode::kAveraged);
  constexpr bool switching = kMode == Bank::BridgeMode::kHysteresis;
  Bank& bk = bank_;
  double* const* L = bk.lp_.data();
  Bank::Hot& h = bk.hot_[k];
  if (h.vdc_ramp && !h.dc_capacitor) h.dc.v_dc_V = bk.dcSourceAt(h, t0);
  const double v_dc = h.dc.v_dc_V;
  if (h.ref_changed || h.steps_since_exact >= Bank::kExactAngleEvery) [[unlikely]] {
    const double th = angle(bk.cold_[k].ref, t0);
    h.ref_sn = std::sin(th);
    h.ref_cs = std::cos(th);
    h.ref_changed = false;
    h.steps_since_exact = 0;
  }
  ++h.steps_since_exact;
  {
    const bool sample = h.to_sample == 0;
    h.to_sample = (sample ? h.steps_per_sample : h.to_sample) - 1;
    const bool latch = h.to_latch == 0;
    h.to_latch = (latch ? h.steps_per_half_carrier : h.to_latch) - 1;
    if (sample) {  // the bank's kernel pair (the same bits, the ISA it runs elsewhere)
      if (bk.isa_ == LaneIsa::kAvx2)
        bk.sampleAndControlAvx2(k, t0);
      else
        bk.sampleAndControl(k, t0);
    }
  }
  Bank::rotateReference(h, L[Bank::kLudEnd], k);
  const int l0 = 3 * k;

  const double* command = L[Bank::kLcommand];
  const double* i_f_lane = L[Bank::kLiF];
  const double* u_o = L[Bank::kLuO];
  double* last_sign = L[Bank::kLlastSign];
  double* bridge = L[Bank::kLbridge];
  double* emf = L[Bank::kLemf];
  std::int64_t* transitions = bk.transitions_.data();
  const CurrentLimitCoeffs limit = h.limit;
  const bool limiting = limit.i_peak_A > 0.0;
  bool any_limited = false;
  for (int j = 0; j < 3; ++j) {
    const int l = l0 + j;
    const double cmd = command[l], i_f = i_f_lane[l];
    const double br = switching ? cmd : std::clamp(cmd, -1.0, 1.0);
    const double limited = limitBridge(limit, br, i_f, u_o[l], v_dc, switching);
    const std::int64_t before = transitions[l];
    if constexpr (switching) {
      const double sg = sign(limited);
      transitions[l] += sg * last_sign[l] < 0.0 ? 1 : 0;
      last_sign[l] = sg;
    }
    if (limiting) {
      const bool overrode = limited != br;
      if (overrode || bk.limited_prev_[l] != 0)
        bk.limiter_transitions_[l] += transitions[l] - before;
      bk.limited_prev_[l] = overrode ? 1 : 0;
      any_limited = any_limited || overrode;
    }
    bridge[l] = limited;
    emf[l] = limited * v_dc;
  }
  if (any_limited) ++bk.limited_steps_[k];
}

// InverterBank::historyLane<kTrap = true, kIdeal = false, kDynCpl, kElim> over inverter k's lanes
// (the lane arrays never overlap: __restrict lets the loads stay in registers across the
// stores).
template <bool kDynCpl, bool kElim>
[[gnu::always_inline]] inline void SmallNetworkStep::history(int k) {
  double* const* L = bank_.lp_.data();
  const int l0 = 3 * k;
  const double* __restrict y_f = L[Bank::kCyF] + l0;
  const double* __restrict emf = L[Bank::kLemf] + l0;
  const double* __restrict u_o = L[Bank::kLuO] + l0;
  const double* __restrict k_f = L[Bank::kCkFtrap] + l0;
  const double* __restrict i_f = L[Bank::kLiF] + l0;
  const double* __restrict u_c = L[Bank::kLuC] + l0;
  const double* __restrict a_c = L[Bank::kCaC] + l0;
  const double* __restrict i_c = L[Bank::kLiC] + l0;
  const double* __restrict y_cpl = L[Bank::kCyCpl] + l0;
  const double* __restrict u_bus = L[Bank::kLuBus] + l0;
  const double* __restrict k_cpl = L[Bank::kCkCplTrap] + l0;
  const double* __restrict i_cpl = L[Bank::kLiCpl] + l0;
  const double* __restrict g_c = L[Bank::kCgC] + l0;
  const double* __restrict c_in = L[Bank::kCcIn] + l0;
  double* __restrict j_f_out = L[Bank::kLjF] + l0;
  double* __restrict q_c_out = L[Bank::kLqC] + l0;
  double* __restrict j_cpl_out = L[Bank::kLjCpl] + l0;
  double* __restrict i_node_out = L[Bank::kLiNode] + l0;
  double* __restrict j_inject_out = L[Bank::kLjInject] + l0;
  for (int i = 0; i < 3; ++i) {
    const double j_f = y_f[i] * (2.0 * emf[i] - u_o[i]) + k_f[i] * i_f[i];
    const double q_c = u_c[i] + a_c[i] * i_c[i];
    double j_cpl = 0.0;
    if constexpr (kDynCpl) j_cpl = y_cpl[i] * (u_o[i] - u_bus[i]) + k_cpl[i] * i_cpl[i];
    const double i_node = j_f + g_c[i] * q_c - j_cpl - 0.0;
    j_f_out[i] = j_f;
    q_c_out[i] = q_c;
    j_cpl_out[i] = j_cpl;
    i_node_out[i] = i_node;
    j_inject_out[i] = kElim ? j_cpl + c_in[i] * i_node : i_node;
  }
}

// InverterBank::updateLane<kTrap = true, kIdeal = false, kElim, kCpl = kElim> over inverter k's
// lanes (a coupling that is not eliminated never qualifies).
template <bool kElim>
[[gnu::always_inline]] inline void SmallNetworkStep::updateLanes(int k, const double* v) {
  double* const* L = bank_.lp_.data();
  const int l0 = 3 * k;
  const int* node = (kElim ? bank_.node_bus_lane_.data() : bank_.node_f_lane_.data()) + l0;
  const double* __restrict i_node = L[Bank::kLiNode] + l0;
  const double* __restrict y_cpl = L[Bank::kCyCpl] + l0;
  const double* __restrict inv_y_ff = L[Bank::kCinvYff] + l0;
  const double* __restrict bridge = L[Bank::kLbridge] + l0;
  const double* __restrict j_f = L[Bank::kLjF] + l0;
  const double* __restrict y_f = L[Bank::kCyF] + l0;
  const double* __restrict g_c = L[Bank::kCgC] + l0;
  const double* __restrict q_c = L[Bank::kLqC] + l0;
  const double* __restrict a_c = L[Bank::kCaC] + l0;
  const double* __restrict j_cpl = L[Bank::kLjCpl] + l0;
  const double* __restrict ud_end = L[Bank::kLudEnd] + l0;
  double* __restrict u_c = L[Bank::kLuC] + l0;
  double* __restrict u_bus = L[Bank::kLuBus] + l0;
  double* __restrict i_cpl = L[Bank::kLiCpl] + l0;
  double* __restrict pf0 = L[Bank::kLpf0] + l0;
  double* __restrict pf1 = L[Bank::kLpf1] + l0;
  double* __restrict i_f = L[Bank::kLiF] + l0;
  double* __restrict i_c = L[Bank::kLiC] + l0;
  double* __restrict u_o = L[Bank::kLuO] + l0;
  double* __restrict i_o = L[Bank::kLiO] + l0;
  double* __restrict e = L[Bank::kLe] + l0;
  for (int i = 0; i < 3; ++i) {
    const double vb = kElim ? v[node[i]] : 0.0;
    const double u1 = kElim ? (i_node[i] + y_cpl[i] * vb) * inv_y_ff[i] : v[node[i]];
    const double i_f0 = i_f[i], br = bridge[i];
    const double i_f1 = j_f[i] - y_f[i] * u1;
    const double i_c1 = g_c[i] * (u1 - q_c[i]);
    u_c[i] += a_c[i] * (i_c[i] + i_c1);
    if constexpr (kElim) {
      u_bus[i] = vb;
      i_cpl[i] = y_cpl[i] * (u1 - vb) + j_cpl[i];
    } else {
      u_bus[i] = u1;
    }
    pf0[i] = br * i_f0;
    pf1[i] = br * i_f1;
    i_f[i] = i_f1;
    i_c[i] = i_c1;
    u_o[i] = u1;
    i_o[i] = i_f1 - i_c1;
    e[i] = u1 - ud_end[i];
  }
}

// InverterBank::updateInverters for inverter k: the dc link and the instantaneous powers.
[[gnu::always_inline]] inline void SmallNetworkStep::dcAndPowers(int k,
                                                                 const net::StepContext& step) {
  constexpr double kInvSqrt3 = 0.5773502691896258;  // inverter_bank.cpp's
  Bank& bk = bank_;
  double* const* L = bk.lp_.data();
  Bank::Hot& h = bk.hot_[k];
  const int l0 = 3 * k;
  const double* pf0 = L[Bank::kLpf0] + l0;
  const double* pf1 = L[Bank::kLpf1] + l0;
  const double i_dc0 = ((0.0 + pf0[0]) + pf0[1]) + pf0[2];
  const double i_dc1 = ((0.0 + pf1[0]) + pf1[1]) + pf1[2];
  if (h.dc_capacitor) {
    inv::step(bk.units_[k].dc, h.dc, step.h_s, bk.dcSourceAt(h, step.t1_s), i_dc0, i_dc1);
  } else {
    if (h.vdc_ramp) h.dc.v_dc_V = bk.dcSourceAt(h, step.t1_s);
    h.dc.i_dc_A = i_dc1;
  }
  const double* uo = L[Bank::kLuO] + l0;
  const double* io = L[Bank::kLiO] + l0;
  h.p = uo[0] * io[0] + uo[1] * io[1] + uo[2] * io[2];
  h.q = kInvSqrt3 * ((uo[1] - uo[2]) * io[0] + (uo[2] - uo[0]) * io[1] + (uo[0] - uo[1]) * io[2]);
}

std::ptrdiff_t SmallNetworkStep::step(const net::StepContext& ctx, double* x, const double* limit) {
  Bank& bk = bank_;
  bk.ensureLanes();
  const double t0 = ctx.t0_s, t1 = ctx.t1_s;
  const int n = bk.size();
  // Every element's beginStep in element order (the bank's: bridge and history per inverter).
  for (net::Element* e : before_) e->beginStep(ctx, x);
  for (int k = 0; k < n; ++k) {
    switch (kind_[k]) {
      case kHystPlain:
        begin<Bank::BridgeMode::kHysteresis>(k, t0, t1);
        history<false, false>(k);
        break;
      case kHystElim:
        begin<Bank::BridgeMode::kHysteresis>(k, t0, t1);
        history<false, true>(k);
        break;
      case kHystElimDyn:
        begin<Bank::BridgeMode::kHysteresis>(k, t0, t1);
        history<true, true>(k);
        break;
      case kAvgPlain:
        begin<Bank::BridgeMode::kAveraged>(k, t0, t1);
        history<false, false>(k);
        break;
      case kAvgElim:
        begin<Bank::BridgeMode::kAveraged>(k, t0, t1);
        history<false, true>(k);
        break;
      case kAvgElimDyn:
        begin<Bank::BridgeMode::kAveraged>(k, t0, t1);
        history<true, true>(k);
        break;
    }
  }
  for (net::Element* e : after_) e->beginStep(ctx, x);

  // The rhs, in element order; the bank's terms per node in term order (InverterBank::stampRhs).
  std::fill(x, x + nodes_, 0.0);
  for (net::Element* e : before_) e->stampRhs(ctx, x);
  {
    const int slots = static_cast<int>(bk.rhs_node_.size());
    const double* base = bk.lanes_.data();
    const int* begin = bk.rhs_begin_.data();
    const std::size_t* term = bk.rhs_term_.data();
    for (int i = 0; i < slots; ++i) {
      double acc = base[term[begin[i]]];
      for (int t = begin[i] + 1; t < begin[i + 1]; ++t) acc += base[term[t]];
      x[bk.rhs_node_[i]] += acc;
    }
  }
  for (net::Element* e : after_) e->stampRhs(ctx, x);

  // KluSolver::solveSingletons on a diagonal system, row for row.
  const net::KluSolver::SingletonRow* r = system_.solver().singletonRows();
  for (int k = nodes_ - 1; k >= 0; --k) {
    double acc = x[r[k].p] * r[k].rs_inv;
    acc -= 0.0 * acc;
    x[r[k].q] = acc * r[k].ud_inv;
  }
  for (int m = 0; m < nodes_; ++m)
    if (!(std::abs(x[m]) <= limit[m])) [[unlikely]]
      return m;

  for (net::Element* e : serial_) e->update(ctx, x);
  for (net::Element* e : chunked_) e->updateChunk(ctx, x, 0, 1);
  for (int k = 0; k < n; ++k) {
    const Kind kd = kind_[k];
    if (kd == kHystPlain || kd == kAvgPlain)
      updateLanes<false>(k, x);
    else
      updateLanes<true>(k, x);
    dcAndPowers(k, ctx);
  }
  return -1;
}

}  // namespace mg::inv
