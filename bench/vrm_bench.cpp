// VRM interpreter cost: ns per execution of a 30-instruction program (issue 2, Benchmarks).
//
//   BM_Vrm30_OneProgram     one fixed random valid genome (seed 1), run over and over
//   BM_Vrm30_RotatingSet    64 random 30-instruction genomes taken in turn, so that the
//                           branch predictor cannot learn one program's op sequence
//   BM_VrmControllerTick    VrmController::step, one control tick of the default controller
//                           (clock and mirror: two program runs per transition of 16 ticks,
//                           + interpolation + rounding each tick)
#include <benchmark/benchmark.h>

#include <memory>
#include <vector>

#include "evolution/controller.hpp"
#include "evolution/genome.hpp"
#include "evolution/program.hpp"
#include "evolution/rng.hpp"
#include "evolution/variation.hpp"

namespace {

using namespace regait::evolution;

constexpr int kLength = 30;
constexpr std::uint64_t kSeed = 1;

Genome random_program(Rng& rng, int length) {
  std::vector<Instruction> code;
  for (int i = 0; i < length; ++i) code.push_back(random_instruction(rng));
  return Genome(std::move(code));  // validates: the genome is a valid one
}

// What the controller loads before a run: r0..r11 the state, r12..r23 a copy of it.
Registers start_registers() {
  Registers regs{};
  for (int j = 0; j < kIoRegisterCount; ++j) {
    regs[j] = 100.0 + 5.0 * j;
    regs[kFirstWorkRegister + j] = regs[j];
  }
  return regs;
}

void BM_Vrm30_OneProgram(benchmark::State& state) {
  Rng rng(kSeed);
  const Program program(random_program(rng, kLength));
  const Registers start = start_registers();
  Registers regs = start;
  for (auto _ : state) {
    regs = start;  // as on every controller run; 24 doubles
    program.run(regs);
    benchmark::DoNotOptimize(regs);
    benchmark::ClobberMemory();
  }
  state.counters["instructions"] = kLength;
  state.counters["per_instruction"] =
      benchmark::Counter(static_cast<double>(state.iterations()) * kLength,
                         benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_Vrm30_OneProgram);

void BM_Vrm30_RotatingSet(benchmark::State& state) {
  Rng rng(kSeed);
  std::vector<Program> programs;
  for (int i = 0; i < 64; ++i) programs.emplace_back(random_program(rng, kLength));
  const Registers start = start_registers();
  Registers regs = start;
  std::size_t k = 0;
  for (auto _ : state) {
    regs = start;
    programs[k].run(regs);
    k = (k + 1) & 63;
    benchmark::DoNotOptimize(regs);
    benchmark::ClobberMemory();
  }
  state.counters["instructions"] = kLength;
}
BENCHMARK(BM_Vrm30_RotatingSet);

void BM_VrmControllerTick(benchmark::State& state) {
  Rng rng(kSeed);
  auto program = std::make_shared<const Program>(random_program(rng, kLength));
  // the default controller (clock, mirror: two program runs per transition), 16-tick transitions
  VrmSettings settings;
  settings.transition_ticks = 16;
  VrmController controller(program, settings);
  JointUnits start{};
  start.fill(128.0);
  controller.reset(start);
  const JointUnits measured = start;
  ServoTargets targets{};
  for (auto _ : state) {
    controller.step(measured, targets);
    benchmark::DoNotOptimize(targets);
  }
}
BENCHMARK(BM_VrmControllerTick);

}  // namespace

BENCHMARK_MAIN();
