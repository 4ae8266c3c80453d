// Evaluator: what evolution asks of the world. sim/ implements it with ODE;
// evolution/ never includes ODE.
#pragma once

#include <nlohmann/json_fwd.hpp>

#include "evolution/controller.hpp"
#include "evolution/genome.hpp"

namespace regait::evolution {

// The result of one evaluation: the fitness evolution selects on, plus the plain
// physical outcomes that users judge gaits by.
struct Outcome {
  double fitness = 0.0;       // higher is better (the configured fitness function)
  double distance_m = 0.0;    // forward (-y) displacement of the torso, m
  double lateral_m = 0.0;     // |x| displacement of the torso, m
  double heading_deg = 0.0;   // change of the torso's heading, degrees (signed)
  int survived_ticks = 0;     // control ticks before the fall (or all of them)
  bool fell = false;
  int steps = 0;              // foot lift-offs followed by touch-downs, both feet
  double slip_m = 0.0;        // horizontal displacement of the feet over their stances, m
  double energy_j = 0.0;      // mechanical work of the servos, J
  bool diverged = false;      // numerical blow-up: scored as a failed evaluation

  friend bool operator==(const Outcome&, const Outcome&) = default;
};

// {"fitness":…, "distance_m":…, "lateral_m":…, "heading_deg":…, "survived_ticks":…,
//  "fell":…, "steps":…, "slip_m":…, "energy_j":…, "diverged":…}: what the CLI prints.
nlohmann::json to_json(const Outcome& outcome);

class Evaluator {
 public:
  virtual ~Evaluator() = default;
  // Must be deterministic (same genome, same outcome, bit for bit) and safe to call
  // from several threads at once.
  virtual Outcome evaluate(const Genome& genome) const = 0;
};

// What gait evolution (gait_strategy.hpp) asks of the world: the simulation
// (sim::SimGaitEvaluator) or, later, trials on the robot. The same contract.
class GaitEvaluator {
 public:
  virtual ~GaitEvaluator() = default;
  virtual Outcome evaluate(const GaitTable& table) const = 0;
};

}  // namespace regait::evolution
