// regait repertoire: the fault repertoire (docs/repertoire.md). `build` evolves off-line,
// resumably, the best walkers for a list of body conditions and records them in the
// archive under their condition; `list` shows them; `export` and `import` ship them as a
// file (daemon/repertoire_file.hpp) that the daemon reads at start-up.
#include <signal.h>
#include <sys/wait.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "base/log.hpp"
#include "cli/cli_args.hpp"
#include "cli/commands.hpp"
#include "cli/stop_signal.hpp"
#include "cluster/session.hpp"
#include "cluster/wire.hpp"
#include "daemon/child_process.hpp"
#include "daemon/recovery_policy.hpp"
#include "daemon/repertoire.hpp"
#include "daemon/repertoire_file.hpp"
#include "evolution/genome.hpp"
#include "evolution/mirror_image.hpp"
#include "models/faults.hpp"
#include "sim/evaluation.hpp"
#include "sim/sim_version.hpp"
#include "storage/archive.hpp"

namespace regait::cli {

namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;
using Clock = std::chrono::steady_clock;
using daemon::Candidate;

constexpr std::size_t kShortHash = 12;
constexpr int kNearestSeeds = 3;  // conditions whose best genomes seed a condition's evolution

constexpr const char* kUsage = R"(usage: regait repertoire SUBCOMMAND [options]

The fault repertoire (docs/repertoire.md): walkers evolved in advance for body
conditions (a joint locked, limp, weak, offset), recorded in the genome archive under
their condition, shipped as a file the daemon reads, so that on a diagnosis it can deploy
a genome whose outcome on that body is already known.

subcommands:
  build    evolve the best walkers for a list of conditions, resumably
  list     per condition: the best genome, the reference walker, done or not
  add      evaluate genomes (and mirror images) on every condition of the archive
  export   write the repertoire file (default models/repertoire/<model>.json)
  import   read a repertoire file into the archive (hashes checked)

Run 'regait repertoire SUBCOMMAND --help' for its options.
)";

std::string self_exe() {
  std::error_code ec;
  const auto p = fs::read_symlink("/proc/self/exe", ec);
  if (ec) throw std::runtime_error("cannot read /proc/self/exe: " + ec.message());
  return p.string();
}

std::string default_reference() {
  const std::string shipped = default_start_genome();
  return shipped.empty() ? std::string(REGAIT_SOURCE_DIR) + "/models/genomes/start.genome" : shipped;
}

std::string trim(const std::string& s) {
  const auto first = s.find_first_not_of(" \t\r");
  if (first == std::string::npos) return "";
  const auto last = s.find_last_not_of(" \t\r");
  return s.substr(first, last - first + 1);
}

std::shared_ptr<const models::RobotModel> intact_model(const ArgParser& args) {
  auto model = load_model_or_default(args.get_or("model", ""));
  if (!model->faults.empty()) {
    throw UsageError("model '" + model->name + "' has faults (" + model->faults.to_string() +
                     "); a repertoire is built on the intact model");
  }
  return model;
}

// A condition for `model`: canonical, non-empty, fitting the model. Throws FaultError.
std::string checked_condition(const models::RobotModel& model, const std::string& spec) {
  const models::FaultSet faults = models::FaultSet::parse(spec);
  if (faults.empty()) throw models::FaultError("the intact body is not a fault condition");
  models::validate_faults(model, faults);
  return faults.to_string();
}

// One condition per line, '#' comments, blank lines ignored; errors name FILE:LINE.
std::vector<std::string> read_conditions_file(const std::string& path, const models::RobotModel& model) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open the conditions file: " + std::strerror(errno));
  std::vector<std::string> conditions;
  std::map<std::string, int> seen;  // condition -> line
  int number = 0;
  for (std::string line; std::getline(in, line);) {
    ++number;
    if (const auto hash = line.find('#'); hash != std::string::npos) line.erase(hash);
    line = trim(line);
    if (line.empty()) continue;
    std::string condition;
    try {
      condition = checked_condition(model, line);
    } catch (const models::FaultError& e) {
      throw std::runtime_error(path + ":" + std::to_string(number) + ": " + e.what());
    }
    if (const auto it = seen.find(condition); it != seen.end()) {
      throw std::runtime_error(path + ":" + std::to_string(number) + ": condition '" + condition +
                               "' is already on line " + std::to_string(it->second));
    }
    seen.emplace(condition, number);
    conditions.push_back(condition);
  }
  if (conditions.empty()) throw std::runtime_error(path + ": no conditions in the file");
  return conditions;
}

// Records every tick's commanded units.
class CommandRecorder final : public sim::TickObserver {
 public:
  std::array<std::vector<int>, evolution::kJointCount> units;
  void on_tick(const sim::SimState&, const sim::ServoTargets& targets) override {
    for (std::size_t j = 0; j < targets.size(); ++j) units[j].push_back(targets[j]);
  }
};

bool is_shoulder(const models::Joint& joint) { return joint.name.rfind("shoulder", 0) == 0; }

// The default list: per leg joint locked at the 15th, 50th and 85th percentile of the
// reference walker's commands on the intact body (within the joint's limits), limp,
// weak@0.3, weak@0.6, offset@+20, offset@-20; each shoulder locked at its start pose.
std::vector<std::string> default_conditions(const std::shared_ptr<const models::RobotModel>& model,
                                            const evolution::Genome& reference,
                                            const sim::EvaluationConfig& config) {
  const sim::EvaluationConfig full = sim::without_early_stops(config);
  auto controller = sim::make_vrm_controller(reference, full, *model);
  CommandRecorder recorder;
  sim::run_evaluation(model, controller, full, &recorder);
  std::vector<std::string> conditions;
  std::set<std::string> seen;
  const auto add = [&](const std::string& spec) {
    const std::string c = checked_condition(*model, spec);
    if (seen.insert(c).second) conditions.push_back(c);
  };
  for (std::size_t j = 0; j < model->joints.size(); ++j) {
    const models::Joint& joint = model->joints[j];
    if (is_shoulder(joint)) continue;
    std::vector<int> units = recorder.units[j];
    if (units.empty()) units.push_back(static_cast<int>(std::lround(joint.start_units)));
    std::sort(units.begin(), units.end());
    const double a = joint.units_of(joint.lo), b = joint.units_of(joint.hi);
    const int low = static_cast<int>(std::ceil(std::min(a, b) - 1e-9));
    const int high = static_cast<int>(std::floor(std::max(a, b) + 1e-9));
    for (double p : {0.15, 0.50, 0.85}) {
      const auto at = static_cast<std::size_t>(std::lround(p * static_cast<double>(units.size() - 1)));
      const int lock = std::clamp(units[at], std::max(0, low), std::min(255, high));
      add(joint.name + ":locked@" + std::to_string(lock));
    }
    add(joint.name + ":limp");
    add(joint.name + ":weak@0.3");
    add(joint.name + ":weak@0.6");
    add(joint.name + ":offset@20");
    add(joint.name + ":offset@-20");
  }
  for (const models::Joint& joint : model->joints) {
    if (is_shoulder(joint)) add(joint.name + ":locked@" + std::to_string(std::lround(joint.start_units)));
  }
  return conditions;
}

std::shared_ptr<const models::RobotModel> body_of(const models::RobotModel& model, const std::string& condition) {
  return std::make_shared<const models::RobotModel>(models::apply(model, models::FaultSet::parse(condition)));
}

// One evaluation to make: a genome on a body condition.
struct Job {
  std::string condition;
  const evolution::Genome* genome;
};

// Each job's outcome, on `threads` threads; deterministic whatever `threads` is.
std::vector<evolution::Outcome> evaluate_jobs(const models::RobotModel& model, const std::vector<Job>& jobs,
                                              const sim::EvaluationConfig& config, int threads) {
  std::vector<evolution::Outcome> outcomes(jobs.size());
  std::atomic<std::size_t> next{0};
  std::exception_ptr error;
  std::mutex error_mutex;
  const auto work = [&] {
    try {
      for (std::size_t i; (i = next++) < jobs.size();) {
        if (stop_signal()) return;
        outcomes[i] = sim::SimEvaluator(body_of(model, jobs[i].condition), config).evaluate(*jobs[i].genome);
      }
    } catch (...) {
      const std::lock_guard lock(error_mutex);
      error = std::current_exception();
    }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < std::min<int>(threads, static_cast<int>(jobs.size())); ++t) pool.emplace_back(work);
  work();
  for (auto& t : pool) t.join();
  if (error) std::rethrow_exception(error);
  return outcomes;
}

// `genome` on each condition.
std::vector<evolution::Outcome> evaluate_on_each(const models::RobotModel& model,
                                                 const std::vector<std::string>& conditions,
                                                 const evolution::Genome& genome,
                                                 const sim::EvaluationConfig& config, int threads) {
  std::vector<Job> jobs;
  for (const auto& c : conditions) jobs.push_back({c, &genome});
  return evaluate_jobs(model, jobs, config, threads);
}

std::string describe(const evolution::Outcome& o) {
  return fixed(o.distance_m, 3) + " m, " + (o.fell || o.diverged ? "falls" : "no fall");
}

// Conditions marked done: a finished run of kind evolve whose configuration is
// {"repertoire": {"condition", "minutes", "entry"}}, for this model.
struct Marker {
  double minutes = 0;
  std::string entry;
};
std::map<std::string, Marker> done_markers(const storage::Archive& archive, const std::string& model_hash) {
  std::map<std::string, Marker> done;
  std::map<std::int64_t, bool> of_model;  // body condition id -> of this model
  const auto runs = archive.runs(10000);
  for (auto it = runs.rbegin(); it != runs.rend(); ++it) {  // oldest first: the newest marker wins
    const storage::Run& run = *it;
    if (run.kind != storage::RunKind::evolve || run.status != storage::RunStatus::finished) continue;
    if (!run.body_condition_id) continue;
    const json config = json::parse(run.config_json, nullptr, false);
    if (!config.is_object() || !config.contains("repertoire") || !config["repertoire"].is_object()) continue;
    const json& r = config["repertoire"];
    if (!r.contains("condition") || !r["condition"].is_string() || !r.contains("minutes") ||
        !r["minutes"].is_number() || !r.contains("entry") || !r["entry"].is_string())
      continue;
    auto [known, inserted] = of_model.emplace(*run.body_condition_id, false);
    if (inserted) known->second = archive.body_condition(*run.body_condition_id).model_hash == model_hash;
    if (!known->second) continue;
    done[r["condition"].get<std::string>()] = {r["minutes"].get<double>(), r["entry"].get<std::string>()};
  }
  return done;
}

struct Evaluated {
  std::vector<Candidate> candidates;  // every genome evaluated on the condition, this simulator
  std::vector<std::string> texts;
  std::size_t best = 0;
};
std::optional<Evaluated> evaluated_on(const storage::Archive& archive, std::int64_t condition_id) {
  const auto ranked = archive.best({condition_id, storage::RankBy::distance, 10000, std::string(sim::sim_version())});
  if (ranked.empty()) return std::nullopt;
  Evaluated e;
  for (const auto& r : ranked) {
    e.candidates.push_back({r.genome.hash, daemon::to_outcome(r.evaluation.numbers)});
    e.texts.push_back(r.genome.text);
  }
  e.best = daemon::best_on_damaged_body(e.candidates);
  return e;
}

std::vector<std::string> split(const std::string& text, char separator) {
  std::vector<std::string> parts;
  std::string rest = text;
  while (!rest.empty()) {
    const auto at = rest.find(separator);
    if (const std::string part = trim(rest.substr(0, at)); !part.empty()) parts.push_back(part);
    rest = at == std::string::npos ? "" : rest.substr(at + 1);
  }
  return parts;
}

std::vector<std::string> reference_paths(const ArgParser& args) {
  auto paths = split(args.get_or("reference", default_reference()), ',');
  if (paths.empty()) throw UsageError("--reference: no genome file given");
  return paths;
}

// The reference walkers' content hashes, in the order given.
std::vector<std::string> reference_hashes(const ArgParser& args) {
  std::vector<std::string> hashes;
  for (const auto& path : reference_paths(args)) hashes.push_back(evolution::content_hash(evolution::load_genome_file(path)));
  return hashes;
}

// The options of the subcommands that read a repertoire from an archive (list, export).
ArgParser& archive_reading_options(ArgParser& args) {
  return args.option("archive", "FILE", "genome archive (default: " + storage::default_archive_path() + ")")
      .option("model", "FILE", "robot model (default: models/elvina.json)")
      .option("reference", "GENOME[,GENOME]", "the reference walker(s) (default: models/genomes/start.genome)");
}

// Does `regait evolve` of this binary take --seed-variants (warm start)?
bool evolve_takes_seed_variants(const std::string& exe) {
  daemon::ChildProcess child({exe, "evolve", "--help"}, 0);
  std::vector<std::string> out, err;
  const auto end = Clock::now() + std::chrono::seconds(20);
  while (!child.exited() && Clock::now() < end) child.poll(100, out, err);
  child.poll(0, out, err);
  for (const auto& line : out)
    if (line.find("--seed-variants") != std::string::npos) return true;
  return false;
}

std::string minutes_text(double seconds) { return fixed(seconds / 60.0, 1) + " min"; }

// --- one condition, on any rank ---------------------------------------------------------

// A condition to build, as rank 0 hands it to a rank (itself included).
struct ConditionJob {
  std::uint64_t k = 0;  // 1-based place in the build order: the directory DIR/<k>
  std::string condition;
  std::uint64_t seed = 0;
  std::vector<std::string> seeds;  // genome texts: the reference, then the nearest conditions' best
};

struct ConditionResult {
  bool ok = false;
  std::string failure;                 // how `regait evolve` ended and its last lines
  std::optional<std::string> best;     // DIR/<k>/best.genome
  std::optional<std::string> partial;  // a half-built best of this condition it was seeded with
};

// The messages of a build over ranks (tags).
enum : int { kAssign = 1, kResult = 2, kDone = 3 };

void put_optional(cluster::Writer& out, const std::optional<std::string>& text) {
  out.put(text.has_value());
  if (text) out.put(*text);
}

std::optional<std::string> get_optional(cluster::Reader& in) {
  if (!in.get<bool>()) return std::nullopt;
  return in.get_string();
}

std::string encode(const ConditionJob& job) {
  cluster::Writer out;
  out.put(job.k).put(job.condition).put(job.seed).put(static_cast<std::uint64_t>(job.seeds.size()));
  for (const auto& text : job.seeds) out.put(text);
  return out.take();
}

ConditionJob decode_job(const std::string& bytes) {
  cluster::Reader in(bytes);
  ConditionJob job;
  job.k = in.get<std::uint64_t>();
  job.condition = in.get_string();
  job.seed = in.get<std::uint64_t>();
  job.seeds.resize(in.get<std::uint64_t>());
  for (auto& text : job.seeds) text = in.get_string();
  return job;
}

std::string encode(const ConditionResult& result) {
  cluster::Writer out;
  out.put(result.ok).put(result.failure);
  put_optional(out, result.best);
  put_optional(out, result.partial);
  return out.take();
}

ConditionResult decode_result(const std::string& bytes) {
  cluster::Reader in(bytes);
  ConditionResult result;
  result.ok = in.get<bool>();
  result.failure = in.get_string();
  result.best = get_optional(in);
  result.partial = get_optional(in);
  return result;
}

// What every condition's `regait evolve` has in common.
struct ChildSetup {
  std::string exe;
  double minutes = 15;
  int threads = 1;
  std::optional<std::string> model;
  std::optional<long long> population;
  bool seed_variants = false;
  std::optional<std::string> archive;  // none: --no-archive (a build over ranks: rank 0 archives)
  fs::path out_dir;
};

std::optional<std::string> read_text(const fs::path& path) {
  std::ifstream in(path);
  if (!in) return std::nullopt;
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

// `regait evolve --faults C ...` for one condition in DIR/<k>, as a child process that
// poll() watches. Seeded with the job's genomes and, when DIR/<k> holds a best genome of
// the same condition from a build that stopped, with that one too.
class ConditionRun {
 public:
  ConditionRun(ConditionJob job, const ChildSetup& setup) : job_(std::move(job)) {
    const fs::path dir = setup.out_dir / std::to_string(job_.k);
    best_path_ = dir / "best.genome";
    fs::create_directories(dir / "seeds");
    const fs::path condition_file = dir / "condition.txt";
    const auto previous = read_text(condition_file);
    const bool same_condition = previous && trim(previous->substr(0, previous->find('\n'))) == job_.condition;
    std::vector<std::string> files;
    std::set<std::string> hashes;
    const auto add_seed = [&](const evolution::Genome& genome) {
      const std::string hash = evolution::content_hash(genome);
      if (!hashes.insert(hash).second) return false;
      const fs::path file = dir / "seeds" / (hash.substr(0, kShortHash) + ".genome");
      evolution::save_genome_file(genome, file.string());
      files.push_back(file.string());
      return true;
    };
    for (const auto& text : job_.seeds) add_seed(evolution::parse_genome(text));
    if (same_condition && fs::exists(best_path_)) {
      try {
        const evolution::Genome partial = evolution::load_genome_file(best_path_.string());
        if (add_seed(partial)) partial_ = evolution::to_text(partial);
      } catch (const std::exception& e) {
        log::warn("repertoire.partial_unreadable", {{"file", best_path_.string()}, {"error", e.what()}});
      }
    } else {
      std::error_code ignored;
      fs::remove(best_path_, ignored);
    }
    std::ofstream(condition_file) << job_.condition << "\n";

    std::string seed_list;
    for (const auto& f : files) seed_list += (seed_list.empty() ? "" : ",") + f;
    std::vector<std::string> args = {setup.exe, "evolve", "--faults", job_.condition, "--minutes",
                                     fixed(setup.minutes, 6), "--seed", std::to_string(job_.seed), "--threads",
                                     std::to_string(setup.threads), "--json-events", "--out", dir.string(),
                                     "--seed-genomes", seed_list};
    if (setup.archive) {
      args.insert(args.end(), {"--archive", *setup.archive});
    } else {
      args.push_back("--no-archive");
    }
    if (setup.model) args.insert(args.end(), {"--model", *setup.model});
    if (setup.population) args.insert(args.end(), {"--population", std::to_string(*setup.population)});
    if (setup.seed_variants) args.insert(args.end(), {"--seed-variants", "0.5"});
    log::info("repertoire.condition", {{"k", std::to_string(job_.k)}, {"condition", job_.condition},
                                       {"seeds", std::to_string(files.size())},
                                       {"nearest", std::to_string(job_.seeds.size() - 1)},
                                       {"partial", partial_ ? "yes" : "no"}, {"seed", std::to_string(job_.seed)}});
    // under mpirun the child is no rank of the job: it does not inherit the launcher's variables
    child_ = std::make_unique<daemon::ChildProcess>(args, 0, std::vector<std::string>{"OMPI_", "PMIX_", "PMI_"});
  }

  const ConditionJob& job() const noexcept { return job_; }

  // Waits up to `ms` for the child; its result once it has ended.
  std::optional<ConditionResult> poll(int ms) {
    std::vector<std::string> out, err;
    const std::optional<int> ended = child_->exited();
    child_->poll(ended ? 0 : ms, out, err);
    for (auto& line : err) {
      log::debug("repertoire.child", {{"line", line}});
      last_err_.push_back(std::move(line));
      if (last_err_.size() > 5) last_err_.erase(last_err_.begin());
    }
    if (!ended) return std::nullopt;
    ConditionResult result;
    result.ok = WIFEXITED(*ended) && WEXITSTATUS(*ended) == 0;
    if (!result.ok) {
      result.failure = "regait evolve " + daemon::describe_wait_status(*ended);
      for (const auto& line : last_err_) result.failure += "\n  " + line;
    }
    result.best = read_text(best_path_);
    result.partial = partial_;
    return result;
  }

  void stop() { child_->stop(10000); }

 private:
  ConditionJob job_;
  fs::path best_path_;
  std::optional<std::string> partial_;
  std::unique_ptr<daemon::ChildProcess> child_;
  std::vector<std::string> last_err_;
};

// A rank other than 0 of a build over ranks: builds what rank 0 hands it until told it
// is done. Returns its exit status.
int build_worker(cluster::Session& session, const ChildSetup& setup) {
  while (true) {
    const auto message = session.receive(std::chrono::milliseconds(200));
    if (!message) continue;
    if (message->tag == kDone) return 0;
    ConditionRun run(decode_job(message->bytes), setup);
    std::optional<ConditionResult> result;
    while (!(result = run.poll(200))) {
      if (stop_signal()) {
        run.stop();
        return 1;
      }
      if (const auto stop = session.receive(std::chrono::milliseconds(0)); stop && stop->tag == kDone) {
        run.stop();
        return 0;
      }
    }
    session.send(0, kResult, encode(*result));
  }
}

// --- build ----------------------------------------------------------------------------

int build_at_root(const ArgParser& args, cluster::Session* session, ChildSetup setup, std::uint64_t base_seed,
                  const std::string& archive_path);

int repertoire_build(int argc, char** argv) {
  ArgParser args("repertoire build",
                 "Evolves off-line the best walkers for a list of body conditions and records them\n"
                 "in the genome archive under their condition. Resumable: a condition is done once a\n"
                 "finished run marks it (kind evolve, config {\"repertoire\": {condition, minutes,\n"
                 "entry}}); a build started again skips the conditions done for the same\n"
                 "--minutes-per-condition, and a condition stopped half-way starts again, seeded\n"
                 "also with its partial DIR/<k>/best.genome.\n"
                 "\n"
                 "First the reference genome is evaluated on every condition (written to the\n"
                 "archive: the daemon knows in advance how the walker it runs does on each); the\n"
                 "conditions it does worst on are built first. Then, per condition C not done:\n"
                 "'regait evolve --faults C --minutes M --seed S+k --threads N --archive A\n"
                 "--json-events --out DIR/<k> --seed-genomes REFERENCE,NEAREST...' runs as a child\n"
                 "process (seeded with the reference and the best genomes of the 3 nearest\n"
                 "conditions already built; --seed-variants 0.5 when evolve has it); the reference,\n"
                 "the child's best genome and the seeds are evaluated on C with the daemon's\n"
                 "deterministic evaluation and archived; the condition's entry is its best genome\n"
                 "by the damaged-body ranking (no fall > walks >= 0.2 m > farther). One line per\n"
                 "condition on stderr. Ctrl-C or SIGTERM stops the child and exits (status 1);\n"
                 "the same command continues.\n"
                 "\n"
                 "Default conditions (without --conditions or --only): per leg joint, locked at the\n"
                 "15th, 50th and 85th percentile of the reference's commands during its 20-s\n"
                 "evaluation on the intact body, limp, weak@0.3, weak@0.6, offset@20, offset@-20;\n"
                 "each shoulder locked at its start pose.");
  args.positional("", "", 0, 0)
      .option("model", "FILE", "robot model (default: models/elvina.json), without faults")
      .option("conditions", "FILE", "one fault spec per line (docs/faults.md), '#' comments, blank lines ignored")
      .option("only", "SPEC;SPEC", "build exactly these conditions (each a single fault; ';' separates them)")
      .option("minutes-per-condition", "M", "evolution minutes per condition (default 15)")
      .option("archive", "FILE", "genome archive (default: " + storage::default_archive_path() + ")")
      .option("threads", "N", "evaluation threads of each evolution and of the checks (default: all cores)")
      .option("seed", "N", "base seed: condition k evolves with seed N+k (default 1)")
      .option("population", "N", "population size of each evolution (default: the preset's)")
      .option("reference", "GENOME", "the reference walker (default: models/genomes/start.genome)")
      .option("out", "DIR", "the evolutions' output directories DIR/<k> (default: runs/repertoire)")
      .flag("dry-run", "print the conditions, in build order, with the reference's outcome on each; evolve nothing");
  if (!args.parse(argc, argv)) return 0;
  if (args.has("only") && args.has("conditions")) throw UsageError("give --conditions or --only, not both");
  const double minutes = args.get_double("minutes-per-condition", 15.0, 1e-3, 1e6);
  const CatchStopSignals catch_signals(/*second_ends_process=*/false);
  // under mpirun or srun: one condition per rank at a time, rank 0 hands them out and
  // archives (docs/cluster.md)
  std::unique_ptr<cluster::Session> session;
  if (cluster::launched_by_mpi()) session = std::make_unique<cluster::Session>([] { return stop_signal() != 0; });
  const bool distributed = session && session->size() > 1;
  const int hardware = std::max(1u, std::thread::hardware_concurrency());
  const int threads = static_cast<int>(
      args.get_int("threads", std::max(1, hardware / (session ? session->local_size() : 1)), 1, 256));
  const auto base_seed = static_cast<std::uint64_t>(args.get_int("seed", 1, 0, INT64_MAX / 2));
  ChildSetup setup;
  setup.minutes = minutes;
  setup.threads = threads;
  setup.model = args.get("model");
  if (args.has("population")) setup.population = args.get_int("population", 0, 8, 1'000'000);
  setup.out_dir = args.get_or("out", "runs/repertoire");
  const std::string archive_path = args.get_or("archive", storage::default_archive_path());
  if (!distributed) setup.archive = archive_path;
  try {
    if (distributed && session->rank() != 0) {
      if (args.has("dry-run")) return 0;
      setup.exe = self_exe();
      setup.seed_variants = evolve_takes_seed_variants(setup.exe);
      const int status = build_worker(*session, setup);
      // stopped by a signal to this rank alone: rank 0 would wait for its condition
      if (status != 0) session->abort(status);
      return status;
    }
    const int status = build_at_root(args, session.get(), setup, base_seed, archive_path);
    if (distributed && stop_signal()) session->abort(status);  // the ranks still building end with it
    return status;
  } catch (const cluster::Interrupted&) {
    std::cerr << "repertoire: stopped by " << (stop_signal() == SIGINT ? "SIGINT" : "SIGTERM")
              << " (under mpirun: the job was stopped or another rank ended); the same command continues\n";
    if (distributed) session->abort(1);
    return 1;
  } catch (const std::exception& e) {
    if (!distributed) throw;
    // the other ranks wait for this one: end the job
    std::cerr << "regait repertoire build: rank " << session->rank() << " of " << session->size() << " on "
              << session->host() << ": " << e.what() << "\n";
    session->abort(2);
  }
}

int build_at_root(const ArgParser& args, cluster::Session* session, ChildSetup setup, std::uint64_t base_seed,
                  const std::string& archive_path) {
  const bool distributed = session && session->size() > 1;
  const double minutes = setup.minutes;
  const int threads = setup.threads;
  const fs::path out_dir = setup.out_dir;
  const std::string reference_path = args.get_or("reference", default_reference());
  const auto model = intact_model(args);
  const evolution::Genome reference = evolution::load_genome_file(reference_path);
  const std::string reference_hash = evolution::content_hash(reference);
  const sim::EvaluationConfig evaluation = daemon::repertoire_evaluation();
  const std::string model_hash = models::intact_content_hash(*model);

  std::vector<std::string> conditions;
  if (args.has("only")) {
    for (const auto& spec : split(*args.get("only"), ';')) {
      try {
        const std::string c = checked_condition(*model, spec);
        if (std::find(conditions.begin(), conditions.end(), c) == conditions.end()) conditions.push_back(c);
      } catch (const models::FaultError& e) {
        throw UsageError(std::string("--only: ") + e.what());
      }
    }
    if (conditions.empty()) throw UsageError("--only: no condition given");
  } else if (args.has("conditions")) {
    conditions = read_conditions_file(*args.get("conditions"), *model);
  } else {
    conditions = default_conditions(model, reference, evaluation);
  }

  // the ranks still building, told to stop when rank 0 ends early
  std::set<int> workers;
  if (distributed) {
    for (int r = 1; r < session->size(); ++r) workers.insert(r);
  }
  const auto release_workers = [&] {
    for (int r : workers) session->send(r, kDone, "");
    workers.clear();
  };
  const auto stopped = [&](std::size_t done, std::size_t total) {
    std::cerr << "repertoire: stopped by " << (stop_signal() == SIGINT ? "SIGINT" : "SIGTERM") << " with " << done
              << " of " << total << " conditions done; the same command continues\n";
    return 1;
  };

  // The reference on every condition, worst first.
  const auto started = Clock::now();
  const std::vector<evolution::Outcome> reference_outcomes =
      evaluate_on_each(*model, conditions, reference, evaluation, threads);
  if (stop_signal()) return stopped(0, conditions.size());
  std::vector<std::size_t> order(conditions.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  const daemon::RecoveryPolicyConfig policy;
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    const auto& oa = reference_outcomes[a];
    const auto& ob = reference_outcomes[b];
    const int c = daemon::compare_on_damaged_body(oa, ob, policy, 0.0);
    if (c != 0) return c < 0;
    return oa.distance_m < ob.distance_m;
  });
  log::info("repertoire.reference", {{"conditions", std::to_string(conditions.size())},
                                     {"reference", reference_hash.substr(0, kShortHash)},
                                     {"ranks", std::to_string(session ? session->size() : 1)},
                                     {"seconds", fixed(std::chrono::duration<double>(Clock::now() - started).count(), 1)}});

  if (args.has("dry-run")) {
    release_workers();
    std::cout << std::left << std::setw(5) << "k" << std::setw(34) << "condition" << std::right << std::setw(12)
              << "reference_m" << "  fell\n";
    for (std::size_t k = 0; k < order.size(); ++k) {
      const auto& o = reference_outcomes[order[k]];
      std::cout << std::left << std::setw(5) << k + 1 << std::setw(34) << conditions[order[k]] << std::right
                << std::setw(12) << fixed(o.distance_m, 3) << "  " << (o.fell || o.diverged ? "yes" : "no") << "\n";
    }
    std::cout << conditions.size() << " conditions, ~" << fixed(minutes * static_cast<double>(conditions.size()), 0)
              << " minutes of evolution\n";
    return 0;
  }

  storage::Archive::Options options;
  options.create_directories = !args.has("archive");
  storage::Archive archive(archive_path, options);
  {
    std::vector<storage::ConditionEvaluation> rows;
    for (std::size_t i = 0; i < conditions.size(); ++i) {
      rows.push_back({model_hash, model->name, conditions[i], reference_hash, sim::sim_version(),
                      daemon::to_numbers(reference_outcomes[i])});
    }
    const storage::GenomeRecord reference_record = daemon::genome_record(reference);
    archive.write_condition_evaluations(std::span(&reference_record, 1), rows);
  }

  setup.exe = self_exe();
  setup.seed_variants = evolve_takes_seed_variants(setup.exe);
  const auto markers = done_markers(archive, model_hash);
  std::set<std::string> done;
  for (const auto& c : conditions) {
    const auto it = markers.find(c);
    if (it != markers.end() && it->second.minutes == minutes) done.insert(c);
  }
  const std::size_t total = conditions.size();
  const std::size_t skipped = done.size();
  if (skipped > 0) std::cerr << "repertoire: " << skipped << " of " << total << " conditions already done\n";
  double built_seconds = 0;
  int built = 0;
  fs::create_directories(out_dir);

  // A condition's job: seeded with the reference and the best genomes of the nearest
  // conditions built so far.
  const auto job_of = [&](std::size_t k) {
    const std::string& condition = conditions[order[k]];
    ConditionJob job{k + 1, condition, base_seed + k + 1, {evolution::to_text(reference)}};
    int nearest = 0;
    for (const auto& near : archive.nearest_body_conditions(model_hash, condition, 10000)) {
      if (nearest >= kNearestSeeds) break;
      const auto marker = markers.find(near.condition.faults);
      const bool built_now = done.count(near.condition.faults) > 0;
      if (marker == markers.end() && !built_now) continue;
      if (near.condition.faults == condition) continue;
      const auto evaluated = evaluated_on(archive, near.condition.id);
      if (!evaluated) continue;
      job.seeds.push_back(evaluated->texts[evaluated->best]);
      ++nearest;
    }
    return job;
  };

  // A condition evolved: the reference, the child's best and the seeds, evaluated as the
  // daemon does, archived; its entry marked. False if the evolution failed.
  const auto complete = [&](const ConditionJob& job, const ConditionResult& result,
                            std::chrono::steady_clock::time_point condition_started) {
    if (!result.ok) {
      std::cerr << "repertoire: condition " << job.condition << ": " << result.failure << "\n";
      return false;
    }
    const std::size_t i = order[job.k - 1];
    const std::string& condition = job.condition;
    const auto body = body_of(*model, condition);
    const sim::SimEvaluator evaluator(body, evaluation);
    std::vector<storage::GenomeRecord> genomes;
    std::vector<storage::ConditionEvaluation> rows;
    std::set<std::string> evaluated_hashes = {reference_hash};
    const auto evaluate = [&](const evolution::Genome& genome, const evolution::Outcome* known) {
      genomes.push_back(daemon::genome_record(genome));
      const evolution::Outcome o = known ? *known : evaluator.evaluate(genome);
      rows.push_back({model_hash, model->name, condition, genomes.back().hash, sim::sim_version(),
                      daemon::to_numbers(o)});
    };
    const auto evaluate_text = [&](const std::string& text) {
      const evolution::Genome genome = evolution::parse_genome(text);
      if (evaluated_hashes.insert(evolution::content_hash(genome)).second) evaluate(genome, nullptr);
    };
    evaluate(reference, &reference_outcomes[i]);
    for (std::size_t s = 1; s < job.seeds.size(); ++s) evaluate_text(job.seeds[s]);
    if (result.partial) evaluate_text(*result.partial);
    if (result.best) evaluate_text(*result.best);
    archive.write_condition_evaluations(genomes, rows);
    const auto condition_id = archive.find_body_condition(model_hash, condition);
    const auto evaluated = evaluated_on(archive, condition_id->id);
    const Candidate& entry = evaluated->candidates[evaluated->best];

    const json marker = {{"repertoire", {{"condition", condition}, {"minutes", minutes}, {"entry", entry.genome_hash}}}};
    const std::int64_t run = archive.start_run({storage::RunKind::evolve, marker.dump(), condition_id->id, job.seed});
    archive.end_run(run, storage::RunStatus::finished, entry.genome_hash);
    done.insert(condition);

    ++built;
    const double seconds = std::chrono::duration<double>(Clock::now() - condition_started).count();
    built_seconds += seconds;
    const std::size_t left = total - done.size();
    std::cerr << "repertoire " << job.k << "/" << total << " " << condition << ": " << describe(entry.outcome)
              << " (reference walker " << fixed(reference_outcomes[i].distance_m, 3) << " m"
              << (reference_outcomes[i].fell || reference_outcomes[i].diverged ? ", falls" : "") << ") in "
              << minutes_text(seconds) << ", " << left << " left";
    // with R ranks at work, R conditions are built at a time
    const double at_once = distributed ? static_cast<double>(session->size()) : 1.0;
    if (left > 0) std::cerr << " ~" << minutes_text(built_seconds / built * static_cast<double>(left) / at_once);
    std::cerr << std::endl;
    return true;
  };

  // Hand the conditions out in build order, one to each free rank (this one too), and
  // complete them as they come back.
  std::size_t next = 0;
  const auto next_job = [&]() -> std::optional<std::size_t> {
    while (next < order.size() && done.count(conditions[order[next]])) ++next;
    if (next == order.size()) return std::nullopt;
    return next++;
  };
  std::optional<ConditionRun> local;
  Clock::time_point local_started;
  std::map<int, std::pair<ConditionJob, Clock::time_point>> remote;  // rank -> its condition
  std::set<int> idle = workers;
  bool failed = false;
  try {
    while (!failed) {
      if (stop_signal()) {
        if (local) local->stop();
        release_workers();
        return stopped(done.size(), total);
      }
      if (!local) {
        if (const auto k = next_job()) {
          local_started = Clock::now();
          local.emplace(job_of(*k), setup);
        }
      }
      while (!idle.empty()) {
        const auto k = next_job();
        if (!k) break;
        const int rank = *idle.begin();
        idle.erase(idle.begin());
        ConditionJob job = job_of(*k);
        log::info("repertoire.assign", {{"k", std::to_string(job.k)}, {"condition", job.condition},
                                        {"rank", std::to_string(rank)}});
        session->send(rank, kAssign, encode(job));
        remote.emplace(rank, std::pair(std::move(job), Clock::now()));
      }
      if (!local && remote.empty()) break;
      if (local) {
        if (const auto result = local->poll(100)) {
          failed = !complete(local->job(), *result, local_started);
          local.reset();
        }
      } else {
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
      }
      while (distributed && !failed) {
        const auto message = session->receive(std::chrono::milliseconds(0));
        if (!message) break;
        const auto it = remote.find(message->from);
        if (message->tag != kResult || it == remote.end()) {
          throw std::runtime_error("unexpected message (tag " + std::to_string(message->tag) + ") from rank " +
                                   std::to_string(message->from));
        }
        const auto [job, condition_started] = it->second;
        remote.erase(it);
        idle.insert(message->from);
        failed = !complete(job, decode_result(message->bytes), condition_started);
      }
    }
  } catch (const cluster::Interrupted&) {
    if (local) local->stop();
    return stopped(done.size(), total);
  }
  if (failed) {
    if (local) local->stop();
    // the other ranks may be half-way through a condition or a reply: end the job
    if (distributed) session->abort(1);
    return 1;
  }
  release_workers();
  std::cout << "repertoire: " << total << " conditions done (" << built << " built now, " << skipped
            << " before) in " << archive.path() << "\n";
  return 0;
}

// --- list -----------------------------------------------------------------------------

storage::Archive open_read_only(const ArgParser& args) {
  storage::Archive::Options options;
  options.mode = storage::Archive::Mode::read_only;
  return storage::Archive(args.get_or("archive", storage::default_archive_path()), options);
}

int repertoire_list(int argc, char** argv) {
  ArgParser args("repertoire list",
                 "Per body condition of the model in the archive: the best genome on it (the\n"
                 "damaged-body ranking: no fall > walks >= 0.2 m > farther) with its distance in\n"
                 "the 20-s evaluation and whether it falls, the reference walker's outcome, the\n"
                 "best alternative (the best other genome), how many genomes were evaluated, and\n"
                 "whether a build marked the condition done (for how many minutes). This\n"
                 "simulator's evaluations only.");
  archive_reading_options(args.positional("", "", 0, 0));
  if (!args.parse(argc, argv)) return 0;
  const auto model = intact_model(args);
  const std::vector<std::string> hashes = reference_hashes(args);
  const std::set<std::string> references(hashes.begin(), hashes.end());
  const storage::Archive archive = open_read_only(args);
  const std::string model_hash = models::intact_content_hash(*model);
  auto conditions = archive.nearest_body_conditions(model_hash, "", 10000);
  std::sort(conditions.begin(), conditions.end(),
            [](const auto& a, const auto& b) { return a.condition.faults < b.condition.faults; });
  const auto markers = done_markers(archive, model_hash);
  std::cout << std::left << std::setw(30) << "condition" << std::setw(14) << "best" << std::right << std::setw(11)
            << "distance_m" << std::setw(6) << "fell" << std::setw(13) << "reference_m" << std::setw(6) << "fell"
            << "  " << std::left << std::setw(14) << "alternative" << std::right << std::setw(8) << "alt_m"
            << std::setw(9) << "genomes" << "  done\n";
  int rows = 0;
  for (const auto& near : conditions) {
    const auto e = evaluated_on(archive, near.condition.id);
    if (!e) continue;
    ++rows;
    const auto& best = e->candidates[e->best];
    const auto fell = [](const evolution::Outcome& o) { return o.fell || o.diverged ? "yes" : "no"; };
    std::optional<std::size_t> reference, alternative;
    for (std::size_t i = 0; i < e->candidates.size(); ++i) {
      if (references.count(e->candidates[i].genome_hash) && !reference) reference = i;
    }
    {
      std::vector<Candidate> others;
      std::vector<std::size_t> index;
      for (std::size_t i = 0; i < e->candidates.size(); ++i) {
        if (i == e->best) continue;
        others.push_back(e->candidates[i]);
        index.push_back(i);
      }
      if (!others.empty()) alternative = index[daemon::best_on_damaged_body(others)];
    }
    const std::string label = near.condition.faults.empty() ? "(intact)" : near.condition.faults;
    std::cout << std::left << std::setw(30) << label << std::setw(14) << best.genome_hash.substr(0, kShortHash)
              << std::right << std::setw(11) << fixed(best.outcome.distance_m, 3) << std::setw(6) << fell(best.outcome);
    if (reference) {
      const auto& o = e->candidates[*reference].outcome;
      std::cout << std::setw(13) << fixed(o.distance_m, 3) << std::setw(6) << fell(o);
    } else {
      std::cout << std::setw(13) << "-" << std::setw(6) << "-";
    }
    std::cout << "  " << std::left << std::setw(14)
              << (alternative ? e->candidates[*alternative].genome_hash.substr(0, kShortHash) : std::string("-"))
              << std::right << std::setw(8)
              << (alternative ? fixed(e->candidates[*alternative].outcome.distance_m, 3) : std::string("-"))
              << std::setw(9) << e->candidates.size() << "  ";
    if (const auto m = markers.find(near.condition.faults); m != markers.end()) {
      std::cout << "yes (" << fixed(m->second.minutes, 2) << " min)";
    } else {
      std::cout << "no";
    }
    std::cout << "\n";
  }
  if (rows == 0) std::cerr << "repertoire list: nothing evaluated for model '" << model->name << "' in " << archive.path() << "\n";
  return 0;
}

// --- add ------------------------------------------------------------------------------

int repertoire_add(int argc, char** argv) {
  ArgParser args("repertoire add",
                 "Evaluates walkers on every body condition of the model the archive has evaluations\n"
                 "on (this simulator) and writes the evaluations, so that the daemon's repertoire and\n"
                 "'export' choose each condition's best among them: each GENOME given (an evolution's\n"
                 "best.genome, say) and its mirror image; and, unless --no-mirror, on every condition\n"
                 "the mirror image of the best genome of its mirrored condition (a walker for\n"
                 "knee_l:locked@98 is tried on knee_r:locked@98). The mirror image of a genome walks\n"
                 "its gait with left and right exchanged (docs/repertoire.md, \"Mirror images\").\n"
                 "Evaluations the archive has already are not made again. One line per condition\n"
                 "whose best changed.");
  args.positional("GENOME", "genome files to add", 0, 1000)
      .option("archive", "FILE", "genome archive (default: " + storage::default_archive_path() + ")")
      .option("model", "FILE", "robot model (default: models/elvina.json)")
      .option("threads", "N", "evaluation threads (default: all cores)")
      .flag("no-mirror", "do not try each condition's mirrored best on it");
  if (!args.parse(argc, argv)) return 0;
  const auto model = intact_model(args);
  const int hardware = std::max(1u, std::thread::hardware_concurrency());
  const int threads = static_cast<int>(args.get_int("threads", hardware, 1, 256));
  const evolution::JointLayout layout = sim::joint_layout(*model);
  const sim::EvaluationConfig evaluation = daemon::repertoire_evaluation();
  const std::string model_hash = models::intact_content_hash(*model);
  // the genomes and their mirror images (the files first: a bad one changes nothing)
  std::vector<evolution::Genome> given;
  for (const auto& path : args.positionals()) {
    given.push_back(evolution::load_genome_file(path));
    if (const auto image = evolution::mirror_image(given.back(), layout)) given.push_back(*image);
  }
  const std::string path = args.get_or("archive", storage::default_archive_path());
  if (!fs::exists(path))
    throw std::runtime_error("archive '" + path + "' does not exist; run 'regait repertoire build' or 'import' first");
  storage::Archive archive(path);

  struct Condition {
    std::string faults;
    Evaluated before;
    std::set<std::string> evaluated;  // genome hashes
  };
  std::vector<Condition> conditions;
  for (const auto& near : archive.nearest_body_conditions(model_hash, "", 10000)) {
    auto e = evaluated_on(archive, near.condition.id);
    if (!e) continue;
    Condition c{near.condition.faults, std::move(*e), {}};
    for (const auto& candidate : c.before.candidates) c.evaluated.insert(candidate.genome_hash);
    conditions.push_back(std::move(c));
  }
  if (conditions.empty())
    throw std::runtime_error("archive '" + archive.path() + "': no condition of model '" + model->name +
                             "' has an evaluation; run 'regait repertoire build' or 'import' first");
  std::sort(conditions.begin(), conditions.end(), [](const auto& a, const auto& b) { return a.faults < b.faults; });
  std::map<std::string, std::size_t> index;  // condition -> its place in `conditions`
  for (std::size_t i = 0; i < conditions.size(); ++i) index[conditions[i].faults] = i;

  // each condition's mirrored best, mirrored back
  std::vector<evolution::Genome> images;
  std::vector<std::pair<std::size_t, std::size_t>> image_of;  // (condition, images index)
  if (!args.has("no-mirror")) {
    images.reserve(conditions.size());  // at most one per condition: the jobs below point into it
    for (std::size_t i = 0; i < conditions.size(); ++i) {
      const std::string mirrored =
          models::mirror_faults(*model, models::FaultSet::parse(conditions[i].faults)).to_string();
      const auto m = index.find(mirrored);
      if (m == index.end() || m->second == i) continue;
      const Evaluated& other = conditions[m->second].before;
      if (const auto image = evolution::mirror_image(evolution::parse_genome(other.texts[other.best]), layout)) {
        images.push_back(*image);
        image_of.emplace_back(i, images.size() - 1);
      }
    }
  }
  std::vector<Job> jobs;
  const auto add_job = [&](std::size_t c, const evolution::Genome& genome) {
    if (!conditions[c].evaluated.insert(evolution::content_hash(genome)).second) return;
    jobs.push_back({conditions[c].faults, &genome});
  };
  for (std::size_t c = 0; c < conditions.size(); ++c)
    for (const auto& g : given) add_job(c, g);
  for (const auto& [c, i] : image_of) add_job(c, images[i]);

  clear_stop_signal();
  const auto outcomes = evaluate_jobs(*model, jobs, evaluation, threads);
  std::vector<storage::GenomeRecord> genomes;  // each genome once, however many conditions it was tried on
  std::map<const evolution::Genome*, std::string> hash_of;
  std::vector<storage::ConditionEvaluation> rows;
  for (std::size_t j = 0; j < jobs.size(); ++j) {
    auto [it, first] = hash_of.try_emplace(jobs[j].genome);
    if (first) {
      genomes.push_back(daemon::genome_record(*jobs[j].genome));
      it->second = genomes.back().hash;
    }
    rows.push_back({model_hash, model->name, jobs[j].condition, it->second, sim::sim_version(),
                    daemon::to_numbers(outcomes[j])});
  }
  if (!rows.empty()) archive.write_condition_evaluations(genomes, rows);

  int improved = 0;
  for (const auto& c : conditions) {
    const auto id = archive.find_body_condition(model_hash, c.faults);
    const auto after = evaluated_on(archive, id->id);
    const Candidate& was = c.before.candidates[c.before.best];
    const Candidate& now = after->candidates[after->best];
    if (now.genome_hash == was.genome_hash) continue;
    ++improved;
    std::cout << c.faults << ": " << describe(now.outcome) << " by " << now.genome_hash.substr(0, kShortHash)
              << " (was " << describe(was.outcome) << ")\n";
  }
  std::cout << "repertoire add: " << rows.size() << " evaluations on " << conditions.size() << " conditions; "
            << improved << " with a better best, in " << archive.path() << "\n";
  return 0;
}

// --- export / import ------------------------------------------------------------------

int repertoire_export(int argc, char** argv) {
  ArgParser args("repertoire export",
                 "Writes the repertoire file (docs/repertoire.md): for every body condition of the\n"
                 "model on which a reference walker has an evaluation (this simulator), the best\n"
                 "genome on it (role \"best\") and each reference's outcome on it (role\n"
                 "\"reference\"), with the genomes' texts and the evaluation configuration. Sorted,\n"
                 "deterministic, written atomically (temporary file + rename).");
  archive_reading_options(args.positional("", "", 0, 0))
      .option("out", "FILE", "where to write (default: models/repertoire/<model name>.json)");
  if (!args.parse(argc, argv)) return 0;
  const auto model = intact_model(args);
  const std::vector<std::string> references = reference_hashes(args);
  const storage::Archive archive = open_read_only(args);
  const daemon::RepertoireFile repertoire = daemon::collect_repertoire(archive, *model, references);
  if (repertoire.entries.empty()) {
    throw std::runtime_error("archive '" + archive.path() + "': no condition of model '" + model->name +
                             "' has an evaluation of the reference walker; run 'regait repertoire build' first");
  }
  const fs::path out = args.get_or("out", "models/repertoire/" + model->name + ".json");
  if (out.has_parent_path()) fs::create_directories(out.parent_path());
  daemon::write_repertoire_file(repertoire, out.string());
  std::set<std::string> conditions;
  for (const auto& e : repertoire.entries) conditions.insert(e.condition);
  std::cout << "wrote " << repertoire.entries.size() << " entries for " << conditions.size() << " conditions to "
            << out.string() << "\n";
  return 0;
}

int repertoire_import(int argc, char** argv) {
  ArgParser args("repertoire import",
                 "Reads a repertoire file into the archive: checks its format and version, the\n"
                 "model's content hash against --model's, each genome's text against its content\n"
                 "hash and the evaluation configuration against this regait's, and refuses the\n"
                 "whole file (nothing written) on any mismatch. Outcomes of another simulator\n"
                 "version are recomputed on this one. Genomes, body conditions and evaluations are\n"
                 "written in one transaction; importing a file again changes nothing.");
  args.positional("FILE", "a file written by 'regait repertoire export'")
      .option("archive", "FILE", "genome archive (default: " + storage::default_archive_path() + ")")
      .option("model", "FILE", "robot model (default: models/elvina.json)");
  if (!args.parse(argc, argv)) return 0;
  const auto model = intact_model(args);
  daemon::read_repertoire_file(args.positionals().at(0));  // a bad file creates no archive
  storage::Archive::Options options;
  options.create_directories = !args.has("archive");
  storage::Archive archive(args.get_or("archive", storage::default_archive_path()), options);
  const auto result = daemon::import_repertoire_file(archive, *model, args.positionals().at(0));
  if (result.reevaluated) {
    std::cout << "the file's outcomes are of simulator " << result.file_sim_version << ", this one is "
              << sim::sim_version() << ": re-evaluated every genome on its condition\n";
  }
  std::cout << "imported " << result.entries << " entries for " << result.conditions << " conditions into "
            << archive.path() << ": " << result.genomes_added << " new genomes, " << result.evaluations_written
            << " evaluations written\n";
  return 0;
}

struct Subcommand {
  const char* name;
  int (*run)(int, char**);
};
constexpr Subcommand kSubcommands[] = {
    {"build", repertoire_build},
    {"list", repertoire_list},
    {"add", repertoire_add},
    {"export", repertoire_export},
    {"import", repertoire_import},
};

}  // namespace

int cmd_repertoire(int argc, char** argv) {
  if (argc < 1 || std::strcmp(argv[0], "--help") == 0 || std::strcmp(argv[0], "help") == 0) {
    (argc < 1 ? std::cerr : std::cout) << kUsage;
    return argc < 1 ? 2 : 0;
  }
  for (const Subcommand& sub : kSubcommands) {
    if (std::strcmp(argv[0], sub.name) == 0) return sub.run(argc - 1, argv + 1);
  }
  throw UsageError(std::string("unknown subcommand '") + argv[0] + "' (build, list, add, export, import)");
}

}  // namespace regait::cli
