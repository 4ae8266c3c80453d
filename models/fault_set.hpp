// FaultSet: a named body condition, the canonical sorted list of faults of one robot
// (docs/faults.md). Its canonical string, e.g. "ankle_pitch_r:weak@0.4;knee_l:locked@120",
// is the key for "body condition" everywhere (model files, archive, API).
//
// This header knows only the faults themselves: kinds, parameter counts and ranges that
// hold for any robot, and contradictions inside one set. Whether a target exists on a
// robot, and what a fault does to it, is models/faults.hpp.
#pragma once

#include <nlohmann/json_fwd.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace regait::models {

// A fault set that cannot be used; what() names the fault and the problem, e.g.
// "fault 'knee_l:weak@1.5': weak factor must be > 0 and < 1, got 1.5".
class FaultError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

// The kinds of DESIGN.md section 3; the names are the same everywhere.
enum class FaultKind {
  locked,        // joint stuck; [units 0..255]: at that position, else where it is
  limp,          // no torque
  weak,          // torque limit x factor, 0 < factor < 1
  offset,        // calibration error: the joint reaches command + units, -64..64
  drift,         // thermal drift coefficient, units/°C, -2..2 (replaces the servo's)
  sensor_dead,   // reading frozen at its value when the fault appeared
  sensor_noise,  // Gaussian noise, sigma in the channel's unit (replaces the model's)
};

std::string_view fault_kind_name(FaultKind kind) noexcept;
std::optional<FaultKind> fault_kind_from_name(std::string_view name) noexcept;
// sensor_dead and sensor_noise apply to sensor channels; the others to joints.
bool is_sensor_fault(FaultKind kind) noexcept;

struct Fault {
  std::string target;          // joint name, or sensor channel name ("imu.rate", "knee_l.position")
  FaultKind kind = FaultKind::limp;
  std::vector<double> params;  // in the kind's units; see FaultKind

  bool operator==(const Fault&) const = default;
};

// The canonical text of one fault: "target:kind" or "target:kind@p1,p2" (numbers in
// their shortest round-trip form, integers without a fraction).
std::string to_string(const Fault& fault);

class FaultSet {
 public:
  FaultSet() = default;  // the intact body
  // Sorts into canonical order (target, then kind name). Throws FaultError for a bad
  // target name, a wrong parameter count or range, the same kind twice on one target,
  // or contradictory faults on one target (more than one of locked / limp / weak;
  // sensor_dead with sensor_noise; joint and sensor kinds on one name).
  explicit FaultSet(std::vector<Fault> faults);

  // The canonical string or any reordering of it; spaces around entries are ignored;
  // "" is the intact body. Throws FaultError naming the bad entry.
  static FaultSet parse(std::string_view text);
  // An array of {"target", "kind", "params"} objects ("params" optional), or an
  // object {"faults": [...]}. Throws FaultError naming the element.
  static FaultSet from_json(const nlohmann::json& value);

  std::string to_string() const;   // canonical; parse(to_string()) == *this
  nlohmann::json to_json() const;  // the array form; from_json(to_json()) == *this

  const std::vector<Fault>& faults() const noexcept { return faults_; }
  bool empty() const noexcept { return faults_.empty(); }
  std::size_t size() const noexcept { return faults_.size(); }
  // The fault of `kind` on `target`, or null.
  const Fault* find(std::string_view target, FaultKind kind) const noexcept;

  // Both sets together (a fault in both counts once); throws FaultError if the union
  // is contradictory.
  FaultSet with(const FaultSet& more) const;
  // Without the faults of `some` (matched by target and kind; parameters ignored).
  FaultSet without(const FaultSet& some) const;

  bool operator==(const FaultSet&) const = default;

 private:
  std::vector<Fault> faults_;
};

}  // namespace regait::models
