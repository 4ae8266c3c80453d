#include <chrono>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <thread>
#include <vector>

#include "base/log.hpp"
#include "cli/cli_args.hpp"
#include "cli/commands.hpp"
#include "cli/evolve_islands.hpp"
#include "cluster/session.hpp"
#include "cli/on_robot.hpp"
#include "cli/run_recorder.hpp"
#include "cli/stop_signal.hpp"
#include "evolution/steady_state.hpp"
#include "sim/evaluation.hpp"
#include "sim/run_config.hpp"

namespace regait::cli {

namespace {

using Clock = std::chrono::steady_clock;

}  // namespace

void write_json_file(const std::filesystem::path& path, const nlohmann::json& value) {
  const std::filesystem::path tmp = path.string() + ".tmp";
  {
    std::ofstream out(tmp);
    out << value.dump(2) << "\n";
    if (!out) throw std::runtime_error(path.string() + ": cannot write");
  }
  std::filesystem::rename(tmp, path);
}

int cmd_evolve(int argc, char** argv) {
  ArgParser args("evolve",
                 "Evolves a walking controller by steady-state tournament (the paper's Table 2)\n"
                 "on the simulated robot, or continues evolving one on the robot (--on robot, the\n"
                 "paper's phase 2: from the seed genomes, default the shipped walker, each\n"
                 "candidate walks on the robot's HAL, measured by its own odometry). Prints a\n"
                 "progress line every second (stderr) and what it found at the end (stdout);\n"
                 "Ctrl-C stops cleanly and keeps everything. Writes DIR/stats.csv, DIR/best.genome,\n"
                 "DIR/config.json, DIR/summary.json (and on the robot DIR/trials.csv), and records\n"
                 "the run in the genome archive (docs/archive.md).");
  args.positional("", "", 0, 0)
      .option("config", "NAME|FILE", "configuration preset (default, paper) or JSON file")
      .option("seed", "N", "random seed (default 1); the same seed gives the same run")
      .option("tournaments", "N", "stop after N tournaments")
      .option("minutes", "M", "stop after M minutes")
      .option("until-distance", "M", "stop once the best genome walks M m in its evaluation without falling")
      .option("threads", "N", "evaluation threads (default: all cores); results do not depend on it")
      .option("population", "N", "population size (overrides the configuration)")
      .option("model", "FILE", "robot model (default: models/elvina.json)")
      .option("faults", "SPEC", "evolve on the damaged model: a canonical fault string or a JSON file (docs/faults.md)")
      .option("seed-genomes", "FILE[,FILE...]", "genome files that fill the first slots of the initial population")
      .option("seed-variants", "F", "warm start: share 0..1 of the rest of the initial population made of\n"
                                    "      variants of the seed genomes (1-3 point mutations each; evolution.seed_variants)")
      .option("out", "DIR", "output directory (default: runs/seed-N)")
      .option("archive", "FILE", "genome archive to record the run in (default: " +
                                     storage::default_archive_path() + ")")
      .flag("no-archive", "do not record the run in an archive")
      .flag("json-events", "for programs: one JSON line on stdout per event instead of the closing\n"
                           "      summary: {\"event\":\"best\",...} at each new best, {\"event\":\"finished\",...}\n"
                           "      at the end (the daemon's recovery reads them)")
      .flag("quiet", "no progress lines, no closing summary")
      .flag("islands", "the island model over the ranks of an MPI job (mpirun -np N regait evolve --islands):\n"
                       "      one population per rank, --population and --tournaments in all; rank 0 writes\n"
                       "      DIR and the archive, DIR/island-R/stats.csv per rank (docs/cluster.md)")
      .option("migration-interval", "T", "with --islands: tournaments of each island between migrations (default 50)")
      .option("migrants", "K", "with --islands: the best K of each island go to the next rank (default 4)");
  add_robot_options(args, "there the population defaults to 30: the seed genomes (default the\n"
                          "      shipped walker) and variants of them");
  if (!args.parse(argc, argv)) return 0;
  if (args.has("tournaments") && args.has("minutes"))
    throw UsageError("give --tournaments or --minutes, not both");
  if (args.has("archive") && args.has("no-archive"))
    throw UsageError("give --archive or --no-archive, not both");

  const bool islands = args.has("islands");
  if (!islands && (args.has("migration-interval") || args.has("migrants")))
    throw UsageError("--migration-interval and --migrants need --islands");
  if (!islands && cluster::launched_ranks() > 1)
    throw UsageError("started by mpirun with " + std::to_string(cluster::launched_ranks()) +
                     " ranks: give --islands (without it every rank would run the same evolution into the same files)");
  const bool on_robot = robot_requested(args, {"tournaments", "minutes"});
  if (islands && on_robot) throw UsageError("--islands evolves in simulation; give it without --on robot");
  const std::uint64_t max_trials = trials_limit(args);
  sim::RunConfig config = sim::load_run_config(args.get_or("config", "default"));
  if (on_robot) {
    // one robot, tens of trials: a small population of variants of a walker, one
    // tournament at a time (docs/gait-evolution.md, "On the robot")
    config.evolution.population_size = 30;
    config.evolution.seed_variants = 1;
    config.evolution.batch_tournaments = 1;
  }
  if (args.has("population"))
    config.evolution.population_size = static_cast<int>(args.get_int("population", 0, 8, 1'000'000));
  if (args.has("seed-variants")) config.evolution.seed_variants = args.get_double("seed-variants", 0, 0, 1);
  evolution::validate(config.evolution);
  const auto seed = static_cast<std::uint64_t>(args.get_int("seed", 1, 0, INT64_MAX));
  const int hardware = std::max(1u, std::thread::hardware_concurrency());
  const int threads = on_robot ? 1 : static_cast<int>(args.get_int("threads", hardware, 1, 256));
  const auto max_tournaments = static_cast<std::uint64_t>(args.get_int("tournaments", 0, 1, INT64_MAX));
  const double max_minutes = args.get_double("minutes", 0, 0, 1e7);
  const double until_distance = args.get_double("until-distance", 0, 0, 1e6);
  const std::filesystem::path out_dir = args.get_or("out", "runs/seed-" + std::to_string(seed));
  const std::string model_path = args.get_or("model", default_model_path());
  const auto model = load_model_with_faults(model_path, args.get_or("faults", ""));

  std::vector<evolution::Genome> seed_genomes;
  for (std::string rest = args.get_or("seed-genomes", on_robot ? default_start_genome() : ""); !rest.empty();) {
    const auto comma = rest.find(',');
    seed_genomes.push_back(evolution::load_genome_file(rest.substr(0, comma)));
    rest = comma == std::string::npos ? "" : rest.substr(comma + 1);
  }
  if (islands) {
    IslandRun island_run{config, seed, 1, max_tournaments, max_minutes, until_distance, out_dir, model_path, model,
                         std::move(seed_genomes), std::nullopt, args.has("json-events"), args.has("quiet")};
    island_run.migration_interval =
        static_cast<std::uint64_t>(args.get_int("migration-interval", 50, 1, INT64_MAX));
    island_run.migrants = static_cast<std::size_t>(args.get_int("migrants", 4, 0, 1'000'000));
    if (!args.has("no-archive")) {
      island_run.archive = RecordedRun{args.get_or("archive", storage::default_archive_path()), !args.has("archive"),
                                       body_condition_of(*model), to_json(config).dump(), seed, ""};
    }
    const CatchStopSignals catch_signals;
    cluster::Session session([] { return stop_signal() != 0; });
    // ranks on one machine share its cores
    island_run.threads = static_cast<int>(
        args.get_int("threads", std::max(1, hardware / std::max(1, session.local_size())), 1, 256));
    try {
      bool interrupted = false;
      const int status = evolve_islands(session, island_run, interrupted);
      // a rank stopped on its own (a signal to it alone, not through mpirun): the others
      // would wait for it at the next round, so the job ends here
      if (interrupted && session.size() > 1) session.abort(1);
      return status;
    } catch (const std::exception& e) {
      // the other ranks would wait for this one in the next round: end the job
      std::cerr << "regait evolve: rank " << session.rank() << " of " << session.size() << " on "
                << session.host() << ": " << e.what() << "\n";
      session.abort(2);
    }
  }
  std::filesystem::create_directories(out_dir);
  write_json_file(out_dir / "config.json", to_json(config));
  std::ofstream stats(out_dir / "stats.csv");
  if (!stats) throw std::runtime_error((out_dir / "stats.csv").string() + ": cannot write");
  stats << "tournament,best_fitness,tournament_best_fitness,mean_length,best_distance_m,evaluations\n";
  stats << std::setprecision(17);

  // where the candidates are tried: the simulator, or the robot (its trials)
  std::unique_ptr<OnRobot> robot;
  std::unique_ptr<evolution::Evaluator> evaluator_owned;
  if (on_robot) {
    robot = std::make_unique<OnRobot>(args, model_path, config.evaluation.ticks, out_dir);
    evaluator_owned = std::make_unique<daemon::RobotEvaluator>(robot->trials(), config.evaluation.ticks,
                                                               config.evaluation, sim::joint_layout(*model),
                                                               robot->observer(config.evaluation.ticks, true));
  } else {
    evaluator_owned = std::make_unique<sim::SimEvaluator>(model, config.evaluation);
  }
  const evolution::Evaluator& evaluator = *evaluator_owned;
  // on the robot, the walker it starts from walks first: the baseline
  const std::optional<evolution::Genome> first_seed =
      robot && !seed_genomes.empty() ? std::optional(seed_genomes.front()) : std::nullopt;
  evolution::SteadyStateTournament run(config.evolution, evaluator, seed, threads, std::move(seed_genomes));

  // --- archive: the run, its statistics, every new best and the final top
  std::unique_ptr<RunRecorder> archive;
  if (!args.has("no-archive")) {
    archive = std::make_unique<RunRecorder>(RecordedRun{
        args.get_or("archive", storage::default_archive_path()), !args.has("archive"),
        body_condition_of(*model), to_json(config).dump(), seed, robot ? robot->evaluated_by() : ""});
  }
  // --- end archive

  const bool json_events = args.has("json-events");
  const std::filesystem::path best_path = out_dir / "best.genome";
  run.on_new_best([&](const evolution::Champion& c) {
    evolution::save_genome_file(c.genome, best_path.string());
    if (json_events) {
      nlohmann::json line = {{"event", "best"}, {"tournament", c.tournament},
                             {"genome", evolution::content_hash(c.genome)},
                             {"length", c.genome.size()}, {"outcome", evolution::to_json(c.outcome)}};
      std::cout << line.dump() << std::endl;
    }
    if (archive) archive->record_best(c);
  });

  log::info("evolve.start", {{"seed", std::to_string(seed)}, {"threads", std::to_string(threads)},
                             {"population", std::to_string(config.evolution.population_size)},
                             {"model", model_path}, {"out", out_dir.string()}});
  std::optional<CatchStopSignals> catch_signals(std::in_place);
  const auto start = Clock::now();
  // on the robot, Ctrl-C ends a trial within a tick (daemon::TrialsStopped), and so does
  // the end of --minutes once the baseline has walked
  bool evolving = false;
  const auto out_of_time = [&] { return evolving && max_minutes > 0 && seconds_since(start) >= max_minutes * 60; };
  if (robot) robot->trials().set_stop([&] { return stop_signal() != 0 || out_of_time(); });
  std::optional<std::pair<evolution::Genome, evolution::Outcome>> baseline;
  if (first_seed) {
    baseline.emplace(*first_seed, evaluator.evaluate(*first_seed));
    robot->set_phase("evolution");
  }
  evolving = true;
  auto last_progress = start;
  std::string stop_reason = "interrupted";
  auto progress = [&] {
    const double elapsed = seconds_since(start);
    const auto& best = run.best();
    std::cerr << "tournament " << run.tournaments() << "  evals/s "
              << fixed(run.evaluations() / std::max(elapsed, 1e-9), 1) << "  best_fitness "
              << (best ? fixed(best->outcome.fitness, 4) : "-") << "  best_distance "
              << (best ? fixed(best->outcome.distance_m, 3) : "-") << " m  mean_length "
              << fixed(run.population().mean_length(), 1);
    if (robot) std::cerr << "  trials " << robot->trials().trials();
    std::cerr << "  elapsed " << fixed(elapsed, 0) << " s" << std::endl;
  };
  while (true) {
    if (stop_signal()) break;
    if (max_tournaments && run.tournaments() >= max_tournaments) {
      stop_reason = "tournaments";
      break;
    }
    if (max_minutes > 0 && seconds_since(start) >= max_minutes * 60) {
      stop_reason = "minutes";
      break;
    }
    if (max_trials && run.evaluations() >= max_trials) {
      stop_reason = "trials";
      break;
    }
    if (until_distance > 0 && run.best() && walks(run.best()->outcome, until_distance)) {
      stop_reason = "distance";
      break;
    }
    std::vector<evolution::StatsRow> rows;
    try {
      rows = run.step();
    } catch (const daemon::TrialsStopped&) {
      if (out_of_time()) stop_reason = "minutes";
      break;  // Ctrl-C (or the budget's end) during a trial on the robot: everything kept
    }
    for (const evolution::StatsRow& row : rows) {
      if (max_tournaments && row.tournament > max_tournaments) break;
      stats << row.tournament << ',' << row.best_fitness << ',' << row.tournament_best_fitness << ','
            << row.mean_length << ',' << row.best_distance_m << ',' << row.evaluations << '\n';
      if (archive) archive->record_stats(row);
    }
    stats.flush();
    if (!args.has("quiet") && seconds_since(last_progress) >= 1.0) {
      progress();
      last_progress = Clock::now();
    }
  }
  catch_signals.reset();
  if (!args.has("quiet")) progress();

  if (archive) archive->finish(run, stop_reason == "interrupted");
  const double elapsed = seconds_since(start);
  nlohmann::json summary = {{"stopped_by", stop_reason},
                            {"on", on_robot ? "robot" : "sim"},
                            {"seed", seed},
                            {"threads", threads},
                            {"model", model_path},
                            {"model_hash", models::content_hash(*model)},
                            {"faults", model->faults.to_string()},
                            {"tournaments", std::min<std::uint64_t>(run.tournaments(), max_tournaments ? max_tournaments : run.tournaments())},
                            {"evaluations", run.evaluations()},
                            {"cache_hits", run.cache_hits()},
                            {"elapsed_s", elapsed}};
  if (archive) {
    summary["archive"] = archive->path();
    summary["run"] = archive->run_id();
    summary["archive_rows"] = archive->rows_written();
    summary["archive_s"] = archive->seconds_spent();  // the evolution loop's cost of archiving
  }
  if (const auto& best = run.best()) {
    summary["best"] = {{"genome", evolution::content_hash(best->genome)},
                       {"tournament", best->tournament},
                       {"length", best->genome.size()},
                       {"outcome", evolution::to_json(best->outcome)}};
  }
  if (robot) {
    summary["robot"] = robot->summary();
    if (baseline) {
      const std::string hash = evolution::content_hash(baseline->first);
      summary["start"] = {{"genome", hash}, {"outcome", evolution::to_json(baseline->second)}};
      if (const auto truth = robot->truth_of(hash, baseline->second)) summary["start"]["truth_distance_m"] = *truth;
    }
    if (const auto& best = run.best()) {
      if (const auto truth = robot->truth_of(evolution::content_hash(best->genome), best->outcome))
        summary["best"]["truth_distance_m"] = *truth;
    }
  }
  write_json_file(out_dir / "summary.json", summary);
  if (json_events) {
    std::cout << nlohmann::json{{"event", "finished"}, {"summary", summary}}.dump() << std::endl;
  } else if (!args.has("quiet")) {
    // for people: what was found and where it is (the genome's hash for `regait archive show`)
    std::cout << "stopped by " << stop_reason << " after " << summary["tournaments"].get<std::uint64_t>()
              << " tournaments in " << fixed(elapsed, 0) << " s";
    if (const auto& best = run.best()) {
      std::cout << "; best genome " << evolution::content_hash(best->genome).substr(0, 12) << " (tournament "
                << best->tournament << ", length " << best->genome.size() << "): fitness "
                << fixed(best->outcome.fitness, 4) << ", " << fixed(best->outcome.distance_m, 3) << " m";
      if (robot) {
        std::cout << " by the robot's own odometry";
        if (summary["best"].contains("truth_distance_m"))
          std::cout << " (the SimHal's ground truth: " << fixed(summary["best"]["truth_distance_m"].get<double>(), 3)
                    << " m)";
        if (baseline) std::cout << ", the seed walked " << fixed(baseline->second.distance_m, 3) << " m";
        std::cout << ", " << robot->trials().trials() << " trials on the robot";
      }
      std::cout << ", in " << best_path.string();
    }
    if (archive) std::cout << "; archive run " << archive->run_id() << " in " << archive->path();
    std::cout << std::endl;
  }
  log::info("evolve.done", {{"stopped_by", stop_reason}, {"tournaments", std::to_string(run.tournaments())},
                            {"evaluations", std::to_string(run.evaluations())},
                            {"elapsed_s", fixed(elapsed, 1)}, {"out", out_dir.string()}});
  return 0;
}

}  // namespace regait::cli
