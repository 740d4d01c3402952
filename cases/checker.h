// Validation's shared tools (internal to cases/): field paths built by name, the list of
// problems each with its file:line:col (or --set), and the checks every element kind uses.
// Each kind's own rules live with its descriptor (cases/kinds/); the rules of the case as a whole
// (solver, connectivity, probes, COMTRADE, number ranges) in cases/validate.cpp.
#pragma once

#include <algorithm>
#include <cstddef>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "cases/case_loader.h"

namespace mg::cases {

// Names prefix output columns and COMTRADE channels: long enough for any real name.
inline constexpr std::size_t kMaxNameLength = 64;

// "a, b, c" (at most 12, then "..."), or "none".
template <class List>
std::string nameList(const List& list) {
  std::string s;
  int n = 0;
  for (const auto& e : list) {
    if (++n > 12) {
      s += ", ...";
      break;
    }
    s += (s.empty() ? "" : ", ") + e.name();
  }
  return s.empty() ? "none" : s;
}

std::string nameList(const std::vector<std::string>& names);

// True if an override set solver.t_end_s: the events and windows past it are then validated as
// written and dropped or clipped (Shortening, case_loader.h) rather than refused.
bool tEndOverridden(const SourceMap& sources);
// Drops and clips the events and windows of a valid case that reach past its t_end_s, and says
// what it did (cases/shortening.cpp).
Shortening shorten(Case& spec);
// "event 'trip'" (its label), or "events[3] (fault_clear 'f1')".
std::string eventName(const Event& e, int index);

template <class List>
bool hasName(const List& list, const std::string& name) {
  return std::any_of(list.begin(), list.end(), [&](const auto& e) { return e.name() == name; });
}

std::vector<std::string> split(const std::string& s, char sep);
std::string num(double x);  // formatNumber
// `s` with control characters as \xNN, for messages.
std::string printable(const std::string& s);

// A field path built by name from the top of the case: P()("lines", 2)("r1_ohm_per_km").
class P {
 public:
  P();
  P operator()(const char* name, int index = -1) const;
  // The path one level of fields deeper per part of `dotted` ("sampling.t_di_s"), or nullopt if a
  // part is not a field there.
  std::optional<P> dotted(const std::string& dotted) const;
  const FieldPath& path() const { return path_; }

 private:
  FieldPath path_;
  const google::protobuf::Descriptor* d_;
};

// The buses' islands for the grounding check (validate.cpp): each element kind's connect() says
// what its elements join, ground or only touch.
class Topology {
 public:
  explicit Topology(const Case& c);
  void join(const std::string& a, const std::string& b);  // a branch between two buses
  void ground(const std::string& bus);                    // a path to ground at the bus
  void touch(const std::string& bus);                     // connected, not grounded
  int size() const { return static_cast<int>(parent_.size()); }
  int id(const std::string& bus) const;  // -1 if no such bus
  int root(int x);                       // its island's representative
  const std::vector<bool>& grounded() const { return grounded_; }
  const std::vector<bool>& touched() const { return touched_; }

 private:
  std::map<std::string, int> index_;
  std::vector<int> parent_;
  std::vector<bool> grounded_, touched_;
};

class Checker {
 public:
  Checker(const Case& c, const SourceMap& s);
  // Every problem, in the order of the case's parts (cases/validate.cpp).
  std::vector<std::string> run();

  const Case& spec() const { return c_; }
  void add(const P& at, const std::string& message) {
    problems_.push_back(sources().where(at.path()) + ": " + message);
  }
  const SourceMap& sources() const { return s_; }
  const std::vector<std::string>& problems() const { return problems_; }  // so far

  // "<what> '<name>'", or "<list>[i]" when the element has no name.
  static std::string label(const char* what, const char* list, int i, const std::string& name) {
    return name.empty() ? std::string(list) + "[" + std::to_string(i) + "]"
                        : std::string(what) + " '" + name + "'";
  }
  void positive(const P& el, const std::string& lbl, const char* field, double v);
  void nonNegative(const P& el, const std::string& lbl, const char* field, double v);
  void finite(const P& el, const std::string& lbl, const char* field, double v);
  // A unique element name of letters, digits and '_' (every kind shares one name space).
  void name(const P& el, const std::string& lbl, const char* kind, const std::string& n);
  // Field `field` names an existing bus.
  void bus(const P& el, const std::string& lbl, const char* field, const std::string& b);
  // The kind of the element named `n` (after name() saw it), or nullptr.
  const std::string* kindOf(const std::string& n) const {
    const auto it = names_.find(n);
    return it == names_.end() ? nullptr : &it->second.first;
  }

  // Conditioning (issue 12): values each in range that the models cannot compute to any
  // accuracy. An item whose companion impedance z_ohm at the network step (as the builders stamp
  // it: network.h lineSequences and loadLeg, PassiveBank::rlConductance and
  // capacitorConductance) is below net::kMinImpedanceOhmPerVolt times v_peak_V has a current made
  // of the node voltages' rounding; each kind's condition() calls this for its impedances.
  void resolvable(const P& at, const std::string& lbl, const std::string& what, double z_ohm,
                  double v_peak_V, const std::string& fix);
  static std::string approx(double x);  // 4 significant digits, for derived values
  // The peak phase voltage of bus `bus` (0 if unknown), and the companion impedances at dt_s.
  double busPeak(const std::string& bus) const;
  double rlImpedance(double r_ohm, double l_H) const;
  double capacitorImpedance(double c_F) const;

 private:
  void ranges(const google::protobuf::Message& m, FieldPath& path);
  void metadata();
  void solver();
  void connectivity();
  void threads();
  void probes();
  void comtrade();
  void comtradeWindow();
  void outputs();

  const Case& c_;
  const SourceMap& s_;
  std::vector<std::string> problems_;
  std::map<std::string, std::pair<std::string, std::string>> names_;  // name -> (kind, where)
  std::map<std::string, double> bus_peak_;                            // for busPeak
};

}  // namespace mg::cases
