// FaultSet: canonical order, canonical string and JSON form, and the checks that hold
// for any robot (docs/faults.md).
#include "models/fault_set.hpp"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <iterator>
#include <limits>
#include <nlohmann/json.hpp>
#include <system_error>
#include <utility>

namespace regait::models {
namespace {

using nlohmann::json;

struct KindInfo {
  FaultKind kind;
  std::string_view name;
  std::size_t min_params;
  std::size_t max_params;
  double lo;            // parameter range, inclusive unless the flags say otherwise
  double hi;
  bool open_lo;
  bool open_hi;
  std::string_view meaning;  // for messages: what the parameter is
};

constexpr double kMaxOffsetUnits = 64.0;   // a quarter of the servo range
constexpr double kMaxDriftPerC = 2.0;      // units/°C; the modelled R/C servo drifts 0.05
constexpr double kMaxNoiseSigma = 1000.0;  // in the channel's unit

constexpr std::array<KindInfo, 7> kKinds = {{
    {FaultKind::locked, "locked", 0, 1, 0.0, 255.0, false, false, "locked position (servo units)"},
    {FaultKind::limp, "limp", 0, 0, 0, 0, false, false, ""},
    {FaultKind::weak, "weak", 1, 1, 0.0, 1.0, true, true, "weak factor"},
    {FaultKind::offset, "offset", 1, 1, -kMaxOffsetUnits, kMaxOffsetUnits, false, false, "offset (servo units)"},
    {FaultKind::drift, "drift", 1, 1, -kMaxDriftPerC, kMaxDriftPerC, false, false, "drift coefficient (units/°C)"},
    {FaultKind::sensor_dead, "sensor_dead", 0, 0, 0, 0, false, false, ""},
    {FaultKind::sensor_noise, "sensor_noise", 1, 1, 0.0, kMaxNoiseSigma, false, false, "noise sigma"},
}};

const KindInfo& info(FaultKind kind) {
  for (const KindInfo& k : kKinds)
    if (k.kind == kind) return k;
  return kKinds[0];
}

std::string format_param(double value) {
  if (value == 0.0) value = 0.0;  // no "-0"
  std::array<char, 32> buffer{};
  const auto result = std::to_chars(buffer.data(), buffer.data() + buffer.size(), value);
  return std::string(buffer.data(), result.ptr);
}

std::string in_quotes(std::string_view text) { return "'" + std::string(text) + "'"; }

[[noreturn]] void refuse(const std::string& what, const std::string& problem) {
  throw FaultError("fault " + what + ": " + problem);
}

bool name_char(char c) {
  return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' ||
         c == '-' || c == '.';
}

std::string range_text(const KindInfo& k) {
  if (k.open_lo && k.open_hi) return "must be > " + format_param(k.lo) + " and < " + format_param(k.hi);
  return "must be in [" + format_param(k.lo) + ", " + format_param(k.hi) + "]";
}

// Everything about one fault that does not depend on the robot.
void check_fault(const Fault& f) {
  const std::string what = in_quotes(to_string(f));
  if (f.target.empty()) refuse(what, "empty target name");
  if (!std::all_of(f.target.begin(), f.target.end(), name_char))
    refuse(what, "target name " + in_quotes(f.target) + " may hold only letters, digits, '_', '-' and '.'");
  const KindInfo& k = info(f.kind);
  if (f.params.size() < k.min_params || f.params.size() > k.max_params) {
    const std::string expected = k.max_params == 0   ? "takes no parameter"
                                 : k.min_params == 0 ? "takes at most 1 parameter"
                                                     : "takes exactly 1 parameter";
    refuse(what, std::string(k.name) + " " + expected + ", got " + std::to_string(f.params.size()));
  }
  for (const double p : f.params) {
    const bool below = k.open_lo ? !(p > k.lo) : !(p >= k.lo);
    const bool above = k.open_hi ? !(p < k.hi) : !(p <= k.hi);
    if (!std::isfinite(p) || below || above)
      refuse(what, std::string(k.meaning) + " " + range_text(k) + ", got " + format_param(p));
  }
}

bool torque_kind(FaultKind kind) {
  return kind == FaultKind::locked || kind == FaultKind::limp || kind == FaultKind::weak;
}

// Contradictions between the (sorted) faults of one set.
void check_contradictions(const std::vector<Fault>& faults) {
  for (std::size_t i = 0; i < faults.size(); ++i) {
    for (std::size_t j = i + 1; j < faults.size() && faults[j].target == faults[i].target; ++j) {
      const Fault& a = faults[i];
      const Fault& b = faults[j];
      const std::string pair = in_quotes(to_string(a)) + " and " + in_quotes(to_string(b));
      if (a.kind == b.kind)
        throw FaultError("faults " + pair + ": two " + std::string(fault_kind_name(a.kind)) + " faults on " +
                         in_quotes(a.target));
      if (is_sensor_fault(a.kind) != is_sensor_fault(b.kind))
        throw FaultError("faults " + pair + ": " + in_quotes(a.target) +
                         " cannot be both a joint and a sensor channel");
      if (torque_kind(a.kind) && torque_kind(b.kind))
        throw FaultError("faults " + pair + ": contradictory on " + in_quotes(a.target) +
                         " (at most one of locked, limp, weak per joint)");
      if (is_sensor_fault(a.kind) && is_sensor_fault(b.kind))
        throw FaultError("faults " + pair + ": contradictory on " + in_quotes(a.target) +
                         " (a dead sensor has no noise)");
    }
  }
}

bool canonical_less(const Fault& a, const Fault& b) {
  if (a.target != b.target) return a.target < b.target;
  return fault_kind_name(a.kind) < fault_kind_name(b.kind);
}

std::string_view trim(std::string_view text) {
  const auto space = [](char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r'; };
  while (!text.empty() && space(text.front())) text.remove_prefix(1);
  while (!text.empty() && space(text.back())) text.remove_suffix(1);
  return text;
}

Fault parse_entry(std::string_view entry) {
  const std::string what = in_quotes(entry);
  const std::size_t colon = entry.find(':');
  if (colon == std::string_view::npos) refuse(what, "expected \"target:kind\" or \"target:kind@param\"");
  Fault fault;
  fault.target = std::string(entry.substr(0, colon));
  const std::size_t at = entry.find('@', colon);
  const std::string_view kind = entry.substr(colon + 1, (at == std::string_view::npos ? entry.size() : at) - colon - 1);
  const auto parsed_kind = fault_kind_from_name(kind);
  if (!parsed_kind)
    refuse(what, "unknown fault kind " + in_quotes(kind) +
                     " (expected locked, limp, weak, offset, drift, sensor_dead or sensor_noise)");
  fault.kind = *parsed_kind;
  if (at != std::string_view::npos) {
    std::string_view params = entry.substr(at + 1);
    for (;;) {
      const std::size_t comma = std::min(params.find(','), params.size());
      const std::string_view text = params.substr(0, comma);
      double value = 0.0;
      const auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), value);
      if (text.empty() || error != std::errc() || end != text.data() + text.size() || !std::isfinite(value))
        refuse(what, "parameter " + in_quotes(text) + " is not a finite number");
      fault.params.push_back(value);
      if (comma == params.size()) break;
      params.remove_prefix(comma + 1);
    }
  }
  return fault;
}

}  // namespace

std::string_view fault_kind_name(FaultKind kind) noexcept { return info(kind).name; }

std::optional<FaultKind> fault_kind_from_name(std::string_view name) noexcept {
  for (const KindInfo& k : kKinds)
    if (k.name == name) return k.kind;
  return std::nullopt;
}

bool is_sensor_fault(FaultKind kind) noexcept {
  return kind == FaultKind::sensor_dead || kind == FaultKind::sensor_noise;
}

std::string to_string(const Fault& fault) {
  std::string text = fault.target + ":" + std::string(fault_kind_name(fault.kind));
  for (std::size_t i = 0; i < fault.params.size(); ++i) text += (i == 0 ? "@" : ",") + format_param(fault.params[i]);
  return text;
}

FaultSet::FaultSet(std::vector<Fault> faults) : faults_(std::move(faults)) {
  for (Fault& f : faults_) {
    check_fault(f);
    for (double& p : f.params)
      if (p == 0.0) p = 0.0;  // -0 and 0 are one condition
  }
  // stable insertion sort: a few faults, and no temporary buffer (std::stable_sort's,
  // taken with operator new(nothrow) and given back by GCC 12's libstdc++ in a way ASan
  // reads as free(): an alloc-dealloc mismatch in the servo emulator's thread)
  for (auto it = faults_.begin(); it != faults_.end(); ++it)
    std::rotate(std::upper_bound(faults_.begin(), it, *it, canonical_less), it, std::next(it));
  check_contradictions(faults_);
}

FaultSet FaultSet::parse(std::string_view text) {
  std::vector<Fault> faults;
  if (trim(text).empty()) return FaultSet();
  std::size_t start = 0;
  for (;;) {
    const std::size_t end = std::min(text.find(';', start), text.size());
    const std::string_view entry = trim(text.substr(start, end - start));
    if (entry.empty()) throw FaultError("fault set " + in_quotes(text) + ": empty entry (stray ';')");
    faults.push_back(parse_entry(entry));
    if (end == text.size()) break;
    start = end + 1;
  }
  return FaultSet(std::move(faults));
}

FaultSet FaultSet::from_json(const json& value) {
  const json* array = &value;
  if (value.is_object()) {
    for (const auto& item : value.items())
      if (item.key() != "faults") throw FaultError("faults JSON: " + item.key() + ": unknown key");
    if (!value.contains("faults")) throw FaultError("faults JSON: expected an array or {\"faults\": [...]}");
    array = &value["faults"];
  }
  if (!array->is_array()) throw FaultError("faults JSON: expected an array of faults, got " + array->dump());
  std::vector<Fault> faults;
  for (std::size_t i = 0; i < array->size(); ++i) {
    const json& element = (*array)[i];
    const std::string path = "faults[" + std::to_string(i) + "]";
    if (!element.is_object()) throw FaultError(path + ": expected an object, got " + element.dump());
    for (const auto& item : element.items()) {
      if (item.key() != "target" && item.key() != "kind" && item.key() != "params")
        throw FaultError(path + "." + item.key() + ": unknown key");
    }
    const auto target = element.find("target");
    if (target == element.end() || !target->is_string())
      throw FaultError(path + ".target: expected a joint or sensor name");
    const auto kind = element.find("kind");
    if (kind == element.end() || !kind->is_string()) throw FaultError(path + ".kind: expected a fault kind name");
    Fault fault;
    fault.target = target->get<std::string>();
    const auto parsed_kind = fault_kind_from_name(kind->get<std::string>());
    if (!parsed_kind) throw FaultError(path + ".kind: unknown fault kind " + in_quotes(kind->get<std::string>()));
    fault.kind = *parsed_kind;
    if (const auto params = element.find("params"); params != element.end()) {
      if (!params->is_array()) throw FaultError(path + ".params: expected an array of numbers");
      for (const json& p : *params) {
        if (!p.is_number()) throw FaultError(path + ".params: expected numbers, got " + p.dump());
        fault.params.push_back(p.get<double>());
      }
    }
    faults.push_back(std::move(fault));
  }
  return FaultSet(std::move(faults));
}

std::string FaultSet::to_string() const {
  std::string text;
  for (const Fault& f : faults_) text += (text.empty() ? "" : ";") + models::to_string(f);
  return text;
}

json FaultSet::to_json() const {
  json array = json::array();
  for (const Fault& f : faults_)
    array.push_back({{"target", f.target}, {"kind", fault_kind_name(f.kind)}, {"params", f.params}});
  return array;
}

const Fault* FaultSet::find(std::string_view target, FaultKind kind) const noexcept {
  for (const Fault& f : faults_)
    if (f.target == target && f.kind == kind) return &f;
  return nullptr;
}

FaultSet FaultSet::with(const FaultSet& more) const {
  std::vector<Fault> all = faults_;
  for (const Fault& f : more.faults_)
    if (std::find(faults_.begin(), faults_.end(), f) == faults_.end()) all.push_back(f);  // idempotent
  return FaultSet(std::move(all));
}

FaultSet FaultSet::without(const FaultSet& some) const {
  FaultSet rest;
  for (const Fault& f : faults_)
    if (some.find(f.target, f.kind) == nullptr) rest.faults_.push_back(f);
  return rest;
}

}  // namespace regait::models
