#include "daemon/recovery_policy.hpp"

#include <algorithm>

namespace regait::daemon {

namespace {
// A diverged evaluation is a failed one: it counts as a fall where it stopped.
bool fell(const evolution::Outcome& o) { return o.fell || o.diverged; }
}  // namespace

int compare_on_damaged_body(const evolution::Outcome& a, const evolution::Outcome& b,
                            const RecoveryPolicyConfig& config, double margin_m) {
  if (fell(a) != fell(b)) return fell(a) ? -1 : 1;
  const bool a_walks = a.distance_m >= config.walking_m;
  const bool b_walks = b.distance_m >= config.walking_m;
  if (a_walks != b_walks) return a_walks ? 1 : -1;
  if (a.distance_m > b.distance_m + margin_m) return 1;
  if (b.distance_m > a.distance_m + margin_m) return -1;
  return 0;
}

bool should_deploy(const evolution::Outcome& candidate, const evolution::Outcome& running, bool instant,
                   const RecoveryPolicyConfig& config) {
  return compare_on_damaged_body(candidate, running, config, instant ? 0.0 : config.margin_m) > 0;
}

evolution::Outcome as_observed(const evolution::Outcome& predicted, const RobotRecord& record,
                               const RecoveryPolicyConfig& config) {
  if (record.robot_s < config.trial_s) {
    if (record.robot_s < config.walking_seen_s || record.falls > 0 || !record.measured_m) return predicted;
    const double measured = *record.measured_m * config.evaluation_s / record.robot_s;
    if (measured < config.walking_m) return predicted;  // standing, or too early to tell
    evolution::Outcome o = predicted;
    o.fell = false;
    o.diverged = false;
    o.distance_m = std::max(predicted.distance_m, measured);
    return o;
  }
  evolution::Outcome o = predicted;
  o.fell = record.falls > 0;
  o.diverged = false;
  if (record.measured_m) o.distance_m = *record.measured_m * config.evaluation_s / record.robot_s;
  return o;
}

const char* to_string(TrialVerdict verdict) noexcept {
  switch (verdict) {
    case TrialVerdict::undecided: return "undecided";
    case TrialVerdict::keep: return "keep";
    case TrialVerdict::revert: return "revert";
  }
  return "?";
}

TrialVerdict judge_trial(const TrialMeasurement& m, const RecoveryPolicyConfig& config) {
  if (m.fell && !(m.previous_known && m.previous_fell)) return TrialVerdict::revert;
  if (m.robot_s < config.trial_s) return TrialVerdict::undecided;
  const double predicted = m.predicted_m * m.robot_s / config.evaluation_s;
  const bool short_of_prediction = m.measured_m < config.trial_shortfall * predicted;
  if (!short_of_prediction) return TrialVerdict::keep;
  if (!m.previous_known) return TrialVerdict::keep;  // nothing measured to go back to
  const bool worse_than_before = m.measured_m < m.previous_rate_m_s * m.robot_s;
  return worse_than_before ? TrialVerdict::revert : TrialVerdict::keep;
}

}  // namespace regait::daemon
