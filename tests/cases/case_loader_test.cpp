#include "cases/case_loader.h"

#include <gtest/gtest.h>

#include <google/protobuf/util/message_differencer.h>

#include "core/error.h"
#include "test_dir.h"

namespace mg::cases {
namespace {

using testing::TempDir;

constexpr const char* kSmall =
    R"pb(solver { dt_s: 1e-5 t_end_s: 0.02 }
         buses { name: "b1" v_ll_rms_V: 400 }
         buses { name: "b2" v_ll_rms_V: 400 }
         sources { name: "g" bus: "b1" l_H: 1e-4 }
         lines { name: "l1" from: "b1" to: "b2" length_km: 1 r1_ohm_per_km: 0.2 x1_ohm_per_km: 0.1 }
         loads { name: "ld" bus: "b2" p_W: 1000 }
)pb";

std::vector<std::string> problemsOf(const std::string& text,
                                    const std::vector<std::string>& sets = {}) {
  try {
    loadCaseText(text, "case.pbtxt", sets, "case");
  } catch (const InputError& e) {
    return e.problems();
  }
  return {};
}

TEST(CaseLoader, SmallCaseIsValid) { EXPECT_TRUE(problemsOf(kSmall).empty()); }

TEST(CaseLoader, ParseErrorsAreOneBasedFileLineColumn) {
  const auto p = problemsOf("solver { dt_s: 1e-5 }\nbuses { name: \"b1\" v_ll_rms_V: : 400 }\n");
  ASSERT_EQ(p.size(), 1u);
  EXPECT_EQ(p[0], "case.pbtxt:2:32: Expected double, got: :");
}

TEST(CaseLoader, UnknownFieldListsTheValidFields) {
  const auto p = problemsOf("solver {\n  dtt: 1e-5\n}\n");
  ASSERT_EQ(p.size(), 1u);
  EXPECT_EQ(p[0],
            "case.pbtxt:2:3: Message type \"mg.cases.Solver\" has no field named \"dtt\". Valid "
            "fields: dt_s, "
            "t_end_s, record_every, threads, damp_discontinuities, voltage_limit_pu.");
}

TEST(CaseLoader, BadEnumListsTheValidValues) {
  const auto p = problemsOf("faults { kind: SLGG }\n");
  ASSERT_EQ(p.size(), 1u);
  EXPECT_EQ(p[0],
            "case.pbtxt:1:16: Unknown enumeration value of \"SLGG\" for field \"kind\". Valid "
            "values: SLG, LL, "
            "LLG, THREE_PHASE, THREE_PHASE_GROUND (in Fault); IDEAL, CAPACITOR (in DcLink).");
}

TEST(CaseLoader, MissingBraceSaysEndOfFile) {
  const auto p = problemsOf("solver { dt_s: 1e-5\n");
  ASSERT_EQ(p.size(), 1u);
  EXPECT_EQ(p[0], "case.pbtxt:2:1: Expected identifier, got: end of file (is a '}' missing?)");
}

TEST(CaseLoader, ValidationCollectsEveryProblemWithItsLocation) {
  const std::string text =
      std::string(kSmall) +
      "lines { name: \"l3\" from: \"b1\" to: \"b9\" length_km: 1 r1_ohm_per_km: -0.2 }\n"
      "events { t_s: 0.5 breaker_open: \"l1\" }\n";
  const auto p = problemsOf(text);
  ASSERT_EQ(p.size(), 4u);
  EXPECT_EQ(p[0], "case.pbtxt:7:31: line 'l3': field to: no bus 'b9' (buses: b1, b2)");
  EXPECT_EQ(p[1], "case.pbtxt:7:53: line 'l3': field r1_ohm_per_km must be >= 0 (got -0.2)");
  EXPECT_EQ(p[2], "case.pbtxt:8:10: events[0]: field t_s must be in [0, t_end_s = 0.02] (got 0.5)");
  EXPECT_EQ(p[3],
            "case.pbtxt:8:19: events[0]: field breaker_open: no breaker 'l1' ('l1' is a line) "
            "(breakers: none)");
}

TEST(CaseLoader, ProblemsInOverriddenFieldsNameTheOverride) {
  const auto p = problemsOf(kSmall, {"lines[l1].r1_ohm_per_km=-1", "solver.record_every=0"});
  ASSERT_EQ(p.size(), 2u);
  EXPECT_EQ(p[0], "--set 'solver.record_every=0': solver: field record_every must be >= 1 (got 0)");
  EXPECT_EQ(
      p[1],
      "--set 'lines[l1].r1_ohm_per_km=-1': line 'l1': field r1_ohm_per_km must be >= 0 (got -1)");
}

TEST(CaseLoader, OverrideErrorsAndValidationErrorsComeTogether) {
  const auto p = problemsOf(std::string(kSmall) + "loads { name: \"ld2\" bus: \"b7\" p_W: 1 }\n",
                            {"solver.dtt=1"});
  ASSERT_EQ(p.size(), 2u);
  EXPECT_EQ(p[0].rfind("--set 'solver.dtt=1': no field 'dtt' in solver", 0), 0u);
  EXPECT_EQ(p[1], "case.pbtxt:7:21: load 'ld2': field bus: no bus 'b7' (buses: b1, b2)");
}

TEST(CaseLoader, DefaultsAreFilledIn) {
  const LoadedCase c = loadCaseText(
      std::string(kSmall) +
          "breakers { name: \"brk\" from: \"b1\" to: \"b2\" }\n"
          "faults { name: \"f\" bus: \"b2\" kind: LLG }\n"
          "inverters { name: \"inv1\" bus: \"b2\" }\ncomtrade { }\nprobes: \"all_buses\"\n",
      "case.pbtxt", {}, "from_file");
  const Case& s = c.spec;
  EXPECT_EQ(s.metadata().name(), "from_file");
  EXPECT_EQ(s.f_nominal_hz(), 50.0);
  EXPECT_EQ(s.solver().record_every(), 1);
  EXPECT_EQ(s.solver().threads(), 1);
  EXPECT_EQ(s.solver().voltage_limit_pu(), 10.0);
  EXPECT_TRUE(s.solver().damp_discontinuities());
  EXPECT_EQ(s.loads(0).v_ll_rms_v(), 400.0);  // the bus's
  EXPECT_TRUE(s.loads(0).connected());
  EXPECT_EQ(s.sources(0).v_ll_rms_v(), 400.0);
  EXPECT_EQ(s.sources(0).f_hz(), 50.0);
  EXPECT_EQ(s.sources(0).r_ohm(), 1e-3);
  EXPECT_EQ(s.breakers(0).r_closed_ohm(), 1e-4);
  EXPECT_EQ(s.breakers(0).r_open_ohm(), 1e8);
  EXPECT_TRUE(s.breakers(0).interrupt_at_zero());
  EXPECT_EQ(s.faults(0).phases(), "ab");
  EXPECT_EQ(s.faults(0).r_fault_ohm(), 1e-3);
  // Inverter defaults are inverters/inverter.h's (Table I).
  const Inverter& inv = s.inverters(0);
  EXPECT_EQ(inv.controller(), Inverter::SSMC);
  EXPECT_TRUE(inv.has_controller());
  EXPECT_EQ(inv.filter().l_f_h(), 0.3e-3);
  EXPECT_EQ(inv.filter().c_f_f(), 330e-6);
  EXPECT_EQ(inv.smc().lambda_per_s(), 4480.0);
  EXPECT_EQ(inv.smc().h_v_per_s(), 20000.0);
  EXPECT_EQ(inv.ssmc().w0_rad_per_s(), 314.16);
  EXPECT_EQ(inv.sampling().t_di_s(), 10e-6);
  EXPECT_EQ(inv.dc().v_dc_v(), 290.0);
  EXPECT_EQ(inv.reference().v_rms_v(), 110.0);
  EXPECT_TRUE(inv.filter().has_r_lf_ohm());  // zero defaults are written out too
  EXPECT_EQ(s.comtrade().revision(), 2013);
  EXPECT_EQ(s.comtrade().path(), "comtrade");
  EXPECT_EQ(s.comtrade().station_name(), "from_file");
  EXPECT_TRUE(s.outputs().waveforms_csv());
}

TEST(CaseLoader, PrintedCaseReadsBackTheSame) {
  const LoadedCase c = loadDefaultCase({"solver.record_every=20", "loads[0].p_W=3000"});
  const std::string text = printCase(c.spec, c.overrides, "<default case>");
  EXPECT_NE(text.find("#   --set loads[0].p_W=3000"), std::string::npos);
  const LoadedCase again = loadCaseText(text, "case.pbtxt", {}, "x");
  EXPECT_TRUE(google::protobuf::util::MessageDifferencer::Equals(c.spec, again.spec));
  EXPECT_EQ(again.spec.loads(0).p_w(), 3000);
}

TEST(CaseLoader, DefaultCaseIsThePapersInverter) {
  const LoadedCase c = loadDefaultCase({});
  ASSERT_EQ(c.spec.inverters_size(), 1);
  EXPECT_EQ(c.spec.inverters(0).controller(), Inverter::SSMC);
  EXPECT_EQ(c.spec.inverters(0).filter().l_f_h(), 0.3e-3);
  EXPECT_EQ(c.spec.inverters(0).filter().c_f_f(), 330e-6);
  EXPECT_EQ(c.spec.loads(0).p_w(), 4800);
  EXPECT_EQ(c.spec.loads(0).q_var(), 2400);
}

TEST(CaseLoader, CaseLibraryFilesAreValid) {
  for (const char* f : {"default.pbtxt", "network_demo.pbtxt"}) {
    EXPECT_NO_THROW(loadCaseFile(std::string(MG_SOURCE_DIR) + "/cases/" + f, {})) << f;
  }
}

TEST(CaseLoader, MissingFile) {
  try {
    loadCaseFile("/nonexistent/x.pbtxt", {});
    FAIL();
  } catch (const InputError& e) {
    EXPECT_STREQ(e.what(), "cannot read case file '/nonexistent/x.pbtxt': no such file");
  }
}

TEST(CaseLoader, ProbesExpandAndParse) {
  const LoadedCase c =
      loadCaseText(std::string(kSmall) + "probes: \"all_buses\"\nprobes: \"line:l1:i:b\"\n",
                   "case.pbtxt", {}, "x");
  const auto p = parseProbes(c.spec, c.spec.probes(), "probes", nullptr);
  ASSERT_EQ(p.size(), 3u);
  EXPECT_EQ(p[0].kind, "bus");
  EXPECT_EQ(p[1].element, "b2");
  EXPECT_EQ(p[2].kind, "line");
  EXPECT_EQ(p[2].phase, 1);
}

}  // namespace
}  // namespace mg::cases
