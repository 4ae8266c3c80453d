// The recovery's decisions, from outcomes alone (docs/daemon.md, "Recovery"): which of
// two genomes serves a damaged body better, whether to swap, and whether a swap the robot
// has walked should stand. No simulation, no child process, no clock: the supervisor
// brings the numbers (evaluations on the body as diagnosed, the robot's own odometry),
// the policy decides, and its tests run in milliseconds with stub outcomes.
#pragma once

#include <optional>

#include "evolution/evaluator.hpp"

namespace regait::daemon {

struct RecoveryPolicyConfig {
  // m in the 20-s evaluation a candidate must walk farther than the running genome
  // (instant candidates, known in advance, need only be farther)
  double margin_m = 0.02;
  double walking_m = 0.2;        // m in 20 s: below this a genome stands (or steps in place)
  double evaluation_s = 20.0;    // s, the evaluation the outcomes come from
  // the robot's own check of a swap: after trial_s of robot time in the running mode, the
  // progress it measured against the prediction
  double trial_s = 12.0;
  double trial_shortfall = 0.5;  // measured below this share of the prediction: a shortfall
  // a shorter record that already shows the running genome walking upright (no fall, its
  // measured progress at walking_m per evaluation_s or more) counts as walking after this
  // much robot time: a walker is not swapped for a stander in its first seconds on a body
  double walking_seen_s = 4.0;
  int max_trials = 3;            // swaps reverted per body condition before the policy stops swapping
};

// The damaged-body ranking: a genome that stays up beats one that falls; then one that
// walks beats one that stands; then the farther. The walk fitness, whose foot-slip term
// outranks a lame walker dragging its damaged leg by any stander, is not used: a stander
// is never put above a genome that walks on the same body.
// > 0: `a` serves the body better than `b`; < 0: worse; 0: as well (within margin_m).
int compare_on_damaged_body(const evolution::Outcome& a, const evolution::Outcome& b,
                            const RecoveryPolicyConfig& config, double margin_m);

// Swap the running genome for `candidate` (both evaluated on the body as diagnosed)?
// `instant`: a candidate known in advance (repertoire, archive), margin 0.
bool should_deploy(const evolution::Outcome& candidate, const evolution::Outcome& running, bool instant,
                   const RecoveryPolicyConfig& config);

// What the robot itself showed with the running genome on this body so far.
struct RobotRecord {
  double robot_s = 0;                 // s of robot time it has run on the body (since the diagnosis)
  int falls = 0;                      // falls meanwhile (the loop's IMU test)
  std::optional<double> measured_m;   // m of forward progress meanwhile, from odometry, if known
};

// The running genome's outcome on the body as the robot showed it: after trial_s of
// robot time, whether it fell and (with odometry) how far it went replace the prediction,
// which was made on the body as diagnosed, not on the true one. A walker predicted to
// fall on a diagnosis that overestimates the damage, but walking on the robot, is not
// replaced by a stander. Earlier, from walking_seen_s on, a record that shows it walking
// upright already counts: no fall, and the farther of the predicted and measured
// distance (a false diagnosis right after a swap does not put a stander in its place).
evolution::Outcome as_observed(const evolution::Outcome& predicted, const RobotRecord& record,
                               const RecoveryPolicyConfig& config);

// What the robot measured after a swap, and what the genome it replaced measured before.
struct TrialMeasurement {
  double robot_s = 0;            // s of robot time the new genome has run (upright, running)
  double measured_m = 0;         // m of forward progress the odometry measured in that time
  bool fell = false;             // the robot fell meanwhile
  double predicted_m = 0;        // m, the new genome's 20-s evaluation distance on the diagnosed body
  double previous_rate_m_s = 0;  // m/s the replaced genome measured on the robot before the swap
  bool previous_fell = false;    // the replaced genome fell on the robot after the fault
  bool previous_known = false;   // the replaced genome ran long enough on this body to be measured
};

enum class TrialVerdict { undecided, keep, revert };
const char* to_string(TrialVerdict verdict) noexcept;

// Keep or revert a swap once the robot has walked it: revert when the robot falls where
// the replaced genome did not, or when it makes less progress than both the prediction
// (by trial_shortfall) and the replaced genome did on the robot.
TrialVerdict judge_trial(const TrialMeasurement& m, const RecoveryPolicyConfig& config);

}  // namespace regait::daemon
