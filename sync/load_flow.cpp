#include "sync/load_flow.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <memory>
#include <vector>

#include <Eigen/Dense>
#include <Eigen/SparseLU>

#include "core/error.h"
#include "network/zip_load.h"

namespace mg::sync {
namespace {

using net::Complex;
using CVec = Eigen::VectorXcd;
using SpMat = Eigen::SparseMatrix<Complex>;

constexpr double kTwoPiLF = 6.283185307179586;
const Complex kA2 = std::polar(1.0, -kTwoPiLF / 3.0);  // phase b of a positive set
const Complex kA1 = std::polar(1.0, kTwoPiLF / 3.0);   // phase c
const std::array<Complex, 3> kPhase{Complex(1.0), kA2, kA1};

std::string fmt(double x) {
  char b[32];
  std::snprintf(b, sizeof b, "%.6g", x);
  return b;
}

enum class Law { kDroop, kVsm, kIsochronous, kFixed };

// One inverter as the load flow sees it.
struct Unit {
  std::string name;
  Law law = Law::kFixed;
  std::array<int, 3> src{};  // the nodes its source holds (filter node), in the phasor system
  double f_set = 50, e_set = 0, p_set = 0, q_set = 0;
  double k_f = 0;  // [Hz/W] frequency droop (droop m_p, VSM f_n / (D S_n))
  double n_q = 0;  // [V/var]
  double f_min = 0, f_max = 1e30, e_min = 0, e_max = 1e30;
  double theta_fixed = 0;  // [rad] fixed reference's angle at t0 (or theta0)
  bool angle_free = false, mag_free = false;
  int x_angle = -1, x_mag = -1;  // unknown indices
};

// A phasor system's sparse LU that keeps its analysis (the COLAMD ordering and elimination tree,
// functions of the pattern only) while the pattern stays the same: the load flow builds the
// network anew at each frequency it tries, with the same entries and new values. The same
// factors, to the bit, as a fresh analyzePattern and factorize.
class PhasorLu {
 public:
  // False if the matrix is singular.
  bool factorize(const SpMat& a) {
    const auto nnz = static_cast<std::size_t>(a.nonZeros());
    const auto outer = static_cast<std::size_t>(a.outerSize()) + 1;
    const bool same = analysed_ && a.rows() == rows_ && outer_.size() == outer &&
                      inner_.size() == nnz &&
                      std::equal(outer_.begin(), outer_.end(), a.outerIndexPtr()) &&
                      std::equal(inner_.begin(), inner_.end(), a.innerIndexPtr());
    if (!same) {
      lu_.analyzePattern(a);
      analysed_ = true;
      rows_ = a.rows();
      outer_.assign(a.outerIndexPtr(), a.outerIndexPtr() + outer);
      inner_.assign(a.innerIndexPtr(), a.innerIndexPtr() + nnz);
      ++analyses_;
    }
    lu_.factorize(a);
    return lu_.info() == Eigen::Success;
  }
  const Eigen::SparseLU<SpMat>& lu() const { return lu_; }
  int analyses() const { return analyses_; }

 private:
  Eigen::SparseLU<SpMat> lu_;
  bool analysed_ = false;
  Eigen::Index rows_ = 0;
  std::vector<int> outer_, inner_;  // the analysed pattern (compressed)
  int analyses_ = 0;
};

// The phasor system: the network's nodes, then 3 per eliminated filter node. Rows of the nodes
// an inverter holds are replaced by identity rows (their voltage is given). Factorised by `lu`,
// which it uses until `lu` factorises another system.
class PhasorSystem {
 public:
  PhasorSystem(const net::Network& net, const inv::InverterBank* bank, const OuterLoops* outer,
               std::vector<Unit>& units, double omega, double omega_eff, double t0, PhasorLu& lu)
      : at_{nullptr, omega, omega_eff, t0, 0.0}, lu_(&lu) {
    int n = net.nodeCount();
    if (bank)
      for (int k = 0; k < bank->size(); ++k)
        if (bank->filterNodes(k)[0] < 0 && inv::hasCoupling(bank->params(k).filter)) n += 3;
    n_ = n;
    net::PhasorStamper y(n);
    for (const auto& e : net.elements()) {
      if (e.get() == bank || e.get() == outer) continue;
      if (!e->hasPhasorModel())
        throw InputError("steady-state initialisation: element '" + e->name() +
                         "' has no phasor model (use solver.init FLAT)");
      e->stampPhasor(y, at_);
    }
    int extra = net.nodeCount();
    fixed_.assign(n, -1);
    if (bank) {
      for (int k = 0; k < bank->size(); ++k) {
        const auto& f = bank->params(k).filter;
        const auto bus = bank->busNodes(k);
        std::array<int, 3> src{};
        if (inv::hasCoupling(f)) {
          const auto fn = bank->filterNodes(k);
          for (int p = 0; p < 3; ++p) src[p] = fn[p] >= 0 ? fn[p] : extra++;
          const Complex yc = 1.0 / Complex(f.r_coupling_ohm, omega_eff * f.l_coupling_H);
          for (int p = 0; p < 3; ++p) y.admittance(src[p], bus[p], yc);
        } else {
          for (int p = 0; p < 3; ++p) src[p] = bus[p];
        }
        for (int p = 0; p < 3; ++p) {
          if (fixed_[src[p]] >= 0)
            throw InputError("steady-state initialisation: inverters '" +
                             units[fixed_[src[p]]].name + "' and '" + units[k].name +
                             "' both hold the voltage of node " + net.nodeName(bus[p]) +
                             " (no impedance between them)");
          fixed_[src[p]] = k;
        }
        units[k].src = src;
      }
    }
    rhs_ = CVec::Zero(n);
    for (int i = 0; i < n; ++i) rhs_[i] = y.rhs()[i];
    y_.resize(n, n);
    y_.setFromTriplets(y.triplets().begin(), y.triplets().end());
    std::vector<Eigen::Triplet<Complex>> t;
    t.reserve(y.triplets().size() + n);
    for (const auto& x : y.triplets())
      if (fixed_[x.row()] < 0) t.push_back(x);
    for (int i = 0; i < n; ++i) {
      if (fixed_[i] >= 0) t.emplace_back(i, i, Complex(1.0));
      if (fixed_[i] < 0) t.emplace_back(i, i, Complex(0.0));  // keep the diagonal in the pattern
    }
    SpMat a(n, n);
    a.setFromTriplets(t.begin(), t.end());
    a.makeCompressed();
    if (!lu.factorize(a))
      throw InputError(
          "steady-state initialisation: the phasor network is singular (an island with no "
          "source or inverter, or with no path to ground?)");
  }

  int nodes() const { return n_; }
  // The node phasors for the inverters' sources V (phase a) and the grid sources (grid: their
  // currents included).
  CVec solve(const std::vector<Unit>& units, const std::vector<Complex>& v_src, bool grid) const {
    CVec b = CVec::Zero(n_);
    for (int i = 0; i < n_; ++i)
      if (fixed_[i] < 0 && grid) b[i] = rhs_[i];
    for (std::size_t k = 0; k < units.size(); ++k)
      for (int p = 0; p < 3; ++p) b[units[k].src[p]] = v_src[k] * kPhase[p];
    return lu_->lu().solve(b);
  }
  Eigen::MatrixXcd solveBlock(const Eigen::MatrixXcd& b) const { return lu_->lu().solve(b); }
  // The currents each inverter injects into its source nodes for the node phasors x.
  std::array<Complex, 3> currents(const CVec& x, const Unit& u, bool grid) const {
    std::array<Complex, 3> out{};
    for (int p = 0; p < 3; ++p) {
      const int r = u.src[p];
      out[p] = row(r, x) - (grid ? rhs_[r] : Complex(0.0));
    }
    return out;
  }
  const net::PhasorSolution& at() const { return at_; }
  // Row r of the network's admittance as the elements stamped it (a held node's too, not its
  // identity row): f(column, value) for each entry.
  template <class F>
  void forRow(int r, F&& f) const {
    // y_ is column-major: the row through the transpose, kept once.
    if (yt_.rows() == 0) yt_ = y_.transpose();
    for (SpMat::InnerIterator it(yt_, r); it; ++it) f(static_cast<int>(it.index()), it.value());
  }
  int heldBy(int node) const { return fixed_[node]; }  // the unit holding it, or -1

 private:
  Complex row(int r, const CVec& x) const {
    Complex s = 0.0;
    forRow(r, [&](int j, Complex y) { s += y * x[j]; });
    return s;
  }
  net::PhasorSolution at_;
  int n_ = 0;
  std::vector<int> fixed_;
  CVec rhs_;
  SpMat y_;
  mutable SpMat yt_;
  const PhasorLu* lu_;
};

// J_k = sum_p conj(a_p) I_kp: S_k = V_k conj(J_k) for a balanced source V_k.
Complex seqCurrent(const std::array<Complex, 3>& i) {
  return std::conj(kPhase[0]) * i[0] + std::conj(kPhase[1]) * i[1] + std::conj(kPhase[2]) * i[2];
}

// The reduced network at one frequency: J = Y V + Jg.
struct Reduced {
  Eigen::MatrixXcd y;
  CVec jg;
};

Reduced reduce(const PhasorSystem& sys, const std::vector<Unit>& units) {
  const int n = static_cast<int>(units.size());
  Reduced r;
  r.y.resize(n, n);
  r.jg.resize(n);
  std::vector<Complex> v(n, Complex(0.0));
  const CVec xg = sys.solve(units, v, true);
  for (int k = 0; k < n; ++k) r.jg[k] = seqCurrent(sys.currents(xg, units[k], true));
  // One unit source at a time, solved in blocks of columns (the supernodal solve is much
  // faster on a block than column by column).
  constexpr int kBlock = 64;
  Eigen::MatrixXcd b(sys.nodes(), kBlock);
  for (int j0 = 0; j0 < n; j0 += kBlock) {
    const int cols = std::min(kBlock, n - j0);
    b.setZero();
    for (int c = 0; c < cols; ++c)
      for (int p = 0; p < 3; ++p) b(units[j0 + c].src[p], c) = kPhase[p];
    const Eigen::MatrixXcd x = sys.solveBlock(b);
    for (int c = 0; c < cols; ++c) {
      const CVec xc = x.col(c);
      for (int k = 0; k < n; ++k) r.y(k, j0 + c) = seqCurrent(sys.currents(xc, units[k], false));
    }
  }
  return r;
}

// The units of the bank with their laws (InputError for what the load flow does not model).
std::vector<Unit> makeUnits(const inv::InverterBank* bank, const OuterLoops* outer) {
  std::vector<Unit> units;
  if (!bank) return units;
  if (outer && outer->hasPcc() && !outer->pccClosed())
    throw InputError(
        "steady-state initialisation does not model a PCC synchroniser with its breaker open "
        "(the island and the grid run at different frequencies and the synchroniser has no "
        "equilibrium before they match): use solver.init FLAT");
  if (outer && outer->secondaryEnabled())
    throw InputError(
        "steady-state initialisation does not model secondary frequency restoration: use "
        "solver.init FLAT");
  for (int k = 0; k < bank->size(); ++k) {
    Unit u;
    const auto& ip = bank->params(k);
    u.name = ip.name;
    const int m = outer ? outer->unitOf(k) : -1;
    if (m < 0) {
      u.law = Law::kFixed;
      u.f_set = ip.reference.f_Hz;
      u.e_set = ip.reference.v_rms_V;
      u.theta_fixed = bank->referenceAngle(k, 0.0);
      units.push_back(u);
      continue;
    }
    const OuterLoopParams& op = outer->params(m);
    const Setpoints& sp = outer->setpoints(m);
    u.f_set = sp.f_Hz;
    u.e_set = sp.e_V;
    u.p_set = sp.p_W;
    u.q_set = sp.q_var;
    u.theta_fixed = op.theta0_rad;
    switch (outer->mode(m)) {
      case OuterMode::kDroop: {
        const DroopParams& d = op.droop;
        u.law = Law::kDroop;
        u.k_f = d.p_droop_pct / 100.0 * d.rating.f_nominal_Hz / d.rating.s_rated_VA;
        u.n_q = d.q_droop_pct / 100.0 * d.rating.e_nominal_V / d.rating.s_rated_VA;
        u.f_min = d.f_min_Hz, u.f_max = d.f_max_Hz, u.e_min = d.e_min_V, u.e_max = d.e_max_V;
        break;
      }
      case OuterMode::kVsm: {
        const VsmParams& v = op.vsm;
        if (!(v.damping_pu > 0.0))
          throw InputError("steady-state initialisation: the VSM of '" + u.name +
                           "' has no damping (damping_pu 0), so no steady-state droop: use "
                           "solver.init FLAT");
        u.law = Law::kVsm;
        u.k_f = v.rating.f_nominal_Hz / (v.damping_pu * v.rating.s_rated_VA);
        u.n_q = v.q_droop_pct / 100.0 * v.rating.e_nominal_V / v.rating.s_rated_VA;
        u.f_min = v.f_min_Hz, u.f_max = v.f_max_Hz, u.e_min = v.e_min_V, u.e_max = v.e_max_V;
        break;
      }
      case OuterMode::kIsochronous:
        u.law = Law::kIsochronous;
        break;
    }
    units.push_back(u);
  }
  return units;
}

std::vector<const net::ThreePhaseSource*> sourcesOf(const net::Network& net) {
  std::vector<const net::ThreePhaseSource*> out;
  for (const auto& e : net.elements())
    if (const auto* s = dynamic_cast<const net::ThreePhaseSource*>(e.get())) out.push_back(s);
  return out;
}

// The frequency the case fixes (NaN if none): sources, fixed references and isochronous units
// must agree.
double fixedOmega(const std::vector<const net::ThreePhaseSource*>& sources,
                  const std::vector<Unit>& units) {
  double w = std::nan("");
  std::string who;
  auto take = [&](double wk, const std::string& name) {
    if (std::isnan(w)) {
      w = wk;
      who = name;
    } else if (std::abs(wk - w) > 1e-12 * w) {
      throw InputError("steady-state initialisation: " + who + " and " + name +
                       " fix different frequencies (" + fmt(w / kTwoPiLF) + " and " +
                       fmt(wk / kTwoPiLF) + " Hz): there is no steady state; use solver.init FLAT");
    }
  };
  for (const auto* s : sources) take(s->omega_rad_s(), "source '" + s->name() + "'");
  for (const Unit& u : units)
    if (u.law == Law::kFixed || u.law == Law::kIsochronous)
      take(kTwoPiLF * u.f_set, "inverter '" + u.name + "'");
  return w;
}

struct Newton {
  const net::Network& net;
  const inv::InverterBank* bank;
  const OuterLoops* outer;
  double dt, t0;
  std::vector<Unit>& units;
  bool sparse = false;  // LoadFlowMethod: no reduced network, the Newton matrix sparse
  bool w_free = false;
  int x_w = -1, nx = 0;
  PhasorLu lu_w{}, lu_h{};  // the factors of sys and of the system at w + h, ordered once
  std::unique_ptr<PhasorSystem> sys{}, sys_h{};  // at w, and at w + h (sparse path)
  Reduced red{}, red_h{};                        // at w and at w + h (dense path)
  double w_built = -1.0, h = 0.0;
  bool need_derivative = false;  // the next build also solves at w + h
  int systems = 0;               // phasor systems built

  double eff(double w) const { return dt > 0.0 ? net::warpedOmega(w, dt) : w; }
  void build(double w) {
    if (w != w_built) {
      sys = std::make_unique<PhasorSystem>(net, bank, outer, units, w, eff(w), t0, lu_w);
      ++systems;
      if (!sparse) red = reduce(*sys, units);
      w_built = w;
    }
    if (w_free && need_derivative) {
      need_derivative = false;
      h = 1e-6 * w;
      auto at_h =
          std::make_unique<PhasorSystem>(net, bank, outer, units, w + h, eff(w + h), t0, lu_h);
      ++systems;
      if (sparse)
        sys_h = std::move(at_h);
      else
        red_h = reduce(*at_h, units);
    }
  }
  // Every unit's J_k for the sources v at w (or at w + h): through the reduced network (dense
  // path) or one solve of the phasor network (sparse path); the same by linearity.
  CVec currents(const std::vector<Complex>& v, bool at_h) const {
    const int n = static_cast<int>(units.size());
    if (!sparse) {
      const Reduced& r = at_h ? red_h : red;
      return r.y * Eigen::Map<const CVec>(v.data(), n) + r.jg;
    }
    const PhasorSystem& s = at_h ? *sys_h : *sys;
    const CVec x = s.solve(units, v, true);
    CVec j(n);
    for (int k = 0; k < n; ++k) j[k] = seqCurrent(s.currents(x, units[k], true));
    return j;
  }
  // dJ/dw by the difference quotient over h (after a build with need_derivative), jn = J at w.
  CVec currentsDerivative(const std::vector<Complex>& v, const CVec& jn) const {
    return (currents(v, true) - jn) / h;
  }
};

// The sparse path's Newton matrix: the laws' linearisation and the phasor network's in one real
// system, so that the reduced network (dense, N x N) is never formed. Unknowns: the Newton's
// (columns 0 .. nx - 1, as the dense Jacobian's), then Re and Im of every node's change dx_i
// (columns nx + 2 i, nx + 2 i + 1). Rows: the laws (0 .. nx - 1, in the order of the
// residuals), then two per node:
//     node i not held:                 sum_j Y_ij dx_j = 0
//     node i held by unit m, phase p:  dx_i = a_p dv_m,
//                                      dv_m = j v_m d(delta_m) + e^{j delta_m} dE_m
// and the laws of unit k are the dense Jacobian's, with
//     dS_k = v_k conj(dJ_k) + dv_k conj(J_k) + v_k conj(dJ_k/dw) dw,
//     dJ_k = sum_p conj(a_p) sum_j Y_{src_p(k), j} dx_j
Eigen::SparseMatrix<double> sparseNewtonMatrix(const Newton& nw, const std::vector<Complex>& v,
                                               const std::vector<double>& delta, const CVec& jn,
                                               const CVec& djdw) {
  const PhasorSystem& sys = *nw.sys;
  const auto& units = nw.units;
  const int n = static_cast<int>(units.size()), nodes = sys.nodes(), nx = nw.nx;
  const int size = nx + 2 * nodes;
  auto re = [nx](int node) { return nx + 2 * node; };
  auto im = [nx](int node) { return nx + 2 * node + 1; };
  std::vector<Eigen::Triplet<double>> t;
  t.reserve(static_cast<std::size_t>(size) * 8);
  auto add = [&t](int r, int c, double x) {  // (zeros too: the pattern is the same each time)
    if (c >= 0) t.emplace_back(r, c, x);
  };
  for (int i = 0; i < nodes; ++i) {
    const int m = sys.heldBy(i);
    if (m < 0) {
      sys.forRow(i, [&](int j, Complex y) {
        add(re(i), re(j), y.real());
        add(re(i), im(j), -y.imag());
        add(im(i), re(j), y.imag());
        add(im(i), im(j), y.real());
      });
      continue;
    }
    const Unit& u = units[m];
    const int p = static_cast<int>(std::find(u.src.begin(), u.src.end(), i) - u.src.begin());
    const Complex g = kPhase[p] * Complex(0.0, 1.0) * v[m],
                  e = kPhase[p] * std::polar(1.0, delta[m]);
    t.emplace_back(re(i), re(i), 1.0);
    t.emplace_back(im(i), im(i), 1.0);
    add(re(i), u.x_angle, -g.real());
    add(im(i), u.x_angle, -g.imag());
    add(re(i), u.x_mag, -e.real());
    add(im(i), u.x_mag, -e.imag());
  }
  int q = 0;
  for (int k = 0; k < n; ++k) {
    const Unit& u = units[k];
    const double e_scale = std::max(u.e_set, 1.0);
    const bool f_row = u.law == Law::kDroop || u.law == Law::kVsm;
    const bool e_row = u.law != Law::kFixed;
    const bool q_in_e = e_row && u.law != Law::kIsochronous;
    const int rf = f_row ? q++ : -1, re_row = e_row ? q++ : -1;
    // dS_k's coefficient w on column c: Re into the frequency law, Im into the magnitude law.
    auto ds = [&](int c, Complex w) {
      if (f_row) add(rf, c, u.k_f * w.real());
      if (q_in_e) add(re_row, c, u.n_q * w.imag() / e_scale);
    };
    // v_k conj(c dx_j) = w conj(dx_j) with w = v_k conj(c), c = conj(a_p) Y: a coefficient w on
    // Re dx_j and -j w on Im dx_j (Re(w conj(z)) = w_r z_r + w_i z_i, Im = w_i z_r - w_r z_i).
    for (int p = 0; p < 3; ++p)
      sys.forRow(u.src[p], [&](int j, Complex y) {
        const Complex w = v[k] * std::conj(std::conj(kPhase[p]) * y);
        ds(re(j), w);
        ds(im(j), Complex(w.imag(), -w.real()));
      });
    const Complex dj = std::conj(jn[k]);
    const Complex by_angle = Complex(0.0, 1.0) * v[k] * dj, by_mag = std::polar(1.0, delta[k]) * dj;
    ds(u.x_angle, by_angle);
    ds(u.x_mag, by_mag);
    if (nw.w_free) {
      const Complex by_w = v[k] * std::conj(djdw[k]);
      ds(nw.x_w, by_w);
      if (f_row) add(rf, nw.x_w, 1.0 / kTwoPiLF);
    }
    if (e_row) add(re_row, u.x_mag, 1.0 / e_scale);
  }
  Eigen::SparseMatrix<double> a(size, size);
  a.setFromTriplets(t.begin(), t.end());
  a.makeCompressed();
  return a;
}

// The dense path's Jacobian of the laws in the Newton's unknowns, through the reduced network:
// dS_k = v_k conj(Y_km dv_m) + [k = m] dv_m conj(J_k) for dv_m = j v_m d(delta_m) or
// e^{j delta_m} dE_m, and the difference quotient in w.
void denseJacobian(const Newton& nw, const std::vector<Complex>& v,
                   const std::vector<double>& delta, const CVec& jn, Eigen::MatrixXd& jac) {
  const auto& units = nw.units;
  const int n = static_cast<int>(units.size());
  jac.setZero(nw.nx, nw.nx);
  CVec ds(n);
  auto column = [&](int col, double dfdw) {
    int q = 0;
    for (int k = 0; k < n; ++k) {
      const Unit& u = units[k];
      const double e_scale = std::max(u.e_set, 1.0);
      if (u.law == Law::kDroop || u.law == Law::kVsm) jac(q++, col) = u.k_f * ds[k].real() + dfdw;
      if (u.law != Law::kFixed)
        jac(q++, col) = (col == u.x_mag ? 1.0 : 0.0) / e_scale +
                        (u.law == Law::kIsochronous ? 0.0 : u.n_q * ds[k].imag() / e_scale);
    }
  };
  for (int m = 0; m < n; ++m) {
    const Unit& u = units[m];
    for (int which = 0; which < 2; ++which) {
      const int col = which == 0 ? u.x_angle : u.x_mag;
      if (col < 0) continue;
      const Complex dv = which == 0 ? Complex(0.0, 1.0) * v[m] : std::polar(1.0, delta[m]);
      for (int k = 0; k < n; ++k)
        ds[k] = v[k] * std::conj(nw.red.y(k, m) * dv) + (k == m ? dv * std::conj(jn[k]) : 0.0);
      column(col, 0.0);
    }
  }
  if (nw.w_free) {
    const CVec dj = nw.currentsDerivative(v, jn);
    for (int k = 0; k < n; ++k) ds[k] = v[k] * std::conj(dj[k]);
    column(nw.x_w, 1.0 / kTwoPiLF);
  }
}

// The sparse path's Newton step: the matrix's LU (its pattern is the same at every refresh, so
// it is ordered once), and dx from the residuals over zero node rows.
class SparseStep {
 public:
  void factorize(const Eigen::SparseMatrix<double>& a) {
    if (!analysed_) lu_.analyzePattern(a);
    analysed_ = true;
    lu_.factorize(a);
    if (lu_.info() != Eigen::Success)
      throw InputError(
          "steady-state initialisation: the load flow's Jacobian is singular (a law that does "
          "not depend on the unknowns): use solver.init FLAT");
    rhs_ = Eigen::VectorXd::Zero(a.rows());
  }
  Eigen::VectorXd solve(const Eigen::VectorXd& res) {
    rhs_.head(res.size()) = res;
    return -Eigen::VectorXd(lu_.solve(rhs_).head(res.size()));
  }

 private:
  Eigen::SparseLU<Eigen::SparseMatrix<double>> lu_;
  bool analysed_ = false;
  Eigen::VectorXd rhs_;
};

// The load flow at the ZIP loads' factors as they stand (their phasor models are admittances
// (k - 1) Y0, network/zip_load.h).
LoadFlowResult loadFlowAtFactors(const net::Network& net, const inv::InverterBank* bank,
                                 const OuterLoops* outer, const LoadFlowOptions& o) {
  std::vector<Unit> units = makeUnits(bank, outer);
  const auto sources = sourcesOf(net);
  const double w_fixed = fixedOmega(sources, units);
  const int n = static_cast<int>(units.size());
  Newton nw{net, bank, outer, o.discrete ? net.dt_s() : 0.0, o.t0_s, units};
  nw.sparse = o.method == LoadFlowMethod::kSparse ||
              (o.method == LoadFlowMethod::kAuto && n > kDenseLoadFlowUnits);
  nw.w_free = std::isnan(w_fixed);
  // The angle reference: a source or fixed reference fixes angles; else the first isochronous
  // unit, else the first unit, at its theta0.
  bool angle_fixed = !sources.empty();
  for (const Unit& u : units) angle_fixed = angle_fixed || u.law == Law::kFixed;
  int ref = -1;
  if (!angle_fixed) {
    for (int k = 0; k < n && ref < 0; ++k)
      if (units[k].law == Law::kIsochronous) ref = k;
    if (ref < 0 && n > 0) ref = 0;
  }
  int eqs = 0;
  for (int k = 0; k < n; ++k) {
    Unit& u = units[k];
    u.angle_free = u.law != Law::kFixed && k != ref;
    u.mag_free = u.law != Law::kFixed;
    if (u.angle_free) u.x_angle = nw.nx++;
    if (u.mag_free) u.x_mag = nw.nx++;
    eqs += u.law == Law::kDroop || u.law == Law::kVsm ? 2 : u.law == Law::kIsochronous ? 1 : 0;
  }
  if (nw.w_free) nw.x_w = nw.nx++;
  if (eqs != nw.nx)
    throw InputError(
        "steady-state initialisation: the outer loops do not fix one operating point (" +
        std::to_string(eqs) + " laws for " + std::to_string(nw.nx) +
        " unknowns: two isochronous units, or an isochronous unit beside a grid source or a "
        "fixed-reference inverter?); use solver.init FLAT");
  if (n == 0 && sources.empty()) {
    LoadFlowResult r;
    r.v.assign(net.nodeCount(), Complex(0.0));
    return r;
  }
  // Start: every angle at the reference's, magnitudes at E*, the first unit's f*.
  double w = nw.w_free ? kTwoPiLF * units[0].f_set : w_fixed;
  const double theta_start = ref >= 0 ? units[ref].theta_fixed
                             : !sources.empty()
                                 ? sources[0]->angle(o.t0_s) - sources[0]->omega_rad_s() * o.t0_s
                                 : 0.0;
  std::vector<double> delta(n), mag(n);
  for (int k = 0; k < n; ++k) {
    const Unit& u = units[k];
    delta[k] = u.law == Law::kFixed || k == ref ? u.theta_fixed : theta_start;
    mag[k] = std::max(u.e_set, 1e-3);
  }
  LoadFlowResult r;
  std::vector<Complex> v(n);
  CVec jn(n), s(n);
  Eigen::VectorXd res(nw.nx);
  Eigen::MatrixXd jac;  // the dense path's Jacobian and its factorisation
  Eigen::PartialPivLU<Eigen::MatrixXd> lu;
  SparseStep sparse_step;  // the sparse path's
  auto evaluate = [&] {
    nw.build(w);
    for (int k = 0; k < n; ++k) v[k] = std::polar(mag[k], delta[k]);
    jn = nw.currents(v, false);
    for (int k = 0; k < n; ++k) s[k] = v[k] * std::conj(jn[k]);
    int q = 0;
    double worst = 0.0;
    for (int k = 0; k < n; ++k) {
      const Unit& u = units[k];
      const double e_scale = std::max(u.e_set, 1.0);
      if (u.law == Law::kDroop || u.law == Law::kVsm) {
        res[q++] = w / kTwoPiLF - (u.f_set - u.k_f * (s[k].real() - u.p_set));
        worst = std::max(worst, std::abs(res[q - 1]) / o.tol_Hz);
      }
      if (u.law != Law::kFixed) {
        const double e_law =
            u.law == Law::kIsochronous ? u.e_set : u.e_set - u.n_q * (s[k].imag() - u.q_set);
        res[q++] = (mag[k] - e_law) / e_scale;
        worst = std::max(worst, std::abs(res[q - 1]) / o.tol_pu);
      }
    }
    return worst;
  };
  auto jacobian = [&] {
    if (!nw.sparse) return denseJacobian(nw, v, delta, jn, jac);
    const CVec dj = nw.w_free ? nw.currentsDerivative(v, jn) : CVec();
    sparse_step.factorize(sparseNewtonMatrix(nw, v, delta, jn, dj));
  };
  double worst = evaluate();
  int it = 0;
  // Newton, keeping the Jacobian's factorisation while the mismatch falls fast (a chord step
  // costs one reduction, or on the sparse path one solve of the phasor network, and a
  // back-substitution; a new Jacobian a dense LU of 2N unknowns, or one sparse LU of the network
  // and the laws).
  bool fresh = false;
  double previous = worst;
  for (; worst > 1.0 && it < o.max_iterations; ++it) {
    if (!fresh || worst > 0.5 * previous) {
      nw.need_derivative = true;
      nw.build(w);
      jacobian();
      if (!nw.sparse) lu.compute(jac);
      fresh = true;
    }
    previous = worst;
    const Eigen::VectorXd dx = nw.sparse ? sparse_step.solve(res) : Eigen::VectorXd(-lu.solve(res));
    r.step_norms.push_back(dx.size() > 0 ? dx.lpNorm<Eigen::Infinity>() : 0.0);
    if (!dx.allFinite())
      throw InputError(
          "steady-state initialisation: the load flow's Jacobian is singular (a law that does "
          "not depend on the unknowns): use solver.init FLAT");
    // Step limit: angles 0.6 rad, magnitudes 20 % of E*, frequency 5 %.
    double scale = 1.0;
    for (const Unit& u : units) {
      if (u.x_angle >= 0) scale = std::min(scale, 0.6 / std::max(std::abs(dx[u.x_angle]), 1e-300));
      if (u.x_mag >= 0)
        scale =
            std::min(scale, 0.2 * std::max(u.e_set, 1.0) / std::max(std::abs(dx[u.x_mag]), 1e-300));
    }
    if (nw.w_free) scale = std::min(scale, 0.05 * w / std::max(std::abs(dx[nw.x_w]), 1e-300));
    for (const Unit& u : units) {
      const int k = static_cast<int>(&u - units.data());
      if (u.x_angle >= 0) delta[k] += scale * dx[u.x_angle];
      if (u.x_mag >= 0) mag[k] = std::max(1e-6, mag[k] + scale * dx[u.x_mag]);
    }
    if (nw.w_free) w += scale * dx[nw.x_w];
    worst = evaluate();
  }
  if (worst > 1.0) {
    int q = 0, at = 0;
    double big = -1.0, f_off = 0.0, e_off = 0.0;
    for (int k = 0; k < n; ++k) {
      const Unit& u = units[k];
      double fk = 0.0, ek = 0.0;
      if (u.law == Law::kDroop || u.law == Law::kVsm) fk = res[q++];
      if (u.law != Law::kFixed) ek = res[q++];
      const double scaled = std::max(std::abs(fk) / o.tol_Hz, std::abs(ek) / o.tol_pu);
      if (scaled > big) big = scaled, at = k, f_off = fk, e_off = ek;
    }
    throw InputError("steady-state initialisation: the load flow did not converge in " +
                     std::to_string(o.max_iterations) +
                     " Newton iterations; the largest mismatch is at inverter '" + units[at].name +
                     "' (its frequency law off by " + fmt(f_off) + " Hz, its magnitude law by " +
                     fmt(100.0 * e_off) +
                     " % of E*): can the units carry the load at their droops? (a start from the "
                     "zero state is solver.init FLAT)");
  }
  // The solution: node phasors, each inverter's terminal quantities.
  const CVec x = nw.sys->solve(units, v, true);
  r.omega_rad_s = w;
  r.omega_eff_rad_s = nw.eff(w);
  r.iterations = it;
  r.sparse = nw.sparse;
  r.phasor_systems = nw.systems;
  r.phasor_orderings = nw.lu_w.analyses() + nw.lu_h.analyses();
  r.max_mismatch = 0.0;
  for (int q = 0; q < nw.nx; ++q) r.max_mismatch = std::max(r.max_mismatch, std::abs(res[q]));
  r.v.assign(x.data(), x.data() + x.size());
  for (int k = 0; k < n; ++k) {
    const Unit& u = units[k];
    LoadFlowInverter li;
    li.i_o = nw.sys->currents(x, u, true);
    for (int p = 0; p < 3; ++p) {
      li.u_o[p] = v[k] * kPhase[p];
      li.u_bus[p] = x[bank->busNodes(k)[p]];
    }
    for (int p = 0; p < 3; ++p) {
      li.p_W += std::real(li.u_o[p] * std::conj(li.i_o[p]));
      li.q_var += std::real((li.u_o[(p + 1) % 3] - li.u_o[(p + 2) % 3]) * std::conj(li.i_o[p])) /
                  std::sqrt(3.0);
    }
    li.e_V = mag[k];
    li.theta_rad = delta[k] + w * o.t0_s;
    const double f = w / kTwoPiLF;
    if (u.law != Law::kFixed &&
        (f < u.f_min || f > u.f_max || mag[k] < u.e_min || mag[k] > u.e_max))
      throw InputError("steady-state initialisation: inverter '" + u.name + "' would run at " +
                       fmt(f) + " Hz, " + fmt(mag[k]) +
                       " V, outside its outer loop's limits: use solver.init FLAT");
    r.inverters.push_back(li);
  }
  return r;
}

}  // namespace

// ZIP loads: a fixed-point iteration on each leg's factor k around the Newton above. Each pass
// solves the network with the ZIP legs as admittances (k - 1) Y0, then sets k from the solved leg
// voltages; it stops when no k moves by more than the magnitude tolerance tol_pu of the Newton
// (a pass cannot settle k finer than the voltages it solves: a Newton stopped at a mismatch of
// 1e-11 would leave k jittering above a tighter bound, and the case refused). The map V -> k is a
// contraction for any load that the network can carry (dk/dV is at most (i + 2 p) / V0 over the
// load's share of the voltage drop), so the passes converge geometrically; a case where they do
// not is refused with the load of the largest change.
LoadFlowResult loadFlow(const net::Network& net, const inv::InverterBank* bank,
                        const OuterLoops* outer, const LoadFlowOptions& o) {
  const double zip_tolerance = o.tol_pu;
  constexpr int kZipPasses = 100;
  std::vector<net::ZipLoad*> zips;
  for (const auto& e : net.elements())
    if (auto* z = dynamic_cast<net::ZipLoad*>(e.get())) zips.push_back(z);
  LoadFlowResult r = loadFlowAtFactors(net, bank, outer, o);
  for (int pass = 0; !zips.empty(); ++pass) {
    net::PhasorSolution s;
    s.v = &r.v;
    s.omega_rad_s = r.omega_rad_s;
    s.omega_eff_rad_s = r.omega_eff_rad_s;
    s.t0_s = o.t0_s;
    double change = 0.0;
    const net::ZipLoad* worst = nullptr;
    for (net::ZipLoad* z : zips) {
      const double c = z->setFactorsFrom(s);
      if (c > change || worst == nullptr) change = std::max(change, c), worst = z;
    }
    if (change <= zip_tolerance) break;
    if (pass == kZipPasses) {
      const std::string& n = worst->name();
      throw InputError("steady-state initialisation: the ZIP law of load '" +
                       n.substr(0, n.rfind('.')) + "' did not converge in " +
                       std::to_string(kZipPasses) + " passes (its factor still moves by " +
                       fmt(change) +
                       "): can the network carry it? (solver.init FLAT starts from "
                       "the zero state)");
    }
    r = loadFlowAtFactors(net, bank, outer, o);
  }
  return r;
}

void setSteadyState(const LoadFlowResult& r, net::Solver& solver, net::Network& net,
                    inv::InverterBank* bank, OuterLoops* outer, const LoadFlowOptions& o) {
  net::PhasorSolution at{&r.v, r.omega_rad_s, r.omega_eff_rad_s, o.t0_s,
                         o.discrete ? net.dt_s() : 0.0};
  solver.setSteadyState(at);
  if (outer && outer->hasPcc()) {
    // Positive sequence of each side, (V_a + a V_b + a^2 V_c) / 3 (a = e^{j 2 pi / 3}).
    const auto positive = [&r](const net::Nodes3& n) {
      const net::Complex a = std::polar(1.0, kTwoPiLF / 3.0);
      const auto at_node = [&r](net::NodeId id) { return id < 0 ? net::Complex{} : r.v[id]; };
      return (at_node(n[0]) + a * at_node(n[1]) + a * a * at_node(n[2])) / 3.0;
    };
    outer->setPccSteadyState(positive(outer->pcc().grid_nodes), positive(outer->pcc().local_nodes),
                             r.omega_rad_s);
  }
  if (!bank) return;
  for (int k = 0; k < bank->size(); ++k) {
    const LoadFlowInverter& li = r.inverters[k];
    const int m = outer ? outer->unitOf(k) : -1;
    if (m >= 0) {
      double u_rms = 0.0;  // the meter's |u|: the positive-sequence magnitude, here E
      u_rms = std::abs(li.u_o[0]);
      outer->setSteadyState(m, {li.p_W, li.q_var, u_rms, li.e_V, r.omega_rad_s, li.theta_rad},
                            o.t0_s);
    }
    bank->setSteadyState(k, li.u_o, li.i_o, li.u_bus, at);
  }
}

}  // namespace mg::sync
