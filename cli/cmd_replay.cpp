#include <filesystem>
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>
#include <optional>

#include "cli/cli_args.hpp"
#include "cli/commands.hpp"
#include "cli/trajectory.hpp"
#include "evolution/controller.hpp"
#include "sim/run_config.hpp"

namespace regait::cli {

namespace {

void print_outcome(const evolution::Outcome& o, int ticks, bool as_json) {
  if (as_json) {
    std::cout << evolution::to_json(o).dump() << "\n";
    return;
  }
  std::cout << std::fixed << std::setprecision(4) << "fitness      " << o.fitness << "\n"
            << "distance     " << o.distance_m << " m forward (-y)\n"
            << "lateral      " << o.lateral_m << " m\n"
            << std::setprecision(1) << "heading      " << o.heading_deg << " deg\n"
            << "survived     " << o.survived_ticks << " / " << ticks << " ticks\n"
            << "fell         " << (o.fell ? "yes" : "no") << "\n"
            << "steps        " << o.steps << "\n"
            << std::setprecision(4) << "slip         " << o.slip_m << " m\n"
            << std::setprecision(2) << "energy       " << o.energy_j << " J\n";
  if (o.diverged) std::cout << "diverged     yes (numerical blow-up)\n";
}

// A genome evolved by `regait evolve --out DIR` is replayed with DIR/config.json.
sim::RunConfig config_for(const ArgParser& args, const std::string& genome_path) {
  if (const auto name = args.get("config")) return sim::load_run_config(*name);
  if (!genome_path.empty()) {
    const auto beside = std::filesystem::path(genome_path).parent_path() / "config.json";
    if (std::filesystem::exists(beside)) return sim::load_run_config(beside.string());
  }
  return sim::run_preset("default");
}

}  // namespace

int cmd_replay(int argc, char** argv) {
  ArgParser args("replay",
                 "Simulates a genome (or a gait table with --gait) from the start pose and prints\n"
                 "its outcomes. A genome is replayed with the config.json beside it, if any.");
  args.positional("[FILE]", "a genome file (omit with --gait)", 0, 1)
      .option("gait", "FILE", "replay a gait table instead of a genome (docs/gait-format.md)")
      .option("ticks", "N", "control ticks to simulate (default: the configuration's, 2500 = 20 s)")
      .option("model", "FILE", "robot model (default: models/elvina.json)")
      .option("faults", "SPEC", "simulate the damaged model: a canonical fault string\n"
                                "      (knee_l:locked@120;ankle_roll_r:weak@0.4) or a JSON file (docs/faults.md)")
      .option("config", "NAME|FILE", "configuration preset or file (default, paper)")
      .option("trajectory", "OUT.csv", "write positions, contacts, joint targets and positions, servo\n"
                                       "      temperatures and readouts, and sensor readings per tick")
      .flag("full", "simulate every tick: no early stop at rest or when no step was taken")
      .flag("json", "print the outcome as one JSON object");
  if (!args.parse(argc, argv)) return 0;
  const bool gait = args.has("gait");
  if (gait == !args.positionals().empty())
    throw UsageError(gait ? "give either FILE or --gait FILE, not both" : "missing FILE (or --gait FILE)");
  const std::string genome_path = gait ? "" : args.positionals()[0];

  sim::RunConfig config = config_for(args, genome_path);
  if (args.has("full")) config.evaluation = sim::without_early_stops(config.evaluation);
  const auto model = load_model_with_faults(args.get_or("model", ""), args.get_or("faults", ""));
  const int ticks = static_cast<int>(args.get_int("ticks", config.evaluation.ticks, 1, 100'000'000));

  std::unique_ptr<evolution::Controller> controller;
  if (gait) {
    controller = std::make_unique<evolution::GaitController>(evolution::load_gait_file(*args.get("gait")));
  } else {
    const evolution::Genome genome = evolution::load_genome_file(genome_path);
    controller = std::make_unique<evolution::VrmController>(sim::make_vrm_controller(genome, config.evaluation, *model));
  }

  std::optional<TrajectoryWriter> trajectory;
  if (const auto path = args.get("trajectory")) trajectory.emplace(*path, *model);
  const sim::EvaluationResult result =
      sim::run_evaluation(model, *controller, config.evaluation, trajectory ? &*trajectory : nullptr, ticks);
  if (trajectory) trajectory->close();
  print_outcome(result.outcome, ticks, args.has("json"));
  return 0;
}

}  // namespace regait::cli
