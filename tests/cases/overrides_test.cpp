// --set on every field type, and every way a path or value can be wrong.
#include "cases/overrides.h"

#include <gtest/gtest.h>

#include <google/protobuf/text_format.h>

#include "cases/case.pb.h"
#include "core/error.h"

namespace mg::cases {
namespace {

Case base() {
  Case c;
  const char* text = R"pb(
    solver { dt_s: 1e-6 t_end_s: 0.1 }
    buses { name: "b1" v_ll_rms_V: 400 }
    buses { name: "b2" v_ll_rms_V: 400 }
    loads { name: "ld1" bus: "b1" p_W: 1000 }
    loads { name: "ld2" bus: "b2" p_W: 2000 }
    breakers { name: "brk" from: "b1" to: "b2" }
    inverters { name: "inv1" bus: "b1" }
    events { t_s: 0.05 breaker_open: "brk" }
    probes: "bus:b1:v"
  )pb";
  EXPECT_TRUE(google::protobuf::TextFormat::ParseFromString(text, &c));
  return c;
}

std::string errorOf(Case& c, const std::string& assignment) {
  try {
    applyOverride(c, assignment);
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(Overrides, Double) {
  Case c = base();
  const FieldPath p = applyOverride(c, "solver.dt_s=2e-6");
  EXPECT_EQ(c.solver().dt_s(), 2e-6);
  EXPECT_EQ(pathText(p), "solver.dt_s");
}

TEST(Overrides, Int32OptionalGetsPresence) {
  Case c = base();
  EXPECT_FALSE(c.solver().has_record_every());
  applyOverride(c, "solver.record_every=10");
  EXPECT_TRUE(c.solver().has_record_every());
  EXPECT_EQ(c.solver().record_every(), 10);
  applyOverride(c, "solver.record_every=-3");
  EXPECT_EQ(c.solver().record_every(), -3);  // validation, not the override, says it is wrong
}

TEST(Overrides, Bool) {
  Case c = base();
  applyOverride(c, "breakers[brk].closed=true");
  EXPECT_TRUE(c.breakers(0).closed());
  applyOverride(c, "breakers[brk].closed=0");
  EXPECT_FALSE(c.breakers(0).closed());
  applyOverride(c, "solver.damp_discontinuities=false");
  EXPECT_TRUE(c.solver().has_damp_discontinuities());
  EXPECT_FALSE(c.solver().damp_discontinuities());
}

TEST(Overrides, EnumByNameAnyCaseOrNumber) {
  Case c = base();
  applyOverride(c, "loads[ld1].connection=DELTA");
  EXPECT_EQ(c.loads(0).connection(), Load::DELTA);
  applyOverride(c, "loads[ld1].connection=star_floating");
  EXPECT_EQ(c.loads(0).connection(), Load::STAR_FLOATING);
  applyOverride(c, "loads[ld1].arrangement=1");
  EXPECT_EQ(c.loads(0).arrangement(), Load::SERIES);
  applyOverride(c, "inverters[inv1].controller=SMC");
  EXPECT_EQ(c.inverters(0).controller(), Inverter::SMC);
}

TEST(Overrides, StringVerbatimOrQuoted) {
  Case c = base();
  applyOverride(c, "metadata.name=study 1");
  EXPECT_EQ(c.metadata().name(), "study 1");
  applyOverride(c, "metadata.description=\"a=b\"");
  EXPECT_EQ(c.metadata().description(), "a=b");
}

TEST(Overrides, SelectByIndexNameAndKey) {
  Case c = base();
  applyOverride(c, "loads[1].p_W=2500");
  EXPECT_EQ(c.loads(1).p_w(), 2500);
  applyOverride(c, "loads[name=ld1].p_W=1500");
  EXPECT_EQ(c.loads(0).p_w(), 1500);
  applyOverride(c, "loads[bus=b2].q_var=-300");
  EXPECT_EQ(c.loads(1).q_var(), -300);
}

// [*] stands for every element of its list: one droop gain on every unit (issue 15).
TEST(Overrides, WildcardSetsEveryElement) {
  Case c = base();
  std::vector<FieldPath> paths = applyOverrides(c, "loads[*].q_var=250");
  ASSERT_EQ(paths.size(), 2u);
  EXPECT_EQ(pathText(paths[0]), "loads[0].q_var");
  EXPECT_EQ(pathText(paths[1]), "loads[1].q_var");
  EXPECT_EQ(c.loads(0).q_var(), 250);
  EXPECT_EQ(c.loads(1).q_var(), 250);
  EXPECT_EQ(c.loads(0).p_w(), 1000);  // nothing else moved
  // Nested messages are created under each element; a wildcard after a selector, and on a list
  // of values.
  Case two = base();
  *two.add_inverters() = two.inverters(0);
  applyOverrides(two, "inverters[*].outer_loop.droop.p_droop_pct=3");
  EXPECT_EQ(two.inverters(0).outer_loop().droop().p_droop_pct(), 3);
  EXPECT_EQ(two.inverters(1).outer_loop().droop().p_droop_pct(), 3);
  applyOverrides(two, "probes[*]=bus:b2:v");
  EXPECT_EQ(two.probes(0), "bus:b2:v");
  // Without [*] it is applyOverride, one path.
  EXPECT_EQ(applyOverrides(two, "loads[ld2].p_W=5").size(), 1u);
  EXPECT_EQ(two.loads(1).p_w(), 5);
}

TEST(Overrides, WildcardProblems) {
  Case c = base();
  auto error = [&](const std::string& a) {
    try {
      applyOverrides(c, a);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("(no error)");
  };
  EXPECT_EQ(error("faults[*].r_fault_ohm=1"),
            "--set 'faults[*].r_fault_ohm=1': [*] matches nothing: faults has no elements");
  EXPECT_EQ(error("loads[*].nope=1"),
            "--set 'loads[*].nope=1': at loads[0].nope: no field 'nope' in loads[0]; valid fields: "
            "name, bus, p_W, q_var, v_ll_rms_V, connection, arrangement, neutral_r_ohm, connected, "
            "phases, phase_p_W, phase_q_var, zip");
  EXPECT_EQ(error("loads[*].p_W=abc"),
            "--set 'loads[*].p_W=abc': at loads[0].p_W: field loads[0].p_W expects a number, got "
            "'abc'");
  EXPECT_EQ(error("solver[*].dt_s=1"), "--set 'solver[*].dt_s=1': solver is not a list; drop [*]");
  EXPECT_EQ(errorOf(c, "loads[*].p_W=1"),  // the single form says where [*] is handled
            "--set 'loads[*].p_W=1': [*] stands for every element of loads; it is expanded by "
            "applyOverrides");
}

TEST(Overrides, NestedMessagesAreCreated) {
  Case c = base();
  EXPECT_FALSE(c.inverters(0).has_smc());
  const FieldPath p = applyOverride(c, "inverters[0].smc.lambda_per_s=5000");
  EXPECT_EQ(c.inverters(0).smc().lambda_per_s(), 5000);
  EXPECT_EQ(pathText(p), "inverters[0].smc.lambda_per_s");
  applyOverride(c, "comtrade.revision=1999");
  EXPECT_TRUE(c.has_comtrade());
}

TEST(Overrides, RepeatedScalarsByIndexAndAppend) {
  Case c = base();
  applyOverride(c, "probes[0]=bus:b2:v");
  EXPECT_EQ(c.probes(0), "bus:b2:v");
  const FieldPath p = applyOverride(c, "probes[+]=all_buses");
  ASSERT_EQ(c.probes_size(), 2);
  EXPECT_EQ(c.probes(1), "all_buses");
  EXPECT_EQ(p.back().index, 1);
}

TEST(Overrides, OneofMemberSwitchesTheAction) {
  Case c = base();
  applyOverride(c, "events[0].t_s=0.07");
  applyOverride(c, "events[0].breaker_close=brk");
  EXPECT_EQ(c.events(0).action_case(), Event::kBreakerClose);
  EXPECT_EQ(c.events(0).t_s(), 0.07);
}

TEST(Overrides, UnknownFieldListsTheValidOnes) {
  Case c = base();
  EXPECT_EQ(
      errorOf(c, "solver.dtt=1"),
      "--set 'solver.dtt=1': no field 'dtt' in solver; valid fields: dt_s, t_end_s, record_every, "
      "threads, damp_discontinuities, voltage_limit_pu, init");
  EXPECT_EQ(errorOf(c, "solvr.dt_s=1")
                .rfind("--set 'solvr.dt_s=1': no field 'solvr' in the case; valid fields: "
                       "metadata, solver, f_nominal_Hz, buses,",
                       0),
            0u);
}

TEST(Overrides, UnknownElementListsTheNames) {
  Case c = base();
  EXPECT_EQ(errorOf(c, "loads[ld9].p_W=1"),
            "--set 'loads[ld9].p_W=1': no element of loads with name 'ld9' (names: ld1, ld2)");
  EXPECT_EQ(errorOf(c, "loads[5].p_W=1"),
            "--set 'loads[5].p_W=1': loads has 2 elements; no [5] (indices start at 0)");
  EXPECT_EQ(errorOf(c, "loads[p_W=3].p_W=1"),
            "--set 'loads[p_W=3].p_W=1': cannot select loads by 'p_W': not a string field of its "
            "elements");
}

TEST(Overrides, WrongShapeOfPath) {
  Case c = base();
  EXPECT_EQ(
      errorOf(c, "solver=1"),
      "--set 'solver=1': solver is a message; set one of its fields: dt_s, t_end_s, record_every, "
      "threads, damp_discontinuities, voltage_limit_pu, init");
  EXPECT_EQ(
      errorOf(c, "loads.p_W=1"),
      "--set 'loads.p_W=1': loads is a list: select an element, e.g. loads[0] or loads[NAME]");
  EXPECT_EQ(errorOf(c, "solver[0].dt_s=1"),
            "--set 'solver[0].dt_s=1': solver is not a list; drop [0]");
  EXPECT_EQ(errorOf(c, "solver.dt_s.x=1"),
            "--set 'solver.dt_s.x=1': solver.dt_s is a value; it has no field 'x'");
  EXPECT_EQ(
      errorOf(c, "loads[+].p_W=1"),
      "--set 'loads[+].p_W=1': [+] appends to lists of values only; loads is a list of messages");
  EXPECT_EQ(errorOf(c, "solver.dt_s"),
            "--set 'solver.dt_s': expected PATH=VALUE, e.g. solver.dt_s=2e-6");
  EXPECT_EQ(errorOf(c, "loads[0.p_W=1"), "--set 'loads[0.p_W=1': missing ']' in the path");
}

TEST(Overrides, ValuesOfTheWrongType) {
  Case c = base();
  EXPECT_EQ(errorOf(c, "solver.dt_s=fast"),
            "--set 'solver.dt_s=fast': field solver.dt_s expects a number, got 'fast'");
  EXPECT_EQ(errorOf(c, "solver.dt_s="),
            "--set 'solver.dt_s=': field solver.dt_s expects a number, got ''");
  EXPECT_EQ(
      errorOf(c, "solver.threads=1.5"),
      "--set 'solver.threads=1.5': field solver.threads expects a whole number (int32), got '1.5'");
  EXPECT_EQ(errorOf(c, "solver.threads=99999999999"),
            "--set 'solver.threads=99999999999': field solver.threads expects a whole number "
            "(int32), got "
            "'99999999999'");
  EXPECT_EQ(errorOf(c, "breakers[brk].closed=yes"),
            "--set 'breakers[brk].closed=yes': field breakers[brk].closed expects true or false, "
            "got 'yes'");
  EXPECT_EQ(errorOf(c, "loads[ld1].connection=WYE"),
            "--set 'loads[ld1].connection=WYE': field loads[ld1].connection expects one of "
            "STAR_GROUNDED, "
            "STAR_FLOATING, DELTA, got 'WYE'");
}

}  // namespace
}  // namespace mg::cases
