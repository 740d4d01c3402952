// Writes the goldens and the doc tables made from them (scripts/goldens.sh calls it).
//
//   golden_tool update [NAME...]           runs the manifest's lines (all, or those named) with
//                                          the built microgrid and rewrites their goldens
//   golden_tool tables                     rewrites the golden tables of the docs
//   golden_tool spread --bin BIN [NAME...] runs with another microgrid build and prints, per
//                                          metric name, the largest difference from the goldens
//                                          (how the tolerances were measured)
// --repo DIR and --bin FILE replace the repository and the binary found at build time.
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <map>

#include "tests/goldens/goldens.h"

namespace fs = std::filesystem;
using namespace mg::goldens;

namespace {

std::string makeTempDir() {
  std::string pattern = (fs::temp_directory_path() / "mg_goldens_XXXXXX").string();
  if (!mkdtemp(pattern.data())) throw GoldenError("cannot make a temporary folder");
  return pattern;
}

std::vector<Entry> select(const std::vector<Entry>& all, const std::vector<std::string>& names) {
  if (names.empty()) return all;
  std::vector<Entry> chosen;
  for (const auto& n : names) {
    const auto e =
        std::find_if(all.begin(), all.end(), [&](const Entry& x) { return x.name == n; });
    if (e == all.end()) throw GoldenError("no manifest line named '" + n + "'");
    chosen.push_back(*e);
  }
  return chosen;
}

struct Spread {
  double abs = 0, rel = 0;
  std::string where;
  int count = 0, differing = 0;
};

}  // namespace

int main(int argc, char** argv) {
  std::string repo = MG_SOURCE_DIR, bin = MICROGRID_BIN, command;
  std::vector<std::string> names;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if ((a == "--repo" || a == "--bin") && i + 1 < argc)
      (a == "--repo" ? repo : bin) = argv[++i];
    else if (command.empty())
      command = a;
    else
      names.push_back(a);
  }
  try {
    const auto entries = readManifest(repo + "/" + kGoldenDir + "/manifest.txt");
    const auto tolerances = readTolerances(repo + "/" + kGoldenDir + "/tolerances.json");
    if (command == "update" || command == "spread") {
      const std::string tmp = makeTempDir();
      std::map<std::string, Spread> spread;
      int problems = 0;
      for (const auto& e : select(entries, names)) {
        const std::string out = tmp + "/" + e.name;
        const Json outputs = runEntry(e, bin, repo, out, tolerances);
        fs::remove_all(out);
        if (command == "update") {
          writeFile(repo + "/" + kGoldenDir + "/" + e.name + ".json",
                    goldenFileText(e.name, outputs));
          std::cerr << "golden_tool: wrote " << kGoldenDir << "/" << e.name << ".json\n";
          continue;
        }
        const Json golden = readGoldens(repo + "/" + kGoldenDir, {e}).at(e.name);
        for (const auto& p : compareOutputs(e.name, golden, outputs, tolerances)) {
          std::cout << "  " << p << "\n";
          ++problems;
        }
        for (const auto& [file, flat] : golden.items()) {
          if (!outputs.contains(file)) continue;
          for (const auto& [path, g] : flat.items()) {
            if (!g.is_number() || !outputs[file].contains(path)) continue;
            const Json& a = outputs[file][path];
            if (!a.is_number()) continue;
            const double d = std::abs(a.get<double>() - g.get<double>());
            const double rel = d == 0 ? 0 : d / std::max(std::abs(g.get<double>()), 1e-300);
            Spread& s = spread[leafName(path)];
            ++s.count;
            if (d > 0) ++s.differing;
            if (rel > s.rel) {
              s.rel = rel;
              s.abs = d;
              s.where = e.name + ":" + file + ":" + path;
            }
          }
        }
      }
      fs::remove_all(tmp);
      if (command == "spread") {
        std::printf("%-28s %7s %9s %10s %10s  %s\n", "metric", "values", "differing", "max rel",
                    "its abs", "where");
        for (const auto& [metric, s] : spread)
          std::printf("%-28s %7d %9d %10.3g %10.3g  %s\n", metric.c_str(), s.count, s.differing,
                      s.rel, s.abs, s.where.c_str());
        std::printf("%d values outside the tolerances\n", problems);
      }
      return 0;
    }
    if (command == "tables") {
      const GoldenSet goldens = readGoldens(repo + "/" + kGoldenDir, entries);
      for (const auto& doc : kGoldenDocs) {
        const std::string path = repo + "/" + doc;
        const std::string before = readFile(path);
        const std::string after = regenerateDoc(before, doc, repo + "/" + kTablesDir, goldens);
        if (after != before) writeFile(path, after);
        std::cerr << "golden_tool: " << doc << (after != before ? " rewritten" : " unchanged")
                  << "\n";
      }
      return 0;
    }
    std::cerr << "usage: golden_tool update [NAME...] | tables | spread --bin BIN [NAME...]"
                 " [--repo DIR] [--bin FILE]\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "golden_tool: " << e.what() << "\n";
    return 1;
  }
}
