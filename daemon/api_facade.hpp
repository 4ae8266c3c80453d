// The daemon behind the REST API: web::DaemonFacade over the supervisor, the control
// loop, the fault injector (the SimHal) and the archive (docs/api.md). Reads only snapshots of the loop
// (status(), latest_frame(), last_command()) and calls the supervisor's thread-safe
// methods, so no request can delay a control tick.
#pragma once

#include <chrono>
#include <memory>
#include <mutex>

#include "daemon/control_loop.hpp"
#include "daemon/odometry.hpp"
#include "daemon/on_robot.hpp"
#include "daemon/supervisor.hpp"
#include "hal/fault_injector.hpp"
#include "hal/bus_stats.hpp"
#include "models/robot_model.hpp"
#include "storage/archive.hpp"
#include "web/daemon_facade.hpp"

namespace regait::daemon {

class ApiFacade final : public web::DaemonFacade {
 public:
  // `sim` may be null (no fault injection). All must outlive the facade.
  ApiFacade(std::shared_ptr<const models::RobotModel> model, Supervisor& supervisor, ControlLoop& loop,
            hal::FaultInjector* injector, storage::Archive& archive);

  nlohmann::json status() override;
  nlohmann::json frame() override;
  nlohmann::json controller() override;
  nlohmann::json deploy(const std::string& genome_id) override;
  nlohmann::json faults(int limit) override;
  nlohmann::json inject(const std::string& target, const std::string& kind, const std::vector<double>& params) override;
  nlohmann::json clear_fault(std::int64_t event_id) override;
  nlohmann::json genomes(const std::string& faults, int limit) override;
  nlohmann::json genome(const std::string& genome_id) override;
  nlohmann::json runs(int limit) override;
  nlohmann::json run_stats(std::int64_t run_id) override;
  web::MetricsSnapshot metrics() override;
  nlohmann::json model() override;
  nlohmann::json deployments(int limit) override;
  nlohmann::json odometry_history(int seconds) override;
  nlohmann::json live() override;

  // A backend on a servo bus (the Dynamixel one): its stats in status() ("bus") and
  // metrics(). Must outlive the facade; call before the API serves.
  void set_bus(const hal::BusMonitor* bus) noexcept { bus_ = bus; }
  // The odometry whose estimate the status, the metrics and the push channel's frames
  // (live(): where the dashboard draws the torso) show (null: none); it must outlive the
  // facade. Set before the API serves.
  void set_odometry(const Odometry* odometry) noexcept { odometry_ = odometry; }
  // Evolution on the robot (recovery.on_robot): its state in status() ("on_robot"; null
  // when off). Must outlive the facade; set before the API serves.
  void set_on_robot(const OnRobotEvolution* on_robot) noexcept { on_robot_ = on_robot; }

 private:
  double uptime_s() const;
  // Ticks per wall second over the last second or so (the first call: since start).
  double tick_rate_hz(std::uint64_t ticks);

  std::shared_ptr<const models::RobotModel> model_;
  std::string model_hash_;
  Supervisor& supervisor_;
  ControlLoop& loop_;
  hal::FaultInjector* injector_;  // null: no injection
  const hal::BusMonitor* bus_ = nullptr;
  nlohmann::json model_json_;  // model(), built once
  storage::Archive& archive_;
  const Odometry* odometry_ = nullptr;
  const OnRobotEvolution* on_robot_ = nullptr;
  std::chrono::steady_clock::time_point started_ = std::chrono::steady_clock::now();

  std::mutex rate_mutex_;
  std::chrono::steady_clock::time_point rate_at_ = started_, previous_rate_at_ = started_;
  std::uint64_t rate_ticks_ = 0, previous_rate_ticks_ = 0;
};

}  // namespace regait::daemon
