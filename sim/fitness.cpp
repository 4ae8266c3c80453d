#include "sim/fitness.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace regait::sim {

double paper_fitness(const Measurements& m, double w) {
  // Guard against a head at or below the ground (a fall through the floor).
  const double h_stop = std::max(m.head_stop_m, 1e-6);
  return w * (1.0 - m.head_start_m / h_stop) - (m.foot_dy_left_m + m.foot_dy_right_m);
}

double walk_fitness(const Measurements& m, const FitnessConfig& c) {
  // Forward progress counts where both torso and feet made it: leaning the torso
  // forward or kicking a foot ahead alone earns nothing.
  const double feet_forward = -(m.foot_dy_left_m + m.foot_dy_right_m) / 2.0;
  double progress = std::min(m.torso_forward_m, feet_forward);
  // Progress needs steps: at most one step length per real step (no skating, sliding
  // or vibrating forward on flat feet).
  if (progress > 0) progress = std::min(progress, c.step_length_m * m.steps);
  const double bonus = c.step_bonus_m * std::min(m.steps, c.step_bonus_max) +
                       c.forward_step_bonus_m * std::min(m.forward_steps, c.step_bonus_max);
  // Falling always costs at least half the penalty; falling early costs all of it.
  const double fall = m.fell ? c.fall_penalty * (1.0 - 0.5 * std::clamp(m.survived_fraction, 0.0, 1.0)) : 0.0;
  return progress + bonus - c.slip_weight * m.slip_m - c.lateral_weight * m.feet_lateral_m -
         c.heading_weight * std::abs(m.heading_rad) - fall;
}

double fitness(const Measurements& m, const FitnessConfig& config) {
  switch (config.kind) {
    case FitnessKind::paper:
      return paper_fitness(m, config.paper_w);
    case FitnessKind::walk:
      return walk_fitness(m, config);
  }
  return kFailedFitness;
}

std::string to_string(FitnessKind kind) { return kind == FitnessKind::paper ? "paper" : "walk"; }

FitnessKind fitness_kind_from_string(const std::string& name) {
  if (name == "walk") return FitnessKind::walk;
  if (name == "paper") return FitnessKind::paper;
  throw std::invalid_argument("unknown fitness '" + name + "' (expected walk or paper)");
}

}  // namespace regait::sim
