// regait evolve-gait: the paper's section 2 evolution strategy over gait tables
// (evolution/gait_strategy.hpp), evaluated in simulation or by trials on the robot
// (daemon/robot_trials.hpp).
#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>
#include <optional>
#include <thread>
#include <vector>

#include "base/log.hpp"
#include "cli/cli_args.hpp"
#include "cli/commands.hpp"
#include "cli/run_recorder.hpp"
#include "cli/on_robot.hpp"
#include "cli/stop_signal.hpp"
#include "daemon/robot_trials.hpp"
#include "evolution/gait_strategy.hpp"
#include "sim/evaluation.hpp"
#include "sim/run_config.hpp"

namespace regait::cli {

namespace {

using Clock = std::chrono::steady_clock;

storage::GenomeRecord record_of(const evolution::GaitTable& table) {
  storage::GenomeRecord record;
  record.kind = storage::GenomeKind::gait;
  record.hash = evolution::content_hash(table);
  record.text = evolution::to_text(table);
  record.length = static_cast<int>(table.postures.size());
  return record;
}

nlohmann::json to_json(const evolution::GaitStrategyConfig& c) {
  return {{"population_size", c.population_size}, {"init_range_units", c.init_range_units},
          {"init_tempo_range", c.init_tempo_range}, {"sigma_units", c.sigma_units},
          {"mutation_rate", c.mutation_rate}, {"sigma_min", c.sigma_min},           {"sigma_max", c.sigma_max},
          {"learning_rate", c.learning_rate},   {"tempo_sigma", c.tempo_sigma},
          {"min_ticks", c.min_ticks},           {"max_ticks", c.max_ticks},
          {"batch_tournaments", c.batch_tournaments}};
}

}  // namespace

int cmd_evolve_gait(int argc, char** argv) {
  ArgParser args("evolve-gait",
                 "Evolves a gait table (the paper's section 2: a steady-state evolution strategy,\n"
                 "tournaments of four, population 30) from the hand-made gait, in simulation or\n"
                 "by trials on the robot (--on robot: each candidate walks on the robot's HAL, its\n"
                 "progress measured by the robot's own odometry; a fall ends the walk, hot servos\n"
                 "rest first). Prints a progress line every second (stderr) and what it found\n"
                 "(stdout); Ctrl-C stops cleanly and keeps everything. Writes DIR/stats.csv (one\n"
                 "row per generation), DIR/best.gait (replay it with 'regait replay --gait'),\n"
                 "DIR/summary.json and, on the robot, DIR/trials.csv; records the tables in the\n"
                 "archive (kind gait).");
  args.positional("", "", 0, 0)
      .option("gait", "FILE", "the table evolution starts from (default: models/gaits/elvina-static.gait)")
      .option("population", "N", "population size (default 30, the paper's)")
      .option("range", "U", "initial search range: each member's units differ from the start table's by\n"
                            "      a uniform integer in [-U, U] (default 2; on the robot 0: its members differ in\n"
                            "      tempo, and mutation does the rest)")
      .option("mutation-rate", "P", "probability that each gene (a unit, a transition's ticks) is mutated (default 0.04)")
      .option("sigma", "U", "initial mutation step size, servo units (default 1.5, on the robot 3; self-adapted)")
      .option("generations", "N", "stop after N generations (a generation: one tournament of four)")
      .option("minutes", "M", "stop after M minutes (default without --generations: 10)")
      .option("seed", "N", "random seed (default 1); the same seed gives the same run")
      .option("threads", "N", "evaluation threads (default: all cores); results do not depend on it")
      .option("ticks", "N", "control ticks each candidate walks (default 2500 = 20 s, the evaluation's)")
      .option("endurance-ticks", "N", "each new best also walks this long (default 7500 = 60 s); only one that\n"
                                      "      does not fall becomes DIR/best.gait (0: no such test)")
      .option("model", "FILE", "robot model (default: models/elvina.json)")
      .option("faults", "SPEC", "evolve on the damaged model: a canonical fault string or a JSON file (docs/faults.md)")
      .option("out", "DIR", "output directory (default: runs/gait-seed-N)")
      .option("archive", "FILE", "genome archive to record the tables in (default: " +
                                     storage::default_archive_path() + ")")
      .flag("no-archive", "do not record the run in an archive")
      .flag("quiet", "no progress lines, no closing summary");
  add_robot_options(args, "there --range defaults to 0 and --sigma to 3");
  if (!args.parse(argc, argv)) return 0;
  if (args.has("generations") && args.has("minutes")) throw UsageError("give --generations or --minutes, not both");
  if (args.has("archive") && args.has("no-archive")) throw UsageError("give --archive or --no-archive, not both");
  const bool on_robot = robot_requested(args, {"generations", "minutes"});
  const std::uint64_t max_trials = trials_limit(args);

  evolution::GaitStrategyConfig strategy;
  strategy.population_size = static_cast<int>(args.get_int("population", strategy.population_size, 4, 10000));
  // on the robot, with tens of trials and not thousands, the search starts narrow
  // (docs/decisions.md, "Gait evolution on the robot")
  strategy.init_range_units = args.get_double("range", on_robot ? 0 : strategy.init_range_units, 0, 255);
  strategy.mutation_rate = args.get_double("mutation-rate", strategy.mutation_rate, 0, 1);
  strategy.sigma_units =
      args.get_double("sigma", on_robot ? 3.0 : strategy.sigma_units, strategy.sigma_min, strategy.sigma_max);
  // one robot: each tournament's offspring can be drawn by the next
  if (on_robot) strategy.batch_tournaments = 1;
  evolution::validate(strategy);
  const auto seed = static_cast<std::uint64_t>(args.get_int("seed", 1, 0, INT64_MAX));
  const int hardware = std::max(1u, std::thread::hardware_concurrency());
  const int threads = on_robot ? 1 : static_cast<int>(args.get_int("threads", hardware, 1, 256));
  const auto max_generations = static_cast<std::uint64_t>(args.get_int("generations", 0, 1, INT64_MAX));
  const double max_minutes = args.get_double("minutes", max_generations || max_trials ? 0 : 10, 0, 1e7);
  const std::string gait_path = args.get_or("gait", default_gait_path());
  if (gait_path.empty()) throw UsageError("no --gait given and no shipped models/gaits/elvina-static.gait found");
  const evolution::GaitTable start = evolution::load_gait_file(gait_path);
  const std::filesystem::path out_dir = args.get_or("out", "runs/gait-seed-" + std::to_string(seed));
  const std::string model_path = args.get_or("model", default_model_path());
  const auto model = load_model_with_faults(model_path, args.get_or("faults", ""));

  sim::EvaluationConfig evaluation = sim::run_preset("default").evaluation;
  evaluation.ticks = static_cast<int>(args.get_int("ticks", 2500, 125, 10'000'000));
  sim::EvaluationConfig endurance = evaluation;
  endurance.ticks = static_cast<int>(args.get_int("endurance-ticks", 7500, 0, 10'000'000));

  std::filesystem::create_directories(out_dir);
  // where the candidates are tried: the simulator, or the robot (its trials)
  std::unique_ptr<OnRobot> robot;
  std::unique_ptr<evolution::GaitEvaluator> evaluator_owned, endurance_owned;
  if (on_robot) {
    robot = std::make_unique<OnRobot>(args, model_path, evaluation.ticks, out_dir);
    evaluator_owned = std::make_unique<daemon::RobotGaitEvaluator>(robot->trials(), evaluation.ticks,
                                                                   robot->observer(evaluation.ticks, true));
    endurance_owned = std::make_unique<daemon::RobotGaitEvaluator>(robot->trials(), endurance.ticks,
                                                                   robot->observer(endurance.ticks, false));
  } else {
    evaluator_owned = std::make_unique<sim::SimGaitEvaluator>(model, evaluation);
    endurance_owned = std::make_unique<sim::SimGaitEvaluator>(model, endurance);
  }
  const evolution::GaitEvaluator& evaluator = *evaluator_owned;
  const evolution::GaitEvaluator& endurance_test = *endurance_owned;
  evolution::GaitStrategy es(strategy, evaluator, start, seed, threads, sim::joint_layout(*model));

  std::ofstream stats(out_dir / "stats.csv");
  if (!stats) throw std::runtime_error((out_dir / "stats.csv").string() + ": cannot write");
  stats << "generation,best_fitness,generation_best_fitness,best_distance_m,mean_sigma,best_cycle_s,evaluations\n"
        << std::setprecision(17);
  const nlohmann::json config = {{"method", "gait-es"},
                                 {"on", on_robot ? "robot" : "sim"},
                                 {"strategy", to_json(strategy)},
                                 {"ticks", evaluation.ticks},
                                 {"endurance_ticks", endurance.ticks},
                                 {"start_gait", gait_path},
                                 {"fitness", on_robot ? "odometry" : sim::to_string(evaluation.fitness.kind)}};

  std::unique_ptr<RunRecorder> archive;
  if (!args.has("no-archive")) {
    archive = std::make_unique<RunRecorder>(RecordedRun{args.get_or("archive", storage::default_archive_path()),
                                                        !args.has("archive"), body_condition_of(*model), config.dump(),
                                                        seed, robot ? robot->evaluated_by() : ""});
  }

  const std::filesystem::path best_path = out_dir / "best.gait";
  const std::string header = "evolved by regait evolve-gait (seed " + std::to_string(seed) + ") from " + gait_path;
  // The best table that also walked the endurance test without falling: DIR/best.gait.
  struct Kept {
    evolution::GaitChampion champion;
    evolution::Outcome endurance;
  };
  std::optional<Kept> kept;
  const double control_hz = model->world.control_hz;
  const auto seconds = [&](int ticks) { return fixed(ticks / control_hz, 0) + " s"; };
  const auto keep = [&](const evolution::GaitChampion& c, const evolution::Outcome& long_walk, const std::string& what) {
    kept = Kept{c, long_walk};
    evolution::save_gait_file(c.table, best_path.string(),
                              header + "\n" + what + ": fitness " + fixed(c.outcome.fitness, 4) + ", " +
                                  fixed(c.outcome.distance_m, 3) + " m in " + seconds(evaluation.ticks) +
                                  (endurance.ticks > 0 ? "; " + fixed(long_walk.distance_m, 3) + " m in " +
                                                             seconds(endurance.ticks) + " without a fall"
                                                       : std::string()));
  };
  // The start table, measured the same way: the baseline, and best.gait until beaten
  // (inside the run's time budget).
  const auto started = Clock::now();
  // Ctrl-C from here on stops cleanly; on the robot within a tick (daemon::TrialsStopped),
  // and so does the end of --minutes once the baseline has walked
  std::optional<CatchStopSignals> catch_signals(std::in_place);
  bool evolving = false;
  const auto out_of_time = [&] { return evolving && max_minutes > 0 && seconds_since(started) >= max_minutes * 60; };
  if (robot) robot->trials().set_stop([&] { return stop_signal() != 0 || out_of_time(); });
  const evolution::Outcome start_outcome = evaluator.evaluate(start);
  const evolution::Outcome start_endurance = endurance.ticks > 0 ? endurance_test.evaluate(start) : start_outcome;
  // archived like every candidate: best.gait and the run's best may be the start table
  // (a run stopped before its first generation ends)
  if (archive) archive->record_genome(record_of(start), start_outcome);
  if (!start_outcome.fell && !start_endurance.fell) keep({start, start_outcome, 0}, start_endurance, "the start table");
  if (robot) robot->set_phase("evolution");
  evolving = true;
  es.on_new_best([&](const evolution::GaitChampion& c) {
    if (archive) archive->record_genome(record_of(c.table), c.outcome);
    if (c.outcome.fell || (kept && !(c.outcome.fitness > kept->champion.outcome.fitness))) return;
    const evolution::Outcome long_walk = endurance.ticks > 0 ? endurance_test.evaluate(c.table) : c.outcome;
    if (long_walk.fell) {
      log::info("evolve_gait.best_falls", {{"generation", std::to_string(c.generation)},
                                           {"fitness", fixed(c.outcome.fitness, 4)},
                                           {"fell_after_s", fixed(long_walk.survived_ticks / control_hz, 1)}});
      return;
    }
    keep(c, long_walk, "generation " + std::to_string(c.generation));
  });

  log::info("evolve_gait.start", {{"seed", std::to_string(seed)}, {"threads", std::to_string(threads)},
                                  {"population", std::to_string(strategy.population_size)},
                                  {"symmetric", es.symmetric() ? "yes" : "no"},
                                  {"gait", gait_path}, {"out", out_dir.string()}});
  auto last_progress = started;
  std::string stop_reason = "interrupted";
  const bool quiet = args.has("quiet");
  // a batch may run past --generations: what is reported stops there
  const auto generations_done = [&] {
    return max_generations ? std::min(es.generations(), max_generations) : es.generations();
  };
  // best.gait's 20-s distance over the start table's
  const auto distance_ratio = [&]() -> std::optional<double> {
    if (!kept || !(start_outcome.distance_m > 0)) return std::nullopt;
    return kept->champion.outcome.distance_m / start_outcome.distance_m;
  };
  auto progress = [&] {
    const auto& best = es.best();
    std::cerr << "generation " << generations_done() << "  evaluations " << es.evaluations() << "  best_fitness "
              << (best ? fixed(best->outcome.fitness, 4) : "-") << "  best_distance "
              << (best ? fixed(best->outcome.distance_m, 3) : "-") << " m  cycle "
              << (best ? fixed(evolution::cycle_ticks(best->table) / control_hz, 2) : "-") << " s  best.gait "
              << (kept ? fixed(kept->champion.outcome.distance_m, 3) + " m" : "-");
    if (const auto ratio = distance_ratio()) std::cerr << " (" << fixed(*ratio, 2) << "x start)";
    if (robot) std::cerr << "  trials " << robot->trials().trials();
    std::cerr << "  elapsed " << fixed(seconds_since(started), 0) << " s" << std::endl;
  };
  while (true) {
    if (stop_signal()) break;
    if (max_generations && es.generations() >= max_generations) {
      stop_reason = "generations";
      break;
    }
    if (max_trials && es.evaluations() >= max_trials) {
      stop_reason = "trials";
      break;
    }
    if (max_minutes > 0 && seconds_since(started) >= max_minutes * 60) {
      stop_reason = "minutes";
      break;
    }
    std::vector<evolution::GaitStatsRow> rows;
    try {
      rows = es.step();
    } catch (const daemon::TrialsStopped&) {
      if (out_of_time()) stop_reason = "minutes";
      break;  // Ctrl-C (or the budget's end) during a trial on the robot: everything kept
    }
    for (const evolution::GaitStatsRow& row : rows) {
      if (max_generations && row.generation > max_generations) break;
      stats << row.generation << ',' << row.best_fitness << ',' << row.generation_best_fitness << ','
            << row.best_distance_m << ',' << row.mean_sigma << ',' << row.best_cycle_ticks / control_hz << ','
            << row.evaluations
            << '\n';
      if (archive) {
        const double postures = static_cast<double>(start.postures.size());
        archive->record_stats(storage::RunStatsRow{static_cast<std::int64_t>(row.generation) - 1, row.best_fitness,
                               row.generation_best_fitness, postures, row.best_distance_m,
                               static_cast<std::int64_t>(row.evaluations)});
      }
    }
    stats.flush();
    if (!quiet && seconds_since(last_progress) >= 1.0) {
      progress();
      last_progress = Clock::now();
    }
  }
  catch_signals.reset();
  if (!quiet) progress();

  if (archive) {
    // the top of the final population, as regait evolve archives it
    for (const evolution::GaitMember* m : es.top(RunRecorder::kFinalTop)) {
      archive->record_genome(record_of(m->table), *m->outcome);
    }
    archive->end(stop_reason == "interrupted",
                 kept ? std::optional(evolution::content_hash(kept->champion.table)) : std::nullopt);
  }
  const double elapsed = seconds_since(started);
  nlohmann::json summary = {{"stopped_by", stop_reason},
                            {"on", on_robot ? "robot" : "sim"},
                            {"seed", seed},
                            {"threads", threads},
                            {"config", config},
                            {"model", model_path},
                            {"faults", model->faults.to_string()},
                            {"generations", generations_done()},
                            {"evaluations", es.evaluations()},
                            {"elapsed_s", elapsed}};
  if (archive) {
    summary["archive"] = archive->path();
    summary["run"] = archive->run_id();
  }
  summary["start"] = {{"gait", gait_path}, {"outcome", evolution::to_json(start_outcome)},
                      {"endurance", evolution::to_json(start_endurance)}};
  if (robot) {
    summary["robot"] = robot->summary();
    if (const auto truth = robot->truth_of(evolution::content_hash(start), start_outcome))
      summary["start"]["truth_distance_m"] = *truth;
  }
  if (kept) {
    const evolution::GaitChampion& best = kept->champion;
    summary["best"] = {{"gait", best_path.string()}, {"hash", evolution::content_hash(best.table)},
                       {"generation", best.generation}, {"cycle_s", evolution::cycle_ticks(best.table) / control_hz},
                       {"outcome", evolution::to_json(best.outcome)},
                       {"endurance", evolution::to_json(kept->endurance)}};
    if (robot) {
      if (const auto truth = robot->truth_of(evolution::content_hash(best.table), best.outcome))
        summary["best"]["truth_distance_m"] = *truth;
    }
    if (const auto ratio = distance_ratio()) summary["distance_ratio"] = *ratio;
  }
  // the best of all evaluations, when it is not best.gait (it fell in the endurance test)
  if (const auto& best = es.best(); best && (!kept || best->table != kept->champion.table)) {
    summary["best_evaluated"] = {{"hash", evolution::content_hash(best->table)}, {"generation", best->generation},
                                 {"outcome", evolution::to_json(best->outcome)}};
  }
  write_json_file(out_dir / "summary.json", summary);
  if (!quiet) {
    std::cout << "stopped by " << stop_reason << " after " << generations_done()
              << " generations (" << es.evaluations() << " evaluations";
    if (robot) std::cout << ", " << robot->trials().trials() << " trials on the robot";
    std::cout << ") in " << fixed(elapsed, 0) << " s";
    if (kept) {
      const evolution::Outcome& o = kept->champion.outcome;
      const std::uint64_t generation = kept->champion.generation;
      std::cout << "; best gait (" << (generation ? "generation " + std::to_string(generation) : "the start table")
                << "): fitness " << fixed(o.fitness, 4)
                << ", " << fixed(o.distance_m, 3) << " m in " << seconds(evaluation.ticks);
      if (endurance.ticks > 0) std::cout << ", " << fixed(kept->endurance.distance_m, 3) << " m in " << seconds(endurance.ticks) << " without a fall";
      if (const auto ratio = distance_ratio()) {
        std::cout << " (" << fixed(*ratio, 2) << " times the start table's " << fixed(start_outcome.distance_m, 3) << " m)";
      }
      if (robot) {
        std::cout << " by the robot's own odometry";
        if (summary["best"].contains("truth_distance_m") && summary["start"].contains("truth_distance_m"))
          std::cout << " (the SimHal's ground truth: " << fixed(summary["best"]["truth_distance_m"].get<double>(), 3)
                    << " m against " << fixed(summary["start"]["truth_distance_m"].get<double>(), 3) << " m)";
      }
      std::cout << ", in " << best_path.string();
    } else {
      std::cout << "; no table walked " << seconds(std::max(endurance.ticks, evaluation.ticks)) << " without falling (no " << best_path.string() << ")";
    }
    if (archive) std::cout << "; archive run " << archive->run_id() << " in " << archive->path();
    std::cout << std::endl;
  }
  log::info("evolve_gait.done", {{"stopped_by", stop_reason}, {"generations", std::to_string(es.generations())},
                                 {"evaluations", std::to_string(es.evaluations())},
                                 {"elapsed_s", fixed(elapsed, 1)}, {"out", out_dir.string()}});
  return 0;
}

}  // namespace regait::cli
