#include "cases/build.h"

#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <climits>
#include <csignal>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <map>
#include <new>
#include <numbers>
#include <set>
#include <span>
#include <utility>

#include "cases/inverter_params.h"
#include "cases/metrics.h"
#include "cases/outer_loop_params.h"
#include "cases/outputs.h"
#include "core/error.h"
#include "core/recorder.h"
#include "inverters/inverter_bank.h"
#include "network/network.h"
#include "network/solver.h"
#include "sync/inverter_bank_target.h"
#include "sync/outer_loops.h"

namespace mg::cases {

namespace fs = std::filesystem;

namespace {

constexpr double kRadPerDeg = std::numbers::pi / 180.0;
// Above this the metric windows' in-memory samples would be a risk to the machine.
constexpr double kMaxMetricBytes = 4.0 * 1024 * 1024 * 1024;
// Reserved for summary.json when a run starts (outputs.h, reserveTextFile): the whole summary of
// a case of a few dozen inverters and windows; a larger one falls back to its short form on a
// full disk.
constexpr std::size_t kSummaryReserveBytes = 64 * 1024;
// The longest path of a plot inside an output folder: "plots/<element>_<quantity>.png" with
// names of at most 64 characters, and the files beside it.
constexpr std::size_t kLongestPlotPath = 160;
// Inverter states are checked against the divergence guard every this many steps (build.h).
constexpr std::int64_t kStateCheckSteps = 16;

// A recorded signal: waveforms.csv column and where its value lives.
struct Channel {
  std::string column;  // <element>_<quantity>_<phase>_<unit>
  const double* source = nullptr;
  std::string element, quantity, phase, unit;
  std::string group;  // plot: one PNG per probe group
};

// One window [n0, n1] (steps): the series the metrics need whole (kept in memory), and the
// running reductions (metrics::RunningBank) of the signals the metrics only reduce, which give bit
// for bit what the batch metrics give on the whole series. A reduction may start `from` steps into
// the window (the line span, which the window's length fixes).
// A step's samples of the series go into a row of a small block (contiguous writes, a copy per run
// of consecutive sources); every kBlockRows steps the block is transposed into the series, each
// one contiguous ([series][sample]), so a step touches a few cache lines instead of one page per
// series.
class Tap {
 public:
  std::int64_t n0 = 0, n1 = 0;

  std::int64_t length() const { return std::max<std::int64_t>(0, n1 - n0 + 1); }
  int add(const double* p) {
    series_sources_.push_back(p);
    return static_cast<int>(series_sources_.size()) - 1;
  }
  int addPeak(const double* p) { return bank_.addPeak(p); }
  int addMinimum(const double* p) { return bank_.addMinimum(p); }
  int addSum(const double* p, std::int64_t from) { return bank_.addSum(p, from); }
  // All the reductions of an inverter's e over the window: peak and settle over all of it, sum of
  // squares (rms) and, if `fundamental`, the fundamental of f_Hz from `from` on. One read of e.
  int addError(const double* p, std::int64_t from, double band, bool fundamental, double f_Hz) {
    return bank_.addError(p, from, band, fundamental, f_Hz);
  }
  void setDt(double dt_s) { bank_.setDt(dt_s); }
  // Series kept whole (one double per step each); the reductions hold a few doubles apiece.
  std::size_t seriesCount() const { return series_sources_.size(); }

  // Allocates everything sample() writes (it never allocates).
  void reserve() {
    series_runs_ =
        metrics::SourceRuns(series_sources_, std::vector<int>(series_sources_.size(), 0));
    series_.allocate(series_sources_.size() * static_cast<std::size_t>(length()));
    block_.assign(series_sources_.size() * kBlockRows, 0.0);
    bank_.reserve();
  }
  void sample(std::int64_t n) {
    if (n < n0 || n > n1) return;
    double* row = block_.data() + static_cast<std::size_t>(rows_) * series_sources_.size();
    for (const metrics::SourceRuns::Run& r : series_runs_.runs()) {
      if (r.base != nullptr) {
        std::copy_n(r.base, r.count, row + r.first);
      } else {
        const double* const* p = series_runs_.gathered() + r.first;
        for (std::size_t k = 0; k < r.count; ++k) row[r.first + k] = *p[k];
      }
    }
    bank_.sample(n - n0);
    ++rows_;
    if (rows_ == kBlockRows || n == n1) flush();
  }
  // Complete once the step n1 is sampled.
  std::span<const double> span(int i) const {
    return {series_.data() + series_runs_.slot(i) * static_cast<std::size_t>(length()), stored_};
  }
  metrics::RunningPeak peak(int i) const { return bank_.peak(i); }
  metrics::RunningMinimum minimum(int i) const { return bank_.minimum(i); }
  metrics::RunningSum sum(int i) const { return bank_.sum(i); }
  metrics::RunningError error(int i) const { return bank_.error(i); }

 private:
  static constexpr int kBlockRows = 32;

  // Uninitialised doubles on large pages where the system offers them: a long window is
  // gigabytes, and 4 KiB pages would cost one fault and one TLB entry each.
  class Buffer {
   public:
    Buffer() = default;
    Buffer(const Buffer&) = delete;
    Buffer& operator=(const Buffer&) = delete;
    Buffer(Buffer&& o) noexcept : data_(std::exchange(o.data_, nullptr)) {}
    Buffer& operator=(Buffer&&) = delete;
    ~Buffer() { std::free(data_); }
    void allocate(std::size_t n) {
      std::free(data_);
      data_ = nullptr;
      if (n == 0) return;
      constexpr std::size_t kAlign = std::size_t{2} << 20;
      const std::size_t bytes = (n * sizeof(double) + kAlign - 1) / kAlign * kAlign;
      data_ = static_cast<double*>(std::aligned_alloc(kAlign, bytes));
      if (data_ == nullptr) throw std::bad_alloc();
#ifdef MADV_HUGEPAGE
      madvise(data_, bytes, MADV_HUGEPAGE);  // advice only: a refusal leaves 4 KiB pages
#endif
    }
    const double* data() const { return data_; }
    double* data() { return data_; }

   private:
    double* data_ = nullptr;
  };

  // Slot i of the block's rows to series i from stored_ on, four series per pass (four loads of
  // a row's neighbouring doubles, four stores into four series).
  void flush() {
    const std::size_t count = series_sources_.size();
    const auto len = static_cast<std::size_t>(length());
    const std::size_t rows = static_cast<std::size_t>(rows_);
    const double* block = block_.data();
    std::size_t i = 0;
    for (; i + 4 <= count; i += 4) {
      double* to = series_.data() + i * len + stored_;
      for (std::size_t r = 0; r < rows; ++r) {
        const double* from = block + r * count + i;
        to[r] = from[0];
        to[len + r] = from[1];
        to[2 * len + r] = from[2];
        to[3 * len + r] = from[3];
      }
    }
    for (; i < count; ++i) {
      double* to = series_.data() + i * len + stored_;
      for (std::size_t r = 0; r < rows; ++r) to[r] = block[r * count + i];
    }
    stored_ += rows;
    rows_ = 0;
  }

  std::vector<const double*> series_sources_;
  metrics::SourceRuns series_runs_;  // series slots: the rows of the block, the series of series_
  Buffer series_;              // [series][sample]
  std::vector<double> block_;  // [row][series], the last rows_ steps not yet in series_
  int rows_ = 0;
  std::size_t stored_ = 0;  // samples per series in series_
  metrics::RunningBank bank_;
};

struct WindowPlan {
  const Window* spec = nullptr;
  Tap tap;
  struct BusTap {
    int bus = 0;  // index in the case
    std::array<int, 3> v_peak{}, v_sum{};
  };
  struct InverterTap {
    int inv = 0;  // index in the bank and the case
    std::array<int, 3> uo{};                            // series
    std::array<int, 3> e{};                             // reductions (Tap::error)
    std::array<int, 3> i_f_peak{}, margin_min{};
    int p = 0, q = 0;  // sums
    int f_outer = -1;  // the outer loop's f (series), if it has one
    std::array<std::int64_t, 3> transitions_at_t0{}, transitions{};
  };
  std::vector<BusTap> buses;
  std::vector<InverterTap> inverters;
};

// Progress on stderr: simulated time, percent, real-time factor, ETA. Silent for runs that end
// within about 2 s of wall time.
class Progress {
 public:
  Progress(bool enabled, double t_end_s)
      : enabled_(enabled),
        t_end_(t_end_s),
        tty_(isatty(fileno(stderr)) != 0),
        start_(std::chrono::steady_clock::now()) {}
  double elapsed() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  }
  void update(double t_s) {
    if (!enabled_) return;
    const double wall = elapsed();
    if (wall < 1.0 || t_s <= 0) return;
    const double eta = wall * (t_end_ - t_s) / t_s;
    if (!shown_ && wall + eta < 2.0) return;
    if (shown_ && wall - last_ < (tty_ ? 0.5 : 5.0)) return;
    last_ = wall;
    shown_ = true;
    char eta_text[32];
    const long e = std::lround(eta);
    if (e >= 3600)
      std::snprintf(eta_text, sizeof eta_text, "%ld:%02ld:%02ld", e / 3600, e / 60 % 60, e % 60);
    else if (e >= 60)
      std::snprintf(eta_text, sizeof eta_text, "%ld:%02ld", e / 60, e % 60);
    else
      std::snprintf(eta_text, sizeof eta_text, "%ld s", e);
    std::fprintf(stderr, "%st = %.4f s of %g s (%.1f%%), %.3gx real time, ETA %s%s",
                 tty_ ? "\r" : "", t_s, t_end_, 100.0 * t_s / t_end_, t_s / wall, eta_text,
                 tty_ ? "   " : "\n");
    std::fflush(stderr);
  }
  void finish() {
    if (enabled_ && shown_ && tty_) std::fputc('\n', stderr);
  }

 private:
  bool enabled_;
  double t_end_;
  bool tty_;
  std::chrono::steady_clock::time_point start_;
  bool shown_ = false;
  double last_ = 0.0;
};

}  // namespace

struct Simulation::Impl {
  // The element that owns network node `column` ("node b3.a of bus 'b3'"), and where it is in
  // the case file, for a singular matrix.
  std::string nodeLabel(int column) const;
  std::string nodeWhere(int column, const SourceMap* sources) const;

  Case spec;
  std::vector<std::string> overrides;
  std::string origin;  // the case file, or "<default case>"
  double dt = 0.0;
  std::int64_t last_step = 0;
  bool ran = false;

  // The outer loops' target refers to the bank; it outlives the network that owns both.
  std::unique_ptr<sync::InverterBankTarget> outer_target;
  std::unique_ptr<net::Network> net;
  std::unique_ptr<net::Solver> solver;
  inv::InverterBank* bank = nullptr;
  sync::OuterLoops* outer = nullptr;  // null without outer loops
  OuterTrace trace;
  std::int64_t trace_every = 0;  // steps; 0: no trace
  std::vector<int> trace_units;  // outer-loop unit of each traced inverter, resolved once
  std::map<std::string, net::ThreePhaseSource*> sources;
  std::map<std::string, net::LineProbe> lines;
  std::map<std::string, net::SwitchGroup*> breakers, faults, load_switches;

  std::vector<Channel> channels;
  std::vector<WindowPlan> windows;
  struct StateNominal {
    double i_A, vdc_V;  // [A] filter current, [V] dc link
    std::array<const double*, 3> i_f;  // the signals checked, resolved once
    const double* vdc;
  };
  std::vector<StateNominal> state_nominals;  // per inverter, for checkStates

  // COMTRADE: channels in memory at their own rate, and the switch states.
  std::vector<Channel> ct_channels;
  std::int64_t ct_every = 1;
  std::vector<double> ct_times;
  std::vector<std::vector<double>> ct_values;
  std::vector<std::pair<std::string, net::SwitchGroup*>> ct_switches;
  std::vector<std::vector<std::uint8_t>> ct_status;

  void buildNetwork();
  void buildOuterLoops(std::unique_ptr<inv::InverterBank>& bank_owner);
  void scheduleEvents();
  std::vector<Channel> resolve(const std::vector<ProbeSpec>& probes) const;
  void planWindows();
  void sample(std::int64_t n);
  void nominalStates();
  void checkStates(double t_s) const;
  Json metricsJson() const;
};

// ---------------------------------------------------------------------------------------------
// Build

void Simulation::Impl::buildNetwork() {
  net = std::make_unique<net::Network>(dt);
  for (const auto& b : spec.buses()) net->addBus(b.name());
  std::map<std::string, const LineType*> types;
  for (const auto& t : spec.line_types()) types[t.name()] = &t;
  for (const auto& l : spec.lines()) {
    const LineType* t = l.line_type().empty() ? nullptr : types.at(l.line_type());
    lines[l.name()] = net->addLine(l.name(), l.from(), l.to(),
                                   toLineParams(l, t, spec.f_nominal_hz()));
  }

  // A load gets a breaker in front when it is switched, starts off, or its current is probed.
  std::set<std::string> switched;
  for (const auto& e : spec.events()) {
    if (e.has_load_on()) switched.insert(e.load_on());
    if (e.has_load_off()) switched.insert(e.load_off());
  }
  for (const auto& p : parseProbes(spec, spec.probes(), "probes", nullptr))
    if (p.kind == "load") switched.insert(p.element);
  if (spec.has_comtrade())
    for (const auto& p :
         parseProbes(spec, spec.comtrade().channels(), "comtrade.channels", nullptr))
      if (p.kind == "load") switched.insert(p.element);
  for (const auto& l : spec.loads()) {
    net::LoadParams p;
    p.p_W = l.p_w();
    p.q_var = l.q_var();
    p.v_ll_rms_V = l.v_ll_rms_v();
    p.f_Hz = spec.f_nominal_hz();
    p.connection = l.connection() == Load::DELTA           ? net::LoadConnection::kDelta
                   : l.connection() == Load::STAR_FLOATING ? net::LoadConnection::kStarFloating
                                                           : net::LoadConnection::kStarGrounded;
    p.arrangement = l.arrangement() == Load::SERIES ? net::LoadArrangement::kSeries
                                                    : net::LoadArrangement::kParallel;
    p.neutral_r_ohm = l.neutral_r_ohm();
    std::string bus = l.bus();
    if (switched.count(l.name()) || !l.connected()) {
      // Internal names hold a '.', which element names cannot, so they never collide.
      const std::string inner = l.name() + ".sw";
      net->addBus(inner);
      net::SwitchParams sp;
      sp.closed = l.connected();
      load_switches[l.name()] = net->addBreaker(l.name() + ".brk", bus, inner, sp);
      bus = inner;
    }
    net->addLoad(l.name(), bus, p);
  }
  for (const auto& s : spec.sources()) {
    net::SourceParams p;
    p.v_ll_rms_V = s.v_ll_rms_v();
    p.f_Hz = s.f_hz();
    p.phase_rad = s.phase_deg() * kRadPerDeg;
    p.r_ohm = s.r_ohm();
    p.l_H = s.l_h();
    sources[s.name()] = net->addSource(s.name(), s.bus(), p);
  }
  for (const auto& b : spec.breakers()) {
    net::SwitchParams p;
    p.closed = b.closed();
    p.r_closed_ohm = b.r_closed_ohm();
    p.r_open_ohm = b.r_open_ohm();
    p.interrupt_at_zero = b.interrupt_at_zero();
    breakers[b.name()] = net->addBreaker(b.name(), b.from(), b.to(), p);
  }
  for (const auto& f : spec.faults()) {
    net::FaultParams p;
    using K = net::FaultParams::Kind;
    switch (f.kind()) {
      case Fault::LL:
        p.kind = K::kLl;
        break;
      case Fault::LLG:
        p.kind = K::kLlg;
        break;
      case Fault::THREE_PHASE:
        p.kind = K::kThreePhase;
        break;
      case Fault::THREE_PHASE_GROUND:
        p.kind = K::kThreePhaseGround;
        break;
      default:
        p.kind = K::kSlg;
        break;
    }
    p.phases = f.phases();
    p.r_fault_ohm = f.r_fault_ohm();
    p.interrupt_at_zero = f.interrupt_at_zero();
    faults[f.name()] = net->addFault(f.name(), f.bus(), p);
  }
  if (spec.inverters_size() > 0) {
    auto bank_owner = std::make_unique<inv::InverterBank>(*net, dt);
    for (const auto& m : spec.inverters()) bank_owner->add(toInverterParams(m));
    buildOuterLoops(bank_owner);
    bank = net->add(std::move(bank_owner));
    if (outer) outer->checkOrder(*net);
  }
}

// The outer loops go into the network before the bank (sync/outer_loops.h ordering rule).
void Simulation::Impl::buildOuterLoops(std::unique_ptr<inv::InverterBank>& bank_owner) {
  if (!hasOuterLoops(spec)) return;
  outer_target = std::make_unique<sync::InverterBankTarget>(*bank_owner);
  auto loops =
      std::make_unique<sync::OuterLoops>("outer_loops", *outer_target, dt, toOuterLoopsParams(spec));
  for (int i = 0; i < spec.inverters_size(); ++i)
    if (hasOuterLoop(spec.inverters(i)))
      loops->add(toOuterLoopParams(spec.inverters(i), i, spec.f_nominal_hz()));
  if (spec.has_pcc()) {
    const auto& p = spec.pcc();
    const Breaker* b = nullptr;
    for (const auto& k : spec.breakers())
      if (k.name() == p.breaker()) b = &k;
    MG_ASSERT(b != nullptr);  // validated
    sync::PccParams pp;
    pp.grid_nodes = net->bus(p.grid_bus()).nodes;
    pp.local_nodes = net->bus(b->from() == p.grid_bus() ? b->to() : b->from()).nodes;
    pp.pll = toPllParams(p.pll(), spec.f_nominal_hz());
    pp.sync = toSynchroniserParams(p.synchroniser());
    pp.matching = p.matching();
    pp.auto_close = p.auto_close();
    loops->setPcc(pp, breakers.at(p.breaker()));
  }
  outer = net->add(std::move(loops));
}

void Simulation::Impl::scheduleEvents() {
  for (const auto& e : spec.events()) {
    MG_ASSERT(e.action_case() != Event::ACTION_NOT_SET);
    const std::string label = e.label().empty()
                                  ? Event::descriptor()->FindFieldByNumber(e.action_case())->name()
                                  : e.label();
    std::function<void(double)> action;
    switch (e.action_case()) {
      case Event::kSource: {
        net::ThreePhaseSource* s = sources.at(e.source().source());
        action = [s, c = e.source()](double t) {
          if (c.has_v_ll_rms_v()) s->setAmplitude(c.v_ll_rms_v());
          if (c.has_f_hz()) s->setFrequency(c.f_hz(), t);
          if (c.has_phase_deg()) s->setPhase(c.phase_deg() * kRadPerDeg);
        };
        break;
      }
      case Event::kLoadOn:
      case Event::kLoadOff: {
        net::SwitchGroup* g = load_switches.at(e.has_load_on() ? e.load_on() : e.load_off());
        const bool close = e.has_load_on();
        action = [g, close](double) { g->command(close); };
        break;
      }
      case Event::kBreakerOpen:
      case Event::kBreakerClose: {
        net::SwitchGroup* g =
            breakers.at(e.has_breaker_open() ? e.breaker_open() : e.breaker_close());
        const bool close = e.has_breaker_close();
        action = [g, close](double) { g->command(close); };
        break;
      }
      case Event::kFaultApply:
      case Event::kFaultClear: {
        net::SwitchGroup* g = faults.at(e.has_fault_apply() ? e.fault_apply() : e.fault_clear());
        const bool close = e.has_fault_apply();
        action = [g, close](double) { g->command(close); };
        break;
      }
      case Event::kDcStep: {
        inv::InverterBank* b = bank;
        const int k = b->index(e.dc_step().inverter());
        const double v = e.dc_step().v_dc_v();
        action = [b, k, v](double) { b->setDcVoltage(k, v); };
        break;
      }
      case Event::kDcRamp: {
        inv::InverterBank* b = bank;
        const int k = b->index(e.dc_ramp().inverter());
        const double v = e.dc_ramp().v_dc_v(), len = e.dc_ramp().duration_s();
        action = [b, k, v, len](double t) { b->rampDcVoltage(k, v, t, len); };
        break;
      }
      case Event::kReference: {
        inv::InverterBank* b = bank;
        const int k = b->index(e.reference().inverter());
        action = [b, k, c = e.reference()](double t) {
          if (c.has_v_rms_v()) b->setMagnitude(k, c.v_rms_v());
          if (c.has_f_hz()) b->setFrequency(k, c.f_hz(), t);
          if (c.has_phase_deg()) b->setPhase(k, c.phase_deg() * kRadPerDeg);
        };
        break;
      }
      case Event::ACTION_NOT_SET:
        MG_ASSERT(false);  // validation rejects an event without an action
    }
    net->schedule(e.t_s(), label, std::move(action));
  }
}

std::vector<Channel> Simulation::Impl::resolve(const std::vector<ProbeSpec>& probes) const {
  std::vector<Channel> out;
  std::set<std::string> seen;
  static const char* kPhase[3] = {"a", "b", "c"};
  auto push = [&](Channel c) {
    if (seen.insert(c.column).second) out.push_back(std::move(c));
  };
  auto three = [&](const ProbeSpec& p, const std::string& unit, auto pointer) {
    for (int k = 0; k < 3; ++k) {
      if (p.phase >= 0 && p.phase != k) continue;
      push({p.element + "_" + p.quantity + "_" + kPhase[k] + "_" + unit, pointer(k), p.element,
            p.quantity, kPhase[k], unit, p.element + "_" + p.quantity});
    }
  };
  for (const auto& p : probes) {
    if (p.kind == "bus") {
      const auto& nodes = net->bus(p.element).nodes;
      three(p, "V", [&](int k) { return solver->voltagePtr(nodes[k]); });
    } else if (p.kind == "line") {
      const net::LineProbe& l = lines.at(p.element);
      three(p, "A", [&](int k) { return l.currentPtr(k); });
    } else if (p.kind == "source") {
      auto* s = sources.at(p.element);
      three(p, "A", [&](int k) { return s->currentPtr(k); });
    } else if (p.kind == "breaker" || p.kind == "load") {
      auto* g = p.kind == "breaker" ? breakers.at(p.element) : load_switches.at(p.element);
      three(p, "A", [&](int k) { return g->poles[k]->currentPtr(); });
    } else if (p.kind == "fault") {
      const auto* g = faults.at(p.element);
      for (const net::Switch* pole : g->poles) {
        const std::string& n = pole->name();
        const std::string label = n.substr(n.rfind('.') + 1);
        push({p.element + "_i_" + label + "_A", pole->currentPtr(), p.element, "i", label, "A",
              p.element + "_i"});
      }
    } else if (p.kind == "outer") {
      const int unit = outer->unitOf(bank->index(p.element));
      for (int s = 0; s < static_cast<int>(sync::OuterSignal::kCount); ++s) {
        const auto sig = static_cast<sync::OuterSignal>(s);
        if (p.quantity != sync::signalName(sig)) continue;
        const std::string unit_name = sync::signalUnit(sig);
        push({p.element + "_outer_" + p.quantity + "_" + unit_name, outer->signal(unit, sig),
              p.element, "outer_" + p.quantity, "", unit_name,
              p.element + "_outer_" + p.quantity});
      }
    } else if (p.kind == "inv") {
      const int k = bank->index(p.element);
      const inv::Signal s = inv::signalFromName(p.quantity);
      const std::string unit = inv::signalUnit(s);
      if (!inv::perPhase(s)) {
        push({inv::signalColumn(p.element, s, 0), bank->signal(k, s, 0), p.element, p.quantity, "",
              unit, p.element + "_" + p.quantity});
      } else {
        for (int ph = 0; ph < 3; ++ph) {
          if (p.phase >= 0 && p.phase != ph) continue;
          push({inv::signalColumn(p.element, s, ph), bank->signal(k, s, ph), p.element, p.quantity,
                kPhase[ph], unit, p.element + "_" + p.quantity});
        }
      }
    }
  }
  return out;
}

void Simulation::Impl::planWindows() {
  double bytes = 0.0;
  for (const auto& w : spec.windows()) {
    WindowPlan plan;
    plan.spec = &w;
    plan.tap.n0 = std::llround(w.t0_s() / dt);
    plan.tap.n1 = std::min(std::llround(w.t1_s() / dt), static_cast<long long>(last_step));
    plan.tap.setDt(dt);
    const auto length = static_cast<std::size_t>(plan.tap.length());
    // Where the metrics' line span (the last whole cycles) starts, or 0 (whole window) without one.
    auto lineFrom = [&](double f_Hz) {
      const std::size_t m = metrics::lineSpanSamples(length, dt, f_Hz);
      return static_cast<std::int64_t>(m > 0 ? length - m : 0);
    };
    const std::set<std::string> only(w.elements().begin(), w.elements().end());
    auto wanted = [&](const std::string& n) { return only.empty() || only.count(n) > 0; };
    // The memory bound counts the series kept whole (u_o, 3 per inverter, and the outer loop's f);
    // everything else is reduced as it comes.
    for (int b = 0; b < spec.buses_size(); ++b) {
      if (!wanted(spec.buses(b).name())) continue;
      WindowPlan::BusTap t;
      t.bus = b;
      const auto& nodes = net->bus(spec.buses(b).name()).nodes;
      const std::int64_t from = lineFrom(spec.f_nominal_hz());
      for (int k = 0; k < 3; ++k) {
        const double* v = solver->voltagePtr(nodes[k]);
        t.v_peak[k] = plan.tap.addPeak(v);
        t.v_sum[k] = plan.tap.addSum(v, from);
      }
      plan.buses.push_back(t);
    }
    const double band = w.has_band_v() ? w.band_v() : metrics::kNaN;
    for (int i = 0; i < spec.inverters_size(); ++i) {
      if (!wanted(spec.inverters(i).name())) continue;
      WindowPlan::InverterTap t;
      t.inv = i;
      const double f_line = bank->params(i).reference.f_Hz;
      const std::size_t line = metrics::lineSpanSamples(length, dt, f_line);
      const std::int64_t from = lineFrom(f_line);
      for (int k = 0; k < 3; ++k) {
        t.uo[k] = plan.tap.add(bank->signal(i, inv::Signal::kUo, k));
        t.e[k] = plan.tap.addError(bank->signal(i, inv::Signal::kE, k), from, band, line > 0,
                                   f_line);
        t.i_f_peak[k] = plan.tap.addPeak(bank->signal(i, inv::Signal::kIf, k));
        t.margin_min[k] = plan.tap.addMinimum(bank->signal(i, inv::Signal::kMargin, k));
      }
      t.p = plan.tap.addSum(bank->signal(i, inv::Signal::kP), from);
      t.q = plan.tap.addSum(bank->signal(i, inv::Signal::kQ), from);
      if (outer && outer->unitOf(i) >= 0)
        t.f_outer = plan.tap.add(outer->signal(outer->unitOf(i), sync::OuterSignal::kF));
      plan.inverters.push_back(t);
    }
    bytes += 8.0 * static_cast<double>(plan.tap.seriesCount()) * static_cast<double>(length);
    windows.push_back(std::move(plan));
  }
  if (bytes > kMaxMetricBytes) {
    throw InputError(
        "windows: the metric windows would hold " + formatNumber(std::round(bytes / 1e8) / 10) +
        " GB of full-rate samples (at most 4 GiB): shorten them or list fewer elements in their "
        "`elements`");
  }
  for (auto& w : windows) w.tap.reserve();
}

void Simulation::Impl::sample(std::int64_t n) {
  if (trace_every > 0 && n % trace_every == 0) {
    trace.t_s.push_back(static_cast<double>(n) * dt);
    for (std::size_t i = 0; i < trace.values.size(); ++i) {
      const int unit = trace_units[i];
      static constexpr sync::OuterSignal kFrom[] = {sync::OuterSignal::kP, sync::OuterSignal::kQ,
                                                    sync::OuterSignal::kF,
                                                    sync::OuterSignal::kTheta};
      for (int s = 0; s < OuterTrace::kCount; ++s)
        trace.values[i][s].push_back(*outer->signal(unit, kFrom[s]));
    }
  }
  for (auto& w : windows) {
    w.tap.sample(n);
    if (n == w.tap.n0 || n == w.tap.n1) {
      for (auto& t : w.inverters) {
        for (int k = 0; k < 3; ++k) {
          const std::int64_t c = bank->transitions(t.inv, k);
          if (n == w.tap.n0) t.transitions_at_t0[k] = c;
          if (n == w.tap.n1) t.transitions[k] = c - t.transitions_at_t0[k];
        }
      }
    }
  }
  if (!ct_channels.empty() && n % ct_every == 0) {
    ct_times.push_back(static_cast<double>(n) * dt);
    for (std::size_t i = 0; i < ct_channels.size(); ++i)
      ct_values[i].push_back(*ct_channels[i].source);
    for (std::size_t i = 0; i < ct_switches.size(); ++i)
      ct_status[i].push_back(ct_switches[i].second->poles.front()->closed() ? 1 : 0);
  }
}

// The nominals and signals of the inverter half of the divergence guard (parameters are fixed once
// the bank is built), so that the check itself computes, looks up and allocates nothing.
void Simulation::Impl::nominalStates() {
  state_nominals.clear();
  if (!bank) return;
  for (int i = 0; i < bank->size(); ++i) {
    const auto& p = bank->params(i);
    const double s_VA = std::hypot(p.rating.p_W, p.rating.q_var);
    double i_nominal_A = p.reference.v_rms_V > 0
                             ? std::sqrt(2.0) * s_VA / (3.0 * p.reference.v_rms_V)
                             : 0.0;
    i_nominal_A = std::max(i_nominal_A, p.current_limit.i_peak_A);
    const double vdc_nominal_V = std::max(p.dc.v_nominal_V, p.dc.v_dc_V);
    state_nominals.push_back({i_nominal_A, vdc_nominal_V,
                              {bank->signal(i, inv::Signal::kIf, 0),
                               bank->signal(i, inv::Signal::kIf, 1),
                               bank->signal(i, inv::Signal::kIf, 2)},
                              bank->signal(i, inv::Signal::kVdc)});
  }
}

// The inverter half of the divergence guard (build.h): NaN, Inf, or beyond voltage_limit_pu
// times the nominal. Read-only, between steps, so the engine stays free of it.
void Simulation::Impl::checkStates(double t_s) const {
  if (!bank) return;
  const double multiple = spec.solver().voltage_limit_pu();
  auto where = [&](int i) { return "inverter '" + bank->params(i).name + "'"; };
  for (int i = 0; i < bank->size(); ++i) {
    const StateNominal& nominal = state_nominals[static_cast<std::size_t>(i)];
    const double i_nominal_A = nominal.i_A;
    for (int k = 0; k < 3; ++k) {
      const double v = *nominal.i_f[k];
      if (!std::isfinite(v) || (i_nominal_A > 0 && std::abs(v) > multiple * i_nominal_A))
        throw DivergenceError(t_s, where(i),
                              std::string("filter current i_f,") + "abc"[k] + " [A] (limit " +
                                  formatNumber(multiple * i_nominal_A) + ")",
                              v);
    }
    const double vdc_nominal_V = nominal.vdc_V;
    const double vdc = *nominal.vdc;
    if (!std::isfinite(vdc) || (vdc_nominal_V > 0 && std::abs(vdc) > multiple * vdc_nominal_V))
      throw DivergenceError(t_s, where(i),
                            "dc-link voltage v_dc [V] (limit " +
                                formatNumber(multiple * vdc_nominal_V) + ")",
                            vdc);
  }
}

namespace {

// The case list and index of the element named `name` (node names start with it: "b3.a").
std::pair<const char*, int> elementOf(const Case& c, const std::string& name) {
  auto find = [&](const auto& list) {
    for (int i = 0; i < list.size(); ++i)
      if (list.Get(i).name() == name) return i;
    return -1;
  };
  if (int i = find(c.buses()); i >= 0) return {"buses", i};
  if (int i = find(c.lines()); i >= 0) return {"lines", i};
  if (int i = find(c.loads()); i >= 0) return {"loads", i};
  if (int i = find(c.sources()); i >= 0) return {"sources", i};
  if (int i = find(c.breakers()); i >= 0) return {"breakers", i};
  if (int i = find(c.faults()); i >= 0) return {"faults", i};
  if (int i = find(c.inverters()); i >= 0) return {"inverters", i};
  return {nullptr, -1};
}

}  // namespace

std::string Simulation::Impl::nodeLabel(int column) const {
  if (column < 0 || !net || column >= net->nodeCount()) return "an unnamed node";
  const std::string& node = net->nodeName(column);
  const std::string element = node.substr(0, node.find('.'));
  const auto [list, index] = elementOf(spec, element);
  if (!list) return "node " + node;
  std::string kind = list;
  kind = kind == "buses" ? "bus" : kind.substr(0, kind.size() - 1);
  return "node " + node + " of " + kind + " '" + element + "'";
}

std::string Simulation::Impl::nodeWhere(int column, const SourceMap* sources) const {
  if (column < 0 || !net || column >= net->nodeCount() || !sources) return origin;
  const std::string& node = net->nodeName(column);
  const auto [list, index] = elementOf(spec, node.substr(0, node.find('.')));
  if (!list) return origin;
  return sources->where({{Case::descriptor()->FindFieldByName(list), index}});
}

Simulation::Simulation(const LoadedCase& loaded) : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.spec = loaded.spec;
  m.overrides = loaded.overrides;
  m.origin = loaded.path.empty() ? "<default case>" : loaded.path;
  m.dt = m.spec.solver().dt_s();
  m.last_step = std::llround(m.spec.solver().t_end_s() / m.dt);
  m.buildNetwork();
  m.scheduleEvents();
  net::SolverOptions options;
  options.damp_discontinuities = m.spec.solver().damp_discontinuities();
  options.threads = m.spec.solver().threads();
  try {
    m.solver = std::make_unique<net::Solver>(*m.net, options);
  } catch (const net::SingularMatrixError& e) {
    throw InputError(m.nodeWhere(e.column(), &loaded.sources) +
                     ": the network matrix cannot be factored at " + m.nodeLabel(e.column()) +
                     " (" + e.what() +
                     "): is every island tied to ground by something other than a switch, and "
                     "are its impedances within a few orders of magnitude of each other?");
  } catch (const NumericalError& e) {
    throw InputError(m.origin + ": the network matrix cannot be factored (" + e.what() +
                     "): is every island tied to ground by something other than a switch?");
  }
  for (const auto& b : m.spec.buses()) {
    const double limit = m.spec.solver().voltage_limit_pu() * std::sqrt(2.0 / 3.0) * b.v_ll_rms_v();
    for (net::NodeId node : m.net->bus(b.name()).nodes) m.solver->setVoltageLimit(node, limit);
  }
  m.channels = m.resolve(parseProbes(m.spec, m.spec.probes(), "probes", nullptr));
  m.planWindows();
  m.nominalStates();
  if (m.spec.has_comtrade()) {
    const auto& ct = m.spec.comtrade();
    m.ct_every = ct.record_every();
    m.ct_channels =
        ct.channels_size() > 0
            ? m.resolve(parseProbes(m.spec, ct.channels(), "comtrade.channels", nullptr))
            : m.channels;
    if (ct.switch_status()) {
      for (const auto& b : m.spec.breakers())
        m.ct_switches.emplace_back(b.name(), m.breakers.at(b.name()));
      for (const auto& f : m.spec.faults())
        m.ct_switches.emplace_back(f.name(), m.faults.at(f.name()));
      for (const auto& [name, g] : m.load_switches) m.ct_switches.emplace_back(name, g);
    }
    const auto samples = static_cast<std::size_t>(m.last_step / m.ct_every + 1);
    // The record is written at the end (its scaling needs each channel's range), so it is held
    // in memory until then.
    const double bytes =
        static_cast<double>(samples) * (8.0 * static_cast<double>(m.ct_channels.size() + 1) +
                                        static_cast<double>(m.ct_switches.size()));
    if (bytes > kMaxMetricBytes) {
      throw InputError(
          "comtrade: the record would hold " + formatNumber(std::round(bytes / 1e8) / 10) +
          " GB in memory (at most 4 GiB): raise comtrade.record_every or record fewer channels");
    }
    m.ct_times.reserve(samples);
    m.ct_values.assign(m.ct_channels.size(), {});
    for (auto& v : m.ct_values) v.reserve(samples);
    m.ct_status.assign(m.ct_switches.size(), {});
    for (auto& v : m.ct_status) v.reserve(samples);
  }
}

Simulation::~Simulation() = default;

void Simulation::traceOuterLoops(double period_s) {
  Impl& m = *impl_;
  MG_ASSERT(!m.ran);
  const double every = period_s / m.dt;
  if (!(every >= 1) || std::abs(every - std::round(every)) > 1e-9 * every)
    throw InputError("outer-loop trace period " + formatNumber(period_s) +
                     " s is not a whole multiple of solver.dt_s (" + formatNumber(m.dt) + " s)");
  m.trace = OuterTrace{};
  m.trace_units.clear();
  m.trace.period_s = period_s;
  m.trace_every = std::llround(every);
  for (const auto& inv : m.spec.inverters()) {
    if (!hasOuterLoop(inv)) continue;
    m.trace.inverters.push_back(inv.name());
    m.trace.s_rated_VA.push_back(inv.outer_loop().s_rated_va());
    m.trace_units.push_back(m.outer->unitOf(m.bank->index(inv.name())));
  }
  // Reserved here so that sampling the trace never allocates while stepping.
  const auto samples = static_cast<std::size_t>(m.last_step / m.trace_every + 1);
  m.trace.t_s.reserve(samples);
  m.trace.values.resize(m.trace.inverters.size());
  for (auto& v : m.trace.values)
    for (auto& x : v) x.reserve(samples);
}

const OuterTrace& Simulation::outerTrace() const { return impl_->trace; }

NetworkSummary Simulation::summary() const {
  const Impl& m = *impl_;
  NetworkSummary s;
  s.buses = m.spec.buses_size();
  s.lines = m.spec.lines_size();
  s.loads = m.spec.loads_size();
  s.sources = m.spec.sources_size();
  s.breakers = m.spec.breakers_size();
  s.faults = m.spec.faults_size();
  s.inverters = m.spec.inverters_size();
  s.elements = static_cast<int>(m.net->elements().size());
  s.nodes = m.net->nodeCount();
  s.nonzeros = m.solver->system().matrix().nonZeros();
  s.steps = m.last_step;
  s.channels = static_cast<int>(m.channels.size());
  for (int i = 0; i < s.inverters; ++i) {
    const auto& p = m.bank->params(i);
    s.inverter_info.push_back({p.name, inv::toString(p.controller), inv::toString(p.fidelity),
                               p.dc.v_dc_V, m.bank->predictedMinVdc(i)});
  }
  return s;
}

// ---------------------------------------------------------------------------------------------
// Metrics

Json Simulation::Impl::metricsJson() const {
  // Only windows the run got through; a failed run reports the windows it completed.
  const std::int64_t reached = solver->clock().step;
  Json buses = Json::array();
  for (int b = 0; b < spec.buses_size(); ++b) {
    Json bus = Json::object();
    bus.set("name", spec.buses(b).name());
    Json list = Json::array();
    for (const auto& w : windows) {
      if (w.tap.n1 > reached) continue;
      for (const auto& t : w.buses) {
        if (t.bus != b) continue;
        // metrics::busWindow, from the running reductions of the tap.
        metrics::BusWindow r;
        for (int k = 0; k < 3; ++k) {
          r.v_rms_V[k] = w.tap.sum(t.v_sum[k]).rms();
          r.v_peak_V[k] = w.tap.peak(t.v_peak[k]).value();
        }
        Json j = Json::object();
        j.set("name", w.spec->name());
        Json rms = Json::array(), peak = Json::array();
        for (int k = 0; k < 3; ++k) {
          rms.push(Json::numberOrNull(r.v_rms_V[k]));
          peak.push(Json::numberOrNull(r.v_peak_V[k]));
        }
        j.set("v_rms_V", std::move(rms));
        j.set("v_peak_V", std::move(peak));
        list.push(std::move(j));
      }
    }
    bus.set("windows", std::move(list));
    buses.push(std::move(bus));
  }

  // Per window, the droop and VSM units' P, Q and ratings, for the sharing error.
  struct Sharing {
    std::vector<std::string> names;
    std::vector<double> p, q, s;
  };
  std::map<std::string, Sharing> sharing;
  Json inverters = Json::array();
  for (int i = 0; i < spec.inverters_size(); ++i) {
    const auto& p = bank->params(i);
    Json j = Json::object();
    j.set("name", p.name);
    j.set("controller", inv::toString(p.controller));
    j.set("fidelity", inv::toString(p.fidelity));
    j.set("vdc_min_precision_V", Json::numberOrNull(bank->predictedMinVdc(i)));
    Json list = Json::array();
    for (const auto& w : windows) {
      if (w.tap.n1 > reached) continue;
      for (const auto& t : w.inverters) {
        if (t.inv != i) continue;
        // metrics::inverterWindow on the series the tap keeps (u_o, the outer loop's f); the
        // metrics of e, i_f, margin, p and q from its running reductions, which give the same.
        metrics::InverterSamples s;
        for (int k = 0; k < 3; ++k) s.uo[k] = w.tap.span(t.uo[k]);
        if (t.f_outer >= 0) s.f_outer = w.tap.span(t.f_outer);
        s.rocof_window_s = w.spec->rocof_window_s();
        s.transitions = t.transitions;
        const double len = static_cast<double>(w.tap.n1 - w.tap.n0) * dt;
        const double band = w.spec->has_band_v() ? w.spec->band_v() : metrics::kNaN;
        auto r = metrics::inverterWindow(s, dt, len, p.reference.f_Hz, band);
        double i_peak = 0.0;
        for (int k = 0; k < 3; ++k) {
          auto& ph = r.phases[k];
          const auto& e = w.tap.error(t.e[k]);
          ph.e_rms_V = e.sum.rms();
          ph.e_peak_V = e.peak.value();
          // Without a line span (a window under a cycle) the fundamental is not computed: NaN.
          ph.e_line_V = e.fundamental.amplitude();
          ph.precision_margin_min_V = w.tap.minimum(t.margin_min[k]).value();
          ph.settle_s = band > 0 ? e.settle.value(dt) : metrics::kNaN;
          i_peak = std::max(i_peak, w.tap.peak(t.i_f_peak[k]).value());
        }
        r.p_W = w.tap.sum(t.p).mean();
        r.q_var = w.tap.sum(t.q).mean();
        r.i_peak_A = w.tap.peak(t.i_f_peak[0]).n == 0 ? metrics::kNaN : i_peak;
        Json wj = Json::object();
        wj.set("name", w.spec->name());
        wj.set("t0_s", w.spec->t0_s());
        wj.set("t1_s", w.spec->t1_s());
        Json phases = Json::array();
        for (int k = 0; k < 3; ++k) {
          const auto& ph = r.phases[k];
          Json pj = Json::object();
          pj.set("phase", std::string(1, "abc"[k]));
          pj.set("e_rms_V", Json::numberOrNull(ph.e_rms_V));
          pj.set("e_peak_V", Json::numberOrNull(ph.e_peak_V));
          pj.set("e_line_V", Json::numberOrNull(ph.e_line_V));
          pj.set("thd_pct", Json::numberOrNull(ph.thd_pct));
          pj.set("fsw_Hz", Json::numberOrNull(ph.fsw_Hz));
          pj.set("precision_margin_min_V", Json::numberOrNull(ph.precision_margin_min_V));
          pj.set("settle_s", Json::numberOrNull(ph.settle_s));
          phases.push(std::move(pj));
        }
        wj.set("phases", std::move(phases));
        wj.set("p_W", Json::numberOrNull(r.p_W));
        wj.set("q_var", Json::numberOrNull(r.q_var));
        wj.set("f_Hz", Json::numberOrNull(r.f_Hz));
        wj.set("i_peak_A", Json::numberOrNull(r.i_peak_A));
        if (t.f_outer >= 0) {
          const double s_n = spec.inverters(i).outer_loop().s_rated_va();
          wj.set("p_pu", Json::numberOrNull(r.p_W / s_n));
          wj.set("q_pu", Json::numberOrNull(r.q_var / s_n));
          wj.set("f_nadir_Hz", Json::numberOrNull(r.f_nadir_Hz));
          wj.set("f_nadir_t_s", Json::numberOrNull(r.f_nadir_t_s));
          wj.set("rocof_Hz_per_s", Json::numberOrNull(r.rocof_Hz_per_s));
          wj.set("rocof_window_s", w.spec->rocof_window_s());
          if (spec.inverters(i).outer_loop().mode() != OuterLoop::ISOCHRONOUS) {
            auto& sh = sharing[w.spec->name()];
            sh.names.push_back(p.name);
            sh.p.push_back(r.p_W);
            sh.q.push_back(r.q_var);
            sh.s.push_back(s_n);
          }
        }
        list.push(std::move(wj));
      }
    }
    j.set("windows", std::move(list));
    inverters.push(std::move(j));
  }
  Json out = Json::object();
  out.set("inverters", std::move(inverters));
  out.set("buses", std::move(buses));
  Json sharing_list = Json::array();
  for (const auto& w : windows) {
    auto it = sharing.find(w.spec->name());
    if (it == sharing.end() || it->second.names.size() < 2) continue;
    Json j = Json::object();
    j.set("window", w.spec->name());
    Json names = Json::array();
    for (const auto& n : it->second.names) names.push(n);
    j.set("inverters", std::move(names));
    j.set("p_error", Json::numberOrNull(metrics::sharingError(it->second.p, it->second.s)));
    j.set("q_error", Json::numberOrNull(metrics::sharingError(it->second.q, it->second.s)));
    sharing_list.push(std::move(j));
  }
  out.set("sharing", std::move(sharing_list));
  return out;
}

// ---------------------------------------------------------------------------------------------
// Run

namespace {

// Every path a run writes must fit PATH_MAX, or it would fail after the run: the working folder
// (DIR.tmp-<pid>) and the longest name inside it (COMTRADE, plots). InputError before anything.
void checkOutputPathLengths(const Case& spec, const std::string& out_dir) {
  const std::size_t inside = std::max<std::size_t>(
      spec.has_comtrade() ? spec.comtrade().path().size() + 8 : 0, kLongestPlotPath);
  const std::size_t longest = resolvedOutputDir(out_dir).size() + 16 + 1 + inside;
  if (longest >= PATH_MAX)
    throw InputError("--out '" + out_dir + "': the outputs' paths would be up to " +
                     std::to_string(longest) + " bytes long, more than the system's " +
                     std::to_string(PATH_MAX - 1) +
                     ": choose a shorter --out (or a shorter comtrade.path)");
}

// summary.json first, with room reserved for the final one (outputs.h), so a disk that fills up
// later still leaves a summary saying what happened; a killed process leaves this one.
void reserveSummary(const std::string& path, const std::string& case_name) {
  Json start = Json::object();
  start.set("case", case_name);
  start.set("status", "running");
  start.set("note",
            "written when the run started and replaced when it ends: a run that still says "
            "running was killed (SIGKILL, a second Ctrl-C, power loss)");
  reserveTextFile(path, start.dump(), kSummaryReserveBytes);
}

// The summary's short form, for a full disk where the whole one does not fit the reservation.
std::string shortSummary(const Json& s, const std::string& why) {
  Json brief = Json::object();
  for (const char* key : {"case", "status", "t_reached_s", "steps"}) brief.set(key, *s.find(key));
  brief.set("error", why);
  return brief.dump();
}

// `text` naming the folder the outputs will be in instead of their working folder `work`.
std::string inFinalFolder(std::string text, const std::string& work) {
  if (work.empty()) return text;
  const std::string target = work.substr(0, work.rfind(".tmp-"));
  for (std::size_t p = 0; (p = text.find(work, p)) != std::string::npos; p += target.size())
    text.replace(p, work.size(), target);
  return text;
}

}  // namespace

RunResult Simulation::run(const RunOptions& options) {
  Impl& m = *impl_;
  MG_ASSERT(!m.ran);  // a Simulation runs once: build another for another run
  m.ran = true;
  const auto& so = m.spec.solver();
  const bool write = !options.out_dir.empty();
  const bool plot = options.plot || m.spec.outputs().plot();
  const bool csv = write && m.spec.outputs().waveforms_csv();
  if (plot && write && !csv)
    throw InputError("--plot draws from waveforms.csv: set outputs { waveforms_csv: true }");
  // Outputs go to DIR.tmp-<pid>, renamed to DIR however the run ends (cases/outputs.h).
  struct Commit {
    std::string work, dir;
    bool force = false, done = false;
    ~Commit() {
      if (done || work.empty()) return;
      try {
        commitOutputDir(work, dir, force);
      } catch (const std::exception& e) {
        std::fprintf(stderr, "microgrid: %s\n", e.what());
      }
    }
  } commit;
  if (write) {
    checkOutputPathLengths(m.spec, options.out_dir);
    commit.work = beginOutputDir(options.out_dir, options.force);
    commit.dir = options.out_dir;
    commit.force = options.force;
  }
  const fs::path dir = commit.work;
  const std::string summary_path = (dir / "summary.json").string();

  RunResult result;
  result.out_dir = commit.work;
  std::string status = "ok";
  bool can_run = true;
  if (write) {
    try {
      reserveSummary(summary_path, m.spec.metadata().name());
      writeTextFile((dir / "case.pbtxt").string(), printCase(m.spec, m.overrides, m.origin));
    } catch (const OutputError& e) {
      status = "failed";
      result.exit_code = 1;
      result.error = e.what();
      can_run = false;
    }
  }
  Progress progress(!options.quiet, so.t_end_s());
  Recorder recorder;
  std::int64_t rows = 0;
  Json divergence;
  try {
    if (!can_run) throw OutputError(result.error);
    for (const auto& c : m.channels) recorder.addChannel(c.column, c.source);
    recorder.setDecimation(so.record_every());
    if (csv) recorder.openCsv((dir / "waveforms.csv").string());
    recorder.sample(0, 0.0);
    m.sample(0);
    while (m.solver->clock().step < m.last_step) {
      if (options.interrupt && options.interrupt->load(std::memory_order_relaxed) != 0) break;
      m.solver->step();
      const std::int64_t n = m.solver->clock().step;
      if (n % kStateCheckSteps == 0 || n == m.last_step) m.checkStates(m.solver->t_s());
      recorder.sample(n, m.solver->t_s());
      m.sample(n);
      if ((n & 1023) == 0) progress.update(m.solver->t_s());
    }
    recorder.close();
    if (m.solver->clock().step < m.last_step && options.interrupt) {
      const int sig = options.interrupt->load();
      status = "interrupted";
      result.exit_code = 128 + sig;
      result.error = std::string("interrupted by ") +
                     (sig == SIGINT    ? "SIGINT"
                      : sig == SIGTERM ? "SIGTERM"
                      : sig == SIGHUP  ? "SIGHUP"
                                       : "a signal") +
                     " at t = " + formatNumber(m.solver->t_s()) + " s";
    }
  } catch (const std::exception& e) {
    status = "failed";
    result.exit_code = 1;
    result.error = e.what();
    if (const auto* singular = dynamic_cast<const net::SingularMatrixError*>(&e))
      result.error += " (at " + m.nodeLabel(singular->column()) + ")";
    if (const auto* bad = dynamic_cast<const std::bad_alloc*>(&e))
      result.error = std::string("out of memory during the run (") + bad->what() +
                     "): fewer inverters, a shorter window or fewer probes need less";
    if (const auto* d = dynamic_cast<const DivergenceError*>(&e)) {
      status = "diverged";
      divergence = Json::object();
      divergence.set("t_s", d->t_s());
      divergence.set("where", d->where());
      divergence.set("quantity", d->quantity());
      divergence.set("value", Json::numberOrNull(d->value()));
    }
    try {
      recorder.close();
    } catch (const std::exception& e2) {
      if (result.error.find(e2.what()) == std::string::npos)  // not the same failure again
        result.error += std::string("; and waveforms.csv: ") + e2.what();
    }
  }
  progress.finish();
  const double wall = progress.elapsed();
  rows = m.solver->clock().step / so.record_every() + 1;

  // Messages name the folder the outputs will be in, not the working folder (if moving them
  // fails, that failure says where they are).
  result.error = inFinalFolder(result.error, commit.work);
  Json s = Json::object();
  s.set("case", m.spec.metadata().name());
  s.set("status", status);
  if (!result.error.empty()) s.set("error", result.error);
  if (!divergence.isNull()) s.set("divergence", divergence);
  s.set("dt_s", so.dt_s());
  s.set("t_end_s", so.t_end_s());
  s.set("t_reached_s", m.solver->t_s());
  s.set("steps", m.solver->clock().step);
  s.set("wall_s", wall);
  s.set("realtime_factor", wall > 0 ? m.solver->t_s() / wall : 0.0);
  s.set("threads", so.threads());
  s.set("factorizations", m.solver->factorizations());
  s.set("refactorizations", m.solver->refactorizations());
  s.set("topology_changes", m.solver->topologyChanges());
  Json overrides = Json::array();
  for (const auto& o : m.overrides) overrides.push(o);
  s.set("overrides", std::move(overrides));
  try {
    Json metrics = m.metricsJson();
    s.set("inverters", *metrics.find("inverters"));
    s.set("buses", *metrics.find("buses"));
    if (!metrics.find("sharing")->items().empty()) s.set("sharing", *metrics.find("sharing"));
  } catch (const std::exception& e) {
    s.set("status", "failed");
    s.set("error", std::string("metrics: ") + e.what());
    result.exit_code = 1;
  }

  // A later failure keeps "diverged" or "interrupted", which say more, and their exit code.
  auto fail = [&](const std::string& what) {
    if (result.exit_code == 0) result.exit_code = 1;
    result.error += (result.error.empty() ? "" : "; ") + inFinalFolder(what, commit.work);
    if (status == "ok") s.set("status", "failed");
    s.set("error", result.error);
  };
  if (write && m.spec.has_comtrade()) {
    try {
      std::vector<ComtradeAnalog> analog;
      for (std::size_t i = 0; i < m.ct_channels.size(); ++i) {
        const auto& c = m.ct_channels[i];
        std::string phase = c.phase;
        for (char& ch : phase) ch = static_cast<char>(std::toupper(static_cast<unsigned char>(ch)));
        analog.push_back({c.column.substr(0, c.column.size() - c.unit.size() - 1), phase, c.element,
                          c.unit, &m.ct_values[i]});
      }
      std::vector<ComtradeStatus> status_channels;
      for (std::size_t i = 0; i < m.ct_switches.size(); ++i)
        status_channels.push_back(
            {m.ct_switches[i].first + "_closed", m.ct_switches[i].first, &m.ct_status[i]});
      const std::string base = (dir / m.spec.comtrade().path()).string();
      writeComtrade(m.spec.comtrade(), base, m.spec.f_nominal_hz(),
                    m.dt * static_cast<double>(m.ct_every), m.ct_times, analog, status_channels);
      s.set("comtrade", m.spec.comtrade().path() + ".cfg");
    } catch (const std::exception& e) {
      fail(std::string("comtrade: ") + e.what());
    }
  }
  if (write && plot && !m.channels.empty()) {
    try {
      std::vector<PlotGroup> groups;
      std::map<std::string, std::size_t> index;
      for (std::size_t i = 0; i < m.channels.size(); ++i) {
        const auto& c = m.channels[i];
        auto [it, fresh] = index.emplace(c.group, groups.size());
        if (fresh)
          groups.push_back({c.group + ".png", c.element + ": " + c.quantity, c.unit, {}, {}});
        groups[it->second].columns.push_back(static_cast<int>(i) + 2);
        groups[it->second].titles.push_back(c.phase.empty() ? c.quantity : c.phase);
      }
      const auto files =
          makePlots((dir / "waveforms.csv").string(), rows, (dir / "plots").string(), groups);
      Json list = Json::array();
      for (const auto& f : files) list.push(fs::relative(f, dir).string());
      s.set("plots", std::move(list));
    } catch (const std::exception& e) {
      fail(e.what());
    }
  }
  if (write) {
    try {
      const std::string note = replaceReservedFile(summary_path, s.dump(), shortSummary(
          s, result.error.empty() ? "summary.json: the disk is full" : result.error));
      if (!note.empty()) {  // written in place: again, saying so
        fail("summary.json: " + note);
        replaceReservedFile(summary_path, s.dump(), shortSummary(s, result.error));
      }
    } catch (const std::exception& e) {
      fail(e.what());
    }
    commit.done = true;
    try {
      result.out_dir = commitOutputDir(commit.work, commit.dir, commit.force);
    } catch (const std::exception& e) {
      // Never "ok" inside the working folder: its summary says why the outputs are there (this
      // message names the working folder as it is).
      result.in_work_dir = true;
      if (result.exit_code == 0) result.exit_code = 1;
      result.error += (result.error.empty() ? "" : "; ") + std::string(e.what());
      if (status == "ok") s.set("status", "failed");
      s.set("error", result.error);
      try {
        replaceReservedFile(summary_path, s.dump(), shortSummary(s, result.error));
      } catch (const std::exception&) {
      }
    }
  }
  result.summary = std::move(s);
  return result;
}

RunResult runCase(const LoadedCase& loaded, const RunOptions& options) {
  Simulation sim(loaded);
  return sim.run(options);
}

}  // namespace mg::cases
