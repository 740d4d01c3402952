#include "sync/inverter_bank_target.h"

#include "sync/angle.h"

namespace mg::sync {

Probe InverterBankTarget::voltage(int inv, int phase) const {
  Probe p;
  p.ptr = bank_.signal(inv, inv::Signal::kUo, phase);
  return p;
}

Probe InverterBankTarget::current(int inv, int phase) const {
  Probe p;
  p.ptr = bank_.signal(inv, inv::Signal::kIo, phase);
  return p;
}

void InverterBankTarget::setReference(int inv, const VoltageCommand& cmd, double t_s) {
  bank_.setFrequency(inv, cmd.w_rad_s / kTwoPi, t_s);
  bank_.setMagnitude(inv, cmd.e_V);
  bank_.setPhase(inv, 0.0);
  bank_.setPhase(inv, wrapToPi(cmd.theta_rad - bank_.referenceAngle(inv, t_s)));
}

}  // namespace mg::sync
