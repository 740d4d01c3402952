#include "cases/snapshot.h"

#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <system_error>
#include <typeinfo>
#include <vector>

#include "cases/json.h"
#include "cases/model.h"
#include "cases/outputs.h"
#include "core/error.h"
#include "core/format.h"
#include "core/state_io.h"

namespace mg::cases {

namespace {

constexpr std::array<char, 8> kMagic{'M', 'G', 'S', 'N', 'A', 'P', '\0', '\n'};
constexpr std::size_t kHeaderBytes = 8 + 4 * 8;

void hashText(std::uint64_t& h, const std::string& s) {
  const std::uint64_t n = s.size();
  h = fnv1a(&n, sizeof n, h);
  h = fnv1a(s.data(), s.size(), h);
}

void hashWord(std::uint64_t& h, std::uint64_t v) { h = fnv1a(&v, sizeof v, h); }

std::uint64_t readWord(const unsigned char* p) {
  std::uint64_t v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

std::string hex(std::uint64_t v) {
  char text[24];
  std::snprintf(text, sizeof text, "%016llx", static_cast<unsigned long long>(v));
  return text;
}

std::vector<unsigned char> readAll(const std::string& path) {
  const std::string where = "--from-snapshot '" + path + "': ";
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec))
    throw InputError(where + (std::filesystem::exists(path, ec)
                                  ? "cannot be read: not a file"
                                  : "cannot be opened: no such file"));
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(where + "cannot be opened");
  try {
    std::vector<unsigned char> data((std::istreambuf_iterator<char>(in)),
                                    std::istreambuf_iterator<char>());
    if (in.bad()) throw InputError(where + "cannot be read");
    return data;
  } catch (const std::ios_base::failure& e) {
    throw InputError(where + "cannot be read (" + e.what() + ")");
  }
}

// The header's checks, in the order that gives the most useful message; the payload's span.
void checkHeader(const std::vector<unsigned char>& data, const std::string& path,
                 std::uint64_t topology) {
  const std::string where = "--from-snapshot '" + path + "': ";
  if (data.size() < kMagic.size() || std::memcmp(data.data(), kMagic.data(), kMagic.size()) != 0)
    throw InputError(where + "not a microgrid snapshot (no snapshot header)");
  if (data.size() < kHeaderBytes)
    throw InputError(where + "truncated: " + std::to_string(data.size()) +
                     " bytes, shorter than the snapshot header");
  const std::uint64_t version = readWord(data.data() + 8);
  if (version != kSnapshotVersion)
    throw InputError(where + "snapshot format version " + std::to_string(version) +
                     ", this build reads version " + std::to_string(kSnapshotVersion) +
                     " only: write it again with this build");
  const std::uint64_t length = readWord(data.data() + 24);
  if (length != data.size() - kHeaderBytes)
    throw InputError(where + "truncated or extended: the header says " + std::to_string(length) +
                     " bytes of state, the file holds " +
                     std::to_string(data.size() - kHeaderBytes));
  if (fnv1a(data.data() + kHeaderBytes, length) != readWord(data.data() + 32))
    throw InputError(where + "corrupt: the state's checksum does not match");
  const std::uint64_t hash = readWord(data.data() + 16);
  if (hash != topology)
    throw InputError(where + "a snapshot of another topology (hash " + hex(hash) +
                     ", this case's is " + hex(topology) +
                     "): a snapshot continues only a case with the same time step, nodes and "
                     "elements (names, kinds and counts)");
}

// The case's events before step `n` (the ones a run from t = 0 has run by then), each as its text
// in case order: they must be the same in a case that continues a snapshot taken at n.
std::uint64_t eventsBefore(const Model& m, std::int64_t n) {
  std::uint64_t h = fnv1a("events", 6);
  for (const auto& e : m.spec.events())
    if (std::llround(e.t_s() / m.dt) < n) hashText(h, e.ShortDebugString());
  return h;
}

}  // namespace

std::uint64_t topologyHash(const Model& m) {
  std::uint64_t h = fnv1a("microgrid topology", 18);
  std::uint64_t dt_bits;
  std::memcpy(&dt_bits, &m.dt, sizeof dt_bits);
  hashWord(h, dt_bits);
  hashWord(h, static_cast<std::uint64_t>(m.net->nodeCount()));
  for (int n = 0; n < m.net->nodeCount(); ++n) hashText(h, m.net->nodeName(n));
  hashWord(h, m.net->elements().size());
  for (const auto& e : m.net->elements()) {
    hashText(h, typeid(*e).name());
    hashText(h, e->name());
    StateWriter w;
    e->saveState(w);
    hashWord(h, w.buffer().size());
  }
  return h;
}

void writeSnapshot(const Model& m, const std::string& path) {
  StateWriter payload;
  payload.i64(m.solver->clock().step);
  payload.f64(m.solver->t_s());
  payload.i64(static_cast<std::int64_t>(eventsBefore(m, m.solver->clock().step)));
  m.solver->saveState(payload);
  const auto& p = payload.buffer();
  StateWriter file;
  file.bytes(kMagic.data(), kMagic.size());
  for (const std::uint64_t v : {kSnapshotVersion, topologyHash(m),
                                static_cast<std::uint64_t>(p.size()), fnv1a(p.data(), p.size())})
    file.bytes(&v, sizeof v);
  file.bytes(p.data(), p.size());
  const auto& bytes = file.buffer();
  writeTextFile(path, std::string(bytes.begin(), bytes.end()));
}

std::int64_t restoreSnapshot(Model& m, const std::string& path) {
  const std::vector<unsigned char> data = readAll(path);
  checkHeader(data, path, topologyHash(m));
  StateReader r(data.data() + kHeaderBytes, data.size() - kHeaderBytes);
  try {
    const std::int64_t step = r.i64();
    const double t_s = r.f64();
    if (step < 0 || step > m.last_step || t_s != m.solver->clock().timeAt(step))
      throw StateFormatError("its time t = " + forPeople(t_s) + " s (step " + std::to_string(step) +
                             ") is outside this case's run, 0 to " +
                             formatNumber(m.spec.solver().t_end_s()) + " s");
    if (static_cast<std::uint64_t>(r.i64()) != eventsBefore(m, step))
      throw InputError("--from-snapshot '" + path +
                       "': this case's events before t = " + forPeople(t_s) +
                       " s differ from those of the run that wrote the snapshot (their effects "
                       "are in its state): a case continuing it may change only later events");
    m.solver->restoreState(r);
    if (m.solver->clock().step != step) throw StateFormatError("the solver's step differs");
    if (r.left() != 0)
      throw StateFormatError(std::to_string(r.left()) + " bytes left over after the state");
    return step;
  } catch (const StateFormatError& e) {
    throw InputError("--from-snapshot '" + path + "': " + e.what());
  }
}

}  // namespace mg::cases
