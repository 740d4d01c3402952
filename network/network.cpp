#include "network/network.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <set>

#include "core/error.h"

namespace mg::net {

namespace {
constexpr double kTwoPi = 2.0 * std::numbers::pi;

int phaseIndex(char c) {
  switch (c) {
    case 'a':
      return 0;
    case 'b':
      return 1;
    case 'c':
      return 2;
    default:
      return -1;
  }
}

}  // namespace

PassiveBank& Network::passives() {
  if (passive_ == nullptr) passive_ = add(std::make_unique<PassiveBank>("passive", dt_s_));
  return *passive_;
}

NodeId Network::addNode(const std::string& name) {
  if (node_index_.count(name)) throw InputError("node '" + name + "' is declared twice");
  const NodeId id = static_cast<NodeId>(node_names_.size());
  node_names_.push_back(name);
  node_index_.emplace(name, id);
  return id;
}

const Bus& Network::addBus(const std::string& name) {
  if (bus_index_.count(name)) throw InputError("bus '" + name + "' is declared twice");
  Bus b{name, {addNode(name + ".a"), addNode(name + ".b"), addNode(name + ".c")}};
  bus_index_.emplace(name, buses_.size());
  buses_.push_back(b);
  return buses_.back();
}

const Bus& Network::bus(const std::string& name) const {
  auto it = bus_index_.find(name);
  if (it == bus_index_.end()) throw InputError("unknown bus '" + name + "'");
  return buses_[it->second];
}

NodeId Network::node(const std::string& name) const {
  auto it = node_index_.find(name);
  if (it == node_index_.end()) throw InputError("unknown node '" + name + "'");
  return it->second;
}

LineProbe Network::addLine(const std::string& name, const std::string& from_bus,
                           const std::string& to_bus, const LineParams& p) {
  ProblemList problems;
  if (p.r1_ohm < 0) problems.add("line '" + name + "': r1_ohm must be >= 0");
  if (p.l1_H < 0) problems.add("line '" + name + "': l1_H must be >= 0");
  if (p.r1_ohm <= 0 && p.l1_H <= 0)
    problems.add("line '" + name + "': needs r1_ohm > 0 or l1_H > 0");
  if (p.r0_ohm < 0 || p.l0_H < 0) problems.add("line '" + name + "': r0_ohm and l0_H must be >= 0");
  if (p.c1_F < 0 || p.c0_F < 0) problems.add("line '" + name + "': c1_F and c0_F must be >= 0");
  problems.throwIfAny();
  const Nodes3 f = bus(from_bus).nodes, t = bus(to_bus).nodes;
  const LineSequences s = lineSequences(p);
  PassiveBank& bank = passives();
  const PassiveBank::Item series =
      bank.addRl3(f, t, s.positive.r_ohm, s.positive.l_H, s.zero.r_ohm, s.zero.l_H);
  if (s.positive.c_F > 0.0) {
    const Mat3 c = 0.5 * sequenceToPhase(s.positive.c_F, s.zero.c_F);
    bank.addCapacitor3(f, kGround3, c);
    bank.addCapacitor3(t, kGround3, c);
  }
  return bank.probe(series);
}

LineSequences lineSequences(const LineParams& p) {
  // Zero-sequence data left at 0 means uncoupled phases (Z0 = Z1).
  const bool no_zero = p.r0_ohm == 0.0 && p.l0_H == 0.0;
  LineSequences s;
  s.positive = {p.r1_ohm, p.l1_H, p.c1_F};
  s.zero = {no_zero ? p.r1_ohm : p.r0_ohm, no_zero ? p.l1_H : p.l0_H,
            p.c0_F > 0.0 ? p.c0_F : p.c1_F};
  return s;
}

namespace {

LoadLeg legImpedance(double pp, double qp, double v, double w, LoadArrangement arrangement) {
  LoadLeg leg;
  if (arrangement == LoadArrangement::kParallel) {
    if (pp > 0) leg.r_ohm = v * v / pp;
    if (qp > 0) leg.l_H = v * v / qp / w;
    if (qp < 0) leg.c_F = -qp / (w * v * v);
  } else {
    const double s2 = pp * pp + qp * qp;
    const double r = v * v * pp / s2, x = v * v * qp / s2;
    leg.r_ohm = r;
    if (x >= 0)
      leg.l_H = x / w;
    else
      leg.c_F = -1.0 / (w * x);
  }
  return leg;
}

double legVoltage(const LoadParams& p) {
  return p.connection == LoadConnection::kDelta ? p.v_ll_rms_V : p.v_ll_rms_V / std::sqrt(3.0);
}

}  // namespace

LoadLeg loadLeg(const LoadParams& p) {
  return legImpedance(p.p_W / 3.0, p.q_var / 3.0, legVoltage(p), kTwoPi * p.f_Hz, p.arrangement);
}

int legPhases(const std::string& phases, bool delta, std::array<int, 3>& phase) {
  if (delta) {
    static const char* kPairs[3] = {"ab", "bc", "ca"};
    if (phases == "abc") {
      phase = {0, 1, 2};
      return 3;
    }
    for (int k = 0; k < 3; ++k)
      if (phases == kPairs[k]) {
        phase[0] = k;
        return 1;
      }
    return 0;
  }
  if (phases.empty() || phases.size() > 3) return 0;
  int last = -1;
  for (size_t j = 0; j < phases.size(); ++j) {
    const int k = phaseIndex(phases[j]);
    if (k <= last) return 0;  // not a phase, repeated or out of order
    phase[j] = last = k;
  }
  return static_cast<int>(phases.size());
}

LoadLegs loadLegs(const LoadParams& p) {
  LoadLegs legs;
  legs.count = legPhases(p.phases, p.connection == LoadConnection::kDelta, legs.phase);
  const double w = kTwoPi * p.f_Hz, v = legVoltage(p);
  // A ZIP load's legs in the matrix draw k(v_min) times its P and Q, the most its law asks for
  // (zip_load.h: its compensation then only ever gives current back, which keeps it stable).
  const double vm = p.zip.v_min_pu;
  const double scale = p.has_zip ? p.zip.z + p.zip.i / vm + p.zip.p / (vm * vm) : 1.0;
  for (int j = 0; j < legs.count; ++j) {
    // Divided by 3.0 for three legs, as loadLeg does (a balanced load is unchanged to the bit).
    legs.p_W[j] = p.per_leg ? p.leg_p_W[j] : p.p_W / static_cast<double>(legs.count);
    legs.q_var[j] = p.per_leg ? p.leg_q_var[j] : p.q_var / static_cast<double>(legs.count);
    legs.leg[j] =
        p.has_zip ? legImpedance(scale * legs.p_W[j], scale * legs.q_var[j], v, w, p.arrangement)
                  : legImpedance(legs.p_W[j], legs.q_var[j], v, w, p.arrangement);
  }
  return legs;
}

ZipLoad* Network::addLoad(const std::string& name, const std::string& bus_name,
                          const LoadParams& p) {
  ProblemList problems;
  const bool delta = p.connection == LoadConnection::kDelta;
  const LoadLegs legs = loadLegs(p);
  if (legs.count == 0)
    problems.add(
        "load '" + name + "': phases '" + p.phases + "' do not fit a " +
        (delta ? "delta (ab, bc, ca or abc)" : "star (a, b, c in order, e.g. a, bc, abc)"));
  if (p.connection == LoadConnection::kStarFloating && legs.count == 1)
    problems.add("load '" + name + "': a floating star needs at least two phases");
  if (!p.per_leg) {
    if (p.p_W < 0) problems.add("load '" + name + "': p_W must be >= 0 (a load absorbs power)");
    if (p.p_W == 0 && p.q_var == 0) problems.add("load '" + name + "': p_W and q_var are both 0");
  }
  for (int j = 0; p.per_leg && j < legs.count; ++j) {
    if (legs.p_W[j] < 0)
      problems.add("load '" + name + "': leg " + std::to_string(j) + " P must be >= 0");
    if (legs.p_W[j] == 0 && legs.q_var[j] == 0)
      problems.add("load '" + name + "': leg " + std::to_string(j) + " P and Q are both 0");
  }
  if (p.v_ll_rms_V <= 0) problems.add("load '" + name + "': v_ll_rms_V must be > 0");
  if (p.f_Hz <= 0) problems.add("load '" + name + "': f_Hz must be > 0");
  if (p.neutral_r_ohm < 0) problems.add("load '" + name + "': neutral_r_ohm must be >= 0");
  if (p.has_zip) {
    const ZipParams& z = p.zip;
    if (!(z.z >= 0 && z.i >= 0 && z.p >= 0 && std::abs(z.z + z.i + z.p - 1.0) <= 1e-9))
      problems.add("load '" + name + "': zip shares must be >= 0 and sum to 1");
    if (!(z.v_min_pu > 0 && z.v_min_pu <= 1))
      problems.add("load '" + name + "': zip v_min_pu must be in (0, 1]");
  }
  problems.throwIfAny();

  const Nodes3 ph = bus(bus_name).nodes;
  NodeId star = kGround;
  if (!delta && (p.connection == LoadConnection::kStarFloating ||
                 (p.connection == LoadConnection::kStarGrounded && p.neutral_r_ohm > 0))) {
    star = addNode(name + ".n");
    if (p.connection == LoadConnection::kStarGrounded)
      passives().addRl(star, kGround, p.neutral_r_ohm, 0.0);
  }
  PassiveBank& bank = passives();
  std::array<ZipLoad::LegSpec, 3> specs{};
  for (int j = 0; j < legs.count; ++j) {
    const int k = legs.phase[j];
    const LoadLeg& leg = legs.leg[j];
    const NodeId f = ph[k], t = delta ? ph[(k + 1) % 3] : star;
    ZipLoad::LegSpec& spec = specs[j];
    spec = {f,       t,       legVoltage(p),
            {},      0,       leg.r_ohm,
            leg.l_H, leg.c_F, p.arrangement == LoadArrangement::kSeries};
    auto item = [&](PassiveBank::Item it) { spec.items[spec.item_count++] = it; };
    if (p.arrangement == LoadArrangement::kParallel) {
      if (leg.r_ohm > 0) item(bank.addRl(f, t, leg.r_ohm, 0.0));
      if (leg.l_H > 0) item(bank.addRl(f, t, 0.0, leg.l_H));
      if (leg.c_F > 0) item(bank.addCapacitor(f, t, leg.c_F));
    } else if (leg.c_F == 0.0) {
      item(bank.addRl(f, t, leg.r_ohm, leg.l_H));
    } else if (leg.r_ohm > 0) {
      static const char* kLeg[3] = {"a", "b", "c"};
      static const char* kDeltaLeg[3] = {"ab", "bc", "ca"};
      const NodeId mid = addNode(name + "." + (delta ? kDeltaLeg[k] : kLeg[k]) + ".m");
      item(bank.addRl(f, mid, leg.r_ohm, 0.0));  // the leg's current
      bank.addCapacitor(mid, t, leg.c_F);
    } else {
      item(bank.addCapacitor(f, t, leg.c_F));
    }
  }
  if (!p.has_zip) return nullptr;
  auto* zip = add(std::make_unique<ZipLoad>(name + ".zip", &bank, p.zip, p.f_Hz, dt_s_));
  for (int j = 0; j < legs.count; ++j) zip->addLeg(specs[j]);
  return zip;
}

ThreePhaseSource::ThreePhaseSource(std::string name, const Nodes3& bus, const SourceParams& p,
                                   double dt_s)
    : RlBranch<3>(std::move(name), kGround3, bus, Mat3::Identity() * p.r_ohm,
                  Mat3::Identity() * p.l_H, dt_s),
      amplitude_(std::sqrt(2.0 / 3.0) * p.v_ll_rms_V),
      omega_(kTwoPi * p.f_Hz),
      phase_(p.phase_rad) {}

void ThreePhaseSource::setFrequency(double f_Hz, double t_s) {
  theta_ref_ += omega_ * (t_s - t_ref_);
  t_ref_ = t_s;
  omega_ = kTwoPi * f_Hz;
}

// The branch's state, then what the events changed (amplitude, frequency with its angle
// reference, phase).
void ThreePhaseSource::saveState(StateWriter& w) const {
  RlBranch<3>::saveState(w);
  for (const double x : {amplitude_, omega_, phase_, theta_ref_, t_ref_}) w.f64(x);
}

void ThreePhaseSource::restoreState(StateReader& r) {
  RlBranch<3>::restoreState(r);
  for (double* x : {&amplitude_, &omega_, &phase_, &theta_ref_, &t_ref_}) *x = r.f64();
}

Vec3 ThreePhaseSource::emfAt(double t_s) const {
  const double th = angle(t_s);
  return amplitude_ * Vec3(std::sin(th), std::sin(th - kTwoPi / 3.0), std::sin(th + kTwoPi / 3.0));
}

void ThreePhaseSource::emf(const StepContext& step, Vec& e0, Vec& e1) const {
  e0 = emfAt(step.t0_s);
  e1 = emfAt(step.t1_s);
}

Eigen::Matrix<Complex, 3, 1> ThreePhaseSource::emfPhasor(const PhasorSolution& at) const {
  // e_a(t) = A sin(angle(t)) = sqrt2 Im(E_a e^{j w t}) with E_a = A/sqrt2 e^{j (angle(t0) - w t0)}.
  const Complex ea = std::polar(amplitude_ / std::sqrt(2.0), angle(at.t0_s) - omega_ * at.t0_s);
  return {ea, ea * std::polar(1.0, -kTwoPi / 3.0), ea * std::polar(1.0, kTwoPi / 3.0)};
}

ThreePhaseSource* Network::addSource(const std::string& name, const std::string& bus_name,
                                     const SourceParams& p) {
  ProblemList problems;
  if (p.v_ll_rms_V < 0) problems.add("source '" + name + "': v_ll_rms_V must be >= 0");
  if (p.f_Hz <= 0) problems.add("source '" + name + "': f_Hz must be > 0");
  if (p.r_ohm < 0 || p.l_H < 0) problems.add("source '" + name + "': r_ohm and l_H must be >= 0");
  if (p.r_ohm <= 0 && p.l_H <= 0)
    problems.add("source '" + name +
                 "': needs r_ohm > 0 or l_H > 0 (an ideal source has no Norton form)");
  problems.throwIfAny();
  return add(std::make_unique<ThreePhaseSource>(name, bus(bus_name).nodes, p, dt_s_));
}

Transformer* Network::addTransformer(const std::string& name, const std::string& bus1,
                                     const std::string& bus2, const TransformerParams& p) {
  const TransformerLeg leg = transformerLeg(name, p);
  if (bus1 == bus2) throw InputError("transformer '" + name + "': bus1 and bus2 are the same bus");
  const Nodes3 hv = bus(bus1).nodes, lv = bus(bus2).nodes;
  const Nodes3 hv_next{hv[1], hv[2], hv[0]}, lv_next{lv[1], lv[2], lv[0]};
  Nodes3 q1 = kGround3, q2 = kGround3;
  switch (p.group) {
    case VectorGroup::kDyn11:  // leg k across (A_k, A_k+1): V_ab/n leads V_A by 30 degrees
      q1 = hv_next;
      break;
    case VectorGroup::kYnyn0:
      break;
    case VectorGroup::kYyn0: {
      const NodeId star = addNode(name + ".n1");
      q1 = {star, star, star};
      break;
    }
    case VectorGroup::kDd0:
      q1 = hv_next;
      q2 = lv_next;
      break;
  }
  return add(std::make_unique<Transformer>(name, hv, q1, lv, q2, leg, dt_s_));
}

SwitchGroup* Network::addBreaker(const std::string& name, const std::string& from_bus,
                                 const std::string& to_bus, const SwitchParams& p) {
  if (p.r_closed_ohm <= 0 || p.r_open_ohm <= p.r_closed_ohm)
    throw InputError("breaker '" + name + "': needs 0 < r_closed_ohm < r_open_ohm");
  const Nodes3 f = bus(from_bus).nodes, t = bus(to_bus).nodes;
  auto g = std::make_unique<SwitchGroup>();
  g->name = name;
  for (int k = 0; k < 3; ++k)
    g->poles.push_back(add(std::make_unique<Switch>(name + "." + "abc"[k], f[k], t[k], p)));
  groups_.push_back(std::move(g));
  return groups_.back().get();
}

SwitchGroup* Network::addFault(const std::string& name, const std::string& bus_name,
                               const FaultParams& p) {
  using Kind = FaultParams::Kind;
  std::vector<int> ph;
  for (char c : p.phases) ph.push_back(phaseIndex(c));
  const std::size_t want = p.kind == Kind::kSlg                            ? 1
                           : (p.kind == Kind::kLl || p.kind == Kind::kLlg) ? 2
                                                                           : 3;
  const bool distinct = std::count(ph.begin(), ph.end(), -1) == 0 &&
                        std::set<int>(ph.begin(), ph.end()).size() == ph.size();
  if (ph.size() != want || !distinct)
    throw InputError("fault '" + name + "': phases '" + p.phases +
                     "' do not fit the fault kind (needs " + std::to_string(want) +
                     " distinct phases of a, b, c)");
  if (p.r_fault_ohm <= 0) throw InputError("fault '" + name + "': r_fault_ohm must be > 0");
  const Nodes3 n = bus(bus_name).nodes;
  SwitchParams sp;
  sp.r_closed_ohm = p.r_fault_ohm;
  sp.interrupt_at_zero = p.interrupt_at_zero;
  sp.closed = false;
  auto g = std::make_unique<SwitchGroup>();
  g->name = name;
  auto pole = [&](const std::string& suffix, NodeId a, NodeId b) {
    g->poles.push_back(add(std::make_unique<Switch>(name + "." + suffix, a, b, sp)));
  };
  auto letter = [](int k) { return std::string(1, "abc"[k]); };
  switch (p.kind) {
    case Kind::kSlg:
    case Kind::kLlg:
    case Kind::kThreePhaseGround:
      for (int k : ph) pole(letter(k) + "g", n[k], kGround);
      break;
    case Kind::kLl:
      pole(letter(ph[0]) + letter(ph[1]), n[ph[0]], n[ph[1]]);
      break;
    case Kind::kThreePhase: {
      const NodeId star = addNode(name + ".star");
      for (int k : ph) pole(letter(k), n[k], star);
      break;
    }
  }
  groups_.push_back(std::move(g));
  return groups_.back().get();
}

SwitchGroup* Network::switchGroup(const std::string& name) {
  for (auto& g : groups_)
    if (g->name == name) return g.get();
  throw InputError("unknown breaker or fault '" + name + "'");
}

void Network::schedule(double t_s, std::string label, std::function<void(double)> action) {
  if (!(t_s >= 0.0)) throw InputError("event '" + label + "': time must be >= 0");
  events_.push_back({std::llround(t_s / dt_s_), std::move(label), std::move(action)});
}

}  // namespace mg::net
