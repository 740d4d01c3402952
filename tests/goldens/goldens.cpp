#include "tests/goldens/goldens.h"

#include <sys/wait.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <set>
#include <sstream>

namespace mg::goldens {
namespace {

namespace fs = std::filesystem;

std::vector<std::string> splitWords(const std::string& line) {
  std::vector<std::string> words;
  std::istringstream in(line);
  for (std::string w; in >> w;) words.push_back(w);
  return words;
}

std::vector<std::string> splitLines(const std::string& text) {
  std::vector<std::string> lines;
  std::size_t start = 0;
  while (start < text.size()) {
    const auto end = text.find('\n', start);
    lines.push_back(text.substr(start, end == std::string::npos ? std::string::npos : end - start));
    if (end == std::string::npos) break;
    start = end + 1;
  }
  return lines;
}

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t");
  if (b == std::string::npos) return "";
  return s.substr(b, s.find_last_not_of(" \t") - b + 1);
}

bool isName(const std::string& s) {
  return !s.empty() && std::all_of(s.begin(), s.end(),
                                   [](unsigned char c) { return std::isalnum(c) || c == '_'; });
}

// A whole cell as a number, or nothing.
bool parseNumber(const std::string& s, double* value) {
  if (s.empty()) return false;
  char* end = nullptr;
  *value = std::strtod(s.c_str(), &end);
  return end == s.c_str() + s.size() && std::isfinite(*value);
}

std::string quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

Json parseJsonFile(const std::string& path) {
  try {
    return Json::parse(readFile(path));
  } catch (const Json::exception& e) {
    throw GoldenError(path + ": not valid JSON: " + e.what());
  }
}

void flattenInto(const Json& value, const std::string& prefix, const Tolerances& tolerances,
                 Json& out) {
  const auto add = [&](const std::string& key, const Json& v) {
    if (out.contains(key)) throw GoldenError("two values at the path '" + key + "'");
    out[key] = v;
  };
  if (value.is_object() && !value.empty()) {
    for (const auto& [key, member] : value.items()) {
      if (std::find(tolerances.excluded.begin(), tolerances.excluded.end(), key) !=
          tolerances.excluded.end())
        continue;
      flattenInto(member, prefix.empty() ? key : prefix + "." + key, tolerances, out);
    }
  } else if (value.is_array() && !value.empty()) {
    for (std::size_t i = 0; i < value.size(); ++i) {
      const Json& e = value[i];
      std::string index = std::to_string(i);
      if (e.is_object()) {
        if (e.contains("name") && e["name"].is_string())
          index = e["name"].get<std::string>();
        else if (e.contains("phase") && e["phase"].is_string())
          index = e["phase"].get<std::string>();
        else if (e.contains("window") && e["window"].is_string())
          index = "window=" + e["window"].get<std::string>();
      }
      flattenInto(e, prefix + "[" + index + "]", tolerances, out);
    }
  } else {
    add(prefix, value);
  }
}

// RFC 4180 cells of one line (sweep.csv quotes a cell holding a comma or a quote).
std::vector<std::string> csvCells(const std::string& line) {
  std::vector<std::string> cells(1);
  bool quoted = false;
  for (std::size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (quoted) {
      if (c == '"' && i + 1 < line.size() && line[i + 1] == '"') {
        cells.back() += '"';
        ++i;
      } else if (c == '"') {
        quoted = false;
      } else {
        cells.back() += c;
      }
    } else if (c == '"') {
      quoted = true;
    } else if (c == ',') {
      cells.emplace_back();
    } else {
      cells.back() += c;
    }
  }
  return cells;
}

std::string describe(const Json& v) { return v.dump(); }

// ---- Expressions of the table templates.

struct Parser {
  std::vector<std::string> tokens;
  std::size_t at = 0;
  const GoldenSet& goldens;
  std::string where;

  [[noreturn]] void fail(const std::string& what) const { throw GoldenError(where + ": " + what); }
  bool peek(const std::string& t) const { return at < tokens.size() && tokens[at] == t; }
  std::string next() {
    if (at >= tokens.size()) fail("the expression ends too early");
    return tokens[at++];
  }
  static double number(const Json& v, const Parser& p, const std::string& token) {
    if (!v.is_number()) p.fail("'" + token + "' is " + describe(v) + ", not a number");
    return v.get<double>();
  }

  Json reference(const std::string& token) const {
    const auto c1 = token.find(':');
    const auto c2 = c1 == std::string::npos ? c1 : token.find(':', c1 + 1);
    if (c2 == std::string::npos)
      fail("'" + token + "' is neither a number, an operator nor GOLDEN:FILE:PATH");
    const std::string name = token.substr(0, c1), file = token.substr(c1 + 1, c2 - c1 - 1),
                      path = token.substr(c2 + 1);
    const auto g = goldens.find(name);
    if (g == goldens.end()) fail("no golden named '" + name + "' (in '" + token + "')");
    if (!g->second.contains(file)) fail("golden '" + name + "' has no file '" + file + "'");
    const Json& flat = g->second[file];
    if (!flat.contains(path))
      fail("golden '" + name + "' file '" + file + "' has no metric '" + path + "'");
    return flat[path];
  }

  Json factor() {
    const std::string t = next();
    double value = 0;
    if (t == "(") {
      Json v = expr();
      if (next() != ")") fail("a ')' is missing");
      return v;
    }
    if (t == "-") return -number(factor(), *this, t);
    if (t == "min" || t == "max" || t == "abs") {
      if (next() != "(") fail(t + " needs '('");
      std::vector<double> args{number(expr(), *this, t)};
      while (peek(",")) {
        ++at;
        args.push_back(number(expr(), *this, t));
      }
      if (next() != ")") fail(t + "(...) needs ')'");
      if (t == "abs") {
        if (args.size() != 1) fail("abs takes one argument");
        return std::abs(args[0]);
      }
      return t == "min" ? *std::min_element(args.begin(), args.end())
                        : *std::max_element(args.begin(), args.end());
    }
    if (parseNumber(t, &value)) return value;
    return reference(t);
  }
  Json term() {
    Json v = factor();
    while (peek("*") || peek("/")) {
      const std::string op = next();
      const double a = number(v, *this, op), b = number(factor(), *this, op);
      v = op == "*" ? a * b : a / b;
    }
    return v;
  }
  Json expr() {
    Json v = term();
    while (peek("+") || peek("-")) {
      const std::string op = next();
      const double a = number(v, *this, op), b = number(term(), *this, op);
      v = op == "+" ? a + b : a - b;
    }
    return v;
  }
};

std::vector<std::string> expressionTokens(const std::string& text) {
  std::string spaced;
  for (char c : text) {
    if (c == '(' || c == ')' || c == ',')
      spaced += std::string(" ") + c + " ";
    else
      spaced += c;
  }
  return splitWords(spaced);
}

std::string expandAliases(const std::string& text,
                          const std::map<std::string, std::string>& aliases,
                          const std::string& where) {
  std::string out;
  for (std::size_t i = 0; i < text.size();) {
    if (text[i] != '$') {
      out += text[i++];
      continue;
    }
    const bool braced = i + 1 < text.size() && text[i + 1] == '{';
    std::size_t j = i + 1 + braced;
    while (j < text.size() && (std::isalnum(static_cast<unsigned char>(text[j])) || text[j] == '_'))
      ++j;
    const std::string name = text.substr(i + 1 + braced, j - i - 1 - braced);
    if (braced && (j >= text.size() || text[j++] != '}'))
      throw GoldenError(where + ": '${" + name + "' without '}'");
    const auto a = aliases.find(name);
    if (a == aliases.end()) throw GoldenError(where + ": no alias '$" + name + "'");
    out += a->second;
    i = j;
  }
  return out;
}

// A table between the markers, apart from them by an empty line (a marker line right after a
// table's last row would be read as one more row by some markdown renderers).
std::string blockText(const std::string& table) { return "\n" + table + "\n"; }

}  // namespace

std::string readFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw GoldenError("cannot read '" + path + "'");
  std::ostringstream out;
  out << in.rdbuf();
  return out.str();
}

void writeFile(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    out << text;
    if (!out.flush()) throw GoldenError("cannot write '" + tmp + "'");
  }
  fs::rename(tmp, path);
}

std::vector<Entry> readManifest(const std::string& path) {
  std::vector<Entry> entries;
  std::set<std::string> names;
  int number = 0;
  for (const std::string& line : splitLines(readFile(path))) {
    ++number;
    const std::string where = path + ":" + std::to_string(number);
    const auto words = splitWords(line);
    if (words.empty() || words[0][0] == '#') continue;
    if (words.size() < 3) throw GoldenError(where + ": expected NAME COMMAND FILE [ARGS...]");
    Entry e{words[0], words[1], words[2], {words.begin() + 3, words.end()}};
    if (!isName(e.name)) throw GoldenError(where + ": a name is letters, digits and '_'");
    if (!names.insert(e.name).second) throw GoldenError(where + ": '" + e.name + "' again");
    if (e.command != "run" && e.command != "sweep" && e.command != "decouple")
      throw GoldenError(where + ": the command is run, sweep or decouple, not '" + e.command + "'");
    entries.push_back(std::move(e));
  }
  return entries;
}

std::string leafName(const std::string& path) {
  std::size_t start = 0;
  int depth = 0;
  for (std::size_t i = 0; i < path.size(); ++i) {
    if (path[i] == '[') ++depth;
    if (path[i] == ']') --depth;
    if (path[i] == '.' && depth == 0) start = i + 1;
  }
  const std::string last = path.substr(start);
  return last.substr(0, last.find('['));
}

bool globMatch(const std::string& pattern, const std::string& text) {
  std::size_t p = 0, t = 0, star = std::string::npos, resume = 0;
  while (t < text.size()) {
    if (p < pattern.size() && pattern[p] == '*') {
      star = p++;
      resume = t;
    } else if (p < pattern.size() && pattern[p] == text[t]) {
      ++p;
      ++t;
    } else if (star != std::string::npos) {
      p = star + 1;
      t = ++resume;
    } else {
      return false;
    }
  }
  while (p < pattern.size() && pattern[p] == '*') ++p;
  return p == pattern.size();
}

bool Tolerances::isExcluded(const std::string& path) const {
  return std::find(excluded.begin(), excluded.end(), leafName(path)) != excluded.end();
}

const Tolerance& Tolerances::find(const std::string& golden, const std::string& path) const {
  const std::string leaf = leafName(path);
  for (auto r = rules.rbegin(); r != rules.rend(); ++r)
    if ((r->golden == "*" || r->golden == golden) && (r->metric == "*" || r->metric == leaf) &&
        (r->paths.empty() || std::any_of(r->paths.begin(), r->paths.end(),
                                         [&](const auto& g) { return globMatch(g, path); })))
      return r->tolerance;
  throw GoldenError("no tolerance rule for '" + path + "'");  // readTolerances prevents it
}

Tolerances readTolerances(const std::string& path) {
  const Json j = parseJsonFile(path);
  Tolerances t;
  try {
    for (const auto& e : j.at("excluded")) t.excluded.push_back(e.get<std::string>());
    for (const auto& r : j.at("rules")) {
      for (const auto& [key, v] : r.items())
        if (key != "golden" && key != "metric" && key != "paths" && key != "rel" && key != "abs" &&
            key != "why")
          throw GoldenError(path + ": unknown field '" + key + "' in a rule");
      Tolerances::Rule rule;
      rule.golden = r.value("golden", "*");
      rule.metric = r.value("metric", "*");
      if (r.contains("paths"))
        for (const auto& g : r["paths"]) rule.paths.push_back(g.get<std::string>());
      rule.tolerance = {r.at("rel").get<double>(), r.at("abs").get<double>(),
                        r.at("why").get<std::string>()};
      if (!(rule.tolerance.rel >= 0) || !(rule.tolerance.abs >= 0))
        throw GoldenError(path + ": tolerances are >= 0");
      t.rules.push_back(rule);
    }
  } catch (const Json::exception& e) {
    throw GoldenError(path + ": " + e.what());
  }
  if (t.rules.empty() || t.rules[0].golden != "*" || t.rules[0].metric != "*")
    throw GoldenError(path + ": the first rule is the default (no golden, no metric)");
  return t;
}

Json flattenJson(const Json& value, const Tolerances& tolerances) {
  Json out = Json::object();
  flattenInto(value, "", tolerances, out);
  return out;
}

Json flattenSweepCsv(const std::string& csv, const Tolerances& tolerances) {
  const auto lines = splitLines(csv);
  if (lines.empty()) throw GoldenError("sweep.csv is empty");
  const auto header = csvCells(lines[0]);
  const auto dir = std::find(header.begin(), header.end(), "dir");
  if (dir == header.end()) throw GoldenError("sweep.csv has no 'dir' column");
  Json out = Json::object();
  for (std::size_t l = 1; l < lines.size(); ++l) {
    const auto cells = csvCells(lines[l]);
    if (cells.size() != header.size())
      throw GoldenError("sweep.csv line " + std::to_string(l + 1) + " has " +
                        std::to_string(cells.size()) + " cells, the header " +
                        std::to_string(header.size()));
    const std::string row = cells[dir - header.begin()];
    for (std::size_t c = 0; c < cells.size(); ++c) {
      if (header[c] == "dir" || tolerances.isExcluded(header[c])) continue;
      double v = 0;
      Json value = cells[c].empty()            ? Json(nullptr)
                   : parseNumber(cells[c], &v) ? Json(v)
                                               : Json(cells[c]);
      out[row + "." + header[c]] = value;
    }
  }
  return out;
}

Json runEntry(const Entry& entry, const std::string& bin, const std::string& repo,
              const std::string& outDir, const Tolerances& tolerances) {
  std::string cmd = "cd " + quote(repo) + " && " + quote(bin) + " " + quote(entry.command) + " " +
                    quote(entry.file) + " --out " + quote(outDir) + " --quiet";
  for (const auto& a : entry.args) cmd += " " + quote(a);
  const std::string log = outDir + ".log";
  cmd += " >" + quote(log) + " 2>&1";
  const int status = std::system(cmd.c_str());
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    std::string text;
    try {
      text = readFile(log);
    } catch (const GoldenError&) {
    }
    throw GoldenError(entry.name + ": `microgrid " + entry.command + " " + entry.file +
                      "` failed (status " + std::to_string(status) + "): " + text);
  }
  Json outputs = Json::object();
  const fs::path out(outDir);
  if (fs::exists(out / "sweep.csv"))
    outputs["sweep.csv"] = flattenSweepCsv(readFile((out / "sweep.csv").string()), tolerances);
  if (fs::exists(out / "summary.json"))
    outputs["summary.json"] =
        flattenJson(parseJsonFile((out / "summary.json").string()), tolerances);
  std::vector<std::string> folders;
  for (const auto& d : fs::directory_iterator(out))
    if (d.is_directory() && fs::exists(d.path() / "summary.json"))
      folders.push_back(d.path().filename().string());
  std::sort(folders.begin(), folders.end());
  for (const auto& f : folders)
    outputs[f + "/summary.json"] =
        flattenJson(parseJsonFile((out / f / "summary.json").string()), tolerances);
  if (outputs.empty()) throw GoldenError(entry.name + ": the run wrote no summary.json");
  return outputs;
}

std::vector<std::string> compareOutputs(const std::string& name, const Json& golden,
                                        const Json& actual, const Tolerances& tolerances) {
  std::vector<std::string> problems;
  for (const auto& [file, flat] : golden.items()) {
    if (!actual.contains(file)) {
      problems.push_back(name + ": " + file + ": the run did not write it");
      continue;
    }
    const Json& run = actual[file];
    for (const auto& [path, g] : flat.items()) {
      const std::string where = name + ": " + file + ": " + path + ": ";
      if (!run.contains(path)) {
        problems.push_back(where + "golden " + describe(g) + ", missing in the run");
        continue;
      }
      const Json& a = run[path];
      if (g.is_number() && a.is_number()) {
        const double gv = g.get<double>(), av = a.get<double>();
        const Tolerance& t = tolerances.find(name, path);
        const double allowed = t.abs + t.rel * std::abs(gv);
        if (!(std::abs(av - gv) <= allowed)) {
          char detail[160];
          std::snprintf(detail, sizeof detail,
                        " (difference %.3g, allowed %.3g: rel %.3g, abs %.3g)", av - gv, allowed,
                        t.rel, t.abs);
          problems.push_back(where + "golden " + describe(g) + ", run " + describe(a) + detail);
        }
      } else if (g != a) {
        problems.push_back(where + "golden " + describe(g) + ", run " + describe(a));
      }
    }
    for (const auto& [path, a] : run.items())
      if (!flat.contains(path))
        problems.push_back(name + ": " + file + ": " + path + ": run " + describe(a) +
                           ", not in the golden");
  }
  for (const auto& [file, flat] : actual.items())
    if (!golden.contains(file)) problems.push_back(name + ": " + file + ": not in the golden");
  return problems;
}

GoldenSet readGoldens(const std::string& folder, const std::vector<Entry>& entries) {
  GoldenSet set;
  for (const auto& e : entries) {
    const std::string path = folder + "/" + e.name + ".json";
    const Json j = parseJsonFile(path);
    if (!j.contains("outputs") || !j["outputs"].is_object())
      throw GoldenError(path + ": no \"outputs\" object");
    set[e.name] = j["outputs"];
  }
  return set;
}

std::string goldenFileText(const std::string& name, const Json& outputs) {
  Json j = Json::object();
  j["golden"] = name;
  j["note"] =
      "Outputs of the manifest line '" + name +
      "' (tests/data/goldens/manifest.txt), written by scripts/goldens.sh --update; checked by "
      "tests/goldens/golden_test.cpp within tests/data/goldens/tolerances.json. Do not edit.";
  j["outputs"] = outputs;
  return j.dump(1) + "\n";
}

std::string formatValue(const Json& value, const std::string& format) {
  static const std::regex kFormat(R"(%[+]?(\.[0-9]{1,2})?[efgs])");
  if (!std::regex_match(format, kFormat))
    throw GoldenError("format '" + format + "' is not one of %f %e %g %s with a precision");
  if (format.back() == 's') {
    if (value.is_boolean()) return value.get<bool>() ? "yes" : "no";  // a flag in a table
    if (!value.is_string())
      throw GoldenError("%s needs a string or a flag, the value is " + describe(value));
    return value.get<std::string>();
  }
  if (!value.is_number())
    throw GoldenError("format " + format + " needs a number, the value is " + describe(value));
  char buf[64];
  std::snprintf(buf, sizeof buf, format.c_str(), value.get<double>());
  std::string s = buf;
  const auto e = s.find('e');
  if (e != std::string::npos) {
    std::string exponent = s.substr(e + 1);
    const bool negative = exponent[0] == '-';
    if (exponent[0] == '-' || exponent[0] == '+') exponent.erase(0, 1);
    exponent.erase(0, std::min(exponent.find_first_not_of('0'), exponent.size() - 1));
    s = s.substr(0, e + 1) + (negative ? "-" : "") + exponent;
  }
  const std::string mantissa = s.substr(0, s.find('e'));
  if ((s[0] == '-') && mantissa.find_first_of("123456789") == std::string::npos) s.erase(0, 1);
  return s;
}

std::string renderTable(const std::string& templateText, const std::string& where,
                        const GoldenSet& goldens) {
  std::map<std::string, std::string> aliases;
  std::string out;
  int number = 0;
  for (const std::string& line : splitLines(templateText)) {
    ++number;
    const std::string at = where + ":" + std::to_string(number);
    if (!line.empty() && line[0] == '#') continue;
    if (!line.empty() && line[0] == '$') {
      const auto eq = line.find('=');
      const std::string name = trim(line.substr(1, eq == std::string::npos ? 0 : eq - 1));
      if (eq == std::string::npos || !isName(name))
        throw GoldenError(at + ": an alias line is `$name = text`");
      aliases[name] = expandAliases(trim(line.substr(eq + 1)), aliases, at);
      continue;
    }
    std::string rendered;
    for (std::size_t i = 0; i < line.size();) {
      const auto open = line.find("{{", i);
      if (open == std::string::npos) {
        rendered += line.substr(i);
        break;
      }
      const auto close = line.find("}}", open);
      if (close == std::string::npos) throw GoldenError(at + ": '{{' without '}}'");
      rendered += line.substr(i, open - i);
      const std::string inner = line.substr(open + 2, close - open - 2);
      const auto bar = inner.rfind('|');
      if (bar == std::string::npos) throw GoldenError(at + ": {{EXPR|FORMAT}} needs a '|'");
      Parser p{expressionTokens(expandAliases(inner.substr(0, bar), aliases, at)), 0, goldens, at};
      const Json value = p.expr();
      if (p.at != p.tokens.size()) p.fail("unexpected '" + p.tokens[p.at] + "'");
      try {
        rendered += formatValue(value, trim(inner.substr(bar + 1)));
      } catch (const GoldenError& e) {
        throw GoldenError(at + ": " + e.what());
      }
      i = close + 2;
    }
    out += rendered + "\n";
  }
  return out;
}

std::vector<DocTable> findDocTables(const std::string& doc, const std::string& where) {
  static const std::regex kOpen(R"(<!-- golden-table: ([A-Za-z0-9_]+) -->)");
  std::vector<DocTable> tables;
  std::size_t offset = 0;
  int number = 0;
  DocTable* open = nullptr;
  for (const std::string& line : splitLines(doc)) {
    ++number;
    const std::size_t next = offset + line.size() + 1;
    std::smatch m;
    if (std::regex_match(line, m, kOpen)) {
      if (open) throw GoldenError(where + ":" + std::to_string(number) + ": table not closed");
      tables.push_back({m[1], next, 0, number});
      open = &tables.back();
    } else if (line == "<!-- /golden-table -->") {
      if (!open) throw GoldenError(where + ":" + std::to_string(number) + ": no table to close");
      open->end = offset;
      open = nullptr;
    } else if (line.find("golden-table") != std::string::npos) {
      throw GoldenError(where + ":" + std::to_string(number) +
                        ": a marker is `<!-- golden-table: NAME -->` or `<!-- /golden-table -->`, "
                        "alone on its line");
    }
    offset = next;
  }
  if (open) throw GoldenError(where + ":" + std::to_string(open->line) + ": table not closed");
  return tables;
}

std::string regenerateDoc(const std::string& doc, const std::string& where,
                          const std::string& tablesDir, const GoldenSet& goldens) {
  auto tables = findDocTables(doc, where);
  std::string out = doc;
  for (auto t = tables.rbegin(); t != tables.rend(); ++t) {
    const std::string path = tablesDir + "/" + t->name + ".table";
    out.replace(t->begin, t->end - t->begin, blockText(renderTable(readFile(path), path, goldens)));
  }
  return out;
}

std::vector<std::string> checkDoc(const std::string& doc, const std::string& where,
                                  const std::string& tablesDir, const GoldenSet& goldens) {
  std::vector<std::string> problems;
  for (const auto& t : findDocTables(doc, where)) {
    const std::string path = tablesDir + "/" + t.name + ".table";
    std::string expected;
    try {
      expected = blockText(renderTable(readFile(path), path, goldens));
    } catch (const GoldenError& e) {
      problems.push_back(e.what());
      continue;
    }
    const auto have = splitLines(doc.substr(t.begin, t.end - t.begin));
    const auto want = splitLines(expected);
    for (std::size_t i = 0; i < std::max(have.size(), want.size()); ++i) {
      const std::string h = i < have.size() ? have[i] : "(no line)";
      const std::string w = i < want.size() ? want[i] : "(no line)";
      if (h != w)
        problems.push_back(where + ":" + std::to_string(t.line + 1 + static_cast<int>(i)) +
                           ": table '" + t.name + "' differs from its goldens (" + path +
                           "; scripts/goldens.sh --tables rewrites it)\n  doc:     " + h +
                           "\n  goldens: " + w);
    }
  }
  return problems;
}

}  // namespace mg::goldens
