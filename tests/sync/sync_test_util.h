// Helpers shared by the sync tests: three-phase sets and oscillation measurements.
#pragma once

#include <cmath>
#include <vector>

namespace mg::sync::test {

inline constexpr double kTwoPi = 6.283185307179586;

// Balanced positive-sequence set u_k = sqrt2 rms sin(theta - k 2 pi/3), written to out[3].
inline void balanced(double rms, double theta, double* out) {
  for (int k = 0; k < 3; ++k) out[k] = std::sqrt(2.0) * rms * std::sin(theta - k * kTwoPi / 3.0);
}

// Negative-sequence set u_k = sqrt2 rms sin(theta + k 2 pi/3), added to out[3].
inline void addNegative(double rms, double theta, double* out) {
  for (int k = 0; k < 3; ++k) out[k] += std::sqrt(2.0) * rms * std::sin(theta + k * kTwoPi / 3.0);
}

// Times of the upward and downward zero crossings of x (sampled every ts from t0), linearly
// interpolated, from index `from` on.
inline std::vector<double> zeroCrossings(const std::vector<double>& x, double ts, double t0 = 0.0,
                                         std::size_t from = 0) {
  std::vector<double> t;
  for (std::size_t k = std::max<std::size_t>(from, 1); k < x.size(); ++k) {
    if ((x[k - 1] < 0.0 && x[k] >= 0.0) || (x[k - 1] > 0.0 && x[k] <= 0.0)) {
      const double frac = x[k - 1] / (x[k - 1] - x[k]);
      t.push_back(t0 + (static_cast<double>(k - 1) + frac) * ts);
    }
  }
  return t;
}

// Damped oscillation x(t) ~ A e^{sigma t} cos(w t + phi) measured from its zero crossings
// (frequency) and its extrema between them (decay): returns w [rad/s] and sigma [1/s].
struct Oscillation {
  double w_rad_s = 0.0;
  double sigma_per_s = 0.0;
  int half_periods = 0;
};

inline Oscillation measureOscillation(const std::vector<double>& x, double ts, std::size_t from) {
  Oscillation o;
  const std::vector<double> zc = zeroCrossings(x, ts, 0.0, from);
  if (zc.size() < 3) return o;
  o.half_periods = static_cast<int>(zc.size()) - 1;
  o.w_rad_s = kTwoPi / 2.0 * o.half_periods / (zc.back() - zc.front());
  // Peak |x| in each half period; decay from a least-squares line through log peaks.
  std::vector<double> tp, lp;
  for (std::size_t h = 0; h + 1 < zc.size(); ++h) {
    const auto k0 = static_cast<std::size_t>(zc[h] / ts) + 1;
    const auto k1 = static_cast<std::size_t>(zc[h + 1] / ts);
    double best = 0.0;
    std::size_t kb = k0;
    for (std::size_t k = k0; k <= k1 && k < x.size(); ++k) {
      if (std::abs(x[k]) > best) {
        best = std::abs(x[k]);
        kb = k;
      }
    }
    if (best > 0.0) {
      tp.push_back(static_cast<double>(kb) * ts);
      lp.push_back(std::log(best));
    }
  }
  const double n = static_cast<double>(tp.size());
  double st = 0, sl = 0, stt = 0, stl = 0;
  for (std::size_t k = 0; k < tp.size(); ++k) {
    st += tp[k];
    sl += lp[k];
    stt += tp[k] * tp[k];
    stl += tp[k] * lp[k];
  }
  o.sigma_per_s = (n * stl - st * sl) / (n * stt - st * st);
  return o;
}

}  // namespace mg::sync::test
