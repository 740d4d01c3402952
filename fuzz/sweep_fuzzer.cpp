// Fuzzes the sweep file: the input bytes are written as sweep.pbtxt into a private temporary
// folder that holds a copy of every shipped case (cases/**/*.pbtxt, flattened by file name, so
// base_case: "network_demo.pbtxt" or "case1_vdc.pbtxt" resolves), then loadSweep reads it
// (parse, axes, grid) and, for the first few cases of the grid, loadCaseText applies the
// sweep's overrides (its `set` and one PATH=VALUE per axis, through the --set parser) to the
// base case and validates it. InputError is the expected answer to bad input; any other
// exception, a crash, a sanitizer report, a hang (-timeout) or runaway memory (-rss_limit_mb) is
// a finding. Mutations as in case_fuzzer (text_mutator.h); dictionary fuzz/case.dict.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <fstream>
#include <string>

#include "cases/case_loader.h"
#include "cases/sweep.h"
#include "core/error.h"
#include "fuzz/text_mutator.h"

namespace {

namespace fs = std::filesystem;

// Grid cases whose overrides are applied per input: enough for every axis value of a small grid
// to reach the --set parser, few enough to keep an input fast.
constexpr std::size_t kCasesPerInput = 4;

std::string& folder() {
  static std::string dir;
  return dir;
}

void removeFolder() {
  std::error_code ec;
  if (!folder().empty()) fs::remove_all(folder(), ec);
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  std::string pattern = (fs::temp_directory_path() / "sweep_fuzzer.XXXXXX").string();
  if (mkdtemp(pattern.data()) == nullptr) {
    std::perror("sweep_fuzzer: mkdtemp");
    std::abort();
  }
  folder() = pattern;
  std::atexit(removeFolder);
  for (const auto& e : fs::recursive_directory_iterator(fs::path(MG_SOURCE_DIR) / "cases")) {
    if (!e.is_regular_file() || e.path().extension() != ".pbtxt") continue;
    fs::copy_file(e.path(), fs::path(folder()) / e.path().filename(),
                  fs::copy_options::overwrite_existing);
  }
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = (fs::path(folder()) / "sweep.pbtxt").string();
  {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
    if (!out) {
      std::fprintf(stderr, "sweep_fuzzer: cannot write %s\n", path.c_str());
      std::abort();
    }
  }
  try {
    const mg::cases::LoadedSweep sweep = mg::cases::loadSweep(path);
    for (std::size_t k = 0; k < sweep.grid.size() && k < kCasesPerInput; ++k) {
      try {
        (void)mg::cases::loadCaseText(sweep.base_text, sweep.base_path, sweep.grid[k].overrides,
                                      "fuzz");
      } catch (const mg::InputError&) {
        // a case of the grid that is invalid: the expected answer too
      }
    }
  } catch (const mg::InputError&) {
    // the expected answer to invalid input
  } catch (const std::exception& e) {
    std::fprintf(stderr, "sweep_fuzzer: unexpected exception: %s\n", e.what());
    std::abort();
  }
  return 0;
}

extern "C" std::size_t LLVMFuzzerCustomMutator(std::uint8_t* data, std::size_t size,
                                               std::size_t max_size, unsigned seed) {
  return mg::fuzz::mutateText(data, size, max_size, seed);
}
