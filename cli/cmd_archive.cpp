// regait archive: queries of the genome archive (docs/archive.md) and its export and
// import. Readable tables by default, --json (or --csv) for programs. Queries open the
// archive read-only, so they never create, migrate or lock out a writer.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "base/log.hpp"
#include "cli/cli_args.hpp"
#include "cli/commands.hpp"
#include "cli/run_recorder.hpp"
#include "evolution/genome.hpp"
#include "models/fault_set.hpp"
#include "sim/sim_version.hpp"
#include "storage/archive.hpp"
#include "storage/record_json.hpp"

namespace regait::cli {

namespace {

constexpr std::size_t kShortHash = 12;  // hex characters of a hash in tables (ids need >= 8)

constexpr const char* kUsage = R"(usage: regait archive SUBCOMMAND [options]

Queries the genome archive that 'regait evolve' records into (docs/archive.md).

subcommands:
  best      the best genomes for a body condition (a model and a set of faults)
  show      a genome: its C-style listing, evaluations and lineage
  lineage   a genome's ancestors back to the first generation
  runs      the recorded runs, newest first
  stats     a run's per-tournament statistics
  export    write a genome, its evaluations and its ancestors to a JSON file
  import    read exported JSON files into the archive

Every subcommand takes --archive FILE (default: the default archive path, see
'regait archive runs --help') and --help. A genome ID is its content hash or a unique
prefix of it of at least 8 hex characters.
)";

// --- formatting -----------------------------------------------------------------------

// `digits` decimals; a value too small to show that way in scientific notation, so
// that a tiny fitness does not read as zero.
std::string fixed_or_scientific(double value, int digits) {
  std::ostringstream out;
  if (value != 0.0 && std::fabs(value) < 0.5 * std::pow(10.0, -digits)) {
    out << std::scientific << std::setprecision(2) << value;
  } else {
    out << std::fixed << std::setprecision(digits) << value;
  }
  return out.str();
}

std::string short_hash(const std::string& hash) { return hash.substr(0, kShortHash); }
std::string short_hash(const std::optional<std::string>& hash) {
  return hash ? short_hash(*hash) : "-";
}
std::string or_dash(const std::optional<std::int64_t>& value) {
  return value ? std::to_string(*value) : "-";
}
std::string faults_label(const std::string& faults) { return faults.empty() ? "intact" : faults; }

// Columns padded to their widest cell, two spaces apart; numbers right-aligned.
class Table {
 public:
  struct Column {
    std::string name;
    bool right = false;
  };
  explicit Table(std::vector<Column> columns) : columns_(std::move(columns)) {}
  void row(std::vector<std::string> cells) { rows_.push_back(std::move(cells)); }
  bool empty() const { return rows_.empty(); }

  void print(std::ostream& out) const {
    std::vector<std::size_t> width(columns_.size());
    for (std::size_t c = 0; c < columns_.size(); ++c) width[c] = columns_[c].name.size();
    for (const auto& row : rows_)
      for (std::size_t c = 0; c < row.size(); ++c) width[c] = std::max(width[c], row[c].size());
    const auto line = [&](const auto& cell_of) {
      std::string text;
      for (std::size_t c = 0; c < columns_.size(); ++c) {
        const std::string cell = cell_of(c);
        const std::string pad(width[c] - cell.size(), ' ');
        if (c > 0) text += "  ";
        text += columns_[c].right ? pad + cell : cell + (c + 1 < columns_.size() ? pad : "");
      }
      out << text << "\n";
    };
    line([&](std::size_t c) { return columns_[c].name; });
    for (const auto& row : rows_) line([&](std::size_t c) { return row[c]; });
  }

 private:
  std::vector<Column> columns_;
  std::vector<std::vector<std::string>> rows_;
};

// --- shared options -------------------------------------------------------------------

ArgParser& archive_option(ArgParser& args) {
  return args.option("archive", "FILE",
                     "the archive (default: " + storage::default_archive_path() + ")");
}

std::string archive_path(const ArgParser& args) {
  return args.get_or("archive", storage::default_archive_path());
}

// Read-only; an archive of an older schema is migrated first (opened for writing once),
// so that the queries of a newer regait answer on the archive of an older one.
storage::Archive open_for_reading(const ArgParser& args) {
  storage::Archive::Options options;
  options.mode = storage::Archive::Mode::read_only;
  try {
    return storage::Archive(archive_path(args), options);
  } catch (const storage::StorageError& e) {
    if (e.kind() != storage::StorageError::Kind::old_schema) throw;
    log::info("archive.migrate", {{"archive", archive_path(args)}, {"why", "older schema version"}});
    { const storage::Archive migrated(archive_path(args)); }
    return storage::Archive(archive_path(args), options);
  }
}

// The body condition of --model and --faults, as `regait evolve` recorded it.
BodyConditionKey body_condition_of_options(const ArgParser& args) {
  try {
    return body_condition_of(
        *load_model_with_faults(args.get_or("model", ""), args.get_or("faults", "")));
  } catch (const models::FaultError& e) {
    throw UsageError("--faults: " + std::string(e.what()));
  }
}

// A genome ID as show, lineage and export take it: a content hash or a unique prefix, or
// `best`, the best genome on the intact robot (the default model, this simulator: the first
// of `archive best`), so that a command names the newest run's result without its hash.
constexpr const char* kGenomeIdHelp =
    "content hash or a unique prefix of at least 8 hex characters, or 'best': the best\n"
    "      genome on the intact robot (the first of 'regait archive best')";

std::string genome_id(const storage::Archive& archive, const std::string& id) {
  if (id != "best") return id;
  const BodyConditionKey body = body_condition_of(*load_model_with_faults("", ""));
  std::vector<storage::RankedGenome> best;
  if (const auto condition = archive.find_body_condition(body.model_hash, body.faults)) {
    storage::BestQuery query;
    query.body_condition_id = condition->id;
    query.by = storage::RankBy::fitness;
    query.limit = 1;
    query.sim_version = sim::sim_version();
    best = archive.best(query);
  }
  if (best.empty())
    throw std::runtime_error("'best': no genome evaluated on the intact robot (model '" + body.model_name +
                             "', simulator " + sim::sim_version() + ") in '" + archive.path() + "'");
  return best.front().genome.hash;
}

// --- subcommands ----------------------------------------------------------------------

int archive_best(int argc, char** argv) {
  ArgParser args("archive best",
                 "Lists the best archived genomes for a body condition: a model (by its content\n"
                 "hash) with a set of faults (intact by default), best first.");
  args.positional("", "", 0, 0);
  archive_option(args)
      .option("model", "FILE", "robot model (default: models/elvina.json)")
      .option("faults", "SPEC",
              "fault set: a canonical string ('knee_l:locked@120;ankle_roll_r:weak@0.4', any\n"
              "      order) or a JSON file (docs/faults.md); default: intact")
      .option("limit", "N", "how many (default 10)")
      .option("by", "fitness|distance", "rank by fitness (default) or forward distance")
      .option("kind", "lgp|gait", "programs (default) or gait tables (regait evolve-gait)")
      .option("sim-version", "V|all",
              std::string("evaluations of this simulator version (default: this build's, ") +
                  sim::sim_version() + "); all merges every version")
      .flag("json", "print a JSON array");
  if (!args.parse(argc, argv)) return 0;
  const int limit = static_cast<int>(args.get_int("limit", 10, 1, 10000));
  const std::string by = args.get_or("by", "fitness");
  if (by != "fitness" && by != "distance") throw UsageError("--by: expected fitness or distance, got '" + by + "'");
  const auto kind = storage::genome_kind_from_string(args.get_or("kind", "lgp"));
  if (!kind) throw UsageError("--kind: expected lgp or gait, got '" + *args.get("kind") + "'");
  const std::string version = args.get_or("sim-version", sim::sim_version());
  const BodyConditionKey body = body_condition_of_options(args);
  const std::string& model_hash = body.model_hash;
  const std::string& faults = body.faults;

  const storage::Archive archive = open_for_reading(args);
  std::vector<storage::RankedGenome> best;
  const auto condition = archive.find_body_condition(model_hash, faults);
  if (condition) {
    storage::BestQuery query;
    query.body_condition_id = condition->id;
    query.by = by == "distance" ? storage::RankBy::distance : storage::RankBy::fitness;
    query.kind = *kind;
    query.limit = limit;
    if (version != "all") query.sim_version = version;
    best = archive.best(query);
  }
  if (best.empty()) {
    std::cerr << "no evaluations in '" << archive.path() << "' for model '" << body.model_name << "' ("
              << short_hash(model_hash) << ") " << faults_label(faults)
              << (version == "all" ? "" : " with simulator " + version) << "\n";
    const auto near = archive.nearest_body_conditions(model_hash, faults, 3);
    for (const storage::NearCondition& n : near)
      std::cerr << "  archived body condition: " << faults_label(n.condition.faults) << "\n";
  }

  if (args.has("json")) {
    nlohmann::json out = nlohmann::json::array();
    for (std::size_t i = 0; i < best.size(); ++i) {
      nlohmann::json entry = to_json(best[i].genome);
      entry["rank"] = i + 1;
      entry["evaluation"] = to_json(best[i].evaluation);
      out.push_back(entry);
    }
    std::cout << out.dump(2) << "\n";
    return 0;
  }
  if (best.empty()) return 0;
  std::cout << "model " << body.model_name << " (" << short_hash(model_hash) << "), "
            << faults_label(faults) << ", simulator " << version << "\n\n";
  Table table({{"rank", true}, {"genome"}, {"fitness", true}, {"distance_m", true},
               {"lateral_m", true}, {"heading_deg", true}, {"fell"}, {"steps", true},
               {"length", true}, {"run", true}});
  for (std::size_t i = 0; i < best.size(); ++i) {
    const auto& [g, e] = best[i];
    table.row({std::to_string(i + 1), short_hash(g.hash), fixed_or_scientific(e.numbers.fitness, 4),
               fixed_or_scientific(e.numbers.distance_m, 3), fixed_or_scientific(e.numbers.lateral_m, 3),
               fixed_or_scientific(e.numbers.heading_deg, 1), e.numbers.fell ? "yes" : "no",
               std::to_string(e.numbers.steps), std::to_string(g.length), or_dash(g.origin_run)});
  }
  table.print(std::cout);
  return 0;
}

void print_evaluations(const std::vector<storage::StoredEvaluation>& evaluations) {
  if (evaluations.empty()) {
    std::cout << "evaluations: none\n";
    return;
  }
  std::cout << "evaluations:\n";
  Table table({{"model"}, {"faults"}, {"sim_version"}, {"fitness", true}, {"distance_m", true},
               {"lateral_m", true}, {"heading_deg", true}, {"survived", true}, {"fell"},
               {"steps", true}, {"slip_m", true}, {"energy_j", true}});
  for (const storage::StoredEvaluation& e : evaluations) {
    const storage::EvaluationNumbers& n = e.numbers;
    table.row({e.body_condition.model_name, faults_label(e.body_condition.faults), e.sim_version,
               fixed_or_scientific(n.fitness, 4), fixed_or_scientific(n.distance_m, 3), fixed_or_scientific(n.lateral_m, 3),
               fixed_or_scientific(n.heading_deg, 1), std::to_string(n.survived_ticks),
               n.fell ? "yes" : (n.diverged ? "diverged" : "no"), std::to_string(n.steps),
               fixed_or_scientific(n.slip_m, 3), fixed_or_scientific(n.energy_j, 1)});
  }
  table.print(std::cout);
}

void print_lineage(const storage::Lineage& lineage) {
  if (lineage.ancestors.empty()) {
    std::cout << "ancestors: none (first generation)\n";
    return;
  }
  Table table({{"depth", true}, {"genome"}, {"length", true}, {"run", true}, {"parent1"},
               {"parent2"}, {"created_at"}});
  for (const storage::LineageEntry& a : lineage.ancestors) {
    if (!a.genome) {
      table.row({std::to_string(a.depth), short_hash(a.hash), "-", "-", "-", "-", "(not archived)"});
      continue;
    }
    const storage::StoredGenome& g = *a.genome;
    table.row({std::to_string(a.depth), short_hash(g.hash), std::to_string(g.length),
               or_dash(g.origin_run), short_hash(g.parent1), short_hash(g.parent2), g.created_at});
  }
  table.print(std::cout);
  if (lineage.truncated) std::cout << "(truncated: more ancestors than listed)\n";
}

std::string parents_text(const storage::StoredGenome& g) {
  if (!g.parent1 && !g.parent2) return "none (first generation)";
  return g.parent1.value_or("-") + "\n         " + g.parent2.value_or("-");
}

int archive_show(int argc, char** argv) {
  ArgParser args("archive show",
                 "Prints an archived genome: its C-style listing, its evaluations on every body\n"
                 "condition and simulator version, and its lineage.");
  args.positional("ID", kGenomeIdHelp);
  archive_option(args).flag("json", "print JSON: genome (with listing), evaluations, lineage");
  if (!args.parse(argc, argv)) return 0;
  const storage::Archive archive = open_for_reading(args);
  const storage::GenomeDetail detail = archive.genome_detail(genome_id(archive, args.positionals()[0]));
  const storage::StoredGenome& g = detail.genome;
  const bool program = g.kind == storage::GenomeKind::lgp;
  const std::string listing = program ? evolution::to_listing(evolution::parse_genome(g.text)) : g.text;

  if (args.has("json")) {
    nlohmann::json genome = to_json(g);
    genome["listing"] = listing;
    nlohmann::json evaluations = nlohmann::json::array();
    for (const auto& e : detail.evaluations) evaluations.push_back(to_json(e));
    std::cout << nlohmann::json{{"genome", genome},
                                {"evaluations", evaluations},
                                {"lineage", to_json(detail.lineage)}}
                     .dump(2)
              << "\n";
    return 0;
  }
  std::cout << "genome   " << g.hash << "\n"
            << "kind     " << (program ? "lgp (register-machine program)" : "gait (gait table)") << "\n"
            << "length   " << g.length << (program ? " instructions\n" : " postures\n")
            << "run      " << or_dash(g.origin_run) << "\n"
            << "created  " << g.created_at << "\n"
            << "parents  " << parents_text(g) << "\n\n"
            << listing << "\n";
  print_evaluations(detail.evaluations);
  std::cout << "\nlineage: " << detail.lineage.ancestors.size() << " ancestors\n";
  print_lineage(detail.lineage);
  return 0;
}

int archive_lineage(int argc, char** argv) {
  ArgParser args("archive lineage",
                 "Lists a genome's ancestors breadth-first back to the first generation, with\n"
                 "their depth (1 = parent, 2 = grandparent, ...). An ancestor that was never\n"
                 "archived (evolution archives improvements, not every genome) is listed by hash.");
  args.positional("ID", kGenomeIdHelp);
  archive_option(args)
      .option("max", "N", "at most N ancestors (default 1000)")
      .flag("json", "print JSON");
  if (!args.parse(argc, argv)) return 0;
  const int max = static_cast<int>(args.get_int("max", 1000, 1, 1'000'000));
  const storage::Archive archive = open_for_reading(args);
  const storage::StoredGenome genome = archive.genome(genome_id(archive, args.positionals()[0]));
  const storage::Lineage lineage = archive.lineage(genome.hash, max);
  if (args.has("json")) {
    nlohmann::json out = to_json(lineage);
    out["genome"] = to_json(genome);
    std::cout << out.dump(2) << "\n";
    return 0;
  }
  std::cout << "lineage of " << genome.hash << " (" << genome.length << " instructions, run "
            << or_dash(genome.origin_run) << "): " << lineage.ancestors.size() << " ancestors\n";
  print_lineage(lineage);
  return 0;
}

int archive_runs(int argc, char** argv) {
  ArgParser args("archive runs",
                 "Lists the runs recorded in the archive, newest first. The default archive is\n"
                 "$XDG_DATA_HOME/regait/archive.db, else $HOME/.local/share/regait/archive.db,\n"
                 "else ./regait.db.");
  args.positional("", "", 0, 0);
  archive_option(args)
      .option("limit", "N", "at most N runs (default 100)")
      .flag("json", "print a JSON array (with each run's configuration)");
  if (!args.parse(argc, argv)) return 0;
  const int limit = static_cast<int>(args.get_int("limit", 100, 1, 10000));
  const storage::Archive archive = open_for_reading(args);
  const std::vector<storage::Run> runs = archive.runs(limit);
  std::vector<std::optional<storage::BodyCondition>> bodies;
  for (const storage::Run& run : runs) {
    bodies.push_back(run.body_condition_id
                         ? std::optional(archive.body_condition(*run.body_condition_id))
                         : std::nullopt);
  }
  if (args.has("json")) {
    nlohmann::json out = nlohmann::json::array();
    for (std::size_t i = 0; i < runs.size(); ++i) out.push_back(to_json(runs[i], bodies[i]));
    std::cout << out.dump(2) << "\n";
    return 0;
  }
  if (runs.empty()) {
    std::cout << "no runs in '" << archive.path() << "'\n";
    return 0;
  }
  Table table({{"id", true}, {"kind"}, {"status"}, {"seed", true}, {"started_at"}, {"ended_at"},
               {"model"}, {"faults"}, {"best"}});
  for (std::size_t i = 0; i < runs.size(); ++i) {
    const storage::Run& r = runs[i];
    table.row({std::to_string(r.id), storage::to_string(r.kind), storage::to_string(r.status),
               std::to_string(r.seed), r.started_at, r.ended_at.value_or("-"),
               bodies[i] ? bodies[i]->model_name : "-",
               bodies[i] ? faults_label(bodies[i]->faults) : "-", short_hash(r.best_genome_hash)});
  }
  table.print(std::cout);
  return 0;
}

int archive_stats(int argc, char** argv) {
  ArgParser args("archive stats",
                 "Prints a run's per-tournament statistics (the paper's Fig. 4a, 4b, 5): best\n"
                 "fitness so far, this tournament's best, mean genome length, the best genome's\n"
                 "distance and evaluations so far. Tournaments are 0-based, as stored.");
  args.positional("RUN", "run id (see 'regait archive runs')");
  archive_option(args).flag("csv", "print CSV with a header line, numbers at full precision");
  if (!args.parse(argc, argv)) return 0;
  const std::string& text = args.positionals()[0];
  std::int64_t run_id = 0;
  try {
    std::size_t used = 0;
    run_id = std::stoll(text, &used);
    if (used != text.size() || run_id < 1) throw std::invalid_argument(text);
  } catch (const std::logic_error&) {
    throw UsageError("RUN: expected a run id (a positive integer), got '" + text + "'");
  }
  const storage::Archive archive = open_for_reading(args);
  const std::vector<storage::RunStatsRow> rows = archive.run_stats(run_id);
  if (args.has("csv")) {
    std::cout << "tournament,best_fitness,tournament_best_fitness,mean_length,best_distance_m,"
                 "evaluations\n"
              << std::setprecision(17);
    for (const storage::RunStatsRow& r : rows) {
      std::cout << r.tournament << ',' << r.best_fitness << ',' << r.tournament_best_fitness << ','
                << r.mean_length << ',' << r.best_distance_m << ',' << r.evaluations << '\n';
    }
    return 0;
  }
  const storage::Run run = archive.run(run_id);
  std::cout << "run " << run.id << " (" << storage::to_string(run.kind) << ", "
            << storage::to_string(run.status) << ", seed " << run.seed << "): " << rows.size()
            << " tournaments\n";
  if (rows.empty()) return 0;
  Table table({{"tournament", true}, {"best_fitness", true}, {"tournament_best", true},
               {"mean_length", true}, {"best_distance_m", true}, {"evaluations", true}});
  for (const storage::RunStatsRow& r : rows) {
    table.row({std::to_string(r.tournament), fixed_or_scientific(r.best_fitness, 4),
               fixed_or_scientific(r.tournament_best_fitness, 4), fixed_or_scientific(r.mean_length, 1),
               fixed_or_scientific(r.best_distance_m, 3), std::to_string(r.evaluations)});
  }
  table.print(std::cout);
  return 0;
}

int archive_export(int argc, char** argv) {
  ArgParser args("archive export",
                 "Writes a genome, its evaluations and its archived ancestors to a JSON file\n"
                 "(format regait-genome, docs/archive.md), for 'regait archive import'.");
  args.positional("ID", kGenomeIdHelp);
  archive_option(args).option("out", "FILE", "the JSON file to write (required)");
  if (!args.parse(argc, argv)) return 0;
  if (!args.has("out")) throw UsageError("--out FILE is required");
  const storage::Archive archive = open_for_reading(args);
  const std::string out = *args.get("out");
  const storage::StoredGenome genome = archive.genome(genome_id(archive, args.positionals()[0]));
  archive.export_genome(genome.hash, out);
  std::cout << "exported " << genome.hash << " to " << out << "\n";
  return 0;
}

int archive_import(int argc, char** argv) {
  ArgParser args("archive import",
                 "Reads exported genome files into the archive (created if missing). Every file\n"
                 "is checked first; if one is malformed nothing is imported. Importing a file\n"
                 "again changes nothing.");
  args.positional("FILE...", "files written by 'regait archive export'", 1, 1'000'000);
  archive_option(args);
  if (!args.parse(argc, argv)) return 0;
  storage::Archive::Options options;
  options.create_directories = !args.has("archive");
  storage::Archive archive(archive_path(args), options);
  const storage::ImportSummary summary = archive.import_files(args.positionals());
  std::cout << "imported " << summary.files << " file" << (summary.files == 1 ? "" : "s")
            << " into " << archive.path() << ": " << summary.genomes_added << " new genomes, "
            << summary.evaluations_written << " evaluations written\n";
  return 0;
}

struct Subcommand {
  const char* name;
  int (*run)(int, char**);
};

constexpr Subcommand kSubcommands[] = {
    {"best", archive_best},     {"show", archive_show},     {"lineage", archive_lineage},
    {"runs", archive_runs},     {"stats", archive_stats},   {"export", archive_export},
    {"import", archive_import},
};

}  // namespace

int cmd_archive(int argc, char** argv) {
  if (argc < 1 || std::strcmp(argv[0], "--help") == 0 || std::strcmp(argv[0], "help") == 0) {
    (argc < 1 ? std::cerr : std::cout) << kUsage;
    return argc < 1 ? 2 : 0;
  }
  for (const Subcommand& sub : kSubcommands) {
    if (std::strcmp(argv[0], sub.name) == 0) return sub.run(argc - 1, argv + 1);
  }
  throw UsageError(std::string("unknown subcommand '") + argv[0] +
                   "' (best, show, lineage, runs, stats, export, import)");
}

}  // namespace regait::cli
