// What a SimHal tick costs when the faults change and when a fallen robot is stood up,
// against a normal tick (issue 13; figures in docs/performance.md, "SimHal ticks").
//
// One thread, no control loop: the stand pose is commanded, and each read()+write() is
// timed with CLOCK_THREAD_CPUTIME_ID (time on a core, so a shared machine's preemptions
// do not count) and CLOCK_MONOTONIC (wall). Phase 1: the healthy robot stands while a
// fault is injected and cleared in turn every 25 ticks (inject/clear are called between
// two ticks, on this thread, and are not timed: their cost is the injecting thread's);
// the tick after each call is a fault-change tick. Phase 2: both knees limp, so the robot
// falls again and again and the SimHal stands it up reset_after_fall_s later; a stand-up
// tick is the tick whose frame shows the torso upright again right after a fall.
//
//   fault_ticks [--changes N] [--standups N]
#include <time.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <vector>

#include "cli/cli_args.hpp"
#include "hal/sim_hal.hpp"
#include "models/faults.hpp"

namespace {

using namespace regait;

std::int64_t now_ns(clockid_t clock) noexcept {
  timespec t{};
  clock_gettime(clock, &t);
  return static_cast<std::int64_t>(t.tv_sec) * 1'000'000'000 + t.tv_nsec;
}

struct Cost {
  double cpu_us = 0;
  double wall_us = 0;
};

double quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  const auto k = static_cast<std::size_t>(std::clamp(q * (v.size() - 1), 0.0, double(v.size() - 1)));
  std::nth_element(v.begin(), v.begin() + k, v.end());
  return v[k];
}

// Servo units all joints together move in one tick at a stand-up, at least (a collapse
// of limp knees moves them a few units a tick).
constexpr double kStandUpJumpUnits = 60;

void row(const char* name, const std::vector<Cost>& costs, double normal_cpu_p50) {
  std::vector<double> cpu, wall;
  for (const Cost& c : costs) cpu.push_back(c.cpu_us), wall.push_back(c.wall_us);
  const double cpu_max = cpu.empty() ? 0 : *std::max_element(cpu.begin(), cpu.end());
  const double wall_max = wall.empty() ? 0 : *std::max_element(wall.begin(), wall.end());
  std::printf("%-22s %7zu %9.1f %9.1f %9.1f %9.1f %8.2fx %8.2fx\n", name, costs.size(), quantile(cpu, 0.5),
              cpu_max, quantile(wall, 0.5), wall_max, quantile(cpu, 0.5) / normal_cpu_p50, cpu_max / normal_cpu_p50);
}

}  // namespace

int main(int argc, char** argv) try {
  cli::ArgParser args("fault_ticks",
                      "The SimHal tick's cost when faults change and when a fallen robot is stood up,\n"
                      "against a normal tick.");
  args.positional("", "", 0, 0)
      .option("changes", "N", "fault changes (injections and clearings) to time (default 40)")
      .option("standups", "N", "stand-ups to time (default 20)");
  if (!args.parse(argc - 1, argv + 1)) return 0;
  const auto changes = args.get_int("changes", 40, 2, 100000);
  const auto standups = args.get_int("standups", 20, 1, 100000);

  const auto model = models::load_model_file(REGAIT_SOURCE_DIR "/models/elvina.json");
  hal::SimHal sim(model);
  if (!sim.on_configure() || !sim.on_activate()) throw std::runtime_error("the SimHal did not start");
  hal::Command stand;
  for (int j = 0; j < hal::kJointCount; ++j)
    stand.targets[j] = static_cast<std::uint8_t>(std::lround(model->joints[j].start_units));
  hal::Frame frame;
  auto tick = [&] {
    const std::int64_t c0 = now_ns(CLOCK_THREAD_CPUTIME_ID), w0 = now_ns(CLOCK_MONOTONIC);
    if (sim.read(frame) != hal::Status::ok || sim.write(stand) != hal::Status::ok)
      throw std::runtime_error("the SimHal failed");
    const std::int64_t c1 = now_ns(CLOCK_THREAD_CPUTIME_ID), w1 = now_ns(CLOCK_MONOTONIC);
    return Cost{(c1 - c0) / 1e3, (w1 - w0) / 1e3};
  };
  std::vector<Cost> normal, change, standup;
  for (int t = 0; t < 125; ++t) tick();  // settle on both feet

  // Phase 1: a fault in and out every 25 ticks (a weak hip and a dead IMU channel: both
  // rebuild the condition, the second also freezes a reading).
  const auto fault = models::FaultSet::parse("hip_pitch_l:weak@0.5;imu.rate:sensor_dead");
  for (long long k = 0; k < changes; ++k) {
    if (k % 2 == 0)
      sim.inject(fault);
    else
      sim.clear(fault);
    change.push_back(tick());
    for (int t = 1; t < 25; ++t) normal.push_back(tick());
  }
  sim.clear_all();
  for (int t = 0; t < 125; ++t) tick();

  // Phase 2: limp knees, falls and stand-ups. A stand-up puts the joints back at the
  // start pose at once (the collapsed knees jump tens of units in one tick, which the
  // fall itself never does): the write before the frame that shows the jump stood up.
  sim.inject(models::FaultSet::parse("knee_l:limp;knee_r:limp"));
  Cost previous = tick();
  hal::Frame last = frame;
  long long stood = 0;
  for (long long t = 0; stood < standups && t < standups * 125 * 20; ++t) {
    const Cost c = tick();
    double jump = 0;
    for (int j = 0; j < hal::kJointCount; ++j) jump += std::abs(frame.joints[j].position_units - last.joints[j].position_units);
    if (jump > kStandUpJumpUnits) {
      standup.push_back(previous);
      ++stood;
    } else {
      normal.push_back(previous);
    }
    previous = c;
    last = frame;
  }
  const int falls = sim.truth().falls;
  sim.on_deactivate();

  std::vector<double> normal_cpu;
  for (const Cost& c : normal) normal_cpu.push_back(c.cpu_us);
  const double p50 = quantile(normal_cpu, 0.5);
  std::printf("fault_ticks: SimHal read()+write(), models/elvina.json, stand pose commanded\n");
  std::printf("%-22s %7s %9s %9s %9s %9s %9s %9s\n", "us", "ticks", "cpu p50", "cpu max", "wall p50", "wall max",
              "p50/norm", "max/norm");
  row("normal tick", normal, p50);
  row("fault-change tick", change, p50);
  row("stand-up tick", standup, p50);
  std::printf("(x: against the normal tick's cpu p50; normal cpu p99 %.1f us; falls %d, stand-ups seen %lld)\n",
              quantile(normal_cpu, 0.99), falls, stood);
  return stood == standups ? 0 : 1;
} catch (const std::exception& e) {
  std::cerr << "fault_ticks: " << e.what() << "\n";
  return 1;
}
