// Metrics over a window of samples taken every dt (t_k = t_start + k dt), as pure functions so
// each is tested against a signal with a known answer. A metric that has no value (a window
// shorter than one cycle, a band never reached) is NaN, written as null in summary.json.
//
// Definitions (summary.json):
//   rms, peak: over the samples given. The window metrics below use, for rms, DFT and THD, the
//     "line span": the largest whole number of line cycles ending at t1 (the last samples).
//   harmonicAmplitude(h): |(2/M) sum_k x_k exp(-j 2 pi h f t_k)|, the peak amplitude of
//     harmonic h over M samples (exact for a whole number of cycles).
//   thdPercent: 100 sqrt(sum_{h=2..50} A_h^2) / A_1, harmonics above Nyquist left out.
//   settleTime: time from the first sample until |e| stays within the band for the rest of the
//     samples (0: always within; NaN: outside at the last sample).
//   f_Hz of an inverter: spaceVectorFrequency of u_o (all three phases); of a bus, that of its
//     voltages, whose whole cycles then make the bus's line span (the nominal's where f_Hz is
//     null or below f_nominal / 2; streamed by RunningBus).
//   spaceVectorFrequency: the least-squares slope / 2 pi of the unwrapped angle of the space
//     vector u_alpha + j u_beta (Clarke: (2 u_a - u_b - u_c) / 3, (u_b - u_c) / sqrt 3) over the
//     window. Exact (to rounding, tested to 1e-9 Hz) for a balanced sinusoid of any frequency
//     in any window of at least half a cycle. A negative-sequence share k (unbalance) adds a
//     ripple k sin(2 w t + phi) to the angle, whose least-squares slope error is at most
//     6 k / (pi 2 w T^2) Hz over T s (0.8 mHz for k = 1 % over 0.2 s at 50 Hz, 12 mHz over
//     50 ms); harmonics likewise, at their own frequencies. NaN (null) under half a nominal cycle,
//     or when |u| falls below 10 % of its largest value in the window (the angle is undefined: a
//     collapsed voltage).
//   Faults and branches (branchWindow), bus sequence voltages (busSequence): the rms phasors of the
//     DFT at the measured f over the line span, their sequence components (sequenceComponents),
//     angles referred to cos(2 pi f (t - t_s)) at the span's first sample t_s; the dc offset as
//     the peak of the moving one-cycle mean from the application (dcOffsetPeak). Definitions and
//     limits below.
//   zeroCrossingFrequency: (upward zero crossings - 1) / (time between the first and the last),
//     crossings linearly interpolated, re-armed only after the signal falls below -half its
//     peak, so switching ripple around zero does not count twice.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <complex>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <limits>
#include <numbers>
#include <span>
#include <utility>
#include <vector>

namespace mg::cases::metrics {

inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

double rms(std::span<const double> x);
double peakAbs(std::span<const double> x);
double minimum(std::span<const double> x);
double mean(std::span<const double> x);

// Number of samples (at most n) in the largest whole number of cycles of f_Hz; 0 if n samples
// span less than one cycle. n samples span (n - 1) dt.
std::size_t lineSpanSamples(std::size_t n, double dt_s, double f_Hz);
// The last lineSpanSamples of x.
std::span<const double> lineSpan(std::span<const double> x, double dt_s, double f_Hz);

double harmonicAmplitude(std::span<const double> x, double dt_s, double f_Hz, int harmonic);
double thdPercent(std::span<const double> x, double dt_s, double f_Hz, int max_harmonic = 50);
double settleTime(std::span<const double> e, double dt_s, double band);
double zeroCrossingFrequency(std::span<const double> x, double dt_s);
// Frequency near f0_Hz from the drift of the fundamental's phase: the phase of the DFT at f0 over
// each whole cycle of the line span, unwrapped, fitted by a straight line, f = f0 + slope / 2 pi.
// Switching ripple barely moves it (each cycle's DFT filters it). Needs two cycles (else NaN);
// valid for |f - f0| < f0 / 2.
double fundamentalFrequency(std::span<const double> x, double dt_s, double f0_Hz);
// The frequency of a three-phase set from its space vector's angle (definition above); f0_Hz
// the nominal frequency (only for the shortest window).
double spaceVectorFrequency(const std::array<std::span<const double>, 3>& u, double dt_s,
                            double f0_Hz);

// Frequency events of a frequency signal f (an outer loop's f, held between its samples):
//   nadir: the smallest f in the window and when (from the first sample);
//   rocof: the largest |f(t) - f(t - T)| / T over the window, T = rocof_window_s (a sliding
//     difference, the mean df/dt over T: the slope of a T-long moving average); NaN if the window
//     is shorter than T or T <= 0.
struct Nadir {
  double f_Hz = kNaN;
  double t_s = kNaN;  // after the first sample
};
Nadir frequencyNadir(std::span<const double> f, double dt_s);
double rocof(std::span<const double> f, double dt_s, double rocof_window_s);

// Sharing error of units of ratings S_k delivering P_k: (max_k P_k/S_k - min_k P_k/S_k) /
// (sum P / sum S); NaN for fewer than two units or no power. For two units it is
// |P1/S1 - P2/S2| / ((P1 + P2)/(S1 + S2)).
double sharingError(std::span<const double> p, std::span<const double> s_rated);

// Running forms, fed one sample at a time: each gives, bit for bit, what the function above gives
// on the same samples (the same operations in the same order), without keeping the samples.
struct RunningPeak {  // peakAbs
  double peak = 0.0;
  std::size_t n = 0;
  void add(double v) {
    peak = std::max(peak, std::abs(v));
    ++n;
  }
  double value() const { return n > 0 ? peak : kNaN; }
};
struct RunningMinimum {  // minimum
  double low = kNaN;
  std::size_t n = 0;
  void add(double v) {
    if (n == 0 || v < low) low = v;
    ++n;
  }
  double value() const { return n > 0 ? low : kNaN; }
};
struct RunningSum {  // mean (sum), rms (sum of squares)
  double sum = 0.0, squares = 0.0;
  std::size_t n = 0;
  void add(double v) {
    sum += v;
    squares += v * v;
    ++n;
  }
  double mean() const { return n > 0 ? sum / static_cast<double>(n) : kNaN; }
  double rms() const { return n > 0 ? std::sqrt(squares / static_cast<double>(n)) : kNaN; }
};
// The rotating phasor z_k of harmonicAmplitude, k = 0, 1, ...; shared by every signal sampled
// at the same instants.
class Phasor {
 public:
  Phasor(double dt_s, double f_Hz, int harmonic)
      : w_(2.0 * std::numbers::pi * f_Hz * harmonic * dt_s), step_(std::cos(w_), -std::sin(w_)) {
    z_ = std::polar(1.0, -w_ * 0.0);
  }
  const std::complex<double>& z() const { return z_; }
  void advance() {
    z_ *= step_;
    if ((++k_ & 1023u) == 0) z_ = std::polar(1.0, -w_ * static_cast<double>(k_));
  }

 private:
  double w_;
  std::complex<double> step_, z_;
  std::size_t k_ = 0;
};
struct RunningHarmonic {  // harmonicAmplitude, with the Phasor of its harmonic at each sample
  std::complex<double> sum = 0.0;
  std::size_t n = 0;
  void add(double v, const std::complex<double>& z) {
    sum += v * z;
    ++n;
  }
  double amplitude() const { return n > 0 ? 2.0 * std::abs(sum) / static_cast<double>(n) : kNaN; }
};
struct RunningSettle {  // settleTime
  double band = 0.0;
  std::size_t n = 0, settled_from = 0;  // index of the first sample of the final run in the band
  void add(double v) {
    if (!(std::abs(v) <= band)) settled_from = n + 1;
    ++n;
  }
  double value(double dt_s) const {
    if (n == 0 || !(band > 0) || settled_from == n) return kNaN;
    return static_cast<double>(settled_from) * dt_s;
  }
};

// The four running forms of an error signal over a window: peak and settle over all of it, sum
// (rms) and fundamental from the line span on (n == 0: no fundamental, NaN).
struct RunningError {
  RunningPeak peak;
  RunningSettle settle;
  RunningSum sum;
  RunningHarmonic fundamental;
};

// Which part of `parts` samples the signal at p (the thread that writes it: Tap::setOwners), or
// kAnyPart: any part may (nothing writes it while the parts run).
using PartOf = std::function<int(const double* p)>;
inline constexpr int kAnyPart = -1;

// Signals read through pointers, grouped once into runs: at least kMinRun sources with the same
// key that are consecutive doubles (p[k + 1] == p[k] + 1) make a run read through one base
// pointer; the others are gathered through their pointers. A signal's slot is its position in
// the runs (ordered by key, then address): where its state lives in a structure of arrays.
// Given owners (each signal's part of `parts`, PartOf), the slots are ordered by owner first, so
// that part p's signals are the slots part(p, parts); the kAnyPart ones are dealt to the parts in
// turn.
class SourceRuns {
 public:
  static constexpr std::size_t kMinRun = 4;
  struct Run {
    const double* base;        // the sources are base[0 .. count); null: gathered()[first ..]
    std::size_t first, count;  // slots
    int key;
  };
  SourceRuns() = default;
  // keys.size() == sources.size(); signal i is sources[i].
  SourceRuns(std::span<const double* const> sources, std::span<const int> keys,
             const PartOf& owner = {}, int parts = 1);
  std::size_t size() const { return sources_.size(); }
  // The slots of part p of `parts`: by owner where the runs were built with owners for `parts`
  // parts, else an equal share (partSlots).
  std::pair<std::size_t, std::size_t> part(int p, int parts) const;
  std::size_t slot(int i) const { return slots_[static_cast<std::size_t>(i)]; }
  const std::vector<Run>& runs() const { return runs_; }
  const double* const* gathered() const { return sources_.data(); }  // by slot
  // Run r cut to the slots [lo, hi): first, count and base moved together (count 0: none there).
  static Run clip(const Run& r, std::size_t lo, std::size_t hi) {
    const std::size_t end = r.first + r.count;
    const std::size_t b = std::clamp(lo, r.first, end), e = std::clamp(hi, b, end);
    return {r.base != nullptr ? r.base + (b - r.first) : nullptr, b, e - b, r.key};
  }

 private:
  std::vector<std::size_t> slots_;      // by signal
  std::vector<const double*> sources_;  // by slot
  std::vector<Run> runs_;
  std::vector<std::size_t> owner_first_;  // with owners: part p's slots from [p] to [p + 1]
};

// Part `part` of `parts` of `slots` slots: [slots part / parts, slots (part + 1) / parts).
std::pair<std::size_t, std::size_t> partSlots(std::size_t slots, int part, int parts);

// The running forms above for many signals sampled at the same instants, sample() once per
// instant j = 0, 1, ... of the window: per signal the same operations in the same order as its
// running form (so, bit for bit, the same values), with the state as structure of arrays, one
// count per start (`from`), and a step a few flat loops over the runs of SourceRuns. A reduction
// with a `from` takes the samples j >= from. add*() before reserve(); sample() never allocates.
class RunningBank {
 public:
  void setDt(double dt_s) { dt_ = dt_s; }
  int addPeak(const double* p);
  int addMinimum(const double* p);
  int addSum(const double* p, std::int64_t from);
  // Peak and settle (band) over all samples, sum and, if `fundamental`, the fundamental of f_Hz
  // from `from` on.
  int addError(const double* p, std::int64_t from, double band, bool fundamental, double f_Hz);
  // With `owner` (SourceRuns), samplePart(j, p, parts) takes the signals of owner p.
  void reserve(const PartOf& owner = {}, int parts = 1);
  void sample(std::int64_t j) {
    samplePart(j, 0, 1);
    endSample(j);
  }
  // sample(j) split for threads: samplePart(j, part, parts) for every part in [0, parts) (any
  // order, concurrently: part p writes only its share of each kind's slots, SourceRuns::part),
  // then endSample(j) once (the counts). The same bits for any `parts`: each
  // slot gets the same operations.
  void samplePart(std::int64_t j, int part, int parts);
  void endSample(std::int64_t j);
  std::size_t signals() const {
    return peaks_.size() + minima_.size() + sums_.size() + errors_.size();
  }

  RunningPeak peak(int i) const;
  RunningMinimum minimum(int i) const;
  RunningSum sum(int i) const;
  RunningError error(int i) const;

 private:
  static constexpr std::size_t kNoPhasor = ~std::size_t{0};
  struct Start {
    std::int64_t from;
    std::size_t n = 0;  // samples taken from `from` on
  };
  struct PhasorAt {
    std::int64_t from;
    double f_Hz;
    Phasor phasor;
  };
  struct ErrorGroup {           // the key of an error's run
    std::size_t start, phasor;  // kNoPhasor: no fundamental
    double band;
  };
  std::size_t startFor(std::int64_t from);
  std::size_t phasorFor(std::int64_t from, double f_Hz);

  double dt_ = 0.0;
  std::size_t n_ = 0;  // samples taken
  std::vector<Start> starts_;
  std::vector<PhasorAt> phasors_;
  std::vector<ErrorGroup> error_groups_;
  // As added: sources and keys (sums: start; errors: group); grouped by reserve().
  std::vector<const double*> peak_sources_, min_sources_, sum_sources_, error_sources_;
  std::vector<int> sum_keys_, error_keys_;
  SourceRuns peaks_, minima_, sums_, errors_;
  // By slot.
  std::vector<double> peak_, low_, sum_, squares_;
  std::vector<double> error_peak_, error_sum_, error_squares_;
  std::vector<std::size_t> settled_from_;
  std::vector<std::complex<double>> harmonic_;
};

// One window of one bus.
struct BusWindow {
  std::array<double, 3> v_rms_V{}, v_peak_V{};
  double f_Hz = kNaN;  // RunningBus only
};
BusWindow busWindow(const std::array<std::span<const double>, 3>& v, double dt_s, double f_Hz);

// Phasors and sequence components (faults, branches, bus unbalance).
//   fundamentalPhasor: the rms phasor X of the component sqrt2 |X| cos(2 pi f (t - t_first) +
//     arg X) of x: (sqrt2 / M) sum_k x_k exp(-j 2 pi f k dt) over its M samples. Exact for a
//     whole number of cycles of f (lineSpan); the angle is referred to cos at the first sample.
//   sequenceComponents: Fortescue, a = exp(j 2 pi / 3): X0 = (Xa + Xb + Xc) / 3,
//     X1 = (Xa + a Xb + a^2 Xc) / 3, X2 = (Xa + a^2 Xb + a Xc) / 3 (phase a's sequence phasors;
//     a balanced positive-sequence set Xa, a^2 Xa, a Xa gives X1 = Xa, X0 = X2 = 0).
//   dcOffsetPeak: the dc offset as the moving mean of x over one cycle of f (N = round(1 / (f dt))
//     samples), the largest |mean| over every N-sample run of x (NaN if x is shorter than N). A
//     whole-cycle mean removes the fundamental and, over an exact N, every harmonic of it, and
//     leaves the mean of the decaying term: for A exp(-t / tau) from the first sample it is
//     A (1 / N) sum_{k<N} exp(-k dt / tau), which is A (tau / T)(1 - exp(-T / tau)) (T = N dt)
//     in the limit dt -> 0, i.e. the value of the offset near the cycle's middle, not at its start
//     (0.82 A for X/R = 5 at 50 Hz: tau = 15.9 ms, T = 20 ms). A frequency other than f leaves a
//     ripple of the fundamental of at most |X| sqrt2 |f_x - f| / f in the mean; a window that
//     starts before the offset appears (an application inside it) mixes the cycles before it in,
//     which is why the windows' metric counts from the application (cases/README.md).
std::complex<double> fundamentalPhasor(std::span<const double> x, double dt_s, double f_Hz);
struct Sequence {
  std::complex<double> zero, positive, negative;
};
Sequence sequenceComponents(const std::array<std::complex<double>, 3>& abc);
double dcOffsetPeak(std::span<const double> x, double dt_s, double f_Hz);
// Degrees of a phasor's angle, NaN for a zero or NaN phasor.
double angleDeg(std::complex<double> x);

// One window of a branch (a line, a breaker, a source or a fault) from the series its window keeps:
// its phase currents i and its end buses' voltages (v_from; v_to only for a line, else empty).
//   f_Hz: spaceVectorFrequency of v_from (the nominal where that is NaN or below f_nominal / 2,
//     e.g. a bolted fault at the bus); its whole cycles ending at the window's end make the line
//     span of rms, phasors, P and Q.
//   i_rms_A: rms of each phase current over the line span; i_peak_A: largest |i| of each phase
//     over the window; dc_offset_A: dcOffsetPeak of each phase from sample `dc_from` on.
//   sequence (i0, i1, i2): sequenceComponents of the phase currents' fundamentalPhasor over the
//   line
//     span at f_Hz, angles referred to cos(2 pi f_Hz (t - t_s)), t_s the span's first sample (the
//     same reference as the from-bus's own sequence voltages, BusSequence, when its f and span are
//     the same: angle(I1) - angle(V1) is then the angle by which the current lags).
//   p_from_W, q_from_var (p_to_W, q_to_var) at the from (to) end, i counted from the from bus
//     towards the to bus (for a line, its series current: the shunt capacitance's charging current
//     is not in it), over the line span: P the mean of the instantaneous p = v . i; Q the
//     fundamental reactive power of the three phases, Im(Va Ia* + Vb Ib* + Vc Ic*) = 3 Im(V0 I0* +
//     V1 I1* + V2 I2*) of their fundamentalPhasors. (The inverters' q = (v_bc i_a + v_ca i_b +
//     v_ab i_c) / sqrt3 counts V2 I2* with the opposite sign and V0 I0* not at all: the two agree
//     for a balanced set, not in a fault.)
struct BranchSamples {
  std::array<std::span<const double>, 3> i, v_from, v_to;
  // The current at the to end where it is not i (a transformer's winding-2 line currents into the
  // to bus); empty: i. Its rms and sequence then go to i_to_rms_A and sequence_to, and p_to_W,
  // q_to_var use it.
  std::array<std::span<const double>, 3> i_to;
  std::size_t dc_from = 0;  // the sample the dc offset counts from
};
struct BranchWindow {
  double f_Hz = kNaN;
  std::array<double, 3> i_rms_A{kNaN, kNaN, kNaN}, i_peak_A{kNaN, kNaN, kNaN},
      dc_offset_A{kNaN, kNaN, kNaN};
  Sequence sequence{{kNaN, kNaN}, {kNaN, kNaN}, {kNaN, kNaN}};
  double p_from_W = kNaN, q_from_var = kNaN, p_to_W = kNaN, q_to_var = kNaN;
  std::array<double, 3> i_to_rms_A{kNaN, kNaN, kNaN};  // with BranchSamples::i_to only
  Sequence sequence_to{{kNaN, kNaN}, {kNaN, kNaN}, {kNaN, kNaN}};
};
BranchWindow branchWindow(const BranchSamples& s, double dt_s, double f_nominal_Hz);
// Per phase k, at the from end: {P_k, Q_k}, P_k the mean of v_k i_k and Q_k = Im(V_k conj I_k) of
// their fundamentalPhasors over the line span of f_Hz (what branchPower sums over the phases);
// NaN where there is no whole cycle.
std::array<std::array<double, 3>, 2> phasePowers(const BranchSamples& s, double dt_s, double f_Hz);
// P and Q (as above) of voltages v and currents i over their samples (whole cycles of f_Hz), {NaN,
// NaN} if empty.
std::array<double, 2> branchPower(const std::array<std::span<const double>, 3>& v,
                                  const std::array<std::span<const double>, 3>& i, double dt_s,
                                  double f_Hz);

// The sequence voltages of a bus over its line span (f_Hz and span as BusWindow's: the bus's
// measured frequency, the nominal's where it is NaN or below f_nominal / 2): the rms phasors V0,
// V1, V2 (angles referred to cos at the span's first sample) and the unbalance |V2| / |V1|.
struct BusSequence {
  double f_Hz = kNaN;
  Sequence v{{kNaN, kNaN}, {kNaN, kNaN}, {kNaN, kNaN}};
  double unbalance = kNaN;
};
BusSequence busSequence(const std::array<std::span<const double>, 3>& v, double dt_s,
                        double f_nominal_Hz);
// The frequency the line span of a bus's (or a branch's from-bus's) window is measured at: f_Hz
// unless NaN or below f_nominal / 2, else the nominal.
double spanFrequency(double f_Hz, double f_nominal_Hz);

// spaceVectorFrequency fed one sample (u_a, u_b, u_c) at a time: the same operations in the same
// order, so value() is, bit for bit, what spaceVectorFrequency gives on the same samples.
struct RunningSpaceVector {
  double largest = 0.0, smallest = std::numeric_limits<double>::infinity();
  double prev = 0.0, theta = 0.0, sk = 0.0, st = 0.0, skk = 0.0, skt = 0.0;
  std::size_t n = 0;
  void add(double a, double b, double c);
  double value(double dt_s, double f0_Hz) const;
};

// A bus's window streamed, O(one cycle) memory: f_Hz = spaceVectorFrequency of its voltages, and
// each phase's rms over the whole cycles of f_Hz ending at the last sample (busWindow with that
// f; the nominal where f_Hz is NaN or, the span's cut then lying past the samples kept, below
// f_min_Hz). The span is the window less its first c samples, c < 1 / (f dt) + 2, so only the
// squares of the first `prefix` samples are kept (prefixSamples); the rest are summed as they
// come. The span's sum is then (sum of the kept squares from c on, in order) + (the running sum
// from the prefix on): the batch sum reassociated once, equal to it within the rounding of the
// sums themselves (no cancellation); bit for bit when c is 0 or the prefix. v_peak_V is not
// computed here (the tap's peak reductions). reserve() allocates; add() never does.
class RunningBus {
 public:
  // The squares kept for a window of n samples: min(n, ceil(1 / (f_min dt)) + 2).
  static std::size_t prefixSamples(std::size_t n, double dt_s, double f_min_Hz);
  void reserve(std::size_t prefix) {
    prefix_ = prefix;
    squares_.assign(3 * prefix, 0.0);
  }
  std::size_t prefix() const { return prefix_; }
  void add(double a, double b, double c);
  BusWindow value(double dt_s, double f_nominal_Hz, double f_min_Hz) const;

 private:
  RunningSpaceVector sv_;
  std::array<double, 3> all_{}, rest_{};  // squares from sample 0 on, from the prefix on
  std::vector<double> squares_;           // [phase][sample], the first prefix_ samples
  std::size_t prefix_ = 0, n_ = 0;
};

// One window of one inverter.
struct InverterPhaseWindow {
  double e_rms_V = kNaN, e_peak_V = kNaN, e_line_V = kNaN, thd_pct = kNaN, fsw_Hz = kNaN;
  double precision_margin_min_V = kNaN, settle_s = kNaN;
};
struct InverterWindow {
  std::array<InverterPhaseWindow, 3> phases;
  double p_W = kNaN, q_var = kNaN, f_Hz = kNaN, i_peak_A = kNaN;
  // From the outer loop's f (NaN without an outer loop).
  double f_nadir_Hz = kNaN, f_nadir_t_s = kNaN, rocof_Hz_per_s = kNaN;
};
struct InverterSamples {
  std::array<std::span<const double>, 3> uo, e, i_f, margin;
  std::span<const double> p, q;
  std::array<std::int64_t, 3> transitions{};  // bridge transitions within the window
  std::span<const double> f_outer;            // the outer loop's f [Hz]; empty: no outer loop
  double rocof_window_s = 0.1;
};
// band_V <= 0 or NaN: no band, settle_s is NaN. f_line_Hz: the inverter's nominal frequency.
InverterWindow inverterWindow(const InverterSamples& s, double dt_s, double window_s,
                              double f_line_Hz, double band_V);

}  // namespace mg::cases::metrics
