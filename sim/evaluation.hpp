// One evaluation: a controller drives a fresh SimState from the start pose; the fall
// test ends it early; the outcome and fitness are measured (DESIGN.md section 3).
#pragma once

#include <memory>

#include "evolution/controller.hpp"
#include "evolution/evaluator.hpp"
#include "models/robot_model.hpp"
#include "sim/fitness.hpp"
#include "sim/sim_state.hpp"

namespace regait::sim {

struct EvaluationConfig {
  int ticks = 2500;             // control ticks of the evaluation window (20 s at 125 Hz)
  int settle_ticks = 125;       // ticks after the window with the last targets held, fall test only
  evolution::VrmSettings controller;  // how a genome runs: transitions, inputs, registers, clock
  double fall_height_fraction = 0.5;  // fall: head below this fraction of its start height
  double fall_tilt_rad = 1.0471975511965976;  // fall: torso tilt over 60 degrees
  // A foot counts as lifted after this many ticks without contact and this clearance;
  // shorter or lower losses of contact are vibration, not steps.
  int step_min_air_ticks = 4;
  double step_min_clearance_m = 0.003;
  double forward_step_min_m = 0.01;  // a step that lands this far ahead is a forward step
  // Stop early, as if the window had been survived standing, once the controller holds
  // one posture and every body has been at rest for rest_ticks: nothing can change any
  // more (the drift test holds constant postures still for 60 s). Saves most of the time
  // of the many individuals that stand still.
  bool stop_at_rest = true;
  int rest_ticks = 63;                    // 0.5 s at 125 Hz
  double rest_speed_m_s = 5e-4;           // every body's linear speed below this
  double rest_angular_speed_rad_s = 5e-3; // and angular speed below this
  // Stop early, as if the window had been survived standing, if no step was taken in
  // the first stall_ticks (0: never). A walker steps within seconds; most individuals
  // never step, and this is where their evaluations would spend the time.
  int stall_ticks = 500;                  // 4 s at 125 Hz
  FitnessConfig fitness;
};

// Watches an evaluation tick by tick (trajectory recording); not on the evolution path.
class TickObserver {
 public:
  virtual ~TickObserver() = default;
  virtual void on_tick(const SimState& state, const ServoTargets& targets) = 0;
};

struct EvaluationResult {
  evolution::Outcome outcome;
  Measurements measurements;
};

// The same configuration without the early stops (stop_at_rest, stall_ticks): what
// `regait replay --full` simulates.
EvaluationConfig without_early_stops(EvaluationConfig config);

// Runs `controller` on a fresh SimState of `model`. Deterministic; thread-safe for
// distinct controllers.
EvaluationResult run_evaluation(const std::shared_ptr<const models::RobotModel>& model,
                                evolution::Controller& controller, const EvaluationConfig& config,
                                TickObserver* observer = nullptr, int ticks_override = -1);

// The VRM controller an evaluation with `config` runs for `genome`.
// Mirror: pairs the joints named <stem>_l and <stem>_r (the _l one primary); any other
// joint is its own partner. Flat feet: ankle_pitch_<side> against hip_pitch_<side> and
// knee_<side>, ankle_roll_<side> against hip_roll_<side>, where the model has them.
// Throws std::invalid_argument for a model without exactly 12 joints.
evolution::JointLayout joint_layout(const models::RobotModel& model);

// The model's start pose (every joint's start_units): where a controller starts from and
// the stand pose the daemon falls back to.
evolution::JointUnits start_pose(const models::RobotModel& model);

// The VRM controller of `genome` with the configuration's settings on `model`'s joints.
evolution::VrmController make_vrm_controller(const evolution::Genome& genome, const EvaluationConfig& config,
                                             const models::RobotModel& model);

// The Evaluator evolution calls: compiles the genome into a VRM controller.
class SimEvaluator final : public evolution::Evaluator {
 public:
  SimEvaluator(std::shared_ptr<const models::RobotModel> model, EvaluationConfig config);
  evolution::Outcome evaluate(const evolution::Genome& genome) const override;

  const EvaluationConfig& config() const noexcept { return config_; }
  const models::RobotModel& model() const noexcept { return *model_; }

 private:
  std::shared_ptr<const models::RobotModel> model_;
  EvaluationConfig config_;
};

// The GaitEvaluator gait evolution calls: runs the table with a GaitController.
class SimGaitEvaluator final : public evolution::GaitEvaluator {
 public:
  SimGaitEvaluator(std::shared_ptr<const models::RobotModel> model, EvaluationConfig config);
  evolution::Outcome evaluate(const evolution::GaitTable& table) const override;

  const EvaluationConfig& config() const noexcept { return config_; }

 private:
  std::shared_ptr<const models::RobotModel> model_;
  EvaluationConfig config_;
};

}  // namespace regait::sim
