// Cost of the servo and sensor model (issue 3, Benchmarks): ticks/s of the shipped gait on
//
//   plain   elvina without thermal parameters and sensors (the plain servo model)
//   full    elvina as shipped (thermal model on) with every sensor read every tick:
//           12 servo readouts, 2 contact switches, IMU, PSD ray, camera (a SimHal tick)
//   unread  elvina as shipped, sensors not read (what an evaluation costs)
//
// BM_FullVsPlain alternates the three, 2500 ticks each, in one run and reports the ratios
// (counters full_over_plain, unread_over_plain); the budget is < 1.15.
#include <benchmark/benchmark.h>

#include <chrono>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>

#include "evolution/controller.hpp"
#include "models/robot_model.hpp"
#include "sim/evaluation.hpp"
#include "sim/sim_state.hpp"

namespace {

using namespace regait;
using ModelPtr = std::shared_ptr<const models::RobotModel>;
using Clock = std::chrono::steady_clock;

constexpr int kTicks = 2500;

ModelPtr elvina() {
  static const ModelPtr model = models::load_model_file(std::string(REGAIT_SOURCE_DIR) + "/models/elvina.json");
  return model;
}

ModelPtr plain() {
  static const ModelPtr model = [] {
    auto m = std::make_shared<models::RobotModel>(*elvina());
    for (auto& j : m->joints) {
      const models::Servo defaults;
      j.servo.thermal_rise_c = defaults.thermal_rise_c;
      j.servo.drift_units_per_c = defaults.drift_units_per_c;
      j.servo.position_noise_units = j.servo.load_noise = j.servo.temperature_noise_c = 0;
    }
    m->sensors = models::Sensors{};
    m->scene = models::Scene{};
    return ModelPtr(m);
  }();
  return model;
}

const evolution::GaitTable& gait() {
  static const evolution::GaitTable table = [] {
    std::ifstream in(std::string(REGAIT_SOURCE_DIR) + "/models/gaits/elvina-static.gait");
    std::stringstream text;
    text << in.rdbuf();
    return evolution::parse_gait(text.str());
  }();
  return table;
}

// One 20-s walk of the shipped gait; returns a checksum so nothing is optimized away.
double walk(const ModelPtr& model, bool read_sensors) {
  sim::SimState state(model);
  evolution::GaitController controller(gait());
  controller.reset(sim::start_pose(*model));
  sim::ServoTargets targets{};
  double sum = 0;
  for (int t = 0; t < kTicks; ++t) {
    controller.step(state.measured_units(), targets);
    state.step(targets);
    if (read_sensors) {
      for (int j = 0; j < sim::kJointCount; ++j) {
        const sim::ServoReadout r = state.servo_readout(j);
        sum += r.position_units + r.load + r.temperature_c + r.errors;
      }
      for (int f = 0; f < state.foot_count(); ++f) sum += state.contact_switch(f);
      const sim::ImuReading imu = state.imu();
      sum += imu.orientation.sum() + imu.rate.sum() + imu.accel.sum();
      sum += state.psd().distance_m;
      const sim::CameraReading c = state.camera();
      sum += c.bearing_h_rad + c.size_rad;
    }
  }
  return sum + state.body_position(0).y();
}

void BM_Walk(benchmark::State& st, int variant) {
  const ModelPtr model = variant == 0 ? plain() : elvina();
  for (auto _ : st) benchmark::DoNotOptimize(walk(model, variant == 1));
  st.counters["ticks_per_s"] = benchmark::Counter(static_cast<double>(st.iterations()) * kTicks, benchmark::Counter::kIsRate);
}

void BM_FullVsPlain(benchmark::State& st) {
  double seconds[3] = {0, 0, 0};
  for (auto _ : st) {
    for (int variant = 0; variant < 3; ++variant) {
      const auto start = Clock::now();
      benchmark::DoNotOptimize(walk(variant == 0 ? plain() : elvina(), variant == 1));
      seconds[variant] += std::chrono::duration<double>(Clock::now() - start).count();
    }
  }
  const double ticks = static_cast<double>(st.iterations()) * kTicks;
  st.counters["plain_ticks_per_s"] = ticks / seconds[0];
  st.counters["full_ticks_per_s"] = ticks / seconds[1];
  st.counters["unread_ticks_per_s"] = ticks / seconds[2];
  st.counters["full_over_plain"] = seconds[1] / seconds[0];
  st.counters["unread_over_plain"] = seconds[2] / seconds[0];
}

}  // namespace

BENCHMARK_CAPTURE(BM_Walk, plain, 0)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Walk, full, 1)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Walk, unread, 2)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FullVsPlain)->Unit(benchmark::kMillisecond)->Iterations(15);

BENCHMARK_MAIN();
