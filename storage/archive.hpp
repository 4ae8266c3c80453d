// Archive: the SQLite genome archive (docs/archive.md). Every genome, its lineage, its
// outcome on each body condition, the runs that made it, their statistics, the
// deployments and fault events of the daemon.
//
// Storage knows nothing of evolution/ or models/: it takes plain values (hashes as hex
// text, genomes in the paper's comma form, canonical FaultSet strings).
//
// One Archive per process. It may be used from several threads (it serialises them),
// but never across fork(): a child that inherited an Archive gets StorageError (kind
// forked) from every call and must open its own. Every error is a StorageError whose
// message names the file and the cause.
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "storage/error.hpp"

namespace regait::storage {

// $XDG_DATA_HOME/regait/archive.db if XDG_DATA_HOME is set and not empty, else
// $HOME/.local/share/regait/archive.db if HOME is set and not empty, else ./regait.db.
std::string default_archive_path();

// --- values written -------------------------------------------------------------------

// What a genome row holds: a register-machine program (the paper's LGP controller) or a
// gait table (its section 2 controller, docs/gait-format.md).
enum class GenomeKind { lgp, gait };
const char* to_string(GenomeKind kind) noexcept;  // "lgp", "gait"
std::optional<GenomeKind> genome_kind_from_string(std::string_view text) noexcept;

struct GenomeRecord {
  std::string hash;  // content hash: lowercase hex SHA-256 of `text`, 64 characters
  // lgp: the paper's form, one "src1, src2, op, dst," line per instruction;
  // gait: the gait table's text, one "ticks: u0 .. u11" line per posture
  std::string text;
  int length = 0;    // instructions (lgp) or postures (gait); must equal the lines of `text`
  std::optional<std::string> parent1;  // content hashes; none for a first-generation genome
  std::optional<std::string> parent2;
  std::optional<std::int64_t> origin_run;  // the run that produced it
  GenomeKind kind = GenomeKind::lgp;
};

// The numbers of one evaluation (evolution::Outcome, field for field).
struct EvaluationNumbers {
  double fitness = 0.0;      // higher is better (the run's fitness function)
  double distance_m = 0.0;   // m, forward (-y) displacement of the torso
  double lateral_m = 0.0;    // m, |x| drift of the torso
  double heading_deg = 0.0;  // degrees, signed change of heading
  int survived_ticks = 0;    // control ticks before the fall (or all of them)
  bool fell = false;
  int steps = 0;             // foot lift-offs followed by touch-downs
  double slip_m = 0.0;       // m, horizontal travel of feet in contact
  double energy_j = 0.0;     // J, mechanical work of the servos
  bool diverged = false;     // numerical blow-up, scored as a failed evaluation

  friend bool operator==(const EvaluationNumbers&, const EvaluationNumbers&) = default;
};

struct EvaluationRecord {
  std::string genome_hash;
  std::int64_t body_condition_id = 0;
  std::string sim_version;  // fitness is only comparable within one simulator version
  EvaluationNumbers numbers;
};

enum class RunKind { evolve, recover, online };
enum class RunStatus { running, finished, stopped, crashed };
const char* to_string(RunKind kind) noexcept;
const char* to_string(RunStatus status) noexcept;

struct NewRun {
  RunKind kind = RunKind::evolve;
  std::string config_json = "{}";  // the run's configuration; must be valid JSON
  std::optional<std::int64_t> body_condition_id;
  std::uint64_t seed = 0;  // stored as the same 64 bits in a signed INTEGER column
};

// One row of the per-tournament series (Fig. 4a, 4b, 5 of the paper).
struct RunStatsRow {
  std::int64_t tournament = 0;           // 0-based
  double best_fitness = 0.0;             // best of the population so far
  double tournament_best_fitness = 0.0;  // best of this tournament's four
  double mean_length = 0.0;              // instructions, population mean
  double best_distance_m = 0.0;          // m, distance of the best genome
  std::int64_t evaluations = 0;          // evaluations done so far in the run

  friend bool operator==(const RunStatsRow&, const RunStatsRow&) = default;
};

// An evaluation on a body condition named by its values (created if new), for writes
// that bring their own conditions (a repertoire file's import).
struct ConditionEvaluation {
  std::string model_hash;  // of the intact model
  std::string model_name;
  std::string faults;      // canonical FaultSet string; "" = intact
  std::string genome_hash;
  std::string sim_version;
  EvaluationNumbers numbers;
};

// Rows the BatchWriter collects and writes in one transaction.
struct Batch {
  std::vector<GenomeRecord> genomes;
  std::vector<EvaluationRecord> evaluations;
  std::vector<std::pair<std::int64_t, RunStatsRow>> stats;  // (run id, row)
  bool empty() const noexcept { return genomes.empty() && evaluations.empty() && stats.empty(); }
  std::size_t rows() const noexcept { return genomes.size() + evaluations.size() + stats.size(); }
};

struct NewDeployment {
  std::string genome_hash;
  std::string reason;  // "fault knee_l:locked@120: best archived genome", ...
  std::optional<std::int64_t> body_condition_id;
  std::optional<double> fitness_before;  // of the controller replaced, on this condition
  std::optional<double> fitness_after;   // of the genome deployed
  std::optional<std::string> at;         // ISO 8601 UTC; now if empty
};

struct NewFaultEvent {
  std::string joint_or_sensor;
  std::string kind;                         // locked, limp, weak, offset, drift, sensor_dead, sensor_noise
  std::string params_json = "{}";           // the fault's parameters, in its kind's units
  std::string source = "detected";          // detected or injected
  std::optional<double> confidence;         // 0..1, for detected faults
  std::optional<std::string> evidence_json; // what the detector saw
  std::optional<std::string> at;            // ISO 8601 UTC; now if empty
};

// --- values read ----------------------------------------------------------------------

struct StoredGenome {
  std::int64_t id = 0;
  std::string hash;
  std::string text;
  int length = 0;
  std::optional<std::string> parent1;
  std::optional<std::string> parent2;
  std::optional<std::int64_t> origin_run;
  std::string created_at;  // ISO 8601 UTC
  GenomeKind kind = GenomeKind::lgp;
};

struct BodyCondition {
  std::int64_t id = 0;
  std::string model_hash;
  std::string model_name;
  std::string faults;  // canonical FaultSet string; "" = intact
};

struct StoredEvaluation {
  std::int64_t id = 0;
  std::string genome_hash;
  BodyCondition body_condition;
  std::string sim_version;
  EvaluationNumbers numbers;
  std::string evaluated_at;  // ISO 8601 UTC
};

enum class RankBy { fitness, distance };

struct BestQuery {
  std::int64_t body_condition_id = 0;
  RankBy by = RankBy::fitness;
  int limit = 10;                          // 1..10000
  std::optional<std::string> sim_version;  // none: every simulator version, merged
  GenomeKind kind = GenomeKind::lgp;       // programs and gait tables are ranked apart
};

struct RankedGenome {
  StoredGenome genome;
  StoredEvaluation evaluation;  // the evaluation it was ranked by
};

struct LineageEntry {
  std::string hash;
  int depth = 1;                      // 1 = parent, 2 = grandparent, ... (shortest path)
  std::optional<StoredGenome> genome; // none: the ancestor was never archived
};

struct Lineage {
  std::vector<LineageEntry> ancestors;  // breadth-first, each hash once
  bool truncated = false;               // stopped at the bound
};

struct GenomeDetail {
  StoredGenome genome;
  std::vector<StoredEvaluation> evaluations;  // by body condition id, then sim_version
  Lineage lineage;
};

struct Run {
  std::int64_t id = 0;
  RunKind kind = RunKind::evolve;
  std::string config_json;
  std::optional<std::int64_t> body_condition_id;
  std::uint64_t seed = 0;
  RunStatus status = RunStatus::running;
  std::string started_at;
  std::optional<std::string> ended_at;
  std::optional<std::string> best_genome_hash;
  std::optional<std::int64_t> pid;
};

struct Deployment {
  std::int64_t id = 0;
  std::string genome_hash;
  std::string at;
  std::string reason;
  std::optional<std::int64_t> body_condition_id;
  std::optional<double> fitness_before;
  std::optional<double> fitness_after;
};

struct FaultEvent {
  std::int64_t id = 0;
  std::string joint_or_sensor;
  std::string kind;
  std::string params_json;
  std::string source;
  std::optional<double> confidence;
  std::optional<std::string> evidence_json;
  std::string at;
  std::optional<std::string> cleared_at;
};

struct NearCondition {
  BodyCondition condition;
  bool exact = false;
  bool same_targets = false;
  int shared_targets = 0;  // faulty joints / sensors in common
  int shared_kinds = 0;    // (joint, kind) pairs in common
  int extra_faults = 0;    // faults on joints the wanted condition does not have
  double param_distance = 0.0;
};

struct ArchiveCounts {
  std::int64_t genomes = 0, body_conditions = 0, evaluations = 0, runs = 0, run_stats = 0,
               deployments = 0, fault_events = 0;
};

struct ImportSummary {
  int files = 0;
  int genomes_added = 0;        // new genomes (already archived ones are skipped)
  int evaluations_written = 0;  // inserted or updated
};

// --- the archive ----------------------------------------------------------------------

class Archive {
 public:
  enum class Mode { read_write, read_only };

  struct Options {
    Mode mode = Mode::read_write;
    // Per connection: how long SQLite itself waits for a lock.
    std::chrono::milliseconds busy_timeout{5000};
    // Per transaction: how long BEGIN IMMEDIATE / COMMIT are retried before a busy error.
    std::chrono::milliseconds busy_deadline{60000};
    bool create_directories = false;  // read_write: mkdir -p the parent (mode 0700)
    bool quick_check = false;         // run PRAGMA quick_check at open (O(size))
    std::string vfs;                  // SQLite VFS name; empty = the default
  };

  // Opens (read_write: creates and migrates) the archive at `path`. In read_write
  // mode, runs left 'running' by processes that no longer exist are marked 'crashed'.
  explicit Archive(const std::string& path);
  Archive(const std::string& path, Options options);
  ~Archive();
  Archive(Archive&&) noexcept;
  Archive& operator=(Archive&&) noexcept;

  const std::string& path() const noexcept;
  int schema_version() const;
  // How many runs this open marked 'crashed'.
  int crashed_runs_marked() const;

  // --- body conditions
  // The id of (model_hash, faults), inserted if new. `faults` must parse as a
  // canonical FaultSet string ("" = intact).
  std::int64_t ensure_body_condition(const std::string& model_hash, const std::string& model_name,
                                     const std::string& faults);
  std::optional<BodyCondition> find_body_condition(const std::string& model_hash,
                                                   const std::string& faults) const;
  BodyCondition body_condition(std::int64_t id) const;
  // Body conditions of `model_hash` with at least one evaluation, nearest to
  // `faults` first (fault_key.hpp gives the ranking), at most `limit`.
  std::vector<NearCondition> nearest_body_conditions(const std::string& model_hash,
                                                     const std::string& faults,
                                                     int limit = 5) const;

  // --- genomes and evaluations
  // Inserts the genome if its hash is new (idempotent); returns its row id. A hash
  // already archived with another text is refused (invalid_input).
  std::int64_t put_genome(const GenomeRecord& genome);
  // Inserts or replaces the evaluation of (genome, body condition, sim_version).
  void put_evaluation(const EvaluationRecord& evaluation);
  // Writes a whole batch in one transaction: genomes, then evaluations, then stats.
  void write_batch(const Batch& batch);
  // Genomes, then the body conditions of `evaluations` (created if new) and the
  // evaluations, in one transaction: all or nothing. Idempotent like import_files (a
  // known genome is skipped, an evaluation rewritten only if a number differs); every row
  // is checked before anything is written. files = 0 in the summary.
  ImportSummary write_condition_evaluations(std::span<const GenomeRecord> genomes,
                                            std::span<const ConditionEvaluation> evaluations);

  // `id`: the full content hash or a unique prefix of at least 8 hex characters.
  // Throws not_found ("genome 'abcd1234': no genome matches") or ambiguous
  // ("genome 'abcd1234': ambiguous, matches 3 genomes").
  StoredGenome genome(std::string_view id) const;
  std::vector<StoredEvaluation> evaluations(std::string_view genome_id) const;
  // Ancestors breadth-first back to genomes without parents, at most `max_ancestors`.
  Lineage lineage(std::string_view genome_id, int max_ancestors = 1000) const;
  // Genome, evaluations and lineage from one snapshot.
  GenomeDetail genome_detail(std::string_view genome_id, int max_ancestors = 1000) const;
  // Top `limit` for a body condition, best first; ties by genome id (oldest first).
  std::vector<RankedGenome> best(const BestQuery& query) const;

  // --- runs
  // Starts a run with status 'running', recording this process (pid and start marker).
  std::int64_t start_run(const NewRun& run);
  // Ends a running run: status finished, stopped or crashed; optionally its best genome
  // (which must be archived). Ending a run that is not running is refused.
  void end_run(std::int64_t run_id, RunStatus status,
               const std::optional<std::string>& best_genome_hash = std::nullopt);
  void set_run_best(std::int64_t run_id, const std::string& best_genome_hash);
  void put_run_stats(std::int64_t run_id, std::span<const RunStatsRow> rows);
  Run run(std::int64_t run_id) const;
  std::vector<Run> runs(int limit = 100) const;  // newest first
  std::vector<RunStatsRow> run_stats(std::int64_t run_id) const;  // by tournament
  bool has_run(std::int64_t run_id) const;
  bool has_body_condition(std::int64_t id) const;

  // --- daemon records
  std::int64_t record_deployment(const NewDeployment& deployment);
  std::vector<Deployment> deployments(int limit = 100) const;  // newest first
  std::int64_t record_fault_event(const NewFaultEvent& event);
  // Marks an active fault event cleared (at `at`, or now).
  void clear_fault_event(std::int64_t id, const std::optional<std::string>& at = std::nullopt);
  std::vector<FaultEvent> fault_events(bool active_only = false, int limit = 100) const;

  // --- export / import (JSON, docs/archive.md)
  // Writes the genome, its evaluations and its archived ancestors to `out_path`
  // (atomically: a temporary file renamed into place).
  void export_genome(std::string_view genome_id, const std::string& out_path) const;
  // Validates every file first; a malformed one is refused with its name and the
  // reason and nothing is imported. Then imports all in one transaction. Importing
  // the same file again changes nothing.
  ImportSummary import_files(std::span<const std::string> paths);

  // --- maintenance
  ArchiveCounts counts() const;  // one snapshot
  // PRAGMA integrity_check (full = true) or quick_check: "ok" or the problems found.
  std::string check(bool full = true) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace regait::storage
