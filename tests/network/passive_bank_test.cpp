// The passive bank against the individual RlBranch / Capacitor elements it replaces: the same
// network built both ways must give the same node voltages, branch currents and stored energy
// (to rounding: the rhs is summed in another order), in trapezoidal steps and in the
// backward-Euler half steps after a switch; and bit-identical results for any thread count.
#include "network/passive_bank.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <numbers>

#include "network/network.h"
#include "network/solver.h"
#include "tests/support/alloc_counter.h"

namespace mg::net {
namespace {

using M1 = Eigen::Matrix<double, 1, 1>;
M1 s(double x) { return M1::Constant(x); }
constexpr double kF = 50.0, kW = 2 * std::numbers::pi * kF, kVll = 400.0, kDt = 5e-6;

// The builders as they were before the bank (one element per item), to compare against.
RlBranch<3>* oldLine(Network& net, const std::string& name, const std::string& from,
                     const std::string& to, const LineParams& p) {
  const Nodes3 f = net.bus(from).nodes, t = net.bus(to).nodes;
  const bool no_zero = p.r0_ohm == 0.0 && p.l0_H == 0.0;
  const Mat3 r = sequenceToPhase(p.r1_ohm, no_zero ? p.r1_ohm : p.r0_ohm);
  const Mat3 l = sequenceToPhase(p.l1_H, no_zero ? p.l1_H : p.l0_H);
  auto* series = net.add(std::make_unique<RlBranch<3>>(name, f, t, r, l, net.dt_s()));
  if (p.c1_F > 0.0) {
    const Mat3 c = 0.5 * sequenceToPhase(p.c1_F, p.c0_F > 0.0 ? p.c0_F : p.c1_F);
    net.add(std::make_unique<Capacitor<3>>(name + ".c_from", f, kGround3, c, net.dt_s()));
    net.add(std::make_unique<Capacitor<3>>(name + ".c_to", t, kGround3, c, net.dt_s()));
  }
  return series;
}

void oldLoad(Network& net, const std::string& name, const std::string& bus, const LoadParams& p) {
  const double dt = net.dt_s();
  const Nodes3 ph = net.bus(bus).nodes;
  const double w = 2 * std::numbers::pi * p.f_Hz;
  const bool delta = p.connection == LoadConnection::kDelta;
  const double v = delta ? p.v_ll_rms_V : p.v_ll_rms_V / std::sqrt(3.0);
  const double pp = p.p_W / 3.0, qp = p.q_var / 3.0;
  Nodes3 to = kGround3;
  if (delta) {
    to = {ph[1], ph[2], ph[0]};
  } else if (p.connection == LoadConnection::kStarFloating ||
             (p.connection == LoadConnection::kStarGrounded && p.neutral_r_ohm > 0)) {
    const NodeId star = net.addNode(name + ".n");
    to = {star, star, star};
    if (p.connection == LoadConnection::kStarGrounded)
      net.add(std::make_unique<RlBranch<1>>("rn", std::array{star}, std::array{kGround},
                                            s(p.neutral_r_ohm), s(0.0), dt));
  }
  static const char* kLeg[3] = {"a", "b", "c"};
  static const char* kDeltaLeg[3] = {"ab", "bc", "ca"};
  for (int k = 0; k < 3; ++k) {
    const std::array<NodeId, 1> f{ph[k]}, t{to[k]};
    if (p.arrangement == LoadArrangement::kParallel) {
      if (pp > 0) net.add(std::make_unique<RlBranch<1>>("r", f, t, s(v * v / pp), s(0.0), dt));
      if (qp > 0) net.add(std::make_unique<RlBranch<1>>("l", f, t, s(0.0), s(v * v / qp / w), dt));
      if (qp < 0) net.add(std::make_unique<Capacitor<1>>("c", f, t, s(-qp / (w * v * v)), dt));
    } else {
      const double s2 = pp * pp + qp * qp;
      const double r = v * v * pp / s2, x = v * v * qp / s2;
      if (x >= 0) {
        net.add(std::make_unique<RlBranch<1>>("rl", f, t, s(r), s(x / w), dt));
      } else if (r > 0) {
        const NodeId mid = net.addNode(name + "." + (delta ? kDeltaLeg[k] : kLeg[k]) + ".m");
        net.add(std::make_unique<RlBranch<1>>("r", f, std::array{mid}, s(r), s(0.0), dt));
        net.add(std::make_unique<Capacitor<1>>("c", std::array{mid}, t, s(-1.0 / (w * x)), dt));
      } else {
        net.add(std::make_unique<Capacitor<1>>("c", f, t, s(-1.0 / (w * x)), dt));
      }
    }
  }
}

double storedEnergy(const Network& net) {
  double w = 0.0;
  for (const auto& e : net.elements()) w += e->storedEnergy();
  return w;
}

// A network built twice (a: individual elements, b: the bank) with the same node numbering.
// Each probe pair reads one quantity in a and in b.
struct Twin {
  std::unique_ptr<Network> a = std::make_unique<Network>(kDt), b = std::make_unique<Network>(kDt);
  std::vector<std::pair<std::function<double()>, std::function<double()>>> probes;
  void both(const std::function<void(Network&)>& f) {
    f(*a);
    f(*b);
  }
};

// Runs both networks and returns the worst difference relative to each quantity's peak; checks
// that the switch events produced damping half steps.
double worstDifference(Twin& w, int steps, int expected_topology_changes) {
  Solver sa(*w.a), sb(*w.b);
  const int n = w.a->nodeCount();
  EXPECT_EQ(n, w.b->nodeCount());
  std::vector<double> peak_v(n, 0.0), diff_v(n, 0.0);
  std::vector<double> peak_p(w.probes.size(), 0.0), diff_p(w.probes.size(), 0.0);
  double peak_w = 0.0, diff_w = 0.0;
  for (int k = 0; k < steps; ++k) {
    sa.step();
    sb.step();
    for (int m = 0; m < n; ++m) {
      peak_v[m] = std::max(peak_v[m], std::abs(sa.voltage(m)));
      diff_v[m] = std::max(diff_v[m], std::abs(sa.voltage(m) - sb.voltage(m)));
    }
    for (std::size_t p = 0; p < w.probes.size(); ++p) {
      const double x = w.probes[p].first(), y = w.probes[p].second();
      peak_p[p] = std::max(peak_p[p], std::abs(x));
      diff_p[p] = std::max(diff_p[p], std::abs(x - y));
    }
    const double ea = storedEnergy(*w.a), eb = storedEnergy(*w.b);
    peak_w = std::max(peak_w, ea);
    diff_w = std::max(diff_w, std::abs(ea - eb));
  }
  EXPECT_EQ(sa.topologyChanges(), expected_topology_changes);
  EXPECT_EQ(sb.topologyChanges(), expected_topology_changes);
  // Voltages relative to the largest: a floating star point of a balanced load is near 0 V.
  const double v_scale = *std::max_element(peak_v.begin(), peak_v.end());
  double worst = 0.0;
  for (int m = 0; m < n; ++m) {
    EXPECT_GT(peak_v[m], 0.0) << w.a->nodeName(m);
    worst = std::max(worst, diff_v[m] / v_scale);
  }
  for (std::size_t p = 0; p < w.probes.size(); ++p) {
    EXPECT_GT(peak_p[p], 0.0) << "probe " << p;
    worst = std::max(worst, diff_p[p] / peak_p[p]);
  }
  EXPECT_GT(peak_w, 0.0);
  return std::max(worst, diff_w / peak_w);
}

// Source at s, a breaker s-b that opens and recloses (two damping adjustments), and a resistive
// tail at b so the network stays solvable while the breaker is open.
void supply(Twin& w) {
  w.both([](Network& net) {
    net.addBus("s");
    net.addBus("b");
    net.addSource("grid", "s", SourceParams{kVll, kF, 0.2, 0.05, 0.2e-3});
    SwitchGroup* brk = net.addBreaker("brk", "s", "b", SwitchParams{1e-3, 1e8, false, true});
    for (int k = 0; k < 3; ++k)
      net.add(std::make_unique<Switch>("tail", net.bus("b").nodes[k], kGround,
                                       SwitchParams{1e3, 1e8, false, true}));
    net.schedule(0.004, "open", [brk](double) { brk->command(false); });
    net.schedule(0.0061, "close", [brk](double) { brk->command(true); });
  });
}

// One item kind from bus b (phase a, or all three phases) to ground, added directly.
struct KindCase {
  const char* name;
  std::function<void(Twin&)> add;
};

PassiveBank& bankOf(Network& net) { return *net.add(std::make_unique<PassiveBank>("bank", kDt)); }

std::vector<KindCase> kindCases() {
  auto scalarRl = [](double r, double l) {
    return [r, l](Twin& w) {
      const NodeId n = w.a->bus("b").nodes[0];
      auto* e = w.a->add(
          std::make_unique<RlBranch<1>>("x", std::array{n}, std::array{kGround}, s(r), s(l), kDt));
      PassiveBank& bank = bankOf(*w.b);
      const auto item = bank.addRl(n, kGround, r, l);
      w.probes.push_back(
          {[e] { return e->current()[0]; }, [&bank, item] { return bank.current(item); }});
    };
  };
  const Mat3 r3 = sequenceToPhase(0.3, 0.9), l3 = sequenceToPhase(2e-3, 6e-3);
  const Mat3 c3 = sequenceToPhase(40e-6, 25e-6);
  return {
      {"R", scalarRl(8.0, 0.0)},
      {"L", scalarRl(0.0, 20e-3)},
      {"RL", scalarRl(5.0, 10e-3)},
      {"C",
       [](Twin& w) {
         const NodeId n = w.a->bus("b").nodes[0];
         auto* e = w.a->add(std::make_unique<Capacitor<1>>("x", std::array{n}, std::array{kGround},
                                                           s(30e-6), kDt));
         PassiveBank& bank = bankOf(*w.b);
         const auto item = bank.addCapacitor(n, kGround, 30e-6);
         w.probes.push_back(
             {[e] { return e->current()[0]; }, [&bank, item] { return bank.current(item); }});
         w.probes.push_back(
             {[e] { return e->voltage()[0]; }, [&bank, item] { return bank.voltage(item); }});
       }},
      {"RL3",
       [r3, l3](Twin& w) {
         const Nodes3 n = w.a->bus("b").nodes;
         auto* e = w.a->add(std::make_unique<RlBranch<3>>("x", n, kGround3, r3 * 20, l3, kDt));
         PassiveBank& bank = bankOf(*w.b);
         const LineProbe p = bank.probe(bank.addRl3(n, kGround3, 6.0, 2e-3, 18.0, 6e-3));
         for (int k = 0; k < 3; ++k)
           w.probes.push_back(
               {[e, k] { return e->current()[k]; }, [p, k] { return *p.currentPtr(k); }});
       }},
      {"R3 (algebraic)",
       [r3](Twin& w) {
         const Nodes3 n = w.a->bus("b").nodes;
         auto* e =
             w.a->add(std::make_unique<RlBranch<3>>("x", n, kGround3, r3 * 20, Mat3::Zero(), kDt));
         PassiveBank& bank = bankOf(*w.b);
         const auto item = bank.addRl3(n, kGround3, 6.0, 0.0, 18.0, 0.0);
         for (int k = 0; k < 3; ++k)
           w.probes.push_back({[e, k] { return e->current()[k]; },
                               [&bank, item, k] { return bank.current(item, k); }});
       }},
      {"C3",
       [c3](Twin& w) {
         const Nodes3 n = w.a->bus("b").nodes;
         auto* e = w.a->add(std::make_unique<Capacitor<3>>("x", n, kGround3, c3, kDt));
         PassiveBank& bank = bankOf(*w.b);
         const auto item = bank.addCapacitor3(n, kGround3, c3);
         for (int k = 0; k < 3; ++k) {
           w.probes.push_back({[e, k] { return e->current()[k]; },
                               [&bank, item, k] { return bank.current(item, k); }});
           w.probes.push_back({[e, k] { return e->voltage()[k]; },
                               [&bank, item, k] { return bank.voltage(item, k); }});
         }
       }},
  };
}

TEST(PassiveBank, EachKindMatchesTheIndividualElement) {
  for (const KindCase& c : kindCases()) {
    SCOPED_TRACE(c.name);
    Twin w;
    supply(w);
    c.add(w);
    // Steps 0 (energising), 800 (open) and 1220 (close) are damping half steps.
    EXPECT_LE(worstDifference(w, 2000, 2), 1e-12);
  }
}

// A changed conductance or history must show: the comparison is not a tautology.
TEST(PassiveBank, ComparisonDetectsADifferentItem) {
  Twin w;
  supply(w);
  const NodeId n = w.a->bus("b").nodes[0];
  w.a->add(std::make_unique<RlBranch<1>>("x", std::array{n}, std::array{kGround}, s(5.0), s(10e-3),
                                         kDt));
  bankOf(*w.b).addRl(n, kGround, 5.0, 10e-3 * (1 + 1e-9));
  EXPECT_GT(worstDifference(w, 2000, 2), 1e-11);
}

// Every builder path (coupled lines with and without shunt C, algebraic line, every load
// connection and arrangement, capacitive legs, star-point resistor) against the old builders.
TEST(PassiveBank, BuildersMatchTheIndividualElements) {
  Twin w;
  supply(w);
  w.both([](Network& net) {
    for (const char* b : {"m1", "m2", "m3", "m4"}) net.addBus(b);
  });
  const LineParams cable{0.05, 0.2e-3, 0.15, 0.6e-3, 0.5e-6, 0.3e-6};
  const LineParams uncoupled{0.08, 0.3e-3, 0, 0, 0.2e-6, 0};
  const LineParams resistive{0.5, 0.0, 1.5, 0.0, 0, 0};
  RlBranch<3>* old_lines[3] = {oldLine(*w.a, "l1", "b", "m1", cable),
                               oldLine(*w.a, "l2", "m1", "m2", uncoupled),
                               oldLine(*w.a, "l3", "m1", "m3", resistive)};
  LineProbe new_lines[3] = {w.b->addLine("l1", "b", "m1", cable),
                            w.b->addLine("l2", "m1", "m2", uncoupled),
                            w.b->addLine("l3", "m1", "m3", resistive)};
  w.a->addLine("l4", "m3", "m4", cable);  // both ways in one network too
  w.b->addLine("l4", "m3", "m4", cable);
  for (int l = 0; l < 3; ++l)
    for (int k = 0; k < 3; ++k)
      w.probes.push_back({[o = old_lines[l], k] { return o->current()[k]; },
                          [p = new_lines[l], k] { return *p.currentPtr(k); }});
  using C = LoadConnection;
  using A = LoadArrangement;
  const std::vector<std::pair<std::string, LoadParams>> loads = {
      {"m1", {20e3, 6e3, kVll, kF, C::kStarGrounded, A::kParallel, 0.0}},
      {"m1", {5e3, -3e3, kVll, kF, C::kStarGrounded, A::kParallel, 2.0}},
      {"m2", {15e3, 5e3, kVll, kF, C::kStarFloating, A::kParallel, 0.0}},
      {"m2", {8e3, -2e3, kVll, kF, C::kDelta, A::kSeries, 0.0}},
      {"m3", {10e3, 4e3, kVll, kF, C::kStarGrounded, A::kSeries, 1.5}},
      {"m3", {0.0, -2e3, kVll, kF, C::kDelta, A::kSeries, 0.0}},
      {"m4", {6e3, 0.0, kVll, kF, C::kDelta, A::kParallel, 0.0}},
      {"m4", {0.0, 3e3, kVll, kF, C::kStarFloating, A::kSeries, 0.0}},
  };
  for (std::size_t k = 0; k < loads.size(); ++k) {
    const std::string name = "ld" + std::to_string(k);
    oldLoad(*w.a, name, loads[k].first, loads[k].second);
    w.b->addLoad(name, loads[k].first, loads[k].second);
  }
  const PassiveBank* bank = w.b->passiveBank();
  ASSERT_NE(bank, nullptr);
  EXPECT_EQ(bank->count(PassiveBank::Kind::kRl3), 4);
  EXPECT_EQ(bank->count(PassiveBank::Kind::kCapacitor3), 6);
  EXPECT_GT(bank->count(PassiveBank::Kind::kResistor), 0);
  EXPECT_GT(bank->count(PassiveBank::Kind::kRl), 0);
  EXPECT_GT(bank->count(PassiveBank::Kind::kCapacitor), 0);
  EXPECT_LE(worstDifference(w, 2000, 2), 1e-12);
}

// A probe taken at the first line keeps reading that line while many more items are added (the
// recorder resolves its probes once).
TEST(PassiveBank, ProbeStaysValidAsItemsAreAdded) {
  Twin w;
  supply(w);
  const LineParams seg{0.01, 0.02e-3, 0.03, 0.06e-3, 0.01e-6, 0.005e-6};
  w.both([](Network& net) { net.addBus("x0"); });
  RlBranch<3>* first_old = oldLine(*w.a, "l0", "b", "x0", seg);
  const LineProbe first_new = w.b->addLine("l0", "b", "x0", seg);
  for (int k = 1; k <= 200; ++k) {
    const std::string from = "x" + std::to_string(k - 1), to = "x" + std::to_string(k);
    w.both([&](Network& net) {
      net.addBus(to);
      net.addLoad("ld" + to, from, LoadParams{1e3, 0.3e3});
    });
    oldLine(*w.a, "l" + to, from, to, seg);
    w.b->addLine("l" + to, from, to, seg);
  }
  for (int k = 0; k < 3; ++k)
    w.probes.push_back({[first_old, k] { return first_old->current()[k]; },
                        [first_new, k] { return *first_new.currentPtr(k); }});
  EXPECT_LE(worstDifference(w, 1300, 2), 1e-12);
}

// One bank element holds every line and load: the element count no longer grows with them.
TEST(PassiveBank, OneElementPerNetwork) {
  Network net(kDt);
  EXPECT_EQ(net.passiveBank(), nullptr);
  for (const char* b : {"a", "b", "c"}) net.addBus(b);
  net.addSource("grid", "a", SourceParams{});
  net.addLine("l1", "a", "b", LineParams{0.05, 0.2e-3, 0.15, 0.6e-3, 0.5e-6, 0.3e-6});
  net.addLine("l2", "b", "c", LineParams{0.05, 0.2e-3, 0.15, 0.6e-3, 0, 0});
  net.addLoad("ld", "c", LoadParams{10e3, 3e3});
  ASSERT_NE(net.passiveBank(), nullptr);
  EXPECT_EQ(net.elements().size(), 2u);
  EXPECT_EQ(net.elements()[1].get(), net.passiveBank());  // added at the first builder call
  EXPECT_EQ(net.passiveBank()->size(), 2 + 2 + 6);
}

// A radial feeder fed by a source at b0, added before the lines and loads (the source's element
// first) or after them (the bank first), with a fault applied at 1 ms and cleared at 1.5 ms.
std::unique_ptr<Network> feeder(int buses, bool source_first = true) {
  auto net = std::make_unique<Network>(kDt);
  for (int k = 0; k < buses; ++k) net->addBus("b" + std::to_string(k));
  const SourceParams grid{kVll, kF, 0.0, 0.01, 0.1e-3};
  if (source_first) net->addSource("grid", "b0", grid);
  const LineParams seg{0.004, 0.0075e-3, 0.015, 0.03e-3, 0.009e-6, 0.006e-6};
  for (int k = 1; k < buses; ++k) {
    net->addLine("l" + std::to_string(k), "b" + std::to_string(k - 1), "b" + std::to_string(k),
                 seg);
    net->addLoad("ld" + std::to_string(k), "b" + std::to_string(k),
                 LoadParams{2e3, k % 3 == 0 ? -0.5e3 : 0.5e3, kVll, kF,
                            LoadConnection::kStarGrounded, LoadArrangement::kParallel, 0.0});
  }
  SwitchGroup* f = net->addFault("f", "b" + std::to_string(buses / 2),
                                 FaultParams{FaultParams::Kind::kSlg, "a", 0.5, false});
  net->schedule(0.001, "fault", [f](double) { f->command(true); });
  net->schedule(0.0015, "clear", [f](double) { f->command(false); });
  if (!source_first) net->addSource("grid", "b0", grid);
  return net;
}

// An element with chunked, empty update and beginStep: the solver's fused phases then have one
// chunk per thread, beside which the serial bank updates.
class Chunked : public Element {
 public:
  Chunked() : Element("chunked") {}
  void stampMatrix(MatrixStamper&) const override {}
  void beginStep(const StepContext&, const double*) override {}
  void stampRhs(const StepContext&, double*) override {}
  void update(const StepContext&, const double*) override {}
  bool chunkedUpdate() const override { return true; }
  bool parallelUpdate() const override { return true; }
  bool chunkedBeginStep() const override { return true; }
  void updateChunk(const StepContext&, const double*, int, int) override {}
  void beginStepChunk(const StepContext&, const double*, int, int) override {}
  void saveState(StateWriter&) const override {}
  void restoreState(StateReader&) override {}
};

// A serial bank (below kParallelItems) updated in a fused phase beside other threads' chunks
// sums its next rhs ahead; stampRhs copies the sums where the bank stamps its nodes first and
// scatters where another element stamped one of them before it (the source at b0): the same
// bits as step() after step() either way, across the fault's topology changes and damping half
// steps (unfused, as are the steps before the events), for 1, 2 and 3 threads.
TEST(PassiveBank, RhsSummedAheadGivesTheScattersBits) {
  constexpr int kBuses = 40, kSteps = 400;
  for (bool source_first : {true, false}) {
    std::vector<double> want;
    for (int threads : {1, 1, 2, 3}) {
      const bool fused = !want.empty();
      SCOPED_TRACE(testing::Message() << "source first " << source_first << ", threads " << threads
                                      << (fused ? ", fused" : ""));
      auto net = feeder(kBuses, source_first);
      net->add(std::make_unique<Chunked>());
      const PassiveBank& bank = *net->passiveBank();
      ASSERT_LT(bank.size(), PassiveBank::kParallelItems);
      EXPECT_EQ(net->elements()[0].get() == &bank, !source_first);
      SolverOptions o;
      o.threads = threads;
      o.adaptive_threads = false;
      Solver solver(*net, o);
      std::vector<double> trace;  // every node's voltage every 50 steps
      for (int k = 50; k <= kSteps; k += 50) {
        if (fused) {
          solver.runSteps(k);  // every step fused but the events' and each call's last
        } else {
          while (solver.clock().step < k) solver.step();
        }
        trace.insert(trace.end(), solver.voltages(), solver.voltages() + net->nodeCount());
      }
      EXPECT_EQ(solver.topologyChanges(), 2);
      if (!fused) {
        want = trace;
        continue;
      }
      EXPECT_GT(solver.fusedSteps(), kSteps - 20);
      EXPECT_EQ(trace, want);
      if (threads == 1 || source_first)
        EXPECT_EQ(bank.rhsAheadStamps(), 0);
      else
        EXPECT_GT(bank.rhsAheadStamps(), kSteps - 20);
    }
  }
}

TEST(PassiveBank, BitIdenticalForAnyThreadCount) {
  constexpr int kBuses = 240;
  std::vector<std::vector<double>> runs;
  std::vector<double> energies;
  for (int threads : {1, 2, 3}) {
    auto net = feeder(kBuses);
    ASSERT_GE(net->passiveBank()->size(), PassiveBank::kParallelItems);  // goes parallel
    ASSERT_TRUE(net->passiveBank()->parallelUpdate());
    SolverOptions o;
    o.threads = threads;
    Solver solver(*net, o);
    std::vector<double> trace;
    const LineProbe head = net->passiveBank()->probe({PassiveBank::Kind::kRl3, 0});
    for (int k = 0; k < 400; ++k) {
      solver.step();
      trace.insert(trace.end(), solver.voltages(), solver.voltages() + net->nodeCount());
      trace.insert(trace.end(), head.currentPtr(0), head.currentPtr(0) + 3);
    }
    EXPECT_EQ(solver.topologyChanges(), 2);
    runs.push_back(std::move(trace));
    energies.push_back(net->passiveBank()->storedEnergy());
  }
  EXPECT_GT(energies[0], 0.0);
  for (std::size_t r = 1; r < runs.size(); ++r) {
    ASSERT_EQ(runs[r].size(), runs[0].size());
    std::size_t differing = 0;
    for (std::size_t k = 0; k < runs[0].size(); ++k) differing += runs[r][k] != runs[0][k];
    EXPECT_EQ(differing, 0u) << "threads " << r + 1;
    EXPECT_EQ(energies[r], energies[0]);
  }
}

// chunkWriting names the chunk whose updateChunk writes a line's current (the solver's phase
// samplers rely on it): updating chunk c alone changes exactly the currents it gives to c.
TEST(PassiveBank, ChunkWritingNamesTheChunkThatUpdatesAnItem) {
  auto net = feeder(240);
  PassiveBank& bank = *net->passiveBank();
  ASSERT_TRUE(bank.chunkedUpdate());
  Solver solver(*net);
  for (int k = 0; k < 50; ++k) solver.step();
  const int lines = bank.count(PassiveBank::Kind::kRl3);
  ASSERT_GT(lines, 200);
  constexpr int kChunks = 3;
  std::vector<int> seen(kChunks, 0);
  for (int c = 0; c < kChunks; ++c) {
    std::vector<double> before;
    for (int k = 0; k < lines; ++k)
      before.push_back(*bank.probe({PassiveBank::Kind::kRl3, k}).currentPtr(0));
    const StepContext ctx{solver.t_s(), solver.t_s() + kDt, kDt, Integration::kTrapezoidal,
                          nullptr};
    bank.updateChunk(ctx, solver.voltages(), c, kChunks);
    for (int k = 0; k < lines; ++k) {
      const LineProbe probe = bank.probe({PassiveBank::Kind::kRl3, k});
      const bool changed = *probe.currentPtr(0) != before[static_cast<std::size_t>(k)];
      for (int phase = 0; phase < 3; ++phase)
        EXPECT_EQ(bank.chunkWriting(probe.currentPtr(phase), kChunks) == c, changed)
            << "line " << k << " chunk " << c;
      seen[static_cast<std::size_t>(c)] += changed;
    }
  }
  for (int c = 0; c < kChunks; ++c) EXPECT_GT(seen[static_cast<std::size_t>(c)], 50) << c;
  const double elsewhere = 0.0;
  EXPECT_EQ(bank.chunkWriting(&elsewhere, kChunks), Element::kNotMine);
  EXPECT_EQ(bank.chunkWriting(solver.voltages(), kChunks), Element::kNotMine);
}

// Sums taken ahead are dropped wherever the history changes after the update that took them:
// a backward-Euler half step (stampRhs recomputes J), restoreState, a chunked update. A bank
// that summed ahead (a fused phase's update) stamps the bits of one that did not, each time.
TEST(PassiveBank, RhsSummedAheadIsDroppedWhereTheHistoryChanges) {
  auto a = feeder(10, false), b = feeder(10, false);
  Solver sa(*a), sb(*b);  // stampMatrix lays the sums out
  for (int k = 0; k < 30; ++k) sa.step(), sb.step();
  PassiveBank &pa = *a->passiveBank(), &pb = *b->passiveBank();
  const int n = a->nodeCount();
  const std::vector<double> v(sa.voltages(), sa.voltages() + n);
  StateWriter saved;
  pa.saveState(saved);
  const StepContext trap{sa.t_s(), sa.t_s() + kDt, kDt, Integration::kTrapezoidal, nullptr};
  StepContext in_phase = trap;
  in_phase.phase_chunks = 2;
  const StepContext half{sa.t_s(), sa.t_s() + kDt / 2, kDt / 2, Integration::kBackwardEuler,
                         nullptr};
  auto stamps = [&](const StepContext& ctx) {
    std::vector<double> ra(n, 0.0), rb(n, 0.0);
    pa.stampRhs(ctx, ra.data());
    pb.stampRhs(ctx, rb.data());
    EXPECT_EQ(ra, rb);
  };
  std::vector<double> moved(v);
  for (double& x : moved) x = 1.5 * x + 3.0;  // a history unlike the one `saved` holds
  auto update = [&](const std::vector<double>& at) {
    pa.update(in_phase, at.data());
    pb.update(trap, at.data());
  };
  const std::int64_t before = pa.rhsAheadStamps();
  update(v);
  stamps(trap);  // the sums themselves
  EXPECT_EQ(pa.rhsAheadStamps(), before + 1);
  update(v);
  stamps(half);  // J recomputed by the half step
  update(moved);
  StateReader ra(saved.buffer().data(), saved.buffer().size());
  StateReader rb(saved.buffer().data(), saved.buffer().size());
  pa.restoreState(ra);
  pb.restoreState(rb);
  stamps(trap);  // J restored
  update(moved);
  pa.updateChunk(trap, v.data(), 0, 1);
  pb.updateChunk(trap, v.data(), 0, 1);
  stamps(trap);  // J of a chunked update
  EXPECT_EQ(pa.rhsAheadStamps(), before + 1);
  EXPECT_EQ(pb.rhsAheadStamps(), 0);
}

// The energy the bank reports is each item's 1/2 L i^2 and 1/2 C v^2, summed.
TEST(PassiveBank, StoredEnergySumsAllItems) {
  Network net(kDt);
  const NodeId a = net.addNode("a"), b = net.addNode("b"), c = net.addNode("c");
  PassiveBank& bank = bankOf(net);
  const Nodes3 abc{a, b, c};
  const Mat3 l3 = sequenceToPhase(1e-3, 3e-3), c3 = sequenceToPhase(10e-6, 6e-6);
  const auto rl = bank.addRl(a, kGround, 2.0, 5e-3);
  const auto r = bank.addRl(b, kGround, 7.0, 0.0);
  const auto cap = bank.addCapacitor(c, kGround, 20e-6);
  const auto rl3 = bank.addRl3(abc, kGround3, 3.0, 1e-3, 3.0, 3e-3);
  const auto cap3 = bank.addCapacitor3(abc, kGround3, c3);
  auto* src = net.add(std::make_unique<ControlledSource<3>>(
      "src", kGround3, abc, Mat3::Identity() * 0.5, Mat3::Identity() * 1e-3, kDt));
  src->setEmf(Vec3(100.0, -30.0, 60.0));
  Solver solver(net);
  for (int k = 0; k < 300; ++k) solver.step();
  EXPECT_DOUBLE_EQ(bank.current(r), bank.voltage(r) / 7.0);
  Vec3 i3, v3;
  for (int k = 0; k < 3; ++k) {
    i3[k] = bank.current(rl3, k);
    v3[k] = bank.voltage(cap3, k);
  }
  const double expected = 0.5 * 5e-3 * std::pow(bank.current(rl), 2) +
                          0.5 * 20e-6 * std::pow(bank.voltage(cap), 2) + 0.5 * i3.dot(l3 * i3) +
                          0.5 * v3.dot(c3 * v3);
  EXPECT_GT(expected, 1e-3);
  EXPECT_NEAR(bank.storedEnergy(), expected, 1e-12 * expected);
}

TEST(PassiveBank, StepDoesNotAllocate) {
  auto net = feeder(150);
  SolverOptions o;
  o.threads = 2;
  Solver solver(*net, o);
  for (int k = 0; k < 10; ++k) solver.step();
  const auto before = test::allocationCount();
  for (int k = 0; k < 400; ++k) solver.step();  // across the fault and its clearing
  EXPECT_EQ(test::allocationCount() - before, 0);
}

}  // namespace
}  // namespace mg::net
