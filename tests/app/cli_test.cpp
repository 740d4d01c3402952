// Every path of the microgrid command, through the built binary.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>

#include "tests/app/cli.h"

namespace mg::app::testing {
namespace {

namespace fs = std::filesystem;

const std::string kDemo = std::string(MG_SOURCE_DIR) + "/cases/network_demo.pbtxt";
const std::string kSharing =
    std::string(MG_SOURCE_DIR) + "/cases/microgrid/two_inverter_sharing.pbtxt";
// Three droop inverters, a load step at 1.0 s and an LLG fault at 1.5 s.
const std::string kThreeDroop =
    std::string(MG_SOURCE_DIR) + "/cases/microgrid/three_droop_400v.pbtxt";

TEST(Cli, Help) {
  TempDir dir;
  for (const char* flag : {"--help", "-h", "help"}) {
    const Result r = microgrid({flag}, dir.path());
    EXPECT_EQ(r.code, 0) << flag;
    EXPECT_EQ(r.out.rfind("microgrid: EMT simulation", 0), 0u) << flag;
    for (const char* s : {"microgrid run [CASE.pbtxt]", "microgrid validate CASE.pbtxt",
                          "microgrid sweep SWEEP.pbtxt", "--shard I/N", "--set PATH=VALUE",
                          "Exit status: 0 success, 1 a run failed"})
      EXPECT_NE(r.out.find(s), std::string::npos) << s;
  }
  for (const char* command : {"run", "validate", "sweep", "decouple", "help"}) {
    const Result r = microgrid({command, "--help"}, dir.path());
    EXPECT_EQ(r.code, 0) << command;
    EXPECT_NE(r.out.find(std::string("Usage: microgrid ") + command), std::string::npos) << r.out;
    EXPECT_EQ(r.err, "");
  }
}

// Through the binary: exit 2 and the whole message (cli_parse_test.cpp has every kind of usage
// error; these are the ones that reach the case and sweep files too).
TEST(Cli, BadArguments) {
  TempDir dir;
  struct Case {
    std::vector<std::string> args;
    std::string message;
  };
  const std::vector<Case> cases = {
      {{"frobnicate"},
       "unknown command 'frobnicate' (commands: run, validate, sweep, generate, decouple, help; "
       "see microgrid --help)"},
      {{"run", "--fast"}, "unknown option '--fast' for 'run' (see microgrid run --help)"},
      {{"run", kDemo, "--out"}, "--out: 1 required DIR missing (see microgrid run --help)"},
      {{"run", kDemo, "--threads", "0"},
       "--threads: expects a whole number >= 1, got '0' (see microgrid run --help)"},
      {{"run", kDemo, "--threads=two"},
       "--threads: expects a whole number >= 1, got 'two' (see microgrid run --help)"},
      {{"run", kDemo, kDemo}, "run takes at most one case file, got 2 (see microgrid run --help)"},
      {{"run", kDemo, "--shard", "0/2"},
       "option --shard does not apply to 'run' (it is an option of 'sweep'; see microgrid run "
       "--help)"},
      {{"run", kDemo, "--out", "a", "--out", "b"},
       "option --out is given 2 times; it takes one value (see microgrid run --help)"},
      {{"validate"}, "validate takes one case file, got 0 (see microgrid validate --help)"},
      {{"validate", kDemo, "--plot"},
       "option --plot does not apply to 'validate' (it is an option of 'run', 'sweep', 'decouple'; "
       "see microgrid validate --help)"},
      {{"validate", "missing.pbtxt"}, "cannot read case file 'missing.pbtxt': no such file"},
      {{"sweep"}, "sweep takes one sweep file, got 0 (see microgrid sweep --help)"},
      {{"sweep", "s.pbtxt", "--set", "a=1"},
       "option --set does not apply to 'sweep' (it is an option of 'run', 'validate', "
       "'decouple'; see microgrid sweep --help)"},
      {{"sweep", "missing.pbtxt"}, "cannot read sweep file 'missing.pbtxt': no such file"},
      {{"validate", "/dev/zero"},
       "cannot read case file '/dev/zero': it is not a regular file (a device, a pipe or a "
       "socket)"},
      {{"validate", "."}, "cannot read case file '.': it is a folder, not a file"},
      {{"sweep", "/dev/null"},
       "cannot read sweep file '/dev/null': it is not a regular file (a device, a pipe or a "
       "socket)"},
      // Bounded: a small command line cannot ask for unbounded threads or output.
      {{"sweep", "s.pbtxt", "--jobs", "100000"},
       "--jobs: 100000 is more than 1024, the most it takes (see microgrid sweep --help)"},
      {{"run", kDemo, "--threads", "5000"},
       "--threads: 5000 is more than 1024, the most it takes (see microgrid run --help)"},
      {{"generate", "radial", "--inverters", "1000000"},
       "--inverters: 1000000 is more than 100000, the most it takes (see microgrid generate "
       "radial --help)"},
      {{"run", kDemo, "--threads", "99999999999999999999"},
       "--threads: expects a whole number >= 1, got '99999999999999999999' (see microgrid run "
       "--help)"},
      // Option errors name the option, not the case file.
      {{"decouple", kSharing, "--switching-dt", "0"},
       "--switching-dt: expects a number > 0, got '0' (see microgrid decouple --help)"},
      {{"decouple", kSharing, "--from", "5"},
       "option --from 5: must be before the case's end, solver.t_end_s = 2 s (nothing would be "
       "compared)"},
      {{"decouple", kSharing, "--switching-dt", "3"},
       "option --switching-dt 3: must be at most the case's solver.t_end_s = 2 s"},
      {{"decouple", kThreeDroop, "--from", "1.5"},
       "option --from 1.5: " + kThreeDroop +
           " applies fault 'llg_m2' at 1.5 s, where the comparison ends (the ideal reference has "
           "no current limit); --from must be before it"},
  };
  for (const auto& c : cases) {
    const Result r = microgrid(c.args, dir.path());
    EXPECT_EQ(r.code, 2) << c.message;
    EXPECT_EQ(lines(r.err), std::vector<std::string>{c.message});
    EXPECT_EQ(r.out, "") << c.message;
  }
  // No command: the usage on stderr, then why.
  const Result none = microgrid({}, dir.path());
  EXPECT_EQ(none.code, 2);
  EXPECT_EQ(none.err.rfind("microgrid: EMT simulation", 0), 0u) << none.err;
  ASSERT_FALSE(lines(none.err).empty());
  EXPECT_EQ(lines(none.err).back(), "microgrid: no command given");
}

// --threads 010 is ten threads (CLI11 alone would read it as octal 8).
TEST(Cli, ThreadsAreReadInDecimal) {
  TempDir dir;
  spit(dir.file("c.pbtxt"), R"(solver { dt_s: 1e-5 t_end_s: 0.002 }
buses { name: "b1" v_ll_rms_V: 400 }
sources { name: "g" bus: "b1" l_H: 1e-4 }
loads { name: "ld" bus: "b1" p_W: 1000 }
)");
  const Result r =
      microgrid({"run", "c.pbtxt", "--out", "o", "--quiet", "--threads", "010"}, dir.path());
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(slurp(dir.file("o/case.pbtxt")).find("\n  threads: 10\n"), std::string::npos);
}

TEST(Cli, RunDefaultCase) {
  TempDir dir;
  const Result r = microgrid({"run", "--out", "out", "--quiet"}, dir.path());
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.out, "");
  const std::string csv = slurp(dir.file("out/waveforms.csv"));
  EXPECT_EQ(csv.rfind("t_s,inv1_uo_a_V,inv1_uo_b_V,inv1_uo_c_V,inv1_ud_a_V,", 0), 0u);
  const nlohmann::json summary = jsonFile(dir.file("out/summary.json"));
  // Quiet leaves only the health findings on stderr, one warning each, then the verdict (the
  // Table I filter at 400 V ripples 58 % of the rated peak current: one finding).
  const auto& findings = summary.at("health").at("findings");
  ASSERT_EQ(findings.size(), 1u);
  EXPECT_EQ(findings[0].at("kind"), "switching_ripple");
  EXPECT_EQ(r.err,
            "microgrid run: ssmc_table1: warning: " + findings[0].at("message").get<std::string>() +
                "\nmicrogrid run: ssmc_table1: health verdict suspect (1 findings)\n");
  EXPECT_EQ(summary.at("case"), "ssmc_table1");
  EXPECT_EQ(summary.at("status"), "ok");
  EXPECT_EQ(summary.at("dt_s"), 1e-6);
  EXPECT_EQ(summary.at("t_end_s"), 0.4);
  EXPECT_EQ(summary.at("steps"), 400000);
  EXPECT_GE(summary.at("wall_s").get<double>(), 0.0);
  EXPECT_GT(summary.at("realtime_factor").get<double>(), 0.0);
  EXPECT_EQ(summary.at("threads"), 1);
  EXPECT_EQ(summary.at("factorizations"), 1);
  EXPECT_EQ(summary.at("refactorizations"), 0);
  const nlohmann::json& inv = summary.at("inverters").at(0);
  EXPECT_EQ(inv.at("controller"), "ssmc");
  EXPECT_EQ(inv.at("fidelity"), "switching");
  EXPECT_GT(inv.at("vdc_min_precision_V").get<double>(), 0.0);
  ASSERT_FALSE(inv.at("windows").empty());
  for (const auto& w : inv.at("windows")) {
    ASSERT_EQ(w.at("phases").size(), 3u);
    for (const auto& ph : w.at("phases"))
      for (const char* key : {"e_rms_V", "e_peak_V", "e_line_V", "thd_pct", "fsw_Hz",
                              "precision_margin_min_V", "settle_s"})
        EXPECT_TRUE(ph.at(key).is_number() || ph.at(key).is_null()) << key;
    for (const char* key : {"p_W", "q_var", "i_peak_A"}) EXPECT_TRUE(w.at(key).is_number()) << key;
    // From u_o (metrics.h): null when the window holds too few cycles of it to tell.
    EXPECT_TRUE(w.at("f_Hz").is_number() || w.at("f_Hz").is_null());
  }
  for (const auto& w : summary.at("buses").at(0).at("windows")) {
    EXPECT_EQ(w.at("v_rms_V").size(), 3u);
    EXPECT_EQ(w.at("v_peak_V").size(), 3u);
  }
  EXPECT_NE(slurp(dir.file("out/case.pbtxt")).find("# Case as run by microgrid: <default case>"),
            std::string::npos);
  // The case as run runs again.
  EXPECT_EQ(microgrid({"validate", "out/case.pbtxt"}, dir.path()).code, 0);
}

TEST(Cli, RunWritesToOutCaseNameByDefaultAndSaysSo) {
  TempDir dir;
  const Result r = microgrid({"run", kDemo}, dir.path());
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.out.rfind("network_demo: ok, 0.16 s simulated in ", 0), 0u) << r.out;
  EXPECT_NE(r.out.find("outputs in out/network_demo"), std::string::npos);
  EXPECT_TRUE(fs::exists(dir.file("out/network_demo/summary.json")));
  EXPECT_TRUE(fs::exists(dir.file("out/network_demo/comtrade/f1.cfg")));
  EXPECT_TRUE(fs::exists(dir.file("out/network_demo/comtrade/f1.dat")));
}

TEST(Cli, SetOnEveryFieldType) {
  TempDir dir;
  const Result r = microgrid(
      {"run", kDemo, "--quiet", "--threads", "2", "--set", "metadata.name=renamed",  // string
       "--set", "solver.record_every=20",                                            // int32
       "--set", "solver.damp_discontinuities=false",                                 // bool
       "--set=loads[ld1].connection=DELTA",  // enum, --set=...
       "--set", "sources[src].r_ohm=0.02",   // double
       "--set", "probes[+]=bus:grid:v:b",    // repeated string, appended
       "--set", "comtrade.revision=1999"},   // int32 in a nested message
      dir.path());
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string as_run = slurp(dir.file("out/renamed/case.pbtxt"));
  for (const char* s : {"#   --set metadata.name=renamed", "name: \"renamed\"", "record_every: 20",
                        "damp_discontinuities: false", "connection: DELTA", "r_ohm: 0.02",
                        "probes: \"bus:grid:v:b\"", "revision: 1999", "threads: 2"})
    EXPECT_NE(as_run.find(s), std::string::npos) << s;
  const nlohmann::json summary = jsonFile(dir.file("out/renamed/summary.json"));
  EXPECT_EQ(summary.at("case"), "renamed");
  EXPECT_EQ(summary.at("threads"), 2);
  const std::string csv = slurp(dir.file("out/renamed/waveforms.csv"));
  EXPECT_EQ(csv.substr(0, csv.find('\n')),
            "t_s,b2_v_a_V,b2_v_b_V,b2_v_c_V,src_i_a_A,src_i_b_A,src_i_c_A,f1_i_ag_A,grid_v_b_V");
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 1 + 16000 / 20 + 1);
}

TEST(Cli, Plot) {
  TempDir dir;
  const Result r = microgrid({"run", kDemo, "--out", "o", "--plot", "--quiet"}, dir.path());
  ASSERT_EQ(r.code, 0) << r.err;
  // One PNG per quantity kind (cases/plots.h): the two buses' voltages together.
  const std::vector<std::string> pngs = {"plots/bus_v.png", "plots/source_i.png",
                                         "plots/fault_i.png"};
  for (const auto& png : pngs) {
    ASSERT_TRUE(fs::exists(dir.file("o/" + png))) << png;
    EXPECT_EQ(slurp(dir.file("o/" + png)).substr(1, 3), "PNG") << png;
  }
  EXPECT_EQ(jsonFile(dir.file("o/summary.json")).at("plots"), nlohmann::json(pngs));
}

// plots.gp reruns from the final folder, even after the folder has moved: every path in it is
// relative to the plots folder (none into the working folder DIR.tmp-<pid>).
TEST(Cli, PlotScriptRerunsFromThePlotsFolder) {
  if (std::system("command -v gnuplot >/dev/null 2>&1") != 0)
    GTEST_SKIP() << "gnuplot is not installed (scripts/setup.sh installs gnuplot-nox)";
  TempDir dir;
  const Result r = microgrid({"run", kDemo, "--out", "o", "--plot", "--quiet"}, dir.path());
  ASSERT_EQ(r.code, 0) << r.err;
  fs::rename(dir.file("o"), dir.file("moved"));
  const std::vector<std::string> pngs = {"bus_v.png", "source_i.png", "fault_i.png"};
  for (const auto& png : pngs) ASSERT_TRUE(fs::remove(dir.file("moved/plots/" + png))) << png;
  const std::string command =
      "cd '" + dir.file("moved/plots") + "' && gnuplot plots.gp 2>rerun.log";
  ASSERT_EQ(std::system(command.c_str()), 0) << slurp(dir.file("moved/plots/rerun.log"));
  for (const auto& png : pngs) {
    ASSERT_TRUE(fs::exists(dir.file("moved/plots/" + png))) << png;
    EXPECT_EQ(slurp(dir.file("moved/plots/" + png)).substr(1, 3), "PNG") << png;
  }
  EXPECT_EQ(slurp(dir.file("moved/plots/rerun.log")), "");  // no warning either
}

// decouple on a case with a fault: compared up to the fault, summary.json and decoupling.csv
// without plots unless --plot (then one PNG per inverter and quantity for 3 inverters).
TEST(Cli, DecoupleAFaultedCasePlotsOnlyWhenAsked) {
  TempDir dir;
  const Result r = microgrid(
      {"decouple", kThreeDroop, "--variants", "averaged", "--out", "o", "--quiet"}, dir.path());
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json s = jsonFile(dir.file("o/summary.json"));
  EXPECT_EQ(s.at("status"), "ok");
  EXPECT_EQ(s.at("decoupling").at("to_s"), 1.5);
  EXPECT_EQ(s.at("decoupling").at("notes").size(), 1u);
  EXPECT_FALSE(s.contains("plots"));
  EXPECT_TRUE(fs::exists(dir.file("o/decoupling.csv")));
  EXPECT_FALSE(fs::exists(dir.file("o/plots")));

  const Result p = microgrid(
      {"decouple", kThreeDroop, "--variants", "averaged", "--out", "o", "--force", "--plot", "-q"},
      dir.path());
  ASSERT_EQ(p.code, 0) << p.err;
  nlohmann::json want = nlohmann::json::array();
  for (const char* inv : {"inv5", "inv10", "inv15"})
    for (const char* q : {"P", "Q", "f"})
      want.push_back(std::string("plots/") + inv + "_" + q + ".png");
  EXPECT_EQ(jsonFile(dir.file("o/summary.json")).at("plots"), want);
  for (const auto& png : want)
    EXPECT_EQ(slurp(dir.file("o/" + png.get<std::string>())).substr(1, 3), "PNG") << png;
}

// A variant that cannot run (an 80 kHz PWM carrier: valid for the case's SSMC units, above
// 1 / (2 t_di) = 50 kHz for the switching PI variant) fails the study, exit 1; the others run.
TEST(Cli, DecoupleWithAVariantThatCannotRunExitsOne) {
  TempDir dir;
  const Result r = microgrid({"decouple", kThreeDroop, "--variants", "averaged,switching_pi",
                              "--set", "inverters[inv5].pwm.f_carrier_Hz=80000", "--out", "o"},
                             dir.path());
  EXPECT_EQ(r.code, 1) << r.err;
  const nlohmann::json s = jsonFile(dir.file("o/summary.json"));
  EXPECT_EQ(s.at("status"), "failed");
  const auto& variants = s.at("decoupling").at("variants");
  ASSERT_EQ(variants.size(), 3u);
  EXPECT_EQ(variants[1].at("status"), "ok");
  EXPECT_TRUE(variants[1].at("max").at("p_nrmsd").is_number());
  EXPECT_EQ(variants[2].at("name"), "switching_pi");
  EXPECT_EQ(variants[2].at("status"), "failed");
  EXPECT_TRUE(variants[2].at("max").at("p_nrmsd").is_null());
  EXPECT_TRUE(variants[2].at("inverters")[0].at("p_nrmsd").is_null());
}

TEST(Cli, FailedRunExitsOneAndKeepsOutputs) {
  TempDir dir;
  const Result r =
      microgrid({"run", kDemo, "--out", "o", "--quiet", "--set", "events[0].source.source=src",
                 "--set", "events[0].source.v_ll_rms_V=1e6"},
                dir.path());
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("microgrid run: network_demo: failed: diverged at t = 0.06"),
            std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("microgrid run: outputs so far are in o"), std::string::npos);
  EXPECT_EQ(jsonFile(dir.file("o/summary.json")).at("status"), "diverged");
  EXPECT_TRUE(fs::exists(dir.file("o/waveforms.csv")));
  EXPECT_TRUE(fs::exists(dir.file("o/comtrade/f1.cfg")));  // the record up to the failure
}

TEST(Cli, Validate) {
  TempDir dir;
  const Result r =
      microgrid({"validate", std::string(MG_SOURCE_DIR) + "/cases/default.pbtxt"}, dir.path());
  ASSERT_EQ(r.code, 0) << r.err;
  const auto l = lines(r.out);
  ASSERT_EQ(l.size(), 6u) << r.out;
  EXPECT_NE(l[0].find("default.pbtxt: valid"), std::string::npos);
  EXPECT_EQ(l[2],
            "  network   1 bus, 0 lines, 1 load, 0 sources, 0 breakers, 0 transformers, 0 faults, "
            "1 inverter");
  EXPECT_EQ(l[3].rfind("  matrix    ", 0), 0u);
  EXPECT_NE(l[3].find(" nodes, "), std::string::npos);
  EXPECT_NE(l[3].find(" nonzeros"), std::string::npos);
  EXPECT_EQ(l[4],
            "  run       400000 steps of 1e-06 s to 0.4 s; 3 events; 13 channels every 10 steps; 5 "
            "windows");
  EXPECT_EQ(
      l[5].rfind(
          "  inverter  inv1 (ssmc, switching): predicted minimum dc-link voltage for precision ",
          0),
      0u);
  EXPECT_NE(l[5].find("v_dc at t = 0 is 400 V (above by "), std::string::npos);

  const Result demo = microgrid({"validate", kDemo, "--set", "solver.dt_s=2e-5"}, dir.path());
  ASSERT_EQ(demo.code, 0) << demo.err;
  EXPECT_NE(demo.out.find("  matrix    3 elements, 6 nodes, 36 nonzeros"), std::string::npos)
      << demo.out;
  EXPECT_NE(demo.out.find("8000 steps of 2e-05 s"), std::string::npos) << demo.out;
  // Below the precision region the summary says so.
  const Result low = microgrid({"validate", std::string(MG_SOURCE_DIR) + "/cases/default.pbtxt",
                                "--set", "inverters[inv1].dc.v_dc_V=150"},
                               dir.path());
  EXPECT_NE(low.out.find("v_dc at t = 0 is 150 V (BELOW by "), std::string::npos) << low.out;
}

std::string sweepFile(const std::string& dir) {
  const std::string text = "name: \"demo_sweep\"\nbase_case: \"" + kDemo + R"(" 
set: "solver.t_end_s=0.04"
set: "windows[prefault].t1_s=0.04"
set: "windows[fault].t0_s=0.02"
set: "windows[fault].t1_s=0.04"
set: "windows[postfault].t0_s=0.02"
set: "windows[postfault].t1_s=0.04"
set: "events[0].t_s=0.03"
set: "events[1].t_s=0.035"
axes { path: "loads[ld1].p_W" values: "10000" values: "30000" }
axes { path: "sources[src].v_ll_rms_V" range { from: 380 to: 420 count: 3 } }
metrics: "buses[b2].windows[prefault].v_rms_V[0]"
metrics: "refactorizations"
)";
  spit(dir + "/sweep.pbtxt", text);
  return dir + "/sweep.pbtxt";
}

TEST(Cli, SweepAndShardsCoverTheGridOnce) {
  TempDir dir;
  const std::string sweep = sweepFile(dir.path());
  const Result all =
      microgrid({"sweep", sweep, "--out", "all", "--jobs", "2", "--quiet"}, dir.path());
  ASSERT_EQ(all.code, 0) << all.err;
  const auto rows = lines(slurp(dir.file("all/sweep.csv")));
  ASSERT_EQ(rows.size(), 7u);
  EXPECT_EQ(rows[0],
            "case,dir,loads[ld1].p_W,sources[src].v_ll_rms_V,status,buses[b2].windows[prefault].v_"
            "rms_V[0],"
            "refactorizations");
  EXPECT_EQ(rows[1].rfind("0,case_0000,10000,380,ok,", 0), 0u) << rows[1];
  EXPECT_EQ(rows[6].rfind("5,case_0005,30000,420,ok,", 0), 0u) << rows[6];
  for (int k = 0; k < 6; ++k)
    EXPECT_TRUE(fs::exists(dir.file("all/case_000" + std::to_string(k) + "/summary.json")));

  for (int i = 0; i < 4; ++i) {
    const Result s = microgrid(
        {"sweep", sweep, "--out", "sharded", "--shard", std::to_string(i) + "/4"}, dir.path());
    ASSERT_EQ(s.code, 0) << s.err;
    const std::size_t n = i < 2 ? 2 : 1;  // cases i, i + 4
    EXPECT_NE(s.out.find("demo_sweep: " + std::to_string(n) + " case"), std::string::npos) << s.out;
    EXPECT_NE(s.out.find("sharded/sweep_shard_" + std::to_string(i) + "_of_4.csv"),
              std::string::npos)
        << s.out;
    EXPECT_EQ(
        lines(slurp(dir.file("sharded/sweep_shard_" + std::to_string(i) + "_of_4.csv"))).size(),
        n + 1);
  }
  const Result merged = microgrid({"sweep", sweep, "--merge", "--out", "sharded"}, dir.path());
  ASSERT_EQ(merged.code, 0) << merged.err;
  EXPECT_EQ(slurp(dir.file("sharded/sweep.csv")), slurp(dir.file("all/sweep.csv")));

  // Shards missing one case: the merge says which, and fails.
  fs::remove(dir.file("sharded/sweep_shard_3_of_4.csv"));
  const Result partial = microgrid({"sweep", sweep, "--merge", "--out", "sharded"}, dir.path());
  EXPECT_EQ(partial.code, 1);
  EXPECT_NE(partial.err.find("1 case(s) missing: 3"), std::string::npos) << partial.err;
}

TEST(Cli, SweepShardArguments) {
  TempDir dir;
  const std::string sweep = sweepFile(dir.path());
  for (const char* bad : {"4/4", "-1/4", "1/0", "a/b", "1", "1/2/3"}) {
    const Result r = microgrid({"sweep", sweep, "--shard", bad}, dir.path());
    EXPECT_EQ(r.code, 2) << bad;
    EXPECT_EQ(lines(r.err), std::vector<std::string>{
                                "--shard: expects I/N with 0 <= I < N (I is 0-based), got '" +
                                std::string(bad) + "' (see microgrid sweep --help)"});
  }
  const Result jobs = microgrid({"sweep", sweep, "--jobs", "0"}, dir.path());
  EXPECT_EQ(jobs.code, 2);
  EXPECT_EQ(lines(jobs.err), std::vector<std::string>{"--jobs: expects a whole number >= 1, got "
                                                      "'0' (see microgrid sweep --help)"});
}

TEST(Cli, SweepWithAnInvalidCaseRunsNothing) {
  TempDir dir;
  spit(dir.file("s.pbtxt"),
       "base_case: \"" + kDemo +
           "\"\naxes { path: \"loads[ld1].p_W\" values: \"1\" values: \"-1\" }\n");
  const Result r = microgrid({"sweep", "s.pbtxt", "--out", "o"}, dir.path());
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("s.pbtxt: case_0001 is invalid:"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("  --set 'loads[ld1].p_W=-1': load 'ld1': field p_W must be >= 0 (got -1)"),
            std::string::npos);
  EXPECT_FALSE(fs::exists(dir.file("o/case_0000")));
}

// A metric typo is exit 2 before any case runs, at its line and column with the names there
// (issue 15: it was an empty column and exit 0).
TEST(Cli, SweepWithAMetricTypoRunsNothing) {
  TempDir dir;
  spit(dir.file("s.pbtxt"), "base_case: \"" + kDemo +
                                "\"\naxes { path: \"loads[ld1].p_W\" values: \"1000\" }\n"
                                "metrics: \"refactorizations\"\nmetrics: \"buses[b9].name\"\n");
  const Result r = microgrid({"sweep", "s.pbtxt", "--out", "o", "--plot"}, dir.path());
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(lines(r.err),
            (std::vector<std::string>{"s.pbtxt:4:1: metric 'buses[b9].name': buses has no element "
                                      "[b9] (it has: grid, b2) in the summary.json of case_0000"}))
      << r.err;
  EXPECT_FALSE(fs::exists(dir.file("o")));
}

// Names from files become folder names only if they are plain names (README, the output folder
// rule): a sweep file named .hidden.pbtxt without name: would write out/.hidden.
TEST(Cli, SweepNamedAfterAHiddenFileIsRefused) {
  TempDir dir;
  spit(dir.file(".hidden.pbtxt"),
       "base_case: \"" + kDemo + "\"\naxes { path: \"solver.dt_s\" values: \"1e-5\" }\n");
  const Result r = microgrid({"sweep", ".hidden.pbtxt"}, dir.path());
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.err,
            ".hidden.pbtxt: the sweep's name '.hidden' makes a hidden name ('.hidden' starts with "
            "'.') (without name: in the sweep file it is the file's name, and it names the output "
            "folder out/<name>): set name: or --out\n");
  EXPECT_FALSE(fs::exists(dir.file("out")));
}

// Every problem of a huge file is counted, the first 100 printed.
TEST(Cli, ProblemListIsBoundedToTheFirstHundred) {
  TempDir dir;
  std::string text = R"(solver { dt_s: 1e-5 t_end_s: 0.02 }
buses { name: "b1" v_ll_rms_V: 400 }
sources { name: "g" bus: "b1" l_H: 1e-4 }
)";
  for (int k = 0; k < 250; ++k)
    text += "loads { name: \"ld" + std::to_string(k) + "\" bus: \"b1\" p_W: -1 }\n";
  spit(dir.file("many.pbtxt"), text);
  const Result r = microgrid({"validate", "many.pbtxt"}, dir.path());
  EXPECT_EQ(r.code, 2);
  const auto err = lines(r.err);
  ASSERT_EQ(err.size(), 101u);
  EXPECT_EQ(err[0], "many.pbtxt:4:31: load 'ld0': field p_W must be >= 0 (got -1)");
  EXPECT_EQ(err[99], "many.pbtxt:103:32: load 'ld99': field p_W must be >= 0 (got -1)");
  EXPECT_EQ(err[100], "microgrid: 250 problems found; the first 100 are shown");
}

// A non-finite value is reported alone: the checks that use it (steps, event times) would
// otherwise blame other fields.
TEST(Cli, NonFiniteOverrideIsReportedAloneWithoutFalseErrors) {
  TempDir dir;
  const Result r = microgrid({"validate", kSharing, "--set", "solver.dt_s=-nan"}, dir.path());
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.err, "--set 'solver.dt_s=-nan': solver.dt_s must be finite (got -nan)\n");
}

// The case.pbtxt written with the outputs reruns, whatever the --set values held.
TEST(Cli, CaseAsRunRerunsWithControlCharactersInOverrides) {
  TempDir dir;
  Result r = microgrid({"run", kDemo, "--out", "a", "--quiet", "--set",
                        "metadata.description=two\nlines\tand a tab"},
                       dir.path());
  ASSERT_EQ(r.code, 0) << r.err;
  r = microgrid({"run", "a/case.pbtxt", "--out", "b", "--quiet"}, dir.path());
  ASSERT_EQ(r.code, 0) << r.err;
  // The same run: the waveforms are identical.
  EXPECT_EQ(slurp(dir.file("a/waveforms.csv")), slurp(dir.file("b/waveforms.csv")));
}

// A UTF-8 byte-order mark at the start of a case file is skipped, and positions stay right.
TEST(Cli, ByteOrderMarkIsSkipped) {
  TempDir dir;
  spit(dir.file("bom.pbtxt"), "\xEF\xBB\xBF" + slurp(kDemo));
  Result r = microgrid({"validate", "bom.pbtxt"}, dir.path());
  EXPECT_EQ(r.code, 0) << r.err;
  spit(dir.file("bom_bad.pbtxt"),
       "\xEF\xBB\xBF"
       "solver { dt_s: -1 t_end_s: 1 }\n"
       "buses { }\n");
  r = microgrid({"validate", "bom_bad.pbtxt"}, dir.path());
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(lines(r.err)[0], "bom_bad.pbtxt:1:10: solver: field dt_s must be > 0 (got -1)");
}

// Only the parameters of the outer-loop mode in use are validated: a droop unit at a 0.1 s
// period is valid although the VSM's default damping would not be at that period.
TEST(Cli, DroopUnitsAreNotRefusedForVsmParameters) {
  TempDir dir;
  const Result r = microgrid({"validate", kSharing, "--set", "inverters[0].outer_loop.period_s=0.1",
                              "--set", "inverters[1].outer_loop.period_s=0.1"},
                             dir.path());
  EXPECT_EQ(r.code, 0) << r.err;
  const Result vsm = microgrid(
      {"validate", kSharing, "--set", "inverters[0].outer_loop.period_s=0.1", "--set",
       "inverters[1].outer_loop.period_s=0.1", "--set", "inverters[0].outer_loop.mode=VSM"},
      dir.path());
  EXPECT_EQ(vsm.code, 2) << vsm.err;
  ASSERT_FALSE(vsm.err.empty());
  EXPECT_NE(lines(vsm.err)[0].find("outer_loop.vsm."), std::string::npos) << vsm.err;
}

}  // namespace
}  // namespace mg::app::testing
