// Every shipped case, sweep and decoupling study against its golden, and the doc tables
// against the goldens (tests/goldens/goldens.h). Through the built `microgrid` binary.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <set>

#include "tests/goldens/goldens.h"

namespace mg::goldens {

// How gtest names a manifest line in its listing (found by argument-dependent look-up).
void PrintTo(const Entry& e, std::ostream* os) { *os << e.command << " " << e.file; }

namespace {

namespace fs = std::filesystem;

const std::string kRepo = MG_SOURCE_DIR;
const std::string kGoldens = kRepo + "/" + kGoldenDir;

// A fresh temporary folder, removed afterwards.
class TempDir {
 public:
  TempDir() {
    std::string pattern = (fs::temp_directory_path() / "mg_golden_test_XXXXXX").string();
    if (mkdtemp(pattern.data())) path_ = pattern;
  }
  ~TempDir() {
    std::error_code ec;
    if (!path_.empty()) fs::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

// The manifest's lines, read when the tests are listed; a manifest that cannot be read becomes
// one line that fails with the reason.
std::vector<Entry> manifestOrError() {
  try {
    return readManifest(kGoldens + "/manifest.txt");
  } catch (const std::exception& e) {
    return {Entry{"manifest_unreadable", "", e.what(), {}}};
  }
}

std::string joined(const std::vector<std::string>& problems, std::size_t most = 40) {
  std::string text;
  for (std::size_t i = 0; i < problems.size() && i < most; ++i) text += problems[i] + "\n";
  if (problems.size() > most)
    text += "... and " + std::to_string(problems.size() - most) + " more\n";
  return text;
}

class Golden : public ::testing::TestWithParam<Entry> {};

// Runs the line and compares every metric with its golden. After a change that moves results
// on purpose: scripts/goldens.sh --update NAME (then read the diff of the golden and the docs).
TEST_P(Golden, Matches) {
  const Entry& entry = GetParam();
  ASSERT_FALSE(entry.command.empty()) << entry.file;
  const Tolerances tolerances = readTolerances(kGoldens + "/tolerances.json");
  const Json golden = readGoldens(kGoldens, {entry}).at(entry.name);
  TempDir dir;
  ASSERT_FALSE(dir.path().empty());
  const Json outputs = runEntry(entry, MICROGRID_BIN, kRepo, dir.path() + "/out", tolerances);
  const auto problems = compareOutputs(entry.name, golden, outputs, tolerances);
  EXPECT_TRUE(problems.empty()) << problems.size() << " differences from "
                                << kGoldenDir + "/" + entry.name + ".json:\n"
                                << joined(problems);
}

INSTANTIATE_TEST_SUITE_P(GoldenRun, Golden, ::testing::ValuesIn(manifestOrError()),
                         [](const ::testing::TestParamInfo<Entry>& info) {
                           return info.param.name;
                         });

// Every case and sweep file that ships has its manifest line, every line its golden, and every
// golden its line.
TEST(Goldens, CoverEveryShippedFile) {
  const auto entries = readManifest(kGoldens + "/manifest.txt");
  std::set<std::string> files, names;
  for (const auto& e : entries) {
    files.insert(e.file);
    names.insert(e.name);
    EXPECT_TRUE(fs::is_regular_file(kRepo + "/" + e.file)) << e.name << ": " << e.file;
    EXPECT_TRUE(fs::is_regular_file(kGoldens + "/" + e.name + ".json")) << e.name;
  }
  int shipped = 0;
  for (const std::string folder : {"cases", "cases/paper", "cases/microgrid"}) {
    for (const auto& f : fs::directory_iterator(kRepo + "/" + folder)) {
      if (f.path().extension() != ".pbtxt") continue;
      ++shipped;
      const std::string rel = folder + "/" + f.path().filename().string();
      EXPECT_TRUE(files.count(rel))
          << rel << " ships but has no line in " << kGoldenDir << "/manifest.txt";
    }
  }
  EXPECT_GE(shipped, 17);
  for (const auto& f : fs::directory_iterator(kGoldens)) {
    if (f.path().extension() != ".json" || f.path().filename() == "tolerances.json") continue;
    EXPECT_TRUE(names.count(f.path().stem().string()))
        << f.path() << " is a golden of no manifest line";
  }
}

// A sweep's metric is a path into its case's summary.json, and a golden's keys are the same
// paths: each sweep.csv cell of a golden equals the value at its column's path in that case's
// summary (checked on the committed goldens, so it also pins the path syntax).
TEST(Goldens, SweepColumnsAreSummaryPaths) {
  const auto entries = readManifest(kGoldens + "/manifest.txt");
  const GoldenSet goldens = readGoldens(kGoldens, entries);
  int checked = 0;
  for (const auto& e : entries) {
    if (e.command != "sweep") continue;
    const Json& outputs = goldens.at(e.name);
    ASSERT_TRUE(outputs.contains("sweep.csv")) << e.name;
    bool metric = false;  // a row's cells are case, the axes, status, then the metrics
    for (const auto& [key, value] : outputs["sweep.csv"].items()) {
      const auto dot = key.find('.');
      const std::string dir = key.substr(0, dot), path = key.substr(dot + 1);
      if (path == "case") metric = false;
      if (!metric) {
        metric = path == "status";
        continue;
      }
      const Json& summary = outputs[dir + "/summary.json"];
      ASSERT_TRUE(summary.contains(path)) << e.name << ": " << key;
      EXPECT_EQ(summary[path], value) << e.name << ": " << key;
      ++checked;
    }
  }
  EXPECT_GE(checked, 100);
}

// Every table of the docs is what its template gives from the goldens, and every template is
// used once.
TEST(Goldens, DocTablesMatchGoldens) {
  const GoldenSet goldens = readGoldens(kGoldens, readManifest(kGoldens + "/manifest.txt"));
  std::multiset<std::string> used;
  for (const auto& doc : kGoldenDocs) {
    const std::string text = readFile(kRepo + "/" + doc);
    const auto tables = findDocTables(text, doc);
    EXPECT_FALSE(tables.empty()) << doc;
    for (const auto& t : tables) used.insert(t.name);
    const auto problems = checkDoc(text, doc, kRepo + "/" + kTablesDir, goldens);
    EXPECT_TRUE(problems.empty()) << joined(problems);
  }
  for (const auto& f : fs::directory_iterator(kRepo + "/" + kTablesDir)) {
    const std::string name = f.path().stem().string();
    EXPECT_EQ(used.count(name), 1u) << f.path() << " should be used by exactly one doc table";
  }
}

// ---- The machinery itself: each of these fails if a check above could not.

Tolerances testTolerances() {
  Tolerances t;
  t.excluded = {"wall_s"};
  t.rules.push_back({"*", "*", {}, {1e-9, 1e-12, "default"}});
  t.rules.push_back({"*", "fsw_Hz", {}, {1e-3, 0, "switching"}});
  t.rules.push_back({"g", "fsw_Hz", {}, {0.1, 0, "one golden"}});
  t.rules.push_back({"*", "t_s", {"*windows[steady*]*", "*[after_*"}, {0, 1, "settled"}});
  return t;
}

TEST(GoldenCompare, NamesTheGoldenFilePathAndBothValues) {
  const Tolerances t = testTolerances();
  const Json golden = Json::parse(R"({"summary.json": {"a.e_V": 1.0, "a.s": "ok", "a.n": null,
                                       "a.gone": 2}, "case_0001/summary.json": {}})");
  const Json run = Json::parse(R"({"summary.json": {"a.e_V": 1.001, "a.s": "failed", "a.n": 3,
                                    "a.new": 4}, "case_0002/summary.json": {}})");
  const auto problems = compareOutputs("demo", golden, run, t);
  const std::vector<std::string> expected = {
      std::string("demo: summary.json: a.e_V: golden 1.0, run 1.001 (difference 0.001, ") +
          "allowed 1e-09: rel 1e-09, abs 1e-12)",
      "demo: summary.json: a.s: golden \"ok\", run \"failed\"",
      "demo: summary.json: a.n: golden null, run 3",
      "demo: summary.json: a.gone: golden 2, missing in the run",
      "demo: summary.json: a.new: run 4, not in the golden",
      "demo: case_0001/summary.json: the run did not write it",
      "demo: case_0002/summary.json: not in the golden"};
  EXPECT_EQ(problems, expected);
  EXPECT_TRUE(compareOutputs("demo", golden, golden, t).empty());
}

TEST(GoldenCompare, ToleranceOfTheLastMatchingRule) {
  const Tolerances t = testTolerances();
  const auto differs = [&](const std::string& name, const std::string& path, double g, double a) {
    Json golden = Json::object(), run = Json::object();
    golden["summary.json"][path] = g;
    run["summary.json"][path] = a;
    return !compareOutputs(name, golden, run, t).empty();
  };
  EXPECT_FALSE(differs("x", "w[a].e_V", 100, 100 + 0.9e-7));
  EXPECT_TRUE(differs("x", "w[a].e_V", 100, 100 + 1.1e-7));
  EXPECT_FALSE(differs("x", "w[a].e_V", 0, 0.9e-12));  // abs near zero
  EXPECT_TRUE(differs("x", "w[a].e_V", 0, 1.1e-12));
  EXPECT_FALSE(differs("x", "w[a].fsw_Hz", 20000, 20019));
  EXPECT_TRUE(differs("x", "w[a].fsw_Hz", 20000, 20021));
  EXPECT_FALSE(differs("g", "w[a].fsw_Hz", 20000, 21900));
  EXPECT_TRUE(differs("g", "w[a].fsw_Hz", 20000, 22100));
  EXPECT_FALSE(differs("x", "w.windows[steady2].t_s", 0.1, 0.9));
  EXPECT_FALSE(differs("x", "w.windows[after_trip].t_s", 0.1, 0.9));
  EXPECT_TRUE(differs("x", "w.windows[step].t_s", 0.1, 0.1 + 1e-6));
  EXPECT_TRUE(differs("x", "w.windows[steady2].t0_s", 0.1, 0.9));
  EXPECT_TRUE(globMatch("*[steady*]*", "a.windows[steady2].x"));
  EXPECT_TRUE(globMatch("a*", "a"));
  EXPECT_TRUE(globMatch("*", ""));
  EXPECT_FALSE(globMatch("*[steady]*", "a.windows[steady2].x"));
  EXPECT_FALSE(globMatch("a*b", "a.c"));
  EXPECT_EQ(leafName("buses[b2].windows[fault].v_rms_V[0]"), "v_rms_V");
  EXPECT_EQ(leafName("case_0000.inverters[inv1].sampling.t_di_s"), "t_di_s");
  EXPECT_EQ(leafName("sharing[window=a.b].p_error"), "p_error");
}

TEST(GoldenCompare, CommittedTolerancesAreReadable) {
  const Tolerances t = readTolerances(kGoldens + "/tolerances.json");
  EXPECT_TRUE(t.isExcluded("case_0000.wall_s"));
  EXPECT_TRUE(t.isExcluded("decoupling.variants[ideal].wall_s"));
  EXPECT_TRUE(t.isExcluded("realtime_factor"));
  EXPECT_FALSE(t.isExcluded("inverters[inv1].windows[steady].p_W"));
  for (const auto& r : t.rules) EXPECT_FALSE(r.tolerance.why.empty()) << r.metric;
}

TEST(GoldenFlatten, PathsOfTheSweepSyntaxWithoutTimes) {
  const Json summary = Json::parse(R"({"case": "c", "wall_s": 0.3, "overrides": [],
    "inverters": [{"name": "inv1", "windows": [{"name": "steady", "phases": [{"phase": "a",
      "e_line_V": 0.01, "settle_s": null}], "p_W": 5}]}],
    "buses": [{"name": "b2", "windows": [{"name": "fault", "v_rms_V": [1, 2, 3]}]}],
    "sharing": [{"window": "steady", "inverters": ["inv1", "inv2"], "p_error": 1e-13}],
    "decoupling": {"variants": [{"name": "ideal", "wall_s": 1, "max": {"p_nrmsd": 0}}]}})");
  const Json flat = flattenJson(summary, testTolerances());
  std::vector<std::string> keys;
  for (const auto& [k, v] : flat.items()) keys.push_back(k);
  const std::vector<std::string> expected = {"case",
                                             "overrides",
                                             "inverters[inv1].name",
                                             "inverters[inv1].windows[steady].name",
                                             "inverters[inv1].windows[steady].phases[a].phase",
                                             "inverters[inv1].windows[steady].phases[a].e_line_V",
                                             "inverters[inv1].windows[steady].phases[a].settle_s",
                                             "inverters[inv1].windows[steady].p_W",
                                             "buses[b2].name",
                                             "buses[b2].windows[fault].name",
                                             "buses[b2].windows[fault].v_rms_V[0]",
                                             "buses[b2].windows[fault].v_rms_V[1]",
                                             "buses[b2].windows[fault].v_rms_V[2]",
                                             "sharing[window=steady].window",
                                             "sharing[window=steady].inverters[0]",
                                             "sharing[window=steady].inverters[1]",
                                             "sharing[window=steady].p_error",
                                             "decoupling.variants[ideal].name",
                                             "decoupling.variants[ideal].max.p_nrmsd"};
  EXPECT_EQ(keys, expected);
  EXPECT_TRUE(flat["overrides"].is_array());
  EXPECT_TRUE(flat["inverters[inv1].windows[steady].phases[a].settle_s"].is_null());

  const Json csv = flattenSweepCsv(
      "case,dir,loads[ld1].p_W,status,m[a].x_V,wall_s\n0,case_0000,1e4,ok,0.5,0.1\n"
      "1,case_0001,\"a,b\",failed,,0.2\n",
      testTolerances());
  EXPECT_EQ(csv.dump(),
            R"({"case_0000.case":0.0,"case_0000.loads[ld1].p_W":10000.0,"case_0000.status":"ok",)"
            R"("case_0000.m[a].x_V":0.5,"case_0001.case":1.0,"case_0001.loads[ld1].p_W":"a,b",)"
            R"("case_0001.status":"failed","case_0001.m[a].x_V":null})");
}

TEST(GoldenTables, FormatsAsTheDocsWrite) {
  EXPECT_EQ(formatValue(0.0029952, "%.1e"), "3.0e-3");
  EXPECT_EQ(formatValue(2.5394e-13, "%.1e"), "2.5e-13");
  EXPECT_EQ(formatValue(3.1e5, "%.0e"), "3e5");
  EXPECT_EQ(formatValue(1.0, "%.1e"), "1.0e0");
  EXPECT_EQ(formatValue(-1e-4, "%.2f"), "0.00");
  EXPECT_EQ(formatValue(-4.8e-11, "%.0f"), "0");
  EXPECT_EQ(formatValue(-0.006, "%.2f"), "-0.01");
  EXPECT_EQ(formatValue(106.7, "%+.1f"), "+106.7");
  EXPECT_EQ(formatValue(-179.8, "%+.1f"), "-179.8");
  EXPECT_EQ(formatValue(Json("switching_pi"), "%s"), "switching_pi");
  EXPECT_EQ(formatValue(Json(true), "%s"), "yes");
  EXPECT_EQ(formatValue(Json(false), "%s"), "no");
  EXPECT_THROW(formatValue(Json(nullptr), "%s"), GoldenError);
  EXPECT_THROW(formatValue(1.0, "%d"), GoldenError);
  EXPECT_THROW(formatValue(1.0, "%.2f V"), GoldenError);
  EXPECT_THROW(formatValue(Json(nullptr), "%.2f"), GoldenError);
  EXPECT_THROW(formatValue(Json("ok"), "%.2f"), GoldenError);
}

TEST(GoldenTables, TemplatesReadGoldensThroughExpressions) {
  GoldenSet goldens;
  goldens["g"] = Json::parse(R"({"summary.json": {"w[a].p_W": 1200.0, "w[b].p_W": 800.0,
                                  "w[a].f_Hz": 49.5, "w[a].s": null}, )"
                             R"("sweep.csv": {"case_0000.status": "ok"}})");
  const std::string tmpl =
      "# a comment\n"
      "$w = g:summary.json:w\n"
      "| P [kW] | sum | ratio | f | range | status |\n"
      "|---|---|---|---|---|---|\n"
      "| {{$w[a].p_W / 1000|%.1f}} | {{ $w[a].p_W + $w[b].p_W |%.0f}} | "
      "{{$w[a].p_W / ( $w[b].p_W * 2 )|%.2f}} | {{$w[a].f_Hz|%.3f}} | "
      "{{min($w[a].p_W, $w[b].p_W)|%.0f}}-{{max($w[a].p_W, $w[b].p_W, 1000)|%.0f}} | "
      "{{g:sweep.csv:case_0000.status|%s}} |\n"
      "$g = g:\n"
      "| {{${g}summary.json:w[b].p_W|%.0f}} |\n";
  EXPECT_EQ(renderTable(tmpl, "t.table", goldens),
            "| P [kW] | sum | ratio | f | range | status |\n|---|---|---|---|---|---|\n"
            "| 1.2 | 2000 | 0.75 | 49.500 | 800-1200 | ok |\n| 800 |\n");
  const auto error = [&](const std::string& line) {
    try {
      renderTable("$w = g:summary.json:w\n" + line + "\n", "t.table", goldens);
    } catch (const GoldenError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_EQ(error("| {{$w[c].p_W|%.1f}} |"),
            "t.table:2: golden 'g' file 'summary.json' has no metric 'w[c].p_W'");
  EXPECT_EQ(error("| {{h:summary.json:x|%.1f}} |"),
            "t.table:2: no golden named 'h' (in 'h:summary.json:x')");
  EXPECT_EQ(error("| {{$w[a].s|%.1f}} |"),
            "t.table:2: format %.1f needs a number, the value is null");
  EXPECT_EQ(error("| {{$w[a].s * 2|%.1f}} |"), "t.table:2: '*' is null, not a number");
  EXPECT_EQ(error("| {{$v[a].p_W|%.1f}} |"), "t.table:2: no alias '$v'");
  EXPECT_EQ(error("| {{$w[a].p_W $w[b].p_W|%.1f}} |"),
            "t.table:2: unexpected 'g:summary.json:w[b].p_W'");
}

// The committed doc with one generated figure changed fails the check, naming the line and
// both figures; regenerating it restores the doc.
TEST(GoldenTables, ADriftedDocFigureFails) {
  const GoldenSet goldens = readGoldens(kGoldens, readManifest(kGoldens + "/manifest.txt"));
  for (const auto& doc : kGoldenDocs) {
    const std::string text = readFile(kRepo + "/" + doc);
    const auto tables = findDocTables(text, doc);
    ASSERT_FALSE(tables.empty()) << doc;
    // The last digit of the first table's last row, turned into another digit.
    const DocTable& t = tables.front();
    const std::size_t digit = text.find_last_of("0123456789", t.end - 1);
    ASSERT_TRUE(digit != std::string::npos && digit >= t.begin) << doc;
    std::string drifted = text;
    drifted[digit] = drifted[digit] == '9' ? '8' : static_cast<char>(drifted[digit] + 1);
    const auto problems = checkDoc(drifted, doc, kRepo + "/" + kTablesDir, goldens);
    ASSERT_EQ(problems.size(), 1u) << doc << "\n" << joined(problems);
    const int line = 1 + static_cast<int>(std::count(text.begin(), text.begin() + digit, '\n'));
    EXPECT_EQ(problems[0].rfind(doc + ":" + std::to_string(line) + ": table '" + t.name + "'", 0),
              0u)
        << problems[0];
    EXPECT_EQ(regenerateDoc(drifted, doc, kRepo + "/" + kTablesDir, goldens), text) << doc;
  }
  EXPECT_THROW(findDocTables("<!-- golden-table: a -->\n| x |\n", "d.md"), GoldenError);
  EXPECT_THROW(findDocTables("<!-- /golden-table -->\n", "d.md"), GoldenError);
  EXPECT_THROW(findDocTables("<!-- golden-table a -->\n", "d.md"), GoldenError);
}

}  // namespace
}  // namespace mg::goldens
