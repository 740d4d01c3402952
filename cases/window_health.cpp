// Health metrics of a window (window_health.h).
#include "cases/window_health.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <complex>
#include <numbers>

namespace mg::cases::metrics {

std::vector<double> blockMeans(std::span<const double> x, std::size_t block) {
  std::vector<double> out;
  if (block == 0) return out;
  for (std::size_t k = 0; (k + 1) * block <= x.size(); ++k) {
    double sum = 0.0;
    for (std::size_t j = 0; j < block; ++j) sum += x[k * block + j];
    out.push_back(sum / static_cast<double>(block));
  }
  return out;
}

std::vector<double> magnitudeBlockMeans(const std::array<std::span<const double>, 3>& u,
                                        std::size_t block) {
  const std::size_t n = std::min({u[0].size(), u[1].size(), u[2].size()});
  std::vector<double> mag(n);
  for (std::size_t k = 0; k < n; ++k)
    mag[k] = std::sqrt(2.0 / 3.0 * (u[0][k] * u[0][k] + u[1][k] * u[1][k] + u[2][k] * u[2][k]));
  return blockMeans(mag, block);
}

SettleTest settleTest(std::span<const double> y, double tolerance) {
  SettleTest t;
  const std::size_t n = y.size();
  if (n < kMinCycles) return t;
  t.defined = true;
  // Least-squares line over k = 0 .. n-1, about the centre so the sums stay small.
  const double kc = 0.5 * static_cast<double>(n - 1);
  double sy = 0.0, sky = 0.0, skk = 0.0;
  for (std::size_t k = 0; k < n; ++k) {
    const double d = static_cast<double>(k) - kc;
    sy += y[k];
    sky += d * y[k];
    skk += d * d;
  }
  const double mean = sy / static_cast<double>(n), slope = sky / skk;
  double lo = 0.0, hi = 0.0;
  for (std::size_t k = 0; k < n; ++k) {
    const double r = y[k] - (mean + slope * (static_cast<double>(k) - kc));
    lo = k == 0 ? r : std::min(lo, r);
    hi = k == 0 ? r : std::max(hi, r);
  }
  t.change = std::abs(slope) * static_cast<double>(n - 1);
  t.oscillation = hi - lo;
  t.trend_ok = t.change <= tolerance;
  t.oscillation_ok = t.oscillation <= tolerance;
  return t;
}

DampedMode dampedMode(std::span<const double> y, double cycle_s) {
  DampedMode m;
  const std::size_t n = y.size();
  if (n < kMinModeCycles || !(cycle_s > 0)) return m;
  // Scaled about the mean so the normal equations are well conditioned whatever the unit.
  double mean = 0.0, scale = 0.0;
  for (double v : y) mean += v;
  mean /= static_cast<double>(n);
  for (double v : y) scale = std::max(scale, std::abs(v - mean));
  if (!(scale > 0)) return m;
  // Normal equations of y_k = a1 y_{k-1} + a2 y_{k-2} + c, solved by Gaussian elimination.
  std::array<std::array<double, 4>, 3> g{};
  for (std::size_t k = 2; k < n; ++k) {
    const std::array<double, 3> row{(y[k - 1] - mean) / scale, (y[k - 2] - mean) / scale, 1.0};
    const double rhs = (y[k] - mean) / scale;
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) g[i][j] += row[i] * row[j];
      g[i][3] += row[i] * rhs;
    }
  }
  for (int col = 0; col < 3; ++col) {
    int piv = col;
    for (int r = col + 1; r < 3; ++r)
      if (std::abs(g[r][col]) > std::abs(g[piv][col])) piv = r;
    std::swap(g[col], g[piv]);
    if (!(std::abs(g[col][col]) > 1e-12 * static_cast<double>(n))) return m;  // singular
    for (int r = 0; r < 3; ++r) {
      if (r == col) continue;
      const double f = g[r][col] / g[col][col];
      for (int j = col; j < 4; ++j) g[r][j] -= f * g[col][j];
    }
  }
  const double a1 = g[0][3] / g[0][0], a2 = g[1][3] / g[1][1];
  const double disc = a1 * a1 + 4.0 * a2;
  if (!(disc < 0)) return m;  // real poles: no oscillation
  const std::complex<double> z(0.5 * a1, 0.5 * std::sqrt(-disc));
  const std::complex<double> s = std::log(z) / cycle_s;
  const double f_Hz = std::abs(s.imag()) / (2.0 * std::numbers::pi);
  if (static_cast<double>(n) * cycle_s * f_Hz < 1.0) return m;  // less than one period seen
  m.found = true;
  m.f_Hz = f_Hz;
  m.zeta = -s.real() / std::abs(s);
  return m;
}

double modePhaseDeg(std::span<const double> y, double cycle_s, double f_Hz) {
  if (y.empty() || !(f_Hz > 0)) return kNaN;
  double mean = 0.0;
  for (double v : y) mean += v;
  mean /= static_cast<double>(y.size());
  std::complex<double> sum = 0.0;
  const double w = 2.0 * std::numbers::pi * f_Hz * cycle_s;
  for (std::size_t k = 0; k < y.size(); ++k)
    sum += (y[k] - mean) * std::polar(1.0, -w * static_cast<double>(k));
  return std::arg(sum) * 180.0 / std::numbers::pi;
}

}  // namespace mg::cases::metrics
