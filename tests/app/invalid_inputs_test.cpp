// Invalid inputs: each gives exit 2 and its pinned message (one line of stderr, whole).
#include <gtest/gtest.h>

#include "tests/app/cli.h"

namespace mg::app::testing {
namespace {

// A valid case; each variant replaces one of its lines (1-based) or, with line 0, adds line 7.
const std::vector<std::string> kBase = {
    R"(solver { dt_s: 1e-5 t_end_s: 0.02 })",
    R"(buses { name: "b1" v_ll_rms_V: 400 })",
    R"(buses { name: "b2" v_ll_rms_V: 400 })",
    R"(sources { name: "g" bus: "b1" l_H: 1e-4 })",
    R"(lines { name: "l1" from: "b1" to: "b2" length_km: 1 r1_ohm_per_km: 0.2 x1_ohm_per_km: 0.1 })",
    R"(loads { name: "ld" bus: "b2" p_W: 1000 })",
};

struct Invalid {
  const char* what;
  int line;  // replaced; 0: appended as line 7; -1: the whole file
  std::string text;
  std::string message;  // the stderr line expected
  std::vector<std::string> sets = {};
};

const std::vector<Invalid> kInvalid = {
    {"syntax error", 1, R"(solver { dt_s: 1e-5 t_end_s 0.02 })",
     "case.pbtxt:1:29: Expected \":\", found \"0.02\"."},
    {"missing brace", 0, R"(loads { name: "x")",
     "case.pbtxt:8:1: Expected identifier, got: end of file (is a '}' missing?)"},
    {"unknown field", 0, R"(breakers { name: "k" form: "b1" })",
     "case.pbtxt:7:22: Message type \"mg.cases.Breaker\" has no field named \"form\". Valid "
     "fields: name, from, to, "
     "closed, r_closed_ohm, r_open_ohm, interrupt_at_zero."},
    {"bad enum", 6, R"(loads { name: "ld" bus: "b2" p_W: 1000 connection: WYE })",
     "case.pbtxt:6:52: Unknown enumeration value of \"WYE\" for field \"connection\". Valid "
     "values: STAR_GROUNDED, "
     "STAR_FLOATING, DELTA."},
    {"wrong value type", 2, R"(buses { name: "b1" v_ll_rms_V: "400" })",
     "case.pbtxt:2:32: Expected double, got: \"400\""},
    {"dt_s <= 0", 1, R"(solver { dt_s: -1e-5 t_end_s: 0.02 })",
     "case.pbtxt:1:10: solver: field dt_s must be > 0 (got -1e-05)"},
    {"t_end_s <= 0", 1, R"(solver { dt_s: 1e-5 })",
     "case.pbtxt:1:1: solver: field t_end_s must be > 0 (got 0)"},
    {"dt_s longer than t_end_s", 1, R"(solver { dt_s: 1 t_end_s: 0.5 })",
     "case.pbtxt:1:10: solver: field dt_s = 1 is longer than t_end_s = 0.5"},
    {"record_every < 1", 1, R"(solver { dt_s: 1e-5 t_end_s: 0.02 record_every: 0 })",
     "case.pbtxt:1:35: solver: field record_every must be >= 1 (got 0)"},
    {"threads < 1", 1, R"(solver { dt_s: 1e-5 t_end_s: 0.02 threads: -2 })",
     "case.pbtxt:1:35: solver: field threads must be >= 1 (got -2)"},
    {"no buses", -1, R"(solver { dt_s: 1e-5 t_end_s: 0.02 })",
     "case.pbtxt: case: no buses: a case needs at least one bus"},
    {"bus voltage <= 0", 3, R"(buses { name: "b2" v_ll_rms_V: 0 })",
     "case.pbtxt:3:20: bus 'b2': field v_ll_rms_V must be > 0 (got 0)"},
    {"duplicate name", 0, R"(faults { name: "l1" bus: "b2" })",
     "case.pbtxt:7:10: fault 'l1': field name 'l1' is already used by line 'l1' (case.pbtxt:5:9)"},
    {"name with a space", 0, R"(faults { name: "f 1" bus: "b2" })",
     "case.pbtxt:7:10: fault 'f 1': field name 'f 1' may hold only letters, digits and '_' (it "
     "prefixes output columns)"},
    {"element without a name", 0, R"(faults { bus: "b2" })",
     "case.pbtxt:7:1: faults[0]: field name must be set (every element needs a unique name)"},
    {"unknown bus", 6, R"(loads { name: "ld" bus: "b3" p_W: 1000 })",
     "case.pbtxt:6:20: load 'ld': field bus: no bus 'b3' (buses: b1, b2)"},
    {"line from = to", 5,
     R"(lines { name: "l1" from: "b1" to: "b1" length_km: 1 r1_ohm_per_km: 0.2 })",
     "case.pbtxt:5:31: line 'l1': fields from and to are the same bus 'b1'"},
    {"negative resistance", 5,
     R"(lines { name: "l3" from: "b1" to: "b2" length_km: 1 r1_ohm_per_km: -0.2 x1_ohm_per_km: 0.1 })",
     "case.pbtxt:5:53: line 'l3': field r1_ohm_per_km must be >= 0 (got -0.2)"},
    {"zero length", 5, R"(lines { name: "l1" from: "b1" to: "b2" r1_ohm_per_km: 0.2 })",
     "case.pbtxt:5:1: line 'l1': field length_km must be > 0 (got 0)"},
    {"line without impedance", 5,
     R"(lines { name: "l1" from: "b1" to: "b2" length_km: 1 c1_nF_per_km: 10 })",
     "case.pbtxt:5:1: line 'l1': r1_ohm_per_km and x1_ohm_per_km are both 0 (give the series "
     "impedance or a line_type)"},
    {"unknown line type", 5,
     R"(lines { name: "l1" from: "b1" to: "b2" length_km: 1 line_type: "NAYY" })",
     "case.pbtxt:5:53: line 'l1': field line_type: no line type 'NAYY' (line types: none)"},
    {"line type and data", 0,
     R"(line_types { name: "t" r1_ohm_per_km: 0.1 } lines { name: "l2" from: "b1" to: "b2" length_km: 1 line_type: "t" r1_ohm_per_km: 1 })",
     "case.pbtxt:7:97: line 'l2': give either line_type or the per-km data (r1_ohm_per_km, ...), "
     "not both"},
    {"negative load power", 6, R"(loads { name: "ld" bus: "b2" p_W: -1000 })",
     "case.pbtxt:6:30: load 'ld': field p_W must be >= 0 (got -1000)"},
    {"load of no power", 6, R"(loads { name: "ld" bus: "b2" })",
     "case.pbtxt:6:1: load 'ld': fields p_W and q_var are both 0 (a load must draw power)"},
    {"neutral resistance of a delta load", 6,
     R"(loads { name: "ld" bus: "b2" p_W: 1 connection: DELTA neutral_r_ohm: 5 })",
     "case.pbtxt:6:55: load 'ld': field neutral_r_ohm applies to a STAR_GROUNDED load only"},
    {"star load phases out of order", 6, R"(loads { name: "ld" bus: "b2" p_W: 1000 phases: "ba" })",
     "case.pbtxt:6:40: load 'ld': field phases 'ba' does not fit a star load (a, b, c in this "
     "order: a, bc, abc, ...)"},
    {"delta load phases", 6,
     R"(loads { name: "ld" bus: "b2" p_W: 1000 connection: DELTA phases: "ac" })",
     "case.pbtxt:6:58: load 'ld': field phases 'ac' does not fit a DELTA load (ab, bc, ca or "
     "abc)"},
    {"floating star on one phase", 6,
     R"(loads { name: "ld" bus: "b2" p_W: 1000 connection: STAR_FLOATING phases: "a" })",
     "case.pbtxt:6:66: load 'ld': a STAR_FLOATING load needs at least two phases (got 'a')"},
    {"per-leg and total powers", 6,
     R"(loads { name: "ld" bus: "b2" p_W: 1000 phase_p_W: [1, 2, 3] })",
     "case.pbtxt:6:30: load 'ld': give either p_W and q_var or phase_p_W and phase_q_var, not "
     "both"},
    {"per-leg powers not one per leg", 6,
     R"(loads { name: "ld" bus: "b2" phases: "ab" phase_p_W: [1, 2, 3] })",
     "case.pbtxt:6:43: load 'ld': field phase_p_W has 3 values, one per leg is 2"},
    {"negative per-leg power", 6, R"(loads { name: "ld" bus: "b2" phases: "a" phase_p_W: -5 })",
     "case.pbtxt:6:42: load 'ld': field phase_p_W[0] must be >= 0 (got -5)"},
    {"zip shares", 6, R"(loads { name: "ld" bus: "b2" p_W: 1000 zip { z: 0.5 i: 0.2 p: 0.2 } })",
     "case.pbtxt:6:40: load 'ld': zip: shares z + i + p must sum to 1 (got 0.9)"},
    {"zip threshold", 6, R"(loads { name: "ld" bus: "b2" p_W: 1000 zip { z: 1 v_min_pu: 1.5 } })",
     "case.pbtxt:6:51: load 'ld': zip: field v_min_pu must be in (0, 1] (got 1.5)"},
    {"negative inductance", 4, R"(sources { name: "g" bus: "b1" l_H: -1e-4 })",
     "case.pbtxt:4:31: source 'g': field l_H must be >= 0 (got -1e-04)"},
    {"ideal source", 4, R"(sources { name: "g" bus: "b1" r_ohm: 0 })",
     "case.pbtxt:4:31: source 'g': fields r_ohm and l_H are both 0 (an ideal source has no Norton "
     "form)"},
    {"breaker resistances", 0,
     R"(breakers { name: "k" from: "b1" to: "b2" r_closed_ohm: 10 r_open_ohm: 1 })",
     "case.pbtxt:7:59: breaker 'k': field r_open_ohm must be > r_closed_ohm = 10 (got 1)"},
    {"fault phases", 0, R"(faults { name: "f" bus: "b2" kind: LL phases: "a" })",
     "case.pbtxt:7:39: fault 'f': field phases 'a' does not fit kind LL (needs 2 distinct phases "
     "of a, b, c)"},
    {"bus connected to nothing", 0, R"(buses { name: "b3" v_ll_rms_V: 400 })",
     "case.pbtxt:7:1: bus 'b3' is connected to nothing (its rows of the nodal matrix would be "
     "empty)"},
    {"island without ground", 0,
     R"(buses { name: "b3" v_ll_rms_V: 400 } buses { name: "b4" v_ll_rms_V: 400 } lines { name: "l9" from: "b3" to: "b4" length_km: 1 r1_ohm_per_km: 1 })",
     "case.pbtxt:7:1: buses 'b3', 'b4' have no path to ground (add a source, an inverter, a "
     "grounded load or line capacitance)"},
    {"event after t_end", 0, R"(events { t_s: 0.5 load_off: "ld" })",
     "case.pbtxt:7:10: events[0]: field t_s must be in [0, t_end_s = 0.02] (got 0.5)"},
    {"event on the wrong kind", 0, R"(events { t_s: 0.01 fault_apply: "ld" })",
     "case.pbtxt:7:20: events[0]: field fault_apply: no fault 'ld' ('ld' is a load) (faults: "
     "none)"},
    {"event without action", 0, R"(events { t_s: 0.01 label: "nothing" })",
     "case.pbtxt:7:1: events[0] ('nothing'): no action (set one of source, load_on, load_off, "
     "breaker_open, "
     "breaker_close, fault_apply, fault_clear, dc_step, dc_ramp, reference)"},
    {"source change of nothing", 0, R"(events { t_s: 0.01 source { source: "g" } })",
     "case.pbtxt:7:20: events[0]: field source: set at least one of v_ll_rms_V, f_Hz, phase_deg"},
    {"window t1 <= t0", 0, R"(windows { name: "w" t0_s: 0.01 t1_s: 0.005 })",
     "case.pbtxt:7:32: window 'w': field t1_s must be > t0_s = 0.01 (got 0.005)"},
    {"window after t_end", 0, R"(windows { name: "w" t0_s: 0.01 t1_s: 0.05 })",
     "case.pbtxt:7:32: window 'w': field t1_s must be <= t_end_s = 0.02 (got 0.05)"},
    {"settling band <= 0", 0, R"(windows { name: "w" t0_s: 0.01 t1_s: 0.02 band_V: -8 })",
     "case.pbtxt:7:43: window 'w': field band_V must be > 0 (got -8)"},
    {"probe of an unknown bus", 0, R"(probes: "bus:b9:v")",
     "case.pbtxt:7:1: probes[0]: 'bus:b9:v': no bus 'b9' (buses: b1, b2)"},
    {"malformed probe", 0, R"(probes: "b1.v")",
     "case.pbtxt:7:1: probes[0]: 'b1.v': expected <kind>:<element>:<quantity>[:<phase>] (e.g. "
     "bus:b1:v, inv:inv1:uo) "
     "or all_buses, all_sources, all_inverters"},
    {"probe quantity", 0, R"(probes: "line:l1:v")",
     "case.pbtxt:7:1: probes[0]: 'line:l1:v': a line has quantity 'i' only"},
    {"unknown inverter signal", 0,
     R"(inverters { name: "inv1" bus: "b2" } probes: "inv:inv1:volts")",
     "case.pbtxt:7:38: probes[0]: 'inv:inv1:volts': no inverter signal 'volts' (signals: uo, ud, "
     "e, if, io, s, serr, "
     "bridge, emf, margin, vdc, idc, p, q)"},
    {"dt_s does not divide t_di", 0,
     R"(inverters { name: "inv1" bus: "b2" sampling { t_di_s: 15e-6 } })",
     "case.pbtxt:7:47: inverter 'inv1': sampling.t_di_s = 1.5e-05 is invalid: must be a whole "
     "multiple of the network "
     "step dt = 1e-05 s (nearest: 2e-05 s)"},
    {"inverter on an unknown bus", 0, R"(inverters { name: "inv1" bus: "b7" })",
     "case.pbtxt:7:26: inverter 'inv1': field bus: no bus 'b7' (buses: b1, b2)"},
    {"FLOAT32 in a 1999 COMTRADE record", 0,
     R"(comtrade { revision: 1999 format: FLOAT32 channels: "bus:b1:v" })",
     "case.pbtxt:7:27: comtrade: field format FLOAT32 needs revision 2013 (1999 knows ASCII and "
     "BINARY)"},
    {"unknown --set path",
     0,
     "",
     "--set 'loads[ld].pW=1': no field 'pW' in loads[ld]; valid fields: name, bus, p_W, "
     "q_var, v_ll_rms_V, connection, arrangement, neutral_r_ohm, connected, phases, phase_p_W, "
     "phase_q_var, zip",
     {"loads[ld].pW=1"}},
    {"--set of a bad value",
     0,
     "",
     "--set 'solver.record_every=often': field solver.record_every expects a whole "
     "number (int32), got 'often'",
     {"solver.record_every=often"}},
    {"--set of a bad value for the field",
     0,
     "",
     "--set 'lines[l1].x1_ohm_per_km=-1': line 'l1': field x1_ohm_per_km must be >= 0 (got -1)",
     {"lines[l1].x1_ohm_per_km=-1"}},
};

TEST(InvalidInputs, EachExitsTwoWithItsMessage) {
  ASSERT_GE(kInvalid.size(), 20u);
  TempDir dir;
  {  // the base is valid
    std::string text;
    for (const auto& l : kBase) text += l + "\n";
    spit(dir.file("case.pbtxt"), text);
    const Result ok = microgrid({"validate", "case.pbtxt"}, dir.path());
    ASSERT_EQ(ok.code, 0) << ok.err;
  }
  for (const Invalid& v : kInvalid) {
    std::vector<std::string> lines_of_case = kBase;
    if (v.line < 0)
      lines_of_case = {v.text};
    else if (v.line > 0)
      lines_of_case[static_cast<std::size_t>(v.line - 1)] = v.text;
    else if (!v.text.empty())
      lines_of_case.push_back(v.text);
    std::string text;
    for (const auto& l : lines_of_case) text += l + "\n";
    spit(dir.file("case.pbtxt"), text);
    std::vector<std::string> args = {"validate", "case.pbtxt"};
    for (const auto& s : v.sets) {
      args.push_back("--set");
      args.push_back(s);
    }
    const Result r = microgrid(args, dir.path());
    EXPECT_EQ(r.code, 2) << v.what;
    const auto err = lines(r.err);
    EXPECT_TRUE(std::find(err.begin(), err.end(), v.message) != err.end())
        << v.what << "\nwant: " << v.message << "\ngot:\n"
        << r.err;
  }
}

TEST(InvalidInputs, EveryProblemIsListedOnce) {
  TempDir dir;
  std::string text;
  for (const auto& l : kBase) text += l + "\n";
  text += R"(loads { name: "ld2" bus: "b9" p_W: -1 neutral_r_ohm: -2 }
events { t_s: -1 breaker_open: "x" }
)";
  spit(dir.file("case.pbtxt"), text);
  const Result r = microgrid({"validate", "case.pbtxt"}, dir.path());
  EXPECT_EQ(r.code, 2);
  const auto err = lines(r.err);
  const std::vector<std::string> want = {
      "case.pbtxt:7:21: load 'ld2': field bus: no bus 'b9' (buses: b1, b2)",
      "case.pbtxt:7:31: load 'ld2': field p_W must be >= 0 (got -1)",
      "case.pbtxt:7:39: load 'ld2': field neutral_r_ohm must be >= 0 (got -2)",
      "case.pbtxt:8:10: events[0]: field t_s must be in [0, t_end_s = 0.02] (got -1)",
      "case.pbtxt:8:18: events[0]: field breaker_open: no breaker 'x' (breakers: none)",
      "microgrid: 5 problems found",
  };
  EXPECT_EQ(err, want) << r.err;
}

}  // namespace
}  // namespace mg::app::testing
