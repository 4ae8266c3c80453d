// Archive benchmarks (issue 4): genomes + evaluations written per second in batches, the
// cost of one BatchWriter append as the evolution loop sees it, and the latency of
// "best N for a body condition" with 1,000,000 evaluations stored (target < 1 ms).
//
// The 1M-evaluation archive is built once per process in a temporary directory
// (250,000 genomes x 4 body conditions) and reused by every iteration.
#include <benchmark/benchmark.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>
#include <unistd.h>

#include "storage/archive.hpp"
#include "storage/batch_writer.hpp"

namespace {

using namespace regait::storage;

constexpr const char* kSim = "bench-sim";

std::string hash_of(long long i, unsigned salt) {
  char buffer[65];
  std::snprintf(buffer, sizeof buffer, "%08x%016llx%08x%016llx%016llx", salt,
                static_cast<unsigned long long>(i) * 0x9e3779b97f4a7c15ULL, salt ^ 0xabcdefu,
                static_cast<unsigned long long>(i), static_cast<unsigned long long>(i) ^ 0x5555ULL);
  return std::string(buffer, 64);
}

// A typical genome: ~20 instructions (Table 2's initial length).
GenomeRecord genome_of(long long i, unsigned salt) {
  GenomeRecord genome;
  genome.hash = hash_of(i, salt);
  genome.length = 20;
  for (int k = 0; k < genome.length; ++k) {
    genome.text += std::to_string((i + k) % 24) + ", " + std::to_string((i * 7 + k) % 24) + ", " +
                   std::to_string(1 + (i + k) % 5) + ", " + std::to_string(12 + k % 12) + ",\n";
  }
  return genome;
}

EvaluationNumbers numbers_of(long long i) {
  EvaluationNumbers n;
  // Spread over the ranking columns so the index order is not the insertion order.
  n.fitness = static_cast<double>((i * 2654435761LL) % 1000003) / 1000.0;
  n.distance_m = static_cast<double>((i * 40503LL) % 100003) / 10000.0;
  n.survived_ticks = 2500;
  n.steps = 10;
  return n;
}

class TempDir {
 public:
  TempDir() {
    std::string pattern = (std::filesystem::temp_directory_path() / "regait-bench-XXXXXX").string();
    if (::mkdtemp(pattern.data()) == nullptr) std::abort();
    path_ = pattern;
  }
  ~TempDir() {
    std::error_code ignored;
    std::filesystem::remove_all(path_, ignored);
  }
  std::string file(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

TempDir& temp_dir() {
  static TempDir dir;
  return dir;
}

// --- insertion ---------------------------------------------------------------------

void BM_WriteBatch(benchmark::State& state) {
  const int batch_size = static_cast<int>(state.range(0));
  Archive archive(temp_dir().file("insert-" + std::to_string(batch_size) + ".db"));
  const auto condition = archive.ensure_body_condition("model", "elvina", "");
  long long next = 0;
  for (auto _ : state) {
    state.PauseTiming();
    Batch batch;
    for (int k = 0; k < batch_size; ++k, ++next) {
      batch.genomes.push_back(genome_of(next, 1));
      batch.evaluations.push_back({batch.genomes.back().hash, condition, kSim, numbers_of(next)});
    }
    state.ResumeTiming();
    archive.write_batch(batch);
  }
  // One item = one genome and its evaluation.
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()) * batch_size);
}
BENCHMARK(BM_WriteBatch)->Arg(1)->Arg(64)->Arg(512)->Unit(benchmark::kMicrosecond);

// The evolution loop's cost per archived evaluation (genome + evaluation + stats row),
// background writes included in the wall time by close().
void BM_BatchWriterAppend(benchmark::State& state) {
  Archive archive(temp_dir().file("writer.db"));
  const auto condition = archive.ensure_body_condition("model", "elvina", "");
  const auto run = archive.start_run({RunKind::evolve, "{}", condition, 1});
  std::vector<GenomeRecord> genomes;
  constexpr long long kPrepared = 200000;
  for (long long i = 0; i < kPrepared; ++i) genomes.push_back(genome_of(i, 2));
  long long next = 0;
  {
    BatchWriter writer(archive);
    for (auto _ : state) {
      if (next == kPrepared) {
        state.SkipWithError("more iterations than prepared genomes");
        break;
      }
      writer.add_evaluation(genomes[static_cast<std::size_t>(next)], condition, kSim, numbers_of(next));
      writer.add_stats(run, {next, 1.0, 1.0, 20.0, 0.1, 4 * next});
      ++next;
    }
    const auto start = std::chrono::steady_clock::now();
    writer.close();
    state.counters["close_ms"] = std::chrono::duration<double, std::milli>(
                                     std::chrono::steady_clock::now() - start).count();
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()));
}
BENCHMARK(BM_BatchWriterAppend)->Iterations(100000)->Unit(benchmark::kMicrosecond);

// --- best N with 1,000,000 evaluations -----------------------------------------------

constexpr long long kGenomes = 250000;
constexpr int kConditions = 4;

struct Million {
  std::unique_ptr<Archive> archive;
  std::int64_t condition = 0;
  double build_seconds = 0.0;
};

Million& million() {
  static Million m = [] {
    Million built;
    const auto start = std::chrono::steady_clock::now();
    built.archive = std::make_unique<Archive>(temp_dir().file("million.db"));
    std::int64_t conditions[kConditions];
    const char* faults[kConditions] = {"", "knee_l:locked@120", "ankle_r:weak@0.4",
                                       "knee_l:locked@120;ankle_r:weak@0.4"};
    for (int c = 0; c < kConditions; ++c) {
      conditions[c] = built.archive->ensure_body_condition("model", "elvina", faults[c]);
    }
    constexpr long long kChunk = 5000;
    for (long long first = 0; first < kGenomes; first += kChunk) {
      Batch batch;
      for (long long i = first; i < first + kChunk; ++i) {
        batch.genomes.push_back(genome_of(i, 3));
        for (int c = 0; c < kConditions; ++c) {
          batch.evaluations.push_back({batch.genomes.back().hash, conditions[c], kSim,
                                       numbers_of(i * kConditions + c)});
        }
      }
      built.archive->write_batch(batch);
    }
    built.condition = conditions[0];
    built.build_seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    const auto counts = built.archive->counts();
    std::fprintf(stderr, "archive_bench: built %lld evaluations of %lld genomes in %.1f s\n",
                 static_cast<long long>(counts.evaluations), static_cast<long long>(counts.genomes),
                 built.build_seconds);
    return built;
  }();
  return m;
}

void BM_BestOfMillion(benchmark::State& state) {
  Million& m = million();
  BestQuery query;
  query.body_condition_id = m.condition;
  query.by = state.range(0) == 0 ? RankBy::fitness : RankBy::distance;
  query.limit = static_cast<int>(state.range(1));
  if (state.range(2) != 0) query.sim_version = kSim;  // else: every version, merged
  std::size_t rows = 0;
  for (auto _ : state) {
    auto best = m.archive->best(query);
    rows = best.size();
    benchmark::DoNotOptimize(best.data());
  }
  state.counters["rows"] = static_cast<double>(rows);
  state.SetLabel(std::string(query.by == RankBy::fitness ? "by fitness" : "by distance") +
                 (query.sim_version ? ", one sim version" : ", all sim versions"));
}
// Args: (0 fitness | 1 distance, N, one sim version?)
BENCHMARK(BM_BestOfMillion)
    ->Args({0, 10, 1})
    ->Args({1, 10, 1})
    ->Args({0, 10, 0})
    ->Args({0, 100, 1})
    ->Unit(benchmark::kMicrosecond);

void BM_GenomeByPrefixOfMillion(benchmark::State& state) {
  Million& m = million();
  long long i = 0;
  for (auto _ : state) {
    const std::string prefix = hash_of((i++ * 7919) % kGenomes, 3).substr(0, 24);
    benchmark::DoNotOptimize(m.archive->genome(prefix).id);
  }
}
BENCHMARK(BM_GenomeByPrefixOfMillion)->Unit(benchmark::kMicrosecond);

void BM_NearestConditionOfMillion(benchmark::State& state) {
  Million& m = million();
  for (auto _ : state) {
    auto near = m.archive->nearest_body_conditions("model", "knee_l:locked@110", 3);
    benchmark::DoNotOptimize(near.data());
  }
}
BENCHMARK(BM_NearestConditionOfMillion)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
