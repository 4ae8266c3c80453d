#include "daemon/fall_trials.hpp"

#include <algorithm>
#include <cstdlib>
#include <map>
#include <utility>

#include "evolution/controller.hpp"

namespace regait::daemon {

std::vector<FallTrialCandidate> fall_trial_candidates(const Repertoire& repertoire, const std::string& running_hash,
                                                      int max) {
  std::map<std::string, FallTrialCandidate> by_hash;
  for (const RepertoireEntry& e : repertoire.entries()) {
    if (!e.controller || e.controller->hash == running_hash) continue;
    FallTrialCandidate& c = by_hash[e.controller->hash];
    c.controller = e.controller;
    ++c.conditions;
  }
  std::vector<FallTrialCandidate> out;
  for (auto& [hash, c] : by_hash) out.push_back(std::move(c));
  std::stable_sort(out.begin(), out.end(), [](const FallTrialCandidate& a, const FallTrialCandidate& b) {
    return a.conditions > b.conditions;  // the map gave them in hash order
  });
  if (static_cast<int>(out.size()) > max) out.resize(static_cast<std::size_t>(std::max(max, 0)));
  return out;
}

std::vector<OffsetHypothesis> correction_candidates(const std::vector<OffsetHypothesis>& nearest, int pairs,
                                                    int max_units) {
  std::vector<OffsetHypothesis> out;
  std::vector<std::pair<int, bool>> seen;  // (joint, positive)
  for (const OffsetHypothesis& h : nearest) {
    if (static_cast<int>(seen.size()) >= pairs) break;
    if (h.units == 0) continue;
    const std::pair<int, bool> pair{h.joint, h.units > 0};
    if (std::find(seen.begin(), seen.end(), pair) != seen.end()) continue;
    seen.push_back(pair);
    for (int k = 3; k >= 1; --k)  // the stance reads a fraction of the error: the larger sizes first
      if (std::abs(k * h.units) <= max_units) out.push_back({h.joint, k * h.units});
  }
  return out;
}

namespace {

FallTrial walk(RobotTrials& trials, hal::HardwareComponent& hardware, const DeployedController& deployed,
               const std::optional<OffsetHypothesis>& correction) {
  struct Corrected {  // on the HAL for this walk only
    hal::HardwareComponent& hardware;
    int joint, base;
    Corrected(hal::HardwareComponent& hw, const OffsetHypothesis& h)
        : hardware(hw), joint(h.joint), base(hw.correction(h.joint)) {
      hardware.set_correction(joint, base + h.units);
    }
    ~Corrected() { hardware.set_correction(joint, base); }
    Corrected(const Corrected&) = delete;
    Corrected& operator=(const Corrected&) = delete;
  };
  evolution::VrmController controller(deployed.program, deployed.settings, deployed.mirror);
  if (!correction) return {deployed.hash, correction, trials.run(controller).outcome};
  try {
    const Corrected corrected(hardware, *correction);
    return {deployed.hash, correction, trials.run(controller).outcome};
  } catch (const NotStoodUp&) {
    // a correction the robot cannot stand with: a fall; without it, it stands again
    FallTrial t{deployed.hash, correction, {}};
    t.measured.fell = true;
    return t;
  }
}

}  // namespace

FallTrialsResult run_fall_trials(RobotTrials& trials, hal::HardwareComponent& hardware, const DeployedController& running,
                                 const std::vector<FallTrialCandidate>& candidates, const FallTrialsConfig& config,
                                 double reference_m) {
  const double start_s = trials.robot_seconds();
  FallTrialsResult result;
  result.baseline = walk(trials, hardware, running, std::nullopt);
  const auto beats_baseline = [&](const FallTrial& t) {
    if (t.measured.fell) return false;
    return result.baseline.measured.fell ? t.measured.distance_m > config.margin_m
                                         : t.measured.distance_m > result.baseline.measured.distance_m + config.margin_m;
  };
  for (const FallTrialCandidate& c : candidates) {
    result.tried.push_back(walk(trials, hardware, *c.controller, c.correction));
    const FallTrial& t = result.tried.back();
    if (beats_baseline(t) && (!result.best || t.measured.distance_m > result.tried[*result.best].measured.distance_m))
      result.best = result.tried.size() - 1;
    if (result.best && reference_m > 0 &&
        result.tried[*result.best].measured.distance_m >= config.good_fraction * reference_m)
      break;
  }
  result.robot_s = trials.robot_seconds() - start_s;
  return result;
}

}  // namespace regait::daemon
