#include "cases/outputs.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <set>
#include <sstream>

#include <google/protobuf/io/tokenizer.h>
#include <google/protobuf/text_format.h>

#include "core/error.h"

namespace mg::cases {

namespace fs = std::filesystem;

namespace {

// write(2) all of `text` to `fd` at `offset` (or appending when offset < 0); errno on failure.
int writeAll(int fd, const std::string& text, off_t offset) {
  std::size_t done = 0;
  while (done < text.size()) {
    const ssize_t n = offset < 0 ? ::write(fd, text.data() + done, text.size() - done)
                                 : ::pwrite(fd, text.data() + done, text.size() - done,
                                            offset + static_cast<off_t>(done));
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return n < 0 ? errno : ENOSPC;
    done += static_cast<std::size_t>(n);
  }
  return 0;
}

}  // namespace

void writeTextFile(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".tmp";
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) throw OutputError("cannot write '" + path + "': " + std::strerror(errno));
  int err = writeAll(fd, text, -1);
  if (::close(fd) != 0 && err == 0) err = errno;
  if (err != 0) {
    ::unlink(tmp.c_str());
    throw OutputError("cannot write '" + path + "': " + std::strerror(err));
  }
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    err = errno;
    ::unlink(tmp.c_str());
    throw OutputError("cannot write '" + path + "': " + std::strerror(err));
  }
}

void reserveTextFile(const std::string& path, const std::string& text, std::size_t reserve_bytes) {
  std::string padded = text;
  if (padded.size() < reserve_bytes) {
    padded.resize(reserve_bytes - 1, ' ');
    padded += '\n';
  }
  writeTextFile(path, padded);
}

std::string replaceReservedFile(const std::string& path, const std::string& text,
                                const std::string& short_text) {
  std::string first_error;
  try {
    writeTextFile(path, text);
    return "";
  } catch (const OutputError& e) {
    first_error = e.what();
  }
  // In place: the reserved blocks are already allocated, so this needs no free space.
  struct stat st {};
  const int fd = ::open(path.c_str(), O_WRONLY | O_CLOEXEC);
  if (fd < 0 || ::fstat(fd, &st) != 0) {
    if (fd >= 0) ::close(fd);
    throw OutputError(first_error + "; and the reserved file cannot be opened");
  }
  const auto reserved = static_cast<std::size_t>(st.st_size);
  const bool whole = text.size() <= reserved;
  std::string body = whole ? text : short_text;
  if (body.size() > reserved) body.resize(reserved);  // never grow it: that needs space
  if (body.size() < reserved) {
    body.resize(reserved - 1, ' ');
    body += '\n';
  }
  const int err = writeAll(fd, body, 0);
  ::close(fd);
  if (err != 0) throw OutputError(first_error + "; and writing it in place failed too");
  return first_error + (whole ? " (written in place, in the space reserved at the start)"
                              : " (a short summary was written in the space reserved at the "
                                "start: status and error only)");
}

namespace {

bool isEmptyDir(const fs::path& dir) {
  std::error_code ec;
  return fs::is_directory(dir, ec) && fs::directory_iterator(dir, ec) == fs::directory_iterator();
}

bool endsWith(const std::string& s, const std::string& tail) {
  return s.size() >= tail.size() && s.compare(s.size() - tail.size(), tail.size(), tail) == 0;
}

// "sweep_shard_3_of_8.csv"
bool isShardTable(const std::string& n) {
  if (n.rfind("sweep_shard_", 0) != 0 || !endsWith(n, ".csv")) return false;
  const std::string mid = n.substr(12, n.size() - 16);
  const auto of = mid.find("_of_");
  auto digits = [](const std::string& d) {
    return !d.empty() &&
           std::all_of(d.begin(), d.end(), [](char c) { return c >= '0' && c <= '9'; });
  };
  return of != std::string::npos && digits(mid.substr(0, of)) && digits(mid.substr(of + 4));
}

bool isOwnTopFile(std::string n) {
  if (endsWith(n, ".tmp")) n.resize(n.size() - 4);  // writeTextFile's temporary
  return n == "case.pbtxt" || n == "summary.json" || n == "waveforms.csv" ||
         n == "decoupling.csv" || n == "sweep.csv" || isShardTable(n);
}

bool isOwnPlotFile(const std::string& n) {
  return endsWith(n, ".png") || endsWith(n, ".dat") || endsWith(n, ".dat.tmp") || n == "plots.gp" ||
         n == "plots.gp.tmp" || n == "gnuplot.log";
}

// The COMTRADE base path (relative) that the folder's case.pbtxt names, or "".
std::string comtradeBase(const fs::path& dir) {
  std::ifstream in(dir / "case.pbtxt", std::ios::binary);
  if (!in) return "";
  std::ostringstream text;
  text << in.rdbuf();
  if (text.str().size() > (std::size_t{64} << 20)) return "";
  // Without the field's name there is no COMTRADE record (a generated 10000-inverter case is
  // 17 MB of text: parsing it took a third of a second of every --force run over its folder).
  if (text.str().find("comtrade") == std::string::npos) return "";
  Case c;
  google::protobuf::TextFormat::Parser parser;
  struct Quiet : google::protobuf::io::ErrorCollector {
    void AddError(int, google::protobuf::io::ColumnNumber, const std::string&) override {}
  } quiet;
  parser.RecordErrorsTo(&quiet);
  if (!parser.ParseFromString(text.str(), &c) || !c.has_comtrade()) return "";
  const std::string& p = c.comtrade().path();
  return outputNameProblem(p, true, 4096).empty() ? p : "";
}

// Appends to `foreign` (relative to `top`) every entry of `dir` that microgrid does not write into
// a folder of its own (checkOutputDir's rule); `marker` becomes true if `dir` holds one of a run's,
// a sweep's or a decouple study's own files.
void foreignEntries(const fs::path& top, const fs::path& dir, std::vector<std::string>& foreign,
                    bool& marker, int depth) {
  std::error_code ec;
  const std::string ct = comtradeBase(dir);
  std::set<std::string> ct_files, ct_dirs;
  if (!ct.empty()) {
    ct_files = {ct + ".cfg", ct + ".dat", ct + ".cfg.tmp"};
    for (fs::path p = fs::path(ct).parent_path(); !p.empty(); p = p.parent_path())
      ct_dirs.insert(p.string());
  }
  // Walks the COMTRADE sub-folders of this run folder, checking each entry's path.
  std::function<void(const fs::path&, const std::string&)> walk = [&](const fs::path& d,
                                                                      const std::string& rel) {
    for (fs::directory_iterator it(d, ec), end; !ec && it != end; it.increment(ec)) {
      const std::string name = it->path().filename().string();
      const std::string r = rel.empty() ? name : rel + "/" + name;
      const bool is_dir = it->symlink_status(ec).type() == fs::file_type::directory;
      const fs::path shown = fs::relative(it->path(), top, ec);
      if (rel.empty() && !is_dir && isOwnTopFile(name)) {
        marker = marker || name == "case.pbtxt" || name == "decoupling.csv" || name == "sweep.csv";
        continue;
      }
      if (!is_dir && ct_files.count(r)) continue;
      if (is_dir && ct_dirs.count(r)) {
        walk(it->path(), r);
        continue;
      }
      if (rel.empty() && is_dir && name == "plots") {
        for (fs::directory_iterator p(it->path(), ec), pend; !ec && p != pend; p.increment(ec))
          if (p->symlink_status(ec).type() == fs::file_type::directory ||
              !isOwnPlotFile(p->path().filename().string()))
            foreign.push_back(fs::relative(p->path(), top, ec).string());
        continue;
      }
      if (rel.empty() && is_dir && depth == 0) {
        // A sweep's case_* folder or a decouple study's variant folder: a run folder itself.
        bool sub_marker = false;
        std::vector<std::string> sub;
        foreignEntries(top, it->path(), sub, sub_marker, depth + 1);
        if (sub_marker && fs::is_regular_file(it->path() / "case.pbtxt", ec)) {
          foreign.insert(foreign.end(), sub.begin(), sub.end());
          marker = true;
          continue;
        }
      }
      foreign.push_back(shown.string() + (is_dir ? "/" : ""));
    }
  };
  walk(dir, "");
  if (ec) foreign.push_back(fs::relative(dir, top, ec).string() + " (cannot be read)");
}

std::string listOf(const std::vector<std::string>& names) {
  std::string s;
  for (std::size_t k = 0; k < names.size() && k < 10; ++k) s += (k ? ", " : "") + names[k];
  if (names.size() > 10) s += ", ... (" + std::to_string(names.size()) + " in all)";
  return s;
}

// The folder `dir` names, resolved (checkOutputDir's rule); InputError if it is refused.
fs::path resolveOutputDir(const std::string& dir) {
  if (dir.empty()) throw InputError("--out: the folder name is empty");
  std::error_code ec;
  const fs::path cwd = fs::canonical(fs::current_path(ec), ec);
  if (ec) throw InputError("--out '" + dir + "': the current folder cannot be resolved");
  fs::path abs = fs::path(dir).is_absolute() ? fs::path(dir) : cwd / dir;
  const fs::path lexical = abs.lexically_normal();
  // A dangling link would be replaced by the rename at the end: refuse it.
  fs::path link = lexical;
  if (!link.has_filename()) link = link.parent_path();
  const auto lst = fs::symlink_status(link, ec);
  if (!ec && fs::is_symlink(lst) && !fs::exists(link, ec))
    throw InputError("--out '" + dir + "': is a symbolic link to '" +
                     fs::read_symlink(link, ec).string() +
                     "', which does not exist: create that folder or choose another --out");
  fs::path target = fs::weakly_canonical(abs, ec);
  if (ec) throw InputError("--out '" + dir + "': cannot be resolved (" + ec.message() + ")");
  if (!target.has_filename()) target = target.parent_path();
  for (const fs::path& p : {lexical, target}) {
    fs::path q = p;
    if (!q.has_filename()) q = q.parent_path();
    auto [a, b] = std::mismatch(q.begin(), q.end(), cwd.begin(), cwd.end());
    if (a == q.end())
      throw InputError("--out '" + dir + "': is the current folder or one above it (" + q.string() +
                       "): choose another --out");
  }
  const std::string name = target.filename().string();
  if (name.size() + 24 > 255)
    throw InputError("--out '" + dir + "': the folder name is " + std::to_string(name.size()) +
                     " bytes long; at most 231 (with the .tmp-<pid> of the working folder, a "
                     "name is at most 255 bytes)");
  return target;
}

bool writable(const fs::path& p) { return ::access(p.c_str(), W_OK | X_OK) == 0; }

}  // namespace

std::string outputNameProblem(const std::string& name, bool allow_slash, std::size_t max_bytes) {
  if (name.empty()) return "is empty";
  if (name.size() > max_bytes)
    return "is " + std::to_string(name.size()) + " bytes long (at most " +
           std::to_string(max_bytes) + ")";
  if (name[0] == '/') return "is an absolute path (it must stay inside the output folder)";
  for (unsigned char c : name) {
    if (c < 0x20 || c == 0x7f) return "holds a control character";
    if (c == '\\') return "holds a '\\' (use '/' between folders)";
    if (c == '/' && !allow_slash) return "holds a '/' (it must be a plain name, not a path)";
  }
  std::size_t start = 0;
  while (start <= name.size()) {
    const std::size_t end = std::min(name.find('/', start), name.size());
    const std::string part = name.substr(start, end - start);
    if (part.empty()) return "has an empty part (a '/' at the end, or '//')";
    if (part == "." || part == "..")
      return "has a '" + part + "' part (it must stay inside the output folder)";
    if (part[0] == '.') return "makes a hidden name ('" + part + "' starts with '.')";
    if (part.size() > 200)
      return "has a part of " + std::to_string(part.size()) + " bytes (at most 200)";
    start = end + 1;
  }
  return "";
}

std::string resolvedOutputDir(const std::string& dir) { return resolveOutputDir(dir).string(); }

void checkOutputDir(const std::string& dir, bool force) {
  const fs::path p = resolveOutputDir(dir);
  std::error_code ec;
  const auto st = fs::status(p, ec);
  const fs::path parent = p.parent_path();
  if (!fs::exists(st)) {
    fs::path existing = parent;
    while (!existing.empty() && !fs::exists(existing, ec)) existing = existing.parent_path();
    if (!fs::is_directory(existing, ec))
      throw InputError("--out '" + dir + "': '" + existing.string() +
                       "' is not a folder: choose another --out");
    if (!writable(existing))
      throw InputError("--out '" + dir + "': cannot create it in '" + existing.string() + "' (" +
                       std::strerror(errno) + "): choose another --out");
    return;
  }
  if (!fs::is_directory(st))
    throw InputError("--out '" + dir + "': exists and is not a folder: choose another --out");
  if (!writable(parent))
    throw InputError("--out '" + dir + "': its parent folder '" + parent.string() +
                     "' cannot be written (" + std::strerror(errno) +
                     "), so the outputs could not be put in place: choose another --out");
  if (isEmptyDir(p)) return;
  if (!force)
    throw InputError("--out '" + dir +
                     "': the folder exists and is not empty (a previous run?): choose another "
                     "--out, or add --force to replace it");
  std::vector<std::string> foreign;
  bool marker = false;
  foreignEntries(p, p, foreign, marker, 0);
  if (!foreign.empty())
    throw InputError("--out '" + dir +
                     "': --force replaces only what microgrid writes, and the folder also holds " +
                     listOf(foreign) + ": move them away or choose another --out");
  if (!marker)
    throw InputError("--out '" + dir +
                     "': --force replaces only a folder microgrid wrote (holding case.pbtxt, a "
                     "sweep's case_* folders or a decouple study's decoupling.csv), and this one "
                     "is not: choose another --out");
  struct stat self {
  }, up{};
  if (::stat(p.c_str(), &self) == 0 && ::stat(parent.c_str(), &up) == 0 && self.st_dev != up.st_dev)
    throw InputError("--out '" + dir +
                     "': is a mount point, which cannot be replaced: choose another --out");
  for (fs::recursive_directory_iterator it(p, ec), end; !ec && it != end; it.increment(ec)) {
    if (it->symlink_status(ec).type() != fs::file_type::directory) continue;
    if (!writable(it->path()))
      throw InputError("--out '" + dir + "': --force cannot remove the old outputs in '" +
                       it->path().string() + "' (" + std::strerror(errno) +
                       "): choose another --out");
  }
  if (!writable(p))
    throw InputError("--out '" + dir + "': --force cannot remove the old outputs (" +
                     std::strerror(errno) + "): choose another --out");
}

std::string beginOutputDir(const std::string& dir, bool force) {
  checkOutputDir(dir, force);
  const fs::path p = resolveOutputDir(dir);
  const fs::path work = p.string() + ".tmp-" + std::to_string(::getpid());
  std::error_code ec;
  fs::remove_all(work, ec);
  fs::create_directories(p.parent_path(), ec);
  ec.clear();
  fs::create_directory(work, ec);
  if (ec || !fs::is_directory(work)) {
    const std::string why = "--out '" + dir + "': cannot create the folder " + work.string() +
                            " (" + ec.message() + ")";
    if (ec == std::errc::no_space_on_device || ec == std::errc::io_error) throw OutputError(why);
    throw InputError(why);
  }
  return work.string();
}

std::string commitOutputDir(const std::string& work, const std::string& dir, bool force) {
  fs::path p;
  try {
    p = resolveOutputDir(dir);
  } catch (const InputError& e) {
    throw OutputError(std::string(e.what()) + "; the outputs are in " + work);
  }
  auto failed = [&](const std::string& why) {
    return OutputError("cannot move the outputs from " + work + " to " + p.string() + " (" + why +
                       "): they are in " + work);
  };
  std::error_code ec;
  const bool exists = fs::exists(fs::symlink_status(p, ec));
  if (!exists || isEmptyDir(p)) {
    // rename(2) onto an empty folder replaces it in one step.
    if (::rename(work.c_str(), p.c_str()) != 0) throw failed(std::strerror(errno));
    return p.string();
  }
  if (!force || !fs::is_directory(p, ec))
    throw failed("the folder was created meanwhile, by another run?");
  std::vector<std::string> foreign;
  bool marker = false;
  foreignEntries(p, p, foreign, marker, 0);
  if (!foreign.empty() || !marker)
    throw failed("it now holds " +
                 (foreign.empty() ? std::string("no microgrid outputs") : listOf(foreign)) +
                 ", which --force does not remove");
  // The old outputs go aside first and are removed only once the new ones are in place.
  const fs::path old = p.string() + ".old-" + std::to_string(::getpid());
  fs::remove_all(old, ec);
  if (::rename(p.c_str(), old.c_str()) != 0) throw failed(std::strerror(errno));
  if (::rename(work.c_str(), p.c_str()) != 0) {
    const int err = errno;
    ::rename(old.c_str(), p.c_str());
    throw failed(std::strerror(err));
  }
  fs::remove_all(old, ec);
  if (ec)
    std::fprintf(stderr, "microgrid: the previous outputs could not all be removed from %s (%s)\n",
                 old.c_str(), ec.message().c_str());
  return p.string();
}

void writeComtrade(const Comtrade& spec, const std::string& base_path, double line_frequency_Hz,
                   const ComtradeTiming& timing, const std::vector<double>& times_s,
                   const std::vector<ComtradeAnalog>& analog,
                   const std::vector<ComtradeStatus>& status) {
  comtrade::Record r;
  r.station_name = spec.station_name();
  r.device_id = "microgrid";
  r.revision = spec.revision() == 1999 ? comtrade::Revision::k1999 : comtrade::Revision::k2013;
  r.line_frequency_Hz = line_frequency_Hz;
  r.sample_rates.push_back({timing.rate_Hz, static_cast<std::int64_t>(times_s.size())});
  r.start = comtrade::dateTimeAfterEpoch(timing.start_ns);
  r.trigger = comtrade::dateTimeAfterEpoch(timing.trigger_ns);
  r.time_s = times_s;
  for (const auto& a : analog) {
    comtrade::AnalogChannel ch;
    ch.name = a.name;
    ch.phase = a.phase;
    ch.circuit = a.circuit;
    ch.unit = a.unit;
    ch.values = *a.values;
    r.analog.push_back(std::move(ch));
  }
  for (const auto& s : status) {
    comtrade::StatusChannel ch;
    ch.name = s.name;
    ch.circuit = s.circuit;
    ch.values = *s.values;
    r.status.push_back(std::move(ch));
  }
  comtrade::DataFormat format = comtrade::DataFormat::kBinary;
  switch (spec.format()) {
    case Comtrade::ASCII:
      format = comtrade::DataFormat::kAscii;
      break;
    case Comtrade::BINARY32:
      format = comtrade::DataFormat::kBinary32;
      break;
    case Comtrade::FLOAT32:
      format = comtrade::DataFormat::kFloat32;
      break;
    default:
      break;
  }
  const fs::path parent = fs::path(base_path).parent_path();
  if (!parent.empty()) fs::create_directories(parent);
  comtrade::write(r, base_path, format);
}

std::string gnuplotQuoted(const std::string& s) {
  // A new line cannot be in a single-quoted string: it is joined as "\n" (a string expression).
  std::string out = "'";
  for (char c : s) {
    if (c == '\n')
      out += "'.\"\\n\".'";
    else
      out += c == '\'' ? std::string("''") : std::string(1, c);
  }
  return out + "'";
}

std::string shellQuoted(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

namespace {

std::string script(const std::string& terminal, const std::string& csv, std::int64_t rows,
                   const std::vector<PlotGroup>& groups) {
  // At most about 50000 points per curve: the overview stays quick to draw and to look at.
  const std::int64_t every = std::max<std::int64_t>(1, rows / 50000);
  std::string s =
      "# Rerun from this folder: gnuplot plots.gp\n"
      "set terminal " +
      terminal +
      " size 1200,500\n"
      "set datafile separator ','\n"
      "set grid\nset key outside right\nset xlabel 't [s]'\n";
  for (const auto& g : groups) {
    s += "set output " + gnuplotQuoted(g.file) + "\n";
    s += "set title " + gnuplotQuoted(g.title) + " noenhanced\n";
    s += "set ylabel " + gnuplotQuoted("[" + g.unit + "]") + " noenhanced\n";
    s += "plot ";
    for (std::size_t k = 0; k < g.columns.size(); ++k) {
      if (k) s += ", ";
      s += gnuplotQuoted(csv) + " every " + std::to_string(every) +
           "::1 using 1:" + std::to_string(g.columns[k]) + " with lines title " +
           gnuplotQuoted(g.titles[k]) + " noenhanced";
    }
    s += "\n";
  }
  return s;
}

}  // namespace

void runGnuplot(const std::string& plot_dir,
                const std::function<std::string(const std::string& terminal)>& script_for) {
  fs::create_directories(plot_dir);
  const std::string script_path = (fs::path(plot_dir) / "plots.gp").string();
  // The libgd png terminal draws several times faster than pngcairo (plots must not take longer
  // than the run, cases/README.md); pngcairo is the fallback for a gnuplot built without libgd.
  for (const char* terminal : {"png", "pngcairo"}) {
    writeTextFile(script_path, script_for(terminal));
    // From the plots folder: every path in plots.gp is relative to it, so the script reruns
    // there after the working folder DIR.tmp-<pid> has become DIR.
    const std::string command =
        "cd " + shellQuoted(plot_dir) + " && gnuplot plots.gp 2>gnuplot.log";
    if (std::system(command.c_str()) == 0) return;
  }
  throw InputError(
      "--plot: gnuplot failed (is it installed? scripts/setup.sh installs gnuplot-nox); see " +
      (fs::path(plot_dir) / "gnuplot.log").string());
}

std::vector<std::string> makePlots(const std::string& csv_path, std::int64_t rows,
                                   const std::string& plot_dir,
                                   const std::vector<PlotGroup>& groups) {
  const std::string csv = fs::path(csv_path).lexically_relative(fs::path(plot_dir)).string();
  runGnuplot(plot_dir, [&](const std::string& terminal) {
    return script(terminal, csv.empty() ? csv_path : csv, rows, groups);
  });
  std::vector<std::string> files;
  for (const auto& g : groups) files.push_back((fs::path(plot_dir) / g.file).string());
  return files;
}

}  // namespace mg::cases
