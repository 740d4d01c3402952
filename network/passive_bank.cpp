#include "network/passive_bank.h"

#include <algorithm>
#include <bit>
#include <cstdint>
#include <functional>
#include <iterator>

#include "core/error.h"
#include "network/companion.h"

namespace mg::net {

namespace {

// y = A x for a row-major 3x3 A.
inline void mul3(const double* a, const double* x, double* y) {
  y[0] = a[0] * x[0] + a[1] * x[1] + a[2] * x[2];
  y[1] = a[3] * x[0] + a[4] * x[1] + a[5] * x[2];
  y[2] = a[6] * x[0] + a[7] * x[1] + a[8] * x[2];
}

inline double dot3(const double* a, const double* b) {
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

void copy3(const Eigen::Matrix3d& m, double* out) {
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) out[3 * r + c] = m(r, c);
}

void stamp3(MatrixStamper& g, const std::array<NodeId, 3>& f, const std::array<NodeId, 3>& t,
            const double* y) {
  // The order of MatrixStamper::admittance<3>, so the pattern and sums are those of RlBranch<3>.
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) {
      const double x = y[3 * r + c];
      g.add(f[r], f[c], x);
      g.add(t[r], t[c], x);
      g.add(f[r], t[c], -x);
      g.add(t[r], f[c], -x);
    }
  }
}

inline void scatter3(double* rhs, const std::array<NodeId, 3>& f, const std::array<NodeId, 3>& t,
                     const double* j) {
  for (int k = 0; k < 3; ++k) {
    inject(rhs, f[k], -j[k]);
    inject(rhs, t[k], j[k]);
  }
}

// The companion of one series R-L (R >= 0, L >= 0, not both 0) at the step dt (companion.h).
companion::RlConstants rlCompanion(double r_ohm, double l_H, double dt_s) {
  MG_ASSERT(r_ohm >= 0.0 && l_H >= 0.0 && (r_ohm > 0.0 || l_H > 0.0));
  return companion::rlConstants(r_ohm, l_H, dt_s);
}

}  // namespace

Eigen::Matrix3d sequenceToPhase(double positive, double zero) {
  const double self = (2.0 * positive + zero) / 3.0;
  const double mutual = (zero - positive) / 3.0;
  Eigen::Matrix3d m;
  m.setConstant(mutual);
  m.diagonal().setConstant(self);
  return m;
}

PassiveBank::Item PassiveBank::addRl(NodeId f, NodeId t, double r_ohm, double l_H) {
  const companion::RlConstants c = rlCompanion(r_ohm, l_H, dt_s_);
  Item item;
  if (l_H == 0.0) {
    item = {Kind::kResistor, static_cast<int>(r_g_.size())};
    r_f_.push_back(f);
    r_t_.push_back(t);
    r_g_.push_back(c.y);
    r_v_.push_back(0.0);
    r_i_.push_back(0.0);
  } else {
    item = {Kind::kRl, static_cast<int>(rl_y_.size())};
    rl_f_.push_back(f);
    rl_t_.push_back(t);
    rl_y_.push_back(c.y);
    rl_k_trap_.push_back(c.k_trap);
    rl_k_be_.push_back(c.k_be);
    rl_l_.push_back(l_H);
    rl_r_.push_back(r_ohm);
    rl_v_.push_back(0.0);
    rl_i_.push_back(0.0);
    rl_j_.push_back(0.0);
  }
  order_.push_back(item);
  kinds_ |= bit(item.kind);
  return item;
}

PassiveBank::Item PassiveBank::addCapacitor(NodeId f, NodeId t, double c_F) {
  MG_ASSERT(c_F > 0.0);
  const Item item{Kind::kCapacitor, static_cast<int>(c_gc_.size())};
  c_f_.push_back(f);
  c_t_.push_back(t);
  c_gc_.push_back(capacitorConductance(c_F, dt_s_));
  c_c_.push_back(c_F);
  c_v_.push_back(0.0);
  c_i_.push_back(0.0);
  c_j_.push_back(0.0);
  order_.push_back(item);
  kinds_ |= bit(item.kind);
  return item;
}

PassiveBank::Item PassiveBank::addRl3(const std::array<NodeId, 3>& f,
                                      const std::array<NodeId, 3>& t, double r1_ohm, double l1_H,
                                      double r0_ohm, double l0_H) {
  // The companion of each sequence; the phase-domain matrices are functions of one symmetric
  // circulant matrix, so Y (2L/dt - R) in the phases is the product of the sequence values.
  const companion::RlConstants c1 = rlCompanion(r1_ohm, l1_H, dt_s_),
                               c0 = rlCompanion(r0_ohm, l0_H, dt_s_);
  Rl3 b{};
  b.f = f;
  b.t = t;
  copy3(sequenceToPhase(c1.y, c0.y), b.y);
  copy3(sequenceToPhase(c1.k_trap, c0.k_trap), b.k_trap);
  copy3(sequenceToPhase(c1.k_be, c0.k_be), b.k_be);
  copy3(sequenceToPhase(l1_H, l0_H), b.l);
  b.algebraic = l1_H == 0.0 && l0_H == 0.0;
  b.r1 = r1_ohm;
  b.l1 = l1_H;
  b.r0 = r0_ohm;
  b.l0 = l0_H;
  b.i = rl3_current_.emplace_back(std::array<double, 3>{0.0, 0.0, 0.0}).data();
  const Item item{Kind::kRl3, static_cast<int>(rl3_.size())};
  rl3_.push_back(b);
  order_.push_back(item);
  kinds_ |= bit(item.kind);
  return item;
}

PassiveBank::Item PassiveBank::addCapacitor3(const std::array<NodeId, 3>& f,
                                             const std::array<NodeId, 3>& t,
                                             const Eigen::Matrix3d& c_F) {
  C3 b{};
  b.f = f;
  b.t = t;
  copy3(c_F, b.c);
  for (int k = 0; k < 9; ++k) b.gc[k] = companion::capacitorConductance(b.c[k], dt_s_);
  b.shunt = t[0] == kGround && t[1] == kGround && t[2] == kGround;
  const Item item{Kind::kCapacitor3, static_cast<int>(c3_.size())};
  c3_.push_back(b);
  order_.push_back(item);
  kinds_ |= bit(item.kind);
  return item;
}

LineProbe PassiveBank::probe(Item rl3) const {
  MG_ASSERT(rl3.kind == Kind::kRl3 && rl3.index >= 0 && rl3.index < static_cast<int>(rl3_.size()));
  return LineProbe(rl3_[rl3.index].i);
}

void PassiveBank::stampMatrix(MatrixStamper& g) const {
  if (rhs_items_ != order_.size()) layOutRhsAhead();  // every item is added by now
  for (const Item& it : order_) {
    const int n = it.index;
    switch (it.kind) {
      case Kind::kResistor:
        g.conductance(r_f_[n], r_t_[n], r_g_[n]);
        break;
      case Kind::kRl:
        g.conductance(rl_f_[n], rl_t_[n], rl_y_[n]);
        break;
      case Kind::kCapacitor:
        g.conductance(c_f_[n], c_t_[n], c_gc_[n]);
        break;
      case Kind::kRl3:
        stamp3(g, rl3_[n].f, rl3_[n].t, rl3_[n].y);
        break;
      case Kind::kCapacitor3:
        stamp3(g, c3_[n].f, c3_[n].t, c3_[n].gc);
        break;
    }
  }
}

namespace {

using CMat3 = Eigen::Matrix<Complex, 3, 3>;
using CVec3 = Eigen::Matrix<Complex, 3, 1>;

// The phasor admittance of a coupled three-phase R-L item, from its sequences (as addRl3).
CMat3 rl3Phasor(double r1, double l1, double r0, double l0, double w) {
  const Complex y1 = 1.0 / Complex(r1, w * l1), y0 = 1.0 / Complex(r0, w * l0);
  CMat3 m;
  m.setConstant((y0 - y1) / 3.0);
  m.diagonal().setConstant((2.0 * y1 + y0) / 3.0);
  return m;
}

CMat3 c3Phasor(const double* c, double w) {
  CMat3 m;
  for (int r = 0; r < 3; ++r)
    for (int k = 0; k < 3; ++k) m(r, k) = Complex(0.0, w * c[3 * r + k]);
  return m;
}

CVec3 across(const PhasorSolution& s, const std::array<NodeId, 3>& f,
             const std::array<NodeId, 3>& t) {
  return {s.at(f[0]) - s.at(t[0]), s.at(f[1]) - s.at(t[1]), s.at(f[2]) - s.at(t[2])};
}

}  // namespace

void PassiveBank::stampPhasor(PhasorStamper& y, const PhasorSolution& at) const {
  const double w = at.omega_eff_rad_s;
  for (const Item& it : order_) {
    const int n = it.index;
    switch (it.kind) {
      case Kind::kResistor:
        y.admittance(r_f_[n], r_t_[n], Complex(r_g_[n]));
        break;
      case Kind::kRl:
        y.admittance(rl_f_[n], rl_t_[n], 1.0 / Complex(rl_r_[n], w * rl_l_[n]));
        break;
      case Kind::kCapacitor:
        y.admittance(c_f_[n], c_t_[n], Complex(0.0, w * c_c_[n]));
        break;
      case Kind::kRl3: {
        const Rl3& b = rl3_[n];
        y.admittance<3>(b.f.data(), b.t.data(), rl3Phasor(b.r1, b.l1, b.r0, b.l0, w));
        break;
      }
      case Kind::kCapacitor3:
        y.admittance<3>(c3_[n].f.data(), c3_[n].t.data(), c3Phasor(c3_[n].c, w));
        break;
    }
  }
}

// Each item's voltage and current at t0 and the trapezoidal history of the next interval, the
// arithmetic of updateSlice.
void PassiveBank::setSteadyState(const PhasorSolution& s) {
  ahead_valid_ = false;
  const double w = s.omega_eff_rad_s;
  for (std::size_t n = 0; n < r_g_.size(); ++n) {
    r_v_[n] = s.voltage(r_f_[n]) - s.voltage(r_t_[n]);
    r_i_[n] = r_g_[n] * r_v_[n];
  }
  for (std::size_t n = 0; n < rl_y_.size(); ++n) {
    const Complex u = s.at(rl_f_[n]) - s.at(rl_t_[n]);
    rl_v_[n] = s.instant(u);
    rl_i_[n] = s.instant(u / Complex(rl_r_[n], w * rl_l_[n]));
    rl_j_[n] = companion::rlTrapHistoryOf(rl_y_[n], rl_k_trap_[n], rl_v_[n], rl_i_[n]);
  }
  for (std::size_t n = 0; n < c_gc_.size(); ++n) {
    const Complex u = s.at(c_f_[n]) - s.at(c_t_[n]);
    c_v_[n] = s.instant(u);
    c_i_[n] = s.instant(Complex(0.0, w * c_c_[n]) * u);
    c_j_[n] = companion::cTrapHistoryOf(c_gc_[n], c_v_[n], c_i_[n]);
  }
  for (Rl3& b : rl3_) {
    const CVec3 u = across(s, b.f, b.t);
    const CVec3 i = rl3Phasor(b.r1, b.l1, b.r0, b.l0, w) * u;
    double yu[3];
    for (int k = 0; k < 3; ++k) {
      b.v[k] = s.instant(u[k]);
      b.i[k] = s.instant(i[k]);
    }
    mul3(b.y, b.v, yu);
    double ki[3];
    mul3(b.k_trap, b.i, ki);
    for (int k = 0; k < 3; ++k) b.j[k] = b.algebraic ? 0.0 : companion::rlTrapHistory(yu[k], ki[k]);
  }
  for (C3& b : c3_) {
    const CVec3 u = across(s, b.f, b.t);
    const CVec3 i = c3Phasor(b.c, w) * u;
    for (int k = 0; k < 3; ++k) {
      b.v[k] = s.instant(u[k]);
      b.i[k] = s.instant(i[k]);
    }
    double gu[3];
    mul3(b.gc, b.v, gu);
    for (int k = 0; k < 3; ++k) b.j[k] = companion::cTrapHistory(gu[k], b.i[k]);
  }
}

// rhs[f] -= J, rhs[t] += J for every item with history, in item order by kind.
void PassiveBank::scatterHistory(double* rhs) const {
  const unsigned kinds = kinds_;
  // Resistors have no history.
  if (kinds & bit(Kind::kRl)) {
    for (std::size_t n = 0; n < rl_j_.size(); ++n) {
      inject(rhs, rl_f_[n], -rl_j_[n]);
      inject(rhs, rl_t_[n], rl_j_[n]);
    }
  }
  if (kinds & bit(Kind::kCapacitor)) {
    for (std::size_t n = 0; n < c_j_.size(); ++n) {
      inject(rhs, c_f_[n], -c_j_[n]);
      inject(rhs, c_t_[n], c_j_[n]);
    }
  }
  if (kinds & bit(Kind::kRl3)) {
    for (const Rl3& b : rl3_)
      if (!b.algebraic) scatter3(rhs, b.f, b.t, b.j);
  }
  if (kinds & bit(Kind::kCapacitor3)) {
    for (const C3& b : c3_) {
      if (b.shunt) {
        for (int k = 0; k < 3; ++k) inject(rhs, b.f[k], -b.j[k]);
      } else {
        scatter3(rhs, b.f, b.t, b.j);
      }
    }
  }
}

// The nodes scatterHistory writes (ascending) and the buffer they are summed into ahead.
void PassiveBank::layOutRhsAhead() const {
  std::vector<NodeId> reached;
  auto reach = [&](NodeId n) {
    if (n >= 0) reached.push_back(n);
  };
  for (std::size_t n = 0; n < rl_j_.size(); ++n) reach(rl_f_[n]), reach(rl_t_[n]);
  for (std::size_t n = 0; n < c_j_.size(); ++n) reach(c_f_[n]), reach(c_t_[n]);
  for (const Rl3& b : rl3_)
    for (int k = 0; k < 3 && !b.algebraic; ++k) reach(b.f[k]), reach(b.t[k]);
  for (const C3& b : c3_)
    for (int k = 0; k < 3; ++k) reach(b.f[k]), reach(b.shunt ? kGround : b.t[k]);
  std::sort(reached.begin(), reached.end());
  reached.erase(std::unique(reached.begin(), reached.end()), reached.end());
  rhs_nodes_ = std::move(reached);
  rhs_ahead_.assign(rhs_nodes_.empty() ? 0 : static_cast<std::size_t>(rhs_nodes_.back()) + 1, 0.0);
  rhs_items_ = order_.size();
}

// The next interval's scatter summed from +0.0 on the updating thread (update()).
void PassiveBank::sumRhsAhead() {
  if (rhs_items_ != order_.size()) {  // an item added after stampMatrix laid them out
    ahead_valid_ = false;
    return;
  }
  double* ahead = rhs_ahead_.data();
  for (NodeId n : rhs_nodes_) ahead[n] = 0.0;
  scatterHistory(ahead);
  ahead_valid_ = true;
}

void PassiveBank::stampRhs(const StepContext& step, double* rhs) {
  if (step.method == Integration::kBackwardEuler) {
    // A damping half step (rare): the history from the state alone.
    companion::beHistoryRl(rlItems(), 0, rl_j_.size());
    companion::beHistoryC(cItems(), 0, c_j_.size());
    for (Rl3& b : rl3_) companion::beHistoryRl3(b.k_be, b.algebraic, b.i, b.j);
    for (C3& b : c3_) companion::beHistoryC3(b.gc, b.v, b.j);
    ahead_valid_ = false;
  }
  if (ahead_valid_) {
    // Summed ahead from +0.0: the same sums as the scatter where every node it reaches still
    // holds +0.0 (the bank stamps first; -0.0 would not do: -0.0 + -0.0 is -0.0).
    bool zero = true;
    for (NodeId n : rhs_nodes_) zero = zero && std::bit_cast<std::uint64_t>(rhs[n]) == 0;
    if (zero) {
      for (NodeId n : rhs_nodes_) rhs[n] = rhs_ahead_[static_cast<std::size_t>(n)];
      ++ahead_stamps_;
      return;
    }
    ahead_enabled_ = false;  // another element stamps first: scatter from now on
    ahead_valid_ = false;
  }
  scatterHistory(rhs);
}

int PassiveBank::chunkWriting(const double* p, int chunks) const {
  const std::less_equal<const void*> le;
  const std::less<const void*> lt;
  // The chunk of item k of n (updateSlice's slices), or -1.
  auto chunkOf = [&](std::size_t k, std::size_t n) {
    for (int c = 0; c < chunks; ++c)
      if (k < n * static_cast<std::size_t>(c + 1) / static_cast<std::size_t>(chunks)) return c;
    return chunks - 1;
  };
  // p within the items of v (any element type, one item each): its item's chunk.
  auto in = [&](const auto& v) {
    if (v.empty()) return -1;
    const auto* b = reinterpret_cast<const char*>(v.data());
    const auto* q = reinterpret_cast<const char*>(p);
    const std::size_t size = sizeof(v[0]);
    if (!le(b, q) || !lt(q, b + v.size() * size)) return -1;
    return chunkOf(static_cast<std::size_t>(q - b) / size, v.size());
  };
  for (const auto* v : {&r_g_, &r_v_, &r_i_, &rl_y_, &rl_k_trap_, &rl_k_be_, &rl_l_, &rl_r_, &rl_v_,
                        &rl_i_, &rl_j_, &c_gc_, &c_c_, &c_v_, &c_i_, &c_j_})
    if (const int c = in(*v); c >= 0) return c;
  if (const int c = in(rl3_); c >= 0) return c;
  if (const int c = in(c3_); c >= 0) return c;
  // The three-phase R-L currents (rl3_current_, a deque: not one block), by address.
  if (rl3_by_address_.size() != rl3_.size()) {
    rl3_by_address_.clear();
    for (std::size_t k = 0; k < rl3_.size(); ++k) rl3_by_address_.emplace_back(rl3_[k].i, k);
    std::sort(rl3_by_address_.begin(), rl3_by_address_.end(),
              [&](const auto& a, const auto& b) { return lt(a.first, b.first); });
  }
  // The last item starting at or before p.
  const auto it = std::upper_bound(rl3_by_address_.begin(), rl3_by_address_.end(), p,
                                   [&](const double* q, const auto& e) { return lt(q, e.first); });
  if (it != rl3_by_address_.begin() && lt(p, std::prev(it)->first + 3))
    return chunkOf(std::prev(it)->second, rl3_.size());
  return kNotMine;
}

void PassiveBank::updateSlice(int c, int threads, const double* v) {
  // (No integer division when there is one chunk: a 64-bit divide costs ~40 cycles, more than
  // the update of a small network's few items.)
  auto slice = [&](std::size_t n) {
    if (threads == 1) return std::pair<std::size_t, std::size_t>{0, n};
    const auto t = static_cast<std::size_t>(threads), k = static_cast<std::size_t>(c);
    return std::pair<std::size_t, std::size_t>{n * k / t, n * (k + 1) / t};
  };
  const unsigned kinds = kinds_;
  if (kinds & bit(Kind::kResistor)) {
    const auto [b, e] = slice(r_g_.size());
    companion::updateResistors({r_f_.data(), r_t_.data(), r_g_.data(), r_v_.data(), r_i_.data()}, b,
                               e, v);
  }
  if (kinds & bit(Kind::kRl)) {
    const auto [b, e] = slice(rl_y_.size());
    companion::updateRl(rlItems(), b, e, v);
  }
  if (kinds & bit(Kind::kCapacitor)) {
    const auto [b, e] = slice(c_gc_.size());
    companion::updateC(cItems(), b, e, v);
  }
  if (kinds & bit(Kind::kRl3)) {
    const auto [b, e] = slice(rl3_.size());
    for (std::size_t n = b; n < e; ++n) {
      Rl3& x = rl3_[n];
      companion::updateRl3(x.f.data(), x.t.data(), x.y, x.k_trap, x.algebraic, v, x.v, x.i, x.j);
    }
  }
  if (kinds & bit(Kind::kCapacitor3)) {
    const auto [b, e] = slice(c3_.size());
    for (std::size_t n = b; n < e; ++n) {
      C3& x = c3_[n];
      companion::updateC3(x.f.data(), x.t.data(), x.shunt, x.gc, v, x.v, x.i, x.j);
    }
  }
}

void PassiveBank::update(const StepContext& step, const double* v) {
  const int threads = step.executor != nullptr ? step.executor->threads() : 1;
  if (threads == 1 || size() < parallel_items_) {
    updateSlice(0, 1, v);
    // Ahead only where it moves work off the serial part: beside other threads' chunks that
    // were balanced for it (a fused phase; in an unfused update it only lengthens chunk 0).
    if (step.phase_chunks > 1 && ahead_enabled_)
      sumRhsAhead();
    else
      ahead_valid_ = false;
    return;
  }
  ahead_valid_ = false;
  step.executor->parallelFor(threads, [&](int b, int e) {
    for (int c = b; c < e; ++c) updateSlice(c, threads, v);
  });
}

double PassiveBank::storedEnergy() const {
  double w = 0.0;
  for (std::size_t n = 0; n < rl_i_.size(); ++n) w += 0.5 * rl_i_[n] * (rl_l_[n] * rl_i_[n]);
  for (std::size_t n = 0; n < c_v_.size(); ++n) w += 0.5 * c_v_[n] * (c_c_[n] * c_v_[n]);
  for (const Rl3& b : rl3_) {
    double li[3];
    mul3(b.l, b.i, li);
    w += 0.5 * dot3(b.i, li);
  }
  for (const C3& b : c3_) {
    double cv[3];
    mul3(b.c, b.v, cv);
    w += 0.5 * dot3(b.v, cv);
  }
  return w;
}

int PassiveBank::count(Kind k) const {
  switch (k) {
    case Kind::kResistor:
      return static_cast<int>(r_g_.size());
    case Kind::kRl:
      return static_cast<int>(rl_y_.size());
    case Kind::kCapacitor:
      return static_cast<int>(c_gc_.size());
    case Kind::kRl3:
      return static_cast<int>(rl3_.size());
    case Kind::kCapacitor3:
      return static_cast<int>(c3_.size());
  }
  return 0;
}

double PassiveBank::current(Item item, int k) const {
  const int n = item.index;
  switch (item.kind) {
    case Kind::kResistor:
      return r_i_[n];
    case Kind::kRl:
      return rl_i_[n];
    case Kind::kCapacitor:
      return c_i_[n];
    case Kind::kRl3:
      return rl3_[n].i[k];
    case Kind::kCapacitor3:
      return c3_[n].i[k];
  }
  return 0.0;
}

double PassiveBank::voltage(Item item, int k) const {
  const int n = item.index;
  switch (item.kind) {
    case Kind::kResistor:
      return r_v_[n];
    case Kind::kRl:
      return rl_v_[n];
    case Kind::kCapacitor:
      return c_v_[n];
    case Kind::kRl3:
      return rl3_[n].v[k];
    case Kind::kCapacitor3:
      return c3_[n].v[k];
  }
  return 0.0;
}

}  // namespace mg::net

namespace mg::net {

// Every item's branch voltage, current and history term, kind by kind in insertion order.
void PassiveBank::saveState(StateWriter& w) const {
  for (const auto* a : {&r_v_, &r_i_, &rl_v_, &rl_i_, &rl_j_, &c_v_, &c_i_, &c_j_}) w.f64s(*a);
  w.i64(static_cast<std::int64_t>(rl3_.size()));
  for (const Rl3& x : rl3_) {
    for (int k = 0; k < 3; ++k) {
      w.f64(x.v[k]);
      w.f64(x.j[k]);
      w.f64(x.i[k]);
    }
  }
  w.i64(static_cast<std::int64_t>(c3_.size()));
  for (const C3& x : c3_) {
    for (int k = 0; k < 3; ++k) {
      w.f64(x.v[k]);
      w.f64(x.i[k]);
      w.f64(x.j[k]);
    }
  }
}

void PassiveBank::restoreState(StateReader& r) {
  ahead_valid_ = false;
  for (auto* a : {&r_v_, &r_i_, &rl_v_, &rl_i_, &rl_j_, &c_v_, &c_i_, &c_j_}) r.f64s(*a);
  r.expect(rl3_.size(), "three-phase R-L items");
  for (Rl3& x : rl3_) {
    for (int k = 0; k < 3; ++k) {
      x.v[k] = r.f64();
      x.j[k] = r.f64();
      x.i[k] = r.f64();
    }
  }
  r.expect(c3_.size(), "three-phase capacitances");
  for (C3& x : c3_) {
    for (int k = 0; k < 3; ++k) {
      x.v[k] = r.f64();
      x.i[k] = r.f64();
      x.j[k] = r.f64();
    }
  }
}

}  // namespace mg::net
