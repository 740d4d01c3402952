// Every element kind of the network layer that the solver steps, through the registry's checks
// (element_registry.h): energy, stamp against finite differences, oracle. The kinds are those the
// builders make (network.h: lines and loads as passive-bank items, sources, breaker, fault and
// load-switch poles), plus the element classes the builders once made, which stay as the
// oracles (each against the textbook form of its header equation). A kind the builders make
// that has no entry fails RegistryCoversEveryKindTheBuildersMake.
#include "tests/network/element_registry.h"

#include <gtest/gtest-spi.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <set>
#include <typeinfo>

#include <Eigen/LU>

#include "network/network.h"
#include "network/passive_bank.h"

namespace mg::test {
namespace {

using net::Capacitor;
using net::ControlledSource;
using net::Element;
using net::kGround;
using net::Mat3;
using net::Nodes3;
using net::PassiveBank;
using net::RlBranch;
using net::StepContext;
using M1 = Eigen::Matrix<double, 1, 1>;

double at(const double* v, NodeId n) { return n < 0 ? 0.0 : v[n]; }

// The textbook form of element.h's equations for an N-port R-L with emf E (to = R, L given):
//     trapezoidal  i1 = Y (u1 + u0 + E0 + E1) + Y (2L/dt - R) i0,  Y = (R + 2L/dt)^-1
//     BE           i1 = Y (u1 + E1) + Y (2L/dt) i0;     L = 0: i1 = Y (u1 + E1)
// and for an N-port C: i1 = Gc (u1 - u0) - i0 (trapezoidal), Gc (u1 - u0) (BE), Gc = 2C/dt.
template <int N>
struct Textbook {
  using V = Eigen::Matrix<double, N, 1>;
  using M = Eigen::Matrix<double, N, N>;
  std::array<NodeId, N> f, t;
  M r = M::Zero(), l = M::Zero(), c = M::Zero();
  bool capacitor = false;
  std::function<V(double)> emf;    // null: none
  V i = V::Zero(), u = V::Zero();  // its state: current and branch voltage, from zero
  void step(const StepContext& s, const double*, const double* v1) {
    const V u0 = u;
    V u1;
    for (int k = 0; k < N; ++k) u1[k] = at(v1, f[k]) - at(v1, t[k]);
    u = u1;
    const bool trap = s.method == net::Integration::kTrapezoidal;
    if (capacitor) {
      const M gc = (2.0 / kDt) * c;
      i = trap ? V(gc * (u1 - u0) - i) : V(gc * (u1 - u0));
      return;
    }
    const V e0 = emf ? emf(s.t0_s) : V::Zero(), e1 = emf ? emf(s.t1_s) : V::Zero();
    const M z = r + (2.0 / kDt) * l;
    const M y = z.inverse();
    if (l.isZero(0.0)) {
      i = y * (u1 + e1);
    } else if (trap) {
      i = y * (u1 + u0 + e0 + e1) + y * ((2.0 / kDt) * l - r) * i;
    } else {
      i = y * (u1 + e1) + y * ((2.0 / kDt) * l) * i;
    }
  }
  std::vector<double> currents() const { return std::vector<double>(i.data(), i.data() + N); }
};

template <int N>
void textbookOracle(Instance& x, std::shared_ptr<Textbook<N>> tb, double tol) {
  x.oracle_step = [tb](const StepContext& s, const double* v0, const double* v1) {
    tb->step(s, v0, v1);
  };
  x.oracle_currents = [tb] { return tb->currents(); };
  x.oracle_tol = tol;
}

// An element class as the oracle: advanced like the stepped kind (its history, then its update).
void elementOracle(Instance& x, const std::shared_ptr<Element>& e,
                   std::function<std::vector<double>()> currents, double tol) {
  x.oracle_step = [e](const StepContext& s, const double*, const double* v1) {
    std::vector<double> rhs(kNodes, 0.0);
    e->stampRhs(s, rhs.data());
    e->update(s, v1);
  };
  x.oracle_currents = std::move(currents);
  x.oracle_tol = tol;
}

template <int N>
std::vector<double> vec(const Eigen::Matrix<double, N, 1>& i) {
  return std::vector<double>(i.data(), i.data() + N);
}

std::array<NodeId, 1> one(NodeId n) { return {n}; }
const Nodes3 kA{0, 1, 2}, kB{3, 4, 5};
const Mat3 kC3 = net::sequenceToPhase(40e-6, 25e-6);

// ---- the passive bank's item kinds, each against the element class it replaced --------------

// A scalar R-L item f -> t against RlBranch<1>: bit for bit (the same arithmetic; RlBranch adds
// E0 + E1 = 0 + 0 to v0, which changes nothing but a -0).
KindEntry bankRl(const char* name, NodeId f, NodeId t, double r, double l) {
  return {std::string("PassiveBank/") + name, [=] {
            Instance x;
            auto bank = std::make_unique<PassiveBank>("bank", kDt);
            const PassiveBank::Item item = bank->addRl(f, t, r, l);
            PassiveBank* b = bank.get();
            x.stepped = std::move(bank);
            x.ports = {{f, t}};
            x.currents = [b, item] { return std::vector<double>{b->current(item)}; };
            auto o = std::make_shared<RlBranch<1>>("o", one(f), one(t), M1::Constant(r),
                                                   M1::Constant(l), kDt);
            elementOracle(
                x, o, [o] { return vec<1>(o->current()); }, 0.0);
            x.lossless = r == 0.0;
            return x;
          }};
}

KindEntry bankC(const char* name, NodeId f, NodeId t, double c) {
  return {std::string("PassiveBank/") + name, [=] {
            Instance x;
            auto bank = std::make_unique<PassiveBank>("bank", kDt);
            const PassiveBank::Item item = bank->addCapacitor(f, t, c);
            PassiveBank* b = bank.get();
            x.stepped = std::move(bank);
            x.ports = {{f, t}};
            x.currents = [b, item] { return std::vector<double>{b->current(item)}; };
            auto o = std::make_shared<Capacitor<1>>("o", one(f), one(t), M1::Constant(c), kDt);
            elementOracle(
                x, o, [o] { return vec<1>(o->current()); }, 0.0);
            x.lossless = true;
            return x;
          }};
}

std::vector<Port> ports3(const Nodes3& f, const Nodes3& t) {
  return {{f[0], t[0]}, {f[1], t[1]}, {f[2], t[2]}};
}

// A coupled three-phase R-L item from its sequences against RlBranch<3> with the phase-domain
// matrices: to 1e-12, because the bank computes the companion per sequence and takes it to the
// phases (addRl3, issue 12), where RlBranch inverts the 3x3 R + 2L/dt: Y and K differ in the
// last bits.
KindEntry bankRl3(const char* name, const Nodes3& f, const Nodes3& t, double r1, double l1,
                  double r0, double l0) {
  return {
      std::string("PassiveBank/") + name, [=] {
        Instance x;
        auto bank = std::make_unique<PassiveBank>("bank", kDt);
        const PassiveBank::Item item = bank->addRl3(f, t, r1, l1, r0, l0);
        PassiveBank* b = bank.get();
        x.stepped = std::move(bank);
        x.ports = ports3(f, t);
        x.currents = [b, item] {
          return std::vector<double>{b->current(item, 0), b->current(item, 1), b->current(item, 2)};
        };
        auto o = std::make_shared<RlBranch<3>>("o", f, t, net::sequenceToPhase(r1, r0),
                                               net::sequenceToPhase(l1, l0), kDt);
        elementOracle(
            x, o, [o] { return vec<3>(o->current()); }, 1e-12);
        x.lossless = r1 == 0.0 && r0 == 0.0;
        return x;
      }};
}

// A three-phase capacitance against Capacitor<3>: phases a and b bit for bit, phase c to 1e-12
// (measured 1.3e-14 over 2000 steps). The bank sums every row of Gc u left to right,
// (g0 u0 + g1 u1) + g2 u2; Eigen's fixed-size 3x3 product (SSE2) takes rows 0 and 1 as one
// packet in that order but the leftover row 2 as g0 u0 + (g1 u1 + g2 u2), so phase c rounds
// differently (a third of random inputs differ in the last bit). The goldens pin the bank's order.
KindEntry bankC3(const char* name, const Nodes3& f, const Nodes3& t) {
  return {
      std::string("PassiveBank/") + name, [=] {
        Instance x;
        auto bank = std::make_unique<PassiveBank>("bank", kDt);
        const PassiveBank::Item item = bank->addCapacitor3(f, t, kC3);
        PassiveBank* b = bank.get();
        x.stepped = std::move(bank);
        x.ports = ports3(f, t);
        x.currents = [b, item] {
          return std::vector<double>{b->current(item, 0), b->current(item, 1), b->current(item, 2)};
        };
        auto o = std::make_shared<Capacitor<3>>("o", f, t, kC3, kDt);
        elementOracle(
            x, o, [o] { return vec<3>(o->current()); }, 1e-12);
        x.lossless = true;
        return x;
      }};
}

// ---- sources and switches, and the element classes themselves, against the textbook --------

// The builders' source (ground -> bus, R-L per phase, emf e(t) sampled at both ends): to 1e-12,
// because RlBranch splits Y u1 from the history Y (u0 + E0 + E1) + K i0 (the textbook sums the
// voltages first).
KindEntry source(const char* name, double r, double l) {
  return {std::string("ThreePhaseSource/") + name, [=] {
            Instance x;
            const net::SourceParams p{400.0, kF, 0.3, r, l};
            auto src = std::make_unique<net::ThreePhaseSource>("src", kB, p, kDt);
            net::ThreePhaseSource* s = src.get();
            x.stepped = std::move(src);
            x.ports = ports3(net::kGround3, kB);
            x.currents = [s] { return vec<3>(s->current()); };
            auto tb = std::make_shared<Textbook<3>>();
            tb->f = net::kGround3;
            tb->t = kB;
            tb->r = Mat3::Identity() * r;
            tb->l = Mat3::Identity() * l;
            tb->emf = [s](double t) { return s->emfAt(t); };
            textbookOracle<3>(x, tb, 1e-12);
            x.sources_off = [s] { s->setAmplitude(0.0); };
            return x;
          }};
}

// A switch pole, closed or open: i = u / r, bit for bit.
KindEntry switchPole(const char* name, bool closed) {
  return {std::string("Switch/") + name, [=] {
            Instance x;
            const net::SwitchParams p{1e-3, 1e8, false, closed};
            auto sw = std::make_unique<net::Switch>("sw", 1, 4, p);
            net::Switch* s = sw.get();
            x.stepped = std::move(sw);
            x.ports = {{1, 4}};
            x.currents = [s] { return std::vector<double>{s->current()}; };
            auto i = std::make_shared<double>(0.0);
            x.oracle_step = [i, p](const StepContext&, const double*, const double* v1) {
              *i = (v1[1] - v1[4]) / (p.closed ? p.r_closed_ohm : p.r_open_ohm);
            };
            x.oracle_currents = [i] { return std::vector<double>{*i}; };
            return x;
          }};
}

// RlBranch<N> (emf 0) or ControlledSource<N> (a held emf) against the textbook: to 1e-12, the
// operation order differs as for the source.
template <int N>
KindEntry rlClass(const std::string& name, const std::array<NodeId, N>& f,
                  const std::array<NodeId, N>& t, const Eigen::Matrix<double, N, N>& r,
                  const Eigen::Matrix<double, N, N>& l, double emf_V) {
  using V = Eigen::Matrix<double, N, 1>;
  return {name, [=] {
            Instance x;
            auto tb = std::make_shared<Textbook<N>>();
            tb->f = f;
            tb->t = t;
            tb->r = r;
            tb->l = l;
            if (emf_V == 0.0) {
              auto e = std::make_unique<RlBranch<N>>("e", f, t, r, l, kDt);
              RlBranch<N>* q = e.get();
              x.stepped = std::move(e);
              x.currents = [q] { return vec<N>(q->current()); };
            } else {
              auto e = std::make_unique<ControlledSource<N>>("e", f, t, r, l, kDt);
              ControlledSource<N>* q = e.get();
              q->setEmf(V::Constant(emf_V));
              x.stepped = std::move(e);
              x.currents = [q] { return vec<N>(q->current()); };
              x.sources_off = [q] { q->setEmf(V::Zero()); };
              tb->emf = [q](double) { return q->emfValue(); };  // what the element holds
            }
            for (int k = 0; k < N; ++k) x.ports.push_back({f[k], t[k]});
            textbookOracle<N>(x, tb, 1e-12);
            x.lossless = r.isZero(0.0) && emf_V == 0.0;
            return x;
          }};
}

// Capacitor<N> against the textbook: to 1e-12 (the class carries J = -Gc u0 - i0 and adds
// Gc u1; the textbook subtracts the voltages first).
template <int N>
KindEntry capacitorClass(const std::string& name, const std::array<NodeId, N>& f,
                         const std::array<NodeId, N>& t, const Eigen::Matrix<double, N, N>& c) {
  return {name, [=] {
            Instance x;
            auto e = std::make_unique<Capacitor<N>>("c", f, t, c, kDt);
            Capacitor<N>* q = e.get();
            x.stepped = std::move(e);
            x.currents = [q] { return vec<N>(q->current()); };
            for (int k = 0; k < N; ++k) x.ports.push_back({f[k], t[k]});
            auto tb = std::make_shared<Textbook<N>>();
            tb->f = f;
            tb->t = t;
            tb->c = c;
            tb->capacitor = true;
            textbookOracle<N>(x, tb, 1e-12);
            x.lossless = true;
            return x;
          }};
}

// ---- the transformer, against the textbook trapezoidal rule of its unit's equations --------

// Per leg (transformer.h): L_s di_s/dt = u1/n - u2 - R_s i_s, L_m di_m/dt = u1, the port
// currents I1 = i_s/n + u1/R_m + i_m and I2 = -i_s, integrated in the textbook form
//     trapezoidal  i1 = Y (d0 + d1) + Y (2L/dt - R) i0     (d = u1/n - u2; for L_m: d = u1, R = 0)
//     BE           i1 = Y d1 + Y (2L/dt) i0
// To 1e-12 of the peak current: the element carries the history J = Y d + K i (companion.h),
// the textbook recomputes Y (d0 + d1), so the two round differently.
KindEntry transformerKind(const char* name, const Nodes3& p1, const Nodes3& q1, const Nodes3& p2,
                          const Nodes3& q2) {
  return {std::string("Transformer/") + name, [=] {
            const net::TransformerLeg leg{2.5, 0.05, 2e-3, 2000.0, 2.0};
            Instance x;
            auto xf = std::make_unique<net::Transformer>("t", p1, q1, p2, q2, leg, kDt);
            net::Transformer* e = xf.get();
            x.stepped = std::move(xf);
            for (int k = 0; k < 3; ++k) x.ports.push_back({p1[k], q1[k]});
            for (int k = 0; k < 3; ++k) x.ports.push_back({p2[k], q2[k]});
            x.currents = [e] {
              std::vector<double> i;
              for (int k = 0; k < 3; ++k) i.push_back(e->winding1Current(k));
              for (int k = 0; k < 3; ++k) i.push_back(e->winding2Current(k));
              return i;
            };
            struct Textbook {
              net::TransformerLeg leg;
              Nodes3 p1, q1, p2, q2;
              std::array<double, 3> is{}, im{}, d{}, u1{}, i1{}, i2{};
            };
            auto tb = std::make_shared<Textbook>(Textbook{leg, p1, q1, p2, q2});
            x.oracle_step = [tb](const StepContext& s, const double*, const double* v1) {
              const net::TransformerLeg& l = tb->leg;
              const double ys = 1.0 / (l.r_s_ohm + (2.0 / kDt) * l.l_s_H);
              const double ym = 1.0 / ((2.0 / kDt) * l.l_m_H);
              const bool trap = s.method == net::Integration::kTrapezoidal;
              for (int k = 0; k < 3; ++k) {
                const double u1 = at(v1, tb->p1[k]) - at(v1, tb->q1[k]);
                const double d = u1 / l.n - (at(v1, tb->p2[k]) - at(v1, tb->q2[k]));
                if (trap) {
                  tb->is[k] =
                      ys * (tb->d[k] + d) + ys * ((2.0 / kDt) * l.l_s_H - l.r_s_ohm) * tb->is[k];
                  tb->im[k] = ym * (tb->u1[k] + u1) + tb->im[k];
                } else {
                  tb->is[k] = ys * d + ys * ((2.0 / kDt) * l.l_s_H) * tb->is[k];
                  tb->im[k] = ym * u1 + tb->im[k];
                }
                tb->d[k] = d;
                tb->u1[k] = u1;
                tb->i1[k] = tb->is[k] / l.n + u1 / l.r_m_ohm + tb->im[k];
                tb->i2[k] = -tb->is[k];
              }
            };
            x.oracle_currents = [tb] {
              std::vector<double> i(tb->i1.begin(), tb->i1.end());
              i.insert(i.end(), tb->i2.begin(), tb->i2.end());
              return i;
            };
            x.oracle_tol = 1e-12;
            return x;
          }};
}

// The registry: every kind the network's builders make (network.cpp: addLine -> RL3 or R3 and
// shunt C3; addLoad -> R, L, RL, C, with a star-point R; addSource; addBreaker, addFault and
// the loads' switches -> Switch), and the oracle classes.
std::vector<KindEntry> registry() {
  const Mat3 r3 = net::sequenceToPhase(0.3, 0.9), l3 = net::sequenceToPhase(2e-3, 6e-3);
  return {
      bankRl("R", 0, 3, 8.0, 0.0),
      bankRl("R to ground", 2, kGround, 8.0, 0.0),
      bankRl("L", 1, kGround, 0.0, 20e-3),
      bankRl("RL", 0, 4, 5.0, 10e-3),
      bankC("C", 2, 4, 30e-6),
      bankC("C to ground", 5, kGround, 30e-6),
      bankRl3("RL3", kA, kB, 0.3, 2e-3, 0.9, 6e-3),
      bankRl3("L3", kA, kB, 0.0, 2e-3, 0.0, 6e-3),
      bankRl3("R3 (algebraic)", kA, kB, 6.0, 0.0, 18.0, 0.0),
      bankC3("C3 shunt", kA, net::kGround3),
      bankC3("C3 series", kA, kB),
      source("RL", 0.05, 0.2e-3),
      source("R (algebraic, the builder's default)", 0.05, 0.0),
      switchPole("closed", true),
      switchPole("open", false),
      rlClass<1>("RlBranch<1>/RL (oracle)", one(0), one(3), M1::Constant(5.0), M1::Constant(10e-3),
                 0.0),
      rlClass<1>("RlBranch<1>/L (oracle)", one(1), one(kGround), M1::Zero(), M1::Constant(20e-3),
                 0.0),
      rlClass<1>("RlBranch<1>/R (oracle)", one(1), one(2), M1::Constant(7.0), M1::Zero(), 0.0),
      rlClass<3>("RlBranch<3>/RL (oracle)", kA, kB, r3, l3, 0.0),
      rlClass<3>("RlBranch<3>/R (oracle)", kA, kB, r3, Mat3::Zero(), 0.0),
      rlClass<1>("ControlledSource<1> (oracle)", one(kGround), one(2), M1::Constant(0.01),
                 M1::Constant(0.3e-3), 150.0),
      rlClass<3>("ControlledSource<3> (oracle)", net::kGround3, kB, r3, l3, -90.0),
      capacitorClass<1>("Capacitor<1> (oracle)", one(3), one(kGround), M1::Constant(30e-6)),
      capacitorClass<3>("Capacitor<3> (oracle)", kA, kB, kC3),
      // The builder's vector groups over the six nodes. A Yyn0 needs seven (its winding-1 star
      // point is a node of its own) and the registry's node count is shared with the filter
      // registry (tests/inverters), so its entry puts the star on node 5 and grounds leg c's
      // lv terminal (that leg's winding 2 short-circuited): the three legs' winding-1 stamps
      // into one floating node, the part of Yyn0 the other entries do not have.
      transformerKind("Dyn11", kA, Nodes3{1, 2, 0}, kB, net::kGround3),
      transformerKind("YNyn0", kA, net::kGround3, kB, net::kGround3),
      transformerKind("Yyn0 (star on node 5, lv c grounded)", kA, Nodes3{5, 5, 5},
                      Nodes3{3, 4, kGround}, net::kGround3),
      transformerKind("Dd0", kA, Nodes3{1, 2, 0}, kB, Nodes3{4, 5, 3}),
  };
}

TEST(ElementRegistry, EveryKindConservesOrDissipatesEnergy) {
  for (const KindEntry& k : registry()) checkEnergy(k);
}

TEST(ElementRegistry, EveryKindStampsItsStepMapsJacobian) {
  for (const KindEntry& k : registry()) checkStamp(k);
}

TEST(ElementRegistry, EveryKindMatchesItsOracle) {
  for (const KindEntry& k : registry()) checkOracle(k);
}

// The checks are not tautologies: a kind whose companion is off by 1e-9 in L fails (c), one
// with a stamp that leaves out a conductance fails (b), one that creates energy fails (a).
TEST(ElementRegistry, ChecksCatchAWrongKind) {
  KindEntry wrong_l = bankRl("RL, L off by 1e-9", 0, 4, 5.0, 10e-3);
  wrong_l.make = [] {
    Instance x = bankRl("", 0, 4, 5.0, 10e-3 * (1 + 1e-9)).make();
    Instance o = bankRl("", 0, 4, 5.0, 10e-3).make();
    x.oracle_step = o.oracle_step;
    x.oracle_currents = o.oracle_currents;
    return x;
  };
  testing::TestPartResultArray failures;
  {
    ::testing::ScopedFakeTestPartResultReporter rep(
        ::testing::ScopedFakeTestPartResultReporter::INTERCEPT_ONLY_CURRENT_THREAD, &failures);
    checkOracle(wrong_l);
  }
  EXPECT_GT(failures.size(), 0) << "an L off by 1e-9 passed the oracle check";

  // A stamp missing the conductance: the kind's current map stays Y u, its stamp is half.
  KindEntry half_stamp{"R with half its stamp", [] {
                         Instance x = bankRl("", 0, 3, 8.0, 0.0).make();
                         // The stamp of a 16 ohm resistor, the currents of an 8 ohm one.
                         auto bank = std::make_unique<PassiveBank>("bank", kDt);
                         bank->addRl(0, 3, 16.0, 0.0);
                         struct Mixed : Element {
                           std::unique_ptr<Element> a, b;
                           Mixed(std::unique_ptr<Element> stamp, std::unique_ptr<Element> step)
                               : Element("mixed"), a(std::move(stamp)), b(std::move(step)) {}
                           void stampMatrix(net::MatrixStamper& g) const override {
                             a->stampMatrix(g);
                           }
                           void stampRhs(const StepContext& s, double* rhs) override {
                             b->stampRhs(s, rhs);
                           }
                           void update(const StepContext& s, const double* v) override {
                             b->update(s, v);
                           }
                           void saveState(StateWriter& w) const override { b->saveState(w); }
                           void restoreState(StateReader& r) override { b->restoreState(r); }
                         };
                         x.stepped = std::make_unique<Mixed>(std::move(bank), std::move(x.stepped));
                         return x;
                       }};
  testing::TestPartResultArray stamp_failures;
  {
    ::testing::ScopedFakeTestPartResultReporter rep(
        ::testing::ScopedFakeTestPartResultReporter::INTERCEPT_ONLY_CURRENT_THREAD,
        &stamp_failures);
    checkStamp(half_stamp);
  }
  EXPECT_GT(stamp_failures.size(), 0) << "a stamp of half the conductance passed";

  // A source left on is not passive: the energy check must see it.
  KindEntry active{"a source left on", [] {
                     Instance x = rlClass<1>("", one(kGround), one(2), M1::Constant(0.01),
                                             M1::Constant(0.3e-3), 150.0)
                                      .make();
                     x.sources_off = nullptr;
                     return x;
                   }};
  testing::TestPartResultArray energy_failures;
  {
    ::testing::ScopedFakeTestPartResultReporter rep(
        ::testing::ScopedFakeTestPartResultReporter::INTERCEPT_ONLY_CURRENT_THREAD,
        &energy_failures);
    checkEnergy(active);
  }
  EXPECT_GT(energy_failures.size(), 0) << "a negative resistance passed the passivity check";
}

// Every element kind the builders make has an entry: a network with every builder path, each
// element's class (and, for the passive bank, each item kind it holds) among the registered.
TEST(ElementRegistry, RegistryCoversEveryKindTheBuildersMake) {
  net::Network net(kDt);
  for (const char* b : {"s", "m1", "m2", "m3"}) net.addBus(b);
  net.addSource("grid", "s", net::SourceParams{});
  net.addSource("grid_l", "m3", net::SourceParams{400.0, 50.0, 0.0, 0.05, 1e-3});
  net.addBreaker("brk", "s", "m1", net::SwitchParams{});
  net.addFault("flt", "m2", net::FaultParams{});
  net.addLine("cable", "m1", "m2", net::LineParams{0.05, 0.2e-3, 0.15, 0.6e-3, 0.5e-6, 0.3e-6});
  net.addLine("res", "m2", "m3", net::LineParams{0.5, 0.0, 1.5, 0.0, 0.0, 0.0});
  net.addBus("lv");
  net.addTransformer("xf", "m3", "lv", net::TransformerParams{});
  using C = net::LoadConnection;
  using A = net::LoadArrangement;
  int n = 0;
  for (C c : {C::kStarGrounded, C::kStarFloating, C::kDelta})
    for (A a : {A::kParallel, A::kSeries})
      for (double q : {3e3, -2e3, 0.0})
        net.addLoad("ld" + std::to_string(n++), "m2",
                    net::LoadParams{5e3, q, 400.0, 50.0, c, a, c == C::kStarGrounded ? 1.0 : 0.0});
  const std::set<std::string> entries = [] {
    std::set<std::string> s;
    for (const KindEntry& k : registry()) s.insert(k.name.substr(0, k.name.find('/')));
    return s;
  }();
  for (const std::string& c : entries) {
    if (c.find("(oracle)") == std::string::npos && c.find('<') == std::string::npos) {
      EXPECT_NE(std::find(registeredClasses().begin(), registeredClasses().end(), c),
                registeredClasses().end())
          << c << " is not in registeredClasses()";
    }
  }
  for (const auto& e : net.elements()) {
    const Element& el = *e;
    std::string cls = typeid(el) == typeid(PassiveBank)             ? "PassiveBank"
                      : typeid(el) == typeid(net::ThreePhaseSource) ? "ThreePhaseSource"
                      : typeid(el) == typeid(net::Switch)           ? "Switch"
                      : typeid(el) == typeid(net::Transformer)      ? "Transformer"
                                                                    : typeid(el).name();
    EXPECT_TRUE(entries.count(cls))
        << "element '" << el.name() << "' of class " << cls << " has no registry entry";
  }
  // The bank's items: every one is of a registered kind (a new kind the builders use would
  // leave items outside these five).
  const PassiveBank& bank = *net.passiveBank();
  using K = PassiveBank::Kind;
  int registered = 0;
  for (K k : {K::kResistor, K::kRl, K::kCapacitor, K::kRl3, K::kCapacitor3}) {
    EXPECT_GT(bank.count(k), 0) << "the builders make every kind";
    registered += bank.count(k);
  }
  EXPECT_EQ(registered, bank.size());
}

}  // namespace
}  // namespace mg::test
