#include "cases/outputs.h"

#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "core/error.h"

namespace mg::cases {

namespace fs = std::filesystem;

void writeTextFile(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw InputError("cannot write '" + path + "': cannot open the file");
    out << text;
    out.flush();
    if (!out) throw InputError("cannot write '" + path + "': write failed (disk full?)");
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) throw InputError("cannot write '" + path + "': " + ec.message());
}

namespace {

bool isEmptyDir(const fs::path& dir) {
  std::error_code ec;
  return fs::is_directory(dir, ec) && fs::directory_iterator(dir, ec) == fs::directory_iterator();
}

// A folder microgrid wrote: a run's (case.pbtxt) or a sweep's (case_* folders).
bool isMicrogridOutput(const fs::path& dir) {
  std::error_code ec;
  if (fs::is_regular_file(dir / "case.pbtxt", ec)) return true;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    if (e.is_directory(ec) && e.path().filename().string().rfind("case_", 0) == 0 &&
        fs::is_regular_file(e.path() / "case.pbtxt", ec))
      return true;
  }
  return false;
}

}  // namespace

void checkOutputDir(const std::string& dir, bool force) {
  const fs::path p = dir;
  std::error_code ec;
  const auto st = fs::status(p, ec);
  if (!fs::exists(st)) return;
  if (!fs::is_directory(st))
    throw InputError("--out '" + dir + "': exists and is not a folder: choose another --out");
  if (isEmptyDir(p)) return;
  if (!force)
    throw InputError("--out '" + dir +
                     "': the folder exists and is not empty (a previous run?): choose another "
                     "--out, or add --force to replace it");
  const fs::path cwd = fs::current_path(ec);
  const fs::path canon = fs::weakly_canonical(p, ec);
  if (!ec && !cwd.empty()) {
    auto [a, b] = std::mismatch(canon.begin(), canon.end(), cwd.begin(), cwd.end());
    if (a == canon.end())
      throw InputError("--out '" + dir +
                       "': --force would replace the current folder or one above it: choose "
                       "another --out");
  }
  if (!isMicrogridOutput(p))
    throw InputError("--out '" + dir +
                     "': --force replaces only a folder microgrid wrote (holding case.pbtxt, or "
                     "case_* folders of a sweep), and this one is not: choose another --out");
}

std::string beginOutputDir(const std::string& dir, bool force) {
  checkOutputDir(dir, force);
  fs::path p = dir;
  if (!p.has_filename()) p = p.parent_path();  // "out/" -> "out"
  const fs::path work = p.string() + ".tmp-" + std::to_string(::getpid());
  std::error_code ec;
  fs::remove_all(work, ec);
  if (!p.parent_path().empty()) fs::create_directories(p.parent_path(), ec);
  ec.clear();
  fs::create_directory(work, ec);
  if (ec || !fs::is_directory(work))
    throw InputError("--out '" + dir + "': cannot create the folder " + work.string() + " (" +
                     ec.message() + ")");
  return work.string();
}

void commitOutputDir(const std::string& work, const std::string& dir, bool force) {
  fs::path p = dir;
  if (!p.has_filename()) p = p.parent_path();
  std::error_code ec;
  if (fs::exists(p, ec)) {
    if (isEmptyDir(p))
      fs::remove(p, ec);
    else if (force && fs::is_directory(p, ec) && isMicrogridOutput(p))
      fs::remove_all(p, ec);
  }
  ec.clear();
  fs::rename(work, p, ec);
  if (ec)
    throw InputError("cannot move the outputs from " + work + " to " + p.string() + " (" +
                     ec.message() + "; did another run write there meanwhile?): they are in " +
                     work);
}

void writeComtrade(const Comtrade& spec, const std::string& base_path, double line_frequency_Hz,
                   double period_s, const std::vector<double>& times_s,
                   const std::vector<ComtradeAnalog>& analog,
                   const std::vector<ComtradeStatus>& status) {
  comtrade::Record r;
  r.station_name = spec.station_name();
  r.device_id = "microgrid";
  r.revision = spec.revision() == 1999 ? comtrade::Revision::k1999 : comtrade::Revision::k2013;
  r.line_frequency_Hz = line_frequency_Hz;
  r.sample_rates.push_back({1.0 / period_s, static_cast<std::int64_t>(times_s.size())});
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

namespace {

std::string quoted(const std::string& s) {
  std::string out = "'";
  for (char c : s) {
    if (c == '\'')
      out += "''";  // gnuplot single-quoted strings double the quote
    else
      out += c;
  }
  return out + "'";
}

std::string shellQuoted(const std::string& s) {
  std::string out = "'";
  for (char c : s) {
    if (c == '\'')
      out += "'\\''";
    else
      out += c;
  }
  return out + "'";
}

std::string script(const std::string& terminal, const std::string& csv, std::int64_t rows,
                   const std::string& dir, const std::vector<PlotGroup>& groups) {
  // At most about 50000 points per curve: the overview stays quick to draw and to look at.
  const std::int64_t every = std::max<std::int64_t>(1, rows / 50000);
  std::string s = "set terminal " + terminal +
                  " size 1200,500\n"
                  "set datafile separator ','\n"
                  "set grid\nset key outside right\nset xlabel 't [s]'\n";
  for (const auto& g : groups) {
    s += "set output " + quoted((fs::path(dir) / g.file).string()) + "\n";
    s += "set title " + quoted(g.title) + " noenhanced\n";
    s += "set ylabel " + quoted("[" + g.unit + "]") + " noenhanced\n";
    s += "plot ";
    for (std::size_t k = 0; k < g.columns.size(); ++k) {
      if (k) s += ", ";
      s += quoted(csv) + " every " + std::to_string(every) +
           "::1 using 1:" + std::to_string(g.columns[k]) + " with lines title " +
           quoted(g.titles[k]) + " noenhanced";
    }
    s += "\n";
  }
  return s;
}

}  // namespace

std::vector<std::string> makePlots(const std::string& csv_path, std::int64_t rows,
                                   const std::string& plot_dir,
                                   const std::vector<PlotGroup>& groups) {
  fs::create_directories(plot_dir);
  const std::string script_path = (fs::path(plot_dir) / "plots.gp").string();
  // pngcairo draws anti-aliased lines; the libgd png terminal is the fallback.
  for (const char* terminal : {"pngcairo", "png"}) {
    writeTextFile(script_path, script(terminal, csv_path, rows, plot_dir, groups));
    const std::string command = "gnuplot " + shellQuoted(script_path) + " 2>" +
                                shellQuoted((fs::path(plot_dir) / "gnuplot.log").string());
    if (std::system(command.c_str()) == 0) {
      std::vector<std::string> files;
      for (const auto& g : groups) files.push_back((fs::path(plot_dir) / g.file).string());
      return files;
    }
  }
  throw InputError(
      "--plot: gnuplot failed (is it installed? scripts/setup.sh installs gnuplot-nox); see " +
      (fs::path(plot_dir) / "gnuplot.log").string());
}

}  // namespace mg::cases
