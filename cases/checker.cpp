#include "cases/checker.h"

#include <cmath>
#include <cstdio>

#include "cases/json.h"
#include "network/element.h"
#include "network/network.h"

namespace mg::cases {

namespace pb = google::protobuf;

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::size_t start = 0;
  while (true) {
    const auto p = s.find(sep, start);
    out.push_back(s.substr(start, p == std::string::npos ? std::string::npos : p - start));
    if (p == std::string::npos) break;
    start = p + 1;
  }
  return out;
}

std::string num(double x) { return formatNumber(x); }

std::string nameList(const std::vector<std::string>& names) {
  std::string s;
  for (std::size_t i = 0; i < names.size(); ++i) {
    if (i == 12) {
      s += ", ...";
      break;
    }
    s += (s.empty() ? "" : ", ") + names[i];
  }
  return s.empty() ? "none" : s;
}

std::string printable(const std::string& s) {
  std::string out;
  for (unsigned char c : s) {
    if (c < 0x20 || c == 0x7f) {
      char hex[8];
      std::snprintf(hex, sizeof hex, "\\x%02X", c);
      out += hex;
    } else {
      out += static_cast<char>(c);
    }
  }
  return out;
}

P::P() : d_(Case::descriptor()) {}

P P::operator()(const char* name, int index) const {
  P out = *this;
  const auto* f = d_->FindFieldByName(name);
  MG_ASSERT(f != nullptr);
  out.path_.push_back({f, index});
  out.d_ = f->message_type();
  return out;
}

std::optional<P> P::dotted(const std::string& dotted) const {
  P out = *this;
  for (const auto& part : split(dotted, '.')) {
    if (!out.d_ || !out.d_->FindFieldByName(part)) return std::nullopt;
    out = out(part.c_str());
  }
  return out;
}

void Checker::positive(const P& el, const std::string& lbl, const char* field, double v) {
  if (!(v > 0)) add(el(field), lbl + ": field " + field + " must be > 0 (got " + num(v) + ")");
}

void Checker::nonNegative(const P& el, const std::string& lbl, const char* field, double v) {
  if (!(v >= 0)) add(el(field), lbl + ": field " + field + " must be >= 0 (got " + num(v) + ")");
}

void Checker::finite(const P& el, const std::string& lbl, const char* field, double v) {
  if (!std::isfinite(v))
    add(el(field), lbl + ": field " + field + " must be finite (got " + num(v) + ")");
}

void Checker::name(const P& el, const std::string& lbl, const char* kind, const std::string& n) {
  if (n.empty()) {
    add(el, lbl + ": field name must be set (every element needs a unique name)");
    return;
  }
  if (n.size() > kMaxNameLength) {
    add(el("name"), lbl.substr(0, 40) + "...: field name is " + std::to_string(n.size()) +
                        " characters long (at most " + std::to_string(kMaxNameLength) +
                        ": it prefixes output columns)");
    return;
  }
  if (!validElementName(n)) {
    add(el("name"), lbl + ": field name '" + n +
                        "' may hold only letters, digits and '_' (it prefixes output columns)");
    return;
  }
  auto [it, fresh] =
      names_.emplace(n, std::make_pair(std::string(kind), s_.where(el("name").path())));
  if (!fresh)
    add(el("name"), lbl + ": field name '" + n + "' is already used by " + it->second.first + " '" +
                        n + "' (" + it->second.second + ")");
}

void Checker::bus(const P& el, const std::string& lbl, const char* field, const std::string& b) {
  if (b.empty()) {
    add(el(field),
        lbl + ": field " + field + " must name a bus (buses: " + nameList(c_.buses()) + ")");
  } else if (!hasName(c_.buses(), b)) {
    add(el(field),
        lbl + ": field " + field + ": no bus '" + b + "' (buses: " + nameList(c_.buses()) + ")");
  }
}

std::string Checker::approx(double x) {
  char text[32];
  std::snprintf(text, sizeof text, "%.4g", x);
  return text;
}

// An item whose companion impedance z is below net::kMinImpedanceOhmPerVolt times the peak
// phase voltage at its nodes has a current made of the node voltages' rounding.
void Checker::resolvable(const P& at, const std::string& lbl, const std::string& what, double z_ohm,
                         double v_peak_V, const std::string& fix) {
  const double z_min = net::kMinImpedanceOhmPerVolt * v_peak_V;
  if (!(z_ohm > 0) || !(v_peak_V > 0) || !(z_ohm < z_min)) return;  // 0, NaN: reported elsewhere
  add(at, lbl + ": " + what + " is " + approx(z_ohm) + " ohm at the network step, below " +
              approx(z_min) +
              " ohm, the smallest impedance whose current the solver resolves next to " +
              approx(v_peak_V) + " V peak phase voltage (" + num(net::kMinImpedanceOhmPerVolt) +
              " ohm per volt: the current is the voltage across the item over its impedance, and "
              "with the node voltages exact to a few 1e-16 of their size its rounding error is "
              "about 3e-16 V / z, 3e-6 A at the bound); " +
              fix);
}

Checker::Checker(const Case& c, const SourceMap& s) : c_(c), s_(s) {
  for (const auto& b : c_.buses())
    if (b.v_ll_rms_v() > 0) bus_peak_[b.name()] = std::sqrt(2.0 / 3.0) * b.v_ll_rms_v();
}

double Checker::busPeak(const std::string& bus) const {
  const auto it = bus_peak_.find(bus);
  return it == bus_peak_.end() ? 0.0 : it->second;
}

double Checker::rlImpedance(double r_ohm, double l_H) const {
  return 1.0 / net::PassiveBank::rlConductance(r_ohm, l_H, c_.solver().dt_s());
}

double Checker::capacitorImpedance(double c_F) const {
  return 1.0 / net::PassiveBank::capacitorConductance(c_F, c_.solver().dt_s());
}

}  // namespace mg::cases
