// Fuzzes the case parser and validator: the input bytes as a .pbtxt through loadCaseText (parse,
// fill defaults, validate) and, when valid, the network build (Simulation's constructor, which
// factors the matrix but runs nothing). InputError is the expected answer to bad input; any
// other exception, a crash, a sanitizer report, a hang (-timeout) or runaway memory
// (-rss_limit_mb) is a finding. The custom mutator (text_mutator.h) writes extreme numbers and
// numbers for enum names; scripts/fuzz.sh passes the dictionary fuzz/case.dict.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string_view>

#include "cases/build.h"
#include "cases/case_loader.h"
#include "core/error.h"
#include "fuzz/text_mutator.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  try {
    const mg::cases::LoadedCase c = mg::cases::loadCaseText(text, "fuzz.pbtxt", {}, "fuzz");
    // Building allocates per step only for metric windows and COMTRADE, both bounded by the
    // validator's memory checks; skip cases whose step count alone makes the build slow.
    if (c.spec.solver().t_end_s() / c.spec.solver().dt_s() <= 1e7) {
      mg::cases::Simulation sim(c);
      (void)sim.summary();
    }
  } catch (const mg::InputError&) {
    // the expected answer to invalid input
  } catch (const std::exception& e) {
    std::fprintf(stderr, "case_fuzzer: unexpected exception: %s\n", e.what());
    std::abort();
  }
  return 0;
}

extern "C" std::size_t LLVMFuzzerCustomMutator(std::uint8_t* data, std::size_t size,
                                               std::size_t max_size, unsigned seed) {
  return mg::fuzz::mutateText(data, size, max_size, seed);
}
