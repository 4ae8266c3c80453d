// The daemon's configuration file (docs/daemon.md, "Configuration"): JSON, every key
// optional, unknown keys refused. A bad value is refused at start with its field named:
// "daemon config: recovery.margin: expected a number >= 0, got -1".
#pragma once

#include <nlohmann/json_fwd.hpp>
#include <stdexcept>
#include <string>

#include "daemon/control_loop.hpp"
#include "daemon/detector.hpp"
#include "daemon/on_robot.hpp"
#include "daemon/supervisor.hpp"
#include "hal/dynamixel/dynamixel_hal.hpp"
#include "hal/sim_hal.hpp"
#include "sim/evaluation.hpp"
#include "web/api_config.hpp"

namespace regait::daemon {

class DaemonConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct DaemonConfig {
  LoopConfig loop;                 // rate_hz, time_scale, fallback, realtime, realtime_priority
  std::string hal_backend = "sim"; // hal.backend: "sim" or "dynamixel"
  std::string model_path;          // hal.model: "" = the default model
  // hal.sim_model (sim only): the model the SimHal simulates when it is not hal.model, a
  // stand-in for a real robot that differs from the model evolution uses ("" = hal.model)
  std::string sim_model_path;
  hal::SimHalOptions sim;          // hal.reset_after_fall_s
  // hal.dynamixel.* (docs/hardware.md; hal.port and hal.baud are a short form of its port
  // and baud); torque_off_at_stop follows `fallback`.
  hal::dynamixel::DynamixelOptions dynamixel;
  std::string archive_path;        // archive: "" = the user's data directory
  std::string genome_path;         // genome: the starting genome ("" = models/genomes/start.genome)
  std::string evaluation = "default";  // evaluation preset or run-config file for checks and children
  RecoveryConfig recovery;         // recovery.*
  OnRobotConfig on_robot;          // recovery.on_robot.*: evolution continued on the robot
  DetectorConfig detector;         // detector.*
  web::ApiConfig api;              // api.*: the REST API and /metrics (docs/api.md)
  std::string log_level = "info";
  double summary_interval_s = 10;  // s, wall time between summary lines
};

// The robot's HAL as the configuration names it: the SimHal (of hal.sim_model if given,
// else `model`) or the Dynamixel bus; `sim` and `bus` point into `backend`, one of them
// null. Loading hal.sim_model throws models::ModelError.
struct RobotHal {
  std::unique_ptr<hal::Backend> backend;
  hal::SimHal* sim = nullptr;
  hal::dynamixel::DynamixelHal* bus = nullptr;
};
RobotHal make_robot_hal(const DaemonConfig& config, std::shared_ptr<const models::RobotModel> model);

// Parses a configuration document; throws DaemonConfigError naming the field.
DaemonConfig daemon_config_from_json(const nlohmann::json& document);
// The "api" section alone (also what a reload re-reads); throws DaemonConfigError.
web::ApiConfig api_config_from_json(const nlohmann::json& section);
// Reads a file; errors name the file.
DaemonConfig load_daemon_config(const std::string& path);
nlohmann::json to_json(const DaemonConfig& config);

}  // namespace regait::daemon
