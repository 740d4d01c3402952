// Helpers shared by the network tests: fundamental phasor of a sampled waveform.
#pragma once

#include <cmath>
#include <complex>
#include <numbers>
#include <vector>

namespace mg::test {

// Complex amplitude X of x(t) ~ Re(X e^{j w t}) over samples taken every dt (whole cycles).
inline std::complex<double> fundamental(const std::vector<double>& x, double dt_s, double t_start_s,
                                        double f_Hz) {
  std::complex<double> acc = 0.0;
  const double w = 2.0 * std::numbers::pi * f_Hz;
  for (std::size_t k = 0; k < x.size(); ++k) {
    const double t = t_start_s + static_cast<double>(k) * dt_s;
    acc += x[k] * std::exp(std::complex<double>(0.0, -w * t));
  }
  return 2.0 * acc / static_cast<double>(x.size());
}

}  // namespace mg::test
