// Fitness functions: from what was measured in one evaluation to one number.
// Pure functions, so they can be tested on known values without a simulation.
#pragma once

#include <string>


namespace regait::sim {

// What an evaluation measured, from which every fitness is computed.
struct Measurements {
  double head_start_m = 0;    // head height at the start, m
  double head_stop_m = 0;     // head height when the evaluation ended, m
  double foot_dy_left_m = 0;  // y displacement of the left foot (forward is -y), m
  double foot_dy_right_m = 0; // y displacement of the right foot, m
  double torso_forward_m = 0; // -y displacement of the torso, m
  double lateral_m = 0;       // |x| displacement of the torso, m
  double feet_lateral_m = 0;  // |x| displacement of the mean of the feet, m
  double heading_rad = 0;     // accumulated heading change of the torso, rad (unwrapped)
  double slip_m = 0;          // horizontal displacement of feet over their stances, m
  double energy_j = 0;        // mechanical work of the servos, sum of |torque x speed| dt, J
  int steps = 0;              // lift-offs followed by touch-downs
  int forward_steps = 0;      // steps whose foot landed ahead of where it lifted off
  bool fell = false;
  double survived_fraction = 1;  // share of the window survived before a fall, 0..1
};

enum class FitnessKind {
  walk,   // regait's default: straight, stepping, non-slipping forward distance
  paper,  // eq. 2 of the paper as printed: W (1 - h_start / h_stop) - (d_left + d_right)
};

struct FitnessConfig {
  FitnessKind kind = FitnessKind::walk;
  double paper_w = 10.0;          // W of eq. 2
  // walk fitness (docs/decisions.md, "The default fitness"):
  double step_length_m = 0.06;    // forward credit per step at most, m
  double slip_weight = 2.5;       // per m of foot slip: forward progress pays only while
                                  // the feet slip less than 1/2.5 of it (docs/decisions.md)
  double lateral_weight = 1.0;    // per m of sideways drift of the feet (a torso that
                                  // falls sideways is the fall penalty's business)
  double heading_weight = 0.2;    // m per rad of heading change
  double fall_penalty = 0.2;      // m-equivalent lost by falling at once; half of it by
                                  // falling at the very end
  double step_bonus_m = 0.01;     // per step, for at most step_bonus_max steps: a gradient
  int step_bonus_max = 40;        // from standing still towards stepping
  double forward_step_bonus_m = 0.01;  // per forward step, for at most step_bonus_max:
                                       // the gradient from stepping in place to walking
};

double paper_fitness(const Measurements& m, double w);
double walk_fitness(const Measurements& m, const FitnessConfig& config);
double fitness(const Measurements& m, const FitnessConfig& config);

// What a failed (diverged) evaluation scores: below anything a real one can.
inline constexpr double kFailedFitness = -1e3;

std::string to_string(FitnessKind kind);
FitnessKind fitness_kind_from_string(const std::string& name);  // throws std::invalid_argument

}  // namespace regait::sim
