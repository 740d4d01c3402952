// Ideal grid-forming inverter: the reference voltage behind a series R-L, the stand-in for the
// inverter bank's `ideal` fidelity (inverters/inverter.h: terminal voltage = reference, behind
// kIdealSourceR_ohm = 1e-4 ohm) when the outer loops are studied on their own, and the
// "perfect inner loop" the outer-loop literature assumes.
//
//     e_k(t) = sqrt2 E sin(theta + w (t - t_s) - k 2 pi/3),   k = 0, 1, 2 (a, b, c)
//     e - (R i + L di/dt) = u_bus,  i out of the source into the bus (RlBranch<3> from ground)
//
// The emf is evaluated at both ends of every step (the trapezoidal companion integrates it as a
// linear segment, like ThreePhaseSource), so there is no half-step lag of a held emf.
// (E, w, theta, t_s) change only when the outer loops call setReference (a GfmTarget).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "network/network.h"
#include "sync/target.h"

namespace mg::sync {

struct IdealGfmParams {
  std::string name = "gfm1";  // unique
  std::string bus = "bus1";   // network bus the source connects to
  double r_ohm = 1e-4;        // [ohm] series resistance per phase, >= 0 (r or l > 0)
  double l_H = 0.0;           // [H] series inductance per phase, >= 0
  VoltageCommand initial{110.0, 314.1592653589793, 0.0};  // reference from t = 0 until set
};

class IdealGfmSource : public net::RlBranch<3> {
 public:
  IdealGfmSource(const IdealGfmParams& p, const net::Nodes3& bus, double dt_s);
  void setReference(const VoltageCommand& cmd, double t_s) {
    cmd_ = cmd;
    t_ref_s_ = t_s;
  }
  Vec emfAt(double t_s) const;

 protected:
  void emf(const net::StepContext& step, Vec& e0, Vec& e1) const override;

 private:
  VoltageCommand cmd_;
  double t_ref_s_ = 0.0;
};

// A set of ideal sources added to one network, seen as a GfmTarget.
class IdealGfmBank : public GfmTarget {
 public:
  explicit IdealGfmBank(net::Network& net) : net_(net) {}
  // Validates (InputError naming the source and field) and adds the source to the network.
  int add(const IdealGfmParams& p);
  IdealGfmSource* source(int inv) const { return sources_[inv]; }

  int size() const override { return static_cast<int>(sources_.size()); }
  std::string name(int inv) const override { return sources_[inv]->name(); }
  Probe voltage(int inv, int phase) const override;
  Probe current(int inv, int phase) const override;
  void setReference(int inv, const VoltageCommand& cmd, double t_s) override {
    sources_[inv]->setReference(cmd, t_s);
  }

 private:
  net::Network& net_;
  std::vector<IdealGfmSource*> sources_;
};

}  // namespace mg::sync
