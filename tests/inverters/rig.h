// A one-bus test rig: a three-phase bus with a grounded-star parallel R-L load and the inverters
// of an InverterBank, stepped by the network Solver, with helpers to read signals over windows.
#pragma once

#include <cmath>
#include <complex>
#include <functional>
#include <memory>
#include <numbers>
#include <vector>

#include "inverters/inverter_bank.h"
#include "network/network.h"
#include "network/solver.h"

namespace mg::test {

struct RigOptions {
  double dt_s = 1e-6;
  double load_p_W = 4800.0;    // three-phase (Table I: 1600 W per phase)
  double load_q_var = 2400.0;  // three-phase (Table I: 800 var per phase)
  double v_ll_rms_V = 110.0 * 1.7320508075688772;
  bool local_elimination = true;                               // InverterBank::setLocalElimination
  int threads = 1;                                             // SolverOptions::threads
  net::ExecutorBackend backend = net::ExecutorBackend::kPool;  // SolverOptions::backend
};

class Rig {
 public:
  explicit Rig(const std::vector<inv::InverterParams>& inverters, const RigOptions& o = {})
      : options(o), net(std::make_unique<net::Network>(o.dt_s)) {
    net->addBus("bus1");
    if (o.load_p_W > 0.0 || o.load_q_var != 0.0) {
      net::LoadParams lp;
      lp.p_W = o.load_p_W;
      lp.q_var = o.load_q_var;
      lp.v_ll_rms_V = o.v_ll_rms_V;
      net->addLoad("load", "bus1", lp);
    }
    auto b = std::make_unique<inv::InverterBank>(*net, o.dt_s);
    b->setLocalElimination(o.local_elimination);
    for (const auto& p : inverters) b->add(p);
    bank = b.get();
    net->add(std::move(b));
  }

  // Builds the solver; call after adding further elements and events to `net`.
  void start() {
    net::SolverOptions so;
    so.threads = options.threads;
    so.backend = options.backend;
    solver = std::make_unique<net::Solver>(*net, so);
  }

  // Steps to t_end_s, calling `each` after every step (with the time at the step end).
  void runUntil(double t_end_s, const std::function<void(double)>& each = {}) {
    if (!solver) start();
    const std::int64_t last = solver->clock().stepsIn(t_end_s);
    while (solver->clock().step < last) {
      solver->step();
      if (each) each(solver->t_s());
    }
  }

  const double* sig(inv::Signal s, int phase = 0, int inv = 0) const {
    return bank->signal(inv, s, phase);
  }

  RigOptions options;
  std::unique_ptr<net::Network> net;
  inv::InverterBank* bank = nullptr;
  std::unique_ptr<net::Solver> solver;
};

// Samples of one signal over [t_from, t_to), one per network step.
struct Trace {
  Trace(double from_s, double to_s) : t_from_s(from_s), t_to_s(to_s) {}
  double t_from_s = 0.0, t_to_s = 0.0;
  std::vector<double> t, x;
  void take(double t_s, double value) {
    if (t_s >= t_from_s && t_s < t_to_s) {
      t.push_back(t_s);
      x.push_back(value);
    }
  }
  double maxAbs() const {
    double m = 0.0;
    for (double v : x) m = std::max(m, std::abs(v));
    return m;
  }
  double max() const {
    double m = -1e300;
    for (double v : x) m = std::max(m, v);
    return m;
  }
  double min() const {
    double m = 1e300;
    for (double v : x) m = std::min(m, v);
    return m;
  }
  // Complex amplitude X of x(t) ~ Re(X e^{j w t}) (whole cycles of f_Hz in the window).
  std::complex<double> phasor(double f_Hz) const {
    std::complex<double> acc = 0.0;
    const double w = 2.0 * std::numbers::pi * f_Hz;
    for (std::size_t k = 0; k < x.size(); ++k)
      acc += x[k] * std::exp(std::complex<double>(0.0, -w * t[k]));
    return 2.0 * acc / static_cast<double>(x.size());
  }
};

}  // namespace mg::test
