#include "web/metrics.hpp"

#include <cmath>
#include <cstdio>

namespace regait::web {

namespace {

// Shortest round-trip text of a sample value; Prometheus spells infinities +Inf / -Inf.
std::string number(double v) {
  if (std::isnan(v)) return "NaN";
  if (std::isinf(v)) return v > 0 ? "+Inf" : "-Inf";
  char buffer[32];
  if (v == std::floor(v) && std::fabs(v) < 9007199254740992.0) {  // integers (counts) as integers, up to 2^53
    std::snprintf(buffer, sizeof buffer, "%.0f", v);
    return buffer;
  }
  double back = 0;
  for (int digits = 1; digits <= 17; ++digits) {
    std::snprintf(buffer, sizeof buffer, "%.*g", digits, v);
    if (std::sscanf(buffer, "%lf", &back) == 1 && back == v) break;
  }
  return buffer;
}

class Exposition {
 public:
  void family(const char* name, const char* type, const char* help) {
    text_ += "# HELP ";
    text_ += name;
    text_ += ' ';
    text_ += help;
    text_ += "\n# TYPE ";
    text_ += name;
    text_ += ' ';
    text_ += type;
    text_ += '\n';
  }
  void sample(const std::string& name, double value, const std::string& labels = "") {
    text_ += name;
    if (!labels.empty()) text_ += "{" + labels + "}";
    text_ += ' ';
    text_ += number(value);
    text_ += '\n';
  }
  void one(const char* name, const char* type, const char* help, double value) {
    family(name, type, help);
    sample(name, value);
  }
  std::string take() { return std::move(text_); }

 private:
  std::string text_;
};

// A label value with \, " and newline escaped as the format requires.
std::string label_value(const std::string& v) {
  std::string out;
  for (char c : v) {
    if (c == '\\' || c == '"') out += '\\';
    if (c == '\n') {
      out += "\\n";
      continue;
    }
    out += c;
  }
  return out;
}

}  // namespace

std::string render_metrics(const MetricsSnapshot& m, const std::map<int, std::uint64_t>& api_responses,
                           const ConnectionStats& connections, const StreamStats& stream) {
  Exposition e;
  e.one("regait_uptime_seconds", "gauge", "Seconds since the daemon started.", m.uptime_s);
  e.one("regait_ticks_total", "counter", "Control ticks run.", static_cast<double>(m.ticks));
  e.one("regait_deadline_misses_total", "counter", "Control ticks that ended after the next tick's deadline.",
        static_cast<double>(m.deadline_misses));
  e.one("regait_hal_errors_total", "counter", "HAL reads or writes that failed.", static_cast<double>(m.hal_errors));
  e.one("regait_hal_recoveries_total", "counter", "HAL recoveries after an error.", static_cast<double>(m.hal_recoveries));
  e.one("regait_fallback_ticks_total", "counter", "Ticks that sent or held the fallback posture.",
        static_cast<double>(m.fallback_ticks));
  e.one("regait_falls_total", "counter", "Times the robot fell (IMU tilt beyond the loop's fall_tilt_rad).",
        static_cast<double>(m.falls));
  e.one("regait_controller_swaps_total", "counter", "Controllers taken up by the control loop.",
        static_cast<double>(m.controller_swaps));
  e.one("regait_realtime", "gauge", "1 if the control loop runs SCHED_FIFO.", m.realtime ? 1 : 0);

  e.family("regait_tick_duration_seconds", "histogram", "Duration of one control tick (read, detect, step, write).");
  std::uint64_t cumulative = 0;
  for (std::size_t b = 0; b < m.tick_bucket_counts.size(); ++b) {
    cumulative += m.tick_bucket_counts[b];
    const std::string le = b < m.tick_bucket_bounds_us.size() ? number(m.tick_bucket_bounds_us[b] / 1e6) : "+Inf";
    e.sample("regait_tick_duration_seconds_bucket", static_cast<double>(cumulative), "le=\"" + le + "\"");
  }
  if (m.tick_bucket_counts.size() != m.tick_bucket_bounds_us.size() + 1)  // never: keep the format valid anyway
    e.sample("regait_tick_duration_seconds_bucket", static_cast<double>(cumulative), "le=\"+Inf\"");
  e.sample("regait_tick_duration_seconds_sum", m.tick_sum_us / 1e6);
  e.sample("regait_tick_duration_seconds_count", static_cast<double>(cumulative));
  e.one("regait_tick_duration_max_seconds", "gauge", "Longest control tick so far.", m.max_tick_us / 1e6);

  e.family("regait_servo_temperature_celsius", "gauge", "Servo temperature as the latest frame reports it.");
  for (const auto& [joint, celsius] : m.servo_temperatures_c)
    e.sample("regait_servo_temperature_celsius", celsius, "joint=\"" + label_value(joint) + "\"");

  e.one("regait_faults_injected_total", "counter", "Faults injected into the simulated robot by hand.",
        static_cast<double>(m.faults_injected));
  e.one("regait_faults_diagnosed_total", "counter", "Faults the detector diagnosed.",
        static_cast<double>(m.faults_diagnosed));
  e.one("regait_faults_cleared_total", "counter", "Diagnosed faults that cleared.", static_cast<double>(m.faults_cleared));
  e.family("regait_faults_active", "gauge", "Faults active now: injected (not cleared) and diagnosed (being recovered).");
  e.sample("regait_faults_active", static_cast<double>(m.faults_active_injected), "source=\"injected\"");
  e.sample("regait_faults_active", static_cast<double>(m.faults_active_detected), "source=\"detected\"");
  e.one("regait_recoveries_total", "counter", "Recoveries started (recover runs, one per new body condition).",
        static_cast<double>(m.recoveries));
  e.one("regait_recovery_running", "gauge", "1 while a recovery runs.", m.recovery_running ? 1 : 0);
  e.one("regait_recovery_child_starts_total", "counter", "Evolution children started, restarts included.",
        static_cast<double>(m.recovery_child_starts));
  e.one("regait_recovery_child_failures_total", "counter", "Evolution children that crashed or hung.",
        static_cast<double>(m.recovery_child_failures));
  e.one("regait_improvements_verified_total", "counter", "Improvements reported by a child and re-checked.",
        static_cast<double>(m.improvements_verified));
  e.one("regait_deployments_total", "counter", "Genomes deployed to the control loop (all reasons).",
        static_cast<double>(m.deployments));
  e.one("regait_manual_deployments_total", "counter", "Genomes deployed by hand through the API.",
        static_cast<double>(m.manual_deployments));
  e.one("regait_offset_probes_total", "counter", "Stances measured after a fall, for calibration errors.",
        static_cast<double>(m.offset_probes));
  e.one("regait_calibrations_total", "counter", "Calibration errors the probe found and corrected in the HAL.",
        static_cast<double>(m.calibrations));
  e.family("regait_calibration_units", "gauge",
           "The HAL's correction of a servo that reaches its command + units (corrected joints only).");
  for (const auto& [joint, units] : m.calibration_units)
    e.sample("regait_calibration_units", units, "joint=\"" + label_value(joint) + "\"");
  if (m.odometry) {
    e.one("regait_odometry_forward_meters", "gauge",
          "Forward distance walked along the start heading, estimated from the robot's own sensors.",
          m.odometry_forward_m);
    e.one("regait_odometry_path_meters", "gauge", "Horizontal path length walked, estimated from the robot's own sensors.",
          m.odometry_path_m);
    e.one("regait_odometry_heading_radians", "gauge", "Heading from the start heading, from the IMU.",
          m.odometry_heading_rad);
  }

  if (m.bus) {
    e.family("regait_bus_time_seconds", "histogram",
             "Servo bus time of one control tick (the sync read with its retries and the sync write).");
    std::uint64_t bus_cumulative = 0;
    for (std::size_t b = 0; b < m.bus_bucket_counts.size(); ++b) {
      bus_cumulative += m.bus_bucket_counts[b];
      const std::string le = b < m.bus_bucket_bounds_us.size() ? number(m.bus_bucket_bounds_us[b] / 1e6) : "+Inf";
      e.sample("regait_bus_time_seconds_bucket", static_cast<double>(bus_cumulative), "le=\"" + le + "\"");
    }
    if (m.bus_bucket_counts.size() != m.bus_bucket_bounds_us.size() + 1)
      e.sample("regait_bus_time_seconds_bucket", static_cast<double>(bus_cumulative), "le=\"+Inf\"");
    e.sample("regait_bus_time_seconds_sum", m.bus_sum_us / 1e6);
    e.sample("regait_bus_time_seconds_count", static_cast<double>(bus_cumulative));
    e.family("regait_bus_time_quantile_seconds", "gauge", "Servo bus time per tick: p50, p99 and max since start.");
    e.sample("regait_bus_time_quantile_seconds", m.bus_p50_us / 1e6, "quantile=\"0.5\"");
    e.sample("regait_bus_time_quantile_seconds", m.bus_p99_us / 1e6, "quantile=\"0.99\"");
    e.sample("regait_bus_time_quantile_seconds", m.bus_max_us / 1e6, "quantile=\"1\"");
    e.one("regait_bus_retries_total", "counter", "Servo bus requests sent again within a tick.",
          static_cast<double>(m.bus_retries));
    e.one("regait_bus_missed_replies_total", "counter", "Servo replies still missing at the end of a tick.",
          static_cast<double>(m.bus_missed_replies));
    e.one("regait_bus_crc_errors_total", "counter", "Servo replies refused for their CRC.",
          static_cast<double>(m.bus_crc_errors));
    e.one("regait_bus_reboots_total", "counter", "Servos rebooted after a shutdown.", static_cast<double>(m.bus_reboots));
  }

  e.family("regait_api_responses_total", "counter", "HTTP responses of the API, by status code.");
  for (const auto& [status, count] : api_responses)
    e.sample("regait_api_responses_total", static_cast<double>(count), "code=\"" + std::to_string(status) + "\"");
  e.one("regait_api_connections_open", "gauge", "HTTP connections open now.", static_cast<double>(connections.open));
  e.one("regait_api_connections_accepted_total", "counter", "HTTP connections accepted.",
        static_cast<double>(connections.accepted));
  e.one("regait_api_connections_evicted_total", "counter",
        "HTTP connections dropped at api.max_connections to make room for a new one (the longest waiting).",
        static_cast<double>(connections.evicted));
  e.one("regait_api_connections_refused_total", "counter",
        "HTTP connections closed at once: api.max_connections open and every one busy.",
        static_cast<double>(connections.refused));
  e.one("regait_api_timeouts_total", "counter",
        "HTTP connections closed because a request header or request was not complete in time.",
        static_cast<double>(connections.timeouts));
  e.one("regait_stream_clients", "gauge", "Clients of the push channel (GET /api/stream) now.",
        static_cast<double>(stream.clients));
  e.one("regait_stream_clients_accepted_total", "counter", "Push channel clients admitted.",
        static_cast<double>(stream.accepted));
  e.one("regait_stream_clients_refused_total", "counter",
        "Push channel clients answered 503: api.stream_max_clients reached.", static_cast<double>(stream.refused));
  e.one("regait_stream_frames_published_total", "counter", "Push channel frames rendered (once for all clients).",
        static_cast<double>(stream.published));
  e.one("regait_stream_frames_sent_total", "counter", "Push channel frames written, all clients.",
        static_cast<double>(stream.sent));
  e.one("regait_stream_frames_dropped_total", "counter",
        "Push channel frames a slow reader never got: its queue (api.stream_queue_frames) was full.",
        static_cast<double>(stream.dropped));
  e.one("regait_stream_timeouts_total", "counter",
        "Push channel clients closed: a frame not written within api.request_timeout_s.",
        static_cast<double>(stream.timeouts));
  return e.take();
}

}  // namespace regait::web
