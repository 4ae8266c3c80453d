// The fault matrix behind bench/recovery.sh (issue 5, "Benchmarks"; figures in
// docs/performance.md): for each fault, the daemon's machinery in process (SimHal,
// control loop at a time scale, detector, supervisor with a real `regait evolve` child
// and a fresh archive), the fault injected after a warm-up, then
//   detection latency   ticks from the injection to the first diagnosis (the diagnosis's
//                       frame sequence minus the SimHal's tick count at the injection:
//                       exact to a tick or two, the loop runs on while we inject)
//   diagnosis           the first diagnosed fault, and whether joint/channel and kind match
//   first deployment    wall seconds from the injection to the first hot-swap for the fault
//   distances           simulated (the evaluation configuration, deterministic) on the
//                       body with the *injected* fault (a lock given without an angle is
//                       injected at the angle the joint stands at: where_it_stands): the
//                       genome running at the fault and the last one deployed for it, as
//                       fractions of the starting genome's distance on the intact body
// One line per fault, then a table. Numbers, not a test.
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <map>
#include <optional>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "cli/cli_args.hpp"
#include "daemon/offset_probe.hpp"
#include "daemon/recovery_policy.hpp"
#include "daemon/supervisor.hpp"
#include "hal/sim_hal.hpp"
#include "models/faults.hpp"
#include "sim/run_config.hpp"

namespace {

using namespace regait;
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

struct Row {
  std::string fault;
  std::string true_body;     // the fault as injected: a lock with the angle it struck at
  std::string diagnosis = "-";
  std::string false_alarms;  // diagnosed before the injection
  bool right_target = false, right_kind = false;
  long long latency_ticks = -1;
  double first_deploy_s = -1;
  int deployments = 0;
  double intact_m = 0, before_m = 0, at60_m = 0, after_m = 0;
  bool before_fell = false, at60_fell = false, after_fell = false;
  std::string at60_hash;     // the genome running 60 s of wall time after the injection
  std::map<std::string, int> at60_calibration, calibration;  // the HAL's corrections then, and at the end
  double sim_walked_m = 0;   // the SimHal's ground truth, from the injection to the end
  double estimated_m = 0;    // the daemon's odometry over the same time
  int reverts = 0;           // swaps undone after the robot walked them
  std::string genome;        // the genome running at the end
  // that genome walking 60 s on a SimHal with the true body, through the HAL's corrections
  // (noise, heat): the ground truth, the daemon's odometry, a fall (unset: could not stand)
  std::optional<double> walk60_m, walk60_estimated_m;
  bool walk60_fell = false;
  bool worse_than_before = false;
  std::uint64_t deadline_misses = 0;
};

// Issue 12's criterion 4: `genome` walks 60 s on a fresh SimHal with the true body, the
// HAL corrected as the daemon's was, measured by the SimHal's ground truth and by the
// robot's own odometry (RobotTrials: a fall ends the walk). Unset if the robot cannot stand.
void walk_60s(Row& row, const std::shared_ptr<const models::RobotModel>& model, const sim::EvaluationConfig& evaluation,
              const evolution::Genome& genome, const models::FaultSet& body) {
  try {
    auto backend = std::make_unique<hal::SimHal>(model);
    hal::SimHal* sim = backend.get();
    if (!body.empty()) sim->inject(body);
    hal::HardwareComponent hw(std::move(backend));
    for (const auto& [joint, units] : row.calibration) hw.set_correction(model->joint_index(joint), units);
    daemon::TrialConfig trial;
    trial.time_scale = 0;
    trial.walk_ticks = static_cast<int>(60 * model->world.control_hz);
    trial.stand_up_timeout_s = 10;
    daemon::RobotTrials trials(hw, model, trial, sim);
    daemon::TrialReport report;
    const daemon::RobotEvaluator walk(trials, trial.walk_ticks, evaluation, sim::joint_layout(*model),
                                      [&](const std::string&, const daemon::TrialReport& r) { report = r; });
    walk.evaluate(genome);
    row.walk60_m = report.truth_forward_m;
    row.walk60_estimated_m = report.outcome.distance_m;
    row.walk60_fell = report.outcome.fell;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "recovery_matrix: %s: the 60-s walk: %s\n", row.fault.c_str(), e.what());
  }
}

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::stringstream in(s);
  for (std::string item; std::getline(in, item, sep);)
    if (!item.empty()) out.push_back(item);
  return out;
}

std::string default_param(const std::string& kind) {
  if (kind == "weak") return "@0.3";
  if (kind == "offset") return "@20";
  if (kind == "drift") return "@1";
  if (kind == "sensor_noise") return "@4";
  return "";
}

// A lock given without an angle strikes where the joint stands: the bench gives it that
// angle (the joint's latest reading, rounded to a unit), so that the SimHal and the 20-s
// evaluations on the true body lock it at the same place (an evaluation starts from the
// start pose, where a lock without an angle would hold it; and a robot that falls and is
// stood up again keeps the joint where it jammed).
models::FaultSet where_it_stands(const models::FaultSet& faults, const models::RobotModel& model,
                                 const std::optional<hal::Frame>& frame) {
  std::vector<models::Fault> out = faults.faults();
  for (models::Fault& f : out) {
    const int j = model.joint_index(f.target);
    if (f.kind == models::FaultKind::locked && f.params.empty() && j >= 0 && frame)
      f.params = {std::round(frame->joints[j].position_units)};
  }
  return models::FaultSet(out);
}

}  // namespace

int main(int argc, char** argv) try {
  cli::ArgParser args("recovery_matrix", "Fault matrix against the SimHal: detection, diagnosis, recovery.");
  args.positional("", "", 0, 0)
      .option("genome", "FILE", "the genome the daemon runs (default models/genomes/start.genome)")
      .option("kinds", "K,K", "fault kinds (default: all seven)")
      .option("joints", "J,J", "joints (default knee_l,hip_pitch_r,ankle_pitch_l); sensor kinds use J.position")
      .option("faults", "SPEC;SPEC", "explicit faults instead of kinds x joints (';'-separated canonical strings)")
      .option("time-scale", "X", "robot seconds per wall second (default 8)")
      .option("warmup", "S", "robot seconds before the injection (default 10)")
      .option("detect-timeout", "S", "robot seconds to wait for a diagnosis (default 30)")
      .option("budget-minutes", "M", "recovery budget per fault, wall minutes (default 0.5)")
      .option("population", "N", "the child's population (default 0: the daemon's, the preset's)")
      .option("threads", "N", "the child's threads (default 1)")
      .option("regait", "BIN", "the regait binary (default: build/regait)")
      .option("work", "DIR", "scratch directory (default: a temp dir, removed)")
      .option("seed-archive", "FILE", "each fault's archive starts as a copy of this one (a repertoire build's)")
      .flag("json", "one JSON object per fault, then a summary object (instead of the table)");
  if (!args.parse(argc - 1, argv + 1)) return 0;
  const auto self = fs::read_symlink("/proc/self/exe");
  const std::string regait_bin = args.get_or("regait", (self.parent_path().parent_path() / "regait").string());
  const std::string genome_path = args.get_or("genome", REGAIT_SOURCE_DIR "/models/genomes/start.genome");
  const double scale = args.get_double("time-scale", 8, 0.1, 1000);
  const double warmup = args.get_double("warmup", 10, 3, 1e5);
  const double detect_timeout = args.get_double("detect-timeout", 30, 1, 1e5);
  const double budget = args.get_double("budget-minutes", 0.5, 0.05, 1e4);
  const auto population = static_cast<int>(args.get_int("population", 0, 0, 100000));
  const auto threads = static_cast<int>(args.get_int("threads", 1, 1, 64));
  const fs::path work = args.get_or("work", (fs::temp_directory_path() / ("recovery_matrix." + std::to_string(::getpid()))).string());
  const bool remove_work = !args.has("work");

  std::vector<std::string> faults;
  if (args.has("faults")) {
    faults = split(*args.get("faults"), ';');
  } else {
    const auto kinds = split(args.get_or("kinds", "locked,limp,weak,offset,drift,sensor_dead,sensor_noise"), ',');
    const auto joints = split(args.get_or("joints", "knee_l,hip_pitch_r,ankle_pitch_l"), ',');
    for (const auto& k : kinds)
      for (const auto& j : joints)
        faults.push_back((k.rfind("sensor_", 0) == 0 ? j + ".position" : j) + ":" + k + default_param(k));
  }

  const auto model = models::load_model_file(REGAIT_SOURCE_DIR "/models/elvina.json");
  const sim::EvaluationConfig evaluation = sim::load_run_config("default").evaluation;
  const evolution::Genome genome = evolution::load_genome_file(genome_path);
  const double rate = model->world.control_hz;
  std::printf("recovery_matrix: genome %s (%s), time scale %.1f, budget %.2f min, population %d, threads %d\n",
              genome_path.c_str(), evolution::content_hash(genome).substr(0, 12).c_str(), scale, budget, population,
              threads);
  std::fflush(stdout);

  std::vector<Row> rows;
  for (std::size_t i = 0; i < faults.size(); ++i) {
    Row row;
    row.fault = faults[i];
    const models::FaultSet spec = models::FaultSet::parse(row.fault);
    models::validate_faults(*model, spec);
    const fs::path dir = work / std::to_string(i);
    fs::remove_all(dir);
    fs::create_directories(dir);
    if (args.has("seed-archive")) fs::copy_file(*args.get("seed-archive"), dir / "archive.db");
    {
      storage::Archive archive((dir / "archive.db").string());
      auto backend = std::make_unique<hal::SimHal>(model);
      hal::SimHal* sim = backend.get();
      hal::HardwareComponent hw(std::move(backend));
      daemon::Detector detector(model);
      daemon::Odometry odometry(model);
      daemon::ObserverChain observers{&detector, &odometry};
      daemon::LoopConfig lc;
      lc.time_scale = scale;
      lc.realtime = false;
      daemon::ControlLoop loop(hw, &observers, lc, sim::start_pose(*model));
      daemon::RecoveryConfig rc;
      rc.budget_minutes = budget;
      rc.population = population;
      rc.child_threads = threads;
      rc.regait_binary = regait_bin;
      rc.work_dir = (dir / "recovery").string();
      daemon::Supervisor supervisor(model, archive, loop, detector, sim, evaluation, rc);
      supervisor.set_odometry(&odometry);
      supervisor.set_hardware(&hw, sim, &odometry);
      supervisor.deploy_intact(genome);
      loop.start();
      supervisor.start();
      const auto robot_s = [&] { return loop.status().ticks / rate; };
      while (robot_s() < warmup) std::this_thread::sleep_for(std::chrono::milliseconds(10));

      const int deployments_before = supervisor.counters().deployments;
      const int diagnoses_before = supervisor.counters().diagnoses;
      const models::FaultSet injected = where_it_stands(spec, *model, loop.latest_frame());
      models::validate_faults(*model, injected);
      row.true_body = injected.to_string();
      supervisor.inject(injected);
      const std::uint64_t inject_tick = sim->truth().ticks;
      const double walked_at_injection = sim->truth().forward_m;
      const double estimated_at_injection = odometry.forward_m();
      const auto injected_at = Clock::now();
      const double inject_robot_s = robot_s();
      bool diagnosed = false;
      auto diagnosed_at = Clock::now();
      auto idle_since = Clock::now();
      std::uint64_t falls_seen = loop.status().falls;
      auto fell_at = Clock::now();
      while (true) {
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
        const auto c = supervisor.counters();
        if (!diagnosed && c.diagnoses > diagnoses_before) {
          diagnosed = true;
          diagnosed_at = Clock::now();
        }
        if (row.first_deploy_s < 0 && c.deployments > deployments_before)
          row.first_deploy_s = std::chrono::duration<double>(Clock::now() - injected_at).count();
        if (row.at60_hash.empty() && std::chrono::duration<double>(Clock::now() - injected_at).count() >= 60) {
          row.at60_hash = c.running_genome;
          row.at60_calibration = c.calibration;
        }
        if (!diagnosed && robot_s() - inject_robot_s > detect_timeout) break;
        // the recovery ends when its budget is spent; a new diagnosis ends one and starts
        // the next a moment later: done when none has run for 2 s and the robot walks, not
        // fallen in the last 10 s (a fall is probed, a calibration found by walks refined:
        // more may come) and no probe or trial session holding the HAL
        const daemon::LoopStatus st = loop.status();
        if (st.falls != falls_seen) {
          falls_seen = st.falls;
          fell_at = Clock::now();
        }
        const bool idle = diagnosed && !c.recover_run && !c.child_pid && st.mode == daemon::LoopMode::running &&
                          std::chrono::duration<double>(Clock::now() - fell_at).count() > 10;
        if (!idle) idle_since = Clock::now();
        if (idle && std::chrono::duration<double>(Clock::now() - diagnosed_at).count() > 5 &&
            std::chrono::duration<double>(Clock::now() - idle_since).count() > 2)
          break;
        if (std::chrono::duration<double>(Clock::now() - injected_at).count() > budget * 60 + detect_timeout / scale + 60)
          break;
      }
      const auto counters = supervisor.counters();
      row.deployments = counters.deployments - deployments_before;
      row.calibration = counters.calibration;
      if (row.at60_hash.empty()) {  // ended before 60 s
        row.at60_hash = counters.running_genome;
        row.at60_calibration = counters.calibration;
      }
      row.sim_walked_m = sim->truth().forward_m - walked_at_injection;
      row.estimated_m = odometry.forward_m() - estimated_at_injection;
      row.reverts = counters.reverts;
      supervisor.stop();
      loop.stop();
      row.deadline_misses = loop.status().deadline_misses;

      for (const auto& e : archive.fault_events()) {
        if (e.source != "detected") continue;
        long long seq = -1;
        if (e.evidence_json) seq = nlohmann::json::parse(*e.evidence_json).value("frame_sequence", -1ll);
        if (seq >= 0 && seq < static_cast<long long>(inject_tick)) {  // before the fault: a false alarm
          if (!row.false_alarms.empty()) row.false_alarms += ",";
          row.false_alarms += e.joint_or_sensor + ":" + e.kind;
          continue;
        }
        // the earliest diagnosis after the injection (the archive lists events newest first)
        if (row.diagnosis != "-" && seq >= row.latency_ticks + static_cast<long long>(inject_tick)) continue;
        row.diagnosis = e.joint_or_sensor + ":" + e.kind;
        const models::Fault& truth = injected.faults().front();
        row.right_target = e.joint_or_sensor == truth.target;
        row.right_kind = e.kind == models::fault_kind_name(truth.kind);
        if (e.evidence_json) {
          const auto ev = nlohmann::json::parse(*e.evidence_json);
          row.latency_ticks = static_cast<long long>(ev.value("frame_sequence", 0ull)) - static_cast<long long>(inject_tick);
        }
      }
      // every genome judged on the injected (true) body, through the HAL's corrections then
      row.intact_m = supervisor.evaluate(genome, {}).distance_m;
      const evolution::Outcome before = supervisor.evaluate(genome, injected);
      const auto on_truth = [&](const std::string& hash, const std::map<std::string, int>& calibration) {
        const models::FaultSet body = daemon::corrected_body(injected, calibration);
        if ((hash.empty() || hash == evolution::content_hash(genome)) && calibration.empty()) return before;
        const evolution::Genome g = hash.empty() ? genome : evolution::parse_genome(archive.genome(hash).text);
        return supervisor.evaluate(g, body);
      };
      const evolution::Outcome at60 = on_truth(row.at60_hash, row.at60_calibration);
      const evolution::Outcome after = on_truth(counters.running_genome, row.calibration);
      row.genome = counters.running_genome.empty() ? evolution::content_hash(genome) : counters.running_genome;
      walk_60s(row, model, evaluation,
               counters.running_genome.empty() ? genome : evolution::parse_genome(archive.genome(row.genome).text),
               injected);
      row.before_m = before.distance_m;
      row.before_fell = before.fell;
      row.at60_m = at60.distance_m;
      row.at60_fell = at60.fell;
      row.after_m = after.distance_m;
      row.after_fell = after.fell;
      row.worse_than_before = daemon::compare_on_damaged_body(after, before, daemon::RecoveryPolicyConfig{}, 0.02) < 0 ||
                              daemon::compare_on_damaged_body(at60, before, daemon::RecoveryPolicyConfig{}, 0.02) < 0;
    }
    if (args.has("json")) {
      const auto opt = [](double v, bool known) { return known ? nlohmann::json(v) : nlohmann::json(nullptr); };
      const nlohmann::json j = {{"fault", row.fault},
                                {"true_body", row.true_body},
                                {"diagnosis", row.diagnosis},
                                {"false_alarms", row.false_alarms},
                                {"latency_ticks", opt(static_cast<double>(row.latency_ticks), row.latency_ticks >= 0)},
                                {"first_deployment_s", opt(row.first_deploy_s, row.first_deploy_s >= 0)},
                                {"deployments", row.deployments},
                                {"intact_m", row.intact_m},
                                {"before_m", row.before_m},
                                {"before_fell", row.before_fell},
                                {"at60_m", row.at60_m},
                                {"at60_fell", row.at60_fell},
                                {"after_m", row.after_m},
                                {"after_fell", row.after_fell},
                                {"oracle_m", nullptr},
                                {"calibration_at60", daemon::to_string(row.at60_calibration)},
                                {"calibration", daemon::to_string(row.calibration)},
                                {"genome_at60", row.at60_hash},
                                {"genome", row.genome},
                                {"walk60_m", row.walk60_m ? nlohmann::json(*row.walk60_m) : nlohmann::json(nullptr)},
                                {"walk60_fell", row.walk60_fell},
                                {"walk60_estimated_m",
                                 row.walk60_estimated_m ? nlohmann::json(*row.walk60_estimated_m) : nlohmann::json(nullptr)},
                                {"sim_walked_m", row.sim_walked_m},
                                {"estimated_m", row.estimated_m},
                                {"reverts", row.reverts},
                                {"worse_than_before", row.worse_than_before},
                                {"deadline_misses", row.deadline_misses}};
      std::printf("%s\n", j.dump().c_str());
      std::fflush(stdout);
      rows.push_back(row);
      continue;
    }
    if (!row.false_alarms.empty()) std::printf("%-34s before the injection: %s\n", row.fault.c_str(), row.false_alarms.c_str());
    std::printf("%-34s (as %s) diagnosed %-34s latency %6lld ticks, first deployment %6.1f s, %d deployments, "
                "distance intact %.3f m, before %.3f m, after %.3f m\n",
                row.fault.c_str(), row.true_body.c_str(), row.diagnosis.c_str(), row.latency_ticks, row.first_deploy_s, row.deployments,
                row.intact_m, row.before_m, row.after_m);
    std::fflush(stdout);
    rows.push_back(row);
  }

  if (args.has("json")) {
    const auto median = [](std::vector<double> v) {
      if (v.empty()) return 0.0;
      std::sort(v.begin(), v.end());
      return v.size() % 2 ? v[v.size() / 2] : (v[v.size() / 2 - 1] + v[v.size() / 2]) / 2;
    };
    std::vector<double> at60, after;
    int worse = 0, walks_on = 0, estimate_within = 0;
    for (const Row& r : rows) {
      const double intact = std::max(std::abs(r.intact_m), 1e-9);
      at60.push_back(r.at60_m / intact);
      after.push_back(r.after_m / intact);
      worse += r.worse_than_before;
      // criterion 4: 60 s without a fall, at least 2.5 times the 20-s distance, the
      // odometry within 20 % of the SimHal's (of genomes that walk: after_m > 0.1 m)
      if (r.walk60_m && r.after_m > 0.1) {
        walks_on += !r.walk60_fell && *r.walk60_m >= 2.5 * r.after_m;
        estimate_within += std::abs(*r.walk60_estimated_m - *r.walk60_m) <= 0.2 * std::abs(*r.walk60_m);
      }
    }
    std::printf("%s\n", nlohmann::json{{"summary", true},
                                        {"faults", rows.size()},
                                        {"median_at60_fraction", median(at60)},
                                        {"median_after_fraction", median(after)},
                                        {"worse_than_before", worse},
                                        {"walkers", std::count_if(rows.begin(), rows.end(), [](const Row& r) { return r.after_m > 0.1; })},
                                        {"walk60_walks_on", walks_on},
                                        {"walk60_estimate_within_20pct", estimate_within}}
                             .dump()
                             .c_str());
    if (remove_work) fs::remove_all(work);
    return 0;
  }
  const auto frac = [](double v, double intact) {
    char b[32];
    if (std::abs(intact) < 0.05) std::snprintf(b, sizeof b, "n/a");
    else std::snprintf(b, sizeof b, "%.2f", v / intact);
    return std::string(b);
  };
  std::printf("\n| fault | diagnosis | joint | kind | latency (ticks) | first deployment (s) | deployments | "
              "intact (m) | before (m, frac) | after (m, frac) | before the injection |\n"
              "|---|---|---|---|---|---|---|---|---|---|---|\n");
  int detected = 0, right = 0;
  for (const Row& r : rows) {
    detected += r.diagnosis != "-";
    right += r.right_target && r.right_kind;
    std::printf("| %s | %s | %s | %s | %s | %s | %d | %.3f | %.3f (%s) | %.3f (%s) | %s |\n", r.fault.c_str(),
                r.diagnosis.c_str(), r.diagnosis == "-" ? "-" : r.right_target ? "yes" : "no",
                r.diagnosis == "-" ? "-" : r.right_kind ? "yes" : "no",
                r.latency_ticks >= 0 ? std::to_string(r.latency_ticks).c_str() : "-",
                r.first_deploy_s >= 0 ? (std::to_string(static_cast<int>(std::lround(r.first_deploy_s)))).c_str() : "-",
                r.deployments, r.intact_m, r.before_m, frac(r.before_m, r.intact_m).c_str(), r.after_m,
                frac(r.after_m, r.intact_m).c_str(), r.false_alarms.empty() ? "-" : r.false_alarms.c_str());
  }
  std::printf("\ndiagnosed %d of %zu, right joint and kind %d; genome %s\n", detected, rows.size(), right,
              genome_path.c_str());
  if (remove_work) {
    std::error_code ec;
    fs::remove_all(work, ec);
  }
  return 0;
} catch (const std::exception& e) {
  std::cerr << "recovery_matrix: " << e.what() << "\n";
  return 1;
}
