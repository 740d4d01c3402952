#include "cases/metrics.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <complex>
#include <functional>
#include <numbers>
#include <utility>

#include "core/error.h"

#if defined(__SSE2__)
#include <emmintrin.h>
#define MG_METRICS_SSE2 1
#else
#define MG_METRICS_SSE2 0
#endif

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

namespace {

// sum_k x_k exp(-j w k): a rotating phasor, recomputed exactly every 1024 samples so rounding
// never accumulates. The DFT of harmonicAmplitude and fundamentalPhasor.
std::complex<double> rotatingSum(std::span<const double> x, double w) {
  const std::complex<double> step(std::cos(w), -std::sin(w));
  std::complex<double> sum = 0.0, z = 1.0;
  for (std::size_t k = 0; k < x.size(); ++k) {
    if ((k & 1023u) == 0) z = std::polar(1.0, -w * static_cast<double>(k));
    sum += x[k] * z;
    z *= step;
  }
  return sum;
}

}  // namespace

double harmonicAmplitude(std::span<const double> x, double dt_s, double f_Hz, int harmonic) {
  if (x.empty()) return kNaN;
  const double w = 2.0 * std::numbers::pi * f_Hz * harmonic * dt_s;
  return 2.0 * std::abs(rotatingSum(x, w)) / static_cast<double>(x.size());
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
  // Under 2.5 samples a cycle (or a frequency <= 0, NaN) no cycle has the 3 samples needed below:
  // returned here, before the cycle count, which would not fit a size_t (undefined behaviour).
  if (!(per_cycle >= 2.5)) return kNaN;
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

void RunningSpaceVector::add(double a, double b, double c) {
  constexpr double kInvSqrt3 = 0.57735026918962576;
  // Least squares of theta_k = a + b k over k = 0 .. n-1, theta unwrapped sample to sample;
  // sums about the first sample's angle keep the rounding small.
  const double al = (2.0 * a - b - c) / 3.0;
  const double be = (b - c) * kInvSqrt3;
  const double mag = std::hypot(al, be);
  largest = std::max(largest, mag);
  smallest = std::min(smallest, mag);
  const double ang = std::atan2(be, al);
  if (n > 0) {
    double d = ang - prev;
    d -= 2.0 * std::numbers::pi * std::round(d / (2.0 * std::numbers::pi));
    theta += d;
  }
  prev = ang;
  const double x = static_cast<double>(n);
  sk += x;
  st += theta;
  skk += x * x;
  skt += x * theta;
  ++n;
}

double RunningSpaceVector::value(double dt_s, double f0_Hz) const {
  if (!(dt_s > 0) || !(f0_Hz > 0)) return kNaN;
  if (n < 3 || static_cast<double>(n - 1) * dt_s < 0.5 / f0_Hz) return kNaN;
  if (!(largest > 0) || !(smallest >= 0.1 * largest)) return kNaN;
  const double m = static_cast<double>(n);
  const double slope = (m * skt - sk * st) / (m * skk - sk * sk);  // [rad per sample]
  return slope / (2.0 * std::numbers::pi * dt_s);
}

double spaceVectorFrequency(const std::array<std::span<const double>, 3>& u, double dt_s,
                            double f0_Hz) {
  const std::size_t n = u[0].size();
  if (u[1].size() != n || u[2].size() != n || !(dt_s > 0) || !(f0_Hz > 0)) return kNaN;
  if (n < 3 || static_cast<double>(n - 1) * dt_s < 0.5 / f0_Hz) return kNaN;
  RunningSpaceVector r;
  for (std::size_t k = 0; k < n; ++k) r.add(u[0][k], u[1][k], u[2][k]);
  return r.value(dt_s, f0_Hz);
}

std::size_t RunningBus::prefixSamples(std::size_t n, double dt_s, double f_min_Hz) {
  if (!(dt_s > 0) || !(f_min_Hz > 0)) return n;
  const double cycle = std::ceil(1.0 / (f_min_Hz * dt_s)) + 2.0;
  return cycle >= static_cast<double>(n) ? n : static_cast<std::size_t>(cycle);
}

void RunningBus::add(double a, double b, double c) {
  sv_.add(a, b, c);
  const std::array<double, 3> v{a, b, c};
  for (std::size_t k = 0; k < 3; ++k) {
    const double s = v[k] * v[k];
    all_[k] += s;
    if (n_ < prefix_)
      squares_[k * prefix_ + n_] = s;
    else
      rest_[k] += s;
  }
  ++n_;
}

BusWindow RunningBus::value(double dt_s, double f_nominal_Hz, double f_min_Hz) const {
  BusWindow out;
  out.f_Hz = sv_.value(dt_s, f_nominal_Hz);
  double f = out.f_Hz;
  if (std::isnan(f) || (f > 0 && f < f_min_Hz)) f = f_nominal_Hz;
  const std::size_t m = lineSpanSamples(n_, dt_s, f);
  const std::size_t cut = n_ - m;  // the samples before the span
  for (std::size_t k = 0; k < 3; ++k) {
    // No samples, or a cut beyond the kept prefix (not reached with prefixSamples, f >= f_min).
    if (n_ == 0 || (m != 0 && cut > prefix_)) {
      out.v_rms_V[k] = kNaN;
    } else if (m == 0 || cut == 0) {  // the whole window: the batch sum itself
      out.v_rms_V[k] = std::sqrt(all_[k] / static_cast<double>(n_));
    } else {
      double s = 0.0;
      const std::size_t kept = std::min(prefix_, n_);
      for (std::size_t i = cut; i < kept; ++i) s += squares_[k * prefix_ + i];
      if (n_ > prefix_) s = cut == prefix_ ? rest_[k] : s + rest_[k];
      out.v_rms_V[k] = std::sqrt(s / static_cast<double>(m));
    }
  }
  return out;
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
  out.f_Hz = spaceVectorFrequency(s.uo, dt_s, f_line_Hz);
  out.i_peak_A = s.i_f[0].empty() ? kNaN : i_peak;
  if (!s.f_outer.empty()) {
    const Nadir n = frequencyNadir(s.f_outer, dt_s);
    out.f_nadir_Hz = n.f_Hz;
    out.f_nadir_t_s = n.t_s;
    out.rocof_Hz_per_s = rocof(s.f_outer, dt_s, s.rocof_window_s);
  }
  return out;
}

SourceRuns::SourceRuns(std::span<const double* const> sources, std::span<const int> keys,
                       const PartOf& owner, int parts) {
  const std::size_t count = sources.size();
  std::vector<int> owners(count, 0);
  if (owner) {
    MG_ASSERT(parts >= 1);
    int next = 0;  // the part the next kAnyPart signal goes to
    for (std::size_t i = 0; i < count; ++i) {
      const int o = owner(sources[i]);
      MG_ASSERT(o == kAnyPart || (o >= 0 && o < parts));
      owners[i] = o == kAnyPart ? std::exchange(next, (next + 1) % parts) : o;
    }
  }
  std::vector<std::size_t> order(count);
  for (std::size_t i = 0; i < count; ++i) order[i] = i;
  // std::less orders any two pointers (the built-in < only those into one array).
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    if (owners[a] != owners[b]) return owners[a] < owners[b];
    if (keys[a] != keys[b]) return keys[a] < keys[b];
    return std::less<const double*>()(sources[a], sources[b]);
  });
  if (owner) {
    owner_first_.assign(static_cast<std::size_t>(parts) + 1, count);
    for (std::size_t s = count; s-- > 0;)
      owner_first_[static_cast<std::size_t>(owners[order[s]])] = s;
    for (std::size_t p = static_cast<std::size_t>(parts); p-- > 0;)
      owner_first_[p] = std::min(owner_first_[p], owner_first_[p + 1]);
  }
  slots_.resize(count);
  sources_.resize(count);
  for (std::size_t s = 0; s < count; ++s) {
    slots_[order[s]] = s;
    sources_[s] = sources[order[s]];
  }
  for (std::size_t s = 0; s < count;) {
    const int key = keys[order[s]];
    std::size_t e = s + 1;
    while (e < count && keys[order[e]] == key && sources_[e] == sources_[e - 1] + 1) ++e;
    if (e - s >= kMinRun) {
      runs_.push_back({sources_[s], s, e - s, key});
    } else if (!runs_.empty() && runs_.back().base == nullptr && runs_.back().key == key &&
               runs_.back().first + runs_.back().count == s) {
      runs_.back().count += e - s;
    } else {
      runs_.push_back({nullptr, s, e - s, key});
    }
    s = e;
  }
}

namespace {

// The sources of a run: read(k) its k-th value, pair(k) the k-th and the next as two lanes.
struct Consecutive {
  const double* base;
  double operator()(std::size_t k) const { return base[k]; }
#if MG_METRICS_SSE2
  __m128d pair(std::size_t k) const { return _mm_loadu_pd(base + k); }
#endif
};
struct Gathered {
  const double* const* p;
  double operator()(std::size_t k) const { return *p[k]; }
#if MG_METRICS_SSE2
  __m128d pair(std::size_t k) const { return _mm_set_pd(*p[k + 1], *p[k]); }
#endif
};

}  // namespace

std::pair<std::size_t, std::size_t> partSlots(std::size_t slots, int part, int parts) {
  const auto p = static_cast<std::size_t>(part), n = static_cast<std::size_t>(parts);
  return {slots * p / n, slots * (p + 1) / n};
}

std::pair<std::size_t, std::size_t> SourceRuns::part(int p, int parts) const {
  if (owner_first_.size() == static_cast<std::size_t>(parts) + 1)
    return {owner_first_[static_cast<std::size_t>(p)],
            owner_first_[static_cast<std::size_t>(p) + 1]};
  return partSlots(size(), p, parts);
}

namespace {

// Calls loop(run, read) for each run, clipped to the slots [lo, hi), read a Consecutive or a
// Gathered.
template <class Loop>
void forRuns(const SourceRuns& runs, std::pair<std::size_t, std::size_t> slots, Loop&& loop) {
  for (const SourceRuns::Run& whole : runs.runs()) {
    const SourceRuns::Run r = SourceRuns::clip(whole, slots.first, slots.second);
    if (r.count == 0) continue;
    if (r.base != nullptr)
      loop(r, Consecutive{r.base});
    else
      loop(r, Gathered{runs.gathered() + r.first});
  }
}

// Two lanes at a time where SSE2 is there, then the scalar form for the rest; the lanes do, per
// element, the scalar form's operations:
//   |v|: andnot of the sign bit, as std::abs;
//   std::max(peak, a) = peak < a ? a : peak = maxpd(a, peak), which gives its second operand
//     when either is NaN; std::min-like `v < low ? v : low` = minpd(v, low), likewise;
//   !(a <= band) = cmpnlepd(a, band), true when unordered.
template <class Read>
void peakLoop(const Read& read, std::size_t count, double* __restrict peak) {
  std::size_t k = 0;
#if MG_METRICS_SSE2
  const __m128d sign = _mm_set1_pd(-0.0);
  for (; k + 2 <= count; k += 2) {
    const __m128d a = _mm_andnot_pd(sign, read.pair(k));
    _mm_storeu_pd(peak + k, _mm_max_pd(a, _mm_loadu_pd(peak + k)));
  }
#endif
  for (; k < count; ++k) peak[k] = std::max(peak[k], std::abs(read(k)));
}

// RunningMinimum::add after the first sample (n > 0).
template <class Read>
void minimumLoop(const Read& read, std::size_t count, double* __restrict low) {
  std::size_t k = 0;
#if MG_METRICS_SSE2
  for (; k + 2 <= count; k += 2)
    _mm_storeu_pd(low + k, _mm_min_pd(read.pair(k), _mm_loadu_pd(low + k)));
#endif
  for (; k < count; ++k) {
    const double v = read(k);
    if (v < low[k]) low[k] = v;
  }
}

template <class Read>
void sumLoop(const Read& read, std::size_t count, double* __restrict sum,
             double* __restrict squares) {
  std::size_t k = 0;
#if MG_METRICS_SSE2
  for (; k + 2 <= count; k += 2) {
    const __m128d v = read.pair(k);
    _mm_storeu_pd(sum + k, _mm_add_pd(_mm_loadu_pd(sum + k), v));
    _mm_storeu_pd(squares + k, _mm_add_pd(_mm_loadu_pd(squares + k), _mm_mul_pd(v, v)));
  }
#endif
  for (; k < count; ++k) {
    const double v = read(k);
    sum[k] += v;
    squares[k] += v * v;
  }
}

struct ErrorSlots {
  double* __restrict peak;
  std::size_t* __restrict settled_from;
  double* __restrict sum;
  double* __restrict squares;
  std::complex<double>* __restrict harmonic;
};

// RunningError's four adds: peak and settle always, sum if kSum, the fundamental (h += v z, the
// complex product of a real and a complex being (v zr, v zi)) if kHarmonic.
template <bool kSum, bool kHarmonic, class Read>
void errorLoop(const Read& read, std::size_t count, double band, std::size_t settle_mark,
               std::complex<double> z, const ErrorSlots& s) {
  std::size_t k = 0;
#if MG_METRICS_SSE2
  const __m128d sign = _mm_set1_pd(-0.0), band2 = _mm_set1_pd(band);
  const __m128d z2 = _mm_set_pd(z.imag(), z.real());
  // std::complex<double> is an array of two doubles, real first ([complex.numbers]).
  double* harmonic = reinterpret_cast<double*>(s.harmonic);
  for (; k + 2 <= count; k += 2) {
    const __m128d v = read.pair(k);
    const __m128d a = _mm_andnot_pd(sign, v);
    _mm_storeu_pd(s.peak + k, _mm_max_pd(a, _mm_loadu_pd(s.peak + k)));
    // Out of the band is rare once settled: a branch, not a blend.
    if (const int out = _mm_movemask_pd(_mm_cmpnle_pd(a, band2)); out != 0) {
      if (out & 1) s.settled_from[k] = settle_mark;
      if (out & 2) s.settled_from[k + 1] = settle_mark;
    }
    if constexpr (kSum) {
      _mm_storeu_pd(s.sum + k, _mm_add_pd(_mm_loadu_pd(s.sum + k), v));
      _mm_storeu_pd(s.squares + k, _mm_add_pd(_mm_loadu_pd(s.squares + k), _mm_mul_pd(v, v)));
    }
    if constexpr (kHarmonic) {
      double* h = harmonic + 2 * k;
      _mm_storeu_pd(h, _mm_add_pd(_mm_loadu_pd(h), _mm_mul_pd(_mm_unpacklo_pd(v, v), z2)));
      _mm_storeu_pd(h + 2, _mm_add_pd(_mm_loadu_pd(h + 2), _mm_mul_pd(_mm_unpackhi_pd(v, v), z2)));
    }
  }
#endif
  for (; k < count; ++k) {
    const double v = read(k);
    s.peak[k] = std::max(s.peak[k], std::abs(v));
    if (!(std::abs(v) <= band)) s.settled_from[k] = settle_mark;
    if constexpr (kSum) {
      s.sum[k] += v;
      s.squares[k] += v * v;
    }
    if constexpr (kHarmonic) s.harmonic[k] += v * z;
  }
}

}  // namespace

int RunningBank::addPeak(const double* p) {
  peak_sources_.push_back(p);
  return static_cast<int>(peak_sources_.size()) - 1;
}

int RunningBank::addMinimum(const double* p) {
  min_sources_.push_back(p);
  return static_cast<int>(min_sources_.size()) - 1;
}

int RunningBank::addSum(const double* p, std::int64_t from) {
  sum_sources_.push_back(p);
  sum_keys_.push_back(static_cast<int>(startFor(from)));
  return static_cast<int>(sum_sources_.size()) - 1;
}

int RunningBank::addError(const double* p, std::int64_t from, double band, bool fundamental,
                          double f_Hz) {
  const ErrorGroup g{startFor(from), fundamental ? phasorFor(from, f_Hz) : kNoPhasor, band};
  // Bands compared by their bits: NaN (no band) is one group too.
  auto same = [&](const ErrorGroup& o) {
    return o.start == g.start && o.phasor == g.phasor &&
           std::bit_cast<std::uint64_t>(o.band) == std::bit_cast<std::uint64_t>(band);
  };
  std::size_t k = 0;
  while (k < error_groups_.size() && !same(error_groups_[k])) ++k;
  if (k == error_groups_.size()) error_groups_.push_back(g);
  error_sources_.push_back(p);
  error_keys_.push_back(static_cast<int>(k));
  return static_cast<int>(error_sources_.size()) - 1;
}

std::size_t RunningBank::startFor(std::int64_t from) {
  std::size_t k = 0;
  while (k < starts_.size() && starts_[k].from != from) ++k;
  if (k == starts_.size()) starts_.push_back({from});
  return k;
}

// The phasor of the fundamental of f_Hz counted from `from`, shared by the signals that need it.
std::size_t RunningBank::phasorFor(std::int64_t from, double f_Hz) {
  std::size_t k = 0;
  while (k < phasors_.size() && !(phasors_[k].from == from && phasors_[k].f_Hz == f_Hz)) ++k;
  if (k == phasors_.size()) phasors_.push_back({from, f_Hz, Phasor(dt_, f_Hz, 1)});
  return k;
}

void RunningBank::reserve(const PartOf& owner, int parts) {
  const std::vector<int> none_p(peak_sources_.size(), 0), none_m(min_sources_.size(), 0);
  peaks_ = SourceRuns(peak_sources_, none_p, owner, parts);
  minima_ = SourceRuns(min_sources_, none_m, owner, parts);
  sums_ = SourceRuns(sum_sources_, sum_keys_, owner, parts);
  errors_ = SourceRuns(error_sources_, error_keys_, owner, parts);
  // The initial values of the running forms.
  peak_.assign(peaks_.size(), 0.0);
  low_.assign(minima_.size(), kNaN);
  sum_.assign(sums_.size(), 0.0);
  squares_.assign(sums_.size(), 0.0);
  error_peak_.assign(errors_.size(), 0.0);
  error_sum_.assign(errors_.size(), 0.0);
  error_squares_.assign(errors_.size(), 0.0);
  settled_from_.assign(errors_.size(), 0);
  harmonic_.assign(errors_.size(), 0.0);
}

// Each loop is its running form's add() on the run's slots.
void RunningBank::samplePart(std::int64_t j, int part, int parts) {
  forRuns(peaks_, peaks_.part(part, parts), [&](const SourceRuns::Run& r, const auto& read) {
    peakLoop(read, r.count, peak_.data() + r.first);
  });
  forRuns(minima_, minima_.part(part, parts), [&](const SourceRuns::Run& r, const auto& read) {
    if (n_ == 0) {  // RunningMinimum's n == 0: the first sample, whatever it is
      for (std::size_t k = 0; k < r.count; ++k) low_[r.first + k] = read(k);
    } else {
      minimumLoop(read, r.count, low_.data() + r.first);
    }
  });
  forRuns(sums_, sums_.part(part, parts), [&](const SourceRuns::Run& r, const auto& read) {
    if (j >= starts_[static_cast<std::size_t>(r.key)].from)
      sumLoop(read, r.count, sum_.data() + r.first, squares_.data() + r.first);
  });
  const std::size_t settle_mark = n_ + 1;  // RunningSettle's n + 1, n the samples before this one
  forRuns(errors_, errors_.part(part, parts), [&](const SourceRuns::Run& r, const auto& read) {
    const ErrorGroup& g = error_groups_[static_cast<std::size_t>(r.key)];
    const ErrorSlots s{error_peak_.data() + r.first, settled_from_.data() + r.first,
                       error_sum_.data() + r.first, error_squares_.data() + r.first,
                       harmonic_.data() + r.first};
    if (j < starts_[g.start].from)
      errorLoop<false, false>(read, r.count, g.band, settle_mark, {}, s);
    else if (g.phasor == kNoPhasor)
      errorLoop<true, false>(read, r.count, g.band, settle_mark, {}, s);
    else
      errorLoop<true, true>(read, r.count, g.band, settle_mark, phasors_[g.phasor].phasor.z(), s);
  });
}

void RunningBank::endSample(std::int64_t j) {
  ++n_;
  for (Start& s : starts_)
    if (j >= s.from) ++s.n;
  for (PhasorAt& p : phasors_)
    if (j >= p.from) p.phasor.advance();
}

RunningPeak RunningBank::peak(int i) const { return {peak_[peaks_.slot(i)], n_}; }

RunningMinimum RunningBank::minimum(int i) const { return {low_[minima_.slot(i)], n_}; }

RunningSum RunningBank::sum(int i) const {
  const std::size_t s = sums_.slot(i);
  return {sum_[s], squares_[s], starts_[static_cast<std::size_t>(sum_keys_[i])].n};
}

RunningError RunningBank::error(int i) const {
  const std::size_t s = errors_.slot(i);
  const ErrorGroup& g = error_groups_[static_cast<std::size_t>(error_keys_[i])];
  const std::size_t n_from = starts_[g.start].n;
  RunningError e;
  e.peak = {error_peak_[s], n_};
  e.settle.band = g.band;
  e.settle.n = n_;
  e.settle.settled_from = settled_from_[s];
  e.sum = {error_sum_[s], error_squares_[s], n_from};
  e.fundamental = {harmonic_[s], g.phasor == kNoPhasor ? 0 : n_from};
  return e;
}

}  // namespace mg::cases::metrics

namespace mg::cases::metrics {

std::complex<double> fundamentalPhasor(std::span<const double> x, double dt_s, double f_Hz) {
  if (x.empty() || !(dt_s > 0) || !(f_Hz > 0)) return {kNaN, kNaN};
  const double w = 2.0 * std::numbers::pi * f_Hz * dt_s;
  return std::numbers::sqrt2 * rotatingSum(x, w) / static_cast<double>(x.size());
}

Sequence sequenceComponents(const std::array<std::complex<double>, 3>& abc) {
  const std::complex<double> a = std::polar(1.0, 2.0 * std::numbers::pi / 3.0), a2 = a * a;
  Sequence s;
  s.zero = (abc[0] + abc[1] + abc[2]) / 3.0;
  s.positive = (abc[0] + a * abc[1] + a2 * abc[2]) / 3.0;
  s.negative = (abc[0] + a2 * abc[1] + a * abc[2]) / 3.0;
  return s;
}

double dcOffsetPeak(std::span<const double> x, double dt_s, double f_Hz) {
  if (!(dt_s > 0) || !(f_Hz > 0)) return kNaN;
  const auto n = static_cast<std::size_t>(std::llround(1.0 / (f_Hz * dt_s)));
  if (n == 0 || x.size() < n) return kNaN;
  // The moving sum, recomputed from scratch every n samples so rounding never accumulates.
  double sum = 0.0;
  for (std::size_t k = 0; k < n; ++k) sum += x[k];
  double best = std::abs(sum);
  for (std::size_t k = n; k < x.size(); ++k) {
    if ((k - n + 1) % n == 0) {
      sum = 0.0;
      for (std::size_t i = k + 1 - n; i <= k; ++i) sum += x[i];
    } else {
      sum += x[k] - x[k - n];
    }
    best = std::max(best, std::abs(sum));
  }
  return best / static_cast<double>(n);
}

double angleDeg(std::complex<double> x) {
  if (!(std::abs(x) > 0)) return kNaN;
  return std::arg(x) * 180.0 / std::numbers::pi;
}

double spanFrequency(double f_Hz, double f_nominal_Hz) {
  return std::isnan(f_Hz) || f_Hz < 0.5 * f_nominal_Hz ? f_nominal_Hz : f_Hz;
}

std::array<double, 2> branchPower(const std::array<std::span<const double>, 3>& v,
                                  const std::array<std::span<const double>, 3>& i, double dt_s,
                                  double f_Hz) {
  const std::size_t n = std::min(v[0].size(), i[0].size());
  if (n == 0) return {kNaN, kNaN};
  double p = 0.0;
  for (std::size_t k = 0; k < n; ++k)
    p += v[0][k] * i[0][k] + v[1][k] * i[1][k] + v[2][k] * i[2][k];
  double q = 0.0;
  for (int k = 0; k < 3; ++k)
    q += std::imag(fundamentalPhasor(v[k].first(n), dt_s, f_Hz) *
                   std::conj(fundamentalPhasor(i[k].first(n), dt_s, f_Hz)));
  return {p / static_cast<double>(n), q};
}

namespace {

std::array<std::span<const double>, 3> lineSpans(const std::array<std::span<const double>, 3>& x,
                                                 double dt_s, double f_Hz) {
  std::array<std::span<const double>, 3> out;
  for (int k = 0; k < 3; ++k) {
    const auto s = lineSpan(x[k], dt_s, f_Hz);
    out[k] = s.empty() ? x[k] : s;
  }
  return out;
}

Sequence sequenceOver(const std::array<std::span<const double>, 3>& x, double dt_s, double f_Hz) {
  std::array<std::complex<double>, 3> abc;
  for (int k = 0; k < 3; ++k) abc[k] = fundamentalPhasor(x[k], dt_s, f_Hz);
  return sequenceComponents(abc);
}

}  // namespace

BranchWindow branchWindow(const BranchSamples& s, double dt_s, double f_nominal_Hz) {
  BranchWindow out;
  if (s.i[0].empty()) return out;
  out.f_Hz = spanFrequency(spaceVectorFrequency(s.v_from, dt_s, f_nominal_Hz), f_nominal_Hz);
  const auto i_span = lineSpans(s.i, dt_s, out.f_Hz);
  for (int k = 0; k < 3; ++k) {
    out.i_rms_A[k] = rms(i_span[k]);
    out.i_peak_A[k] = peakAbs(s.i[k]);
    const std::size_t from = std::min(s.dc_from, s.i[k].size());
    out.dc_offset_A[k] = dcOffsetPeak(s.i[k].subspan(from), dt_s, out.f_Hz);
  }
  // A phasor needs whole cycles: none under one.
  if (lineSpanSamples(s.i[0].size(), dt_s, out.f_Hz) > 0)
    out.sequence = sequenceOver(i_span, dt_s, out.f_Hz);
  const auto p_from = branchPower(lineSpans(s.v_from, dt_s, out.f_Hz), i_span, dt_s, out.f_Hz);
  out.p_from_W = p_from[0];
  out.q_from_var = p_from[1];
  const bool own_to = !s.i_to[0].empty();
  const auto i_to_span = own_to ? lineSpans(s.i_to, dt_s, out.f_Hz) : i_span;
  if (own_to) {
    for (int k = 0; k < 3; ++k) out.i_to_rms_A[k] = rms(i_to_span[k]);
    if (lineSpanSamples(s.i_to[0].size(), dt_s, out.f_Hz) > 0)
      out.sequence_to = sequenceOver(i_to_span, dt_s, out.f_Hz);
  }
  if (!s.v_to[0].empty()) {
    const auto p_to = branchPower(lineSpans(s.v_to, dt_s, out.f_Hz), i_to_span, dt_s, out.f_Hz);
    out.p_to_W = p_to[0];
    out.q_to_var = p_to[1];
  }
  return out;
}

std::array<std::array<double, 3>, 2> phasePowers(const BranchSamples& s, double dt_s, double f_Hz) {
  std::array<std::array<double, 3>, 2> out{{{kNaN, kNaN, kNaN}, {kNaN, kNaN, kNaN}}};
  if (s.i[0].empty() || s.v_from[0].empty() || std::isnan(f_Hz)) return out;
  if (lineSpanSamples(s.i[0].size(), dt_s, f_Hz) == 0) return out;
  const auto v = lineSpans(s.v_from, dt_s, f_Hz);
  const auto i = lineSpans(s.i, dt_s, f_Hz);
  for (int k = 0; k < 3; ++k) {
    const std::size_t n = std::min(v[k].size(), i[k].size());
    double p = 0.0;
    for (std::size_t j = 0; j < n; ++j) p += v[k][j] * i[k][j];
    out[0][k] = p / static_cast<double>(n);
    out[1][k] = std::imag(fundamentalPhasor(v[k].first(n), dt_s, f_Hz) *
                          std::conj(fundamentalPhasor(i[k].first(n), dt_s, f_Hz)));
  }
  return out;
}

BusSequence busSequence(const std::array<std::span<const double>, 3>& v, double dt_s,
                        double f_nominal_Hz) {
  BusSequence out;
  if (v[0].empty()) return out;
  out.f_Hz = spanFrequency(spaceVectorFrequency(v, dt_s, f_nominal_Hz), f_nominal_Hz);
  if (lineSpanSamples(v[0].size(), dt_s, out.f_Hz) == 0) return out;
  out.v = sequenceOver(lineSpans(v, dt_s, out.f_Hz), dt_s, out.f_Hz);
  const double v1 = std::abs(out.v.positive);
  out.unbalance = v1 > 0 ? std::abs(out.v.negative) / v1 : kNaN;
  return out;
}

}  // namespace mg::cases::metrics
