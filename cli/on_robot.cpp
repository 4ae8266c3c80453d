#include "cli/on_robot.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "base/log.hpp"
#include "cli/commands.hpp"

namespace regait::cli {

namespace {

constexpr const char* kRobotOnly[] = {"trials", "robot-model", "robot-config", "time-scale", "rest-above",
                                      "rest-until"};

// The robot's HAL: --robot-config's hal section (the daemon's configuration), else the
// SimHal; --robot-model is the SimHal's body, --faults are injected into it.
daemon::RobotHal robot_hal(const ArgParser& args, std::shared_ptr<const models::RobotModel> model) {
  daemon::DaemonConfig config;
  if (args.has("robot-config")) config = daemon::load_daemon_config(*args.get("robot-config"));
  if (args.has("robot-model")) {
    if (config.hal_backend != "sim") throw UsageError("--robot-model is the SimHal's body: not with hal.backend \"dynamixel\"");
    config.sim_model_path = *args.get("robot-model");
  }
  const models::FaultSet faults = load_fault_spec(args.get_or("faults", ""));
  if (config.hal_backend != "sim") {
    if (!faults.empty())
      throw UsageError("--faults with hal.backend \"dynamixel\": inject them into the robot (the bus emulator's control FIFO)");
    if (args.get_double("time-scale", 1, 0, 1000) != 1)
      throw UsageError("--time-scale: hal.backend \"dynamixel\" runs in real time (1)");
  }
  daemon::RobotHal robot = daemon::make_robot_hal(config, std::move(model));
  if (robot.sim && !faults.empty()) robot.sim->inject(faults);  // the true body, before it is switched on
  return robot;
}

daemon::TrialConfig trial_config(const ArgParser& args, int walk_ticks, bool real_time) {
  daemon::TrialConfig trial;
  trial.walk_ticks = walk_ticks;
  trial.time_scale = real_time ? 1 : args.get_double("time-scale", 0, 0, 1000);
  if (args.has("rest-above")) trial.rest_above_c = args.get_double("rest-above", 0, -50, 200);
  if (args.has("rest-until")) trial.rest_until_c = args.get_double("rest-until", 0, -50, 200);
  if (trial.rest_above_c && trial.rest_until_c && *trial.rest_until_c > *trial.rest_above_c)
    throw UsageError("--rest-until must not be above --rest-above");
  return trial;
}

}  // namespace

void add_robot_options(ArgParser& args, const std::string& robot_note) {
  args.option("on", "sim|robot", "where candidates are tried: sim (default: the simulator, in parallel), or robot:\n"
                                 "      trials one after another on the robot's HAL (the SimHal, docs/gait-evolution.md);\n"
                                 "      " + robot_note)
      .option("trials", "N", "--on robot: stop after N trials of candidates")
      .option("robot-model", "FILE", "--on robot: the model the SimHal simulates, the robot's true body (default:\n"
                                     "      --model; models/elvina-real.json, a perturbed copy, stands in for the real robot)")
      .option("robot-config", "FILE", "--on robot: the daemon's configuration file; its hal section is the robot\n"
                                      "      (hal.backend \"dynamixel\": the servos on the bus, in real time; docs/hardware.md)")
      .option("time-scale", "S", "--on robot: robot seconds per wall second (default 0: as fast as it goes; 1: real time)")
      .option("rest-above", "C", "--on robot: servos hotter than C °C rest before the next trial (default: 40 % of\n"
                                 "      the way from ambient to the servos' shutdown temperature)")
      .option("rest-until", "C", "--on robot: until every servo is at most C °C (default: 25 % of that way)");
}

bool robot_requested(const ArgParser& args, std::initializer_list<const char*> other_stops) {
  const std::string on = args.get_or("on", "sim");
  if (on != "sim" && on != "robot") throw UsageError("--on: expected sim or robot, got '" + on + "'");
  if (on == "sim") {
    for (const char* flag : kRobotOnly)
      if (args.has(flag)) throw UsageError("--" + std::string(flag) + " is for --on robot");
    return false;
  }
  if (args.has("threads")) throw UsageError("--threads: trials on the robot run one at a time (there is one robot)");
  if (args.has("trials")) {
    for (const char* flag : other_stops)
      if (args.has(flag)) throw UsageError("give one of --trials and --" + std::string(flag));
  }
  return true;
}

std::uint64_t trials_limit(const ArgParser& args) {
  return static_cast<std::uint64_t>(args.get_int("trials", 0, 1, INT64_MAX));
}

OnRobot::OnRobot(const ArgParser& args, const std::string& model_path, int walk_ticks,
                 const std::filesystem::path& out_dir)
    : model_(load_model_or_default(model_path)),
      robot_(robot_hal(args, model_)),
      hardware_(std::move(robot_.backend)),
      trials_(hardware_, model_, trial_config(args, walk_ticks, robot_.bus != nullptr), robot_.sim),
      csv_(out_dir / "trials.csv"),
      control_hz_(model_->world.control_hz) {
  if (!csv_) throw std::runtime_error((out_dir / "trials.csv").string() + ": cannot write");
  csv_ << "trial,phase,walk_s,hash,distance_m,truth_distance_m,fell,walked_s,steps,heading_deg,rest_s,"
          "hottest_start_c,hottest_end_c,fitness\n";
}

daemon::TrialObserver OnRobot::observer(int walk_ticks, bool evaluation) {
  return [this, walk_ticks, evaluation](const std::string& hash, const daemon::TrialReport& r) {
    record(hash, r, walk_ticks, evaluation);
  };
}

std::optional<double> OnRobot::truth_of(const std::string& hash, const evolution::Outcome& outcome) const {
  const auto [first, last] = evaluations_.equal_range(hash);
  for (auto it = first; it != last; ++it) {
    if (it->second.first == outcome) return it->second.second;
  }
  return std::nullopt;
}

nlohmann::json OnRobot::summary() const {
  // the odometry's error on walks that did not fall and went somewhere (>= 0.2 m)
  std::vector<double> errors;
  for (const auto& [estimate, truth] : walks_) {
    if (truth >= 0.2) errors.push_back(std::abs(estimate - truth) / truth);
  }
  std::sort(errors.begin(), errors.end());
  nlohmann::json odometry = {{"walks", errors.size()}};
  if (!errors.empty()) {
    odometry["median_error"] = errors[errors.size() / 2];
    odometry["max_error"] = errors.back();
  }
  nlohmann::json robot = {{"hal", hardware_.backend().name()},
          {"time_scale", trials_.config().time_scale},
          {"trials", trials_.trials()},
          {"robot_s", trials_.robot_seconds()},
          {"rest_s", trials_.rest_seconds()},
          {"rest_above_c", trials_.rest_above_c()},
          {"rest_until_c", trials_.rest_until_c()},
          {"odometry", odometry}};
  if (robot_.sim) {
    robot["model"] = robot_.sim->model().name;  // the SimHal's body
    robot["falls"] = robot_.sim->truth().falls;
  }
  return robot;
}

std::string OnRobot::evaluated_by() const { return "robot-trials:" + hardware_.backend().name(); }

void OnRobot::record(const std::string& hash, const daemon::TrialReport& r, int walk_ticks, bool evaluation) {
  const evolution::Outcome& o = r.outcome;
  const std::optional<double> truth = r.truth_forward_m;
  if (evaluation && truth) evaluations_.emplace(hash, std::pair(o, *truth));
  if (!o.fell && truth) walks_.emplace_back(o.distance_m, *truth);
  csv_ << r.trial << ',' << phase_ << ',' << walk_ticks / control_hz_ << ',' << hash << ',' << o.distance_m << ',';
  if (truth) csv_ << *truth;  // none without a SimHal
  csv_ << ',' << (o.fell ? 1 : 0) << ',' << o.survived_ticks / control_hz_ << ',' << o.steps << ','
       << o.heading_deg << ',' << r.rest_s << ',' << r.hottest_start_c << ',' << r.hottest_end_c << ',' << o.fitness
       << '\n';
  csv_.flush();
  log::info("robot.trial", {{"trial", std::to_string(r.trial)}, {"phase", phase_},
                      {"walk_s", fixed(walk_ticks / control_hz_, 0)}, {"distance_m", fixed(o.distance_m, 3)},
                      {"truth_m", truth ? fixed(*truth, 3) : "-"}, {"fell", o.fell ? "yes" : "no"}, {"rest_s", fixed(r.rest_s, 0)},
                      {"hottest_c", fixed(r.hottest_end_c, 1)}});
}

}  // namespace regait::cli
