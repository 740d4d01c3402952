// Counts calls of the global operator new in the test executable, to check that per-step
// functions do not allocate: take allocationCount() before and after the loop under test.
#pragma once

#include <cstdint>

namespace mg::test {

std::int64_t allocationCount();

}  // namespace mg::test
