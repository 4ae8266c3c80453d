// One recovery's evolution (docs/daemon.md, "Recovery"): a `regait evolve --json-events`
// child process on the damaged model and its line protocol, within a wall-time budget.
//   - each attempt runs in DIR-<attempt>/ with its seed genomes and run configuration
//     written there, at `nice`, in its own process group;
//   - its stdout JSON lines: {"event":"best",...} -> the genome then in best.genome is an
//     improvement for the supervisor to weigh; {"event":"finished",...} is logged;
//     its stderr (the progress line every second: it is alive) at debug level;
//   - an attempt that exits non-zero, is killed, or is silent on both pipes for
//     hang_timeout_s is restarted after a back-off (restart_backoff_s, doubling, at most
//     60 s) with the rest of the budget and fresh seeds, up to max_restarts; then it has
//     crashed. An attempt that exits 0, or a budget spent, has finished.
// What to do with an improvement is the supervisor's (RecoveryPolicy); this is the process.
// One thread (the supervisor's).
#pragma once

#include <sys/types.h>

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "daemon/child_process.hpp"
#include "evolution/genome.hpp"
#include "models/fault_set.hpp"
#include "sim/evaluation_config.hpp"

namespace regait::daemon {

struct EvolutionChildSettings {
  std::string regait_binary;       // the program to run as `regait evolve`
  int nice = 19;
  int threads = 1;
  int population = 0;              // 0: the preset's
  double seed_variants = 0.0;      // evolution.seed_variants of the child
  std::uint64_t seed = 1;          // --seed of attempt 0 (attempt k: seed + k)
  int max_restarts = 5;
  double restart_backoff_s = 1.0;
  double hang_timeout_s = 60.0;
  double budget_minutes = 10.0;    // wall minutes over every attempt
};

struct EvolutionTask {
  std::string dir;                  // attempt k writes to dir + "-" + k
  models::FaultSet condition;       // the body it evolves on
  sim::EvaluationConfig evaluation;
  std::string archive_path;         // the child records its run there
  // The seed genomes of each attempt, asked anew at every start (the archive has learnt
  // from the attempts before); duplicates are dropped.
  std::function<std::vector<evolution::Genome>()> seeds;
};

class EvolutionChild {
 public:
  enum class State { running, waiting_to_restart, finished, crashed };

  // What one poll() saw.
  struct Report {
    std::vector<evolution::Genome> improvements;  // in the order reported
    int starts = 0;     // attempts started (restarts included)
    int restarts = 0;   // attempts started after a failure
    int failures = 0;   // attempts that crashed or hung
  };

  // Starts attempt 0 (or is finished at once with no budget), counted in `report`. Never
  // throws for a child that cannot start: that attempt is retried like a failed one.
  EvolutionChild(EvolutionChildSettings settings, EvolutionTask task, Report& report);
  ~EvolutionChild();  // stop(0)
  EvolutionChild(const EvolutionChild&) = delete;
  EvolutionChild& operator=(const EvolutionChild&) = delete;

  // Waits at most timeout_ms for the child's output, or for `wake_fd` (if >= 0) to be
  // readable (left for its owner to read), then handles what came: lines, an exit, a hang,
  // a due restart.
  void poll(int timeout_ms, int wake_fd, Report& report);
  // SIGTERM, SIGKILL after grace_ms; logs recovery.child_stopped. The state is then
  // finished (or crashed, if it had). Idempotent.
  void stop(int grace_ms);

  State state() const noexcept { return state_; }
  bool done() const noexcept { return state_ == State::finished || state_ == State::crashed; }
  std::optional<pid_t> pid() const noexcept;
  int attempt() const noexcept { return attempt_; }

 private:
  using Clock = std::chrono::steady_clock;
  void start(Report& report);
  void handle_line(const std::string& line, Report& report);
  void ended(int wait_status, bool hung, Report& report);

  EvolutionChildSettings settings_;
  EvolutionTask task_;
  std::unique_ptr<ChildProcess> process_;
  State state_ = State::running;
  int attempt_ = 0;
  std::string attempt_dir_;
  Clock::time_point started_, last_output_, restart_at_;
};

}  // namespace regait::daemon
