// microgrid._core: the simulator as a Python extension (pybind11). python/microgrid/__init__.py
// is the API researchers use (docs/python.md); this file is the thin layer under it:
//  - case checks: parse, overrides, validation problems, design warnings (cases/case_loader.h);
//  - Simulation: a built case run in parts (cases/build.h start / advance / apply / finish), the
//    stepping done with the GIL released in pieces of about 50 ms of wall time, Python's signal
//    handlers run between them (Ctrl-C raises KeyboardInterrupt with the run at a step boundary);
//  - Result: the recorded channels as read-only numpy arrays over the run's own memory (no
//    copy), summary.json's text, the exit code and the error;
//  - sweeps (cases/sweep.h) run on a worker thread while this one polls the signals.
// mg::InputError becomes microgrid.InputError (a ValueError) whose .problems lists the CLI's
// messages, one per problem.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdint>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include <google/protobuf/text_format.h>
#include <google/protobuf/util/json_util.h>

#include "cases/build.h"
#include "cases/case_loader.h"
#include "cases/default_case.h"
#include "cases/health.h"
#include "cases/json.h"
#include "cases/outputs.h"
#include "cases/overrides.h"
#include "cases/sweep.h"
#include "core/error.h"
#include "core/format.h"

namespace py = pybind11;
namespace mc = mg::cases;

namespace {

PyObject* g_input_error = nullptr;  // microgrid.InputError, owned by the module

// Stepping pieces are sized to about this much wall time, so Ctrl-C is seen within it.
constexpr double kPieceSeconds = 0.05;

// --- Cases --------------------------------------------------------------------------------

// Parses the text (InputError on a syntax error, an unknown field or value) and applies the
// overrides in order (InputError naming the one that fails).
void checkOverrides(const std::string& text, const std::string& display,
                    const std::vector<std::string>& overrides) {
  mc::SourceMap sources;
  sources.file = display;
  mc::Case spec = mc::parseCase(text, sources);
  for (const std::string& o : overrides) mc::applyOverrides(spec, o);
}

// Every problem of the case as loaded (parse, overrides, validation); empty if it is valid.
std::vector<std::string> caseProblems(const std::string& text, const std::string& display,
                                      const std::string& default_name,
                                      const std::vector<std::string>& overrides) {
  try {
    mc::loadCaseText(text, display, overrides, default_name);
  } catch (const mg::InputError& e) {
    return e.problems();
  }
  return {};
}

// The design warnings of `microgrid validate` (ripple, LC resonance, step); InputError if the
// case is not valid.
std::vector<std::string> caseWarnings(const std::string& text, const std::string& display,
                                      const std::string& default_name,
                                      const std::vector<std::string>& overrides) {
  return mc::designWarnings(mc::loadCaseText(text, display, overrides, default_name).spec);
}

// The case as it would run (text format, defaults filled in, overrides applied).
std::string caseAsRun(const std::string& text, const std::string& display,
                      const std::string& default_name, const std::vector<std::string>& overrides) {
  const mc::LoadedCase c = mc::loadCaseText(text, display, overrides, default_name);
  return mc::printCase(c.spec, c.overrides, display);
}

// An event from text format ("reference { inverter: 'inv1' v_rms_V: 55 }") or JSON (a dict's
// json.dumps); InputError "apply: event: ..." if it does not parse.
mc::Event parseEvent(const std::string& text, bool json) {
  mc::Event e;
  if (json) {
    const auto status = google::protobuf::util::JsonStringToMessage(text, &e);
    if (!status.ok())
      throw mg::InputError("apply: event: " + std::string(status.message()) +
                           " (an event is a dict of one action, e.g. {'reference': {'inverter': "
                           "'inv1', 'v_rms_V': 55}}; case.proto, message Event)");
  } else {
    mc::parseTextProto(text, "apply: event", e);
  }
  return e;
}

// --- Results ------------------------------------------------------------------------------

// What a finished run returns: the simulation (whose recorder holds the rows) and its result.
// NOLINT below: as for RunResult (cases/build.h), clang-tidy 14 takes the nlohmann::json
// member's implicit noexcept move for a throwing one.
struct Result {  // NOLINT(bugprone-exception-escape)
  std::shared_ptr<mc::Simulation> sim;
  mc::RunResult run;
  std::string summary_text;

  const mg::Recorder& recorder() const { return *sim->recorder(); }
};

// A read-only numpy view of `values`, kept alive by `owner` (the Result).
py::array view(const std::vector<double>& values, const py::object& owner) {
  py::array_t<double> a({static_cast<py::ssize_t>(values.size())}, {sizeof(double)}, values.data(),
                        owner);
  a.attr("flags").attr("writeable") = false;
  return a;
}

// --- Simulation ---------------------------------------------------------------------------

class Simulation {
 public:
  Simulation(const std::string& text, const std::string& display, const std::string& path,
             const std::string& default_name, const std::vector<std::string>& overrides,
             const std::optional<std::vector<std::string>>& probes, const std::string& out,
             bool force, bool quiet, bool plot, const std::string& from_snapshot) {
    mc::LoadedCase loaded =
        mc::loadCaseText(text, display, overrides, default_name, probes ? &*probes : nullptr);
    loaded.path = path;
    name_ = loaded.spec.metadata().name();
    t_end_ = loaded.spec.solver().t_end_s();
    sim_ = std::make_shared<mc::Simulation>(loaded);
    mc::RunOptions o;
    o.out_dir = out;
    o.force = force;
    o.quiet = quiet;
    o.plot = plot;
    o.interrupt = &interrupt_;
    o.keep_in_memory = true;
    o.from_snapshot = from_snapshot;
    sim_->start(o);
  }

  ~Simulation() {
    // Dropped before finish(): the outputs still written (the run "interrupted" where it is).
    if (!result_) {
      try {
        sim_->finish();
      } catch (const std::exception& e) {
        std::fprintf(stderr, "microgrid: %s\n", e.what());
      }
    }
  }
  Simulation(const Simulation&) = delete;
  Simulation& operator=(const Simulation&) = delete;

  // Steps to the step of t_s (at most the case's end); false once the stepping has ended.
  bool runUntil(double t_s) {
    const std::unique_lock lock = hold("run_until");
    const double dt = sim_->dt_s();
    if (!std::isfinite(t_s) || t_s > t_end_ + 0.5 * dt)
      throw mg::InputError("run_until(" + mc::formatNumber(t_s) +
                           "): the case ends at solver.t_end_s = " + mc::formatNumber(t_end_) +
                           " s");
    const auto target = static_cast<std::int64_t>(std::llround(t_s / dt));
    if (target < sim_->step())
      throw mg::InputError("run_until(" + mc::formatNumber(t_s) + "): the simulation is at t = " +
                           mg::forPeople(sim_->t_s()) + " s already (it cannot step back)");
    interrupted_ = false;
    while (sim_->stepping() && sim_->step() < target) {
      const std::int64_t to = std::min(target, sim_->step() + piece_);
      double wall = 0.0;
      {
        py::gil_scoped_release release;
        const auto t0 = std::chrono::steady_clock::now();
        sim_->advance(to);
        wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      }
      if (wall < 0.5 * kPieceSeconds && piece_ < (std::int64_t{1} << 40)) piece_ *= 2;
      if (wall > 2.0 * kPieceSeconds && piece_ > 1) piece_ /= 2;
      if (PyErr_CheckSignals() != 0) {  // KeyboardInterrupt (or a handler's exception) is set
        interrupted_ = true;
        throw py::error_already_set();
      }
    }
    return sim_->stepping();
  }

  void apply(const std::string& text, bool json) {
    const std::unique_lock lock = hold("apply");
    sim_->apply(parseEvent(text, json));
  }

  // The probe's channels and their values now.
  std::vector<std::pair<std::string, double>> get(const std::string& probe) {
    const std::unique_lock lock = hold("get");
    auto it = probes_.find(probe);
    if (it == probes_.end()) it = probes_.emplace(probe, sim_->channels(probe)).first;
    std::vector<std::pair<std::string, double>> out;
    for (const auto& [column, source] : it->second) out.emplace_back(column, *source);
    return out;
  }

  std::shared_ptr<Result> finish() {
    const std::unique_lock lock = hold("finish");
    if (result_) return result_;
    // A run stopped by Ctrl-C in run_until (and not resumed) is interrupted by SIGINT.
    if (interrupted_) interrupt_.store(SIGINT);
    auto r = std::make_shared<Result>();
    r->sim = sim_;
    r->run = sim_->finish();
    r->summary_text = mc::jsonText(r->run.summary);
    result_ = r;
    return r;
  }

  double t_s() const { return sim_->t_s(); }
  double dt_s() const { return sim_->dt_s(); }
  double tEnd() const { return t_end_; }
  std::int64_t step() const { return sim_->step(); }
  bool stepping() const { return sim_->stepping(); }
  const std::string& name() const { return name_; }
  std::vector<std::string> columns() const { return sim_->recorder()->names(); }

 private:
  // One call at a time: the stepping runs without the GIL, so another Python thread could
  // call in meanwhile.
  std::unique_lock<std::mutex> hold(const char* what) {
    std::unique_lock lock(busy_, std::try_to_lock);
    if (!lock.owns_lock())
      throw std::runtime_error(std::string("Simulation.") + what +
                               ": the simulation is busy in another thread");
    return lock;
  }

  std::shared_ptr<mc::Simulation> sim_;
  std::shared_ptr<Result> result_;
  std::atomic<int> interrupt_{0};
  bool interrupted_ = false;
  std::int64_t piece_ = 1024;  // steps per piece, adapted to kPieceSeconds
  std::string name_;
  double t_end_ = 0.0;
  std::map<std::string, std::vector<std::pair<std::string, const double*>>> probes_;
  std::mutex busy_;
};

// --- Sweeps -------------------------------------------------------------------------------

struct SweepRun {
  int exit_code = 0;
  std::string out_dir, table;  // the folder and its sweep.csv
};

// Runs the sweep (a file, or a JSON message with relative paths against `folder`) on a worker
// thread while this one runs Python's signal handlers every 50 ms; a KeyboardInterrupt stops the
// running cases after their step and starts no more, then is raised here.
SweepRun runSweep(const std::optional<std::string>& path, const std::optional<std::string>& json,
                  const std::string& folder, const std::optional<std::string>& out, int jobs,
                  bool force, bool quiet, bool plot) {
  mc::LoadedSweep sw;
  if (path) {
    sw = mc::loadSweep(*path);
  } else {
    mc::Sweep spec;
    const auto status = google::protobuf::util::JsonStringToMessage(json.value_or("{}"), &spec);
    if (!status.ok())
      throw mg::InputError("sweep: " + std::string(status.message()) +
                           " (sweep.proto, message Sweep)");
    sw = mc::loadSweepSpec(spec, "sweep", folder);
  }
  // The command line's default folder: out/<name>, the name being the sweep's or its file's.
  std::string name = sw.spec.name();
  if (name.empty() && path) name = std::filesystem::path(*path).stem().string();
  if (!out && name.empty())
    throw mg::InputError(
        "sweep: give the sweep a name (it names the output folder out/<name>) "
        "or out=");
  if (!out)
    if (const std::string why = mc::outputNameProblem(name, false, 200); !why.empty())
      throw mg::InputError("sweep: the sweep's name '" + name + "' " + why + ": set name or out=");
  SweepRun r;
  r.out_dir = out.value_or("out/" + name);
  std::atomic<int> interrupt{0};
  mc::SweepOptions o;
  o.out_dir = r.out_dir;
  o.jobs = jobs;
  o.force = force;
  o.quiet = quiet;
  o.plot = plot;
  o.interrupt = &interrupt;
  std::exception_ptr failure;
  std::atomic<bool> done{false};
  bool signalled = false;
  py::object signal_error;
  {
    py::gil_scoped_release release;
    std::thread worker([&] {
      try {
        r.exit_code = mc::runSweep(sw, o);
      } catch (...) {
        failure = std::current_exception();
      }
      done.store(true);
    });
    while (!done.load()) {
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
      py::gil_scoped_acquire acquire;
      if (!signalled && PyErr_CheckSignals() != 0) {
        signalled = true;
        interrupt.store(SIGINT);
        py::error_already_set e;  // fetched: raised again after the join
        signal_error = py::reinterpret_borrow<py::object>(e.value());
      }
    }
    worker.join();
  }
  if (failure) std::rethrow_exception(failure);
  if (signalled) {
    signal_error.attr("out_dir") = r.out_dir;  // where the table so far is
    PyErr_SetObject(reinterpret_cast<PyObject*>(Py_TYPE(signal_error.ptr())), signal_error.ptr());
    throw py::error_already_set();
  }
  return r;
}

}  // namespace

PYBIND11_MODULE(_core, m) {
  m.doc() = "microgrid's C++ core (use the microgrid package, python/microgrid/__init__.py)";
  g_input_error = PyErr_NewExceptionWithDoc(
      "microgrid.InputError",
      "Invalid input: a case, an override, a probe, an event or an option. str() is the "
      "command line's message; .problems lists one message per problem.",
      PyExc_ValueError, nullptr);
  m.attr("InputError") = py::handle(g_input_error);
  // By value: pybind11's translator type is void (*)(std::exception_ptr).
  py::register_exception_translator([](std::exception_ptr p) {  // NOLINT(performance-*)
    try {
      if (p) std::rethrow_exception(p);
    } catch (const mg::InputError& e) {
      py::object err = py::reinterpret_borrow<py::object>(g_input_error)(e.what());
      err.attr("problems") = py::cast(e.problems());
      PyErr_SetObject(g_input_error, err.ptr());
    }
  });

  m.attr("default_case_text") = mc::kDefaultCaseText;
  m.def("check_overrides", &checkOverrides, py::arg("text"), py::arg("display"),
        py::arg("overrides"));
  m.def("case_problems", &caseProblems, py::arg("text"), py::arg("display"),
        py::arg("default_name"), py::arg("overrides"));
  m.def("case_warnings", &caseWarnings, py::arg("text"), py::arg("display"),
        py::arg("default_name"), py::arg("overrides"));
  m.def("case_as_run", &caseAsRun, py::arg("text"), py::arg("display"), py::arg("default_name"),
        py::arg("overrides"));
  m.def(
      "read_input_file",
      [](const std::string& path) { return mc::readInputFile(path, "case file"); },
      py::arg("path"));

  py::class_<Result, std::shared_ptr<Result>>(m, "Result")
      .def_property_readonly("exit_code", [](const Result& r) { return r.run.exit_code; })
      .def_property_readonly("error", [](const Result& r) { return r.run.error; })
      .def_property_readonly("out_dir", [](const Result& r) { return r.run.out_dir; })
      .def_property_readonly("summary_text", [](const Result& r) { return r.summary_text; })
      .def_property_readonly("columns", [](const Result& r) { return r.recorder().names(); })
      .def_property_readonly("t",
                             [](const py::object& self) {
                               return view(self.cast<Result&>().recorder().times(), self);
                             })
      .def(
          "column",
          [](const py::object& self, const std::string& name) {
            const mg::Recorder& rec = self.cast<Result&>().recorder();
            return view(rec.samples(rec.channelIndex(name)), self);
          },
          py::arg("name"));

  py::class_<Simulation>(m, "Simulation")
      .def(py::init<const std::string&, const std::string&, const std::string&, const std::string&,
                    const std::vector<std::string>&, const std::optional<std::vector<std::string>>&,
                    const std::string&, bool, bool, bool, const std::string&>(),
           py::arg("text"), py::arg("display"), py::arg("path"), py::arg("default_name"),
           py::arg("overrides"), py::arg("probes"), py::arg("out"), py::arg("force"),
           py::arg("quiet"), py::arg("plot"), py::arg("from_snapshot"))
      .def("run_until", &Simulation::runUntil, py::arg("t_s"))
      .def("apply", &Simulation::apply, py::arg("text"), py::arg("json"))
      .def("get", &Simulation::get, py::arg("probe"))
      .def("finish", &Simulation::finish)
      .def_property_readonly("t", &Simulation::t_s)
      .def_property_readonly("dt", &Simulation::dt_s)
      .def_property_readonly("t_end", &Simulation::tEnd)
      .def_property_readonly("step", &Simulation::step)
      .def_property_readonly("stepping", &Simulation::stepping)
      .def_property_readonly("name", &Simulation::name)
      .def_property_readonly("columns", &Simulation::columns);

  py::class_<SweepRun>(m, "SweepRun")
      .def_readonly("exit_code", &SweepRun::exit_code)
      .def_readonly("out_dir", &SweepRun::out_dir);
  m.def("run_sweep", &runSweep, py::arg("path"), py::arg("json"), py::arg("folder"), py::arg("out"),
        py::arg("jobs"), py::arg("force"), py::arg("quiet"), py::arg("plot"));
}
