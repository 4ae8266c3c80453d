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
//                       body with the *injected* fault: the genome running at the fault and
//                       the last one deployed for it, as fractions of the starting genome's
//                       distance on the intact body
// One line per fault, then a table. Numbers, not a test.
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "cli/cli_args.hpp"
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
  std::string diagnosis = "-";
  std::string false_alarms;  // diagnosed before the injection
  bool right_target = false, right_kind = false;
  long long latency_ticks = -1;
  double first_deploy_s = -1;
  int deployments = 0;
  double intact_m = 0, before_m = 0, after_m = 0;
  std::uint64_t deadline_misses = 0;
};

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

}  // namespace

int main(int argc, char** argv) try {
  cli::ArgParser args("recovery_matrix", "Fault matrix against the SimHal: detection, diagnosis, recovery.");
  args.positional("", "", 0, 0)
      .option("genome", "FILE", "the genome the daemon runs (default models/genomes/start.genome)")
      .option("kinds", "K,K", "fault kinds (default: all seven)")
      .option("joints", "J,J", "joints (default knee_l,hip_pitch_r,ankle_pitch_l); sensor kinds use J.position")
      .option("faults", "SPEC;SPEC", "explicit faults instead of kinds x joints (';'-separated canonical strings)")
      .option("time-scale", "X", "robot seconds per wall second (default 8)")
      .option("warmup", "S", "robot seconds before the injection (default 8)")
      .option("detect-timeout", "S", "robot seconds to wait for a diagnosis (default 30)")
      .option("budget-minutes", "M", "recovery budget per fault, wall minutes (default 0.5)")
      .option("population", "N", "the child's population (default 64)")
      .option("threads", "N", "the child's threads (default 1)")
      .option("regait", "BIN", "the regait binary (default: build/regait)")
      .option("work", "DIR", "scratch directory (default: a temp dir, removed)");
  if (!args.parse(argc - 1, argv + 1)) return 0;
  const auto self = fs::read_symlink("/proc/self/exe");
  const std::string regait_bin = args.get_or("regait", (self.parent_path().parent_path() / "daemon" / "regait").string());
  const std::string genome_path = args.get_or("genome", REGAIT_SOURCE_DIR "/models/genomes/start.genome");
  const double scale = args.get_double("time-scale", 8, 0.1, 1000);
  const double warmup = args.get_double("warmup", 8, 3, 1e5);
  const double detect_timeout = args.get_double("detect-timeout", 30, 1, 1e5);
  const double budget = args.get_double("budget-minutes", 0.5, 0.05, 1e4);
  const auto population = static_cast<int>(args.get_int("population", 64, 8, 100000));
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
    const models::FaultSet injected = models::FaultSet::parse(row.fault);
    models::validate_faults(*model, injected);
    const fs::path dir = work / std::to_string(i);
    fs::remove_all(dir);
    fs::create_directories(dir);
    {
      storage::Archive archive((dir / "archive.db").string());
      auto backend = std::make_unique<hal::SimHal>(model);
      hal::SimHal* sim = backend.get();
      hal::HardwareComponent hw(std::move(backend));
      daemon::Detector detector(model);
      daemon::LoopConfig lc;
      lc.time_scale = scale;
      lc.realtime = false;
      daemon::ControlLoop loop(hw, &detector, lc, sim::start_pose(*model));
      daemon::RecoveryConfig rc;
      rc.budget_minutes = budget;
      rc.population = population;
      rc.child_threads = threads;
      rc.regait_binary = regait_bin;
      rc.work_dir = (dir / "recovery").string();
      daemon::Supervisor supervisor(model, archive, loop, detector, sim, evaluation, rc);
      supervisor.deploy_intact(genome);
      loop.start();
      supervisor.start();
      const auto robot_s = [&] { return loop.status().ticks / rate; };
      while (robot_s() < warmup) std::this_thread::sleep_for(std::chrono::milliseconds(10));

      const int deployments_before = supervisor.counters().deployments;
      const int diagnoses_before = supervisor.counters().diagnoses;
      supervisor.inject(injected);
      const std::uint64_t inject_tick = sim->truth().ticks;
      const auto injected_at = Clock::now();
      const double inject_robot_s = robot_s();
      bool diagnosed = false;
      auto diagnosed_at = Clock::now();
      auto idle_since = Clock::now();
      while (true) {
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
        const auto c = supervisor.counters();
        if (!diagnosed && c.diagnoses > diagnoses_before) {
          diagnosed = true;
          diagnosed_at = Clock::now();
        }
        if (row.first_deploy_s < 0 && c.deployments > deployments_before)
          row.first_deploy_s = std::chrono::duration<double>(Clock::now() - injected_at).count();
        if (!diagnosed && robot_s() - inject_robot_s > detect_timeout) break;
        // the recovery ends when its budget is spent; a new diagnosis ends one and starts
        // the next a moment later: done when none has run for 2 s
        const bool idle = diagnosed && !c.recover_run && !c.child_pid;
        if (!idle) idle_since = Clock::now();
        if (idle && std::chrono::duration<double>(Clock::now() - diagnosed_at).count() > 5 &&
            std::chrono::duration<double>(Clock::now() - idle_since).count() > 2)
          break;
        if (std::chrono::duration<double>(Clock::now() - injected_at).count() > budget * 60 + detect_timeout / scale + 60)
          break;
      }
      const auto counters = supervisor.counters();
      row.deployments = counters.deployments - deployments_before;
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
      row.intact_m = supervisor.evaluate(genome, {}).distance_m;
      row.before_m = supervisor.evaluate(genome, injected).distance_m;
      row.after_m = row.before_m;
      std::string last_hash;
      for (const auto& d : archive.deployments())  // newest first
        if (d.reason.find("fault") != std::string::npos && last_hash.empty()) last_hash = d.genome_hash;
      if (!last_hash.empty())
        row.after_m = supervisor.evaluate(evolution::parse_genome(archive.genome(last_hash).text), injected).distance_m;
    }
    if (!row.false_alarms.empty()) std::printf("%-34s before the injection: %s\n", row.fault.c_str(), row.false_alarms.c_str());
    std::printf("%-34s diagnosed %-34s latency %6lld ticks, first deployment %6.1f s, %d deployments, "
                "distance intact %.3f m, before %.3f m, after %.3f m\n",
                row.fault.c_str(), row.diagnosis.c_str(), row.latency_ticks, row.first_deploy_s, row.deployments,
                row.intact_m, row.before_m, row.after_m);
    std::fflush(stdout);
    rows.push_back(row);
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
