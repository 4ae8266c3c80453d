#include "daemon/daemon_config.hpp"

#include <fstream>
#include <nlohmann/json.hpp>
#include <array>
#include <set>
#include <sstream>
#include <type_traits>

#include "base/log.hpp"

namespace regait::daemon {

namespace {

using json = nlohmann::json;

[[noreturn]] void fail(const std::string& field, const std::string& what) {
  throw DaemonConfigError("daemon config: " + field + ": " + what);
}

void only_keys(const json& object, const std::string& where, const std::set<std::string>& keys) {
  if (!object.is_object()) fail(where.empty() ? "(top level)" : where, "expected an object");
  for (const auto& [key, value] : object.items())
    if (!keys.count(key)) fail(where.empty() ? key : where + "." + key, "unknown key");
}

double number(const json& o, const std::string& key, const std::string& field, double value, double lo, double hi) {
  const auto it = o.find(key);
  if (it == o.end()) return value;
  if (!it->is_number()) fail(field, "expected a number, got " + it->dump());
  const double v = it->get<double>();
  if (!(v >= lo && v <= hi)) {
    std::ostringstream msg;
    msg << "expected a number in " << lo << ".." << hi << ", got " << it->dump();
    fail(field, msg.str());
  }
  return v;
}

int integer(const json& o, const std::string& key, const std::string& field, int value, int lo, int hi) {
  const auto it = o.find(key);
  if (it == o.end()) return value;
  if (!it->is_number_integer()) fail(field, "expected an integer, got " + it->dump());
  const auto v = it->get<long long>();
  if (v < lo || v > hi) fail(field, "expected an integer in " + std::to_string(lo) + ".." + std::to_string(hi) + ", got " + it->dump());
  return static_cast<int>(v);
}

std::string text(const json& o, const std::string& key, const std::string& field, std::string value) {
  const auto it = o.find(key);
  if (it == o.end()) return value;
  if (!it->is_string()) fail(field, "expected a string, got " + it->dump());
  return it->get<std::string>();
}

bool boolean(const json& o, const std::string& key, const std::string& field, bool value) {
  const auto it = o.find(key);
  if (it == o.end()) return value;
  if (!it->is_boolean()) fail(field, "expected true or false, got " + it->dump());
  return it->get<bool>();
}

// The detector's settable keys, in one list for parsing, the unknown-key check and
// to_json: visit(key, member, lo, hi) per key (lo and hi unused for booleans).
template <typename Config, typename Visit>
void detector_keys(Config& d, Visit&& visit) {
  visit("window_ticks", d.window_ticks, 8, 1024);
  visit("confirm_evaluations", d.confirm_evaluations, 1, 1000);
  visit("clear_evaluations", d.clear_evaluations, 1, 10000);
  visit("tracking_error_units", d.tracking_error_units, 0.1, 255);
  visit("frozen_ticks", d.frozen_ticks, 2, 100000);
  visit("noise_factor", d.noise_factor, 1, 1000);
  visit("detect_offset", d.detect_offset, 0, 1);
  visit("tilt_window_ticks", d.tilt_window_ticks, 50, 1600);  // 2..64 judgements of 25 ticks
  visit("tilt_min_stance_ticks", d.tilt_min_stance_ticks, 1, 100000);
  visit("offset_tilt_rad", d.offset_tilt_rad, 0.001, 1);
  visit("offset_other_leg_ratio", d.offset_other_leg_ratio, 0, 1);
  visit("offset_other_leg_rad", d.offset_other_leg_rad, 0, 1);
  visit("tilt_max_rate", d.tilt_max_rate, 0.01, 100);
  visit("offset_confirm_evaluations", d.offset_confirm_evaluations, 1, 1000);
  visit("drift_min_rise_c", d.drift_min_rise_c, 0.1, 100);
  visit("drift_min_r2", d.drift_min_r2, 0, 1);
  visit("drift_min_epochs", d.drift_min_epochs, 3, 64);
  visit("drift_decide_epochs", d.drift_decide_epochs, 0, 64);
  visit("tilt_settle_ticks", d.tilt_settle_ticks, 0, 100000);
  visit("tilt_baseline_ticks", d.tilt_baseline_ticks, 0, 100000);
  visit("tilt_upright_settle_ticks", d.tilt_upright_settle_ticks, 0, 100000);
  visit("gait_settle_ticks", d.gait_settle_ticks, 0, 100000);
}

DetectorConfig detector_from_json(const json& t, DetectorConfig d) {
  std::set<std::string> keys;
  detector_keys(d, [&](const char* key, auto&, auto, auto) { keys.insert(key); });
  only_keys(t, "detector", keys);
  detector_keys(d, [&](const char* key, auto& member, auto lo, auto hi) {
    const std::string field = std::string("detector.") + key;
    using T = std::remove_reference_t<decltype(member)>;
    if constexpr (std::is_same_v<T, bool>) member = boolean(t, key, field, member);
    else if constexpr (std::is_same_v<T, int>) member = integer(t, key, field, member, static_cast<int>(lo), static_cast<int>(hi));
    else member = number(t, key, field, member, lo, hi);
  });
  return d;
}

json detector_to_json(const DetectorConfig& d) {
  json out = json::object();
  detector_keys(d, [&](const char* key, const auto& member, auto, auto) { out[key] = member; });
  return out;
}

// Twelve values, one per joint in the model's order.
template <typename T>
std::array<T, hal::kJointCount> twelve(const json& o, const std::string& key, const std::string& field,
                                       std::array<T, hal::kJointCount> value, double lo, double hi) {
  const auto it = o.find(key);
  if (it == o.end()) return value;
  if (!it->is_array() || it->size() != hal::kJointCount)
    fail(field, "expected an array of 12 values (one per joint, in the model's order), got " + it->dump());
  for (int j = 0; j < hal::kJointCount; ++j) {
    const json& v = (*it)[j];
    const bool ok = std::is_integral_v<T> ? v.is_number_integer() : v.is_number();
    if (!ok || !(v.get<double>() >= lo && v.get<double>() <= hi)) {
      std::ostringstream msg;
      msg << "element " << j << ": expected " << (std::is_integral_v<T> ? "an integer" : "a number") << " in " << lo
          << ".." << hi << ", got " << v.dump();
      fail(field, msg.str());
    }
    value[j] = v.get<T>();
  }
  return value;
}

long baud(const json& o, const std::string& key, const std::string& field, long value) {
  const auto it = o.find(key);
  if (it == o.end()) return value;
  const long rates[] = {9600, 57600, 115200, 1000000, 2000000, 3000000, 4000000};
  if (it->is_number_integer())
    for (const long r : rates)
      if (it->get<long long>() == r) return r;
  fail(field, "expected one of 9600, 57600, 115200, 1000000, 2000000, 3000000, 4000000, got " + it->dump());
}

void dynamixel_from_json(const json& h, hal::dynamixel::DynamixelOptions& x) {
  // the short form beside the section, not both
  for (const char* key : {"port", "baud"})
    if (h.contains(key) && h.contains("dynamixel") && h["dynamixel"].is_object() && h["dynamixel"].contains(key))
      fail(std::string("hal.") + key, std::string("given twice: as hal.") + key + " and hal.dynamixel." + key);
  x.port = text(h, "port", "hal.port", x.port);
  x.baud = baud(h, "baud", "hal.baud", x.baud);
  if (!h.contains("dynamixel")) return;
  const json& d = h["dynamixel"];
  only_keys(d, "hal.dynamixel", {"port", "baud", "ids", "directions", "offsets_units", "return_delay_us", "watchdog_ms",
                                 "max_reboots_per_minute", "missed_ticks_error", "read_budget_us"});
  x.port = text(d, "port", "hal.dynamixel.port", x.port);
  if (x.port.empty()) fail("hal.dynamixel.port", "expected a serial device, got \"\"");
  x.baud = baud(d, "baud", "hal.dynamixel.baud", x.baud);
  x.ids = twelve<int>(d, "ids", "hal.dynamixel.ids", x.ids, 0, 252);
  for (int j = 0; j < hal::kJointCount; ++j)
    for (int k = 0; k < j; ++k)
      if (x.ids[j] == x.ids[k]) fail("hal.dynamixel.ids", "id " + std::to_string(x.ids[j]) + " given twice");
  x.directions = twelve<int>(d, "directions", "hal.dynamixel.directions", x.directions, -1, 1);
  for (const int v : x.directions)
    if (v == 0) fail("hal.dynamixel.directions", "expected +1 or -1 per joint, got 0");
  x.offsets_units = twelve<double>(d, "offsets_units", "hal.dynamixel.offsets_units", x.offsets_units, -64, 64);
  x.return_delay_us = integer(d, "return_delay_us", "hal.dynamixel.return_delay_us", x.return_delay_us, 0, 508);
  x.watchdog_ms = integer(d, "watchdog_ms", "hal.dynamixel.watchdog_ms", x.watchdog_ms, 0, 2540);
  x.max_reboots_per_minute =
      integer(d, "max_reboots_per_minute", "hal.dynamixel.max_reboots_per_minute", x.max_reboots_per_minute, 0, 16);
  x.missed_ticks_error = integer(d, "missed_ticks_error", "hal.dynamixel.missed_ticks_error", x.missed_ticks_error, 1, 1000);
  x.read_budget_us = integer(d, "read_budget_us", "hal.dynamixel.read_budget_us", x.read_budget_us, 500, 1'000'000);
}

json dynamixel_to_json(const hal::dynamixel::DynamixelOptions& x) {
  return {{"port", x.port},
          {"baud", x.baud},
          {"ids", x.ids},
          {"directions", x.directions},
          {"offsets_units", x.offsets_units},
          {"return_delay_us", x.return_delay_us},
          {"watchdog_ms", x.watchdog_ms},
          {"max_reboots_per_minute", x.max_reboots_per_minute},
          {"missed_ticks_error", x.missed_ticks_error},
          {"read_budget_us", x.read_budget_us}};
}

}  // namespace

web::ApiConfig api_config_from_json(const json& a) {
  web::ApiConfig c;
  only_keys(a, "api", {"enabled", "bind_address", "port", "token_file", "body_limit_bytes", "header_limit_bytes",
                       "header_timeout_s", "request_timeout_s", "threads", "max_connections", "stream_rate_hz",
                       "stream_max_clients", "stream_queue_frames"});
  c.enabled = boolean(a, "enabled", "api.enabled", c.enabled);
  c.bind_address = text(a, "bind_address", "api.bind_address", c.bind_address);
  if (!web::is_ip_address(c.bind_address))
    fail("api.bind_address", "expected a numeric IPv4 or IPv6 address, got \"" + c.bind_address + "\"");
  c.port = integer(a, "port", "api.port", c.port, 0, 65535);
  c.token_file = text(a, "token_file", "api.token_file", c.token_file);
  c.body_limit_bytes = static_cast<std::size_t>(
      integer(a, "body_limit_bytes", "api.body_limit_bytes", static_cast<int>(c.body_limit_bytes), 1, 64 << 20));
  c.header_limit_bytes = static_cast<std::size_t>(
      integer(a, "header_limit_bytes", "api.header_limit_bytes", static_cast<int>(c.header_limit_bytes), 256, 1 << 20));
  c.header_timeout_s = number(a, "header_timeout_s", "api.header_timeout_s", c.header_timeout_s, 0.05, 3600);
  c.request_timeout_s = number(a, "request_timeout_s", "api.request_timeout_s", c.request_timeout_s, 0.05, 3600);
  c.threads = integer(a, "threads", "api.threads", c.threads, 1, 64);
  c.max_connections = integer(a, "max_connections", "api.max_connections", c.max_connections, 1, 100000);
  c.stream_rate_hz = number(a, "stream_rate_hz", "api.stream_rate_hz", c.stream_rate_hz, 1, 125);
  c.stream_max_clients = integer(a, "stream_max_clients", "api.stream_max_clients", c.stream_max_clients, 0, 1000);
  c.stream_queue_frames = integer(a, "stream_queue_frames", "api.stream_queue_frames", c.stream_queue_frames, 1, 1000);
  return c;
}

DaemonConfig daemon_config_from_json(const json& d) {
  DaemonConfig c;
  only_keys(d, "", {"rate_hz", "time_scale", "fallback", "realtime", "realtime_priority", "hal", "archive", "genome",
                    "evaluation", "recovery", "detector", "api", "log_level", "summary_interval_s"});
  c.loop.rate_hz = number(d, "rate_hz", "rate_hz", c.loop.rate_hz, 1, 2000);
  c.loop.time_scale = number(d, "time_scale", "time_scale", c.loop.time_scale, 0, 1000);
  const std::string fallback = text(d, "fallback", "fallback", "hold_stand");
  if (fallback == "hold_stand") {
    c.loop.fallback = FallbackPolicy::hold_stand;
  } else if (fallback == "torque_off") {
    c.loop.fallback = FallbackPolicy::torque_off;
  } else {
    fail("fallback", "expected \"hold_stand\" or \"torque_off\", got \"" + fallback + "\"");
  }
  c.dynamixel.torque_off_at_stop = c.loop.fallback == FallbackPolicy::torque_off;
  c.loop.realtime = boolean(d, "realtime", "realtime", c.loop.realtime);
  c.loop.realtime_priority = integer(d, "realtime_priority", "realtime_priority", c.loop.realtime_priority, 1, 99);
  if (d.contains("hal")) {
    const json& h = d["hal"];
    only_keys(h, "hal", {"backend", "model", "sim_model", "reset_after_fall_s", "port", "baud", "dynamixel"});
    c.hal_backend = text(h, "backend", "hal.backend", c.hal_backend);
    if (c.hal_backend != "sim" && c.hal_backend != "dynamixel")
      fail("hal.backend", "expected \"sim\" or \"dynamixel\", got \"" + c.hal_backend + "\"");
    if (c.hal_backend != "dynamixel")
      for (const char* key : {"port", "baud", "dynamixel"})
        if (h.contains(key)) fail(std::string("hal.") + key, "only for hal.backend \"dynamixel\"");
    if (c.hal_backend != "sim" && h.contains("sim_model")) fail("hal.sim_model", "only for hal.backend \"sim\"");
    dynamixel_from_json(h, c.dynamixel);
    c.model_path = text(h, "model", "hal.model", c.model_path);
    c.sim_model_path = text(h, "sim_model", "hal.sim_model", c.sim_model_path);
    c.sim.reset_after_fall_s = number(h, "reset_after_fall_s", "hal.reset_after_fall_s", c.sim.reset_after_fall_s, 0, 3600);
  }
  c.archive_path = text(d, "archive", "archive", c.archive_path);
  c.genome_path = text(d, "genome", "genome", c.genome_path);
  c.evaluation = text(d, "evaluation", "evaluation", c.evaluation);
  if (d.contains("recovery")) {
    const json& r = d["recovery"];
    only_keys(r, "recovery", {"budget_minutes", "margin", "threads", "population", "seed", "max_restarts",
                              "restart_backoff_s", "hang_timeout_s", "work_dir", "nice", "repertoire",
                              "repertoire_max_param_distance", "seed_variants", "repertoire_file", "on_robot",
                              "offset_probe", "max_probes", "fall_trials"});
    RecoveryConfig& rc = c.recovery;
    rc.budget_minutes = number(r, "budget_minutes", "recovery.budget_minutes", rc.budget_minutes, 0.001, 1e6);
    rc.margin = number(r, "margin", "recovery.margin", rc.margin, 0, 1e6);
    rc.child_threads = integer(r, "threads", "recovery.threads", rc.child_threads, 1, 256);
    rc.population = integer(r, "population", "recovery.population", rc.population, 0, 1'000'000);
    if (rc.population != 0 && rc.population < 8) fail("recovery.population", "expected 0 (the preset's) or at least 8");
    rc.seed = static_cast<std::uint64_t>(integer(r, "seed", "recovery.seed", static_cast<int>(rc.seed), 0, 1 << 30));
    rc.max_restarts = integer(r, "max_restarts", "recovery.max_restarts", rc.max_restarts, 0, 1000);
    rc.restart_backoff_s = number(r, "restart_backoff_s", "recovery.restart_backoff_s", rc.restart_backoff_s, 0, 3600);
    rc.hang_timeout_s = number(r, "hang_timeout_s", "recovery.hang_timeout_s", rc.hang_timeout_s, 1, 86400);
    rc.child_nice = integer(r, "nice", "recovery.nice", rc.child_nice, 0, 19);
    rc.work_dir = text(r, "work_dir", "recovery.work_dir", rc.work_dir);
    rc.repertoire = boolean(r, "repertoire", "recovery.repertoire", rc.repertoire);
    rc.repertoire_max_param_distance = number(r, "repertoire_max_param_distance",
                                              "recovery.repertoire_max_param_distance",
                                              rc.repertoire_max_param_distance, 0, 100);
    rc.seed_variants = number(r, "seed_variants", "recovery.seed_variants", rc.seed_variants, 0, 1);
    rc.repertoire_file = text(r, "repertoire_file", "recovery.repertoire_file", rc.repertoire_file);
    rc.offset_probe = boolean(r, "offset_probe", "recovery.offset_probe", rc.offset_probe);
    rc.max_probes = integer(r, "max_probes", "recovery.max_probes", rc.max_probes, 0, 1000);
    if (r.contains("fall_trials")) {
      const json& f = r["fall_trials"];
      if (!f.is_object()) fail("recovery.fall_trials", "expected an object");
      only_keys(f, "recovery.fall_trials",
                {"enabled", "after_falls", "stall_s", "stall_fraction", "max_sessions", "walk_s", "max_candidates",
                 "good_fraction", "margin_m", "correction_pairs"});
      FallTrialsConfig& fc = rc.fall_trials;
      fc.enabled = boolean(f, "enabled", "recovery.fall_trials.enabled", fc.enabled);
      fc.after_falls = integer(f, "after_falls", "recovery.fall_trials.after_falls", fc.after_falls, 1, 1000);
      fc.stall_s = number(f, "stall_s", "recovery.fall_trials.stall_s", fc.stall_s, 5, 3600);
      fc.stall_fraction = number(f, "stall_fraction", "recovery.fall_trials.stall_fraction", fc.stall_fraction, 0, 1);
      fc.max_sessions = integer(f, "max_sessions", "recovery.fall_trials.max_sessions", fc.max_sessions, 0, 1000);
      fc.walk_s = number(f, "walk_s", "recovery.fall_trials.walk_s", fc.walk_s, 1, 60);
      fc.max_candidates = integer(f, "max_candidates", "recovery.fall_trials.max_candidates", fc.max_candidates, 1, 1000);
      fc.good_fraction = number(f, "good_fraction", "recovery.fall_trials.good_fraction", fc.good_fraction, 0.01, 2);
      fc.margin_m = number(f, "margin_m", "recovery.fall_trials.margin_m", fc.margin_m, 0, 100);
      fc.correction_pairs =
          integer(f, "correction_pairs", "recovery.fall_trials.correction_pairs", fc.correction_pairs, 0, 24);
    }
    if (r.contains("on_robot")) {
      const json& o = r["on_robot"];
      if (!o.is_object()) fail("recovery.on_robot", "expected an object");
      only_keys(o, "recovery.on_robot", {"trials", "after_s", "every_s", "walk_s", "population", "margin_m", "seed",
                                         "rest_above_c", "rest_until_c"});
      OnRobotConfig& oc = c.on_robot;
      oc.trials = integer(o, "trials", "recovery.on_robot.trials", oc.trials, 0, 1'000'000);
      oc.after_s = number(o, "after_s", "recovery.on_robot.after_s", oc.after_s, 0, 1e7);
      oc.every_s = number(o, "every_s", "recovery.on_robot.every_s", oc.every_s, 0, 1e7);
      oc.walk_s = number(o, "walk_s", "recovery.on_robot.walk_s", oc.walk_s, 0.1, 3600);
      oc.population = integer(o, "population", "recovery.on_robot.population", oc.population, 8, 100'000);
      oc.margin_m = number(o, "margin_m", "recovery.on_robot.margin_m", oc.margin_m, 0, 100);
      oc.seed = static_cast<std::uint64_t>(
          integer(o, "seed", "recovery.on_robot.seed", static_cast<int>(oc.seed), 0, 1 << 30));
      // null (as to_json writes an unset one): from the model's servos
      if (o.contains("rest_above_c") && !o["rest_above_c"].is_null())
        oc.rest_above_c = number(o, "rest_above_c", "recovery.on_robot.rest_above_c", 0, -50, 200);
      if (o.contains("rest_until_c") && !o["rest_until_c"].is_null())
        oc.rest_until_c = number(o, "rest_until_c", "recovery.on_robot.rest_until_c", 0, -50, 200);
      try {
        validate(oc);
      } catch (const std::invalid_argument& e) {
        throw DaemonConfigError(std::string("daemon config: ") + e.what());
      }
    }
  }
  if (d.contains("detector")) c.detector = detector_from_json(d["detector"], c.detector);
  if (d.contains("api")) c.api = api_config_from_json(d["api"]);
  c.log_level = text(d, "log_level", "log_level", c.log_level);
  try {
    log::level_from_string(c.log_level);
  } catch (const std::invalid_argument& e) {
    fail("log_level", e.what());
  }
  c.summary_interval_s = number(d, "summary_interval_s", "summary_interval_s", c.summary_interval_s, 0.1, 86400);
  return c;
}

DaemonConfig load_daemon_config(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw DaemonConfigError(path + ": cannot read");
  std::stringstream s;
  s << in.rdbuf();
  try {
    return daemon_config_from_json(json::parse(s.str()));
  } catch (const json::exception& e) {
    // Not only parse_error: a number too large for a double ("1e999") is out_of_range 406,
    // which escaped as a bare nlohmann exception without the file's name (found by
    // fuzz/daemon_config_fuzz.cpp). daemon_config_from_json throws no json::exception.
    throw DaemonConfigError(path + ": invalid JSON: " + e.what());
  } catch (const DaemonConfigError& e) {
    throw DaemonConfigError(path + ": " + e.what());
  }
}

RobotHal make_robot_hal(const DaemonConfig& config, std::shared_ptr<const models::RobotModel> model) {
  RobotHal robot;
  if (config.hal_backend == "dynamixel") {
    auto bus = std::make_unique<hal::dynamixel::DynamixelHal>(std::move(model), config.dynamixel);
    robot.bus = bus.get();
    robot.backend = std::move(bus);
  } else {
    if (!config.sim_model_path.empty()) model = models::load_model_file(config.sim_model_path);
    auto sim = std::make_unique<hal::SimHal>(std::move(model), config.sim);
    robot.sim = sim.get();
    robot.backend = std::move(sim);
  }
  return robot;
}

json to_json(const DaemonConfig& c) {
  json hal = {{"backend", c.hal_backend}, {"model", c.model_path}, {"reset_after_fall_s", c.sim.reset_after_fall_s}};
  if (c.hal_backend == "dynamixel") hal["dynamixel"] = dynamixel_to_json(c.dynamixel);
  if (!c.sim_model_path.empty()) hal["sim_model"] = c.sim_model_path;
  return {{"rate_hz", c.loop.rate_hz},
          {"time_scale", c.loop.time_scale},
          {"fallback", to_string(c.loop.fallback)},
          {"realtime", c.loop.realtime},
          {"realtime_priority", c.loop.realtime_priority},
          {"hal", hal},
          {"archive", c.archive_path},
          {"genome", c.genome_path},
          {"evaluation", c.evaluation},
          {"recovery",
           {{"budget_minutes", c.recovery.budget_minutes}, {"margin", c.recovery.margin},
            {"threads", c.recovery.child_threads}, {"population", c.recovery.population},
            {"seed", c.recovery.seed}, {"max_restarts", c.recovery.max_restarts},
            {"restart_backoff_s", c.recovery.restart_backoff_s}, {"hang_timeout_s", c.recovery.hang_timeout_s},
            {"nice", c.recovery.child_nice}, {"work_dir", c.recovery.work_dir},
            {"repertoire", c.recovery.repertoire},
            {"repertoire_max_param_distance", c.recovery.repertoire_max_param_distance},
            {"seed_variants", c.recovery.seed_variants}, {"repertoire_file", c.recovery.repertoire_file},
            {"offset_probe", c.recovery.offset_probe}, {"max_probes", c.recovery.max_probes},
            {"fall_trials",
             {{"enabled", c.recovery.fall_trials.enabled}, {"after_falls", c.recovery.fall_trials.after_falls},
              {"stall_s", c.recovery.fall_trials.stall_s}, {"stall_fraction", c.recovery.fall_trials.stall_fraction},
              {"max_sessions", c.recovery.fall_trials.max_sessions}, {"walk_s", c.recovery.fall_trials.walk_s},
              {"max_candidates", c.recovery.fall_trials.max_candidates},
              {"good_fraction", c.recovery.fall_trials.good_fraction},
              {"margin_m", c.recovery.fall_trials.margin_m},
              {"correction_pairs", c.recovery.fall_trials.correction_pairs}}},
            {"on_robot",
             {{"trials", c.on_robot.trials}, {"after_s", c.on_robot.after_s}, {"every_s", c.on_robot.every_s},
              {"walk_s", c.on_robot.walk_s}, {"population", c.on_robot.population},
              {"margin_m", c.on_robot.margin_m}, {"seed", c.on_robot.seed},
              {"rest_above_c", c.on_robot.rest_above_c ? json(*c.on_robot.rest_above_c) : json(nullptr)},
              {"rest_until_c", c.on_robot.rest_until_c ? json(*c.on_robot.rest_until_c) : json(nullptr)}}}}},
          {"detector", detector_to_json(c.detector)},
          {"api",
           {{"enabled", c.api.enabled}, {"bind_address", c.api.bind_address}, {"port", c.api.port},
            {"token_file", c.api.token_file}, {"body_limit_bytes", c.api.body_limit_bytes},
            {"header_limit_bytes", c.api.header_limit_bytes}, {"header_timeout_s", c.api.header_timeout_s},
            {"request_timeout_s", c.api.request_timeout_s},
            {"threads", c.api.threads}, {"max_connections", c.api.max_connections},
            {"stream_rate_hz", c.api.stream_rate_hz}, {"stream_max_clients", c.api.stream_max_clients},
            {"stream_queue_frames", c.api.stream_queue_frames}}},
          {"log_level", c.log_level},
          {"summary_interval_s", c.summary_interval_s}};
}

}  // namespace regait::daemon
