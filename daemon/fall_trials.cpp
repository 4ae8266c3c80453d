#include "daemon/fall_trials.hpp"

#include <algorithm>
#include <map>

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

namespace {

FallTrial walk(RobotTrials& trials, const DeployedController& deployed) {
  evolution::VrmController controller(deployed.program, deployed.settings, deployed.mirror);
  return {deployed.hash, trials.run(controller).outcome};
}

}  // namespace

FallTrialsResult run_fall_trials(RobotTrials& trials, const DeployedController& running,
                                 const std::vector<FallTrialCandidate>& candidates, const FallTrialsConfig& config,
                                 double reference_m) {
  const double start_s = trials.robot_seconds();
  FallTrialsResult result;
  result.baseline = walk(trials, running);
  const auto beats_baseline = [&](const FallTrial& t) {
    if (t.measured.fell) return false;
    return result.baseline.measured.fell ? t.measured.distance_m > config.margin_m
                                         : t.measured.distance_m > result.baseline.measured.distance_m + config.margin_m;
  };
  for (const FallTrialCandidate& c : candidates) {
    result.tried.push_back(walk(trials, *c.controller));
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
