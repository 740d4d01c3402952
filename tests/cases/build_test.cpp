#include "cases/build.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <sstream>

#include "core/comtrade.h"
#include "core/error.h"
#include "test_dir.h"

namespace mg::cases {
namespace {

using testing::slurp;
using testing::TempDir;
namespace fs = std::filesystem;

const std::string kDemo = std::string(MG_SOURCE_DIR) + "/cases/network_demo.pbtxt";

// A grid feeding a load through a line and a breaker, with windows before and after events.
std::string feeder(const std::string& extra) {
  return R"pb(solver { dt_s: 2e-5 t_end_s: 0.2 }
              buses { name: "b1" v_ll_rms_V: 400 }
              buses { name: "b2" v_ll_rms_V: 400 }
              buses { name: "b3" v_ll_rms_V: 400 }
              sources { name: "g" bus: "b1" r_ohm: 0.05 l_H: 2e-4 }
              lines {
                name: "l1"
                from: "b1"
                to: "b2"
                length_km: 1
                r1_ohm_per_km: 0.2
                x1_ohm_per_km: 0.1
                c1_nF_per_km: 100
              }
              breakers { name: "brk" from: "b2" to: "b3" closed: true }
              loads { name: "ld" bus: "b2" p_W: 30000 q_var: 10000 }
              loads { name: "ld3" bus: "b3" p_W: 5000 }
              windows { name: "w1" t0_s: 0.04 t1_s: 0.08 }
              windows { name: "w2" t0_s: 0.12 t1_s: 0.16 }
              windows { name: "w3" t0_s: 0.16 t1_s: 0.2 }
         )pb" +
         extra;
}

double busRms(const Json& summary, const std::string& bus, const std::string& window, int phase) {
  std::string error;
  const Json* v = at(
      summary, "buses[" + bus + "].windows[" + window + "].v_rms_V[" + std::to_string(phase) + "]",
      &error);
  EXPECT_NE(v, nullptr) << error;
  return v ? v->get<double>() : NAN;
}

TEST(Build, NetworkSummaryOfTheDemo) {
  Simulation sim(loadCaseFile(kDemo, {}));
  const NetworkSummary s = sim.summary();
  std::vector<std::pair<std::string, int>> counts;
  for (const auto& k : s.counts) counts.emplace_back(k.many, k.n);
  EXPECT_EQ(counts, (std::vector<std::pair<std::string, int>>{{"buses", 2},
                                                              {"lines", 1},
                                                              {"loads", 1},
                                                              {"sources", 1},
                                                              {"breakers", 0},
                                                              {"transformers", 0},
                                                              {"faults", 1},
                                                              {"inverters", 0}}));
  EXPECT_EQ(s.count("faults"), 1);
  EXPECT_EQ(s.count("transformers"), 0);
  EXPECT_EQ(s.nodes, 6);  // two buses of three phases
  EXPECT_GT(s.nonzeros, s.nodes);
  EXPECT_EQ(s.steps, 16000);
  EXPECT_EQ(s.channels, 7);  // b2 v (3), src i (3), f1 i (1 pole)
}

TEST(Build, SummaryHasTheDocumentedKeysInOrder) {
  const RunResult r = runCase(loadCaseFile(kDemo, {}), {"", true, false});
  ASSERT_EQ(r.exit_code, 0) << r.error;
  std::vector<std::string> keys;
  for (auto it = r.summary.begin(); it != r.summary.end(); ++it) keys.push_back(it.key());
  const std::vector<std::string> want = {"case",           "status",           "dt_s",
                                         "t_end_s",        "t_reached_s",      "steps",
                                         "wall_s",         "realtime_factor",  "threads",
                                         "factorizations", "refactorizations", "topology_changes",
                                         "overrides",      "inverters",        "buses",
                                         "faults",         "branches",         "health"};
  EXPECT_EQ(keys, want);
  EXPECT_EQ(r.summary.at("status").get<std::string>(), "ok");
  EXPECT_EQ(r.summary.at("steps").get<std::int64_t>(), 16000);
  EXPECT_EQ(r.summary.at("factorizations").get<double>(), 1);
  EXPECT_EQ(r.summary.at("refactorizations").get<double>(), 2);  // fault applied, cleared
  // The SLG fault on phase a depresses phase a at b2 during the fault window only.
  EXPECT_LT(busRms(r.summary, "b2", "fault", 0), 0.9 * busRms(r.summary, "b2", "prefault", 0));
  EXPECT_NEAR(busRms(r.summary, "b2", "postfault", 0), busRms(r.summary, "b2", "prefault", 0),
              0.01);
}

TEST(Build, LoadSwitchedOffAndOn) {
  const RunResult r = runCase(loadCaseText(feeder(R"pb(
                                             events { t_s: 0.1 load_off: "ld" }
                                             events { t_s: 0.16 load_on: "ld" }
                                             probes: "load:ld:i"
                                           )pb"),
                                           "case.pbtxt", {}, "x"),
                              {"", true, false});
  ASSERT_EQ(r.exit_code, 0) << r.error;
  const double on = busRms(r.summary, "b2", "w1", 0), off = busRms(r.summary, "b2", "w2", 0);
  EXPECT_GT(off, on + 1.0);  // the line drop goes away
  EXPECT_LT(busRms(r.summary, "b2", "w3", 0), off - 1.0);
}

TEST(Build, BreakerOpenDeenergisesTheBusBehindIt) {
  const RunResult r = runCase(loadCaseText(feeder(R"pb(
                                             events { t_s: 0.1 breaker_open: "brk" }
                                             probes: "breaker:brk:i"
                                           )pb"),
                                           "case.pbtxt", {}, "x"),
                              {"", true, false});
  ASSERT_EQ(r.exit_code, 0) << r.error;
  EXPECT_GT(busRms(r.summary, "b3", "w1", 0), 200.0);
  EXPECT_LT(busRms(r.summary, "b3", "w2", 0), 1.0);
}

TEST(Build, SourceEventsAndEveryFaultKind) {
  for (const char* kind : {"SLG", "LL", "LLG", "THREE_PHASE", "THREE_PHASE_GROUND"}) {
    const RunResult r =
        runCase(loadCaseText(feeder(std::string("faults { name: \"f\" bus: \"b2\" kind: ") + kind +
                                    R"pb(                                          r_fault_ohm: 0.1 }
                                                                                   events { t_s: 0.1 fault_apply: "f" }
events { t_s: 0.12 fault_clear: "f" }
events { t_s: 0.12 source { source: "g" v_ll_rms_V: 380 f_Hz: 50 phase_deg: 30 } }
probes: "fault:f:i"
)pb"),
                             "case.pbtxt", {}, "x"),
                {"", true, false});
    ASSERT_EQ(r.exit_code, 0) << kind << ": " << r.error;
    // Each pole clears at its own current zero: one topology change per distinct instant.
    EXPECT_GE(r.summary.at("topology_changes").get<double>(), 2) << kind;
    EXPECT_EQ(r.summary.at("refactorizations").get<double>(),
              r.summary.at("topology_changes").get<double>())
        << kind;
    EXPECT_LT(busRms(r.summary, "b1", "w3", 0), busRms(r.summary, "b1", "w1", 0) * 0.97)
        << kind;  // 380 V
  }
}

// A bus's v_rms_V spans whole cycles of its measured frequency (it spanned f_nominal_Hz's: at
// 49.14 Hz a 0.2 s window held 9.83 cycles and each phase read up to 0.8 % wrong). A source at
// 49.14 Hz behind 1 mohm into a resistive load: every phase's rms is the divider's
// 400/sqrt 3 * R / (R + r) exactly, up to the span rounded to a whole step (at most half a step
// of v^2 in 0.2 s: 5e-5 relative; 1e-4 asked), and the bus's f_Hz is 49.14 (1e-6 Hz).
TEST(Build, BusRmsOverWholeCyclesOfTheMeasuredFrequency) {
  const RunResult r = runCase(loadCaseText(R"pb(solver { dt_s: 2e-5 t_end_s: 0.3 }
                                                buses { name: "b1" v_ll_rms_V: 400 }
                                                sources { name: "g" bus: "b1" f_Hz: 49.14 r_ohm: 1e-3 }
                                                loads { name: "ld" bus: "b1" p_W: 3000 }
                                                windows { name: "w" t0_s: 0.1 t1_s: 0.3 })pb",
                                           "bus_rms", {}, "bus_rms"),
                              {"", true, false});
  ASSERT_EQ(r.exit_code, 0) << r.error;
  const double r_load = 400.0 * 400.0 / 3000.0;
  const double expected = 400.0 / std::sqrt(3.0) * r_load / (r_load + 1e-3);
  for (int k = 0; k < 3; ++k)
    EXPECT_NEAR(busRms(r.summary, "b1", "w", k) / expected - 1.0, 0.0, 1e-4) << k;
  EXPECT_NEAR(r.summary.at("buses").at(0).at("windows").at(0).at("f_Hz").get<double>(), 49.14,
              1e-6);
}

TEST(Build, OutputsInTheDirectory) {
  TempDir dir;
  const RunResult r =
      runCase(loadCaseFile(kDemo, {"solver.record_every=10"}), {dir.path(), true, false});
  ASSERT_EQ(r.exit_code, 0) << r.error;
  const std::string csv = slurp(dir.file("waveforms.csv"));
  EXPECT_EQ(csv.substr(0, csv.find('\n')),
            "t_s,b2_v_a_V,b2_v_b_V,b2_v_c_V,src_i_a_A,src_i_b_A,src_i_c_A,f1_i_ag_A");
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'),
            1 + 16000 / 10 + 1);  // header, t = 0, every 10th
  const Json summary = Json::parse(slurp(dir.file("summary.json")));
  EXPECT_EQ(summary.at("status").get<std::string>(), "ok");
  EXPECT_EQ(summary.at("steps").get<double>(), 16000);
  EXPECT_EQ(jsonText(summary), jsonText(r.summary));  // the file holds what the run returned
  const std::string as_run = slurp(dir.file("case.pbtxt"));
  EXPECT_NE(as_run.find("#   --set solver.record_every=10"), std::string::npos);
  EXPECT_NE(as_run.find("record_every: 10"), std::string::npos);
  EXPECT_NO_THROW(loadCaseFile(dir.file("case.pbtxt"), {}));
}

TEST(Build, FailedRunKeepsItsOutputs) {
  // At 0.07 s the source's emf jumps to 1e6 V: the bus voltage leaves its 10 pu limit at once.
  TempDir dir;
  const RunResult r =
      runCase(loadCaseFile(kDemo, {"events[0].source.source=src", "events[0].t_s=0.07",
                                   "events[0].source.v_ll_rms_V=1e6"}),
              {dir.path(), true, false});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(r.error.rfind("diverged at t = 0.07", 0), 0u) << r.error;
  const Json summary = Json::parse(slurp(dir.file("summary.json")));
  EXPECT_EQ(summary.at("status").get<std::string>(), "diverged");
  const Json& divergence = summary.at("divergence");
  EXPECT_EQ(divergence.at("quantity").get<std::string>(), "voltage [V]");
  EXPECT_GE(divergence.at("t_s").get<double>(), 0.07);
  EXPECT_LT(divergence.at("t_s").get<double>(), 0.0701);
  EXPECT_GT(std::abs(divergence.at("value").get<double>()), 10 * 400 * std::sqrt(2.0 / 3.0));
  EXPECT_EQ(summary.at("error").get<std::string>(), r.error);
  // Only the windows it got through.
  std::vector<std::string> windows;
  for (const auto& w : summary.at("buses").at(0).at("windows"))
    windows.push_back(w.at("name").get<std::string>());
  EXPECT_EQ(windows, std::vector<std::string>{"prefault"});
  const std::string csv = slurp(dir.file("waveforms.csv"));
  EXPECT_GT(std::count(csv.begin(), csv.end(), '\n'), 100);  // rows up to the failure are flushed
  EXPECT_TRUE(fs::exists(dir.file("case.pbtxt")));
}

TEST(Build, UnwritableOutputFailsTheRun) {
  TempDir dir;
  // The COMTRADE record would go below case.pbtxt, a file: its folder cannot be made.
  const RunResult r =
      runCase(loadCaseFile(kDemo, {"comtrade.path=case.pbtxt/f1"}), {dir.path(), true, false});
  EXPECT_EQ(r.exit_code, 1);
  const Json summary = Json::parse(slurp(dir.file("summary.json")));
  EXPECT_EQ(summary.at("status").get<std::string>(), "failed");
  EXPECT_EQ(summary.at("error").get<std::string>(), r.error);
}

// Reads waveforms.csv into columns by name.
std::map<std::string, std::vector<double>> readCsv(const std::string& path) {
  std::istringstream in(slurp(path));
  std::string line;
  std::getline(in, line);
  std::vector<std::string> names;
  std::stringstream h(line);
  for (std::string n; std::getline(h, n, ',');) names.push_back(n);
  std::map<std::string, std::vector<double>> out;
  while (std::getline(in, line)) {
    std::stringstream r(line);
    std::size_t k = 0;
    for (std::string v; std::getline(r, v, ','); ++k) out[names[k]].push_back(std::stod(v));
  }
  return out;
}

// comtrade.event / pre_s / post_s (issue 15): a record from 20 ms before the fault to 30 ms after
// it, at dt 2 us every 10 steps, where 1 / (dt * 10) is 50000.00000000001 in doubles. Read back
// with the project's reader: the rate is exactly 50000 in the .cfg, the start and trigger
// timestamps are the run's 0.04 s and 0.06 s, and the samples are the waveforms.csv rows there.
TEST(Build, ComtradeAroundAnEvent) {
  TempDir dir;
  const RunResult r =
      runCase(loadCaseFile(kDemo, {"solver.dt_s=2e-6", "solver.t_end_s=0.1",
                                   "solver.record_every=10", "events[0].label=fault_on",
                                   "comtrade.event=fault_on", "comtrade.pre_s=0.02",
                                   "comtrade.post_s=0.03", "comtrade.format=FLOAT32"}),
              {dir.path(), true, false});
  ASSERT_EQ(r.exit_code, 0) << r.error;
  const comtrade::Record rec = comtrade::read(dir.file("comtrade/f1.cfg"));
  ASSERT_EQ(rec.sample_rates.size(), 1u);
  EXPECT_EQ(rec.sample_rates[0].rate_Hz, 50000.0);
  EXPECT_EQ(rec.sample_rates[0].last_sample, 2501);  // 50 ms at 20 us, both ends
  // The rate line of the .cfg as written: line 10 (header, counts, 5 channels, frequency, nrates).
  std::istringstream cfg(slurp(dir.file("comtrade/f1.cfg")));
  std::vector<std::string> lines;
  for (std::string l; std::getline(cfg, l);) lines.push_back(l.substr(0, l.find('\r')));
  ASSERT_GE(lines.size(), 12u);
  EXPECT_EQ(lines[9], "50000,2501");
  EXPECT_EQ(lines[10], "01/01/1970,00:00:00.040000");
  EXPECT_EQ(lines[11], "01/01/1970,00:00:00.060000");
  EXPECT_EQ(rec.start.second, 0);
  EXPECT_EQ(rec.start.nanosecond, 40000000);
  EXPECT_EQ(rec.trigger.nanosecond, 60000000);
  ASSERT_EQ(rec.time_s.size(), 2501u);
  // Timestamps are whole microseconds: k * 20 us exactly.
  for (std::size_t k = 0; k < rec.time_s.size(); ++k)
    ASSERT_NEAR(rec.time_s[k], 20e-6 * static_cast<double>(k), 1e-12) << k;
  // The same samples as waveforms.csv from t = 0.04 s (row 2000 of its 20 us rows): float32,
  // 1e-7 relative, of the channel's range.
  const auto csv = readCsv(dir.file("waveforms.csv"));
  const auto& t = csv.at("t_s");
  ASSERT_EQ(t.size(), 5001u);
  ASSERT_NEAR(t[2000], 0.04, 1e-12);
  for (const auto& [column, ch] : {std::pair{"b2_v_a_V", 0}, std::pair{"f1_i_ag_A", 3}}) {
    const auto& want = csv.at(column);
    double range = 0;
    for (double x : want) range = std::max(range, std::abs(x));
    for (std::size_t k = 0; k < rec.time_s.size(); ++k)
      ASSERT_NEAR(rec.analog[ch].values[k], want[2000 + k], 1e-6 * range) << column << " " << k;
  }
  // The fault's status: open up to the trigger sample (k = 1000, the state at t = 0.06 s, before
  // the event acts in the step that starts there), applied from the next one on.
  ASSERT_EQ(rec.status.size(), 1u);
  for (std::size_t k = 0; k < rec.time_s.size(); ++k)
    ASSERT_EQ(rec.status[0].values[k], k <= 1000 ? 0 : 1) << k;
}

std::vector<std::string> demoProblems(const std::vector<std::string>& sets) {
  try {
    loadCaseFile(kDemo, sets);
  } catch (const InputError& e) {
    return e.problems();
  }
  return {};
}

TEST(Build, ComtradeEventFieldsAreValidated) {
  const std::string f = "events[0].label=fault_on", e = "comtrade.event=fault_on";
  EXPECT_EQ(demoProblems({f, "comtrade.event=nope", "comtrade.pre_s=0", "comtrade.post_s=0.01"}),
            std::vector<std::string>{"--set 'comtrade.event=nope': comtrade: field event: no event "
                                     "labelled 'nope' (labels: fault_on)"});
  EXPECT_EQ(demoProblems({f, e, "comtrade.pre_s=-0.01", "comtrade.post_s=0.01"}),
            std::vector<std::string>{"--set 'comtrade.pre_s=-0.01': comtrade: field pre_s must be "
                                     ">= 0 (got -0.01)"});
  EXPECT_EQ(demoProblems({f, e, "comtrade.pre_s=0.01"}),
            std::vector<std::string>{kDemo + ":33:1: comtrade: field post_s must be set with an "
                                             "event"});
  EXPECT_EQ(demoProblems({"comtrade.post_s=0.01"}),
            std::vector<std::string>{"--set 'comtrade.post_s=0.01': comtrade: field post_s needs "
                                     "an event (field event: the label of the event to record "
                                     "around)"});
  EXPECT_EQ(demoProblems({f, e, "comtrade.pre_s=0.07", "comtrade.post_s=0.01"}),
            std::vector<std::string>{"--set 'comtrade.pre_s=0.07': comtrade: the record window "
                                     "around event 'fault_on' at 0.06 s starts before t = 0: "
                                     "pre_s = 0.07 is more than 0.06 s"});
  EXPECT_EQ(demoProblems({f, e, "comtrade.pre_s=0.01", "comtrade.post_s=0.2"}),
            std::vector<std::string>{"--set 'comtrade.post_s=0.2': comtrade: the record window "
                                     "around event 'fault_on' at 0.06 s ends after t_end_s = 0.16 "
                                     "s: post_s = 0.2 is more than 0.1 s"});
  // Shortened before the event: the record would be outside the run.
  EXPECT_EQ(
      demoProblems({f, e, "comtrade.pre_s=0.01", "comtrade.post_s=0.01", "solver.t_end_s=0.05"}),
      std::vector<std::string>{"--set 'comtrade.event=fault_on': comtrade: the record "
                               "window around event 'fault_on' at 0.06 s is outside the "
                               "run: the override of solver.t_end_s (0.05 s) ends it at or "
                               "before the event"});
  EXPECT_TRUE(demoProblems({f, e, "comtrade.pre_s=0.06", "comtrade.post_s=0.1"}).empty());
}

TEST(Build, ComtradeRoundTripThroughTheReader) {
  struct Variant {
    const char* revision;
    const char* format;
  };
  for (const Variant v : {Variant{"2013", "BINARY"}, Variant{"2013", "FLOAT32"},
                          Variant{"2013", "BINARY32"}, Variant{"1999", "ASCII"}}) {
    TempDir dir;
    const RunResult r = runCase(loadCaseFile(kDemo, {std::string("comtrade.revision=") + v.revision,
                                                     std::string("comtrade.format=") + v.format}),
                                {dir.path(), true, false});
    ASSERT_EQ(r.exit_code, 0) << r.error;
    const auto csv = readCsv(dir.file("waveforms.csv"));
    const comtrade::Record rec = comtrade::read(dir.file("comtrade/f1.cfg"));
    EXPECT_EQ(rec.revision, std::string(v.revision) == "1999" ? comtrade::Revision::k1999
                                                              : comtrade::Revision::k2013);
    EXPECT_EQ(rec.station_name, "network_demo");
    EXPECT_EQ(rec.line_frequency_Hz, 50.0);
    ASSERT_EQ(rec.analog.size(), 4u);  // b2 v a, b, c and the fault pole
    EXPECT_EQ(rec.analog[0].name, "b2_v_a");
    EXPECT_EQ(rec.analog[0].phase, "A");
    EXPECT_EQ(rec.analog[0].circuit, "b2");
    EXPECT_EQ(rec.analog[0].unit, "V");
    EXPECT_EQ(rec.analog[3].name, "f1_i_ag");
    EXPECT_EQ(rec.analog[3].unit, "A");
    const auto& t = csv.at("t_s");
    ASSERT_EQ(rec.time_s.size(), t.size());  // same decimation as the CSV
    for (const auto& [column, ch] :
         {std::pair{"b2_v_a_V", 0}, std::pair{"b2_v_c_V", 2}, std::pair{"f1_i_ag_A", 3}}) {
      const auto& want = csv.at(column);
      const auto& got = rec.analog[ch].values;
      double range = 0;
      for (double x : want) range = std::max(range, std::abs(x));
      // int16 raw values: half a step of the range spread over 65534 steps; float32: 1e-7 relative.
      const double tol = std::string(v.format) == "FLOAT32"    ? 1e-6 * range
                         : std::string(v.format) == "BINARY32" ? 1e-6 * range
                                                               : range / 32767.0;
      for (std::size_t k = 0; k < want.size(); ++k)
        ASSERT_NEAR(got[k], want[k], tol) << column << " " << k;
    }
    for (std::size_t k = 0; k < t.size(); ++k) ASSERT_NEAR(rec.time_s[k], t[k], 1e-6);
    // The fault's status channel: applied from 60 ms until its current zero after 100 ms.
    ASSERT_EQ(rec.status.size(), 1u);
    EXPECT_EQ(rec.status[0].name, "f1_closed");
    for (std::size_t k = 0; k < t.size(); ++k) {
      if (t[k] < 0.0599) {
        ASSERT_EQ(rec.status[0].values[k], 0) << t[k];
      } else if (t[k] > 0.0601 && t[k] < 0.0999) {
        ASSERT_EQ(rec.status[0].values[k], 1) << t[k];
      } else if (t[k] > 0.111) {
        ASSERT_EQ(rec.status[0].values[k], 0) << t[k];
      }
    }
  }
}

constexpr const char* kInverterCase =
    R"pb(solver { dt_s: 1e-6 t_end_s: 0.08 }
         buses { name: "bus1" v_ll_rms_V: 190.5255888 }
         inverters {
           name: "inv1"
           bus: "bus1"
           dc { v_dc_V: 400 }
         }
         loads { name: "load1" bus: "bus1" p_W: 4800 q_var: 2400 }
         events {
           t_s: 0.06
           reference { inverter: "inv1" phase_deg: 90 v_rms_V: 55 }
         }
         probes: "all_inverters"
         windows { name: "steady" t0_s: 0.02 t1_s: 0.06 band_V: 8 }
         windows { name: "jump" t0_s: 0.06 t1_s: 0.08 band_V: 8 }
)pb";

TEST(Build, InverterMetrics) {
  const RunResult r =
      runCase(loadCaseText(kInverterCase, "case.pbtxt", {}, "x"), {"", true, false});
  ASSERT_EQ(r.exit_code, 0) << r.error;
  std::string error;
  auto at = [&](const std::string& path) {
    const Json* v = mg::cases::at(r.summary, path, &error);
    EXPECT_NE(v, nullptr) << error;
    return v ? *v : Json();
  };
  EXPECT_EQ(at("inverters[inv1].controller").get<std::string>(), "ssmc");
  EXPECT_EQ(at("inverters[inv1].fidelity").get<std::string>(), "switching");
  EXPECT_GT(at("inverters[inv1].vdc_min_precision_V").get<double>(), 150.0);
  EXPECT_LT(at("inverters[inv1].vdc_min_precision_V").get<double>(), 200.0);
  const std::string steady = "inverters[inv1].windows[steady].";
  EXPECT_EQ(at(steady + "t0_s").get<double>(), 0.02);
  EXPECT_NEAR(at(steady + "p_W").get<double>(), 4800.0, 100.0);
  EXPECT_NEAR(at(steady + "q_var").get<double>(), 2400.0, 100.0);
  EXPECT_NEAR(at(steady + "f_Hz").get<double>(), 50.0, 0.01);
  for (const char* ph : {"a", "b", "c"}) {
    const std::string p = steady + "phases[" + ph + "].";
    EXPECT_LT(at(p + "e_peak_V").get<double>(), 8.0);
    EXPECT_LT(at(p + "e_line_V").get<double>(), 1.0);
    EXPECT_GT(at(p + "fsw_Hz").get<double>(), 5000.0);
    EXPECT_GT(at(p + "precision_margin_min_V").get<double>(), 0.0);
    EXPECT_LT(at(p + "thd_pct").get<double>(), 3.0);
    EXPECT_EQ(at(p + "settle_s").get<double>(), 0.0);
  }
  // After the 90 degree jump with the 50% drop the error settles within 8 V in well under 1 ms.
  for (const char* ph : {"a", "b", "c"}) {
    const Json settle =
        at("inverters[inv1].windows[jump].phases[" + std::string(ph) + "].settle_s");
    ASSERT_FALSE(settle.is_null()) << ph;
    EXPECT_LT(settle.get<double>(), 1e-3) << ph;
  }
}

TEST(Build, RunsAreDeterministic) {
  const LoadedCase c = loadCaseText(kInverterCase, "case.pbtxt", {}, "x");
  const RunResult a = runCase(c, {"", true, false});
  const RunResult b = runCase(c, {"", true, false});
  EXPECT_EQ(jsonText(a.summary.at("inverters")), jsonText(b.summary.at("inverters")));
}

TEST(Build, MetricMemoryIsBounded) {
  // 1000 s of windows at 1 us is far beyond the bound: an InputError at build, not an OOM. The
  // bound counts what the window keeps whole, the inverter's three u_o series (3 x 1e9 samples of
  // 8 bytes each, 24 GB), and its bus's squares of the first two nominal cycles (3 x 40002
  // samples, 1 MB: the bus's f_Hz and rms over its cycles are streamed); not the signals it
  // reduces as they come.
  try {
    Simulation sim(loadCaseText(kInverterCase, "case.pbtxt",
                                {"solver.t_end_s=1000", "windows[steady].t1_s=1000"}, "x"));
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("would hold 24 GB of full-rate samples (at most 4 GiB)"),
              std::string::npos)
        << e.what();
  }
  // So is a COMTRADE record, held in memory until it is written.
  try {
    Simulation sim(loadCaseFile(kDemo, {"solver.t_end_s=10000", "comtrade.record_every=1"}));
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("comtrade: the record would hold "), std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace mg::cases

namespace mg::cases {
namespace {

TEST(Build, WindowElementsAndLineTypes) {
  const std::string text =
      R"pb(solver { dt_s: 2e-5 t_end_s: 0.06 }
           buses { name: "b1" v_ll_rms_V: 400 }
           buses { name: "b2" v_ll_rms_V: 400 }
           sources { name: "g" bus: "b1" r_ohm: 0.05 }
           line_types { name: "cable" r1_ohm_per_km: 0.2 x1_ohm_per_km: 0.1 c1_nF_per_km: 100 }
           lines { name: "l1" from: "b1" to: "b2" length_km: 2 line_type: "cable" }
           lines {
             name: "l2"
             from: "b1"
             to: "b2"
             length_km: 2
             r1_ohm_per_km: 0.2
             x1_ohm_per_km: 0.1
             c1_nF_per_km: 100
           }
           loads { name: "ld" bus: "b2" p_W: 30000 }
           probes: "line:l1:i:a"
           probes: "line:l2:i:a"
           windows { name: "all" t0_s: 0.02 t1_s: 0.06 }
           windows { name: "b2_only" t0_s: 0.02 t1_s: 0.06 elements: "b2" }
  )pb";
  TempDir dir;
  const RunResult r = runCase(loadCaseText(text, "case.pbtxt", {}, "x"), {dir.path(), true, false});
  ASSERT_EQ(r.exit_code, 0) << r.error;
  std::string error;
  ASSERT_NE(at(r.summary, "buses[b1].windows", &error), nullptr) << error;
  EXPECT_EQ(at(r.summary, "buses[b1].windows", &error)->size(), 1u);
  ASSERT_NE(at(r.summary, "buses[b2].windows", &error), nullptr) << error;
  EXPECT_EQ(at(r.summary, "buses[b2].windows", &error)->size(), 2u);
  // A line given by its type carries the same current as the same line given inline.
  const std::string csv = slurp(dir.file("waveforms.csv"));
  std::istringstream in(csv);
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "t_s,l1_i_a_A,l2_i_a_A");
  int rows = 0;
  while (std::getline(in, line)) {
    const auto a = line.find(','), b = line.find(',', a + 1);
    EXPECT_EQ(line.substr(a + 1, b - a - 1), line.substr(b + 1));
    ++rows;
  }
  EXPECT_EQ(rows, 3001);
}

}  // namespace
}  // namespace mg::cases

namespace mg::cases {
namespace {

TEST(Build, InverterEventsDcRampAndFrequencyStep) {
  const std::string text = R"pb(solver { dt_s: 1e-6 t_end_s: 0.16 }
buses { name: "bus1" v_ll_rms_V: 190.5255888 }
inverters { name: "inv1" bus: "bus1" dc { v_dc_V: 400 } }
loads { name: "load1" bus: "bus1" p_W: 4800 q_var: 2400 }
events { t_s: 0.06 reference { inverter: "inv1" f_Hz: 51 } }
events { t_s: 0.06 dc_ramp { inverter: "inv1" v_dc_V: 250 duration_s: 0.02 } }
events { t_s: 0.09 dc_step { inverter: "inv1" v_dc_V: 300 } }
probes: "inv:inv1:vdc"
windows { name: "before" t0_s: 0.02 t1_s: 0.06 }
windows { name: "ramped" t0_s: 0.08 t1_s: 0.09 }
windows { name: "stepped" t0_s: 0.1 t1_s: 0.16 }
)pb";
  TempDir dir;
  const RunResult r = runCase(loadCaseText(text, "case.pbtxt", {}, "x"), {dir.path(), true, false});
  ASSERT_EQ(r.exit_code, 0) << r.error;
  std::string error;
  auto num = [&](const std::string& path) {
    const Json* v = at(r.summary, path, &error);
    EXPECT_NE(v, nullptr) << error;
    return v ? v->get<double>() : NAN;
  };
  EXPECT_NEAR(num("inverters[inv1].windows[before].f_Hz"), 50.0, 0.01);
  EXPECT_NEAR(num("inverters[inv1].windows[stepped].f_Hz"), 51.0, 0.01);
  const double before = num("inverters[inv1].windows[before].phases[a].precision_margin_min_V");
  const double ramped = num("inverters[inv1].windows[ramped].phases[a].precision_margin_min_V");
  const double stepped = num("inverters[inv1].windows[stepped].phases[a].precision_margin_min_V");
  EXPECT_NEAR(before - ramped, 150.0, 10.0);  // v_dc 400 -> 250 V lowers the margin by as much
  EXPECT_NEAR(stepped - ramped, 50.0, 10.0);
  // The dc-link voltage in waveforms.csv: 250 V at the end of the ramp, 300 V after the step.
  const auto csv = readCsv(dir.file("waveforms.csv"));
  const auto& vdc = csv.at("inv1_vdc_V");
  ASSERT_EQ(vdc.size(), 160001u);
  EXPECT_EQ(vdc[50000], 400.0);
  EXPECT_NEAR(vdc[70000], 325.0, 0.01);  // half-way down the ramp
  EXPECT_EQ(vdc[85000], 250.0);
  EXPECT_EQ(vdc[120000], 300.0);
}

}  // namespace
}  // namespace mg::cases
