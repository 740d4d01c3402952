// The inverter bank's filter and coupling branches as a registry kind (tests/network/
// element_registry.h): energy (dc link at 0 V, so the bridge emf is 0 and the filter passive),
// stamp against the finite-difference Jacobian of its step map at the bus (and, not eliminated,
// filter) nodes, and the bank against the element classes it stands for, per phase:
// ControlledSource<1> (ground -> f, R_lf + L_f, the bank's emf), R_cf (RlBranch<1>) in series
// with C_f (Capacitor<1>) from f to ground, and the coupling RlBranch<1> from f to the bus, with
// the internal nodes solved locally. To 1e-12 relative: the bank writes the same equations in
// other operation orders, legitimately (companion.h): 2 L/dt for the network's (2/dt) L, the drive
// 2E - u0 for (-u0 + E) + E, C_f with R_cf in the capacitor-voltage form (one node fewer), and
// the filter node eliminated by hand. Fidelity `ideal` is not a companion (C_f integrated
// exactly, inverter_bank.h) and is not in the registry.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>

#include "inverters/inverter_bank.h"
#include "network/network.h"
#include "tests/network/element_registry.h"

namespace mg::test {
namespace {

using M1 = Eigen::Matrix<double, 1, 1>;
using net::StepContext;

struct FilterCase {
  const char* name;
  double r_lf, r_cf, r_cpl, l_cpl;
  bool eliminate;
};

// Per phase, the oracle circuit over local nodes 0 f, 1 m (the R_cf - C_f junction; unused
// without R_cf), 2 bus. Prescribed: the bus, and f when it is a network node; the others are
// solved from the elements' own stamps (a dense solve of at most two unknowns).
struct PhaseOracle {
  std::unique_ptr<net::ControlledSource<1>> bridge;
  std::unique_ptr<net::RlBranch<1>> r_cf, coupling;
  std::unique_ptr<net::Capacitor<1>> c_f;
  bool f_prescribed = false;
  double v[3] = {0.0, 0.0, 0.0};

  PhaseOracle(const inv::FilterParams& f, bool f_is_network_node)
      : f_prescribed(f_is_network_node) {
    const auto node = [](int n) { return std::array<NodeId, 1>{n}; };
    bridge = std::make_unique<net::ControlledSource<1>>("bridge", node(net::kGround), node(0),
                                                        M1::Constant(f.r_lf_ohm),
                                                        M1::Constant(f.l_f_H), kDt);
    const int c_node = f.r_cf_ohm > 0.0 ? 1 : 0;
    if (f.r_cf_ohm > 0.0)
      r_cf = std::make_unique<net::RlBranch<1>>("r_cf", node(0), node(1), M1::Constant(f.r_cf_ohm),
                                                M1::Zero(), kDt);
    c_f = std::make_unique<net::Capacitor<1>>("c_f", node(c_node), node(net::kGround),
                                              M1::Constant(f.c_f_F), kDt);
    if (inv::hasCoupling(f))
      coupling = std::make_unique<net::RlBranch<1>>("cpl", node(0), node(2),
                                                    M1::Constant(f.r_coupling_ohm),
                                                    M1::Constant(f.l_coupling_H), kDt);
  }
  std::vector<net::Element*> elements() const {
    std::vector<net::Element*> e{bridge.get(), c_f.get()};
    if (r_cf) e.push_back(r_cf.get());
    if (coupling) e.push_back(coupling.get());
    return e;
  }
  void step(const StepContext& s, double emf, double v_f, double v_bus) {
    bridge->setEmf(M1::Constant(emf));
    net::SparseMatrix m;
    net::MatrixStamper& st = m.beginRecord();
    for (net::Element* e : elements()) e->stampMatrix(st);
    st.add(2, 2, 0.0);  // keep the matrix 3 x 3
    m.build(3);
    Eigen::Matrix3d g = Eigen::Matrix3d::Zero();
    for (int c = 0; c < 3; ++c)
      for (int p = m.colPtr()[c]; p < m.colPtr()[c + 1]; ++p) g(m.rowIdx()[p], c) += m.values()[p];
    double rhs[3] = {0.0, 0.0, 0.0};
    for (net::Element* e : elements()) e->stampRhs(s, rhs);
    std::vector<int> unknown, known{2};
    (f_prescribed || !coupling ? known : unknown).push_back(0);
    if (r_cf) unknown.push_back(1);
    double x[3] = {v_f, 0.0, v_bus};
    if (!coupling) x[0] = v_bus;  // f is the bus node
    const int u = static_cast<int>(unknown.size());
    if (u > 0) {
      Eigen::MatrixXd a(u, u);
      Eigen::VectorXd b(u);
      for (int r = 0; r < u; ++r) {
        b[r] = rhs[unknown[r]];
        for (int k : known) b[r] -= g(unknown[r], k) * x[k];
        for (int c = 0; c < u; ++c) a(r, c) = g(unknown[r], unknown[c]);
      }
      const Eigen::VectorXd sol = a.partialPivLu().solve(b);
      for (int r = 0; r < u; ++r) x[unknown[r]] = sol[r];
    }
    for (int k = 0; k < 3; ++k) v[k] = x[k];
    for (net::Element* e : elements()) e->update(s, x);
  }
};

// A bank of one inverter on bus b1 (nodes 0-2) of a network whose nodes 3-5 are a second bus or,
// not eliminated with a coupling, the filter nodes.
KindEntry filterKind(const FilterCase& fc) {
  return {std::string("InverterBank/") + fc.name, [fc] {
            Instance x;
            auto net = std::make_shared<net::Network>(kDt);
            net->addBus("b1");
            inv::InverterParams p;
            p.bus = "b1";
            p.filter.r_lf_ohm = fc.r_lf;
            p.filter.r_cf_ohm = fc.r_cf;
            p.filter.r_coupling_ohm = fc.r_cpl;
            p.filter.l_coupling_H = fc.l_cpl;
            const bool coupled = inv::hasCoupling(p.filter);
            auto bank = std::make_unique<inv::InverterBank>(*net, kDt);
            bank->setLocalElimination(fc.eliminate);
            bank->add(p);
            if (net->nodeCount() < kNodes) net->addBus("b2");
            EXPECT_EQ(net->nodeCount(), kNodes);
            inv::InverterBank* b = bank.get();
            const net::Nodes3 bus = b->busNodes(0), f = b->filterNodes(0);
            // Not eliminated, the coupling current (not a signal) would be needed at f and at
            // the bus: the registry takes the eliminated form, the one the builder makes.
            EXPECT_TRUE(!coupled || fc.eliminate);
            const bool f_node = false;
            // Ports: per phase the coupling (f -> bus) when f is a node, else the bus current
            // -i_o drawn from the bus; then the bridge current i_f (ground -> f) and C_f's.
            x.stepped = std::move(bank);
            x.currents = [b, net] {  // (keeps the network alive with the bank)
              std::vector<double> out;
              for (int j = 0; j < 3; ++j) {
                const double i_f = *b->signal(0, inv::Signal::kIf, j);
                const double i_o = *b->signal(0, inv::Signal::kIo, j);
                out.insert(out.end(), {i_o, i_f, i_f - i_o});
              }
              return out;
            };
            // Ports (compared by position; the filter node is internal): per phase i_o, i_f, i_c.
            for (int j = 0; j < 3; ++j)
              for (int k = 0; k < 3; ++k) x.ports.push_back({net::kGround, net::kGround});
            // The current drawn from the bus: -i_o (eliminated, i_o = i_f - i_c equals the
            // coupling current up to the rounding of the local solve of f, by KCL there).
            x.nodal = [b, bus](int nodes) {
              std::vector<double> out(nodes, 0.0);
              for (int j = 0; j < 3; ++j) out[bus[j]] -= *b->signal(0, inv::Signal::kIo, j);
              return out;
            };
            auto phases = std::make_shared<std::vector<PhaseOracle>>();
            for (int j = 0; j < 3; ++j) phases->emplace_back(p.filter, f_node);
            x.oracle_step = [b, phases, bus, f, f_node](const StepContext& s, const double*,
                                                        const double* v1) {
              for (int j = 0; j < 3; ++j)
                (*phases)[j].step(s, *b->signal(0, inv::Signal::kEmf, j), f_node ? v1[f[j]] : 0.0,
                                  v1[bus[j]]);
            };
            x.oracle_currents = [phases] {
              std::vector<double> out;
              for (const PhaseOracle& o : *phases) {
                const double i_f = o.bridge->current()[0], i_c = o.c_f->current()[0];
                out.insert(out.end(), {i_f - i_c, i_f, i_c});
              }
              return out;
            };
            x.oracle_tol = 1e-12;
            x.sources_off = [b] { b->setDcVoltage(0, 0.0); };
            return x;
          }};
}

std::vector<KindEntry> filterRegistry() {
  return {
      filterKind({"LC at the bus node (Table I, R = 0)", 0.0, 0.0, 0.0, 0.0, true}),
      filterKind({"LC + R_cf + coupling R-L, eliminated", 0.01, 0.05, 0.02, 0.2e-3, true}),
      filterKind({"LC + coupling R alone, eliminated", 0.0, 0.0, 0.05, 0.0, true}),
  };
}

TEST(FilterRegistry, InverterBankIsARegisteredClass) {
  const auto& c = registeredClasses();
  EXPECT_NE(std::find(c.begin(), c.end(), "InverterBank"), c.end());
  for (const KindEntry& k : filterRegistry()) EXPECT_EQ(k.name.rfind("InverterBank/", 0), 0u);
}

TEST(FilterRegistry, FilterConservesOrDissipatesEnergyWithTheBridgeAtZero) {
  for (const KindEntry& k : filterRegistry()) checkEnergy(k);
}

TEST(FilterRegistry, FilterStampsItsStepMapsJacobian) {
  for (const KindEntry& k : filterRegistry()) checkStamp(k);
}

TEST(FilterRegistry, FilterMatchesTheElementClasses) {
  for (const KindEntry& k : filterRegistry()) checkOracle(k);
}

}  // namespace
}  // namespace mg::test
