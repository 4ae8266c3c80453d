// Falls and stalls no diagnosis explains (docs/daemon.md, "Falls and stalls no diagnosis
// explains"): the walker keeps falling, or walks less than half its pace, and the detector
// names nothing (a hip roll or an ankle roll locked near where the walker holds it, a hip
// pitch at 0.6 of its torque) nor does the offset probe find a calibration error after a
// fall. The robot itself then chooses, as Intelligent Trial and Error does:
// the running walker walks a short trial (the baseline), then the candidates one after
// another, each measured by the robot's own odometry (daemon/robot_trials.hpp), until one
// walks `good_fraction` of the reference pace or all have walked. The best that did not
// fall and walked farther than the baseline (which fell, or by `margin_m`) is the answer;
// the supervisor takes it (a walker deployed, a correction kept as a calibration).
//
// The candidates: first the running walker itself with a calibration correction, for the
// offset probe's nearest hypotheses where its standing test accepted none (a walk tells
// what a rocking stance cannot: below); then each genome the repertoire holds an entry
// for, once, the ones that serve the most conditions first (a walker for many damaged
// bodies is likelier to serve one nobody named), ties by hash.
//
// The corrections: the probe's ranking names the joint and the direction of an ankle
// roll's error of -20 units but not its size (its nearest hypotheses are -6 .. -9: the
// robot rocks on the foot's edge, and the mean stance reads a fraction of the error),
// and on the SimHal the walker with a correction keeps its pace in a 4-s walk only within
// a few units of the error (with ankle_roll_r 20 off: -20 and -21 walked 0.17-0.19 m, -14
// 0.17 m or a fall, -7 and the wrong direction a fall). So for each of the first `pairs`
// joints-and-directions of the ranking:
// 3u, 2u, then its nearest size u (within max_units), the larger first: a walk that keeps
// the pace ends the session, and 4 s of walking do not tell -14 from -20 (both kept the
// pace; -6 off, the walker falls within its 20-s evaluation).
#pragma once

#include <cstddef>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "daemon/control_tick.hpp"
#include "daemon/offset_probe.hpp"
#include "daemon/repertoire.hpp"
#include "daemon/robot_trials.hpp"
#include "evolution/evaluator.hpp"

namespace regait::daemon {

// recovery.fall_trials in the daemon's configuration (daemon/daemon_config.cpp checks the ranges).
struct FallTrialsConfig {
  bool enabled = true;
  int after_falls = 2;         // falls of the running walker since its deployment
  double stall_s = 20;         // s: or, over this much robot time of walking, ...
  double stall_fraction = 0.5; // ... less than this share of its predicted pace (by the odometry)
  int max_sessions = 2;        // per body condition (a diagnosis or a clearing starts again)
  double walk_s = 4;           // s, each trial's walk
  int max_candidates = 12;     // repertoire walkers tried in a session, at most
  double good_fraction = 0.8;  // of the reference pace: a candidate this good ends the session
  double margin_m = 0.03;      // m in walk_s a candidate must beat a baseline that did not fall by
  int correction_pairs = 3;    // joints-and-directions of the probe's ranking walked with corrections (0: none)
};

struct FallTrialCandidate {
  std::shared_ptr<const DeployedController> controller;
  int conditions = 0;  // repertoire entries it is the genome for
  // set: the running walker (`controller`) with this correction on the HAL, on top of its own
  std::optional<OffsetHypothesis> correction;
};

// The corrections worth a walk for the probe's ranking `nearest` (nearest first): see above.
std::vector<OffsetHypothesis> correction_candidates(const std::vector<OffsetHypothesis>& nearest, int pairs,
                                                    int max_units);

// The repertoire's distinct walkers but `running_hash`, most conditions first, at most `max`.
std::vector<FallTrialCandidate> fall_trial_candidates(const Repertoire& repertoire, const std::string& running_hash,
                                                      int max);

struct FallTrial {
  std::string hash;
  std::optional<OffsetHypothesis> correction;  // the candidate's
  evolution::Outcome measured;  // by the robot (RobotTrials): forward progress, fell
};

struct FallTrialsResult {
  FallTrial baseline;               // the running walker's trial
  std::vector<FallTrial> tried;     // the candidates', in order: tried[i] is candidates[i]'s
  std::optional<std::size_t> best;  // index into tried (and the candidates): the answer, if any
  double robot_s = 0;               // robot time the session took
};

// One session on `trials` (the HAL the loop lent, `hardware`; each walk its configured
// walk_ticks, set from walk_s by the caller): `running` first, then `candidates` in order;
// a correction is on the HAL for its walk only (taken back on every way out). `reference_m`:
// the pace a walker should keep, in m per walk (the running walker's on the body it was
// deployed for); none ends the session early if it is not positive.
// Throws what RobotTrials::run throws (TrialsStopped, a HAL failure, a robot that does not
// stand up).
FallTrialsResult run_fall_trials(RobotTrials& trials, hal::HardwareComponent& hardware, const DeployedController& running,
                                 const std::vector<FallTrialCandidate>& candidates, const FallTrialsConfig& config,
                                 double reference_m);

}  // namespace regait::daemon
