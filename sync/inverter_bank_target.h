// The inverter bank (inverters/inverter_bank.h) as a GfmTarget: measures at the filter node
// (u_o, i_o: Signal::kUo, Signal::kIo) and sets the bank's reference generator. The bank samples
// its reference in beginStep, so the outer loops must be added to the network before the bank
// (readerElement(); OuterLoops::checkOrder).
//
// The bank's reference angle is theta_ref + w (t - t_ref) + phase (inverters/reference.h).
// setReference(cmd, t) sets the frequency at t (theta_ref continuous), then the phase so that
// the angle at t is cmd.theta exactly: phase = wrap(cmd.theta - theta_ref(t)).
#pragma once

#include "inverters/inverter_bank.h"
#include "sync/target.h"

namespace mg::sync {

class InverterBankTarget : public GfmTarget {
 public:
  explicit InverterBankTarget(inv::InverterBank& bank) : bank_(bank) {}
  int size() const override { return bank_.size(); }
  std::string name(int inv) const override { return bank_.params(inv).name; }
  Probe voltage(int inv, int phase) const override;
  Probe current(int inv, int phase) const override;
  void setReference(int inv, const VoltageCommand& cmd, double t_s) override;
  const net::Element* readerElement() const override { return &bank_; }
  inv::InverterBank& bank() const { return bank_; }

 private:
  inv::InverterBank& bank_;
};

}  // namespace mg::sync
