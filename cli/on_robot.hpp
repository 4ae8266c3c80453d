// --on robot for regait evolve and regait evolve-gait (docs/gait-evolution.md, "On the
// robot"): the options, the robot the trials run on (the SimHal of --robot-model with the
// --faults injected: a true body the evolution does not see; or the HAL of the daemon's
// configuration, --robot-config, the Dynamixel bus among them) and the record of every
// trial, DIR/trials.csv, with the robot's own odometry beside the SimHal's ground truth.
#pragma once

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "cli/cli_args.hpp"
#include "daemon/daemon_config.hpp"
#include "daemon/robot_trials.hpp"
#include "hal/sim_hal.hpp"

namespace regait::cli {

// Adds --on sim|robot (its help ending with `robot_note`: what changes on the robot),
// --trials, --robot-model, --robot-config, --time-scale, --rest-above, --rest-until.
void add_robot_options(ArgParser& args, const std::string& robot_note);
// --on, checked: true for robot. Throws UsageError for another value, for a robot option
// without --on robot, and for --threads or a second stop criterion with --trials.
bool robot_requested(const ArgParser& args, std::initializer_list<const char*> other_stops);
// --trials N (0: not given).
std::uint64_t trials_limit(const ArgParser& args);

class OnRobot {
 public:
  // The robot (above), believed to be `model_path` (its odometry's kinematics), walks of
  // `walk_ticks`; DIR/trials.csv in `out_dir`. Throws UsageError for options that do not
  // fit its HAL.
  OnRobot(const ArgParser& args, const std::string& model_path, int walk_ticks, const std::filesystem::path& out_dir);

  daemon::RobotTrials& trials() noexcept { return trials_; }
  // What the next trials are for (trials.csv's phase column): "start", "evolution", ...
  void set_phase(const char* phase) noexcept { phase_ = phase; }
  // The observer of an evaluator whose walks are `walk_ticks` long; `evaluation`: the
  // evolution's (their outcomes and ground truth are kept, for truth_of()).
  daemon::TrialObserver observer(int walk_ticks, bool evaluation);
  // The ground truth of the evaluation walk of `hash` that measured `outcome` (a table
  // may walk more than once, and no two walks are alike).
  std::optional<double> truth_of(const std::string& hash, const evolution::Outcome& outcome) const;
  // summary.json's "robot": the HAL, the trials, rests, falls, and the odometry's error.
  nlohmann::json summary() const;
  // The archive's name for who measured the evaluations: "robot-trials:sim", ...
  std::string evaluated_by() const;

 private:
  void record(const std::string& hash, const daemon::TrialReport& r, int walk_ticks, bool evaluation);

  std::shared_ptr<const models::RobotModel> model_;  // what the robot is believed to be (--model)
  daemon::RobotHal robot_;                           // its backend moved into hardware_; robot_.sim null on the bus

  hal::HardwareComponent hardware_;
  daemon::RobotTrials trials_;
  std::ofstream csv_;
  double control_hz_;
  const char* phase_ = "start";
  std::multimap<std::string, std::pair<evolution::Outcome, double>> evaluations_;  // hash -> (outcome, truth)
  std::vector<std::pair<double, double>> walks_;  // (odometry, truth) of every walk without a fall
};

}  // namespace regait::cli
