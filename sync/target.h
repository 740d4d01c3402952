// What the outer loops drive: a set of grid-forming inverters, each with a voltage reference
// and a measuring point. Implemented for the inverter bank (inverter_bank_target.h) and for the
// ideal source stand-in (ideal_gfm.h), so outer-loop code and tests do not depend on which.
#pragma once

#include <string>

#include "network/element.h"
#include "sync/types.h"

namespace mg::sync {

// A measured quantity: a value its owner keeps current (ptr), or else a node voltage of the
// network's last solution (node; kGround reads 0).
struct Probe {
  const double* ptr = nullptr;
  net::NodeId node = net::kGround;
  double read(const double* v) const { return ptr != nullptr ? *ptr : net::nodeValue(v, node); }
};

class GfmTarget {
 public:
  virtual ~GfmTarget() = default;
  virtual int size() const = 0;
  virtual std::string name(int inv) const = 0;
  // Phase-to-ground terminal voltage u_o [V] and the current out of the inverter into the
  // grid side i_o [A], phase 0, 1, 2 = a, b, c, both at the state of the last solution.
  virtual Probe voltage(int inv, int phase) const = 0;
  virtual Probe current(int inv, int phase) const = 0;
  // The reference from t_s on: u_a(t) = sqrt2 e_V sin(theta_rad + w_rad_s (t - t_s)), b and c
  // lagging by 2 pi/3 and 4 pi/3 (a positive-sequence set), until the next call.
  virtual void setReference(int inv, const VoltageCommand& cmd, double t_s) = 0;
  // The network element whose beginStep reads the reference (its controllers sample it there),
  // or nullptr if the reference is only read later in the step (stampRhs). The outer loops must
  // precede that element in the network's element list to act in the same step.
  virtual const net::Element* readerElement() const { return nullptr; }
};

}  // namespace mg::sync
