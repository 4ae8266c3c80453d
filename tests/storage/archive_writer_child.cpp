// A real writer process for the crash and concurrency tests (no mocks): it writes an
// archive through the library until it is killed or done.
//
//   archive_writer_child crash  DB         transactions of k (genome, evaluation, stats)
//                                          triples, k = 1, 2, 3, 4, 1, ..., until killed
//                                          (exit 3 if not killed within a minute)
//   archive_writer_child evolve DB N ROWS  an evolution run of N tournaments through a
//                                          BatchWriter of ROWS rows, then 'finished';
//                                          half way it flushes, prints "half" and waits
//                                          (at most a minute) for the file DB.go, so a
//                                          reader can look at a run being written
//
// Prints "run <id>" once the run is recorded (crash mode: then "writing" once the first
// transaction is committed). Exit 0 when done, 2 on any error (so a
// SQLITE_BUSY that escaped the library fails the test).
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <random>
#include <string>
#include <thread>

#include "storage/archive.hpp"
#include "storage/batch_writer.hpp"
#include "storage_test_util.hpp"

using namespace regait::storage;
using regait::storage::testing::genome_of;
using regait::storage::testing::numbers_of;

namespace {

GenomeRecord genome_for(std::int64_t run, long long i) {
  GenomeRecord genome = genome_of(i, 2 + static_cast<int>(i % 5), static_cast<unsigned>(run));
  genome.origin_run = run;
  return genome;
}

int crash_loop(const std::string& path) {
  Archive archive(path);
  const auto condition = archive.ensure_body_condition("model", "elvina", "");
  const auto run = archive.start_run({RunKind::evolve, R"({"mode":"crash"})", condition, 7});
  std::printf("run %lld\n", static_cast<long long>(run));
  std::fflush(stdout);
  long long i = 0;
  // The test kills it within 25 ms of "writing"; should nobody (its guard kills it, and it
  // dies with the test, PR_SET_PDEATHSIG), it gives up after a minute rather than write forever.
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::minutes(1);
  for (int transaction = 0; std::chrono::steady_clock::now() < give_up; ++transaction) {
    Batch batch;
    const int triples = 1 + transaction % 4;
    for (int k = 0; k < triples; ++k, ++i) {
      // The shared counter i: genome i, evaluation with fitness i, stats of tournament i.
      batch.genomes.push_back(genome_for(run, i));
      batch.evaluations.push_back({batch.genomes.back().hash, condition, "sim",
                                   numbers_of(static_cast<double>(i), 0.0)});
      batch.stats.emplace_back(run, RunStatsRow{i, static_cast<double>(i), 0.0, 3.0, 0.0, i});
    }
    archive.write_batch(batch);
    if (transaction == 0) {
      std::printf("writing\n");  // the first transaction is committed
      std::fflush(stdout);
    }
  }
  std::fprintf(stderr, "archive_writer_child: crash: not killed within a minute\n");
  return 3;
}

int evolve(const std::string& path, long long tournaments, std::size_t rows) {
  Archive archive(path);
  const auto condition = archive.ensure_body_condition("model", "elvina", "");
  const auto run = archive.start_run({RunKind::evolve, R"({"mode":"evolve"})", condition, 11});
  std::printf("run %lld\n", static_cast<long long>(run));
  std::fflush(stdout);
  std::mt19937_64 random(static_cast<std::uint64_t>(run));
  BatchWriter writer(archive, {rows, std::chrono::milliseconds(20)});
  double best = 0.0;
  for (long long t = 0; t < tournaments; ++t) {
    if (t == tournaments / 2) {
      writer.flush();
      std::printf("half\n");
      std::fflush(stdout);
      const auto give_up = std::chrono::steady_clock::now() + std::chrono::minutes(1);
      while (!std::filesystem::exists(path + ".go") && std::chrono::steady_clock::now() < give_up) {
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
      }
    }
    best = std::max(best, std::uniform_real_distribution<double>(0.0, 10.0)(random));
    writer.add_evaluation(genome_for(run, t), condition, "sim", numbers_of(best, best / 10));
    writer.add_stats(run, {t, best, best, 3.0, best / 10, 4 * (t + 1)});
  }
  writer.close();
  archive.end_run(run, RunStatus::finished);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    if (argc == 3 && std::strcmp(argv[1], "crash") == 0) return crash_loop(argv[2]);
    if (argc == 5 && std::strcmp(argv[1], "evolve") == 0) {
      return evolve(argv[2], std::atoll(argv[3]), static_cast<std::size_t>(std::atoll(argv[4])));
    }
    std::fprintf(stderr, "usage: %s crash DB | evolve DB TOURNAMENTS ROWS\n", argv[0]);
    return 64;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "archive_writer_child: %s\n", e.what());
    return 2;
  }
}
