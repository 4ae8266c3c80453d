// The real `regait daemon` binary as a child process of a test: its stderr (the logfmt
// log) goes to a file the test reads while it runs; extra environment variables are set
// in the child only (NOTIFY_SOCKET, WATCHDOG_USEC, ...).
#pragma once

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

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

namespace daemon_test {

namespace fs = std::filesystem;

inline fs::path scratch_dir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("regait-daemon-" + name + "-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

template <typename F>
bool wait_until(F&& condition, std::chrono::seconds timeout) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < end) {
    if (condition()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return condition();
}

// A daemon configuration for tests: 8x robot time, no SCHED_FIFO, everything under `dir`,
// the knee-swinging genome, a summary every second. `extra` is spliced in (", ..." keys).
inline fs::path write_test_config(const fs::path& dir, const std::string& extra = "",
                                  const std::string& file = "config.json") {
  const fs::path genome = dir / "swing.genome";
  if (!fs::exists(genome)) std::ofstream(genome) << "10, 10, 4, 22,\n22, 2, 2, 14,\n";
  const fs::path path = dir / file;
  // the API on a free port: test daemons run side by side (ctest -j) and beside a daemon on 8080
  std::ofstream(path) << R"({"time_scale": 8, "realtime": false, "summary_interval_s": 1, "api": {"port": 0}, "archive": ")"
                      << (dir / "archive.db").string() << R"(", "genome": ")" << genome.string()
                      << R"(", "recovery": {"population": 32, "work_dir": ")" << (dir / "recovery").string()
                      << R"("})" << extra << "}";
  return path;
}

class DaemonProcess {
 public:
  DaemonProcess(const fs::path& log, const std::vector<std::string>& args,
                const std::map<std::string, std::string>& env = {})
      : log_(log) {
    std::vector<std::string> argv = {REGAIT_BINARY, "daemon"};
    argv.insert(argv.end(), args.begin(), args.end());
    // the environment is built before fork: the child only writes its pid and execs
    std::vector<std::string> environment;
    for (char** e = environ; *e; ++e) {
      const std::string entry = *e;
      if (!env.count(entry.substr(0, entry.find('=')))) environment.push_back(entry);
    }
    std::size_t pid_entry = static_cast<std::size_t>(-1);
    for (const auto& [key, value] : env) {
      if (value == "$PID") pid_entry = environment.size();  // "$PID": the child's own pid (WATCHDOG_PID)
      environment.push_back(key + "=" + (value == "$PID" ? std::string(20, '\0') : value));
    }
    std::vector<char*> raw_argv, raw_env;
    for (auto& a : argv) raw_argv.push_back(a.data());
    raw_argv.push_back(nullptr);
    for (auto& e : environment) raw_env.push_back(e.data());
    raw_env.push_back(nullptr);
    const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    pid_ = ::fork();
    if (pid_ == 0) {
      ::dup2(fd, 2);
      if (pid_entry != static_cast<std::size_t>(-1)) {
        char digits[20];
        int n = 0;
        for (long v = ::getpid(); v > 0; v /= 10) digits[n++] = static_cast<char>('0' + v % 10);
        char* out = raw_env[pid_entry] + environment[pid_entry].find('=') + 1;
        while (n > 0) *out++ = digits[--n];
        *out = '\0';
      }
      ::execve(raw_argv[0], raw_argv.data(), raw_env.data());
      ::_exit(127);
    }
    ::close(fd);
  }
  ~DaemonProcess() {
    if (!status_ && pid_ > 0) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, nullptr, 0);
    }
  }
  DaemonProcess(const DaemonProcess&) = delete;
  DaemonProcess& operator=(const DaemonProcess&) = delete;

  pid_t pid() const { return pid_; }
  std::string log() const {
    std::ifstream in(log_);
    return std::string(std::istreambuf_iterator<char>(in), {});
  }
  bool log_has(const std::string& text) const { return log().find(text) != std::string::npos; }
  // Occurrences of `text` in the log.
  int count(const std::string& text) const {
    const std::string l = log();
    int n = 0;
    for (auto at = l.find(text); at != std::string::npos; at = l.find(text, at + 1)) ++n;
    return n;
  }
  void signal(int sig) const { ::kill(pid_, sig); }
  // The exit status once it has ended (waits up to `timeout`).
  std::optional<int> wait(std::chrono::seconds timeout) {
    if (!status_) {
      int raw = 0;
      if (wait_until([&] { return ::waitpid(pid_, &raw, WNOHANG) == pid_; }, timeout)) status_ = raw;
    }
    return status_;
  }

 private:
  fs::path log_;
  pid_t pid_ = -1;
  std::optional<int> status_;
};

}  // namespace daemon_test
