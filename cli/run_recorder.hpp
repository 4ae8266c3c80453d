// RunRecorder: what `regait evolve` writes to the genome archive (docs/archive.md). The
// run (kind evolve, its configuration, body condition and seed), every tournament's
// statistics, every genome that became the best with its evaluation, and at the end the
// top of the population, all through the batched writer so the evolution loop only
// queues rows. All calls from the evolution's main thread.
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>

#include "evolution/steady_state.hpp"
#include "models/robot_model.hpp"
#include "storage/archive.hpp"
#include "storage/batch_writer.hpp"

namespace regait::cli {


// A body condition as the archive keys it: the content hash and name of the model
// without any faults, and the canonical string of the faults it has.
struct BodyConditionKey {
  std::string model_hash;
  std::string model_name;
  std::string faults;
};
// `model` may be damaged (models::apply): its faults are part of its content hash, so
// the key hashes a copy without them.
BodyConditionKey body_condition_of(const models::RobotModel& model);

struct RecordedRun {
  std::string archive_path;
  bool create_directories = false;  // true for the default path, never for --archive
  BodyConditionKey body;
  std::string config_json;          // the run's configuration (config.json)
  std::uint64_t seed = 0;
  // Who made the run's evaluations (the archive's sim_version): "" is this simulator
  // (sim::sim_version()); trials on the robot name the robot ("robot-trials:sim").
  std::string evaluated_by;
};

class RunRecorder {
 public:
  // How many of the final population's best members finish() archives.
  static constexpr std::size_t kFinalTop = 20;

  // Opens the archive (read-write) and starts the run ('running'). Throws StorageError.
  explicit RunRecorder(const RecordedRun& run);
  // A run never finished (an exception ended the evolution) is ended 'crashed'.
  ~RunRecorder();
  RunRecorder(const RunRecorder&) = delete;
  RunRecorder& operator=(const RunRecorder&) = delete;

  std::int64_t run_id() const noexcept { return run_id_; }
  const std::string& path() const noexcept { return archive_.path(); }
  // s, wall time the calling thread spent in this recorder (opening, queueing, the last
  // writes): the archive's cost to the evolution loop, apart from the writer thread.
  double seconds_spent() const noexcept { return std::chrono::duration<double>(spent_).count(); }
  std::uint64_t rows_written() const noexcept { return rows_written_; }

  void record_best(const evolution::Champion& champion);
  void record_stats(const evolution::StatsRow& row);  // row.tournament is 1-based
  // Archives the top kFinalTop members, writes everything queued and ends the run
  // 'finished' or 'stopped' with its best genome.
  void finish(const evolution::SteadyStateTournament& run, bool stopped);
  // The same for a run of several populations (evolve --islands): their merged top.
  void finish(const std::vector<evolution::Member>& top, const std::optional<std::string>& best_hash, bool stopped);

  // The same for what is not a register-machine program (gait tables: regait
  // evolve-gait): `record` (origin_run set here) with its outcome on the run's body
  // condition; a statistics row (tournament 0-based); the end, naming the best.
  void record_genome(storage::GenomeRecord record, const evolution::Outcome& outcome);
  void record_stats(const storage::RunStatsRow& row);
  void end(bool stopped, const std::optional<std::string>& best_hash);

 private:
  // Queues `record` (origin_run set here) with its outcome on the run's body condition;
  // the callers time it.
  void queue(storage::GenomeRecord record, const evolution::Outcome& outcome);

  std::chrono::steady_clock::duration spent_{};  // first: the archive's opening counts
  storage::Archive archive_;
  std::int64_t body_condition_ = 0;
  std::string evaluated_by_;
  std::int64_t run_id_ = 0;
  std::unique_ptr<storage::BatchWriter> writer_;
  bool ended_ = false;
  std::uint64_t rows_written_ = 0;  // by finish()
};

}  // namespace regait::cli
