// Simulation cost of the elvina model (issue 2, Benchmarks; figures in docs/performance.md).
//
//   BM_Tick_HeldStartPose            µs per control tick, start pose held (SimState::step only)
//   BM_Eval_HeldStartPose/rest:0|1   one full evaluation of the empty genome (holds the start
//                                    pose) with EvaluationConfig::stop_at_rest off (the
//                                    physics cost of 2500 + 125 settle ticks) and on
//   BM_Eval_RandomGenomes/rest:0|1   a fixed set of 32 random genomes (seed 2024, default
//                                    evolution config), each evaluated once; ticks actually
//                                    simulated are counted (falls end evaluations early)
//   BM_Eval_ShippedGait              one evaluation of the hand-made gait (walks all 2500 ticks)
//   BM_StepperTick/<setting>         µs per tick of the held start pose for each ODE stepper
//                                    setting (dantzig; quickstep 20/40/80 iterations) and
//                                    max_contacts 4/3/2, on modified copies of the model
//   BM_StepperRandom/<setting>       the same settings on 16 random genomes (stop_at_rest off)
//   BM_StepperDrift/<setting>        the drift test's four constant postures held 60 s after
//                                    a 1-s settle (as tests/sim/sim_state_test.cpp
//                                    ConstantPosturesDoNotDriftOverSixtySeconds): max torso
//                                    travel in mm and pass = every posture < 10 mm, upright
//   BM_ThreadSpeedup_HeldPose        evaluations/s on 1 and on 2 threads (WorkerPool), same
//                                    work, alternated in one run; counter speedup = ratio
//   BM_ThreadSpeedup_Tournament      the same through SteadyStateTournament (default config,
//                                    seed 1, 30 batches of 4 tournaments from a fresh population)
//
// Run a subset with --benchmark_filter=..., e.g. --benchmark_filter='BM_Eval|BM_Tick'.
#include <benchmark/benchmark.h>

#include <time.h>

#include <algorithm>
#include <cstdio>
#include <chrono>
#include <functional>
#include <initializer_list>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "evolution/config.hpp"
#include "evolution/controller.hpp"
#include "evolution/genome.hpp"
#include "evolution/program.hpp"
#include "evolution/rng.hpp"
#include "evolution/steady_state.hpp"
#include "evolution/variation.hpp"
#include "evolution/worker_pool.hpp"
#include "models/robot_model.hpp"
#include "sim/evaluation.hpp"
#include "sim/evaluation_config.hpp"
#include "sim/sim_state.hpp"

namespace {

using namespace regait;
using evolution::Genome;
using evolution::JointUnits;
using evolution::ServoTargets;
using ModelPtr = std::shared_ptr<const models::RobotModel>;

ModelPtr elvina() {
  static const ModelPtr model = models::load_model_file(std::string(REGAIT_SOURCE_DIR) + "/models/elvina.json");
  return model;
}

sim::EvaluationConfig config_with_rest(bool stop_at_rest) {
  sim::EvaluationConfig c = sim::evaluation_preset("default");
  c.stop_at_rest = stop_at_rest;
  return c;
}

ServoTargets start_targets(const models::RobotModel& m) {
  ServoTargets t{};
  for (int j = 0; j < sim::kJointCount; ++j) t[j] = evolution::to_servo_units(m.joints[j].start_units);
  return t;
}

const std::vector<Genome>& random_genomes(std::size_t count) {
  static std::vector<Genome> genomes;
  if (genomes.size() < count) {
    evolution::Rng rng(2024);
    const evolution::EvolutionConfig config = evolution::evolution_preset("default");
    genomes.clear();
    for (std::size_t i = 0; i < 32; ++i) genomes.push_back(evolution::random_genome(rng, config));
  }
  return genomes;
}

// Counts the control ticks run_evaluation's main loop simulates (one controller step each).
class CountingController final : public evolution::Controller {
 public:
  explicit CountingController(evolution::Controller& inner) : inner_(inner) {}
  void reset(const JointUnits& start) noexcept override { inner_.reset(start); }
  void step(const JointUnits& measured, ServoTargets& targets) noexcept override {
    ++ticks;
    inner_.step(measured, targets);
  }
  bool holds_posture() const noexcept override { return inner_.holds_posture(); }
  long ticks = 0;

 private:
  evolution::Controller& inner_;
};

struct Counted {
  evolution::Outcome outcome;
  long ticks = 0;  // physics ticks simulated
  bool rested = false;
};

// One evaluation as SimEvaluator::evaluate does it, counting the ticks simulated. A window
// run to its end is followed by settle_ticks of the fall test (counted in full; they end
// early only if the robot falls in them).
Counted evaluate_counted(const ModelPtr& model, const Genome& genome, const sim::EvaluationConfig& config) {
  evolution::VrmController vrm = sim::make_vrm_controller(genome, config, *model);
  CountingController counting(vrm);
  Counted c;
  c.outcome = sim::run_evaluation(model, counting, config).outcome;
  c.ticks = counting.ticks;
  c.rested = !c.outcome.fell && counting.ticks < config.ticks;
  if (counting.ticks == config.ticks) c.ticks += config.settle_ticks;
  return c;
}

void set_tick_counters(benchmark::State& state, double ticks, double evaluations) {
  state.counters["ticks_per_eval"] = ticks / std::max(evaluations, 1.0);
  state.counters["per_tick"] =
      benchmark::Counter(ticks, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  state.counters["evals_per_s"] = benchmark::Counter(evaluations, benchmark::Counter::kIsRate);
}

// ------------------------------------------------------------------- ticks

void hold_ticks(benchmark::State& state, const ModelPtr& model) {
  const ServoTargets targets = start_targets(*model);
  auto sim = std::make_unique<sim::SimState>(model);
  constexpr int kFreshWorldEvery = 2625;  // one evaluation's worth; creation cost included
  long ticks = 0;
  for (auto _ : state) {
    if (sim->tick() == kFreshWorldEvery) sim = std::make_unique<sim::SimState>(model);
    sim->step(targets);
    ++ticks;
  }
  if (sim->diverged()) state.SkipWithError("diverged");
  state.counters["per_tick"] =
      benchmark::Counter(ticks, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

void BM_Tick_HeldStartPose(benchmark::State& state) { hold_ticks(state, elvina()); }
BENCHMARK(BM_Tick_HeldStartPose)->Unit(benchmark::kMicrosecond);

// ------------------------------------------------------------- evaluations

void BM_Eval_HeldStartPose(benchmark::State& state) {
  const sim::EvaluationConfig config = config_with_rest(state.range(0) != 0);
  const Genome empty;  // holds the start pose
  double ticks = 0, evals = 0;
  for (auto _ : state) {
    const Counted c = evaluate_counted(elvina(), empty, config);
    if (c.outcome.fell) state.SkipWithError("the held start pose fell");
    ticks += c.ticks;
    ++evals;
  }
  set_tick_counters(state, ticks, evals);
}
BENCHMARK(BM_Eval_HeldStartPose)->ArgName("rest")->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

void BM_Eval_RandomGenomes(benchmark::State& state) {
  const sim::EvaluationConfig config = config_with_rest(state.range(0) != 0);
  const auto& genomes = random_genomes(32);
  double ticks = 0, evals = 0, fell = 0, rested = 0;
  std::size_t k = 0;
  for (auto _ : state) {
    const Counted c = evaluate_counted(elvina(), genomes[k++ % genomes.size()], config);
    ticks += c.ticks;
    fell += c.outcome.fell;
    rested += c.rested;
    ++evals;
  }
  set_tick_counters(state, ticks, evals);
  state.counters["fell_share"] = fell / evals;
  state.counters["rested_share"] = rested / evals;
}
BENCHMARK(BM_Eval_RandomGenomes)
    ->ArgName("rest")
    ->Arg(0)
    ->Arg(1)
    ->Iterations(32)  // each genome of the set once
    ->Unit(benchmark::kMillisecond);

// The shipped hand-made gait (models/gaits/elvina-static.gait): the cost of a robot
// that walks for the whole window (feet lifting and landing, no early stop).
void BM_Eval_ShippedGait(benchmark::State& state) {
  const evolution::GaitTable table =
      evolution::load_gait_file(std::string(REGAIT_SOURCE_DIR) + "/models/gaits/elvina-static.gait");
  const sim::EvaluationConfig config = config_with_rest(true);
  double ticks = 0, evals = 0;
  for (auto _ : state) {
    evolution::GaitController gait(table);
    CountingController counting(gait);
    const evolution::Outcome o = sim::run_evaluation(elvina(), counting, config).outcome;
    if (o.fell) state.SkipWithError("the shipped gait fell");
    ticks += counting.ticks + (counting.ticks == config.ticks ? config.settle_ticks : 0);
    ++evals;
  }
  set_tick_counters(state, ticks, evals);
}
BENCHMARK(BM_Eval_ShippedGait)->Unit(benchmark::kMillisecond);

// ---------------------------------------------------------- stepper settings

struct Setting {
  std::string name;
  models::StepperKind stepper;
  int iterations;
  int max_contacts;
};

std::vector<Setting> settings() {
  std::vector<Setting> out;
  for (int contacts : {4, 3, 2}) {
    out.push_back({"dantzig/contacts:" + std::to_string(contacts), models::StepperKind::dantzig, 20, contacts});
    for (int it : {20, 40, 80})
      out.push_back({"quickstep" + std::to_string(it) + "/contacts:" + std::to_string(contacts),
                     models::StepperKind::quickstep, it, contacts});
  }
  return out;
}

ModelPtr with_setting(const Setting& s) {
  auto m = std::make_shared<models::RobotModel>(*elvina());  // a plain struct: copy and edit
  m->world.stepper = s.stepper;
  m->world.quickstep_iterations = s.iterations;
  m->world.max_contacts = s.max_contacts;
  return m;
}

ServoTargets posture(const models::RobotModel& m, std::initializer_list<std::pair<const char*, int>> changes) {
  ServoTargets t = start_targets(m);
  for (const auto& [name, units] : changes) t[m.joint_index(name)] = static_cast<std::uint8_t>(units);
  return t;
}

// The four postures of ConstantPosturesDoNotDriftOverSixtySeconds, copied.
std::vector<ServoTargets> drift_postures(const models::RobotModel& m) {
  return {
      posture(m, {}),
      posture(m, {{"hip_roll_l", 80}, {"ankle_roll_l", 176}, {"hip_roll_r", 80}, {"ankle_roll_r", 176}}),
      posture(m, {{"hip_pitch_l", 87}, {"knee_l", 145}, {"ankle_pitch_l", 87},
                  {"hip_pitch_r", 87}, {"knee_r", 145}, {"ankle_pitch_r", 87}}),
      posture(m, {{"hip_pitch_l", 100}, {"ankle_pitch_l", 124}, {"hip_roll_l", 140}, {"ankle_roll_l", 116},
                  {"hip_roll_r", 116}, {"ankle_roll_r", 140}, {"shoulder_l", 255}, {"shoulder_r", 0}}),
  };
}

void BM_StepperDrift(benchmark::State& state, const Setting& setting) {
  const ModelPtr model = with_setting(setting);
  double worst_mm = 0;
  bool upright = true;
  long ticks = 0;
  for (auto _ : state) {
    for (const ServoTargets& p : drift_postures(*model)) {
      sim::SimState s(model);
      for (int t = 0; t < 125; ++t) s.step(p);  // settle into the posture, as the test does
      const Eigen::Vector3d settled = s.body_position(model->torso_body);
      for (int t = 0; t < 7500; ++t) s.step(p);
      ticks += 7625;
      upright = upright && !s.diverged() && s.head_position().z() > 0.2;
      worst_mm = std::max(worst_mm, 1000 * (s.body_position(model->torso_body) - settled).head<2>().norm());
    }
  }
  state.counters["max_drift_mm"] = worst_mm;
  state.counters["upright"] = upright;
  state.counters["pass"] = upright && worst_mm < 10.0;
  state.counters["per_tick"] =
      benchmark::Counter(ticks, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

void BM_StepperRandom(benchmark::State& state, const Setting& setting) {
  const ModelPtr model = with_setting(setting);
  const sim::EvaluationConfig config = config_with_rest(false);
  const auto& genomes = random_genomes(16);
  double ticks = 0, evals = 0;
  std::size_t k = 0;
  for (auto _ : state) {
    ticks += evaluate_counted(model, genomes[k++ % 16], config).ticks;
    ++evals;
  }
  set_tick_counters(state, ticks, evals);
}

void register_stepper_benchmarks() {
  for (const Setting& s : settings()) {
    benchmark::RegisterBenchmark(("BM_StepperTick/" + s.name).c_str(),
                                 [s](benchmark::State& st) { hold_ticks(st, with_setting(s)); })
        ->Unit(benchmark::kMicrosecond);
    benchmark::RegisterBenchmark(("BM_StepperRandom/" + s.name).c_str(),
                                 [s](benchmark::State& st) { BM_StepperRandom(st, s); })
        ->Iterations(16)
        ->Unit(benchmark::kMillisecond);
    benchmark::RegisterBenchmark(("BM_StepperDrift/" + s.name).c_str(),
                                 [s](benchmark::State& st) { BM_StepperDrift(st, s); })
        ->Iterations(1)
        ->Unit(benchmark::kSecond);
  }
}

// --------------------------------------------------------- thread speed-up

struct Timing {
  double wall_s = 0;
  double cpu_s = 0;  // process CPU time, all threads
};

double process_cpu_seconds() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

Timing time_of(const std::function<void()>& work) {
  const double c0 = process_cpu_seconds();
  const auto t0 = std::chrono::steady_clock::now();
  work();
  Timing t;
  t.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  t.cpu_s = process_cpu_seconds() - c0;
  return t;
}

// Rounds of (1 thread, 2 threads) on the same work (`evaluations` evaluations), alternated
// so that noise hits both. Counters: the medians' evaluations/s and their ratio (speedup,
// what the machine gave); cores_2t = CPU seconds per wall second of the 2-thread runs (2
// when nobody else competes for the cores); cpu_efficiency = CPU time per evaluation on 1
// thread over that on 2 (1 = no cost from running in parallel), so 2 x cpu_efficiency is
// the speed-up two free cores would give.
void report_speedup(benchmark::State& state, const std::function<Timing(int threads)>& run,
                    double evaluations) {
  std::vector<Timing> one, two;
  for (auto _ : state) {
    for (int round = 0; round < 3; ++round) {
      one.push_back(run(1));
      two.push_back(run(2));
    }
  }
  auto median = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
  };
  std::vector<double> w1, w2, c1, c2, cores, ratios;
  for (std::size_t i = 0; i < one.size(); ++i) {
    w1.push_back(one[i].wall_s);
    w2.push_back(two[i].wall_s);
    c1.push_back(one[i].cpu_s);
    c2.push_back(two[i].cpu_s);
    cores.push_back(two[i].cpu_s / two[i].wall_s);
    ratios.push_back(one[i].wall_s / two[i].wall_s);
  }
  state.counters["evals_per_s_1t"] = evaluations / median(w1);
  state.counters["evals_per_s_2t"] = evaluations / median(w2);
  state.counters["speedup"] = median(w1) / median(w2);
  state.counters["speedup_min"] = *std::min_element(ratios.begin(), ratios.end());
  state.counters["speedup_max"] = *std::max_element(ratios.begin(), ratios.end());
  state.counters["cores_2t"] = median(cores);
  state.counters["cpu_efficiency"] = median(c1) / median(c2);
  state.counters["load_avg_1min"] = [] {
    double load = 0;
    if (FILE* f = std::fopen("/proc/loadavg", "r")) {
      if (std::fscanf(f, "%lf", &load) != 1) load = 0;
      std::fclose(f);
    }
    return load;
  }();
}

void BM_ThreadSpeedup_HeldPose(benchmark::State& state) {
  const sim::EvaluationConfig config = config_with_rest(false);
  constexpr std::size_t kEvals = 8;
  report_speedup(
      state,
      [&](int threads) {
        evolution::WorkerPool pool(threads);
        // each thread's ODE data is set up outside the timed part
        pool.run(static_cast<std::size_t>(threads), [&](std::size_t) { sim::SimState warm(elvina()); });
        return time_of([&] {
          pool.run(kEvals, [&](std::size_t) { evaluate_counted(elvina(), Genome(), config); });
        });
      },
      kEvals);
}
BENCHMARK(BM_ThreadSpeedup_HeldPose)->Iterations(1)->UseRealTime()->Unit(benchmark::kSecond);

// Through the real algorithm: SteadyStateTournament with the default configuration,
// seed 1, 30 batches of 4 tournaments; the evaluations are identical for any thread count.
void BM_ThreadSpeedup_Tournament(benchmark::State& state) {
  constexpr int kBatches = 30;
  const sim::SimEvaluator evaluator(elvina(), sim::evaluation_preset("default"));
  const evolution::EvolutionConfig config = evolution::evolution_preset("default");
  double evaluations = 0;
  {
    evolution::SteadyStateTournament probe(config, evaluator, 1, 1);
    for (int batch = 0; batch < kBatches; ++batch) probe.step();
    evaluations = static_cast<double>(probe.evaluations());
  }
  report_speedup(
      state,
      [&](int threads) {
        evolution::SteadyStateTournament run(config, evaluator, 1, threads);
        return time_of([&] {
          for (int batch = 0; batch < kBatches; ++batch) run.step();
        });
      },
      evaluations);
  state.counters["evaluations"] = evaluations;
}
BENCHMARK(BM_ThreadSpeedup_Tournament)->Iterations(1)->UseRealTime()->Unit(benchmark::kSecond);

}  // namespace

int main(int argc, char** argv) {
  register_stepper_benchmarks();
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
