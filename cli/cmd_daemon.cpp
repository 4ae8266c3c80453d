#include "cli/cmd_daemon.hpp"

#include <pthread.h>
#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>

#include "base/log.hpp"
#include "cli/cli_args.hpp"
#include "cli/commands.hpp"
#include "daemon/api_facade.hpp"
#include "daemon/control_loop.hpp"
#include "daemon/daemon_config.hpp"
#include "daemon/detector.hpp"
#include "daemon/odometry.hpp"
#include "daemon/on_robot.hpp"
#include "daemon/reload.hpp"
#include "daemon/repertoire_file.hpp"
#include "daemon/service_notify.hpp"
#include "daemon/supervisor.hpp"
#include "hal/dynamixel/dynamixel_hal.hpp"
#include "hal/sim_hal.hpp"
#include "models/faults.hpp"
#include "sim/run_config.hpp"
#include "storage/archive.hpp"
#include "web/api_server.hpp"
#include "web/api_token.hpp"

namespace regait::cli {

namespace {

using Clock = std::chrono::steady_clock;

// The repertoire file (recovery.repertoire_file, else the model's shipped one beside the
// model file: models/repertoire/<model>.json) into the archive, before the supervisor
// loads its repertoire from it. A file that cannot be used is logged and skipped: the
// daemon runs without it, the archive untouched (the import is one transaction).
void import_repertoire(const daemon::DaemonConfig& config, const models::RobotModel& model,
                       const sim::EvaluationConfig& evaluation, storage::Archive& archive) {
  if (!config.recovery.repertoire) return;
  std::string file = config.recovery.repertoire_file;
  if (file.empty()) {
    const std::filesystem::path model_file = config.model_path.empty() ? default_model_path() : config.model_path;
    const std::filesystem::path shipped = model_file.parent_path() / "repertoire" / (model.name + ".json");
    if (!std::filesystem::exists(shipped)) return;
    file = shipped.string();
  }
  try {
    const daemon::RepertoireImport r = daemon::import_repertoire_file(archive, model, file, evaluation);
    log::info("repertoire.imported", {{"file", file}, {"conditions", std::to_string(r.conditions)},
                                      {"entries", std::to_string(r.entries)},
                                      {"genomes_added", std::to_string(r.genomes_added)},
                                      {"reevaluated", r.reevaluated ? "true" : "false"}});
  } catch (const std::exception& e) {
    log::warn("repertoire.refused", {{"file", file}, {"what", e.what()}});
  }
}

std::string self_path() {
  std::error_code ec;
  const auto p = std::filesystem::read_symlink("/proc/self/exe", ec);
  return ec ? std::string("regait") : p.string();
}

// The REST API (docs/api.md), listening; null when disabled. Without api.token_file the
// token is api.token next to the archive, generated on first use.
std::unique_ptr<web::ApiServer> start_api(web::ApiConfig config, const std::string& archive_path,
                                          web::DaemonFacade& facade) {
  if (!config.enabled) return nullptr;
  const bool default_token = config.token_file.empty();
  if (default_token) config.token_file = (std::filesystem::path(archive_path).parent_path() / "api.token").string();
  auto server = std::make_unique<web::ApiServer>(facade, config, default_token);
  server->start();
  return server;
}

}  // namespace

int cmd_daemon(int argc, char** argv) {
  ArgParser args("daemon",
                 "Runs the robot: the best controller through the HAL at a fixed rate, the fault\n"
                 "detector on every frame, and recovery by off-line evolution on the damaged model\n"
                 "with hot-swapping (docs/daemon.md). SIGTERM or SIGINT stop it cleanly; SIGHUP\n"
                 "re-reads --config and applies what can change at run time. Under systemd it\n"
                 "reports readiness and feeds the watchdog ($NOTIFY_SOCKET, $WATCHDOG_USEC).");
  args.positional("", "", 0, 0)
      .option("config", "FILE", "daemon configuration (JSON, docs/daemon.md); default: built-in defaults")
      .option("archive", "FILE", "genome archive (overrides the configuration)")
      .option("time-scale", "X", "robot seconds per wall second (overrides the configuration; 0: as fast as possible)")
      .option("inject", "SPEC", "sim backend: inject these faults (canonical string) after --inject-after seconds")
      .option("inject-after", "S", "robot seconds before --inject (default 10)")
      .option("run-for", "S", "stop after S wall seconds (default: until SIGTERM/SIGINT)")
      .option("api-port", "N", "REST API port (overrides the configuration; 0: any free port, logged)")
      .flag("print-config", "print the effective configuration as JSON and exit");
  if (!args.parse(argc, argv)) return 0;

  daemon::DaemonConfig config;
  try {
    config = args.has("config") ? daemon::load_daemon_config(*args.get("config")) : daemon::DaemonConfig{};
  } catch (const daemon::DaemonConfigError& e) {
    std::cerr << "regait daemon: " << e.what() << "\n";
    return 2;
  }
  const bool default_archive = !args.has("archive") && config.archive_path.empty();
  // the command-line overrides and the defaults filled in; again on every SIGHUP reload
  const auto prepare = [&args](daemon::DaemonConfig& c) {
    if (args.has("time-scale")) c.loop.time_scale = args.get_double("time-scale", 1, 0, 1000);
    if (args.has("archive")) c.archive_path = *args.get("archive");
    if (args.has("api-port")) c.api.port = static_cast<int>(args.get_int("api-port", 8080, 0, 65535));
    if (c.archive_path.empty()) c.archive_path = storage::default_archive_path();
    if (c.recovery.work_dir.empty())
      c.recovery.work_dir = (std::filesystem::path(c.archive_path).parent_path() / "recovery").string();
    if (c.recovery.regait_binary.empty()) c.recovery.regait_binary = self_path();
    if (c.genome_path.empty()) c.genome_path = default_start_genome();
    if (c.loop.time_scale == 0) c.loop.realtime = false;  // a busy loop must not run SCHED_FIFO
  };
  prepare(config);
  if (args.has("print-config")) {
    std::cout << daemon::to_json(config).dump(2) << "\n";
    return 0;
  }
  log::set_level(log::level_from_string(config.log_level));
  const double inject_after = args.get_double("inject-after", 10, 0, 1e7);
  const double run_for = args.get_double("run-for", 0, 0, 1e9);
  std::optional<models::FaultSet> inject;
  if (args.has("inject")) inject = models::FaultSet::parse(*args.get("inject"));

  // systemd's notification socket and watchdog, read (and unset, so the evolution
  // children do not inherit them) before any thread starts
  daemon::ServiceNotifier notifier = daemon::ServiceNotifier::from_environment();

  // Signals go to the main thread only, through sigwait; every thread inherits the mask.
  sigset_t stop_signals;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGTERM);
  sigaddset(&stop_signals, SIGINT);
  sigaddset(&stop_signals, SIGHUP);  // reload
  pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);

  const auto model = load_model_or_default(config.model_path);
  const sim::EvaluationConfig evaluation = sim::load_run_config(config.evaluation).evaluation;
  if (inject) models::validate_faults(*model, *inject);
  storage::Archive::Options options;
  options.create_directories = default_archive;
  storage::Archive archive(config.archive_path, options);

  std::optional<evolution::Genome> start_genome;
  if (!config.genome_path.empty()) start_genome = evolution::load_genome_file(config.genome_path);
  import_repertoire(config, *model, evaluation, archive);

  // ---- the HAL backend: the simulated twin, or Dynamixel servos on a serial bus ----
  // With the bus there is no SimHal: fault injection is refused (inject into the bus
  // emulator instead) and the ground truth (walked_m) is the emulator's.
  if (config.hal_backend == "dynamixel") {
    if (inject) {
      std::cerr << "regait daemon: --inject needs the sim backend (with the bus emulator, write 'fault SPEC' to its "
                   "control FIFO)\n";
      return 2;
    }
    if (config.loop.time_scale != 1) {
      std::cerr << "regait daemon: hal.backend \"dynamixel\" runs in real time: time_scale must be 1\n";
      return 2;
    }
  }
  // hal.sim_model: the SimHal may simulate another body than the daemon's model (a stand-in
  // for the real robot); the faults it is given are checked against it
  daemon::RobotHal robot = daemon::make_robot_hal(config, model);
  hal::SimHal* sim = robot.sim;
  hal::dynamixel::DynamixelHal* bus = robot.bus;
  if (sim && inject) models::validate_faults(sim->model(), *inject);
  // ---- end of the backend ----
  hal::HardwareComponent hardware(std::move(robot.backend));
  daemon::Detector detector(model, config.detector);
  // the daemon's own estimate of the distance walked, from the frames alone (docs/daemon.md, "Odometry")
  std::optional<daemon::Odometry> odometry;
  if (model->sensors.imu) odometry.emplace(model);
  daemon::ObserverChain observers{&detector, odometry ? &*odometry : nullptr};
  daemon::ControlLoop loop(hardware, &observers, config.loop, sim::start_pose(*model));
  daemon::Supervisor supervisor(model, archive, loop, detector, sim, evaluation, config.recovery);
  if (odometry) supervisor.set_odometry(&*odometry);  // a swap's progress measured on the robot
  supervisor.set_hardware(&hardware, sim, odometry ? &*odometry : nullptr);  // the offset probe after a fall

  log::info("daemon.start", {{"pid", std::to_string(::getpid())}, {"model", model->name},
                             {"hal", config.hal_backend},
                             {"sim_model", config.sim_model_path.empty() ? "-" : config.sim_model_path},
                             {"rate_hz", fixed(config.loop.rate_hz, 1)},
                             {"time_scale", fixed(config.loop.time_scale, 2)}, {"archive", archive.path()},
                             {"fallback", daemon::to_string(config.loop.fallback)},
                             {"genome", config.genome_path.empty() ? "-" : config.genome_path}});
  // evolution continued on the robot between walks (recovery.on_robot; docs/daemon.md)
  std::unique_ptr<daemon::OnRobotEvolution> on_robot;
  if (config.on_robot.trials > 0) {
    on_robot = std::make_unique<daemon::OnRobotEvolution>(hardware, sim, loop, supervisor, archive, model, evaluation,
                                                          sim::load_run_config(config.evaluation).evolution,
                                                          config.on_robot);
  }
  daemon::ApiFacade api_facade(model, supervisor, loop, sim, archive);
  if (on_robot) api_facade.set_on_robot(on_robot.get());
  if (on_robot && odometry) on_robot->set_odometry(&*odometry);
  if (bus) api_facade.set_bus(bus);
  if (odometry) api_facade.set_odometry(&*odometry);
  std::unique_ptr<web::ApiServer> api;
  try {
    api = start_api(config.api, config.archive_path, api_facade);
  } catch (const std::exception& e) {
    std::cerr << "regait daemon: " << e.what() << "\n";
    return 2;
  }
  // SIGHUP: what can change at run time (docs/daemon.md, "Reload").
  daemon::ConfigReloader reloader(args.has("config") ? *args.get("config") : "", config, prepare);
  double summary_interval_s = config.summary_interval_s;
  reloader.add_listener({"log", {"log_level"}, [](const daemon::DaemonConfig& c) {
                           log::set_level(log::level_from_string(c.log_level));
                         }});
  reloader.add_listener({"summary", {"summary_interval_s"},
                         [&summary_interval_s](const daemon::DaemonConfig& c) { summary_interval_s = c.summary_interval_s; }});
  reloader.add_listener({"supervisor", daemon::kReloadableRecoveryKeys,
                         [&supervisor](const daemon::DaemonConfig& c) { supervisor.set_recovery_config(c.recovery); }});
  reloader.add_listener({"api", web::kReloadableApiKeys, [&api](const daemon::DaemonConfig& c) {
                           if (api) api->reload(c.api);
                         }});

  supervisor.deploy_intact(start_genome);
  loop.start();
  supervisor.start();
  if (on_robot) on_robot->start();
  std::optional<daemon::WatchdogFeeder> watchdog;
  if (const auto timeout = notifier.watchdog_timeout()) watchdog.emplace(notifier, *timeout / 2);
  if (notifier.enabled())
    log::info("service.notify", {{"socket", notifier.socket_name()},
                                 {"watchdog_s", watchdog ? fixed(notifier.watchdog_timeout()->count() / 1e6, 3) : "-"}});
  // the session's state and trials walked, for the summary line ("-" when off)
  const auto on_robot_summary = [&]() -> std::string {
    if (!on_robot) return "-";
    const daemon::OnRobotStatus o = on_robot->status();
    return o.state + ":" + std::to_string(o.trials);
  };
  const auto service_status = [&] { return daemon::service_status_line(loop.status(), supervisor.counters()); };

  const auto started = Clock::now();
  auto last_summary = started;
  int stop_signal = 0;
  bool ready = false;
  while (true) {
    // the wait is short enough for the watchdog's pings to stay on time
    long wait_ns = 200'000'000;
    if (watchdog) wait_ns = std::min<long>(wait_ns, std::chrono::nanoseconds(watchdog->period()).count() / 4);
    const timespec wait{0, wait_ns};
    const int sig = sigtimedwait(&stop_signals, nullptr, &wait);
    if (sig == SIGTERM || sig == SIGINT) {
      stop_signal = sig;
      break;
    }
    if (sig == SIGHUP) {
      if (reloader.path().empty()) {
        log::warn("config.reload_skipped", {{"note", "started without --config: nothing to re-read"}});
      } else {
        if (ready) notifier.reloading();  // before READY=1 systemd is still waiting for it
        reloader.reload();
        if (ready) notifier.ready(service_status());
      }
    }
    if (!ready && loop.status().ticks > 0) {  // the loop runs: the service is up
      ready = true;
      notifier.ready(service_status());
    }
    if (watchdog && ready) watchdog->poll(Clock::now(), loop.status());
    if (bus) bus->log_events();  // what the tick queued: hardware errors, reboots, silent servos
    const double wall_s = std::chrono::duration<double>(Clock::now() - started).count();
    if (run_for > 0 && wall_s >= run_for) break;
    const daemon::LoopStatus s = loop.status();
    const double robot_s = s.ticks / config.loop.rate_hz;
    if (inject && robot_s >= inject_after) {
      try {
        supervisor.inject(*inject);
      } catch (const std::exception& e) {
        log::error("fault.inject_failed", {{"what", e.what()}});
      }
      inject.reset();
    }
    if (std::chrono::duration<double>(Clock::now() - last_summary).count() >= summary_interval_s) {
      last_summary = Clock::now();
      const auto c = supervisor.counters();
      const auto truth = sim ? sim->truth() : hal::SimTruth{};
      const auto bus_stats = bus ? bus->bus_stats() : hal::BusStats{};
      log::info("summary", {{"ticks", std::to_string(s.ticks)}, {"deadline_misses", std::to_string(s.deadline_misses)},
                            {"max_tick_us", fixed(s.max_tick_us, 0)}, {"mode", daemon::to_string(s.mode)},
                            {"realtime", s.realtime ? "true" : "false"},
                            {"genome", s.genome_hash.substr(0, 12)}, {"condition", c.condition},
                            {"genome_distance_m", fixed(c.running_distance_m, 3)},
                            {"walked_m", sim ? fixed(truth.forward_m, 3) : "-"},
                            {"estimated_m", odometry ? fixed(odometry->forward_m(), 3) : "-"},
                            {"falls", sim ? std::to_string(truth.falls) : std::to_string(s.falls)},
                            {"bus_p50_us", bus ? fixed(bus_stats.p50_us, 0) : "-"},
                            {"bus_p99_us", bus ? fixed(bus_stats.p99_us, 0) : "-"},
                            {"child", c.child_pid ? std::to_string(*c.child_pid) : "-"},
                            {"on_robot", on_robot_summary()}});
      notifier.status(daemon::service_status_line(s, c));
    }
  }
  notifier.stopping();
  log::info("daemon.stopping", {{"signal", stop_signal ? strsignal(stop_signal) : "run-for"}});
  if (api) api->stop();
  if (on_robot) on_robot->stop();  // a trial under way ends within a tick; the loop has its HAL back
  supervisor.stop();
  loop.stop();
  if (bus) {
    bus->log_events();
    const hal::BusStats b = bus->bus_stats();
    log::info("bus.stats", {{"port", b.port}, {"ticks", std::to_string(b.ticks)}, {"retries", std::to_string(b.retries)},
                            {"missed_replies", std::to_string(b.missed_replies)}, {"crc_errors", std::to_string(b.crc_errors)},
                            {"reboots", std::to_string(b.reboots)}, {"bus_p50_us", fixed(b.p50_us, 0)},
                            {"bus_p99_us", fixed(b.p99_us, 0)}, {"bus_max_us", fixed(b.max_us, 0)}});
  }
  const auto s = loop.status();
  const auto last = loop.last_command();
  log::info("daemon.stop", {{"ticks", std::to_string(s.ticks)}, {"deadline_misses", std::to_string(s.deadline_misses)},
                            {"mode", daemon::to_string(s.mode)}, {"hal", s.hal_state},
                            {"last_command", last.torque_enabled ? "stand" : "torque_off"}});
  return 0;
}

}  // namespace regait::cli
