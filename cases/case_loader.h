// Loading a case: read the .pbtxt, parse it (errors "file:line:column: message", 1-based),
// apply --set overrides, fill in the defaults of every optional field left out, and validate.
// Validation collects every physical and referential problem and throws one InputError listing
// them all, each naming where it is (file:line:column of the element or field, or the --set
// that gave the value), the element and the field:
//   case.pbtxt:14:3: line 'l3': field r1_ohm_per_km must be >= 0 (got -0.2)
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include <google/protobuf/text_format.h>

#include "cases/case.pb.h"
#include "cases/overrides.h"
#include "network/network.h"

namespace mg::cases {

// Where each field of a parsed case came from, for messages.
class SourceMap {
 public:
  SourceMap();
  ~SourceMap();
  SourceMap(SourceMap&&) noexcept;
  SourceMap& operator=(SourceMap&&) noexcept;

  std::string file;  // as shown in messages ("case.pbtxt", "<default case>")
  google::protobuf::TextFormat::ParseInfoTree* tree() { return tree_.get(); }
  // Marks a field as set by an override, so messages about it name the override.
  void overridden(FieldPath path, std::string assignment);
  // "file:line:col" of the field (or of the innermost element around it that is in the file),
  // "--set 'PATH=VALUE'" if an override set it, or just "file".
  std::string where(const FieldPath& path) const;
  // True if an override set the field.
  bool isOverridden(const FieldPath& path) const;

 private:
  std::unique_ptr<google::protobuf::TextFormat::ParseInfoTree> tree_;
  std::vector<std::pair<FieldPath, std::string>> overrides_;
};

// Shortening: when an override (--set solver.t_end_s=X, or a sweep axis over it) ends the run
// before some of the case's events or windows, they are validated as written and then
//   - an event at or after X (its step is X's or later) is dropped;
//   - a window that starts at or after X is dropped;
//   - a window that straddles X is clipped to end at X, or dropped if what is left is shorter
//     than one nominal cycle (1 / f_nominal_Hz: no rms, frequency or sharing over it means
//     anything).
// A case file whose own t_end_s is before its events or windows is still an error (a typo).
struct Shortening {
  struct Item {
    std::string name;    // "event 'trip'", "events[3] (fault_clear 'f1')", "window 'post'"
    std::string window;  // a window's name ("" for an event)
    double t0_s = 0.0;   // an event's t_s; a window's t0_s
    double t1_s = 0.0;   // an event's t_s; a window's t1_s as written in the case
    std::string why;     // why a clipped window was dropped ("" otherwise)
  };
  double t_end_s = 0.0;  // the run's end, X
  std::vector<Item> dropped_events, dropped_windows, clipped_windows;
  bool empty() const {
    return dropped_events.empty() && dropped_windows.empty() && clipped_windows.empty();
  }
  // One line for people: what was dropped and clipped, by name and time ("" if nothing).
  std::string note() const;
};

struct LoadedCase {
  Case spec;                           // overrides applied, defaults filled in, valid
  std::string path;                    // the case file ("" for the embedded default case)
  std::vector<std::string> overrides;  // the --set assignments applied, in order
  SourceMap sources;
  Shortening shortening;  // what an override of solver.t_end_s dropped or clipped (Shortening)
};

// Parses text format into `out`; throws InputError "file:line:column: message" (1-based).
void parseTextProto(std::string_view text, const std::string& file, google::protobuf::Message& out,
                    google::protobuf::TextFormat::ParseInfoTree* tree = nullptr);
// Parses case text; throws InputError "file:line:column: message" (1-based) on a syntax error,
// an unknown field (listing the valid ones) or a bad enum value (listing the valid ones).
Case parseCase(std::string_view text, SourceMap& sources);

// Input files (cases, sweeps, shard tables) are regular files of at most this many bytes.
constexpr std::uint64_t kMaxInputBytes = std::uint64_t{64} << 20;
// The whole content of an input file; InputError naming `what` and `path` if it is missing, a
// folder, not a regular file (a device such as /dev/zero, a pipe), larger than kMaxInputBytes,
// or unreadable. Nothing is read from a file that is refused.
std::string readInputFile(const std::string& path, const std::string& what);

// Reads, parses, overrides, fills defaults and validates. Throws InputError with every problem.
// `default_name` is the metadata.name used when the case gives none. `probes`, if not null,
// replaces Case.probes after the overrides (the Python module's run(probes=...)); each is then
// named in messages as the override "probes[i]=<probe>" that would set it.
LoadedCase loadCaseText(std::string_view text, const std::string& display_name,
                        const std::vector<std::string>& overrides, const std::string& default_name,
                        const std::vector<std::string>* probes = nullptr);
LoadedCase loadCaseFile(const std::string& path, const std::vector<std::string>& overrides);
// The embedded default case (cases/default.pbtxt).
LoadedCase loadDefaultCase(const std::vector<std::string>& overrides);

// Fills every optional field left out with its default (some depend on other fields: a load's
// voltage is its bus's). Idempotent.
void fillDefaults(Case& spec, const std::string& default_name);
// Every problem of a case whose defaults are filled in; empty if valid.
std::vector<std::string> validate(const Case& spec, const SourceMap& sources);

// Text format of a case as run (TextFormat::Printer), with a header comment.
std::string printCase(const Case& spec, const std::vector<std::string>& overrides,
                      const std::string& origin);

struct ProbeKind;  // cases/kinds.h

// A probe "<kind>:<element>:<quantity>[:<phase>]" (case.proto, Case.probes).
struct ProbeSpec {
  const ProbeKind* kind = nullptr;  // its descriptor (cases/kinds.h): bus, line, ..., inv, outer
  std::string element;
  std::string quantity;  // v, i, or an inverter or outer-loop signal name
  int phase = -1;        // 0, 1, 2 for a, b, c; -1: all phases
};
// Expands the shorthands ("all_buses", ...) and parses each probe; problems name the probe
// ("probes[2]: 'bus:b9:v': no bus 'b9' (buses: b1, b2)"). `label` prefixes messages.
std::vector<ProbeSpec> parseProbes(const Case& spec,
                                   const google::protobuf::RepeatedPtrField<std::string>& probes,
                                   const std::string& label, std::vector<std::string>* problems);

// A line's data as the network takes it (the builder and the validator both use it): its own
// or its line type's per-km data times length_km, x over 2 pi f_nominal_Hz, nF as F.
net::LineParams toLineParams(const Line& line, const LineType* type, double f_nominal_Hz);

// True for names of letters, digits and '_' (they prefix output column names).
bool validElementName(std::string_view name);

}  // namespace mg::cases
