#include "cases/metrics.h"

#include <algorithm>
#include <cmath>
#include <complex>
#include <numbers>

namespace mg::cases::metrics {

double rms(std::span<const double> x) {
  if (x.empty()) return kNaN;
  double s = 0.0;
  for (double v : x) s += v * v;
  return std::sqrt(s / static_cast<double>(x.size()));
}

double peakAbs(std::span<const double> x) {
  if (x.empty()) return kNaN;
  double m = 0.0;
  for (double v : x) m = std::max(m, std::abs(v));
  return m;
}

double minimum(std::span<const double> x) {
  if (x.empty()) return kNaN;
  return *std::min_element(x.begin(), x.end());
}

double mean(std::span<const double> x) {
  if (x.empty()) return kNaN;
  double s = 0.0;
  for (double v : x) s += v;
  return s / static_cast<double>(x.size());
}

std::size_t lineSpanSamples(std::size_t n, double dt_s, double f_Hz) {
  if (n < 2 || !(dt_s > 0) || !(f_Hz > 0)) return 0;
  const double duration = static_cast<double>(n - 1) * dt_s;
  // M samples cover M dt: a whole number of cycles is M = cycles / (f dt) samples.
  const double cycles = std::floor(duration * f_Hz * (1.0 + 1e-12) + 1e-9);
  if (cycles < 1.0) return 0;
  const auto m = static_cast<std::size_t>(std::llround(cycles / (f_Hz * dt_s)));
  return std::min(m, n);
}

std::span<const double> lineSpan(std::span<const double> x, double dt_s, double f_Hz) {
  const std::size_t m = lineSpanSamples(x.size(), dt_s, f_Hz);
  return x.subspan(x.size() - m, m);
}

double harmonicAmplitude(std::span<const double> x, double dt_s, double f_Hz, int harmonic) {
  if (x.empty()) return kNaN;
  // A rotating phasor, recomputed exactly every 1024 samples so rounding never accumulates.
  const double w = 2.0 * std::numbers::pi * f_Hz * harmonic * dt_s;
  const std::complex<double> step(std::cos(w), -std::sin(w));
  std::complex<double> sum = 0.0, z = 1.0;
  for (std::size_t k = 0; k < x.size(); ++k) {
    if ((k & 1023u) == 0) z = std::polar(1.0, -w * static_cast<double>(k));
    sum += x[k] * z;
    z *= step;
  }
  return 2.0 * std::abs(sum) / static_cast<double>(x.size());
}

namespace {

// harmonicAmplitude of harmonics first, first + 1, ..., first + count - 1 (count <= kLanes) in one
// pass over x: each harmonic's operations are those of harmonicAmplitude, in the same order (so
// the same results), interleaved so that the harmonics' multiply chains overlap. Always kLanes
// lanes (the ones past count are computed and dropped): a fixed trip count lets the compiler
// vectorise the lanes, about twice as fast as one harmonic at a time.
constexpr int kLanes = 8;
void harmonicAmplitudes(std::span<const double> x, double dt_s, double f_Hz, int first, int count,
                        double* out) {
  double w[kLanes];
  std::complex<double> step[kLanes], sum[kLanes], z[kLanes];
  for (int i = 0; i < kLanes; ++i) {
    const int harmonic = first + i;
    w[i] = 2.0 * std::numbers::pi * f_Hz * harmonic * dt_s;
    step[i] = std::complex<double>(std::cos(w[i]), -std::sin(w[i]));
    sum[i] = 0.0;
    z[i] = 1.0;
  }
  // In real arithmetic: z *= step is (zr sr - zi si, zr si + zi sr), which is what the complex
  // product computes; its NaN recovery never applies (|z| = |step| = 1, both finite).
  double zr[kLanes], zi[kLanes], sr[kLanes], si[kLanes], ar[kLanes], ai[kLanes];
  for (int i = 0; i < kLanes; ++i) {
    sr[i] = step[i].real();
    si[i] = step[i].imag();
    ar[i] = ai[i] = 0.0;
  }
  for (std::size_t k = 0; k < x.size(); ++k) {
    if ((k & 1023u) == 0) {
      for (int i = 0; i < kLanes; ++i) {
        z[i] = std::polar(1.0, -w[i] * static_cast<double>(k));
        zr[i] = z[i].real();
        zi[i] = z[i].imag();
      }
    }
    const double v = x[k];
    for (int i = 0; i < kLanes; ++i) {
      ar[i] += v * zr[i];
      ai[i] += v * zi[i];
      const double r = zr[i] * sr[i] - zi[i] * si[i];
      zi[i] = zr[i] * si[i] + zi[i] * sr[i];
      zr[i] = r;
    }
  }
  for (int i = 0; i < count; ++i) {
    sum[i] = std::complex<double>(ar[i], ai[i]);
    out[i] = 2.0 * std::abs(sum[i]) / static_cast<double>(x.size());
  }
}

}  // namespace

double thdPercent(std::span<const double> x, double dt_s, double f_Hz, int max_harmonic) {
  if (x.empty()) return kNaN;
  const double fundamental = harmonicAmplitude(x, dt_s, f_Hz, 1);
  if (!(fundamental > 0)) return kNaN;
  const double nyquist = 0.5 / dt_s;
  int last = 1;  // the highest harmonic counted
  while (last + 1 <= max_harmonic && (last + 1) * f_Hz < nyquist) ++last;
  double sum = 0.0;
  for (int h = 2; h <= last; h += kLanes) {
    double a[kLanes];
    const int count = std::min(kLanes, last - h + 1);
    harmonicAmplitudes(x, dt_s, f_Hz, h, count, a);
    for (int i = 0; i < count; ++i) sum += a[i] * a[i];
  }
  return 100.0 * std::sqrt(sum) / fundamental;
}

double settleTime(std::span<const double> e, double dt_s, double band) {
  if (e.empty() || !(band > 0)) return kNaN;
  std::size_t k = e.size();
  while (k > 0 && std::abs(e[k - 1]) <= band) --k;
  if (k == e.size()) return kNaN;  // outside the band at the end: never settled
  return static_cast<double>(k) * dt_s;
}

double zeroCrossingFrequency(std::span<const double> x, double dt_s) {
  const double arm_level = -0.5 * peakAbs(x);
  if (!(arm_level < 0)) return kNaN;
  bool armed = false;
  int crossings = 0;
  double first = 0.0, last = 0.0;
  for (std::size_t k = 1; k < x.size(); ++k) {
    if (x[k - 1] < arm_level) armed = true;
    if (armed && x[k - 1] < 0.0 && x[k] >= 0.0) {
      const double t = (static_cast<double>(k - 1) + x[k - 1] / (x[k - 1] - x[k])) * dt_s;
      if (crossings == 0) first = t;
      last = t;
      ++crossings;
      armed = false;
    }
  }
  if (crossings < 2) return kNaN;
  return (crossings - 1) / (last - first);
}

namespace {

// Slope [rad/s] of the phase of the DFT at f_ref over each cycle of f_ref in `span` (whose first
// sample is sample `offset` of the record), by least squares; NaN with fewer than two cycles.
double phaseSlope(std::span<const double> span, std::size_t offset, double dt_s, double f_ref_Hz) {
  const double per_cycle = 1.0 / (f_ref_Hz * dt_s);  // samples per cycle, not necessarily whole
  // A cycle of f_ref a few percent longer than the span's cycles of f0 still counts: the last
  // one is then a little short.
  const auto cycles =
      static_cast<std::size_t>(std::floor(static_cast<double>(span.size()) / per_cycle + 0.05));
  if (cycles < 2) return kNaN;
  const double w = 2.0 * std::numbers::pi * f_ref_Hz * dt_s;
  std::vector<double> t, phase;
  for (std::size_t c = 0; c < cycles; ++c) {
    const auto a = static_cast<std::size_t>(std::llround(static_cast<double>(c) * per_cycle));
    const auto b =
        std::min(span.size(),
                 static_cast<std::size_t>(std::llround(static_cast<double>(c + 1) * per_cycle)));
    if (b <= a + 2) return kNaN;
    std::complex<double> sum = 0.0;
    for (std::size_t k = a; k < b; ++k)
      sum += span[k] * std::polar(1.0, -w * static_cast<double>(offset + k));
    // Referred to the absolute sample index, a steady sine at f_ref has the same phase in every
    // cycle; a sine at f_ref + df gains 2 pi df per second.
    double ph = std::arg(sum);
    if (!phase.empty()) {
      while (ph - phase.back() > std::numbers::pi) ph -= 2.0 * std::numbers::pi;
      while (ph - phase.back() < -std::numbers::pi) ph += 2.0 * std::numbers::pi;
    }
    phase.push_back(ph);
    t.push_back(0.5 * static_cast<double>(a + b - 1) * dt_s);
  }
  const double n = static_cast<double>(t.size());
  double st = 0, sp = 0, stt = 0, stp = 0;
  for (std::size_t k = 0; k < t.size(); ++k) {
    st += t[k];
    sp += phase[k];
    stt += t[k] * t[k];
    stp += t[k] * phase[k];
  }
  return (n * stp - st * sp) / (n * stt - st * st);
}

}  // namespace

double fundamentalFrequency(std::span<const double> x, double dt_s, double f0_Hz) {
  const auto span = lineSpan(x, dt_s, f0_Hz);
  const std::size_t offset = x.size() - span.size();
  // Twice: the second pass, at the first estimate, removes most of the leakage of the image
  // frequency that a DFT at the wrong frequency sees.
  double f = f0_Hz;
  for (int pass = 0; pass < 2; ++pass) {
    const double slope = phaseSlope(span, offset, dt_s, f);
    if (std::isnan(slope)) return kNaN;
    f += slope / (2.0 * std::numbers::pi);
  }
  return f;
}

Nadir frequencyNadir(std::span<const double> f, double dt_s) {
  Nadir out;
  if (f.empty()) return out;
  const auto it = std::min_element(f.begin(), f.end());
  out.f_Hz = *it;
  out.t_s = static_cast<double>(it - f.begin()) * dt_s;
  return out;
}

double rocof(std::span<const double> f, double dt_s, double rocof_window_s) {
  if (!(dt_s > 0) || !(rocof_window_s > 0)) return kNaN;
  const auto m = static_cast<std::size_t>(std::llround(rocof_window_s / dt_s));
  if (m == 0 || f.size() <= m) return kNaN;
  const double span = static_cast<double>(m) * dt_s;
  double best = 0.0;
  for (std::size_t k = m; k < f.size(); ++k) best = std::max(best, std::abs(f[k] - f[k - m]));
  return best / span;
}

double sharingError(std::span<const double> p, std::span<const double> s_rated) {
  if (p.size() < 2 || p.size() != s_rated.size()) return kNaN;
  double sp = 0.0, ss = 0.0, lo = 0.0, hi = 0.0;
  for (std::size_t k = 0; k < p.size(); ++k) {
    const double pu = p[k] / s_rated[k];
    lo = k == 0 ? pu : std::min(lo, pu);
    hi = k == 0 ? pu : std::max(hi, pu);
    sp += p[k];
    ss += s_rated[k];
  }
  if (!(std::abs(sp) > 0) || !(ss > 0)) return kNaN;
  return (hi - lo) / std::abs(sp / ss);
}

BusWindow busWindow(const std::array<std::span<const double>, 3>& v, double dt_s, double f_Hz) {
  BusWindow out;
  for (int k = 0; k < 3; ++k) {
    const auto span = lineSpan(v[k], dt_s, f_Hz);
    out.v_rms_V[k] = rms(span.empty() ? v[k] : span);
    out.v_peak_V[k] = peakAbs(v[k]);
  }
  return out;
}

InverterWindow inverterWindow(const InverterSamples& s, double dt_s, double window_s,
                              double f_line_Hz, double band_V) {
  InverterWindow out;
  double i_peak = 0.0;
  for (int k = 0; k < 3; ++k) {
    auto& ph = out.phases[k];
    const auto e_line = lineSpan(s.e[k], dt_s, f_line_Hz);
    const auto u_line = lineSpan(s.uo[k], dt_s, f_line_Hz);
    ph.e_rms_V = rms(e_line.empty() ? s.e[k] : e_line);
    ph.e_peak_V = peakAbs(s.e[k]);
    if (!e_line.empty()) ph.e_line_V = harmonicAmplitude(e_line, dt_s, f_line_Hz, 1);
    if (!u_line.empty()) ph.thd_pct = thdPercent(u_line, dt_s, f_line_Hz, 50);
    if (window_s > 0) ph.fsw_Hz = static_cast<double>(s.transitions[k]) / 2.0 / window_s;
    ph.precision_margin_min_V = minimum(s.margin[k]);
    if (band_V > 0) ph.settle_s = settleTime(s.e[k], dt_s, band_V);
    i_peak = std::max(i_peak, peakAbs(s.i_f[k]));
  }
  const auto p_line = lineSpan(s.p, dt_s, f_line_Hz);
  const auto q_line = lineSpan(s.q, dt_s, f_line_Hz);
  out.p_W = mean(p_line.empty() ? s.p : p_line);
  out.q_var = mean(q_line.empty() ? s.q : q_line);
  out.f_Hz = fundamentalFrequency(s.uo[0], dt_s, f_line_Hz);
  if (std::isnan(out.f_Hz)) out.f_Hz = zeroCrossingFrequency(s.uo[0], dt_s);
  out.i_peak_A = s.i_f[0].empty() ? kNaN : i_peak;
  if (!s.f_outer.empty()) {
    const Nadir n = frequencyNadir(s.f_outer, dt_s);
    out.f_nadir_Hz = n.f_Hz;
    out.f_nadir_t_s = n.t_s;
    out.rocof_Hz_per_s = rocof(s.f_outer, dt_s, s.rocof_window_s);
  }
  return out;
}

}  // namespace mg::cases::metrics
