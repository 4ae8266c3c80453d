// The real `regait daemon` binary as a child process of a test, owned by a ChildGuard
// (tests/common/child_guard.hpp): its stderr (the logfmt log) goes to a file the test reads
// while it runs; extra environment variables are set in the child only (NOTIFY_SOCKET,
// WATCHDOG_USEC, ...).
#pragma once

#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "tests/common/child_guard.hpp"

namespace daemon_test {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

inline fs::path scratch_dir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("regait-daemon-" + name + "-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

using test_support::wait_until;

// This process's nice value: the evolution children of test daemons run at it, not at
// the daemon's default 19. A nice-19 child on a loaded machine may not run for minutes,
// and the tests wait for what it does.
inline int own_nice() {
  errno = 0;
  const int n = ::getpriority(PRIO_PROCESS, 0);
  return errno == 0 ? std::clamp(n, 0, 19) : 19;
}

// A daemon configuration for tests: 8x robot time, no SCHED_FIFO, everything under `dir`,
// the knee-swinging genome with the controller settings that make it swing one knee
// (no mirror, no flat feet, 24-unit registers: a locked knee is diagnosed within a few
// robot seconds), a summary every second. `extra` is spliced in (", ..." keys).
inline fs::path write_test_config(const fs::path& dir, const std::string& extra = "",
                                  const std::string& file = "config.json") {
  const fs::path genome = dir / "swing.genome";
  if (!fs::exists(genome)) std::ofstream(genome) << "10, 10, 4, 22,\n22, 2, 2, 14,\n";
  const fs::path evaluation = dir / "evaluation.json";
  if (!fs::exists(evaluation))
    std::ofstream(evaluation) << R"({"evaluation": {"mirror": false, "flat_feet": false, "units_per_register": 24}})";
  const fs::path path = dir / file;
  // the API on a free port: test daemons run side by side (ctest -j) and beside a daemon on 8080
  std::ofstream(path) << R"({"time_scale": 8, "realtime": false, "summary_interval_s": 1, "api": {"port": 0}, "archive": ")"
                      << (dir / "archive.db").string() << R"(", "genome": ")" << genome.string()
                      << R"(", "evaluation": ")" << evaluation.string() << R"(", "recovery": {"population": 32, "nice": )"
                      << own_nice() << R"(, "work_dir": ")" << (dir / "recovery").string() << R"("})" << extra << "}";
  return path;
}

// The robot seconds the daemon has run, from its latest summary line (one per wall second
// with summary_interval_s 1); 0 before the first.
inline double robot_seconds(const std::string& log, double rate_hz = 125) {
  const std::string key = "event=summary ticks=";
  const auto at = log.rfind(key);
  if (at == std::string::npos) return 0;
  return std::strtod(log.c_str() + at + key.size(), nullptr) / rate_hz;
}

// A process's log file as it is now ("" before it exists), and how often `what` is in `text`.
inline std::string read_log_file(const fs::path& path) {
  std::ifstream in(path);
  return std::string(std::istreambuf_iterator<char>(in), {});
}
inline int occurrences(const std::string& text, const std::string& what) {
  int n = 0;
  for (auto at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

// A daemon started without --run-for is given one: if the test and its guard both fail
// to stop it, it still ends (and frees the test's files and port).
constexpr int kRunForBackstopS = 150;

class DaemonProcess {
 public:
  DaemonProcess(const fs::path& log, const std::vector<std::string>& args,
                const std::map<std::string, std::string>& env = {})
      : log_(log), child_(spawn(log, args, env)) {}
  DaemonProcess(const DaemonProcess&) = delete;
  DaemonProcess& operator=(const DaemonProcess&) = delete;

  pid_t pid() const { return child_.pid(); }
  std::string log() const { return read_log_file(log_); }
  bool log_has(const std::string& text) const { return log().find(text) != std::string::npos; }
  // Occurrences of `text` in the log.
  int count(const std::string& text) const { return occurrences(log(), text); }
  double robot_seconds() const { return daemon_test::robot_seconds(log()); }
  // Waits until the log has `text`, for at most `robot_s` robot seconds of the daemon's
  // (its tick counter: a loaded machine's daemon, ticking slower, gets as many ticks as an
  // idle one's) and at most `wall` of the clock's.
  bool wait_for_log(const std::string& text, double robot_s, std::chrono::seconds wall = 120s) const {
    const double until = robot_seconds() + robot_s;
    return test_support::wait_until_within([&] { return log_has(text); }, [&] { return robot_seconds(); }, until,
                                           wall);
  }
  void signal(int sig) const { child_.signal(sig); }
  // The exit status once it has ended (waits up to `timeout`).
  std::optional<int> wait(std::chrono::seconds timeout) { return child_.wait(timeout); }

 private:
  static test_support::Spawn spawn(const fs::path& log, const std::vector<std::string>& args,
                                   const std::map<std::string, std::string>& env) {
    test_support::Spawn s{{REGAIT_BINARY, "daemon"}, env, test_support::Output::null(), test_support::Output::file(log)};
    s.argv.insert(s.argv.end(), args.begin(), args.end());
    if (std::find(args.begin(), args.end(), "--run-for") == args.end())
      s.argv.insert(s.argv.end(), {"--run-for", std::to_string(kRunForBackstopS)});
    return s;
  }

  fs::path log_;
  mutable test_support::ChildGuard child_;
};

}  // namespace daemon_test
