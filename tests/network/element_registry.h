// The registry of element kinds the solver steps, and the checks every kind goes through
// (tests/network/element_registry_test.cpp runs the network's kinds, tests/inverters and
// tests/cases add theirs). A kind is driven at its node voltages by a prescribed waveform (two
// harmonics, every node its own phase), in the solver's interval sequence (trapezoidal steps,
// and pairs of backward-Euler half steps at the discontinuities), element by element, without a
// solve, so that every difference is the element's own:
//   (a) energy: h the interval, u and i the branch voltages and currents at its ends. The
//       trapezoidal rule integrates L di/dt = u - R i and C du/dt = i so that, exactly,
//         Delta(1/2 i'L i) = h ubar'ibar - h ibar'R ibar,   Delta(1/2 u'C u) = h ubar'ibar
//       (ubar = (u0 + u1)/2, ibar = (i0 + i1)/2), and backward Euler so that
//         Delta(1/2 i'L i) = h u1'i1 - h i1'R i1 - 1/2 (i1 - i0)'L (i1 - i0)  (C: likewise).
//       So per interval the stored energy never increases by more than the energy delivered as
//       the rule counts it, W = h ubar'ibar (trapezoidal) or h u1'i1 (BE); with R = 0 the
//       trapezoidal balance is an equality; with sources off, W summed over whole periods from
//       the zero state is >= 0 (a passive element absorbs). Tolerance: E and W each carry a few
//       ulp of the peak stored energy and of |W|; 1e-11 of the peak energy per interval.
//   (b) stamp: the stamped conductance matrix against the finite-difference Jacobian of the
//       element's current-voltage step map v1 -> I(v1) (I_n the current drawn from node n),
//       from the same state (saveState/restoreState) perturbed by delta = 1 V per node: the
//       map is affine in v1, so the difference quotient is exact up to the rounding of I,
//       a few ulp of |I|max, over delta; tolerance 1e3 eps (|I|max / delta + |G|max).
//   (c) oracle: the stepped kind against its reference (the element class it replaces, or the
//       textbook form of its header equation), bit for bit, or to a stated relative tolerance
//       where the operation order legitimately differs (the entry says where).
#pragma once

#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <limits>
#include <memory>
#include <numbers>
#include <string>
#include <vector>

#include "network/element.h"
#include "network/executor.h"
#include "network/sparse.h"

namespace mg::test {

using net::NodeId;

// The element classes the solver steps, each with its registry entries: the network's in
// element_registry_test.cpp (entries named "<class>/..."), InverterBank's in
// tests/inverters/filter_registry_test.cpp. OuterLoops and ZipLoad have no companion
// (noCompanionClasses below; tests/cases/element_registry_coverage_test.cpp checks that). Each of
// those tests checks that its entries' classes are these; the coverage test checks that every
// element of every shipped case is of one of them.
inline const std::vector<std::string>& registeredClasses() {
  static const std::vector<std::string> k{"PassiveBank", "ThreePhaseSource", "Switch",
                                          "InverterBank", "Transformer"};
  return k;
}
// Registered classes that no shipped case can contain yet (the case schema has no element of
// theirs): tests/cases/element_registry_coverage_test.cpp does not ask the cases to exercise
// them. None at present.
inline const std::vector<std::string>& notYetInCases() {
  static const std::vector<std::string> k{};
  return k;
}
// Element classes with no companion of their own, so no registry entry: each must stamp no
// conductance (the coverage test checks it). OuterLoops (sync/) stamps nothing; ZipLoad
// (network/zip_load.h) is an explicit current source beside its load's passive-bank legs (which
// the PassiveBank entries check), one step behind, reading the bank's currents: the registry's
// energy, stamp and oracle checks do not apply to it, and tests/network/zip_load_test.cpp checks
// it against the ZIP law, at a fault, behind a weak source, across a snapshot, for any thread
// count and for allocation.
inline const std::vector<std::string>& noCompanionClasses() {
  static const std::vector<std::string> k{"OuterLoops", "ZipLoad"};
  return k;
}

// A branch of a kind: its current runs from f to t.
struct Port {
  NodeId f, t;
};

// One instance of a kind, built over nodes 0 .. nodes-1.
struct Instance {
  std::unique_ptr<net::Element> stepped;  // as the solver steps it
  std::vector<Port> ports;
  std::function<std::vector<double>()> currents;  // per port, of `stepped`, at the last update
  // The reference: advanced over the same intervals and voltages; its currents per port.
  std::function<void(const net::StepContext&, const double* v0, const double* v1)> oracle_step;
  std::function<std::vector<double>()> oracle_currents;
  double oracle_tol = 0.0;            // relative to each port's peak current; 0: bit for bit
  bool lossless = false;              // pure L or C: the trapezoidal energy balance is an equality
  std::function<void()> sources_off;  // null: the kind has no source
  // A kind whose nodal currents are not in its ports (an eliminated node): the current drawn
  // from each node. Default: from the ports.
  std::function<std::vector<double>(int nodes)> nodal;
};

struct KindEntry {
  std::string name;  // "<element class>/<item kind>"
  std::function<Instance()> make;
};

inline constexpr int kNodes = 6;
inline constexpr double kDt = 5e-6, kF = 50.0;

// The prescribed node voltages at time t.
inline std::vector<double> driveAt(double t, double scale = 1.0) {
  std::vector<double> v(kNodes);
  const double w = 2 * std::numbers::pi * kF;
  for (int n = 0; n < kNodes; ++n)
    v[n] = scale * (300.0 * std::sin(w * t + 0.9 * n) + 40.0 * std::sin(5 * w * t + 2.0 * n + 0.3));
  return v;
}

// The solver's interval sequence: two BE half steps at steps 0 and kDiscontinuity, else one
// trapezoidal step, for `steps` steps.
inline constexpr int kDiscontinuity = 777;
inline std::vector<net::StepContext> intervals(int steps, net::Executor* ex) {
  std::vector<net::StepContext> out;
  for (int k = 0; k < steps; ++k) {
    const double t0 = k * kDt, t1 = (k + 1) * kDt;
    if (k == 0 || k == kDiscontinuity) {
      const double tm = t0 + 0.5 * kDt;
      out.push_back({t0, tm, 0.5 * kDt, net::Integration::kBackwardEuler, ex});
      out.push_back({tm, t1, 0.5 * kDt, net::Integration::kBackwardEuler, ex});
    } else {
      out.push_back({t0, t1, kDt, net::Integration::kTrapezoidal, ex});
    }
  }
  return out;
}

inline std::vector<double> nodalCurrents(const Instance& x) {
  if (x.nodal) return x.nodal(kNodes);
  std::vector<double> out(kNodes, 0.0);
  const std::vector<double> i = x.currents();
  for (std::size_t k = 0; k < x.ports.size(); ++k) {
    if (x.ports[k].f >= 0) out[x.ports[k].f] += i[k];
    if (x.ports[k].t >= 0) out[x.ports[k].t] -= i[k];
  }
  return out;
}

// One interval of the element alone: beginStep at a full step's start, the history, the update.
inline void advance(net::Element& e, const net::StepContext& s, const std::vector<double>& v0,
                    const std::vector<double>& v1, bool first_of_step) {
  std::vector<double> rhs(kNodes, 0.0);
  if (first_of_step) {
    const net::StepContext full{s.t0_s, s.t0_s + kDt, kDt, net::Integration::kTrapezoidal,
                                s.executor};
    e.beginStep(full, v0.data());
  }
  e.stampRhs(s, rhs.data());
  e.update(s, v1.data());
}

// An interval that starts a network step (its t0 on the step grid): beginStep runs before it.
inline bool firstOfStep(const std::vector<net::StepContext>& iv, std::size_t k) {
  const double steps = iv[k].t0_s / kDt;
  return std::abs(steps - std::round(steps)) < 1e-6;
}

// The stamped conductances, dense.
inline std::vector<double> stampedMatrix(const net::Element& e) {
  net::SparseMatrix m;
  e.stampMatrix(m.beginRecord());
  m.build(kNodes);
  std::vector<double> g(kNodes * kNodes, 0.0);
  for (int c = 0; c < kNodes; ++c)
    for (int p = m.colPtr()[c]; p < m.colPtr()[c + 1]; ++p)
      g[m.rowIdx()[p] * kNodes + c] += m.values()[p];
  return g;
}

inline double dotv(const std::vector<double>& a, const std::vector<double>& b) {
  double s = 0.0;
  for (std::size_t k = 0; k < a.size(); ++k) s += a[k] * b[k];
  return s;
}

// (a) with sources off: per interval Delta E <= W + tol, equality when lossless; sum W >= 0.
inline void checkEnergy(const KindEntry& kind) {
  SCOPED_TRACE(kind.name + ": energy");
  Instance x = kind.make();
  if (x.sources_off) x.sources_off();
  net::Executor ex(1);
  const int steps = 2000;  // 10 periods at 50 Hz
  const auto iv = intervals(steps, &ex);
  std::vector<double> v0 = driveAt(0.0), i0 = nodalCurrents(x);
  double e0 = x.stepped->storedEnergy(), e_peak = 0.0, w_sum = 0.0, worst_excess = 0.0,
         worst_gap = 0.0, w_abs = 0.0;
  std::vector<double> excess;
  for (std::size_t k = 0; k < iv.size(); ++k) {
    const std::vector<double> v1 = driveAt(iv[k].t1_s);
    advance(*x.stepped, iv[k], v0, v1, firstOfStep(iv, k));
    const std::vector<double> i1 = nodalCurrents(x);
    const double e1 = x.stepped->storedEnergy();
    double w;
    if (iv[k].method == net::Integration::kTrapezoidal) {
      std::vector<double> ub(kNodes), ib(kNodes);
      for (int n = 0; n < kNodes; ++n) {
        ub[n] = 0.5 * (v0[n] + v1[n]);
        ib[n] = 0.5 * (i0[n] + i1[n]);
      }
      w = iv[k].h_s * dotv(ub, ib);
      if (x.lossless) worst_gap = std::max(worst_gap, std::abs((e1 - e0) - w));
    } else {
      w = iv[k].h_s * dotv(v1, i1);
    }
    excess.push_back((e1 - e0) - w);
    w_sum += w;
    w_abs = std::max(w_abs, std::abs(w));
    e_peak = std::max(e_peak, e1);
    e0 = e1;
    v0 = v1;
    i0 = i1;
  }
  for (double d : excess) worst_excess = std::max(worst_excess, d);
  const double scale = std::max(e_peak, w_abs);
  ASSERT_GT(scale, 0.0);
  EXPECT_LE(worst_excess, 1e-11 * scale) << "stored energy rose beyond the delivered energy";
  if (x.lossless) {
    EXPECT_GT(e_peak, 0.0);
    EXPECT_LE(worst_gap, 1e-11 * scale) << "lossless: the trapezoidal balance is an equality";
  }
  EXPECT_GE(w_sum, -1e-11 * scale * static_cast<double>(iv.size())) << "not passive";
}

// (b) the stamp against the finite-difference Jacobian of the step map, at a few instants.
inline void checkStamp(const KindEntry& kind) {
  SCOPED_TRACE(kind.name + ": stamp");
  Instance x = kind.make();
  net::Executor ex(1);
  const auto iv = intervals(300, &ex);
  const std::vector<double> g = stampedMatrix(*x.stepped);
  double g_max = 0.0;
  for (double a : g) g_max = std::max(g_max, std::abs(a));
  ASSERT_GT(g_max, 0.0);
  std::vector<double> v0 = driveAt(0.0);
  int checked = 0;
  for (std::size_t k = 0; k < iv.size(); ++k) {
    const std::vector<double> v1 = driveAt(iv[k].t1_s);
    std::vector<double> rhs(kNodes, 0.0);
    if (firstOfStep(iv, k)) {
      const net::StepContext full{iv[k].t0_s, iv[k].t0_s + kDt, kDt, net::Integration::kTrapezoidal,
                                  &ex};
      x.stepped->beginStep(full, v0.data());
    }
    x.stepped->stampRhs(iv[k], rhs.data());
    if (k == 1 || k == 2 || k == 150 || k == 299) {  // BE, trapezoidal after it, and later
      StateWriter w;
      x.stepped->saveState(w);
      auto restore = [&] {
        StateReader r(w.buffer().data(), w.buffer().size());
        x.stepped->restoreState(r);
      };
      x.stepped->update(iv[k], v1.data());
      const std::vector<double> base = nodalCurrents(x);
      double i_max = 0.0;
      for (double a : base) i_max = std::max(i_max, std::abs(a));
      const double delta = 1.0;
      const double eps = std::numeric_limits<double>::epsilon();
      const double tol = 1e3 * eps * (i_max / delta + g_max);
      for (int m = 0; m < kNodes; ++m) {
        restore();
        std::vector<double> vp = v1;
        vp[m] += delta;
        x.stepped->update(iv[k], vp.data());
        const std::vector<double> pert = nodalCurrents(x);
        for (int n = 0; n < kNodes; ++n)
          EXPECT_NEAR((pert[n] - base[n]) / delta, g[n * kNodes + m], tol)
              << "G(" << n << ", " << m << ") at interval " << k;
      }
      restore();
      ++checked;
    }
    x.stepped->update(iv[k], v1.data());
    v0 = v1;
  }
  EXPECT_EQ(checked, 4);
}

// (c) the stepped kind against its oracle, port by port.
inline void checkOracle(const KindEntry& kind) {
  SCOPED_TRACE(kind.name + ": oracle");
  Instance x = kind.make();
  ASSERT_TRUE(x.oracle_step && x.oracle_currents) << "every kind has an oracle";
  net::Executor ex(1);
  const auto iv = intervals(2000, &ex);
  std::vector<double> v0 = driveAt(0.0);
  std::vector<double> peak(x.ports.size(), 0.0), diff(x.ports.size(), 0.0);
  int bit_differences = 0;
  for (std::size_t k = 0; k < iv.size(); ++k) {
    const std::vector<double> v1 = driveAt(iv[k].t1_s);
    advance(*x.stepped, iv[k], v0, v1, firstOfStep(iv, k));
    x.oracle_step(iv[k], v0.data(), v1.data());
    const std::vector<double> a = x.currents(), b = x.oracle_currents();
    ASSERT_EQ(a.size(), x.ports.size());
    ASSERT_EQ(b.size(), x.ports.size());
    for (std::size_t p = 0; p < a.size(); ++p) {
      peak[p] = std::max(peak[p], std::abs(b[p]));
      diff[p] = std::max(diff[p], std::abs(a[p] - b[p]));
      if (std::bit_cast<std::uint64_t>(a[p]) != std::bit_cast<std::uint64_t>(b[p]))
        ++bit_differences;
    }
    v0 = v1;
  }
  double worst = 0.0;
  for (std::size_t p = 0; p < peak.size(); ++p) {
    worst = std::max(worst, diff[p] / peak[p]);
    ASSERT_GT(peak[p], 0.0) << "port " << p;
    if (x.oracle_tol == 0.0) {
      EXPECT_EQ(diff[p], 0.0) << "port " << p;
    } else {
      EXPECT_LE(diff[p] / peak[p], x.oracle_tol) << "port " << p;
    }
  }
  if (x.oracle_tol == 0.0) {
    EXPECT_EQ(bit_differences, 0);
  }
  if (std::getenv("MG_REGISTRY_VERBOSE"))
    std::printf("%-50s worst relative difference %.3g, %d values not bit-identical\n",
                kind.name.c_str(), worst, bit_differences);
}

inline void checkKind(const KindEntry& kind) {
  checkEnergy(kind);
  checkStamp(kind);
  checkOracle(kind);
}

}  // namespace mg::test
