// Writes a simulation tick by tick as CSV (regait replay --trajectory): torso, head and
// feet positions, foot contacts, each joint's target and measured position, servo
// temperatures and bus readouts, and the readings of the model's sensors.
#pragma once

#include <fstream>
#include <string>

#include "sim/evaluation.hpp"

namespace regait::cli {

class TrajectoryWriter final : public sim::TickObserver {
 public:
  TrajectoryWriter(const std::string& path, const models::RobotModel& model);
  void on_tick(const sim::SimState& state, const sim::ServoTargets& targets) override;
  void close();  // flushes; throws std::runtime_error naming the file if writing failed

 private:
  std::string path_;
  std::ofstream out_;
};

}  // namespace regait::cli
