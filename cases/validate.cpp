// The rules of a case as a whole (checker.h): number ranges, metadata, the solver, that every
// island is grounded, threads, probes and COMTRADE; and the order in which the element kinds'
// own rules (cases/kinds/) run between them.
#include <cmath>
#include <map>
#include <set>
#include <tuple>

#include "cases/checker.h"
#include "cases/kinds.h"
#include "cases/outer_loop_params.h"
#include "cases/outputs.h"
#include "core/clock.h"
#include "core/error.h"
#include "core/format.h"

namespace mg::cases {

namespace pb = google::protobuf;

void Checker::metadata() {
  const std::string& n = c_.metadata().name();
  if (const std::string why = outputNameProblem(n, false, 200); !why.empty())
    add(P()("metadata")("name"),
        "metadata: field name '" + printable(n) + "' " + why +
            " (it names the output folder out/<name>; without metadata.name it is the case "
            "file's name)");
}

void Checker::solver() {
  const P s = P()("solver");
  const auto& v = c_.solver();
  if (!(v.dt_s() > 0)) add(s("dt_s"), "solver: field dt_s must be > 0 (got " + num(v.dt_s()) + ")");
  if (!(v.t_end_s() > 0))
    add(s("t_end_s"), "solver: field t_end_s must be > 0 (got " + num(v.t_end_s()) + ")");
  if (v.dt_s() > 0 && v.t_end_s() > 0 && v.dt_s() > v.t_end_s())
    add(s("dt_s"),
        "solver: field dt_s = " + num(v.dt_s()) + " is longer than t_end_s = " + num(v.t_end_s()));
  if (v.dt_s() > 0 && v.t_end_s() / v.dt_s() > 1e11)
    add(s("t_end_s"),
        "solver: t_end_s / dt_s = " + num(v.t_end_s() / v.dt_s()) + " steps is more than 1e11");
  if (v.record_every() < 1)
    add(s("record_every"),
        "solver: field record_every must be >= 1 (got " + std::to_string(v.record_every()) + ")");
  if (!(v.voltage_limit_pu() > 1))
    add(s("voltage_limit_pu"),
        "solver: field voltage_limit_pu must be > 1 (got " + num(v.voltage_limit_pu()) + ")");
  if (v.threads() < 1)
    add(s("threads"),
        "solver: field threads must be >= 1 (got " + std::to_string(v.threads()) + ")");
  if (v.init() == Solver::STEADY_STATE && c_.has_pcc() && !pccClosedAtStart(c_))
    add(s("init"),
        "solver: init STEADY_STATE does not model a PCC synchroniser (pcc) whose breaker is open "
        "at t = 0 (the island and the grid run at different frequencies, and the synchroniser "
        "has no equilibrium before they match): use init FLAT");
  if (v.init() == Solver::STEADY_STATE && c_.has_secondary() && c_.secondary().enabled())
    add(s("init"),
        "solver: init STEADY_STATE does not model secondary control (the load flow does not "
        "solve for the restoring offset): use init FLAT");
  if (!(c_.f_nominal_hz() > 0))
    add(P()("f_nominal_Hz"),
        "case: field f_nominal_Hz must be > 0 (got " + num(c_.f_nominal_hz()) + ")");
}

// Every island of buses needs a path to ground, or the nodal matrix is singular.
Topology::Topology(const Case& c) {
  for (const auto& b : c.buses())
    if (!b.name().empty()) index_.emplace(b.name(), static_cast<int>(index_.size()));
  parent_.resize(index_.size());
  for (std::size_t i = 0; i < parent_.size(); ++i) parent_[i] = static_cast<int>(i);
  grounded_.assign(index_.size(), false);
  touched_.assign(index_.size(), false);
}

int Topology::id(const std::string& bus) const {
  const auto it = index_.find(bus);
  return it == index_.end() ? -1 : it->second;
}

int Topology::root(int x) {
  while (parent_[x] != x) x = parent_[x] = parent_[parent_[x]];
  return x;
}

void Topology::join(const std::string& a, const std::string& b) {
  const int x = id(a), y = id(b);
  if (x >= 0 && y >= 0) parent_[root(x)] = root(y);
  touch(a);
  touch(b);
}

void Topology::ground(const std::string& bus) {
  if (id(bus) >= 0) grounded_[id(bus)] = touched_[id(bus)] = true;
}

void Topology::touch(const std::string& bus) {
  if (id(bus) >= 0) touched_[id(bus)] = true;
}

void Checker::connectivity() {
  Topology t(c_);
  const int n = t.size();
  if (n == 0) return;
  for (const ElementKind* k : elementKinds())
    if (k->connect) k->connect(c_, t);
  auto find = [&](int x) { return t.root(x); };
  auto id = [&](const std::string& b) { return t.id(b); };
  const std::vector<bool>& grounded = t.grounded();
  const std::vector<bool>& touched = t.touched();
  std::map<int, bool> island_grounded;
  for (int i = 0; i < n; ++i) island_grounded[find(i)] = island_grounded[find(i)] || grounded[i];
  std::map<int, std::vector<std::string>> floating;
  for (int i = 0; i < c_.buses_size(); ++i) {
    const auto& b = c_.buses(i);
    const int k = id(b.name());
    if (k < 0) continue;
    if (!touched[k]) {
      add(P()("buses", i),
          "bus '" + b.name() +
              "' is connected to nothing (its rows of the nodal matrix would be empty)");
    } else if (!island_grounded[find(k)]) {
      floating[find(k)].push_back(b.name());
    }
  }
  for (const auto& island : floating) {
    const std::vector<std::string>& buses = island.second;
    const std::string& first = buses.front();
    std::string list;
    for (const auto& b : buses) list += (list.empty() ? "'" : ", '") + b + "'";
    add(P()("buses",
            static_cast<int>(std::find_if(c_.buses().begin(), c_.buses().end(),
                                          [&](const Bus& b) { return b.name() == first; }) -
                             c_.buses().begin())),
        (buses.size() == 1 ? "bus " : "buses ") + list + (buses.size() == 1 ? " has" : " have") +
            " no path to ground (add a source, an inverter, a grounded load or line capacitance)");
  }
}

// The solver starts one worker thread per thread asked for (network/executor.h) the first time
// work is split: tens of thousands fail to start (std::system_error, "Resource temporarily
// unavailable", after the run has begun), and beyond the machine's cores they only spin.
void Checker::threads() {
  constexpr int kMaxThreads = 1024;
  const int n = c_.solver().threads();
  if (n > kMaxThreads)
    add(P()("solver")("threads"), "solver: field threads = " + std::to_string(n) +
                                      " is more than " + std::to_string(kMaxThreads) +
                                      " (one worker thread each; more than the machine's cores "
                                      "only wait for one another)");
}

void Checker::probes() {
  std::vector<std::pair<int, std::string>> problems;
  parseProbeList(c_, c_.probes(), "probes", &problems);
  for (const auto& [k, p] : problems) add(P()("probes", k), p);
}

void Checker::comtrade() {
  if (!c_.has_comtrade()) return;
  const auto& ct = c_.comtrade();
  const P el = P()("comtrade");
  if (ct.revision() != 1999 && ct.revision() != 2013)
    add(el("revision"), "comtrade: field revision must be 1999 or 2013 (got " +
                            std::to_string(ct.revision()) + ")");
  if (ct.revision() == 1999 &&
      (ct.format() == Comtrade::BINARY32 || ct.format() == Comtrade::FLOAT32))
    add(el("format"), "comtrade: field format " + Comtrade::Format_Name(ct.format()) +
                          " needs revision 2013 (1999 knows ASCII and BINARY)");
  if (ct.record_every() < 1)
    add(el("record_every"), "comtrade: field record_every must be >= 1 (got " +
                                std::to_string(ct.record_every()) + ")");
  if (const std::string why = outputNameProblem(ct.path(), true, 1024); !why.empty())
    add(el("path"), "comtrade: field path '" + printable(ct.path()) + "' " + why +
                        " (it is a file name, or folders and a file name, inside the output "
                        "folder)");
  if (ct.channels_size() == 0 && c_.probes_size() == 0)
    add(el("channels"), "comtrade: no channels and no probes to record");
  std::vector<std::pair<int, std::string>> problems;
  parseProbeList(c_, ct.channels(), "comtrade.channels", &problems);
  for (const auto& [k, p] : problems) add(el("channels", k), p);
  comtradeWindow();
}

// comtrade.event, pre_s, post_s: a labelled event of the run and a window around it inside it.
void Checker::comtradeWindow() {
  const auto& ct = c_.comtrade();
  const P el = P()("comtrade");
  if (ct.event().empty()) {
    for (const char* f : {"pre_s", "post_s"})
      if (ct.GetReflection()->HasField(ct, Comtrade::descriptor()->FindFieldByName(f)))
        add(el(f), std::string("comtrade: field ") + f +
                       " needs an event (field event: the label of the event to record around)");
    return;
  }
  std::vector<std::string> labels;
  int found = -1, count = 0;
  for (int i = 0; i < c_.events_size(); ++i) {
    if (c_.events(i).label().empty()) continue;
    labels.push_back(c_.events(i).label());
    if (c_.events(i).label() != ct.event()) continue;
    if (found < 0) found = i;
    ++count;
  }
  if (found < 0) {
    add(el("event"), "comtrade: field event: no event labelled '" + printable(ct.event()) +
                         "' (labels: " + nameList(labels) + ")");
  } else if (count > 1) {
    add(el("event"), "comtrade: field event: " + std::to_string(count) + " events are labelled '" +
                         ct.event() + "' (label the one to record)");
  }
  bool times_ok = true;
  for (const auto& [f, v, has] : {std::tuple{"pre_s", ct.pre_s(), ct.has_pre_s()},
                                  std::tuple{"post_s", ct.post_s(), ct.has_post_s()}}) {
    if (!has)
      add(el(f), std::string("comtrade: field ") + f + " must be set with an event");
    else if (!(v >= 0))
      add(el(f), std::string("comtrade: field ") + f + " must be >= 0 (got " + num(v) + ")");
    times_ok = times_ok && has && v >= 0;
  }
  const auto& so = c_.solver();
  if (found < 0 || count > 1 || !times_ok || !(so.dt_s() > 0) || !(so.t_end_s() > 0)) return;
  // On steps, as the run records (Model::planComtrade).
  const double dt = so.dt_s(), t = c_.events(found).t_s();
  const long long n = std::llround(t / dt), last = std::llround(so.t_end_s() / dt);
  const std::string at =
      "comtrade: the record window around event '" + ct.event() + "' at " + forPeople(t) + " s";
  if (n >= last && tEndOverridden(s_))
    add(el("event"), at + " is outside the run: the override of solver.t_end_s (" +
                         forPeople(so.t_end_s()) + " s) ends it at or before the event");
  else if (n - std::llround(ct.pre_s() / dt) < 0)
    add(el("pre_s"), at + " starts before t = 0: pre_s = " + num(ct.pre_s()) + " is more than " +
                         forPeople(t) + " s");
  else if (n + std::llround(ct.post_s() / dt) > last)
    add(el("post_s"), at + " ends after t_end_s = " + forPeople(so.t_end_s()) + " s: post_s = " +
                          num(ct.post_s()) + " is more than " + forPeople(so.t_end_s() - t) + " s");
}

// outputs.snapshot_at_s: 0 (none), or a step of the run after t = 0.
void Checker::outputs() {
  const double t = c_.outputs().snapshot_at_s();
  const auto& so = c_.solver();
  if (t == 0 || !(so.dt_s() > 0) || !(so.t_end_s() > 0)) return;
  const P el = P()("outputs")("snapshot_at_s");
  const Clock clock{so.dt_s(), 0};
  if (t < 0 || t > so.t_end_s())
    add(el, "outputs: field snapshot_at_s = " + num(t) +
                " must be in (0, t_end_s = " + num(so.t_end_s()) + "] (0: no snapshot)" +
                (tEndOverridden(s_) && t > so.t_end_s()
                     ? ": the override of solver.t_end_s ends the run before it (add --set "
                       "outputs.snapshot_at_s=0, or a time before the end)"
                     : ""));
  else if (!clock.divides(t))
    add(el, "outputs: field snapshot_at_s = " + num(t) + " is not a whole multiple of dt_s = " +
                num(so.dt_s()) + " (the snapshot is taken between steps)");
}

// Every number of the case: finite, and 0 or within [1e-30, 1e30] in magnitude, so no product
// or determinant of them over- or underflows into an assertion or a silent Inf in the matrix.
void Checker::ranges(const pb::Message& m, FieldPath& path) {
  std::vector<const pb::FieldDescriptor*> fields;
  const auto* r = m.GetReflection();
  r->ListFields(m, &fields);
  for (const auto* f : fields) {
    const int n = f->is_repeated() ? r->FieldSize(m, f) : 1;
    for (int i = 0; i < n; ++i) {
      path.push_back({f, f->is_repeated() ? i : -1});
      if (f->cpp_type() == pb::FieldDescriptor::CPPTYPE_MESSAGE) {
        ranges(f->is_repeated() ? r->GetRepeatedMessage(m, f, i) : r->GetMessage(m, f), path);
      } else if (f->cpp_type() == pb::FieldDescriptor::CPPTYPE_DOUBLE ||
                 f->cpp_type() == pb::FieldDescriptor::CPPTYPE_FLOAT) {
        const double v =
            f->cpp_type() == pb::FieldDescriptor::CPPTYPE_DOUBLE
                ? (f->is_repeated() ? r->GetRepeatedDouble(m, f, i) : r->GetDouble(m, f))
                : (f->is_repeated() ? r->GetRepeatedFloat(m, f, i) : r->GetFloat(m, f));
        if (!std::isfinite(v))
          problems_.push_back(sources().where(path) + ": " + pathText(path) +
                              " must be finite (got " + num(v) + ")");
        else if (v != 0 && (std::abs(v) < 1e-30 || std::abs(v) > 1e30))
          problems_.push_back(sources().where(path) + ": " + pathText(path) + " = " + num(v) +
                              " is out of range (a value is 0 or between 1e-30 and 1e30 in "
                              "magnitude)");
      }
      path.pop_back();
    }
  }
}

std::vector<std::string> Checker::run() {
  {
    FieldPath path;
    ranges(c_, path);
  }
  // A value that is not finite or out of range would make every check that uses it (steps, event
  // times against t_end_s, ...) report other fields falsely: report those values alone.
  if (!problems_.empty()) return problems_;
  metadata();
  solver();
  for (const ElementKind* k : elementKinds())
    if (k->validate) k->validate(*this);
  connectivity();
  // Conditioning needs the network step and the frequency (reported by solver() if invalid).
  if (c_.solver().dt_s() > 0 && c_.f_nominal_hz() > 0)
    for (const ElementKind* k : elementKinds())
      if (k->condition) k->condition(*this);
  threads();
  validateEvents(*this);
  validateWindows(*this);
  probes();
  comtrade();
  outputs();
  return problems_;
}

std::vector<std::string> validate(const Case& spec, const SourceMap& sources) {
  return Checker(spec, sources).run();
}

}  // namespace mg::cases
