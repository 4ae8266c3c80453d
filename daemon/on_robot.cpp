#include "daemon/on_robot.hpp"

#include <chrono>
#include <stdexcept>

#include "base/log.hpp"
#include "daemon/repertoire.hpp"
#include "evolution/steady_state.hpp"
#include "sim/evaluation.hpp"

namespace regait::daemon {

using log::fixed;

void validate(const OnRobotConfig& c) {
  const auto fail = [](const std::string& field, const std::string& what) {
    throw std::invalid_argument("recovery.on_robot." + field + ": " + what);
  };
  if (c.trials < 0) fail("trials", "expected 0 (off) or more");
  if (!(c.after_s >= 0)) fail("after_s", "expected >= 0");
  if (!(c.every_s >= 0)) fail("every_s", "expected >= 0");
  if (!(c.walk_s > 0)) fail("walk_s", "expected > 0");
  if (c.population < 8) fail("population", "expected at least 8");
  if (!(c.margin_m >= 0)) fail("margin_m", "expected >= 0");
  if (c.rest_above_c && c.rest_until_c && !(*c.rest_until_c < *c.rest_above_c))
    fail("rest_until_c", "expected below rest_above_c");
}

OnRobotEvolution::OnRobotEvolution(hal::HardwareComponent& hardware, const hal::SimHal* truth, ControlLoop& loop,
                                   Supervisor& supervisor, storage::Archive& archive,
                                   std::shared_ptr<const models::RobotModel> model,
                                   sim::EvaluationConfig evaluation, evolution::EvolutionConfig evolution,
                                   OnRobotConfig config)
    : hardware_(hardware),
      truth_(truth),
      loop_(loop),
      supervisor_(supervisor),
      archive_(archive),
      model_(std::move(model)),
      evaluation_(std::move(evaluation)),
      evolution_(std::move(evolution)),
      config_(std::move(config)) {
  validate(config_);
  // one robot: a small population of variants of the running genome, one tournament at a
  // time (docs/gait-evolution.md, "On the robot")
  evolution_.population_size = config_.population;
  evolution_.seed_variants = 1;
  evolution_.batch_tournaments = 1;
  evolution::validate(evolution_);
}

OnRobotEvolution::~OnRobotEvolution() { stop(); }

void OnRobotEvolution::start() {
  if (config_.trials == 0 || thread_.joinable()) return;
  stop_ = false;
  set_state("waiting");
  thread_ = std::thread([this] { run(); });
}

void OnRobotEvolution::stop() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
}

OnRobotStatus OnRobotEvolution::status() const {
  std::lock_guard lock(mutex_);
  return status_;
}

void OnRobotEvolution::set_state(const std::string& state) {
  std::lock_guard lock(mutex_);
  status_.state = state;
}

double OnRobotEvolution::walked_s() const {
  return static_cast<double>(loop_.status().ticks) / loop_.config().rate_hz;
}

void OnRobotEvolution::run() {
  double next_s = config_.after_s;
  while (!stop_) {
    if (walked_s() < next_s) {
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
      continue;
    }
    if (!supervisor_.counters().condition.empty()) {
      // a fault is being recovered: the recovery has the robot; try again later
      next_s = walked_s() + 10;
      continue;
    }
    session();
    if (stop_) break;
    if (config_.every_s <= 0) {
      if (status().state != "failed") set_state("done");
      return;
    }
    next_s = walked_s() + config_.every_s;
    set_state("walking");
  }
}

void OnRobotEvolution::session() {
  const std::shared_ptr<const DeployedController> running = loop_.deployed();
  if (!running) {
    log::warn("on_robot.skipped", {{"why", "no genome runs"}});
    return;
  }
  int session = 0;
  {
    std::lock_guard lock(mutex_);
    session = ++status_.sessions;
    status_.state = "trials";
    status_.last_error.clear();
  }
  // stop the walk with both feet down: a robot stopped mid-stride may still sway when
  // its first trial begins
  const auto wait_end = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  while (!stop_ && std::chrono::steady_clock::now() < wait_end) {
    const std::optional<hal::Frame> frame = loop_.latest_frame();
    bool all_down = frame && frame->foot_count > 0;
    for (int f = 0; all_down && f < frame->foot_count; ++f) all_down = frame->foot_contact[static_cast<std::size_t>(f)];
    if (all_down) break;
    std::this_thread::sleep_for(std::chrono::microseconds(500));
  }
  const HalLoan loan(loop_, std::chrono::seconds(2));  // back to the loop on every way out of here
  if (!loan) {
    log::warn("on_robot.skipped", {{"why", "the control loop did not lend its HAL"}});
    set_state("failed");
    return;
  }

  log::info("on_robot.session", {{"session", std::to_string(session)}, {"trials", std::to_string(config_.trials)},
                                 {"running", running->hash.substr(0, 12)},
                                 {"population", std::to_string(config_.population)}});
  try {
    TrialConfig trial;
    trial.walk_ticks = static_cast<int>(std::lround(config_.walk_s * loop_.config().rate_hz));
    trial.time_scale = loop_.config().time_scale;
    trial.rest_above_c = config_.rest_above_c;
    trial.rest_until_c = config_.rest_until_c;
    RobotTrials trials(hardware_, model_, trial, truth_);
    trials.set_stop([this] { return stop_.load(); });
    trials.also_observe(odometry_);
    const auto on_trial = [&](const std::string& hash, const TrialReport& report) {
      {
        std::lock_guard lock(mutex_);
        ++status_.trials;
      }
      log::info("on_robot.trial",
                {{"session", std::to_string(session)}, {"trial", std::to_string(report.trial)},
                 {"genome", hash.substr(0, 12)}, {"distance_m", fixed(report.outcome.distance_m, 3)},
                 {"truth_distance_m", report.truth_forward_m ? fixed(*report.truth_forward_m, 3) : "-"},
                 {"fell", report.outcome.fell ? "yes" : "no"}, {"rest_s", fixed(report.rest_s, 1)}});
    };
    const RobotEvaluator evaluator(trials, trial.walk_ticks, evaluation_, sim::joint_layout(*model_), on_trial);
    const evolution::Outcome baseline = evaluator.evaluate(running->genome);
    {
      std::lock_guard lock(mutex_);
      status_.baseline_m = baseline.distance_m;
      status_.best_m = baseline.distance_m;
      status_.best_genome = running->hash;
    }
    evolution::SteadyStateTournament run(evolution_, evaluator, config_.seed + static_cast<std::uint64_t>(session) - 1,
                                         1, {running->genome});
    while (!stop_ && trials.trials() < static_cast<std::uint64_t>(config_.trials)) {
      run.step();
      if (const auto& best = run.best(); best && best->outcome.fitness > baseline.fitness) {
        std::lock_guard lock(mutex_);
        status_.best_m = best->outcome.distance_m;
        status_.best_genome = evolution::content_hash(best->genome);
      }
    }
    archive_trials(running->genome, baseline, run.population());
    const auto& best = run.best();
    const bool better = best && evolution::content_hash(best->genome) != running->hash &&
                        !best->outcome.fell && best->outcome.distance_m > baseline.distance_m + config_.margin_m;
    log::info("on_robot.done",
              {{"session", std::to_string(session)}, {"trials", std::to_string(trials.trials())},
               {"baseline_m", fixed(baseline.distance_m, 3)},
               {"best_m", best ? fixed(best->outcome.distance_m, 3) : "-"},
               {"best", best ? evolution::content_hash(best->genome).substr(0, 12) : "-"},
               {"deployed", better ? "yes" : "no"}, {"rested_s", fixed(trials.rest_seconds(), 0)}});
    if (better) {
      supervisor_.deploy_by_hand(best->genome, std::chrono::seconds(30), "on the robot: walked farther in its trial");
      std::lock_guard lock(mutex_);
      ++status_.deployed;
    } else {
      loop_.deploy(running);  // from the stand pose again
    }
  } catch (const TrialsStopped&) {
    log::info("on_robot.stopped", {{"session", std::to_string(session)}});
    loop_.deploy(running);
  } catch (const std::exception& e) {
    // the HAL, a robot that does not stand up, one that cannot measure itself (no IMU)
    log::error("on_robot.failed", {{"session", std::to_string(session)}, {"error", e.what()}});
    loop_.deploy(running);
    std::lock_guard lock(mutex_);
    status_.state = "failed";
    status_.last_error = e.what();
  }
}

void OnRobotEvolution::archive_trials(const evolution::Genome& baseline, const evolution::Outcome& baseline_outcome,
                                      const evolution::Population& population) {
  const std::string evaluated_by = "robot-trials:" + hardware_.backend().name();
  const std::string model_hash = models::intact_content_hash(*model_);
  std::vector<storage::GenomeRecord> genomes;
  std::vector<storage::ConditionEvaluation> rows;
  const auto add = [&](const evolution::Genome& genome, const evolution::Outcome& outcome,
                       const std::optional<evolution::Parents>& parents) {
    genomes.push_back(genome_record(genome, parents));
    rows.push_back({model_hash, model_->name, "", genomes.back().hash, evaluated_by, to_numbers(outcome)});
  };
  add(baseline, baseline_outcome, std::nullopt);
  for (const evolution::Member& member : population.members())
    if (member.outcome) add(member.genome, *member.outcome, member.parents);
  try {
    archive_.write_condition_evaluations(genomes, rows);
  } catch (const std::exception& e) {
    log::warn("on_robot.archive_failed", {{"error", e.what()}});  // the trials' results stay in the log
  }
}

}  // namespace regait::daemon
