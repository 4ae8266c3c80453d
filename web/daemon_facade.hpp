// The narrow face of the daemon that the REST handlers see (DESIGN.md section 1: web/
// depends on the daemon's public facade only). Implemented in daemon/api_facade.hpp over
// the supervisor, the control loop, the SimHal and the archive. Every method may be
// called from any HTTP thread at any time; none of them touches the control tick except
// through the loop's lock-free snapshots.
//
// A request that cannot be served throws ApiError with the HTTP status and an error
// code; the router turns it into {"error": code, "message": text}.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace regait::web {

class ApiError : public std::runtime_error {
 public:
  ApiError(int status, std::string code, const std::string& message)
      : std::runtime_error(message), status_(status), code_(std::move(code)) {}
  int status() const noexcept { return status_; }
  const std::string& code() const noexcept { return code_; }

 private:
  int status_;
  std::string code_;
};

// The numbers /metrics exposes, read in one go.
struct MetricsSnapshot {
  double uptime_s = 0;
  std::uint64_t ticks = 0;
  std::uint64_t deadline_misses = 0;
  std::uint64_t hal_errors = 0;
  std::uint64_t hal_recoveries = 0;
  std::uint64_t fallback_ticks = 0;
  std::uint64_t falls = 0;
  std::uint64_t controller_swaps = 0;
  std::vector<double> tick_bucket_bounds_us;       // upper bounds, ascending (+Inf implied)
  std::vector<std::uint64_t> tick_bucket_counts;   // per bucket, not cumulative; bounds + 1
  double tick_sum_us = 0;
  double max_tick_us = 0;
  bool realtime = false;
  std::vector<std::pair<std::string, double>> servo_temperatures_c;  // (joint, °C); empty before the first frame
  std::uint64_t faults_injected = 0;
  std::uint64_t faults_diagnosed = 0;
  std::uint64_t faults_cleared = 0;
  std::uint64_t faults_active_injected = 0;  // injected into the SimHal, not cleared
  std::uint64_t faults_active_detected = 0;  // in the body condition being recovered
  std::uint64_t recoveries = 0;      // recover runs started
  bool recovery_running = false;
  std::uint64_t recovery_child_starts = 0;
  std::uint64_t recovery_child_failures = 0;
  std::uint64_t improvements_verified = 0;
  std::uint64_t deployments = 0;
  std::uint64_t manual_deployments = 0;
  std::uint64_t offset_probes = 0;   // stances measured after falls (daemon/offset_probe.hpp)
  std::uint64_t calibrations = 0;    // calibration errors they found and corrected in the HAL
  std::vector<std::pair<std::string, int>> calibration_units;  // (joint, units corrected); corrected joints only
  // A servo bus (hal.backend "dynamixel"; docs/hardware.md): per-tick bus time, µs.
  bool bus = false;
  std::vector<double> bus_bucket_bounds_us;
  std::vector<std::uint64_t> bus_bucket_counts;  // per bucket, not cumulative; bounds + 1
  double bus_sum_us = 0, bus_p50_us = 0, bus_p99_us = 0, bus_max_us = 0;
  std::uint64_t bus_retries = 0, bus_missed_replies = 0, bus_crc_errors = 0, bus_reboots = 0;
  bool odometry = false;             // the daemon estimates the distance walked (the numbers below)
  double odometry_forward_m = 0;     // m, forward along the start heading, from the robot's sensors
  double odometry_path_m = 0;        // m, horizontal path length
  double odometry_heading_rad = 0;   // rad, from the start heading
};

class DaemonFacade {
 public:
  virtual ~DaemonFacade() = default;

  virtual nlohmann::json status() = 0;
  virtual nlohmann::json frame() = 0;  // 503 before the first frame
  virtual nlohmann::json controller() = 0;
  // `genome_id`: a content hash or a unique prefix of at least 8 hex characters.
  virtual nlohmann::json deploy(const std::string& genome_id) = 0;
  virtual nlohmann::json faults(int limit) = 0;
  // One fault: target (joint or sensor channel), kind name, parameters in its units.
  virtual nlohmann::json inject(const std::string& target, const std::string& kind,
                                const std::vector<double>& params) = 0;
  virtual nlohmann::json clear_fault(std::int64_t event_id) = 0;
  // `faults`: a body condition (canonical FaultSet string; "" = intact).
  virtual nlohmann::json genomes(const std::string& faults, int limit) = 0;
  virtual nlohmann::json genome(const std::string& genome_id) = 0;
  virtual nlohmann::json runs(int limit) = 0;
  virtual nlohmann::json run_stats(std::int64_t run_id) = 0;
  virtual MetricsSnapshot metrics() = 0;

  // For the dashboard (docs/api.md). Not pure: a facade without them answers 404.
  // The robot as the model file describes it: bodies (shapes at the start pose), joints
  // (parent, child, anchor, axis, servo calibration), the IMU's body, the scene.
  virtual nlohmann::json model() { throw ApiError(404, "not_found", "this daemon serves no model"); }
  // Deployments, newest first, each with the simulated outcome of its genome on the body
  // condition it was deployed for.
  virtual nlohmann::json deployments(int limit) {
    (void)limit;
    throw ApiError(404, "not_found", "this daemon serves no deployments");
  }
  // The odometry's history of the last `seconds` of robot time (GET /api/odometry): the
  // walked distance over time, which the page's plot starts from before the push channel
  // adds to it.
  virtual nlohmann::json odometry_history(int seconds) {
    (void)seconds;
    throw ApiError(404, "not_found", "this daemon estimates no walked distance");
  }
  // One frame of the push channel (GET /api/stream): the latest readings, the odometry's
  // pose, faults and counters. Read from the loop's lock-free snapshots, never the
  // archive: the stream's publisher calls it at api.stream_rate_hz.
  virtual nlohmann::json live() { throw ApiError(503, "no_frame", "this daemon streams nothing"); }
};

}  // namespace regait::web
