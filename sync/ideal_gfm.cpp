#include "sync/ideal_gfm.h"

#include <cmath>

#include "core/error.h"
#include "sync/angle.h"
#include "sync/check.h"

namespace mg::sync {

IdealGfmSource::IdealGfmSource(const IdealGfmParams& p, const net::Nodes3& bus, double dt_s)
    : net::RlBranch<3>(p.name, net::kGround3, bus, net::Mat3::Identity() * p.r_ohm,
                       net::Mat3::Identity() * p.l_H, dt_s),
      cmd_(p.initial) {}

IdealGfmSource::Vec IdealGfmSource::emfAt(double t_s) const {
  constexpr double kHalfSqrt3 = 0.8660254037844386;
  const double th = cmd_.theta_rad + cmd_.w_rad_s * (t_s - t_ref_s_);
  const double a = kSqrt2 * cmd_.e_V, sn = std::sin(th), cs = std::cos(th);
  return a * Vec(sn, -0.5 * sn - kHalfSqrt3 * cs, -0.5 * sn + kHalfSqrt3 * cs);
}

void IdealGfmSource::emf(const net::StepContext& step, Vec& e0, Vec& e1) const {
  e0 = emfAt(step.t0_s);
  e1 = emfAt(step.t1_s);
}

int IdealGfmBank::add(const IdealGfmParams& p) {
  ProblemList problems;
  const std::string who = "ideal GFM '" + p.name + "': ";
  detail::requireNonNegative(problems, who + "r_ohm", p.r_ohm);
  detail::requireNonNegative(problems, who + "l_H", p.l_H);
  if (problems.empty() && p.r_ohm <= 0.0 && p.l_H <= 0.0)
    problems.add(who + "needs r_ohm > 0 or l_H > 0 (an ideal source has no Norton form)");
  detail::requireNonNegative(problems, who + "initial.e_V", p.initial.e_V);
  problems.throwIfAny();
  const net::Nodes3 bus = net_.bus(p.bus).nodes;
  sources_.push_back(net_.add(std::make_unique<IdealGfmSource>(p, bus, net_.dt_s())));
  return size() - 1;
}

Probe IdealGfmBank::voltage(int inv, int phase) const {
  Probe p;
  p.node = sources_[inv]->to()[phase];
  return p;
}

Probe IdealGfmBank::current(int inv, int phase) const {
  Probe p;
  p.ptr = sources_[inv]->currentPtr(phase);
  return p;
}

}  // namespace mg::sync
