// Case generators: synthetic networks for scale studies and benchmarks.
//
// radial: a radial low-voltage feeder at the paper's laboratory scale (110 V rms per phase,
// 190.5 V line to line), N grid-forming inverters of Table I (SSMC, 2 kVA class) in groups of
// `inverters_per_bus` behind service cables at the feeder buses, a constant-impedance load at
// every bus. Every inverter has an outer loop (`outer`: P-f / Q-V droop by default, 2 % and 4 %
// on S_n = 5 kVA, or a virtual synchronous machine, or none for fixed references). Segment
// lengths, service cables and loads are drawn from a seeded generator, so a (N, seed) pair
// always gives the same case.
#pragma once

#include <cstdint>
#include <string>

#include "cases/case.pb.h"

namespace mg::cases {

struct RadialOptions {
  int inverters = 10;         // [-] >= 1
  int inverters_per_bus = 5;  // [-] >= 1; the feeder has ceil(N / this) buses
  std::uint64_t seed = 1;
  std::string fidelity = "SWITCHING";  // SWITCHING, AVERAGED or IDEAL
  double dt_s = 2e-6;                  // [s]
  double t_end_s = 0.1;                // [s]
  std::string outer = "DROOP";         // DROOP, VSM or NONE
};

// Throws InputError naming the option for invalid options.
Case generateRadial(const RadialOptions& options);

}  // namespace mg::cases
