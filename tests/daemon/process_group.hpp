// A child process of a test in its own process group, killed with everything it started
// on every exit path: the destructor sends SIGTERM to the group, waits at most 3 s, then
// SIGKILL. stderr goes to a log file the test reads while it runs. Every wait is bounded.
#pragma once

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <optional>
#include <string>
#include <thread>
#include <vector>

namespace daemon_test {

class ProcessGroup {
 public:
  ProcessGroup(std::vector<std::string> argv, const std::filesystem::path& log) : log_(log) {
    std::vector<char*> raw;
    for (auto& a : argv) raw.push_back(a.data());
    raw.push_back(nullptr);
    const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    const int null = ::open("/dev/null", O_RDWR | O_CLOEXEC);
    pid_ = ::fork();
    if (pid_ == 0) {
      ::setpgid(0, 0);
      ::dup2(null, 0);
      ::dup2(null, 1);
      ::dup2(fd, 2);
      ::execv(raw[0], raw.data());
      ::_exit(127);
    }
    ::setpgid(pid_, pid_);  // both sides, whichever runs first
    ::close(fd);
    ::close(null);
  }
  ~ProcessGroup() { kill_all(); }
  ProcessGroup(const ProcessGroup&) = delete;
  ProcessGroup& operator=(const ProcessGroup&) = delete;

  pid_t pid() const { return pid_; }
  void signal(int sig) const {
    if (!status_) ::kill(pid_, sig);
  }
  std::string log() const {
    std::ifstream in(log_);
    return std::string(std::istreambuf_iterator<char>(in), {});
  }
  bool log_has(const std::string& text) const { return log().find(text) != std::string::npos; }
  int count(const std::string& text) const {
    const std::string l = log();
    int n = 0;
    for (auto at = l.find(text); at != std::string::npos; at = l.find(text, at + 1)) ++n;
    return n;
  }
  // The exit status once it has ended, waiting at most `timeout`.
  std::optional<int> wait(std::chrono::milliseconds timeout) {
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (!status_) {
      int raw = 0;
      if (::waitpid(pid_, &raw, WNOHANG) == pid_) {
        status_ = raw;
        break;
      }
      if (std::chrono::steady_clock::now() >= end) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return status_;
  }
  bool running() { return !wait(std::chrono::milliseconds(0)); }
  // SIGTERM to the group, at most 3 s, then SIGKILL; also what the destructor does.
  void kill_all() {
    if (pid_ <= 0) return;
    ::kill(-pid_, SIGTERM);
    wait(std::chrono::seconds(3));
    ::kill(-pid_, SIGKILL);  // the group's stragglers too, even once the leader is gone
    if (!status_) {
      int raw = 0;
      ::waitpid(pid_, &raw, 0);  // SIGKILLed: returns at once
      status_ = raw;
    }
  }

 private:
  std::filesystem::path log_;
  pid_t pid_ = -1;
  std::optional<int> status_;
};

template <typename F>
bool eventually(F&& condition, std::chrono::milliseconds timeout) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < end) {
    if (condition()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return condition();
}

}  // namespace daemon_test
