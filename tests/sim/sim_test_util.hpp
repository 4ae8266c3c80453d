// Shared set-up for the sim tests: the shipped model, gait tables written inline.
#pragma once

#include <memory>
#include <string>

#include "evolution/controller.hpp"
#include "models/robot_model.hpp"
#include "sim/evaluation.hpp"

namespace regait::sim::testing {

inline std::shared_ptr<const models::RobotModel> elvina() {
  static const auto model = models::load_model_file(std::string(REGAIT_SOURCE_DIR) + "/models/elvina.json");
  return model;
}

// Runs a gait table given as text on the model for `ticks`.
inline EvaluationResult run_gait(const std::string& gait_text, int ticks,
                                 std::shared_ptr<const models::RobotModel> model = elvina(),
                                 EvaluationConfig config = {}) {
  evolution::GaitController controller(evolution::parse_gait(gait_text));
  return run_evaluation(model, controller, config, nullptr, ticks);
}

inline std::string shipped_gait() {
  return std::string(REGAIT_SOURCE_DIR) + "/models/gaits/elvina-static.gait";
}

}  // namespace regait::sim::testing
