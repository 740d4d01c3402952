#include "cases/inverter_params.h"

#include <numbers>

namespace mg::cases {

namespace {

constexpr double kDegPerRad = 180.0 / std::numbers::pi;

inv::Fidelity toFidelity(Inverter::Fidelity f) {
  switch (f) {
    case Inverter::AVERAGED:
      return inv::Fidelity::kAveraged;
    case Inverter::IDEAL:
      return inv::Fidelity::kIdeal;
    default:
      return inv::Fidelity::kSwitching;
  }
}

Inverter::Fidelity fromFidelity(inv::Fidelity f) {
  switch (f) {
    case inv::Fidelity::kAveraged:
      return Inverter::AVERAGED;
    case inv::Fidelity::kIdeal:
      return Inverter::IDEAL;
    case inv::Fidelity::kSwitching:
      break;
  }
  return Inverter::SWITCHING;
}

inv::ControllerKind toController(Inverter::Controller c) {
  switch (c) {
    case Inverter::SMC:
      return inv::ControllerKind::kSmc;
    case Inverter::DM:
      return inv::ControllerKind::kDm;
    case Inverter::CM:
      return inv::ControllerKind::kCm;
    case Inverter::PI:
      return inv::ControllerKind::kPi;
    default:
      return inv::ControllerKind::kSsmc;
  }
}

Inverter::Controller fromController(inv::ControllerKind c) {
  switch (c) {
    case inv::ControllerKind::kSmc:
      return Inverter::SMC;
    case inv::ControllerKind::kDm:
      return Inverter::DM;
    case inv::ControllerKind::kCm:
      return Inverter::CM;
    case inv::ControllerKind::kPi:
      return Inverter::PI;
    case inv::ControllerKind::kSsmc:
      break;
  }
  return Inverter::SSMC;
}

}  // namespace

inv::InverterParams toInverterParams(const Inverter& m) {
  inv::InverterParams p;
  p.name = m.name();
  p.bus = m.bus();
  p.fidelity = toFidelity(m.fidelity());
  p.controller = toController(m.controller());

  const auto& f = m.filter();
  p.filter.l_f_H = f.l_f_h();
  p.filter.r_lf_ohm = f.r_lf_ohm();
  p.filter.c_f_F = f.c_f_f();
  p.filter.r_cf_ohm = f.r_cf_ohm();
  p.filter.r_coupling_ohm = f.r_coupling_ohm();
  p.filter.l_coupling_H = f.l_coupling_h();

  p.smc.lambda_per_s = m.smc().lambda_per_s();
  p.smc.h_V_per_s = m.smc().h_v_per_s();
  p.smc.k_eq_per_s = m.smc().k_eq_per_s();

  p.ssmc.w0_rad_per_s = m.ssmc().w0_rad_per_s();
  p.ssmc.zeta = m.ssmc().zeta();
  p.ssmc.sat_limit_h = m.ssmc().sat_limit_h();

  p.pwm.f_carrier_Hz = m.pwm().f_carrier_hz();
  p.pwm.regular_sampled = m.pwm().regular_sampled();

  p.pi.kp_v_A_per_V = m.pi().kp_v_a_per_v();
  p.pi.ki_v_A_per_Vs = m.pi().ki_v_a_per_vs();
  p.pi.kp_i_V_per_A = m.pi().kp_i_v_per_a();
  p.pi.ki_i_V_per_As = m.pi().ki_i_v_per_as();
  p.pi.feed_forward = m.pi().feed_forward();
  p.pi.feed_forward_gain = m.pi().feed_forward_gain();
  p.pi.decoupling = m.pi().decoupling();

  p.current_limit.i_peak_A = m.current_limit().i_peak_a();

  p.precision.f_model_V_per_s2 = m.precision().f_model_v_per_s2();
  p.precision.eta_V_per_s2 = m.precision().eta_v_per_s2();

  const auto& dc = m.dc();
  p.dc.kind = dc.kind() == Inverter::DcLink::CAPACITOR ? inv::DcLinkKind::kCapacitor
                                                       : inv::DcLinkKind::kIdeal;
  p.dc.v_dc_V = dc.v_dc_v();
  p.dc.v_nominal_V = dc.v_nominal_v();
  p.dc.c_dc_F = dc.c_dc_f();
  p.dc.r_source_ohm = dc.r_source_ohm();
  p.dc.p_max_W = dc.p_max_w();

  p.reference.v_rms_V = m.reference().v_rms_v();
  p.reference.f_Hz = m.reference().f_hz();
  p.reference.phase_rad = m.reference().phase_deg() / kDegPerRad;

  p.sampling.t_di_s = m.sampling().t_di_s();
  p.sampling.delay_samples = m.sampling().delay_samples();
  p.sampling.dead_time_s = m.sampling().dead_time_s();

  p.rating.p_W = m.rating().p_w();
  p.rating.q_var = m.rating().q_var();
  return p;
}

Inverter fromInverterParams(const inv::InverterParams& p) {
  Inverter m;
  m.set_name(p.name);
  m.set_bus(p.bus);
  m.set_fidelity(fromFidelity(p.fidelity));
  m.set_controller(fromController(p.controller));

  auto* f = m.mutable_filter();
  f->set_l_f_h(p.filter.l_f_H);
  f->set_r_lf_ohm(p.filter.r_lf_ohm);
  f->set_c_f_f(p.filter.c_f_F);
  f->set_r_cf_ohm(p.filter.r_cf_ohm);
  f->set_r_coupling_ohm(p.filter.r_coupling_ohm);
  f->set_l_coupling_h(p.filter.l_coupling_H);

  m.mutable_smc()->set_lambda_per_s(p.smc.lambda_per_s);
  m.mutable_smc()->set_h_v_per_s(p.smc.h_V_per_s);
  m.mutable_smc()->set_k_eq_per_s(p.smc.k_eq_per_s);

  m.mutable_ssmc()->set_w0_rad_per_s(p.ssmc.w0_rad_per_s);
  m.mutable_ssmc()->set_zeta(p.ssmc.zeta);
  m.mutable_ssmc()->set_sat_limit_h(p.ssmc.sat_limit_h);

  m.mutable_pwm()->set_f_carrier_hz(p.pwm.f_carrier_Hz);
  m.mutable_pwm()->set_regular_sampled(p.pwm.regular_sampled);

  auto* pi = m.mutable_pi();
  pi->set_kp_v_a_per_v(p.pi.kp_v_A_per_V);
  pi->set_ki_v_a_per_vs(p.pi.ki_v_A_per_Vs);
  pi->set_kp_i_v_per_a(p.pi.kp_i_V_per_A);
  pi->set_ki_i_v_per_as(p.pi.ki_i_V_per_As);
  pi->set_feed_forward(p.pi.feed_forward);
  pi->set_feed_forward_gain(p.pi.feed_forward_gain);
  pi->set_decoupling(p.pi.decoupling);

  m.mutable_current_limit()->set_i_peak_a(p.current_limit.i_peak_A);

  m.mutable_precision()->set_f_model_v_per_s2(p.precision.f_model_V_per_s2);
  m.mutable_precision()->set_eta_v_per_s2(p.precision.eta_V_per_s2);

  auto* dc = m.mutable_dc();
  dc->set_kind(p.dc.kind == inv::DcLinkKind::kCapacitor ? Inverter::DcLink::CAPACITOR
                                                        : Inverter::DcLink::IDEAL);
  dc->set_v_dc_v(p.dc.v_dc_V);
  dc->set_v_nominal_v(p.dc.v_nominal_V);
  dc->set_c_dc_f(p.dc.c_dc_F);
  dc->set_r_source_ohm(p.dc.r_source_ohm);
  dc->set_p_max_w(p.dc.p_max_W);

  m.mutable_reference()->set_v_rms_v(p.reference.v_rms_V);
  m.mutable_reference()->set_f_hz(p.reference.f_Hz);
  m.mutable_reference()->set_phase_deg(p.reference.phase_rad * kDegPerRad);

  m.mutable_sampling()->set_t_di_s(p.sampling.t_di_s);
  m.mutable_sampling()->set_delay_samples(p.sampling.delay_samples);
  m.mutable_sampling()->set_dead_time_s(p.sampling.dead_time_s);

  m.mutable_rating()->set_p_w(p.rating.p_W);
  m.mutable_rating()->set_q_var(p.rating.q_var);
  return m;
}

}  // namespace mg::cases
