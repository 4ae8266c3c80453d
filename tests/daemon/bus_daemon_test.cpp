// End to end over a real pseudo-terminal: `regait bus-emulator` and `regait daemon` with
// hal.backend "dynamixel", as two processes, the way docs/hardware.md runs them. The
// daemon walks the shipped walker through the bus; each bus fault injected through the
// emulator's control FIFO gives its log line, the fallback and a recovery when the bus
// comes back, without a crash; a knee locked in the emulator is diagnosed through it.
// Every process is a ChildGuard (tests/common/child_guard.hpp): killed with its group on
// every exit path; every wait has a deadline.
#include <gtest/gtest.h>
#include <unistd.h>

#include <fstream>
#include <iterator>
#include <memory>

#include "daemon_process.hpp"
#include "tests/common/child_guard.hpp"
#include "tests/common/deadline.hpp"

namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

template <typename F>
bool eventually(F&& condition, std::chrono::milliseconds timeout) {
  return test_support::wait_until(std::forward<F>(condition), timeout, 50ms);
}

// A regait process, its stderr (the logfmt log) in a file the test reads while it runs.
class ProcessGroup {
 public:
  ProcessGroup(std::vector<std::string> argv, const fs::path& log)
      : log_(log),
        guard_(test_support::Spawn{.argv = std::move(argv), .out = test_support::Output::null(),
                                   .err = test_support::Output::file(log)}) {}
  std::string log() const { return daemon_test::read_log_file(log_); }
  bool log_has(const std::string& text) const { return log().find(text) != std::string::npos; }
  int count(const std::string& text) const { return daemon_test::occurrences(log(), text); }
  void signal(int sig) const { guard_.signal(sig); }
  std::optional<int> wait(std::chrono::milliseconds timeout) { return guard_.wait(timeout); }
  bool running() { return !guard_.try_reap().has_value(); }
  void kill_all() { guard_.kill(); }

 private:
  fs::path log_;
  test_support::ChildGuard guard_;
};

struct Bus {
  explicit Bus(const std::string& name)
      : dir(daemon_test::scratch_dir(name)), link((dir / "bus").string()) {
    start_emulator();
  }
  void start_emulator() {
    emulator_process = std::make_unique<ProcessGroup>(
        std::vector<std::string>{REGAIT_BINARY, "bus-emulator", "--link", link, "--summary-interval", "1"},
        dir / ("emulator-" + std::to_string(++emulators) + ".log"));
    EXPECT_TRUE(eventually([&] { return fs::exists(link) && fs::exists(link + ".ctl"); }, 10s)) << emulator().log();
  }
  ProcessGroup& emulator() { return *emulator_process; }
  // A line to the emulator's control FIFO; the emulator logs it with its result.
  void command(const std::string& line) {
    std::ofstream(link + ".ctl") << line << "\n";
    const std::string logged = line.find(' ') == std::string::npos ? "line=" + line : "line=\"" + line + "\"";
    EXPECT_TRUE(eventually([&] { return emulator().log_has(logged); }, 5s)) << line;
  }
  // The emulator's walked distance, from a fresh "status" command.
  double walked_m() {
    const int before = emulator().count("event=emulator.command line=status");
    std::ofstream(link + ".ctl") << "status\n";
    eventually([&] { return emulator().count("event=emulator.command line=status") > before; }, 5s);
    const std::string log = emulator().log();
    const auto at = log.rfind("result=\"walked_m=");
    return at == std::string::npos ? -1 : std::stod(log.substr(at + 17));
  }
  std::unique_ptr<ProcessGroup> start_daemon(const std::string& extra = "") {
    const fs::path config = dir / "config.json";
    std::ofstream(config) << R"({"hal": {"backend": "dynamixel", "port": ")" << link
                          << R"(", "baud": 1000000}, "summary_interval_s": 1, "api": {"port": 0}, "archive": ")"
                          << (dir / "archive.db").string() << R"(", "recovery": {"population": 32, "budget_minutes": 1, "work_dir": ")"
                          << (dir / "recovery").string() << R"("})" << extra << "}";
    auto d = std::make_unique<ProcessGroup>(std::vector<std::string>{REGAIT_BINARY, "daemon", "--config", config.string()},
                                            dir / "daemon.log");
    EXPECT_TRUE(eventually([&] { return d->log_has("event=dynamixel.configured"); }, 30s)) << d->log();
    EXPECT_TRUE(eventually([&] { return d->log_has("mode=running"); }, 30s)) << d->log();
    return d;
  }
  fs::path dir;
  std::string link;
  int emulators = 0;
  std::unique_ptr<ProcessGroup> emulator_process;
};

// The last summary's mode.
std::string mode(const ProcessGroup& d) {
  const std::string log = d.log();
  const auto at = log.rfind("event=summary ");
  if (at == std::string::npos) return "";
  const auto m = log.find("mode=", at);
  return log.substr(m + 5, log.find(' ', m) - m - 5);
}

TEST(BusDaemon, WalksThroughTheBusAndRidesOutEveryBusFault) {
  Bus bus("bus-walk");
  auto daemon = bus.start_daemon();
  const double start_m = bus.walked_m();
  std::this_thread::sleep_for(10s);
  const double walked = bus.walked_m() - start_m;
  EXPECT_GT(walked, 0.3) << "the walker covers about 0.5 m in 10 s; " << bus.emulator().log();
  EXPECT_FALSE(daemon->log_has("event=diagnosis")) << "a healthy robot over the bus";

  // a servo that stops answering: a clear line, the fallback, and back when it answers
  bus.command("silence knee_l");
  EXPECT_TRUE(eventually([&] { return daemon->log_has("event=bus.servo_silent joint=knee_l id=3"); }, 5s)) << daemon->log();
  EXPECT_TRUE(eventually([&] { return mode(*daemon) == "hal_error"; }, 5s)) << daemon->log();
  const int configured = daemon->count("event=dynamixel.configured");
  bus.command("answer knee_l");
  EXPECT_TRUE(eventually([&] { return daemon->count("event=dynamixel.configured") > configured; }, 10s)) << daemon->log();
  EXPECT_TRUE(eventually([&] { return mode(*daemon) == "running"; }, 10s)) << daemon->log();

  // replies lost and corrupt: retried within the tick, said in the log, still running
  bus.command("drop 0.05");
  bus.command("corrupt 0.05");
  EXPECT_TRUE(eventually([&] { return daemon->log_has("event=bus.degraded"); }, 10s)) << daemon->log();
  std::this_thread::sleep_for(2s);
  EXPECT_EQ(mode(*daemon), "running");
  bus.command("bus-ok");

  // an overload shutdown: rebooted, torque back
  bus.command("overload ankle_pitch_r");
  EXPECT_TRUE(eventually([&] { return daemon->log_has("event=bus.reboot joint=ankle_pitch_r id=9 reason=overload"); }, 5s))
      << daemon->log();
  EXPECT_TRUE(eventually([&] { return daemon->log_has("event=bus.torque_back joint=ankle_pitch_r"); }, 5s)) << daemon->log();

  // the bus gone (the emulator killed): the daemon holds its fallback and keeps trying;
  // a bus back (a new emulator, servos fresh from power-on) is configured and walked again
  bus.emulator().kill_all();
  EXPECT_TRUE(eventually([&] { return mode(*daemon) == "hal_error"; }, 5s)) << daemon->log();
  const int before = daemon->count("event=dynamixel.configured");
  bus.start_emulator();
  EXPECT_TRUE(eventually([&] { return daemon->count("event=dynamixel.configured") > before; }, 10s)) << daemon->log();
  EXPECT_TRUE(eventually([&] { return mode(*daemon) == "running"; }, 10s)) << daemon->log();
  EXPECT_TRUE(daemon->log_has("eeprom_writes=36")) << "the new servos' EEPROM set up again";

  EXPECT_TRUE(daemon->running());
  daemon->signal(SIGTERM);
  const auto status = daemon->wait(20s);
  ASSERT_TRUE(status.has_value()) << "stops within 20 s";
  EXPECT_TRUE(WIFEXITED(*status) && WEXITSTATUS(*status) == 0) << daemon->log();
  EXPECT_TRUE(daemon->log_has("event=dynamixel.deactivated torque=\"on (holding)\""));
  EXPECT_TRUE(daemon->log_has("event=bus.stats"));
  EXPECT_TRUE(bus.emulator().running()) << "the emulator outlives its client";
}

TEST(BusDaemon, ALockedKneeInTheEmulatorIsDiagnosedThroughTheBus) {
  Bus bus("bus-locked");
  auto daemon = bus.start_daemon();
  std::this_thread::sleep_for(6s);  // the detector's first windows
  bus.command("fault knee_l:locked");
  ASSERT_TRUE(eventually([&] { return daemon->log_has("event=diagnosis fault=knee_l:locked"); }, 30s))
      << daemon->log() << bus.emulator().log();
  // the first diagnosis: the knee's overload shutdowns are no weak servos, and the stand-up
  // after a fall keeps the knee jammed where it was
  const std::string log = daemon->log();
  EXPECT_EQ(log.find("event=diagnosis "), log.find("event=diagnosis fault=knee_l:locked")) << log;
}

// Trials on the robot through the Dynamixel backend (regait evolve-gait --on robot with
// the daemon's configuration, hal.backend "dynamixel"): the bus carries the servos only,
// so the robot cannot measure its own progress there yet; the command says so at once
// instead of waiting for a robot that never stands, and refuses what the bus cannot do.
TEST(BusDaemon, TrialsOnTheBusSayWhatTheRobotCannotMeasure) {
  Bus bus("bus-trials");
  const fs::path config = bus.dir / "config.json";
  std::ofstream(config) << R"({"hal": {"backend": "dynamixel", "port": ")" << bus.link << R"(", "baud": 1000000}})";
  ProcessGroup evolve({REGAIT_BINARY, "evolve-gait", "--on", "robot", "--robot-config", config.string(), "--trials",
                       "2", "--no-archive", "--out", (bus.dir / "run").string()},
                      bus.dir / "evolve.log");
  const auto status = evolve.wait(60s);
  ASSERT_TRUE(status.has_value()) << evolve.log();
  EXPECT_NE(WEXITSTATUS(*status), 0) << evolve.log();
  EXPECT_TRUE(evolve.log_has("event=dynamixel.configured")) << "it reached the servos: " << evolve.log();
  EXPECT_TRUE(evolve.log_has("the dynamixel HAL reports no IMU or no foot switches")) << evolve.log();
  for (const std::vector<std::string>& bad : std::vector<std::vector<std::string>>{
           {"--faults", "knee_l:limp"}, {"--time-scale", "0"}, {"--robot-model", "models/elvina-real.json"}}) {
    std::vector<std::string> argv = {REGAIT_BINARY, "evolve-gait", "--on", "robot", "--robot-config", config.string(),
                                     "--trials", "1", "--no-archive", "--out", (bus.dir / "bad").string()};
    argv.insert(argv.end(), bad.begin(), bad.end());
    ProcessGroup refused(argv, bus.dir / "refused.log");
    const auto code = refused.wait(20s);
    ASSERT_TRUE(code.has_value()) << bad[0];
    EXPECT_EQ(WEXITSTATUS(*code), 2) << bad[0] << ": " << refused.log();
    EXPECT_TRUE(refused.log_has(bad[0])) << refused.log();
  }
}

TEST(BusDaemon, RefusesToInjectAndToRunFasterThanRealTime) {
  const fs::path dir = daemon_test::scratch_dir("bus-refuse");
  const fs::path config = dir / "config.json";
  std::ofstream(config) << R"({"hal": {"backend": "dynamixel", "port": "/nonexistent"}, "time_scale": 8})";
  ProcessGroup fast({REGAIT_BINARY, "daemon", "--config", config.string(), "--archive", (dir / "a.db").string()},
                    dir / "fast.log");
  const auto status = fast.wait(20s);
  ASSERT_TRUE(status.has_value());
  EXPECT_EQ(WEXITSTATUS(*status), 2);
  EXPECT_TRUE(fast.log_has("runs in real time: time_scale must be 1")) << fast.log();
  std::ofstream(config) << R"({"hal": {"backend": "dynamixel", "port": "/nonexistent"}})";
  ProcessGroup inject({REGAIT_BINARY, "daemon", "--config", config.string(), "--archive", (dir / "a.db").string(),
                       "--inject", "knee_l:limp"},
                      dir / "inject.log");
  const auto status2 = inject.wait(20s);
  ASSERT_TRUE(status2.has_value());
  EXPECT_EQ(WEXITSTATUS(*status2), 2);
  EXPECT_TRUE(inject.log_has("--inject needs the sim backend")) << inject.log();
}

}  // namespace
