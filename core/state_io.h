// A small binary writer and reader for the simulation state (snapshots, cases/snapshot.h).
//
// Little-endian doubles and int64s (the bit pattern of each double as it is, so a restore is
// bit-exact), byte strings with a length prefix, and plain trivially copyable state structs as
// their bytes (their layout is this build's; the snapshot header pins the format version and
// the payload checksum, so a file from another build or a corrupted one is refused before any
// state is read). The reader checks every length against what is left and throws
// StateFormatError, never reads past the end.
//
// Why not a Debian library: the state is a flat sequence of numbers written and read by the
// same program, with no schema evolution to manage (the format version refuses any other
// layout). protobuf (already used for the case) would need a message per state struct, and
// cereal / msgpack add a dependency for what is 80 lines here; none checks the topology.
#pragma once

#include <bit>
#include <climits>
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

namespace mg {

static_assert(std::endian::native == std::endian::little,
              "snapshots are written little-endian: add byte swaps for this machine");

class StateFormatError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class StateWriter {
 public:
  void bytes(const void* p, std::size_t n) {
    if (n == 0) return;  // an empty array's data() may be null (no pointer arithmetic on it)
    const auto* c = static_cast<const unsigned char*>(p);
    buf_.insert(buf_.end(), c, c + n);
  }
  void i64(std::int64_t v) { bytes(&v, sizeof v); }
  void f64(double v) { bytes(&v, sizeof v); }
  void boolean(bool v) { i64(v ? 1 : 0); }
  void text(const std::string& s) {
    i64(static_cast<std::int64_t>(s.size()));
    bytes(s.data(), s.size());
  }
  // A trivially copyable struct (or array of them) as its bytes, with its size first.
  template <class T>
  void pod(const T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    i64(static_cast<std::int64_t>(sizeof(T)));
    bytes(&v, sizeof(T));
  }
  void f64s(const std::vector<double>& v) {
    i64(static_cast<std::int64_t>(v.size()));
    bytes(v.data(), v.size() * sizeof(double));
  }
  void i64s(const std::vector<std::int64_t>& v) {
    i64(static_cast<std::int64_t>(v.size()));
    bytes(v.data(), v.size() * sizeof(std::int64_t));
  }
  const std::vector<unsigned char>& buffer() const { return buf_; }

 private:
  std::vector<unsigned char> buf_;
};

class StateReader {
 public:
  StateReader(const unsigned char* data, std::size_t size) : p_(data), left_(size) {}
  void bytes(void* out, std::size_t n) {
    if (n > left_)
      throw StateFormatError("truncated: " + std::to_string(n) + " bytes needed, " +
                             std::to_string(left_) + " left");
    if (n == 0) return;  // an empty array: its data() may be null, which memcpy must not get
    std::memcpy(out, p_, n);
    p_ += n;
    left_ -= n;
  }
  std::int64_t i64() {
    std::int64_t v;
    bytes(&v, sizeof v);
    return v;
  }
  double f64() {
    double v;
    bytes(&v, sizeof v);
    return v;
  }
  bool boolean() {
    const std::int64_t v = i64();
    if (v != 0 && v != 1) throw StateFormatError("a flag holds " + std::to_string(v));
    return v == 1;
  }
  std::string text() {
    std::string s(length(1, "text"), '\0');
    bytes(s.data(), s.size());
    return s;
  }
  template <class T>
  void pod(T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    expect(sizeof(T), "state record");
    bytes(&v, sizeof(T));
  }
  // Into a vector of the size it already has (the state layout is fixed by the build).
  void f64s(std::vector<double>& v) {
    expect(v.size(), "array");
    bytes(v.data(), v.size() * sizeof(double));
  }
  void i64s(std::vector<std::int64_t>& v) {
    expect(v.size(), "array");
    bytes(v.data(), v.size() * sizeof(std::int64_t));
  }
  // A length that must equal `n`.
  void expect(std::size_t n, const char* what) {
    const std::int64_t got = i64();
    if (got != static_cast<std::int64_t>(n))
      throw StateFormatError(std::string(what) + " of " + std::to_string(got) + " where " +
                             std::to_string(n) + " were expected");
  }
  std::size_t left() const { return left_; }

 private:
  // A length prefix for items of `item` bytes, checked against what is left.
  std::size_t length(std::size_t item, const char* what) {
    const std::int64_t n = i64();
    if (n < 0 || static_cast<std::uint64_t>(n) > left_ / item)
      throw StateFormatError(std::string(what) + " of length " + std::to_string(n) + " with " +
                             std::to_string(left_) + " bytes left");
    return static_cast<std::size_t>(n);
  }
  const unsigned char* p_;
  std::size_t left_;
};

// Visitors for a state struct's fields listed once (a `fields(T&, F&)` per struct): StateSave
// writes them, StateLoad reads them back (an int out of range, a flag other than 0 or 1 is a
// StateFormatError). Field by field, so no padding byte reaches the file: two runs in the same
// state write the same bytes.
struct StateSave {
  StateWriter& w;
  void operator()(double x) const { w.f64(x); }
  void operator()(bool x) const { w.boolean(x); }
  void operator()(std::int64_t x) const { w.i64(x); }
  void operator()(int x) const { w.i64(x); }
};
struct StateLoad {
  StateReader& r;
  void operator()(double& x) const { x = r.f64(); }
  void operator()(bool& x) const { x = r.boolean(); }
  void operator()(std::int64_t& x) const { x = r.i64(); }
  void operator()(int& x) const {
    const std::int64_t v = r.i64();
    if (v < INT32_MIN || v > INT32_MAX) throw StateFormatError("a count of " + std::to_string(v));
    x = static_cast<int>(v);
  }
};

// FNV-1a, 64 bits: the payload checksum and the topology hash (not cryptographic: it detects
// corruption and a snapshot of another case, not an adversary).
inline std::uint64_t fnv1a(const void* data, std::size_t n,
                           std::uint64_t h = 0xcbf29ce484222325ULL) {
  const auto* c = static_cast<const unsigned char*>(data);
  for (std::size_t k = 0; k < n; ++k) {
    h ^= c[k];
    h *= 0x100000001b3ULL;
  }
  return h;
}

}  // namespace mg
