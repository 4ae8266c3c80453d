// Evolution continued on the robot by the daemon itself (the paper's phase 2, issue 16;
// docs/daemon.md, "Evolution on the robot"): `recovery.on_robot`. A session:
//   1. the control loop lends its HAL (ControlLoop::lend) between two ticks;
//   2. the running genome walks one trial (the baseline), then variants of it walk
//      trials in a steady-state tournament of `population` (as `regait evolve --on robot`
//      does: daemon/robot_trials.hpp, so rests, stand-ups and falls as there), until
//      `trials` trials have walked;
//   3. the best the robot measured is deployed (through the supervisor, as by hand) if it
//      walked farther than the baseline by more than `margin_m`; else the running genome
//      starts again from the stand pose;
//   4. the loop takes its HAL back and walks on.
// Every genome a session walked is archived with what the robot measured, on the intact
// body, as evaluated by "robot-trials:<backend>" (ranked apart from the simulator's, as
// `regait evolve --on robot` archives them).
// The first session begins once the loop has walked `after_s` of robot time, the next
// after `every_s` more of walking (0: one session). None begins while the supervisor
// recovers from a fault (a body condition is set), and a diagnosis cannot come during a
// session: the detector sees the loop's frames only.
//
// Threads: its own (start/stop); status() from any thread.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include "daemon/control_loop.hpp"
#include "daemon/robot_trials.hpp"
#include "daemon/supervisor.hpp"
#include "evolution/config.hpp"
#include "evolution/population.hpp"
#include "hal/backend.hpp"
#include "hal/sim_hal.hpp"
#include "sim/evaluation_config.hpp"
#include "storage/archive.hpp"

namespace regait::daemon {

struct OnRobotConfig {
  int trials = 0;           // per session; 0: off
  double after_s = 20;      // s of robot time walked before the first session
  double every_s = 0;       // s of walking between sessions; 0: one session
  double walk_s = 20;       // s, a trial's walk
  int population = 30;      // the tournament's (the running genome and variants of it)
  double margin_m = 0.02;   // m a trial must beat the baseline's by to be deployed
  std::uint64_t seed = 1;   // session k evolves with seed + k - 1
  std::optional<double> rest_above_c, rest_until_c;  // TrialConfig's (unset: from the model)
};

// Throws std::invalid_argument naming the field.
void validate(const OnRobotConfig& config);

struct OnRobotStatus {
  std::string state = "off";  // off, waiting, trials, walking (between sessions), done, failed
  int sessions = 0;           // begun
  std::uint64_t trials = 0;   // walked, over all sessions
  std::optional<double> baseline_m;  // the last session's: the running genome's trial
  std::optional<double> best_m;      // its best trial
  std::string best_genome;           // content hash of that trial's genome
  int deployed = 0;                  // sessions whose best went on the robot
  std::string last_error;            // why the last session failed ("" none)
};

class OnRobotEvolution {
 public:
  // All references must outlive this object. `truth` (may be null): the SimHal behind
  // `hardware`, for the trials' ground truth in the log.
  OnRobotEvolution(hal::HardwareComponent& hardware, const hal::SimHal* truth, ControlLoop& loop,
                   Supervisor& supervisor, storage::Archive& archive, std::shared_ptr<const models::RobotModel> model,
                   sim::EvaluationConfig evaluation, evolution::EvolutionConfig evolution, OnRobotConfig config);
  ~OnRobotEvolution();
  OnRobotEvolution(const OnRobotEvolution&) = delete;
  OnRobotEvolution& operator=(const OnRobotEvolution&) = delete;

  // The daemon's odometry (may be null): it sees the trials' frames too, so that its
  // estimate follows the robot through a session. Before start().
  void set_odometry(Odometry* odometry) noexcept { odometry_ = odometry; }
  void start();  // nothing if config.trials is 0
  void stop();   // ends a trial under way within a tick, gives the HAL back, joins

  OnRobotStatus status() const;

 private:
  void run();
  void session();
  double walked_s() const;  // robot seconds the loop has ticked
  void set_state(const std::string& state);
  // The session's trials in the archive: the baseline and every member with an outcome.
  void archive_trials(const evolution::Genome& baseline, const evolution::Outcome& baseline_outcome,
                      const evolution::Population& population);

  hal::HardwareComponent& hardware_;
  const hal::SimHal* truth_;
  ControlLoop& loop_;
  Supervisor& supervisor_;
  storage::Archive& archive_;
  std::shared_ptr<const models::RobotModel> model_;
  sim::EvaluationConfig evaluation_;
  evolution::EvolutionConfig evolution_;
  OnRobotConfig config_;
  Odometry* odometry_ = nullptr;

  mutable std::mutex mutex_;
  OnRobotStatus status_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace regait::daemon
