// Golden results of every shipped case, sweep and decoupling study, and the doc tables made
// from them.
//
// A golden (tests/data/goldens/NAME.json) holds the outputs of one line of the manifest
// (tests/data/goldens/manifest.txt: NAME COMMAND FILE [ARGS...]) as flat maps, one per output
// file: "summary.json", "case_0003/summary.json", "switching_pi/summary.json", "sweep.csv".
// A key is the metric path of sweep files (cases/README.md: keys joined by '.', list elements
// by [name], [phase], [window=...] or [index]), so a golden path can be pasted into a sweep's
// `metrics:`. Numbers are compared within the tolerance of tests/data/goldens/tolerances.json
// that matches the metric; strings, null and empty lists exactly; timing fields are left out.
//
// A doc table is generated from a template (docs/tables/NAME.table) and sits in the doc between
// `<!-- golden-table: NAME -->` and `<!-- /golden-table -->`. A template is the table's
// markdown (the doc has an empty line between each marker and the table) with placeholders
// {{EXPR|FORMAT}}: EXPR reads golden values, GOLDEN:FILE:PATH, and may combine them with + - * /
// (spaced), parentheses, min(...), max(...), abs(...); FORMAT is one printf conversion (%.2f, %.1e,
// %+.1f, %.0f, %s), written with a short exponent (3.0e-3) and without the sign of a zero. Lines
// `$alias = text` before the table define prefixes written `$alias` (or `${alias}` before a letter)
// in placeholders; lines starting with
// '#' are comments.
#pragma once

#include <map>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

namespace mg::goldens {

using Json = nlohmann::ordered_json;

// A problem with a golden, a template or a run; the message says where.
struct GoldenError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// One line of the manifest.
struct Entry {
  std::string name;               // the golden is tests/data/goldens/<name>.json
  std::string command;            // run, sweep or decouple
  std::string file;               // relative to the repository
  std::vector<std::string> args;  // further arguments of the command (--set, --from, ...)
};

std::vector<Entry> readManifest(const std::string& path);

struct Tolerance {
  double rel = 0;  // of the golden value's magnitude
  double abs = 0;
  std::string why;
};

struct Tolerances {
  std::vector<std::string> excluded;  // leaf names never compared (wall times)
  struct Rule {
    std::string golden = "*", metric = "*";  // golden name, leaf metric name; "*": any
    std::vector<std::string> paths;  // if given, the path matches one of these ('*': any text)
    Tolerance tolerance;
  };
  std::vector<Rule> rules;  // the last rule that matches applies

  bool isExcluded(const std::string& path) const;
  const Tolerance& find(const std::string& golden, const std::string& path) const;
};

Tolerances readTolerances(const std::string& path);

// `text` matches `pattern`, in which '*' stands for any characters (and nothing else is special).
bool globMatch(const std::string& pattern, const std::string& text);

// The metric name of a path: its last '.'-part without [..] (`v_rms_V[0]` -> `v_rms_V`).
std::string leafName(const std::string& path);

// A summary.json as a flat object, path -> value, in document order, without excluded fields.
Json flattenJson(const Json& value, const Tolerances& tolerances);
// A sweep.csv as a flat object: "<dir>.<column>" -> value (numbers where a cell is a number).
Json flattenSweepCsv(const std::string& csv, const Tolerances& tolerances);

// Runs `bin COMMAND FILE --out outDir --quiet ARGS` in `repo` and collects its outputs: the
// summary.json of outDir and of each of its folders, and sweep.csv. Throws when the command
// fails.
Json runEntry(const Entry& entry, const std::string& bin, const std::string& repo,
              const std::string& outDir, const Tolerances& tolerances);

// Every difference between a golden's outputs and a run's, one message each naming the golden,
// the file, the metric path and both values.
std::vector<std::string> compareOutputs(const std::string& name, const Json& golden,
                                        const Json& actual, const Tolerances& tolerances);

// The goldens by name (each NAME.json's "outputs"), read from a folder.
using GoldenSet = std::map<std::string, Json>;
GoldenSet readGoldens(const std::string& folder, const std::vector<Entry>& entries);
std::string goldenFileText(const std::string& name, const Json& outputs);

// printf with one conversion, a short exponent and no negative zero; throws on another format.
std::string formatValue(const Json& value, const std::string& format);

// A template rendered with the goldens' values; `where` names the template in errors.
std::string renderTable(const std::string& templateText, const std::string& where,
                        const GoldenSet& goldens);

// The golden tables of a doc: name, and the text between the markers (whole lines).
struct DocTable {
  std::string name;
  std::size_t begin = 0, end = 0;  // byte range of the generated text in the doc
  int line = 0;                    // 1-based line of the opening marker
};
std::vector<DocTable> findDocTables(const std::string& doc, const std::string& where);

// The doc with every table regenerated from its template in `tablesDir`.
std::string regenerateDoc(const std::string& doc, const std::string& where,
                          const std::string& tablesDir, const GoldenSet& goldens);

// For each table of the doc that differs from its regenerated text: the doc, the table, the
// first differing line of each.
std::vector<std::string> checkDoc(const std::string& doc, const std::string& where,
                                  const std::string& tablesDir, const GoldenSet& goldens);

// The docs whose tables come from the goldens (relative to the repository), and the folders.
inline const std::vector<std::string> kGoldenDocs = {"docs/paper_reproduction.md",
                                                     "docs/microgrid_cases.md"};
inline const std::string kGoldenDir = "tests/data/goldens";
inline const std::string kTablesDir = "docs/tables";

std::string readFile(const std::string& path);
void writeFile(const std::string& path, const std::string& text);

}  // namespace mg::goldens
