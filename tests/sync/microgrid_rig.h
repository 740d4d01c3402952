// A network rig for the outer-loop tests: grid-forming inverters driven by OuterLoops, either
// the ideal-source stand-in (sync/ideal_gfm.h) or the real inverter bank at a chosen fidelity,
// on a network the test builds.
#pragma once

#include <cmath>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "inverters/inverter_bank.h"
#include "network/network.h"
#include "network/solver.h"
#include "sync/ideal_gfm.h"
#include "sync/inverter_bank_target.h"
#include "sync/outer_loops.h"

namespace mg::sync::test {

enum class TargetKind { kIdealSource, kBankIdeal, kBankAveraged, kBankSwitching };

inline const char* toString(TargetKind k) {
  switch (k) {
    case TargetKind::kIdealSource:
      return "IdealSource";
    case TargetKind::kBankIdeal:
      return "BankIdeal";
    case TargetKind::kBankAveraged:
      return "BankAveraged";
    case TargetKind::kBankSwitching:
      return "BankSwitching";
  }
  return "?";
}

class MicrogridRig {
 public:
  MicrogridRig(TargetKind kind, double dt_s)
      : kind_(kind), net_(std::make_unique<net::Network>(dt_s)) {}

  net::Network& net() { return *net_; }
  TargetKind kind() const { return kind_; }

  // An inverter at `bus` with its reference starting at (e_V, f_Hz, theta0).
  int addInverter(const std::string& name, const std::string& bus, double e_V = 110.0,
                  double f_Hz = 50.0, double theta0_rad = 0.0) {
    if (kind_ == TargetKind::kIdealSource) {
      if (!ideal_) ideal_ = std::make_unique<IdealGfmBank>(*net_);
      IdealGfmParams p;
      p.name = name;
      p.bus = bus;
      p.initial = {e_V, 6.283185307179586 * f_Hz, theta0_rad};
      return ideal_->add(p);
    }
    if (!bank_) bank_ = std::make_unique<inv::InverterBank>(*net_, net_->dt_s());
    inv::InverterParams p;
    p.name = name;
    p.bus = bus;
    p.fidelity = kind_ == TargetKind::kBankIdeal      ? inv::Fidelity::kIdeal
                 : kind_ == TargetKind::kBankAveraged ? inv::Fidelity::kAveraged
                                                      : inv::Fidelity::kSwitching;
    p.controller = inv::ControllerKind::kSsmc;
    p.reference.v_rms_V = e_V;
    p.reference.f_Hz = f_Hz;
    p.reference.phase_rad = theta0_rad;
    p.filter.r_coupling_ohm = coupling_r_ohm;
    p.filter.l_coupling_H = coupling_l_H;
    return bank_->add(p);
  }

  // The coupling impedance of the inverters added from now on (default none: u_o is the bus).
  double coupling_r_ohm = 0.0, coupling_l_H = 0.0;

  // Creates the outer loops on the inverters added so far and puts them (then the bank) into
  // the network, in the order outer_loops.h requires.
  OuterLoops& addOuterLoops(const OuterLoopsParams& p, const std::vector<OuterLoopParams>& units) {
    GfmTarget* target = ideal_.get();
    if (bank_) {
      bank_target_ = std::make_unique<InverterBankTarget>(*bank_);
      target = bank_target_.get();
    }
    auto loops = std::make_unique<OuterLoops>("outer", *target, net_->dt_s(), p);
    for (const auto& u : units) loops->add(u);
    loops_ = net_->add(std::move(loops));
    if (bank_) bank_raw_ = net_->add(std::move(bank_));
    loops_->checkOrder(*net_);
    return *loops_;
  }

  OuterLoops& loops() { return *loops_; }
  const inv::InverterBank* bank() const { return bank_raw_; }  // after addOuterLoops
  inv::InverterBank* mutableBank() { return bank_raw_; }       // (setSteadyState)
  void start() {
    net::SolverOptions options;
    options.threads = threads;
    solver_ = std::make_unique<net::Solver>(*net_, options);
  }
  int threads = 1;  // solver threads (its executor runs the outer loops and the bank)
  net::Solver& solver() { return *solver_; }

  // Steps to t_end_s; `each` after every step, with the time of the step end.
  void runUntil(double t_end_s, const std::function<void(double)>& each = {}) {
    if (!solver_) start();
    const std::int64_t last = solver_->clock().stepsIn(t_end_s);
    while (solver_->clock().step < last) {
      solver_->step();
      if (each) each(solver_->t_s());
    }
  }

  // Phase rms of the positive-sequence space vector at a bus (exact for a balanced set).
  double busRms(const std::string& bus) const {
    const auto& n = net_->bus(bus).nodes;
    const double a = solver_->voltage(n[0]), b = solver_->voltage(n[1]), c = solver_->voltage(n[2]);
    const double alpha = (2.0 * a - b - c) / 3.0, beta = (b - c) / 1.7320508075688772;
    return std::sqrt(0.5 * (alpha * alpha + beta * beta));
  }

 private:
  TargetKind kind_;
  std::unique_ptr<net::Network> net_;
  std::unique_ptr<IdealGfmBank> ideal_;
  std::unique_ptr<inv::InverterBank> bank_;
  std::unique_ptr<InverterBankTarget> bank_target_;
  inv::InverterBank* bank_raw_ = nullptr;
  OuterLoops* loops_ = nullptr;
  std::unique_ptr<net::Solver> solver_;
};

// Mean of a signal over the samples taken in [from, to).
struct WindowMean {
  double from_s, to_s, sum = 0.0;
  long count = 0;
  void take(double t, double x) {
    if (t >= from_s && t < to_s) {
      sum += x;
      ++count;
    }
  }
  double mean() const { return count > 0 ? sum / count : NAN; }
};

}  // namespace mg::sync::test
