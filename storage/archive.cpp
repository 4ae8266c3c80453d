#include "storage/archive.hpp"

#include <sqlite3.h>

#include <algorithm>
#include <bit>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <unordered_set>
#include <sys/stat.h>
#include <unistd.h>

#include "storage/archive_impl.hpp"
#include "storage/fault_key.hpp"
#include "storage/process_marker.hpp"
#include "storage/schema.hpp"

namespace regait::storage {

const char* to_string(StorageError::Kind kind) noexcept {
  using Kind = StorageError::Kind;
  switch (kind) {
    case Kind::not_a_database: return "not_a_database";
    case Kind::corrupt: return "corrupt";
    case Kind::newer_schema: return "newer_schema";
    case Kind::old_schema: return "old_schema";
    case Kind::read_only: return "read_only";
    case Kind::cannot_open: return "cannot_open";
    case Kind::disk_full: return "disk_full";
    case Kind::busy: return "busy";
    case Kind::io: return "io";
    case Kind::not_found: return "not_found";
    case Kind::ambiguous: return "ambiguous";
    case Kind::invalid_input: return "invalid_input";
    case Kind::forked: return "forked";
    case Kind::internal: return "internal";
  }
  return "internal";
}

const char* to_string(GenomeKind kind) noexcept { return kind == GenomeKind::gait ? "gait" : "lgp"; }

std::optional<GenomeKind> genome_kind_from_string(std::string_view text) noexcept {
  if (text == "lgp") return GenomeKind::lgp;
  if (text == "gait") return GenomeKind::gait;
  return std::nullopt;
}

const char* to_string(RunKind kind) noexcept {
  switch (kind) {
    case RunKind::evolve: return "evolve";
    case RunKind::recover: return "recover";
    case RunKind::online: return "online";
  }
  return "evolve";
}

const char* to_string(RunStatus status) noexcept {
  switch (status) {
    case RunStatus::running: return "running";
    case RunStatus::finished: return "finished";
    case RunStatus::stopped: return "stopped";
    case RunStatus::crashed: return "crashed";
  }
  return "running";
}

std::string default_archive_path() {
  const char* xdg = std::getenv("XDG_DATA_HOME");
  if (xdg != nullptr && *xdg != '\0') return std::string(xdg) + "/regait/archive.db";
  const char* home = std::getenv("HOME");
  if (home != nullptr && *home != '\0') return std::string(home) + "/.local/share/regait/archive.db";
  return "./regait.db";
}

namespace {

using detail::Connection;
using detail::Statement;
using Kind = StorageError::Kind;

constexpr std::size_t kMaxTextBytes = 1 << 20;  // genome text, JSON fields: 1 MiB
constexpr std::size_t kMaxNameBytes = 256;      // model hash / name, sim version, targets
constexpr int kMaxLimit = 10000;                // rows a listing returns

std::string prefix(const std::string& path) { return "archive '" + path + "': "; }

RunKind parse_run_kind(const std::string& path, const std::string& text) {
  if (text == "evolve") return RunKind::evolve;
  if (text == "recover") return RunKind::recover;
  if (text == "online") return RunKind::online;
  throw StorageError(Kind::corrupt, prefix(path) + "run kind '" + text + "' is unknown");
}

RunStatus parse_run_status(const std::string& path, const std::string& text) {
  if (text == "running") return RunStatus::running;
  if (text == "finished") return RunStatus::finished;
  if (text == "stopped") return RunStatus::stopped;
  if (text == "crashed") return RunStatus::crashed;
  throw StorageError(Kind::corrupt, prefix(path) + "run status '" + text + "' is unknown");
}

void check_limit(const std::string& path, int limit, const char* what) {
  if (limit < 1 || limit > kMaxLimit) {
    throw StorageError(Kind::invalid_input, prefix(path) + what + " must be 1.." +
                                                std::to_string(kMaxLimit) + ", not " +
                                                std::to_string(limit));
  }
}

// "src1, src2, op, dst," with optional spaces and optional final comma.
bool is_instruction_line(std::string_view line) {
  int numbers = 0;
  std::size_t i = 0;
  auto skip_spaces = [&] {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t' || line[i] == '\r')) ++i;
  };
  while (numbers < 4) {
    skip_spaces();
    const std::size_t start = i;
    while (i < line.size() && line[i] >= '0' && line[i] <= '9' && i - start < 4) ++i;
    if (i == start) return false;
    ++numbers;
    skip_spaces();
    if (i < line.size() && line[i] == ',') {
      ++i;
    } else if (numbers < 4) {
      return false;
    }
  }
  skip_spaces();
  return i == line.size();
}

// "ticks: u0 ... u11": an integer, a colon, 12 numbers (a gait table's posture).
bool is_posture_line(std::string_view line) {
  const std::size_t colon = line.find(':');
  if (colon == std::string_view::npos || colon == 0) return false;
  for (std::size_t i = 0; i < colon; ++i) {
    if (!(line[i] >= '0' && line[i] <= '9') && line[i] != ' ') return false;
  }
  int numbers = 0;
  std::size_t i = colon + 1;
  while (i < line.size()) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t' || line[i] == '\r')) ++i;
    const std::size_t start = i;
    while (i < line.size() && std::string_view("0123456789.eE+-").find(line[i]) != std::string_view::npos) ++i;
    if (i == start) return i == line.size() && numbers == 12;
    ++numbers;
  }
  return numbers == 12;
}

bool is_blank(std::string_view line) {
  return std::all_of(line.begin(), line.end(),
                     [](char c) { return c == ' ' || c == '\t' || c == '\r'; });
}

// The genome columns, in the order read_genome expects.
#define REGAIT_GENOME_COLUMNS "g.id, g.hash, g.text, g.length, g.parent1, g.parent2, g.origin_run, g.created_at, g.kind"
constexpr int kGenomeColumnCount = 9;

StoredGenome read_genome(const Statement& row, int first) {
  StoredGenome genome;
  genome.id = row.integer(first);
  genome.hash = row.text(first + 1);
  genome.text = row.text(first + 2);
  genome.length = static_cast<int>(row.integer(first + 3));
  genome.parent1 = row.optional_text(first + 4);
  genome.parent2 = row.optional_text(first + 5);
  genome.origin_run = row.optional_integer(first + 6);
  genome.created_at = row.text(first + 7);
  genome.kind = genome_kind_from_string(row.text(first + 8)).value_or(GenomeKind::lgp);  // CHECKed
  return genome;
}

#define REGAIT_NUMBER_COLUMNS                                                           \
  "e.fitness, e.distance_m, e.lateral_m, e.heading_deg, e.survived_ticks, e.fell, e.steps, " \
  "e.slip_m, e.energy_j, e.diverged"

EvaluationNumbers read_numbers(const Statement& row, int first) {
  EvaluationNumbers n;
  n.fitness = row.real(first);
  n.distance_m = row.real(first + 1);
  n.lateral_m = row.real(first + 2);
  n.heading_deg = row.real(first + 3);
  n.survived_ticks = static_cast<int>(row.integer(first + 4));
  n.fell = row.integer(first + 5) != 0;
  n.steps = static_cast<int>(row.integer(first + 6));
  n.slip_m = row.real(first + 7);
  n.energy_j = row.real(first + 8);
  n.diverged = row.integer(first + 9) != 0;
  return n;
}

BodyCondition condition_by_id(Connection& connection, std::int64_t id) {
  auto row = connection.statement(
      "SELECT id, model_hash, model_name, faults FROM body_conditions WHERE id = ?1");
  row.bind(1, id);
  if (!row.step()) {
    throw StorageError(Kind::not_found,
                       prefix(connection.path()) + "no body condition " + std::to_string(id));
  }
  return BodyCondition{row.integer(0), row.text(1), row.text(2), row.text(3)};
}

Run read_run(const std::string& path, const Statement& row) {
  Run run;
  run.id = row.integer(0);
  run.kind = parse_run_kind(path, row.text(1));
  run.config_json = row.text(2);
  run.body_condition_id = row.optional_integer(3);
  run.seed = std::bit_cast<std::uint64_t>(row.integer(4));
  run.status = parse_run_status(path, row.text(5));
  run.started_at = row.text(6);
  run.ended_at = row.optional_text(7);
  run.best_genome_hash = row.optional_text(8);
  run.pid = row.optional_integer(9);
  return run;
}

#define REGAIT_RUN_SELECT                                                                   \
  "SELECT r.id, r.kind, r.config, r.body_condition_id, r.seed, r.status, r.started_at, "     \
  "r.ended_at, g.hash, r.pid FROM runs r LEFT JOIN genomes g ON g.id = r.best_genome_id "

bool run_exists(Connection& connection, std::int64_t run_id) {
  auto row = connection.statement("SELECT 1 FROM runs WHERE id = ?1");
  row.bind(1, run_id);
  return row.step();
}

std::int64_t genome_id_by_hash(Connection& connection, const std::string& hash) {
  auto row = connection.statement("SELECT id FROM genomes WHERE hash = ?1");
  row.bind(1, hash);
  if (!row.step()) {
    throw StorageError(Kind::not_found,
                       prefix(connection.path()) + "genome '" + hash + "' is not archived");
  }
  return row.integer(0);
}

void insert_stats(Connection& connection, std::int64_t run_id, const RunStatsRow& row) {
  auto insert = connection.statement(
      "INSERT INTO run_stats (run_id, tournament, best_fitness, tournament_best_fitness, "
      "mean_length, best_distance_m, evaluations) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7) "
      "ON CONFLICT (run_id, tournament) DO UPDATE SET best_fitness = excluded.best_fitness, "
      "tournament_best_fitness = excluded.tournament_best_fitness, "
      "mean_length = excluded.mean_length, best_distance_m = excluded.best_distance_m, "
      "evaluations = excluded.evaluations");
  insert.bind(1, run_id).bind(2, row.tournament).bind(3, row.best_fitness);
  insert.bind(4, row.tournament_best_fitness).bind(5, row.mean_length);
  insert.bind(6, row.best_distance_m).bind(7, row.evaluations);
  insert.run();
}

void check_json(Connection& connection, const std::string& json, const char* what) {
  if (json.size() > kMaxTextBytes) {
    throw StorageError(Kind::invalid_input, prefix(connection.path()) + what + " is over 1 MiB");
  }
  auto row = connection.statement("SELECT json_valid(?1)");
  row.bind(1, json);
  if (!row.step() || row.integer(0) != 1) {
    throw StorageError(Kind::invalid_input, prefix(connection.path()) + what + " is not valid JSON");
  }
}

void check_time(Connection& connection, const std::optional<std::string>& at, const char* what) {
  if (!at) return;
  auto row = connection.statement("SELECT julianday(?1) IS NOT NULL");
  row.bind(1, *at);
  if (at->size() > 64 || !row.step() || row.integer(0) != 1) {
    throw StorageError(Kind::invalid_input, prefix(connection.path()) + what + " '" + *at +
                                                "' is not an ISO 8601 time");
  }
}

// Marks 'crashed' the runs whose recorded process is gone.
int mark_crashed_runs(Connection& connection) {
  return connection.write_transaction("marking runs of dead processes crashed", [&] {
    std::vector<std::int64_t> dead;
    {
      auto row = connection.statement(
          "SELECT id, pid, process_start FROM runs WHERE status = 'running'");
      while (row.step()) {
        if (row.is_null(1)) continue;  // no process recorded: nothing to judge by
        const auto pid = static_cast<pid_t>(row.integer(1));
        if (!process_may_be_alive(pid, row.optional_text(2))) dead.push_back(row.integer(0));
      }
    }
    for (const std::int64_t id : dead) {
      auto update = connection.statement(
          "UPDATE runs SET status = 'crashed', ended_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now') "
          "WHERE id = ?1 AND status = 'running'");
      update.bind(1, id);
      update.run();
    }
    return static_cast<int>(dead.size());
  });
}

// mkdir -p of the parent of `path`, new directories mode 0700.
void create_parent_directories(const std::string& path) {
  const auto slash = path.rfind('/');
  if (slash == std::string::npos || slash == 0) return;
  const std::string parent = path.substr(0, slash);
  for (std::size_t at = 1; at <= parent.size(); ++at) {
    if (at != parent.size() && parent[at] != '/') continue;
    const std::string part = parent.substr(0, at);
    if (::mkdir(part.c_str(), 0700) != 0 && errno != EEXIST) {
      throw StorageError(Kind::cannot_open, prefix(path) + "cannot create directory '" + part +
                                                "': " + std::strerror(errno));
    }
  }
}

}  // namespace

// --- checks and row helpers (archive_impl.hpp) ---------------------------------------

namespace detail {

bool is_content_hash(std::string_view text) noexcept {
  return text.size() == 64 && std::all_of(text.begin(), text.end(), [](char c) {
           return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'f');
         });
}

void check_genome_record(const std::string& path, const GenomeRecord& genome) {
  const std::string who = prefix(path) + "genome '" + genome.hash + "': ";
  if (!is_content_hash(genome.hash)) {
    throw StorageError(Kind::invalid_input,
                       prefix(path) + "genome hash '" + genome.hash +
                           "' is not 64 lowercase hex characters (SHA-256)");
  }
  for (const auto* parent : {&genome.parent1, &genome.parent2}) {
    if (*parent && !is_content_hash(**parent)) {
      throw StorageError(Kind::invalid_input,
                         who + "parent hash '" + **parent + "' is not 64 lowercase hex characters");
    }
  }
  if (genome.origin_run && *genome.origin_run <= 0) {
    throw StorageError(Kind::invalid_input, who + "origin run id must be > 0");
  }
  if (genome.text.size() > kMaxTextBytes) {
    throw StorageError(Kind::invalid_input, who + "text is over 1 MiB");
  }
  int lines = 0;
  std::size_t start = 0;
  while (start <= genome.text.size()) {
    const std::size_t end = std::min(genome.text.find('\n', start), genome.text.size());
    const std::string_view line = std::string_view(genome.text).substr(start, end - start);
    if (!is_blank(line)) {
      const bool gait = genome.kind == GenomeKind::gait;
      if (!(gait ? is_posture_line(line) : is_instruction_line(line))) {
        throw StorageError(Kind::invalid_input,
                           who + "text line " + std::to_string(lines + 1) + " '" + std::string(line) +
                               "' is not " + (gait ? "\"ticks: u0 .. u11\"" : "\"src1, src2, op, dst,\""));
      }
      ++lines;
    }
    start = end + 1;
  }
  if (lines != genome.length) {
    throw StorageError(Kind::invalid_input, who + "length " + std::to_string(genome.length) +
                                                " but the text has " + std::to_string(lines) +
                                                (genome.kind == GenomeKind::gait ? " postures" : " instructions"));
  }
}

void check_numbers(const std::string& path, const EvaluationNumbers& n) {
  const bool finite = std::isfinite(n.fitness) && std::isfinite(n.distance_m) &&
                      std::isfinite(n.lateral_m) && std::isfinite(n.heading_deg) &&
                      std::isfinite(n.slip_m) && std::isfinite(n.energy_j);
  if (!finite || n.survived_ticks < 0 || n.steps < 0 || n.slip_m < 0 || n.energy_j < 0) {
    throw StorageError(Kind::invalid_input,
                       prefix(path) + "evaluation numbers must be finite, with survived ticks, "
                       "steps, slip and energy >= 0");
  }
}

void check_stats_row(const std::string& path, std::int64_t run_id, const RunStatsRow& row) {
  if (run_id <= 0 || row.tournament < 0 || row.evaluations < 0 || !std::isfinite(row.best_fitness) ||
      !std::isfinite(row.tournament_best_fitness) || !std::isfinite(row.mean_length) ||
      row.mean_length < 0 || !std::isfinite(row.best_distance_m)) {
    throw StorageError(Kind::invalid_input,
                       prefix(path) + "run " + std::to_string(run_id) + " statistics of tournament " +
                           std::to_string(row.tournament) +
                           ": need run id > 0, tournament >= 0, evaluations >= 0, mean length >= 0 "
                           "and finite numbers");
  }
}

void check_sim_version(const std::string& path, std::string_view sim_version) {
  if (sim_version.empty() || sim_version.size() > kMaxNameBytes) {
    throw StorageError(Kind::invalid_input,
                       prefix(path) + "simulator version must be 1..256 characters");
  }
}

void check_body_condition_values(const std::string& path, const std::string& model_hash,
                                 const std::string& model_name, const std::string& faults) {
  if (model_hash.empty() || model_hash.size() > kMaxNameBytes || model_name.size() > kMaxNameBytes) {
    throw StorageError(Kind::invalid_input,
                       prefix(path) + "model hash must be 1..256 characters, model name at most 256");
  }
  if (faults.size() > kMaxTextBytes) {
    throw StorageError(Kind::invalid_input, prefix(path) + "fault set string is over 1 MiB");
  }
  try {
    parse_fault_key(faults);
  } catch (const StorageError& e) {
    throw StorageError(Kind::invalid_input, prefix(path) + e.what());
  }
}

std::optional<StoredGenome> genome_by_hash(Connection& connection, std::string_view hash) {
  auto row = connection.statement("SELECT " REGAIT_GENOME_COLUMNS " FROM genomes g WHERE g.hash = ?1");
  row.bind(1, hash);
  if (!row.step()) return std::nullopt;
  return read_genome(row, 0);
}

StoredGenome resolve_genome(Connection& connection, std::string_view id) {
  std::string wanted(id);
  std::transform(wanted.begin(), wanted.end(), wanted.begin(),
                 [](char c) { return c >= 'A' && c <= 'F' ? static_cast<char>(c - 'A' + 'a') : c; });
  const bool hex = std::all_of(wanted.begin(), wanted.end(), [](char c) {
    return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'f');
  });
  const std::string who = "genome '" + std::string(id) + "': ";
  if (!hex || wanted.size() < 8 || wanted.size() > 64) {
    throw StorageError(Kind::invalid_input,
                       prefix(connection.path()) + who +
                           "an id is the content hash or a prefix of it of at least 8 hex "
                           "characters");
  }
  // Every hash starting with `wanted` lies in [wanted, wanted with its last digit + 1):
  // hashes hold only 0-9a-f, all below the incremented character.
  std::string upper = wanted;
  upper.back() = static_cast<char>(upper.back() + 1);
  auto count = connection.statement("SELECT count(*) FROM genomes WHERE hash >= ?1 AND hash < ?2");
  count.bind(1, wanted).bind(2, upper);
  const std::int64_t matches = count.step() ? count.integer(0) : 0;
  if (matches == 0) {
    throw StorageError(Kind::not_found, prefix(connection.path()) + who + "no genome matches");
  }
  if (matches > 1) {
    throw StorageError(Kind::ambiguous, prefix(connection.path()) + who + "ambiguous, matches " +
                                            std::to_string(matches) + " genomes");
  }
  auto row = connection.statement(
      "SELECT " REGAIT_GENOME_COLUMNS " FROM genomes g WHERE g.hash >= ?1 AND g.hash < ?2");
  row.bind(1, wanted).bind(2, upper);
  if (!row.step()) {
    throw StorageError(Kind::not_found, prefix(connection.path()) + who + "no genome matches");
  }
  return read_genome(row, 0);
}

std::vector<StoredEvaluation> evaluations_of(Connection& connection, std::int64_t genome_id) {
  auto row = connection.statement(
      "SELECT e.id, g.hash, b.id, b.model_hash, b.model_name, b.faults, e.sim_version, "
      REGAIT_NUMBER_COLUMNS ", e.evaluated_at FROM evaluations e "
      "JOIN genomes g ON g.id = e.genome_id JOIN body_conditions b ON b.id = e.body_condition_id "
      "WHERE e.genome_id = ?1 ORDER BY e.body_condition_id, e.sim_version");
  row.bind(1, genome_id);
  std::vector<StoredEvaluation> result;
  while (row.step()) {
    StoredEvaluation e;
    e.id = row.integer(0);
    e.genome_hash = row.text(1);
    e.body_condition = BodyCondition{row.integer(2), row.text(3), row.text(4), row.text(5)};
    e.sim_version = row.text(6);
    e.numbers = read_numbers(row, 7);
    e.evaluated_at = row.text(17);
    result.push_back(std::move(e));
  }
  return result;
}

Lineage lineage_of(Connection& connection, const StoredGenome& genome, int max_ancestors) {
  if (max_ancestors < 0 || max_ancestors > 1'000'000) {
    throw StorageError(Kind::invalid_input,
                       prefix(connection.path()) + "max_ancestors must be 0..1000000");
  }
  Lineage lineage;
  std::unordered_set<std::string> seen{genome.hash};
  std::deque<std::pair<std::string, int>> queue;  // (hash, depth)
  auto enqueue_parents = [&](const StoredGenome& child, int depth) {
    for (const auto* parent : {&child.parent1, &child.parent2}) {
      if (*parent && seen.insert(**parent).second) queue.emplace_back(**parent, depth);
    }
  };
  enqueue_parents(genome, 1);
  while (!queue.empty() && static_cast<int>(lineage.ancestors.size()) < max_ancestors) {
    auto [hash, depth] = std::move(queue.front());
    queue.pop_front();
    LineageEntry entry{hash, depth, genome_by_hash(connection, hash)};
    if (entry.genome) enqueue_parents(*entry.genome, depth + 1);
    lineage.ancestors.push_back(std::move(entry));
  }
  lineage.truncated = !queue.empty();
  return lineage;
}

std::pair<std::int64_t, bool> insert_genome(Connection& connection, const GenomeRecord& genome,
                                            const std::optional<std::string>& created_at) {
  {
    auto existing = connection.statement("SELECT id, text FROM genomes WHERE hash = ?1");
    existing.bind(1, genome.hash);
    if (existing.step()) {
      if (existing.text(1) != genome.text) {
        throw StorageError(Kind::invalid_input,
                           prefix(connection.path()) + "genome '" + genome.hash +
                               "' is archived with another text: same hash, different "
                               "instructions");
      }
      return {existing.integer(0), false};
    }
  }
  auto insert = connection.statement(
      "INSERT INTO genomes (hash, text, length, parent1, parent2, origin_run, created_at, kind) "
      "VALUES (?1, ?2, ?3, ?4, ?5, ?6, coalesce(?7, strftime('%Y-%m-%dT%H:%M:%fZ', 'now')), ?8)");
  insert.bind(1, genome.hash).bind(2, genome.text).bind(3, genome.length);
  insert.bind(4, genome.parent1).bind(5, genome.parent2).bind(6, genome.origin_run);
  insert.bind(7, created_at).bind(8, to_string(genome.kind));
  insert.run();
  return {sqlite3_last_insert_rowid(connection.handle()), true};
}

bool upsert_evaluation(Connection& connection, const EvaluationRecord& evaluation,
                       const std::optional<std::string>& evaluated_at) {
  // Rewrites a row only when a number changed, so a repeated import changes nothing.
  auto upsert = connection.statement(
      "INSERT INTO evaluations (genome_id, body_condition_id, sim_version, fitness, distance_m, "
      "lateral_m, heading_deg, survived_ticks, fell, steps, slip_m, energy_j, diverged, "
      "evaluated_at) VALUES ((SELECT id FROM genomes WHERE hash = ?1), ?2, ?3, ?4, ?5, ?6, ?7, "
      "?8, ?9, ?10, ?11, ?12, ?13, coalesce(?14, strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))) "
      "ON CONFLICT (genome_id, body_condition_id, sim_version) DO UPDATE SET "
      "fitness = excluded.fitness, distance_m = excluded.distance_m, "
      "lateral_m = excluded.lateral_m, heading_deg = excluded.heading_deg, "
      "survived_ticks = excluded.survived_ticks, fell = excluded.fell, steps = excluded.steps, "
      "slip_m = excluded.slip_m, energy_j = excluded.energy_j, diverged = excluded.diverged, "
      "evaluated_at = excluded.evaluated_at "
      "WHERE (fitness, distance_m, lateral_m, heading_deg, survived_ticks, fell, steps, slip_m, "
      "energy_j, diverged) IS NOT (excluded.fitness, excluded.distance_m, excluded.lateral_m, "
      "excluded.heading_deg, excluded.survived_ticks, excluded.fell, excluded.steps, "
      "excluded.slip_m, excluded.energy_j, excluded.diverged)");
  const EvaluationNumbers& n = evaluation.numbers;
  upsert.bind(1, evaluation.genome_hash).bind(2, evaluation.body_condition_id);
  upsert.bind(3, evaluation.sim_version).bind(4, n.fitness).bind(5, n.distance_m);
  upsert.bind(6, n.lateral_m).bind(7, n.heading_deg).bind(8, n.survived_ticks);
  upsert.bind(9, n.fell ? 1 : 0).bind(10, n.steps).bind(11, n.slip_m).bind(12, n.energy_j);
  upsert.bind(13, n.diverged ? 1 : 0).bind(14, evaluated_at);
  upsert.run();
  return sqlite3_changes(connection.handle()) > 0;
}

std::int64_t ensure_condition(Connection& connection, const std::string& model_hash,
                              const std::string& model_name, const std::string& faults) {
  {
    auto found = connection.statement(
        "SELECT id FROM body_conditions WHERE model_hash = ?1 AND faults = ?2");
    found.bind(1, model_hash).bind(2, faults);
    if (found.step()) return found.integer(0);
  }
  auto insert = connection.statement(
      "INSERT INTO body_conditions (model_hash, model_name, faults) VALUES (?1, ?2, ?3)");
  insert.bind(1, model_hash).bind(2, model_name).bind(3, faults);
  insert.run();
  return sqlite3_last_insert_rowid(connection.handle());
}

}  // namespace detail

// --- Impl ------------------------------------------------------------------------------

void Archive::Impl::check_process() const {
  const pid_t now = ::getpid();
  if (now != owner_pid) {
    throw StorageError(Kind::forked,
                       prefix(path) + "opened by process " + std::to_string(owner_pid) +
                           ", used in process " + std::to_string(now) +
                           " (a fork() child): a connection is never carried across fork(); "
                           "open a new Archive in the child");
  }
}

void Archive::Impl::refuse_read_only(std::string_view context) const {
  throw StorageError(Kind::read_only, prefix(path) + "opened read-only, cannot write (while " +
                                          std::string(context) + ")");
}

void Archive::Impl::invalid(const std::string& what) const {
  throw StorageError(Kind::invalid_input, prefix(path) + what);
}

// --- Archive: opening ----------------------------------------------------------------

Archive::Archive(const std::string& path) : Archive(path, Options{}) {}

Archive::Archive(const std::string& path, Options options) : impl_(std::make_unique<Impl>()) {
  impl_->path = path;
  impl_->options = options;
  impl_->owner_pid = ::getpid();
  const bool writing = options.mode == Mode::read_write;
  if (writing && options.create_directories) create_parent_directories(path);
  impl_->connection = std::make_unique<detail::Connection>(
      path, writing ? detail::OpenMode::read_write : detail::OpenMode::read_only, options.vfs,
      options.busy_timeout, options.busy_deadline);
  detail::Connection& connection = *impl_->connection;
  if (options.quick_check) {
    const std::string result = check(false);
    if (result != "ok") {
      throw StorageError(Kind::corrupt, prefix(path) + "the database file is corrupted: " +
                                            "quick_check reports: " + result.substr(0, 500));
    }
  }
  if (writing) {
    impl_->schema_version = detail::migrate(connection, archive_migrations()).to_version;
    impl_->crashed_runs_marked = mark_crashed_runs(connection);
  } else {
    impl_->schema_version = detail::check_schema_for_reading(connection, archive_migrations());
  }
}

Archive::~Archive() {
  // In a fork() child the connection belongs to the parent: closing it here could
  // checkpoint or unlink under the parent's feet, so it is deliberately leaked.
  if (impl_ && ::getpid() != impl_->owner_pid) (void)impl_->connection.release();
}

Archive::Archive(Archive&&) noexcept = default;
Archive& Archive::operator=(Archive&& other) noexcept {
  if (this != &other) {
    if (impl_ && ::getpid() != impl_->owner_pid) (void)impl_->connection.release();
    impl_ = std::move(other.impl_);
  }
  return *this;
}

const std::string& Archive::path() const noexcept { return impl_->path; }
int Archive::schema_version() const { return impl_->schema_version; }
int Archive::crashed_runs_marked() const { return impl_->crashed_runs_marked; }

// --- body conditions -----------------------------------------------------------------

std::int64_t Archive::ensure_body_condition(const std::string& model_hash,
                                            const std::string& model_name,
                                            const std::string& faults) {
  detail::check_body_condition_values(impl_->path, model_hash, model_name, faults);
  return impl_->write("recording a body condition", [&](Connection& c) {
    return detail::ensure_condition(c, model_hash, model_name, faults);
  });
}

std::optional<BodyCondition> Archive::find_body_condition(const std::string& model_hash,
                                                          const std::string& faults) const {
  return impl_->read("finding a body condition", [&](Connection& c) -> std::optional<BodyCondition> {
    auto row = c.statement(
        "SELECT id, model_hash, model_name, faults FROM body_conditions "
        "WHERE model_hash = ?1 AND faults = ?2");
    row.bind(1, model_hash).bind(2, faults);
    if (!row.step()) return std::nullopt;
    return BodyCondition{row.integer(0), row.text(1), row.text(2), row.text(3)};
  });
}

BodyCondition Archive::body_condition(std::int64_t id) const {
  return impl_->read("reading a body condition", [&](Connection& c) { return condition_by_id(c, id); });
}

bool Archive::has_body_condition(std::int64_t id) const {
  return impl_->read("reading a body condition", [&](Connection& c) {
    auto row = c.statement("SELECT 1 FROM body_conditions WHERE id = ?1");
    row.bind(1, id);
    return row.step();
  });
}

std::vector<NearCondition> Archive::nearest_body_conditions(const std::string& model_hash,
                                                            const std::string& faults,
                                                            int limit) const {
  check_limit(impl_->path, limit, "limit");
  std::vector<FaultKeyEntry> wanted;
  try {
    wanted = parse_fault_key(faults);
  } catch (const StorageError& e) {
    impl_->invalid(e.what());
  }
  auto candidates = impl_->read("ranking body conditions", [&](Connection& c) {
    std::vector<BodyCondition> found;
    auto row = c.statement(
        "SELECT b.id, b.model_hash, b.model_name, b.faults FROM body_conditions b "
        "WHERE b.model_hash = ?1 AND EXISTS (SELECT 1 FROM evaluations e "
        "WHERE e.body_condition_id = b.id) ORDER BY b.id");
    row.bind(1, model_hash);
    while (row.step()) found.push_back({row.integer(0), row.text(1), row.text(2), row.text(3)});
    return found;
  });
  std::vector<NearCondition> ranked;
  for (auto& candidate : candidates) {
    std::vector<FaultKeyEntry> entries;
    try {
      entries = parse_fault_key(candidate.faults);
    } catch (const StorageError&) {
      continue;  // written by hand outside the library: not comparable, not offered
    }
    const auto s = compare_fault_keys(faults, wanted, candidate.faults, entries);
    ranked.push_back({std::move(candidate), s.exact, s.same_targets, s.shared_targets,
                      s.shared_kinds, s.extra_faults, s.param_distance});
  }
  // Stable: equal similarity keeps the older (smaller id) condition first.
  std::stable_sort(ranked.begin(), ranked.end(), [](const NearCondition& a, const NearCondition& b) {
    return nearer({a.exact, a.same_targets, a.shared_targets, a.shared_kinds, a.extra_faults, a.param_distance},
                  {b.exact, b.same_targets, b.shared_targets, b.shared_kinds, b.extra_faults, b.param_distance});
  });
  if (static_cast<int>(ranked.size()) > limit) ranked.resize(static_cast<std::size_t>(limit));
  return ranked;
}

// --- genomes and evaluations ---------------------------------------------------------

std::int64_t Archive::put_genome(const GenomeRecord& genome) {
  detail::check_genome_record(impl_->path, genome);
  return impl_->write("inserting a genome", [&](Connection& c) {
    return detail::insert_genome(c, genome, std::nullopt).first;
  });
}

void Archive::put_evaluation(const EvaluationRecord& evaluation) {
  if (!detail::is_content_hash(evaluation.genome_hash)) {
    impl_->invalid("evaluation: genome hash '" + evaluation.genome_hash +
                   "' is not 64 lowercase hex characters");
  }
  detail::check_sim_version(impl_->path, evaluation.sim_version);
  detail::check_numbers(impl_->path, evaluation.numbers);
  impl_->write("recording an evaluation", [&](Connection& c) {
    genome_id_by_hash(c, evaluation.genome_hash);
    condition_by_id(c, evaluation.body_condition_id);
    detail::upsert_evaluation(c, evaluation, std::nullopt);
  });
}

void Archive::write_batch(const Batch& batch) {
  for (const auto& genome : batch.genomes) detail::check_genome_record(impl_->path, genome);
  for (const auto& evaluation : batch.evaluations) {
    if (!detail::is_content_hash(evaluation.genome_hash)) {
      impl_->invalid("evaluation: genome hash '" + evaluation.genome_hash + "' is not a content hash");
    }
    detail::check_sim_version(impl_->path, evaluation.sim_version);
    detail::check_numbers(impl_->path, evaluation.numbers);
  }
  for (const auto& [run_id, row] : batch.stats) detail::check_stats_row(impl_->path, run_id, row);
  if (batch.empty()) return;
  impl_->write("writing a batch", [&](Connection& c) {
    for (const auto& genome : batch.genomes) detail::insert_genome(c, genome, std::nullopt);
    for (const auto& evaluation : batch.evaluations) {
      detail::upsert_evaluation(c, evaluation, std::nullopt);
    }
    for (const auto& [run_id, row] : batch.stats) insert_stats(c, run_id, row);
  });
}

ImportSummary Archive::write_condition_evaluations(std::span<const GenomeRecord> genomes,
                                                   std::span<const ConditionEvaluation> evaluations) {
  for (const auto& genome : genomes) detail::check_genome_record(impl_->path, genome);
  for (const auto& e : evaluations) {
    if (!detail::is_content_hash(e.genome_hash)) {
      impl_->invalid("evaluation: genome hash '" + e.genome_hash + "' is not a content hash");
    }
    detail::check_body_condition_values(impl_->path, e.model_hash, e.model_name, e.faults);
    detail::check_sim_version(impl_->path, e.sim_version);
    detail::check_numbers(impl_->path, e.numbers);
  }
  ImportSummary summary;
  if (genomes.empty() && evaluations.empty()) return summary;
  impl_->write("writing evaluations on body conditions", [&](Connection& c) {
    for (const auto& genome : genomes) summary.genomes_added += detail::insert_genome(c, genome, std::nullopt).second;
    for (const auto& e : evaluations) {
      genome_id_by_hash(c, e.genome_hash);  // refuses an evaluation of a genome not archived
      const std::int64_t condition = detail::ensure_condition(c, e.model_hash, e.model_name, e.faults);
      summary.evaluations_written +=
          detail::upsert_evaluation(c, {e.genome_hash, condition, e.sim_version, e.numbers}, std::nullopt);
    }
  });
  return summary;
}

StoredGenome Archive::genome(std::string_view id) const {
  return impl_->read("looking up a genome", [&](Connection& c) { return detail::resolve_genome(c, id); });
}

std::vector<StoredEvaluation> Archive::evaluations(std::string_view genome_id) const {
  return impl_->read("reading evaluations", [&](Connection& c) {
    return detail::evaluations_of(c, detail::resolve_genome(c, genome_id).id);
  });
}

Lineage Archive::lineage(std::string_view genome_id, int max_ancestors) const {
  return impl_->read("reading a lineage", [&](Connection& c) {
    return detail::lineage_of(c, detail::resolve_genome(c, genome_id), max_ancestors);
  });
}

GenomeDetail Archive::genome_detail(std::string_view genome_id, int max_ancestors) const {
  return impl_->read("reading a genome", [&](Connection& c) {
    GenomeDetail result;
    result.genome = detail::resolve_genome(c, genome_id);
    result.evaluations = detail::evaluations_of(c, result.genome.id);
    result.lineage = detail::lineage_of(c, result.genome, max_ancestors);
    return result;
  });
}

std::vector<RankedGenome> Archive::best(const BestQuery& query) const {
  check_limit(impl_->path, query.limit, "best: limit");
  if (query.sim_version) detail::check_sim_version(impl_->path, *query.sim_version);
  return impl_->read("ranking genomes", [&](Connection& c) {
    const BodyCondition condition = condition_by_id(c, query.body_condition_id);
    std::vector<std::string> versions;
    if (query.sim_version) {
      versions.push_back(*query.sim_version);
    } else {
      // The distinct versions by a skip-scan of the index: O(log n) per version.
      std::string after;
      for (;;) {
        auto next = c.statement(
            "SELECT min(sim_version) FROM evaluations WHERE body_condition_id = ?1 "
            "AND sim_version > ?2");
        next.bind(1, query.body_condition_id).bind(2, after);
        if (!next.step() || next.is_null(0)) break;
        after = next.text(0);
        versions.push_back(after);
      }
    }
    std::vector<RankedGenome> ranked;
    for (const auto& version : versions) {
      // Two literal statements, so each walks its own index in order (LIMIT rows).
      auto row = query.by == RankBy::fitness
                     ? c.statement("SELECT " REGAIT_GENOME_COLUMNS ", e.id, e.sim_version, "
                                   REGAIT_NUMBER_COLUMNS ", e.evaluated_at FROM evaluations e "
                                   "INDEXED BY evaluations_best_fitness "
                                   "JOIN genomes g ON g.id = e.genome_id "
                                   "WHERE e.body_condition_id = ?1 AND e.sim_version = ?2 AND g.kind = ?4 "
                                   "ORDER BY e.fitness DESC, e.genome_id LIMIT ?3")
                     : c.statement("SELECT " REGAIT_GENOME_COLUMNS ", e.id, e.sim_version, "
                                   REGAIT_NUMBER_COLUMNS ", e.evaluated_at FROM evaluations e "
                                   "INDEXED BY evaluations_best_distance "
                                   "JOIN genomes g ON g.id = e.genome_id "
                                   "WHERE e.body_condition_id = ?1 AND e.sim_version = ?2 AND g.kind = ?4 "
                                   "ORDER BY e.distance_m DESC, e.genome_id LIMIT ?3");
      row.bind(1, query.body_condition_id).bind(2, version).bind(3, query.limit);
      row.bind(4, to_string(query.kind));
      while (row.step()) {
        RankedGenome entry;
        entry.genome = read_genome(row, 0);
        constexpr int e0 = kGenomeColumnCount;
        entry.evaluation.id = row.integer(e0);
        entry.evaluation.genome_hash = entry.genome.hash;
        entry.evaluation.body_condition = condition;
        entry.evaluation.sim_version = row.text(e0 + 1);
        entry.evaluation.numbers = read_numbers(row, e0 + 2);
        entry.evaluation.evaluated_at = row.text(e0 + 12);
        ranked.push_back(std::move(entry));
      }
    }
    const bool by_fitness = query.by == RankBy::fitness;
    std::stable_sort(ranked.begin(), ranked.end(), [by_fitness](const RankedGenome& a, const RankedGenome& b) {
      const double va = by_fitness ? a.evaluation.numbers.fitness : a.evaluation.numbers.distance_m;
      const double vb = by_fitness ? b.evaluation.numbers.fitness : b.evaluation.numbers.distance_m;
      if (va != vb) return va > vb;
      return a.genome.id < b.genome.id;
    });
    if (static_cast<int>(ranked.size()) > query.limit) ranked.resize(static_cast<std::size_t>(query.limit));
    return ranked;
  });
}

// --- runs ----------------------------------------------------------------------------

std::int64_t Archive::start_run(const NewRun& run) {
  return impl_->write("starting a run", [&](Connection& c) {
    check_json(c, run.config_json, "run configuration");
    if (run.body_condition_id) condition_by_id(c, *run.body_condition_id);
    const pid_t pid = ::getpid();
    auto insert = c.statement(
        "INSERT INTO runs (kind, config, body_condition_id, seed, status, pid, process_start) "
        "VALUES (?1, ?2, ?3, ?4, 'running', ?5, ?6)");
    insert.bind(1, to_string(run.kind)).bind(2, run.config_json).bind(3, run.body_condition_id);
    insert.bind(4, std::bit_cast<std::int64_t>(run.seed)).bind(5, static_cast<std::int64_t>(pid));
    insert.bind(6, process_start_marker(pid));
    insert.run();
    return sqlite3_last_insert_rowid(c.handle());
  });
}

void Archive::end_run(std::int64_t run_id, RunStatus status,
                      const std::optional<std::string>& best_genome_hash) {
  if (status == RunStatus::running) impl_->invalid("end_run: the new status cannot be 'running'");
  impl_->write("ending a run", [&](Connection& c) {
    Run current;
    {
      auto row = c.statement(REGAIT_RUN_SELECT "WHERE r.id = ?1");
      row.bind(1, run_id);
      if (!row.step()) {
        throw StorageError(Kind::not_found, prefix(c.path()) + "no run " + std::to_string(run_id));
      }
      current = read_run(c.path(), row);
    }
    if (current.status != RunStatus::running) {
      throw StorageError(Kind::invalid_input, prefix(c.path()) + "run " + std::to_string(run_id) +
                                                  " is already " + to_string(current.status));
    }
    std::optional<std::int64_t> best;
    if (best_genome_hash) best = genome_id_by_hash(c, *best_genome_hash);
    auto update = c.statement(
        "UPDATE runs SET status = ?2, ended_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now'), "
        "best_genome_id = coalesce(?3, best_genome_id) WHERE id = ?1");
    update.bind(1, run_id).bind(2, to_string(status)).bind(3, best);
    update.run();
  });
}

void Archive::set_run_best(std::int64_t run_id, const std::string& best_genome_hash) {
  impl_->write("setting a run's best genome", [&](Connection& c) {
    if (!run_exists(c, run_id)) {
      throw StorageError(Kind::not_found, prefix(c.path()) + "no run " + std::to_string(run_id));
    }
    const std::int64_t genome_id = genome_id_by_hash(c, best_genome_hash);
    auto update = c.statement("UPDATE runs SET best_genome_id = ?2 WHERE id = ?1");
    update.bind(1, run_id).bind(2, genome_id);
    update.run();
  });
}

void Archive::put_run_stats(std::int64_t run_id, std::span<const RunStatsRow> rows) {
  for (const auto& row : rows) detail::check_stats_row(impl_->path, run_id, row);
  impl_->write("recording run statistics", [&](Connection& c) {
    if (!run_exists(c, run_id)) {
      throw StorageError(Kind::not_found, prefix(c.path()) + "no run " + std::to_string(run_id));
    }
    for (const auto& row : rows) insert_stats(c, run_id, row);
  });
}

Run Archive::run(std::int64_t run_id) const {
  return impl_->read("reading a run", [&](Connection& c) {
    auto row = c.statement(REGAIT_RUN_SELECT "WHERE r.id = ?1");
    row.bind(1, run_id);
    if (!row.step()) {
      throw StorageError(Kind::not_found, prefix(c.path()) + "no run " + std::to_string(run_id));
    }
    return read_run(c.path(), row);
  });
}

bool Archive::has_run(std::int64_t run_id) const {
  return impl_->read("reading a run", [&](Connection& c) { return run_exists(c, run_id); });
}

std::vector<Run> Archive::runs(int limit) const {
  check_limit(impl_->path, limit, "runs: limit");
  return impl_->read("listing runs", [&](Connection& c) {
    auto row = c.statement(REGAIT_RUN_SELECT "ORDER BY r.id DESC LIMIT ?1");
    row.bind(1, limit);
    std::vector<Run> result;
    while (row.step()) result.push_back(read_run(c.path(), row));
    return result;
  });
}

std::vector<RunStatsRow> Archive::run_stats(std::int64_t run_id) const {
  return impl_->read("reading run statistics", [&](Connection& c) {
    if (!run_exists(c, run_id)) {
      throw StorageError(Kind::not_found, prefix(c.path()) + "no run " + std::to_string(run_id));
    }
    auto row = c.statement(
        "SELECT tournament, best_fitness, tournament_best_fitness, mean_length, "
        "best_distance_m, evaluations FROM run_stats WHERE run_id = ?1 ORDER BY tournament");
    row.bind(1, run_id);
    std::vector<RunStatsRow> result;
    while (row.step()) {
      result.push_back({row.integer(0), row.real(1), row.real(2), row.real(3), row.real(4),
                        row.integer(5)});
    }
    return result;
  });
}

// --- daemon records ------------------------------------------------------------------

std::int64_t Archive::record_deployment(const NewDeployment& deployment) {
  if (deployment.reason.empty() || deployment.reason.size() > kMaxTextBytes) {
    impl_->invalid("deployment: the reason must be 1 byte .. 1 MiB");
  }
  for (const auto& fitness : {deployment.fitness_before, deployment.fitness_after}) {
    if (fitness && !std::isfinite(*fitness)) impl_->invalid("deployment: fitness must be finite");
  }
  return impl_->write("recording a deployment", [&](Connection& c) {
    check_time(c, deployment.at, "deployment time");
    const std::int64_t genome_id = genome_id_by_hash(c, deployment.genome_hash);
    if (deployment.body_condition_id) condition_by_id(c, *deployment.body_condition_id);
    auto insert = c.statement(
        "INSERT INTO deployments (genome_id, at, reason, body_condition_id, fitness_before, "
        "fitness_after) VALUES (?1, coalesce(?2, strftime('%Y-%m-%dT%H:%M:%fZ', 'now')), ?3, "
        "?4, ?5, ?6)");
    insert.bind(1, genome_id).bind(2, deployment.at).bind(3, deployment.reason);
    insert.bind(4, deployment.body_condition_id).bind(5, deployment.fitness_before);
    insert.bind(6, deployment.fitness_after);
    insert.run();
    return sqlite3_last_insert_rowid(c.handle());
  });
}

std::vector<Deployment> Archive::deployments(int limit) const {
  check_limit(impl_->path, limit, "deployments: limit");
  return impl_->read("listing deployments", [&](Connection& c) {
    auto row = c.statement(
        "SELECT d.id, g.hash, d.at, d.reason, d.body_condition_id, d.fitness_before, "
        "d.fitness_after FROM deployments d JOIN genomes g ON g.id = d.genome_id "
        "ORDER BY d.at DESC, d.id DESC LIMIT ?1");
    row.bind(1, limit);
    std::vector<Deployment> result;
    while (row.step()) {
      result.push_back({row.integer(0), row.text(1), row.text(2), row.text(3),
                        row.optional_integer(4), row.optional_real(5), row.optional_real(6)});
    }
    return result;
  });
}

std::int64_t Archive::record_fault_event(const NewFaultEvent& event) {
  static constexpr std::string_view kKinds[] = {"locked", "limp", "weak", "offset",
                                                "drift", "sensor_dead", "sensor_noise"};
  if (event.joint_or_sensor.empty() || event.joint_or_sensor.size() > kMaxNameBytes) {
    impl_->invalid("fault event: joint_or_sensor must be 1..256 characters");
  }
  if (std::find(std::begin(kKinds), std::end(kKinds), event.kind) == std::end(kKinds)) {
    impl_->invalid("fault event: kind '" + event.kind +
                   "' is not one of locked, limp, weak, offset, drift, sensor_dead, sensor_noise");
  }
  if (event.source != "detected" && event.source != "injected") {
    impl_->invalid("fault event: source '" + event.source + "' is not detected or injected");
  }
  if (event.confidence && !(*event.confidence >= 0.0 && *event.confidence <= 1.0)) {
    impl_->invalid("fault event: confidence must be 0..1");
  }
  return impl_->write("recording a fault event", [&](Connection& c) {
    check_json(c, event.params_json, "fault event parameters");
    if (event.evidence_json) check_json(c, *event.evidence_json, "fault event evidence");
    check_time(c, event.at, "fault event time");
    auto insert = c.statement(
        "INSERT INTO fault_events (joint_or_sensor, kind, params, source, confidence, evidence, "
        "at) VALUES (?1, ?2, ?3, ?4, ?5, ?6, coalesce(?7, strftime('%Y-%m-%dT%H:%M:%fZ', 'now')))");
    insert.bind(1, event.joint_or_sensor).bind(2, event.kind).bind(3, event.params_json);
    insert.bind(4, event.source).bind(5, event.confidence).bind(6, event.evidence_json);
    insert.bind(7, event.at);
    insert.run();
    return sqlite3_last_insert_rowid(c.handle());
  });
}

void Archive::clear_fault_event(std::int64_t id, const std::optional<std::string>& at) {
  impl_->write("clearing a fault event", [&](Connection& c) {
    check_time(c, at, "clearing time");
    std::optional<std::string> cleared;
    std::string since;
    {
      auto row = c.statement("SELECT cleared_at, at FROM fault_events WHERE id = ?1");
      row.bind(1, id);
      if (!row.step()) {
        throw StorageError(Kind::not_found, prefix(c.path()) + "no fault event " + std::to_string(id));
      }
      cleared = row.optional_text(0);
      since = row.text(1);
    }
    if (cleared) {
      throw StorageError(Kind::invalid_input, prefix(c.path()) + "fault event " + std::to_string(id) +
                                                  " was already cleared at " + *cleared);
    }
    auto update = c.statement(
        "UPDATE fault_events SET cleared_at = coalesce(?2, strftime('%Y-%m-%dT%H:%M:%fZ', 'now')) "
        "WHERE id = ?1 AND julianday(coalesce(?2, strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))) >= "
        "julianday(at)");
    update.bind(1, id).bind(2, at);
    update.run();
    if (sqlite3_changes(c.handle()) != 1) {
      throw StorageError(Kind::invalid_input, prefix(c.path()) + "fault event " + std::to_string(id) +
                                                  " cannot be cleared before it happened (" + since + ")");
    }
  });
}

std::vector<FaultEvent> Archive::fault_events(bool active_only, int limit) const {
  check_limit(impl_->path, limit, "fault_events: limit");
  return impl_->read("listing fault events", [&](Connection& c) {
    auto row = c.statement(
        "SELECT id, joint_or_sensor, kind, params, source, confidence, evidence, at, cleared_at "
        "FROM fault_events WHERE (?1 = 0 OR cleared_at IS NULL) ORDER BY at DESC, id DESC LIMIT ?2");
    row.bind(1, active_only ? 1 : 0).bind(2, limit);
    std::vector<FaultEvent> result;
    while (row.step()) {
      result.push_back({row.integer(0), row.text(1), row.text(2), row.text(3), row.text(4),
                        row.optional_real(5), row.optional_text(6), row.text(7),
                        row.optional_text(8)});
    }
    return result;
  });
}

// --- maintenance ---------------------------------------------------------------------

ArchiveCounts Archive::counts() const {
  return impl_->read("counting rows", [&](Connection& c) {
    auto row = c.statement(
        "SELECT (SELECT count(*) FROM genomes), (SELECT count(*) FROM body_conditions), "
        "(SELECT count(*) FROM evaluations), (SELECT count(*) FROM runs), "
        "(SELECT count(*) FROM run_stats), (SELECT count(*) FROM deployments), "
        "(SELECT count(*) FROM fault_events)");
    ArchiveCounts counts;
    if (row.step()) {
      counts = {row.integer(0), row.integer(1), row.integer(2), row.integer(3),
                row.integer(4), row.integer(5), row.integer(6)};
    }
    return counts;
  });
}

std::string Archive::check(bool full) const {
  return impl_->use([&](Connection& c) {
    auto row = full ? c.statement("PRAGMA integrity_check") : c.statement("PRAGMA quick_check");
    std::string result;
    while (row.step()) {
      if (!result.empty()) result += '\n';
      result += row.text(0);
    }
    return result;
  });
}

}  // namespace regait::storage
