#include "cli/run_recorder.hpp"

#include <iostream>

#include "daemon/repertoire.hpp"
#include "sim/sim_version.hpp"

namespace regait::cli {


BodyConditionKey body_condition_of(const models::RobotModel& model) {
  return {models::intact_content_hash(model), model.name, model.faults.to_string()};
}

namespace {

// Adds the lifetime of the scope to a duration.
class ScopeTimer {
 public:
  explicit ScopeTimer(std::chrono::steady_clock::duration& total)
      : total_(total), start_(std::chrono::steady_clock::now()) {}
  ~ScopeTimer() { total_ += std::chrono::steady_clock::now() - start_; }
  ScopeTimer(const ScopeTimer&) = delete;
  ScopeTimer& operator=(const ScopeTimer&) = delete;

 private:
  std::chrono::steady_clock::duration& total_;
  std::chrono::steady_clock::time_point start_;
};

storage::Archive open_for_writing(const RecordedRun& run) {
  storage::Archive::Options options;
  options.create_directories = run.create_directories;
  return storage::Archive(run.archive_path, options);
}

}  // namespace

RunRecorder::RunRecorder(const RecordedRun& run)
    : archive_([&] {
        const ScopeTimer timer(spent_);
        return open_for_writing(run);
      }()) {
  const ScopeTimer timer(spent_);
  evaluated_by_ = run.evaluated_by.empty() ? std::string(sim::sim_version()) : run.evaluated_by;
  body_condition_ = archive_.ensure_body_condition(run.body.model_hash, run.body.model_name, run.body.faults);
  run_id_ = archive_.start_run(
      {storage::RunKind::evolve, run.config_json, body_condition_, run.seed});
  writer_ = std::make_unique<storage::BatchWriter>(archive_);
}

RunRecorder::~RunRecorder() {
  if (ended_) return;
  try {
    writer_->close();
    archive_.end_run(run_id_, storage::RunStatus::crashed);
  } catch (const std::exception& e) {
    std::cerr << "regait evolve: " << e.what() << "\n";
  }
}

void RunRecorder::queue(storage::GenomeRecord record, const evolution::Outcome& outcome) {
  record.origin_run = run_id_;
  writer_->add_evaluation(std::move(record), body_condition_, evaluated_by_, daemon::to_numbers(outcome));
}

void RunRecorder::record_best(const evolution::Champion& champion) {
  const ScopeTimer timer(spent_);
  queue(daemon::genome_record(champion.genome, champion.parents), champion.outcome);
}

void RunRecorder::record_genome(storage::GenomeRecord record, const evolution::Outcome& outcome) {
  const ScopeTimer timer(spent_);
  queue(std::move(record), outcome);
}

void RunRecorder::record_stats(const storage::RunStatsRow& row) {
  const ScopeTimer timer(spent_);
  writer_->add_stats(run_id_, row);
}

void RunRecorder::end(bool stopped, const std::optional<std::string>& best_hash) {
  const ScopeTimer timer(spent_);
  writer_->close();
  rows_written_ = writer_->rows_written();
  ended_ = true;
  archive_.end_run(run_id_, stopped ? storage::RunStatus::stopped : storage::RunStatus::finished, best_hash);
}

void RunRecorder::record_stats(const evolution::StatsRow& row) {
  storage::RunStatsRow stored;
  stored.tournament = static_cast<std::int64_t>(row.tournament) - 1;  // the archive's are 0-based
  stored.best_fitness = row.best_fitness;
  stored.tournament_best_fitness = row.tournament_best_fitness;
  stored.mean_length = row.mean_length;
  stored.best_distance_m = row.best_distance_m;
  stored.evaluations = static_cast<std::int64_t>(row.evaluations);
  record_stats(stored);
}

void RunRecorder::finish(const evolution::SteadyStateTournament& run, bool stopped) {
  std::optional<std::string> best;
  if (run.best()) best = evolution::content_hash(run.best()->genome);
  finish(run.population().top(kFinalTop), best, stopped);
}

void RunRecorder::finish(const std::vector<evolution::Member>& top, const std::optional<std::string>& best_hash,
                         bool stopped) {
  {
    const ScopeTimer timer(spent_);
    for (const evolution::Member& member : top) queue(daemon::genome_record(member.genome, member.parents), *member.outcome);
  }
  end(stopped, best_hash);
}

}  // namespace regait::cli
