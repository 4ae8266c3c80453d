// /metrics rendering against the Prometheus text format rules (the checker is the one
// the API tests use on the real daemon's output).
#include <gtest/gtest.h>

#include "tests/web/prometheus_format.hpp"
#include "web/metrics.hpp"

namespace {

using regait::web::MetricsSnapshot;
using regait::web::render_metrics;

MetricsSnapshot example() {
  MetricsSnapshot m;
  m.uptime_s = 12.5;
  m.ticks = 1000;
  m.deadline_misses = 2;
  m.tick_bucket_bounds_us = {50, 100, 200};
  m.tick_bucket_counts = {10, 900, 80, 10};
  m.tick_sum_us = 95000;
  m.servo_temperatures_c = {{"knee_l", 31.5}, {"we\"ird\\name", 20}};
  m.deployments = 3;
  return m;
}

TEST(Metrics, FollowsTheTextFormat) {
  const std::string text = render_metrics(example(), {{200, 5}, {401, 1}});
  const auto e = api_test::parse_exposition(text);
  for (const auto& p : e.problems) ADD_FAILURE() << p;
  EXPECT_EQ(e.types.at("regait_ticks_total"), "counter");
  EXPECT_EQ(e.types.at("regait_tick_duration_seconds"), "histogram");
  EXPECT_EQ(e.value("regait_ticks_total"), 1000);
  EXPECT_EQ(e.value("regait_deadline_misses_total"), 2);
  EXPECT_EQ(e.value("regait_deployments_total"), 3);
  EXPECT_EQ(e.value("regait_api_responses_total{code=\"401\"}"), 1);
  EXPECT_EQ(e.types.count("regait_odometry_forward_meters"), 0u) << "no odometry, no gauge";
}

TEST(Metrics, TheOdometrysEstimateIsAGaugeInMetres) {
  MetricsSnapshot m = example();
  m.odometry = true;
  m.odometry_forward_m = 2.5;
  m.odometry_path_m = 3.25;
  m.odometry_heading_rad = -0.5;
  const auto e = api_test::parse_exposition(render_metrics(m, {}));
  for (const auto& p : e.problems) ADD_FAILURE() << p;
  EXPECT_EQ(e.types.at("regait_odometry_forward_meters"), "gauge");
  EXPECT_EQ(e.value("regait_odometry_forward_meters"), 2.5);
  EXPECT_EQ(e.value("regait_odometry_path_meters"), 3.25);
  EXPECT_EQ(e.value("regait_odometry_heading_radians"), -0.5);
}

TEST(Metrics, HistogramIsCumulativeInSecondsWithInf) {
  const auto e = api_test::parse_exposition(render_metrics(example(), {}));
  EXPECT_EQ(e.value("regait_tick_duration_seconds_bucket{le=\"5e-05\"}"), 10);
  EXPECT_EQ(e.value("regait_tick_duration_seconds_bucket{le=\"0.0001\"}"), 910);
  EXPECT_EQ(e.value("regait_tick_duration_seconds_bucket{le=\"0.0002\"}"), 990);
  EXPECT_EQ(e.value("regait_tick_duration_seconds_bucket{le=\"+Inf\"}"), 1000);
  EXPECT_EQ(e.value("regait_tick_duration_seconds_count"), 1000);
  EXPECT_DOUBLE_EQ(e.value("regait_tick_duration_seconds_sum"), 0.095);
}

TEST(Metrics, LabelValuesAreEscaped) {
  const auto e = api_test::parse_exposition(render_metrics(example(), {}));
  EXPECT_EQ(e.value("regait_servo_temperature_celsius{joint=\"knee_l\"}"), 31.5);
  EXPECT_EQ(e.value("regait_servo_temperature_celsius{joint=\"we\\\"ird\\\\name\"}"), 20);
  EXPECT_TRUE(e.problems.empty());
}

// A servo bus (hal.backend "dynamixel"): its per-tick time as a histogram and p50/p99/max
// gauges, its retries, lost replies and reboots; nothing of it without a bus.
TEST(Metrics, TheServoBusWhenThereIsOne) {
  EXPECT_EQ(render_metrics(example(), {}).find("regait_bus_"), std::string::npos);
  MetricsSnapshot m = example();
  m.bus = true;
  m.bus_bucket_bounds_us = {2000, 4000};
  m.bus_bucket_counts = {5, 90, 5};
  m.bus_sum_us = 300000;
  m.bus_p50_us = 2750;
  m.bus_p99_us = 4825;
  m.bus_max_us = 11055;
  m.bus_retries = 4;
  m.bus_missed_replies = 5;
  m.bus_reboots = 1;
  const auto e = api_test::parse_exposition(render_metrics(m, {}));
  for (const auto& p : e.problems) ADD_FAILURE() << p;
  EXPECT_EQ(e.types.at("regait_bus_time_seconds"), "histogram");
  EXPECT_EQ(e.value("regait_bus_time_seconds_bucket{le=\"0.004\"}"), 95);
  EXPECT_EQ(e.value("regait_bus_time_seconds_count"), 100);
  EXPECT_DOUBLE_EQ(e.value("regait_bus_time_quantile_seconds{quantile=\"0.99\"}"), 0.004825);
  EXPECT_DOUBLE_EQ(e.value("regait_bus_time_quantile_seconds{quantile=\"1\"}"), 0.011055);
  EXPECT_EQ(e.value("regait_bus_retries_total"), 4);
  EXPECT_EQ(e.value("regait_bus_missed_replies_total"), 5);
  EXPECT_EQ(e.value("regait_bus_reboots_total"), 1);
}

TEST(Metrics, TheCheckerCatchesBrokenText) {
  EXPECT_FALSE(api_test::parse_exposition("x_total 1\n").problems.empty()) << "no TYPE";
  EXPECT_FALSE(api_test::parse_exposition("# HELP x x\n# TYPE x counter\nx 1\n").problems.empty()) << "no _total";
  EXPECT_FALSE(api_test::parse_exposition("# HELP h h\n# TYPE h histogram\nh_bucket{le=\"1\"} 2\nh_bucket{le=\"+Inf\"} 1\n"
                                          "h_sum 1\nh_count 1\n").problems.empty())
      << "not cumulative";
  EXPECT_FALSE(api_test::parse_exposition("# HELP h h\n# TYPE h histogram\nh_bucket{le=\"1\"} 1\nh_sum 1\nh_count 1\n")
                   .problems.empty())
      << "no +Inf";
}

}  // namespace
