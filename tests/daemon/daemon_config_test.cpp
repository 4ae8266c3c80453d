#include "daemon/daemon_config.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include <nlohmann/json.hpp>

namespace {

using regait::daemon::daemon_config_from_json;
using regait::daemon::DaemonConfigError;
using regait::daemon::load_daemon_config;
using nlohmann::json;

std::string refusal(const char* text) {
  try {
    daemon_config_from_json(json::parse(text));
  } catch (const DaemonConfigError& e) {
    return e.what();
  }
  return "(accepted)";
}

TEST(DaemonConfig, DefaultsAndValues) {
  const auto c = daemon_config_from_json(json::object());
  EXPECT_EQ(c.loop.rate_hz, 125);
  EXPECT_EQ(c.hal_backend, "sim");
  EXPECT_EQ(c.loop.fallback, regait::daemon::FallbackPolicy::hold_stand);
  const auto d = daemon_config_from_json(json::parse(
      R"({"rate_hz": 100, "fallback": "torque_off", "recovery": {"budget_minutes": 2, "margin": 0.1}, "log_level": "debug"})"));
  EXPECT_EQ(d.loop.rate_hz, 100);
  EXPECT_EQ(d.loop.fallback, regait::daemon::FallbackPolicy::torque_off);
  EXPECT_EQ(d.recovery.budget_minutes, 2);
  EXPECT_EQ(d.recovery.margin, 0.1);
  // round trip
  const auto e = daemon_config_from_json(to_json(d));
  EXPECT_EQ(to_json(e), to_json(d));
}

// Every key the parser takes comes back out of to_json with its value: SIGHUP reload
// (daemon/reload.cpp) diffs and merges configurations through to_json.
TEST(DaemonConfig, ToJsonCarriesEveryKeyThatCanBeSet) {
  const json every = json::parse(R"({
    "rate_hz": 100.0, "time_scale": 2.0, "fallback": "torque_off", "realtime": false, "realtime_priority": 30,
    "hal": {"backend": "sim", "model": "m.json", "sim_model": "real.json", "reset_after_fall_s": 3.0},
    "archive": "a.db", "genome": "g.genome", "evaluation": "paper",
    "recovery": {"budget_minutes": 2.0, "margin": 0.1, "threads": 2, "population": 64, "seed": 9,
                 "max_restarts": 3, "restart_backoff_s": 0.5, "hang_timeout_s": 30.0, "work_dir": "w", "repertoire": false, "repertoire_max_param_distance": 0.3, "seed_variants": 0.25, "repertoire_file": "r.json", "nice": 10,
                 "offset_probe": false, "max_probes": 5,
                 "fall_trials": {"enabled": false, "after_falls": 3, "stall_s": 30.0, "stall_fraction": 0.4,
                                 "max_sessions": 1, "walk_s": 5.0, "max_candidates": 6, "good_fraction": 0.9,
                                 "margin_m": 0.05, "correction_pairs": 2},
                 "on_robot": {"trials": 12, "after_s": 30.0, "every_s": 600.0, "walk_s": 10.0, "population": 16,
                              "margin_m": 0.05, "seed": 3, "rest_above_c": 45.0, "rest_until_c": 38.0}},
    "detector": {"window_ticks": 100, "confirm_evaluations": 4, "clear_evaluations": 30,
                 "tracking_error_units": 5.0, "frozen_ticks": 70, "noise_factor": 6.0,
                 "detect_offset": false, "tilt_window_ticks": 500, "tilt_min_stance_ticks": 60,
                 "offset_tilt_rad": 0.05, "offset_other_leg_ratio": 0.4, "offset_other_leg_rad": 0.1,
                 "tilt_max_rate": 0.8, "offset_confirm_evaluations": 6, "drift_min_rise_c": 2.0,
                 "drift_min_epochs": 6, "drift_min_r2": 0.9, "drift_decide_epochs": 20,
                 "tilt_settle_ticks": 400, "tilt_baseline_ticks": 300, "tilt_upright_settle_ticks": 500,
                 "gait_settle_ticks": 250},
    "api": {"enabled": true, "bind_address": "127.0.0.2", "port": 8181, "token_file": "t.token",
            "body_limit_bytes": 1000, "header_limit_bytes": 2000, "header_timeout_s": 2.0, "request_timeout_s": 3.0,
            "threads": 1,
            "max_connections": 8, "stream_rate_hz": 20.0, "stream_max_clients": 3, "stream_queue_frames": 5},
    "log_level": "debug", "summary_interval_s": 5.0})");
  EXPECT_EQ(to_json(daemon_config_from_json(every)), every);
}

TEST(DaemonConfig, BadValuesAreRefusedNamingTheField) {
  EXPECT_EQ(refusal(R"({"rate_hz": 0})"), "daemon config: rate_hz: expected a number in 1..2000, got 0");
  EXPECT_EQ(refusal(R"({"rate": 1})"), "daemon config: rate: unknown key");
  EXPECT_EQ(refusal(R"({"recovery": {"on_robot": {"population": 3}}})"),
            "daemon config: recovery.on_robot.population: expected an integer in 8..100000, got 3");
  EXPECT_EQ(refusal(R"({"recovery": {"on_robot": {"rest_above_c": 40, "rest_until_c": 41}}})"),
            "daemon config: recovery.on_robot.rest_until_c: expected below rest_above_c");
  EXPECT_EQ(refusal(R"({"recovery": {"on_robot": {"trial": 3}}})"), "daemon config: recovery.on_robot.trial: unknown key");
  EXPECT_EQ(refusal(R"({"recovery": {"fall_trials": {"walk_s": 0.5}}})"),
            "daemon config: recovery.fall_trials.walk_s: expected a number in 1..60, got 0.5");
  EXPECT_EQ(refusal(R"({"recovery": {"fall_trials": 3}})"), "daemon config: recovery.fall_trials: expected an object");
  EXPECT_EQ(refusal(R"({"detector": {"offset_tilt_rad": 2}})"),
            "daemon config: detector.offset_tilt_rad: expected a number in 0.001..1, got 2");
  EXPECT_EQ(refusal(R"({"detector": {"detect_offset": 1}})"),
            "daemon config: detector.detect_offset: expected true or false, got 1");
  EXPECT_EQ(refusal(R"({"detector": {"tilt_window": 250}})"), "daemon config: detector.tilt_window: unknown key");
  EXPECT_EQ(refusal(R"({"recovery": {"margin": -1}})"),
            "daemon config: recovery.margin: expected a number in 0..1e+06, got -1");
  EXPECT_EQ(refusal(R"({"hal": {"backend": "can"}})"),
            "daemon config: hal.backend: expected \"sim\" or \"dynamixel\", got \"can\"");
  EXPECT_EQ(refusal(R"({"fallback": "sit"})"),
            "daemon config: fallback: expected \"hold_stand\" or \"torque_off\", got \"sit\"");
  EXPECT_NE(refusal(R"({"log_level": "loud"})").find("daemon config: log_level:"), std::string::npos);
  EXPECT_EQ(refusal(R"({"recovery": {"threads": "two"}})"), "daemon config: recovery.threads: expected an integer, got \"two\"");
  EXPECT_EQ(refusal(R"({"api": {"stream_rate_hz": 500}})"),
            "daemon config: api.stream_rate_hz: expected a number in 1..125, got 500");
  EXPECT_NE(refusal(R"({"api": {"stream_queue_frames": 0}})").find("daemon config: api.stream_queue_frames:"),
            std::string::npos);
}

// fuzz/daemon_config_fuzz.cpp's input (build-fuzz/crashes/daemon_config-crash-c2d1969f…):
// a number too large for a double escaped load_daemon_config as nlohmann's out_of_range,
// not a DaemonConfigError naming the file.
TEST(DaemonConfig, ANumberTooLargeInTheFileIsRefusedNamingTheFile) {
  const auto path = std::filesystem::temp_directory_path() / ("regait-config-" + std::to_string(::getpid()) + ".json");
  for (const std::string& text : {std::string("999999999999999999999999999e999999evaYYYYY9- -\"1a\"\"}"),
                                 std::string(R"({"rate_hz": 1e999})")}) {
    std::ofstream(path) << text;
    try {
      load_daemon_config(path.string());
      ADD_FAILURE() << "accepted " << text;
    } catch (const DaemonConfigError& e) {
      EXPECT_EQ(std::string(e.what()).rfind(path.string() + ": invalid JSON: ", 0), 0u) << e.what();
      EXPECT_NE(std::string(e.what()).find("number overflow"), std::string::npos) << e.what();
    }
  }
  std::filesystem::remove(path);
}

// The Dynamixel backend's settings (docs/hardware.md): the issue's short form, the
// section, the round trip, and the refusals.
TEST(DaemonConfig, DynamixelBackend) {
  const auto short_form =
      daemon_config_from_json(json::parse(R"({"hal": {"backend": "dynamixel", "port": "/tmp/regait-bus", "baud": 1000000}})"));
  EXPECT_EQ(short_form.hal_backend, "dynamixel");
  EXPECT_EQ(short_form.dynamixel.port, "/tmp/regait-bus");
  EXPECT_EQ(short_form.dynamixel.baud, 1000000);
  EXPECT_EQ(short_form.dynamixel.ids[11], 12);
  EXPECT_FALSE(short_form.dynamixel.torque_off_at_stop) << "fallback hold_stand: hold at stop";
  EXPECT_EQ(to_json(short_form)["hal"]["dynamixel"]["port"], "/tmp/regait-bus") << "printed in the long form";

  const json every = json::parse(R"({"backend": "dynamixel", "model": "", "reset_after_fall_s": 2.0,
    "dynamixel": {"port": "/dev/ttyUSB1", "baud": 2000000, "ids": [21, 22, 23, 24, 25, 26, 31, 32, 33, 34, 35, 36],
                  "directions": [1, 1, 1, 1, 1, -1, -1, -1, -1, -1, 1, -1],
                  "offsets_units": [0.0, 1.5, -2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 3.0, 0.0],
                  "return_delay_us": 2, "watchdog_ms": 200, "max_reboots_per_minute": 1,
                  "missed_ticks_error": 5, "read_budget_us": 6000}})");
  const auto c = daemon_config_from_json({{"hal", every}, {"fallback", "torque_off"}});
  EXPECT_EQ(c.dynamixel.ids[6], 31);
  EXPECT_EQ(c.dynamixel.directions[5], -1);
  EXPECT_EQ(c.dynamixel.offsets_units[1], 1.5);
  EXPECT_TRUE(c.dynamixel.torque_off_at_stop) << "fallback torque_off: torque off at stop";
  EXPECT_EQ(to_json(c)["hal"], every);
  EXPECT_EQ(to_json(daemon_config_from_json(to_json(c))), to_json(c));
  EXPECT_FALSE(to_json(daemon_config_from_json(json::object()))["hal"].contains("dynamixel")) << "sim: no section";

  EXPECT_EQ(refusal(R"({"hal": {"backend": "dynamixel", "baud": 1000001}})"),
            "daemon config: hal.baud: expected one of 9600, 57600, 115200, 1000000, 2000000, 3000000, 4000000, got 1000001");
  EXPECT_EQ(refusal(R"({"hal": {"port": "/dev/ttyUSB0"}})"), "daemon config: hal.port: only for hal.backend \"dynamixel\"");
  EXPECT_EQ(refusal(R"({"hal": {"backend": "dynamixel", "sim_model": "real.json"}})"),
            "daemon config: hal.sim_model: only for hal.backend \"sim\"");
  EXPECT_EQ(refusal(R"({"hal": {"backend": "dynamixel", "port": "a", "dynamixel": {"port": "b"}}})"),
            "daemon config: hal.port: given twice: as hal.port and hal.dynamixel.port");
  EXPECT_EQ(refusal(R"({"hal": {"backend": "dynamixel", "dynamixel": {"ids": [1, 2, 3]}}})"),
            "daemon config: hal.dynamixel.ids: expected an array of 12 values (one per joint, in the model's order), got [1,2,3]");
  EXPECT_EQ(refusal(R"({"hal": {"backend": "dynamixel", "dynamixel": {"ids": [1, 1, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12]}}})"),
            "daemon config: hal.dynamixel.ids: id 1 given twice");
  EXPECT_EQ(refusal(R"({"hal": {"backend": "dynamixel", "dynamixel": {"directions": [1, 0, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1]}}})"),
            "daemon config: hal.dynamixel.directions: expected +1 or -1 per joint, got 0");
  EXPECT_EQ(refusal(R"({"hal": {"backend": "dynamixel", "dynamixel": {"ids": [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 253]}}})"),
            "daemon config: hal.dynamixel.ids: element 11: expected an integer in 0..252, got 253");
  EXPECT_EQ(refusal(R"({"hal": {"backend": "dynamixel", "dynamixel": {"latency": 1}}})"),
            "daemon config: hal.dynamixel.latency: unknown key");
}

}  // namespace
