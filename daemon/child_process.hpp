// A child process with its stdout and stderr on pipes, read line by line without
// blocking (the supervisor's evolution child). Linux only.
#pragma once

#include <sys/types.h>

#include <optional>
#include <string>
#include <vector>

namespace regait::daemon {

class ChildProcess {
 public:
  // fork + exec of argv[0] (a path) with `nice` added to its niceness, in its own process
  // group, killed with SIGTERM if this process dies; its environment is this process's
  // without the variables whose names start with one of `drop_env` (an MPI rank's
  // children are no ranks: "OMPI_", "PMIX_", "PMI_"). Throws std::runtime_error.
  ChildProcess(const std::vector<std::string>& argv, int nice, const std::vector<std::string>& drop_env = {});
  ~ChildProcess();  // kills (SIGKILL) and reaps a child still running
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;

  pid_t pid() const noexcept { return pid_; }
  // Waits up to timeout_ms for output, or for `wake_fd` (if >= 0) to be readable, which
  // it leaves to its owner to read; returns complete lines (stdout, stderr) read.
  void poll(int timeout_ms, std::vector<std::string>& out_lines, std::vector<std::string>& err_lines,
            int wake_fd = -1);
  // Non-blocking: the exit, once it happened. A raw wait status.
  std::optional<int> exited();
  // SIGTERM, then SIGKILL after grace_ms; reaps. Returns the wait status.
  int stop(int grace_ms);
  void kill_now();

 private:
  void drain(int& fd, std::string& buffer, std::vector<std::string>& lines);
  pid_t pid_ = -1;
  int out_fd_ = -1, err_fd_ = -1;
  std::string out_buffer_, err_buffer_;
  std::optional<int> status_;
};

// "exited with status 3", "killed by signal 9 (Killed)".
std::string describe_wait_status(int status);

}  // namespace regait::daemon
