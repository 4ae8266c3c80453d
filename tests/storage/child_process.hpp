// Starting the writer child (archive_writer_child) with its stdout on a pipe.
#pragma once

#include <poll.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <stdexcept>
#include <string>
#include <vector>

extern char** environ;

namespace regait::storage::testing {

struct Child {
  pid_t pid = -1;
  int out = -1;  // read end of the child's stdout

  // Reads one line, waiting at most `timeout_ms`; "" on timeout or end of file.
  std::string read_line(int timeout_ms) {
    std::string line;
    char c = 0;
    while (true) {
      pollfd fd{out, POLLIN, 0};
      if (::poll(&fd, 1, timeout_ms) <= 0) return "";
      if (::read(out, &c, 1) != 1) return "";
      if (c == '\n') return line;
      line += c;
    }
  }
  // Waits for the child; returns the wait status.
  int wait() {
    int status = 0;
    ::waitpid(pid, &status, 0);
    if (out >= 0) ::close(out);
    out = -1;
    return status;
  }
};

inline Child spawn(const std::vector<std::string>& args) {
  int pipe_fds[2];
  if (::pipe(pipe_fds) != 0) throw std::runtime_error("pipe");
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_adddup2(&actions, pipe_fds[1], STDOUT_FILENO);
  posix_spawn_file_actions_addclose(&actions, pipe_fds[0]);
  std::vector<char*> argv;
  for (const auto& arg : args) argv.push_back(const_cast<char*>(arg.c_str()));
  argv.push_back(nullptr);
  Child child;
  const int rc = ::posix_spawn(&child.pid, argv[0], &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  ::close(pipe_fds[1]);
  if (rc != 0) {
    ::close(pipe_fds[0]);
    throw std::runtime_error("posix_spawn " + args[0] + " failed");
  }
  child.out = pipe_fds[0];
  return child;
}

}  // namespace regait::storage::testing
