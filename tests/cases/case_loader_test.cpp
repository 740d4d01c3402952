#include "cases/case_loader.h"
#include "cases/inverter_params.h"
#include "cases/kinds.h"

#include <gtest/gtest.h>
#include <fstream>
#include <regex>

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
            "t_end_s, record_every, threads, damp_discontinuities, voltage_limit_pu, init.");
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
  EXPECT_STREQ(p[0].kind->name, "bus");
  EXPECT_EQ(p[1].element, "b2");
  EXPECT_STREQ(p[2].kind->name, "line");
  EXPECT_EQ(p[2].phase, 1);
}

// Issue 12: an impedance so small next to its voltage that the solver cannot resolve its current
// (net::kMinImpedanceOhmPerVolt) is refused at the element's field, whichever element makes it.
// kSmall's buses are 400 V: the bound is 1e-10 * sqrt(2/3) * 400 = 3.266e-8 ohm.
TEST(CaseLoader, ImpedancesTooSmallToResolveAreRefusedAtTheirField) {
  const std::string base = kSmall;  // 6 lines; an added element is on line 7
  struct Probe {
    std::string text, where, says;
  };
  const std::vector<Probe> cases = {
      {"sources { name: \"g2\" bus: \"b2\" r_ohm: 1e-20 }\n", "case.pbtxt:7:32: source 'g2': ",
       "its impedance r_ohm + 2 l_H / dt_s is 1e-20 ohm at the network step, below 3.266e-08 ohm"},
      {"breakers { name: \"k\" from: \"b1\" to: \"b2\" r_closed_ohm: 1e-25 }\n",
       "case.pbtxt:7:42: breaker 'k': ", "field r_closed_ohm is 1e-25 ohm"},
      {"faults { name: \"f\" bus: \"b2\" kind: LL r_fault_ohm: 1e-28 }\n",
       "case.pbtxt:7:39: fault 'f': ", "field r_fault_ohm is 1e-28 ohm"},
      {"lines { name: \"l2\" from: \"b1\" to: \"b2\" length_km: 1e-3 r1_ohm_per_km: 1e-27 }\n",
       "case.pbtxt:7:56: line 'l2': ",
       "its positive-sequence series impedance (r1 + x1 / (pi f dt_s)) times length_km is 1e-30"},
      {"lines { name: \"l2\" from: \"b1\" to: \"b2\" length_km: 1 r1_ohm_per_km: 1 c1_nF_per_km: "
       "1e21 }\n",
       "case.pbtxt:7:70: line 'l2': ",
       "the impedance of its positive-sequence shunt capacitance is 1e-17 ohm"},
      {"loads { name: \"ld2\" bus: \"b2\" p_W: 1e30 }\n", "case.pbtxt:7:31: load 'ld2': ",
       "its resistance per phase (from p_W at v_ll_rms_V) is 1.6e-25 ohm"},
      {"loads { name: \"ld2\" bus: \"b2\" p_W: 1 q_var: 1e30 arrangement: SERIES }\n",
       "case.pbtxt:7:31: load 'ld2': ", "its series R-L impedance per phase"},
      {"loads { name: \"ld2\" bus: \"b2\" q_var: -1e25 connection: DELTA }\n",
       "case.pbtxt:7:31: load 'ld2': ",
       "the impedance of its capacitance per phase (from q_var at v_ll_rms_V) is 7.54e-23 ohm"},
      {"loads { name: \"ld2\" bus: \"b2\" p_W: 1 neutral_r_ohm: 1e-20 }\n",
       "case.pbtxt:7:38: load 'ld2': ", "field neutral_r_ohm is 1e-20 ohm"},
  };
  for (const auto& c : cases) {
    const auto p = problemsOf(base + c.text);
    ASSERT_EQ(p.size(), 1u) << c.text << (p.empty() ? "" : p[0]);
    EXPECT_EQ(p[0].rfind(c.where + c.says, 0), 0u) << p[0];
  }
}

// The bound itself, on both sides, for a resistive source (its current is the case of issue 12:
// 8.4e6 A for 55 A at r_ohm = 1e-20), and scaled with the voltage.
TEST(CaseLoader, ImpedanceBoundIsPerVoltOfThePeakPhaseVoltage) {
  const std::string src = std::string(kSmall) + "sources { name: \"g2\" bus: \"b2\" r_ohm: ";
  EXPECT_TRUE(problemsOf(src + "3.3e-8 }\n").empty());
  EXPECT_EQ(problemsOf(src + "3.2e-8 }\n").size(), 1u);
  // At 400 kV the bound is 1000 times higher.
  const std::vector<std::string> kv400 = {"buses[b1].v_ll_rms_V=4e5", "buses[b2].v_ll_rms_V=4e5"};
  EXPECT_TRUE(problemsOf(src + "3.3e-5 }\n", kv400).empty());
  EXPECT_EQ(problemsOf(src + "3.2e-5 }\n", kv400).size(), 1u);
  // An inductance counts as 2 L / dt_s.
  EXPECT_TRUE(problemsOf(src + "0 l_H: 1.7e-13 }\n").empty());
  EXPECT_EQ(problemsOf(src + "0 l_H: 1.6e-13 }\n").size(), 1u);
}

// A line whose sequences are far apart (issue 12: r0, x0 of 1e19 ohm/km abort at the phase-domain
// determinant) is refused beyond net::kMaxSequenceRatio, for its series impedances and its
// capacitances, in either direction.
TEST(CaseLoader, LineSequencesTooFarApartAreRefused) {
  const std::string line = "lines { name: \"l2\" from: \"b1\" to: \"b2\" length_km: 1 ";
  auto problems = [&](const std::string& data) {
    return problemsOf(kSmall + line + data + " }\n");
  };
  EXPECT_TRUE(problems("r1_ohm_per_km: 1 r0_ohm_per_km: 9e5").empty());
  EXPECT_TRUE(problems("r1_ohm_per_km: 9e5 r0_ohm_per_km: 1").empty());
  for (const char* data :
       {"r1_ohm_per_km: 1 r0_ohm_per_km: 1.1e6", "r1_ohm_per_km: 1.1e6 r0_ohm_per_km: 1",
        "r1_ohm_per_km: 0.2 x1_ohm_per_km: 0.1 r0_ohm_per_km: 1e19 x0_ohm_per_km: 1e19"}) {
    const auto p = problems(data);
    ASSERT_EQ(p.size(), 1u) << data;
    EXPECT_EQ(p[0].rfind("case.pbtxt:7:53: line 'l2': its zero- and positive-sequence series "
                         "impedances at the network step (",
                         0),
              0u)
        << p[0];
    EXPECT_NE(p[0].find("more than 1000000"), std::string::npos) << p[0];
  }
  EXPECT_TRUE(problems("r1_ohm_per_km: 1 c1_nF_per_km: 100 c0_nF_per_km: 1e-4").empty());
  const auto p = problems("r1_ohm_per_km: 1 c1_nF_per_km: 100 c0_nF_per_km: 1e-5");
  ASSERT_EQ(p.size(), 1u);
  EXPECT_EQ(p[0].rfind("case.pbtxt:7:70: line 'l2': its zero- and positive-sequence shunt "
                       "capacitances (1e-14 and 1e-07 F) are a factor 1e+07 apart",
                       0),
            0u)
      << p[0];
  // Through a line type, the problem points at the line's line_type.
  const auto t = problemsOf(std::string(kSmall) +
                            "line_types { name: \"t\" r1_ohm_per_km: 1 r0_ohm_per_km: 1e7 }\n" +
                            line + "line_type: \"t\" }\n");
  ASSERT_EQ(t.size(), 1u);
  EXPECT_EQ(t[0].rfind("case.pbtxt:8:53: line 'l2': its zero- and positive-sequence", 0), 0u)
      << t[0];
}

// The inverter's filter branches against the same bound (inv::validate): their currents feed the
// controllers.
TEST(CaseLoader, InverterFilterImpedancesTooSmallToResolveAreRefused) {
  const std::string inv = std::string(kSmall) + "inverters { name: \"inv1\" bus: \"b2\" ";
  // v_dc 290 V: the bound is 2.9e-8 ohm; 2 l_f / dt_s at dt_s = 1e-5.
  EXPECT_TRUE(problemsOf(inv + "filter { l_f_H: 1.5e-13 } }\n").empty());
  const auto p = problemsOf(inv + "filter { l_f_H: 1.4e-13 } }\n");
  ASSERT_EQ(p.size(), 1u);
  EXPECT_EQ(p[0],
            "case.pbtxt:7:45: inverter 'inv1': filter.l_f_H = 1.4e-13 is invalid: must be such "
            "that the bridge branch's impedance at the network step, r_lf_ohm + 2 l_f_H / dt = "
            "2.8e-08 ohm is at least 2.9e-08 ohm, 1e-10 ohm per volt of the inverter's largest "
            "voltage, 290 V (dc link or reference peak): its current's rounding error is about "
            "3e-16 V / z, 3e-6 A at the bound");
  for (const auto& [text, field] : std::vector<std::pair<std::string, std::string>>{
           {"filter { c_f_F: 1e12 }", "filter.c_f_F = 1e+12 is invalid"},
           {"filter { r_coupling_ohm: 1e-20 }", "filter.r_coupling_ohm = 1e-20 is invalid"},
           {"filter { l_coupling_H: 1e-20 }", "filter.l_coupling_H = 1e-20 is invalid"},
           {"fidelity: IDEAL reference { v_rms_V: 1e6 }",
            "reference.v_rms_V = 1000000 is invalid: must be at most 707107 V for fidelity "
            "IDEAL"}}) {
    const auto q = problemsOf(inv + text + " }\n");
    ASSERT_GE(q.size(), 1u) << text;
    EXPECT_NE(q[0].find("inverter 'inv1': " + field), std::string::npos) << q[0];
  }
}

TEST(CaseLoader, DecisionIntervalOfMoreThan1e9StepsIsRefused) {
  const std::string inv =
      std::string(kSmall) +
      "inverters { name: \"inv1\" bus: \"b2\" controller: SMC sampling { t_di_s: ";
  const std::vector<std::string> long_run = {"solver.t_end_s=2e4"};
  EXPECT_TRUE(problemsOf(inv + "1e4 } }\n", long_run).empty());
  const auto p = problemsOf(inv + "1.1e4 } }\n", long_run);
  ASSERT_EQ(p.size(), 1u);
  EXPECT_EQ(p[0].rfind("case.pbtxt:7:63: inverter 'inv1': sampling.t_di_s = 11000 is invalid: "
                       "must be at most 1e+09 network steps (10000 s)",
                       0),
            0u)
      << p[0];
}

TEST(CaseLoader, MoreThan1024ThreadsAreRefused) {
  EXPECT_TRUE(problemsOf(kSmall, {"solver.threads=1024"}).empty());
  const auto p = problemsOf(kSmall, {"solver.threads=1025"});
  ASSERT_EQ(p.size(), 1u);
  EXPECT_EQ(
      p[0].rfind("--set 'solver.threads=1025': solver: field threads = 1025 is more than 1024", 0),
      0u)
      << p[0];
}

// The inverter's defaults have one source, InverterParams{} (inverters/inverter.h), which
// fillDefaults applies through fromInverterParams; case.proto documents them in comments
// ("default X" on a field's line or in the comment block just above it). Every optional field
// of message Inverter and its nested messages must document its default, and the value must be
// the C++ one (numbers to 1e-12 relative, bools, enum names): a stale comment (case.proto said
// 20000 Hz and false for the carrier and regular_sampled while the code used 25000 and true)
// fails here.
TEST(CaseProto, InverterDefaultsDocumentedAsTheCodeHasThem) {
  std::ifstream in(std::string(MG_SOURCE_DIR) + "/cases/case.proto");
  ASSERT_TRUE(in.good());
  const Inverter defaults = fromInverterParams(inv::InverterParams{});
  const auto* top = Inverter::descriptor();
  const std::regex field_re(R"(^\s*optional\s+\w+\s+(\w+)\s*=\s*\d+;\s*(//(.*))?$)");
  const std::regex default_re(R"(default ([-+0-9.eE]+|true|false|[A-Z_]+))");
  std::string line, block;
  int depth = 0, checked = 0;
  bool inside = false;
  const google::protobuf::Descriptor* nested = nullptr;  // the nested message we are in
  std::smatch m;
  while (std::getline(in, line)) {
    if (!inside) {
      inside = line.rfind("message Inverter {", 0) == 0;
      depth = inside ? 1 : 0;
      continue;
    }
    const std::string trimmed = line.substr(std::min(line.find_first_not_of(' '), line.size()));
    if (trimmed.rfind("message ", 0) == 0) {
      const std::string type = trimmed.substr(8, trimmed.find(' ', 8) - 8);
      nested = top->FindNestedTypeByName(type);
      ++depth;
      block.clear();
      continue;
    }
    if (trimmed.rfind("enum ", 0) == 0) ++depth;
    if (trimmed == "}") {
      if (--depth == 0) break;
      if (depth == 1) nested = nullptr;
      block.clear();
      continue;
    }
    if (trimmed.rfind("//", 0) == 0) {
      block += trimmed + " ";
      continue;
    }
    if (std::regex_match(line, m, field_re)) {
      const std::string name = m[1], comment = block + std::string(m[3]);
      block.clear();
      const google::protobuf::Message* msg = &defaults;
      const google::protobuf::Descriptor* d = top;
      if (nested) {  // the field of Inverter holding that message
        const google::protobuf::FieldDescriptor* holder = nullptr;
        for (int i = 0; i < top->field_count(); ++i)
          if (top->field(i)->message_type() == nested) holder = top->field(i);
        ASSERT_NE(holder, nullptr) << nested->name();
        msg = &defaults.GetReflection()->GetMessage(defaults, holder);
        d = nested;
      }
      const auto* f = d->FindFieldByName(name);
      ASSERT_NE(f, nullptr) << name;
      std::smatch dm;
      ASSERT_TRUE(std::regex_search(comment, dm, default_re))
          << d->name() << "." << name << ": no \"default X\" in case.proto";
      const std::string doc = dm[1];
      const auto* r = msg->GetReflection();
      using FD = google::protobuf::FieldDescriptor;
      switch (f->cpp_type()) {
        case FD::CPPTYPE_DOUBLE: {
          const double code = r->GetDouble(*msg, f), documented = std::stod(doc);
          EXPECT_LE(std::abs(code - documented), 1e-12 * std::abs(code))
              << d->name() << "." << name << ": case.proto says " << doc << ", the code " << code;
          break;
        }
        case FD::CPPTYPE_INT32:
          EXPECT_EQ(std::to_string(r->GetInt32(*msg, f)), doc) << d->name() << "." << name;
          break;
        case FD::CPPTYPE_BOOL:
          EXPECT_EQ(r->GetBool(*msg, f) ? "true" : "false", doc) << d->name() << "." << name;
          break;
        case FD::CPPTYPE_ENUM:
          EXPECT_EQ(r->GetEnum(*msg, f)->name(), doc) << d->name() << "." << name;
          break;
        default:
          ADD_FAILURE() << d->name() << "." << name << ": unexpected type";
      }
      ++checked;
      continue;
    }
    block.clear();
  }
  EXPECT_GE(checked, 40) << "fields checked";
  RecordProperty("fields_checked", checked);
}

}  // namespace
}  // namespace mg::cases
