// What the fuzz targets are fed: the dictionary (fuzz/case.dict) names every field and enum value
// of the case and sweep schemas, the custom mutation (fuzz/text_mutator.h) finds the number and
// enum tokens of a text and writes extremes into them, and every sweep seed's base case is one
// the sweep target copies into its folder; the seed folders hold what they are made of.
#include "fuzz/text_mutator.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "cases/case.pb.h"
#include "cases/case_loader.h"
#include "cases/sweep.pb.h"

// libFuzzer's own mutation, which mutateText falls back to: here it leaves the input as it is,
// so the test sees only the custom replacements.
extern "C" std::size_t LLVMFuzzerMutate(std::uint8_t*, std::size_t size, std::size_t) {
  return size;
}

namespace mg::fuzz {
namespace {

namespace fs = std::filesystem;
namespace pb = google::protobuf;

const fs::path kSource(MG_SOURCE_DIR);
const fs::path kSeeds(MG_FUZZ_SEEDS_DIR);  // made by fuzz/seeds.cmake at build time

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// The quoted tokens of a libFuzzer dictionary ("..." per line, '#' comments), unescaped.
std::set<std::string> dictionary() {
  std::set<std::string> out;
  std::istringstream in(slurp(kSource / "fuzz/case.dict"));
  for (std::string line; std::getline(in, line);) {
    const auto a = line.find('"'), b = line.rfind('"');
    if (line.empty() || line[0] == '#' || a == std::string::npos || b <= a) continue;
    std::string token;
    for (std::size_t k = a + 1; k < b; ++k) {
      if (line[k] == '\\' && k + 1 < b) {
        ++k;
        if (line[k] == 'x' && k + 2 < b) {
          token += static_cast<char>(std::stoi(line.substr(k + 1, 2), nullptr, 16));
          k += 2;
          continue;
        }
      }
      token += line[k];
    }
    out.insert(token);
  }
  return out;
}

void collect(const pb::Descriptor* d, std::set<const pb::Descriptor*>& seen,
             std::set<std::string>& names) {
  if (!seen.insert(d).second) return;
  for (int i = 0; i < d->field_count(); ++i) {
    const auto* f = d->field(i);
    names.insert(f->name());
    if (f->enum_type())
      for (int k = 0; k < f->enum_type()->value_count(); ++k)
        names.insert(f->enum_type()->value(k)->name());
    if (f->message_type()) collect(f->message_type(), seen, names);
  }
}

TEST(FuzzDictionary, ListsEveryFieldAndEnumValueOfTheCaseAndSweepSchemas) {
  std::set<const pb::Descriptor*> seen;
  std::set<std::string> names;
  collect(cases::Case::descriptor(), seen, names);
  collect(cases::Sweep::descriptor(), seen, names);
  EXPECT_GT(names.size(), 150u);
  const std::set<std::string> dict = dictionary();
  for (const auto& n : names) EXPECT_TRUE(dict.count(n)) << n << " is not in fuzz/case.dict";
  for (const char* extreme :
       {"1e19", "1e-20", "1e30", "-1e30", "1e-30", "4.9e-324", "1.7976931348623157e308", "9",
        "2147483647", "-2147483648", "9223372036854775807", "\n"})
    EXPECT_TRUE(dict.count(extreme)) << extreme;
}

TEST(FuzzMutator, FindsNumbersInFieldsAndQuotesAndEnumNamesButNotFieldNames) {
  const std::string text =
      "lines { r1_ohm_per_km: 0.2 length_km: -1.5e-3 } faults { kind: SLG }\n"
      "axes { path: \"inverters[inv1].dc.v_dc_V\" values: \"2e-6\" } f: 7 x: Vsm\n";
  std::vector<std::string> numbers, enums;
  for (const Token& t : tokens(text))
    (t.number ? numbers : enums).push_back(text.substr(t.begin, t.end - t.begin));
  EXPECT_EQ(numbers, (std::vector<std::string>{"0.2", "-1.5e-3", "2e-6", "7"}));
  EXPECT_EQ(enums, (std::vector<std::string>{"SLG"}));
}

// A third of the seeds replace a token (the rest go to LLVMFuzzerMutate, the identity here): the
// replacement is one of the extremes, in place, and never beyond max_size.
TEST(FuzzMutator, ReplacesATokenByAnExtremeForAThirdOfTheSeeds) {
  const std::string text = "solver { dt_s: 1e-5 } faults { kind: SLG }";
  const std::set<std::string> extremes(std::begin(kExtremeNumbers), std::end(kExtremeNumbers));
  const std::set<std::string> enum_numbers(std::begin(kEnumNumbers), std::end(kEnumNumbers));
  int replaced = 0, numbers = 0, enums = 0;
  for (unsigned seed = 0; seed < 300; ++seed) {
    std::string buf = text;
    buf.resize(256);
    const std::size_t n =
        mutateText(reinterpret_cast<std::uint8_t*>(buf.data()), text.size(), buf.size(), seed);
    const std::string out = buf.substr(0, n);
    if (out == text) continue;
    ++replaced;
    const std::string prefix = "solver { dt_s: ", middle = " } faults { kind: ";
    ASSERT_EQ(out.rfind(prefix, 0), 0u) << out;
    const auto m = out.find(middle);
    ASSERT_NE(m, std::string::npos) << out;
    const std::string a = out.substr(prefix.size(), m - prefix.size());
    const std::string b = out.substr(m + middle.size(), out.size() - m - middle.size() - 2);
    if (a != "1e-5") {
      EXPECT_TRUE(extremes.count(a)) << out;
      EXPECT_EQ(b, "SLG");
      ++numbers;
    } else {
      EXPECT_TRUE(enum_numbers.count(b)) << out;
      ++enums;
    }
  }
  EXPECT_GT(replaced, 60);
  EXPECT_LT(replaced, 140);
  EXPECT_GT(numbers, 10);
  EXPECT_GT(enums, 10);
  // With no room to grow, a longer extreme is not written (the result never exceeds max_size).
  for (unsigned seed = 0; seed < 100; ++seed) {
    std::string buf = text;
    EXPECT_LE(
        mutateText(reinterpret_cast<std::uint8_t*>(buf.data()), text.size(), text.size(), seed),
        text.size());
  }
}

// The files of a folder (recursively) by their path relative to it, with their bytes.
std::map<std::string, std::string> filesUnder(const fs::path& folder) {
  std::map<std::string, std::string> out;
  for (const auto& e : fs::recursive_directory_iterator(folder))
    if (e.is_regular_file()) out[fs::relative(e.path(), folder).string()] = slurp(e.path());
  return out;
}

// What fuzz/seeds.cmake should have made of the sources: NAME of tests/reliability/corpus as
// invalid_NAME, cases/PATH.pbtxt as PATH with '/' as '_' (and a shipped sweep also as a sweep
// seed), fuzz/sweep_seeds/NAME as NAME.
struct ExpectedSeeds {
  std::map<std::string, std::string> cases, sweeps;
};

ExpectedSeeds expectedSeeds() {
  ExpectedSeeds want;
  for (const auto& [name, bytes] : filesUnder(kSource / "tests/reliability/corpus"))
    want.cases["invalid_" + name] = bytes;
  for (const auto& [path, bytes] : filesUnder(kSource / "cases")) {
    if (fs::path(path).extension() != ".pbtxt") continue;
    std::string name = path;
    std::replace(name.begin(), name.end(), '/', '_');
    want.cases[name] = bytes;
    if (name.ends_with("_sweep.pbtxt")) want.sweeps[name] = bytes;
  }
  for (const auto& [name, bytes] : filesUnder(kSource / "fuzz/sweep_seeds"))
    if (fs::path(name).extension() == ".pbtxt") want.sweeps[name] = bytes;
  return want;
}

std::vector<std::string> names(const std::map<std::string, std::string>& files) {
  std::vector<std::string> out;
  for (const auto& f : files) out.push_back(f.first);
  return out;
}

// Same file names, and each file's bytes those of its source (named, not printed whole).
void expectSameFiles(const fs::path& folder, const std::map<std::string, std::string>& want) {
  const std::map<std::string, std::string> got = filesUnder(folder);
  EXPECT_EQ(names(got), names(want)) << folder;
  for (const auto& [name, bytes] : got) {
    const auto it = want.find(name);
    if (it != want.end()) {
      EXPECT_TRUE(bytes == it->second) << folder / name << " differs";
    }
  }
}

// The seed folders of the build hold exactly the source files they are made of, byte for byte.
TEST(FuzzSeeds, AreTheInvalidCorpusTheShippedCasesAndTheSweepSeeds) {
  const ExpectedSeeds want = expectedSeeds();
  EXPECT_GE(want.cases.size(), 97u + 17u);  // the corpus and the shipped files when written
  EXPECT_GE(want.sweeps.size(), 6u + 3u);
  expectSameFiles(kSeeds / "case", want.cases);
  expectSameFiles(kSeeds / "sweep", want.sweeps);
}

// The sweep target copies cases/**/*.pbtxt into its folder by file name: every sweep seed's base
// case must be one of them.
TEST(FuzzSeeds, SweepSeedsNameShippedBaseCases) {
  std::set<std::string> shipped;
  for (const auto& e : fs::recursive_directory_iterator(kSource / "cases"))
    if (e.path().extension() == ".pbtxt") shipped.insert(e.path().filename().string());
  int seeds = 0;
  for (const auto& e : fs::directory_iterator(kSeeds / "sweep")) {
    cases::Sweep s;
    cases::parseTextProto(slurp(e.path()), e.path().string(), s);
    EXPECT_TRUE(shipped.count(s.base_case())) << e.path() << ": " << s.base_case();
    ++seeds;
  }
  EXPECT_GE(seeds, 9);
}

}  // namespace
}  // namespace mg::fuzz
