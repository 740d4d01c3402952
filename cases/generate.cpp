#include "cases/generate.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <string>

#include "core/error.h"

namespace mg::cases {

namespace {
// 4 x 95 mm2 Al underground cable (typical LV feeder main), per km at 50 Hz.
constexpr double kR1 = 0.320, kX1 = 0.075, kR0 = 1.280, kX0 = 0.300, kC1_nF = 500;
constexpr double kVll = 190.5255888;  // 110 V rms per phase

// The options as the case's enums; every problem at once.
struct Kinds {
  Inverter::Fidelity fidelity{};
  OuterLoop::Mode outer{};
};
Kinds checkOptions(const RadialOptions& o) {
  ProblemList problems;
  if (o.inverters < 1) problems.add("generate radial: --inverters must be >= 1");
  if (o.inverters_per_bus < 1) problems.add("generate radial: --per-bus must be >= 1");
  if (!(o.dt_s > 0)) problems.add("generate radial: --dt must be > 0");
  if (!(o.t_end_s > 0)) problems.add("generate radial: --t-end must be > 0");
  Kinds k;
  if (!Inverter::Fidelity_Parse(o.fidelity, &k.fidelity))
    problems.add("generate radial: --fidelity must be SWITCHING, AVERAGED or IDEAL (got '" +
                 o.fidelity + "')");
  if (!OuterLoop::Mode_Parse(o.outer, &k.outer) || k.outer == OuterLoop::ISOCHRONOUS)
    problems.add("generate radial: --outer must be DROOP, VSM or NONE (got '" + o.outer + "')");
  problems.throwIfAny();
  return k;
}

// The seeded draws, in the order the feeder is built (a (N, seed) pair always gives one case).
class Draws {
 public:
  explicit Draws(std::uint64_t seed) : rng_(seed) {}
  double uniform(double lo, double hi) {
    return std::uniform_real_distribution<double>(lo, hi)(rng_);
  }

 private:
  std::mt19937_64 rng_;
};

// Metadata, solver and the feeder's cable type.
void addHeader(Case& c, const RadialOptions& o, int buses) {
  c.mutable_metadata()->set_name("radial_" + std::to_string(o.inverters));
  c.mutable_metadata()->set_description(
      "Generated radial LV feeder: " + std::to_string(o.inverters) + " SSMC inverters at " +
      std::to_string(buses) + " buses, outer loops " + o.outer + ", seed " +
      std::to_string(o.seed));
  auto* solver = c.mutable_solver();
  solver->set_dt_s(o.dt_s);
  solver->set_t_end_s(o.t_end_s);
  solver->set_record_every(std::max<int>(1, static_cast<int>(std::lround(1e-4 / o.dt_s))));
  c.set_f_nominal_hz(50);

  auto* type = c.add_line_types();
  type->set_name("al95");
  type->set_r1_ohm_per_km(kR1);
  type->set_x1_ohm_per_km(kX1);
  type->set_r0_ohm_per_km(kR0);
  type->set_x0_ohm_per_km(kX0);
  type->set_c1_nf_per_km(kC1_nF);
}

// Bus b and, past the first, the feeder segment from bus b - 1.
void addBusAndSegment(Case& c, int b, Draws& draws) {
  const std::string bus = "b" + std::to_string(b);
  auto* nb = c.add_buses();
  nb->set_name(bus);
  nb->set_v_ll_rms_v(kVll);
  if (b == 0) return;
  auto* line = c.add_lines();
  line->set_name("l" + std::to_string(b));
  line->set_from("b" + std::to_string(b - 1));
  line->set_to(bus);
  line->set_length_km(draws.uniform(0.02, 0.04));
  line->set_line_type("al95");
}

void addInverter(Case& c, const RadialOptions& o, const Kinds& k, int n, const std::string& bus,
                 Draws& draws) {
  auto* inv = c.add_inverters();
  inv->set_name("inv" + std::to_string(n));
  inv->set_bus(bus);
  inv->set_fidelity(k.fidelity);
  inv->set_controller(Inverter::SSMC);
  // Coupling: the inverter's grid-side inductor (1 mH, 0.05 ohm: an LCL's second L, which
  // also decouples paralleled droop controllers) and its service cable, 10 to 25 m of
  // 16 mm2 Cu (1.15 ohm/km, ~0.25 mH/km).
  const double len_km = draws.uniform(0.010, 0.025);
  inv->mutable_filter()->set_r_coupling_ohm(0.05 + 1.15 * len_km);
  inv->mutable_filter()->set_l_coupling_h(1e-3 + 0.25e-3 * len_km);
  inv->mutable_dc()->set_v_dc_v(draws.uniform(330, 370));
  inv->mutable_reference()->set_v_rms_v(110);
  if (k.fidelity == Inverter::AVERAGED) inv->mutable_sampling()->set_t_di_s(o.dt_s);
  if (k.outer != OuterLoop::NONE) {
    // Table I class inverter: 4.8 kW + 2.4 kvar rated load, S_n 5 kVA; default gains
    // (2 % P-f, 4 % Q-V), 100 us outer-loop period, 10 Hz power meter.
    auto* ol = inv->mutable_outer_loop();
    ol->set_mode(k.outer);
    ol->set_s_rated_va(5000);
  }
}

// Load: 40% to 80% of the rating of the `inverters` at the bus, power factor 0.95.
void addLoad(Case& c, int b, int inverters, Draws& draws) {
  auto* load = c.add_loads();
  load->set_name("ld" + std::to_string(b));
  load->set_bus("b" + std::to_string(b));
  const double p = inverters * 4800.0 * draws.uniform(0.4, 0.8);
  load->set_p_w(p);
  load->set_q_var(p * std::tan(std::acos(0.95)));
  load->set_arrangement(Load::SERIES);
}

// The steady-state window over the second half, and the first inverter's probes.
void addWindowAndProbes(Case& c, const RadialOptions& o, const Kinds& k) {
  auto* w = c.add_windows();
  w->set_name("steady");
  w->set_t0_s(o.t_end_s / 2);
  w->set_t1_s(o.t_end_s);
  w->set_band_v(8);
  c.add_probes("inv:inv0:uo");
  c.add_probes("inv:inv0:e");
  c.add_probes("bus:b0:v");
  if (k.outer != OuterLoop::NONE) {
    c.add_probes("outer:inv0:P");
    c.add_probes("outer:inv0:f");
  }
}

}  // namespace

Case generateRadial(const RadialOptions& o) {
  const Kinds k = checkOptions(o);
  Draws draws(o.seed);
  const int buses = (o.inverters + o.inverters_per_bus - 1) / o.inverters_per_bus;
  Case c;
  addHeader(c, o, buses);
  int placed = 0;
  for (int b = 0; b < buses; ++b) {
    addBusAndSegment(c, b, draws);
    const int here = std::min(o.inverters_per_bus, o.inverters - placed);
    for (int n = 0; n < here; ++n, ++placed)
      addInverter(c, o, k, placed, "b" + std::to_string(b), draws);
    addLoad(c, b, here, draws);
  }
  addWindowAndProbes(c, o, k);
  return c;
}

}  // namespace mg::cases
