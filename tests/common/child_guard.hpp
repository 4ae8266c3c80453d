// Child processes of tests, owned so that none outlives its test, and deadlines for
// every wait (issue 13: a test suite that cannot hang).
//
// Every process a test starts (the regait binary, a shell command, the archive writer, a
// bare fork of the test itself) is a ChildGuard:
//  - the child leads its own process group (setpgid in the child and in the parent), and
//    the guard's destructor sends SIGKILL to the whole group and reaps the child: an ASSERT
//    that returns early, or an exception, leaves nothing running;
//  - the child gets PR_SET_PDEATHSIG SIGKILL: when the test process itself dies (ctest
//    killing it at its TIMEOUT runs no destructor) the child dies with it;
//  - its stdin is /dev/null and its stdout and stderr never the test's own: a pipe the
//    guard reads, a file or /dev/null. A child (or grandchild) holding the test's stdout
//    keeps ctest waiting for the end of that pipe long after the test has ended;
//  - every wait has a deadline (wait(), read_line(), run(), wait_until()).
#pragma once

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <functional>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "tests/common/deadline.hpp"

extern char** environ;

namespace test_support {

// Where a child's stdout or stderr goes.
struct Output {
  enum class Kind { null, pipe, file, to_stdout };
  Kind kind = Kind::null;
  std::filesystem::path path;  // Kind::file: created or truncated

  static Output null() { return {}; }
  static Output pipe() { return {Kind::pipe, {}}; }  // read through the guard
  static Output file(std::filesystem::path p) { return {Kind::file, std::move(p)}; }
  static Output to_stdout() { return {Kind::to_stdout, {}}; }  // stderr only: 2>&1
};

struct Spawn {
  std::vector<std::string> argv;  // argv[0] is the program's path (no PATH search)
  // Set or replaced in the child only. The value "$PID" is the child's own pid (WATCHDOG_PID).
  std::map<std::string, std::string> env = {};
  Output out = Output::pipe();
  Output err = Output::null();
  std::filesystem::path cwd = {};  // empty: the test's
  std::function<void()> before_exec = {};  // runs in the child just before exec
};

// The exit code of a wait status; -1 if the process was killed by a signal.
inline int exit_code(int status) { return WIFEXITED(status) ? WEXITSTATUS(status) : -1; }

class ChildGuard {
 public:
  // fork + exec of `spawn.argv`. Throws if the process cannot be started; an exec that fails
  // in the child ends it with exit code 127.
  explicit ChildGuard(const Spawn& spawn) { start(&spawn, nullptr); }
  // A bare fork of the test process: the child runs `body` and _exits with its value (1 if
  // it throws). Its stdout and stderr are /dev/null.
  explicit ChildGuard(const std::function<int()>& body) { start(nullptr, &body); }

  ~ChildGuard() {
    kill();
    close_fd(out_fd_);
    close_fd(err_fd_);
  }
  ChildGuard(const ChildGuard&) = delete;
  ChildGuard& operator=(const ChildGuard&) = delete;

  pid_t pid() const { return pid_; }
  // To the child alone (a daemon's SIGTERM, SIGHUP), not its group.
  void signal(int sig) const {
    if (!status_) ::kill(pid_, sig);
  }

  // The wait status once the child has ended: reaps it if it has, without blocking. When
  // it has, whatever is left in its process group is killed first (a shell's background
  // job): the group's id cannot have been reused while its leader is not yet reaped.
  std::optional<int> try_reap() {
    if (status_) return status_;
    pump(0);  // whoever polls keeps the pipes drained: a child blocked on a full pipe never ends
    siginfo_t info{};
    if (::waitid(P_PID, static_cast<id_t>(pid_), &info, WEXITED | WNOHANG | WNOWAIT) != 0 || info.si_pid != pid_)
      return std::nullopt;
    reap_group();
    return status_;
  }
  bool running() { return !try_reap(); }

  // Waits at most `timeout` for the child to end, reading its pipes meanwhile (a child
  // blocked on a full pipe never ends). The wait status, or nothing if it still runs.
  std::optional<int> wait(std::chrono::milliseconds timeout) {
    const auto end = Clock::now() + timeout;
    while (!try_reap() && Clock::now() < end) pump(10);
    if (status_) pump_until_eof(Clock::now() + 2s);
    return status_;
  }

  // SIGKILL to the child's whole process group, then reaps it; the wait status. The
  // destructor does this.
  int kill() {
    if (pid_ <= 0 || status_) return status_.value_or(-1);
    ::kill(-pid_, SIGKILL);
    ::kill(pid_, SIGKILL);  // in case it is not (yet) in its own group
    int raw = 0;
    while (::waitpid(pid_, &raw, 0) < 0 && errno == EINTR) {
    }
    status_ = raw;
    return raw;
  }

  // The next line of the child's stdout pipe (without its '\n'); nothing at the end of
  // the pipe or after `timeout`.
  std::optional<std::string> read_line(std::chrono::milliseconds timeout) {
    const auto end = Clock::now() + timeout;
    while (true) {
      if (const auto nl = out_.find('\n', out_read_); nl != std::string::npos) {
        std::string line = out_.substr(out_read_, nl - out_read_);
        out_read_ = nl + 1;
        return line;
      }
      if (out_fd_ < 0) return std::nullopt;
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(end - Clock::now()).count();
      if (left <= 0) return std::nullopt;
      pump(static_cast<int>(std::min<long long>(left, 100)));
    }
  }

  // Everything read from the stdout and stderr pipes so far.
  const std::string& out() const { return out_; }
  const std::string& err() const { return err_; }

 private:
  static void close_fd(int& fd) {
    if (fd >= 0) ::close(fd);
    fd = -1;
  }

  void start(const Spawn* spawn, const std::function<int()>* body) {
    // Everything the child needs is built before fork: after it, in a test process with
    // threads, the child may only make async-signal-safe calls until exec.
    std::vector<std::string> environment;
    std::size_t pid_entry = static_cast<std::size_t>(-1);
    std::vector<char*> argv, envp;
    int in = -1, out = -1, err = -1, out_pipe[2] = {-1, -1}, err_pipe[2] = {-1, -1};
    const Output out_spec = spawn ? spawn->out : Output::null();
    const Output err_spec = spawn ? spawn->err : Output::null();
    if (spawn) {
      if (spawn->argv.empty()) throw std::invalid_argument("ChildGuard: no argv");
      for (char** e = environ; *e; ++e) {
        const std::string entry = *e;
        if (!spawn->env.count(entry.substr(0, entry.find('=')))) environment.push_back(entry);
      }
      for (const auto& [key, value] : spawn->env) {
        if (value == "$PID") pid_entry = environment.size();
        environment.push_back(key + "=" + (value == "$PID" ? std::string(20, '\0') : value));
      }
      for (const auto& a : spawn->argv) argv.push_back(const_cast<char*>(a.c_str()));
      argv.push_back(nullptr);
      for (auto& e : environment) envp.push_back(e.data());
      envp.push_back(nullptr);
    }
    const auto open_output = [](const Output& o, int pipe_fds[2]) {
      switch (o.kind) {
        case Output::Kind::null: return ::open("/dev/null", O_WRONLY | O_CLOEXEC);
        case Output::Kind::file: return ::open(o.path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
        case Output::Kind::pipe: return ::pipe2(pipe_fds, O_CLOEXEC) == 0 ? pipe_fds[1] : -1;
        case Output::Kind::to_stdout: return -2;
      }
      return -1;
    };
    in = ::open("/dev/null", O_RDONLY | O_CLOEXEC);
    out = open_output(out_spec, out_pipe);
    err = open_output(err_spec, err_pipe);
    const auto close_all = [&] {
      for (int fd : {in, out, err, out_pipe[0], err_pipe[0]})
        if (fd >= 0) ::close(fd);
    };
    if (in < 0 || out < 0 || err == -1 || out_spec.kind == Output::Kind::to_stdout) {
      const std::string what = std::strerror(errno);
      close_all();
      throw std::runtime_error("ChildGuard: cannot set up the child's streams: " + what);
    }
    const char* cwd = spawn && !spawn->cwd.empty() ? spawn->cwd.c_str() : nullptr;
    const pid_t parent = ::getpid();
    pid_ = ::fork();
    if (pid_ < 0) {
      const std::string what = std::strerror(errno);
      close_all();
      throw std::runtime_error("ChildGuard: fork: " + what);
    }
    if (pid_ == 0) {
      ::setpgid(0, 0);
      ::prctl(PR_SET_PDEATHSIG, SIGKILL);
      if (::getppid() != parent) ::_exit(127);  // the test died before prctl
      sigset_t none;
      sigemptyset(&none);
      ::sigprocmask(SIG_SETMASK, &none, nullptr);
      for (int sig : {SIGPIPE, SIGINT, SIGTERM, SIGHUP}) ::signal(sig, SIG_DFL);
      if (spawn && spawn->before_exec) spawn->before_exec();
      ::dup2(in, STDIN_FILENO);
      ::dup2(out, STDOUT_FILENO);
      ::dup2(err == -2 ? out : err, STDERR_FILENO);
      if (body) {
        int code = 1;
        try {
          code = (*body)();
        } catch (...) {
        }
        ::_exit(code);
      }
      if (cwd && ::chdir(cwd) != 0) ::_exit(127);
      if (pid_entry != static_cast<std::size_t>(-1)) {
        char digits[20];
        int n = 0;
        for (long v = ::getpid(); v > 0; v /= 10) digits[n++] = static_cast<char>('0' + v % 10);
        char* at = envp[pid_entry] + environment[pid_entry].find('=') + 1;
        while (n > 0) *at++ = digits[--n];
        *at = '\0';
      }
      ::execve(argv[0], argv.data(), envp.data());
      ::_exit(127);
    }
    ::setpgid(pid_, pid_);  // both sides: a kill(-pid) right after fork reaches the child too
    for (int fd : {in, out, err})
      if (fd >= 0) ::close(fd);
    out_fd_ = out_pipe[0];
    err_fd_ = err_pipe[0];
    for (int fd : {out_fd_, err_fd_})
      if (fd >= 0) ::fcntl(fd, F_SETFL, O_NONBLOCK);
  }

  void reap_group() {
    ::kill(-pid_, SIGKILL);
    int raw = 0;
    while (::waitpid(pid_, &raw, 0) < 0 && errno == EINTR) {
    }
    status_ = raw;
  }

  // Reads what the pipes hold, waiting at most `timeout_ms` for something to come.
  void pump(int timeout_ms) {
    pollfd fds[2];
    nfds_t n = 0;
    for (int fd : {out_fd_, err_fd_})
      if (fd >= 0) fds[n++] = {fd, POLLIN, 0};
    if (n == 0) {
      if (timeout_ms > 0) std::this_thread::sleep_for(std::chrono::milliseconds(timeout_ms));
      return;
    }
    if (::poll(fds, n, timeout_ms) <= 0) return;
    read_available(out_fd_, out_);
    read_available(err_fd_, err_);
  }
  static void read_available(int& fd, std::string& into) {
    if (fd < 0) return;
    char chunk[4096];
    while (true) {
      const ssize_t n = ::read(fd, chunk, sizeof chunk);
      if (n > 0) {
        into.append(chunk, static_cast<std::size_t>(n));
        continue;
      }
      if (n == 0 || (errno != EAGAIN && errno != EINTR)) close_fd(fd);  // end of file
      return;
    }
  }
  // After the child has ended: the rest of its output, until the pipes' end or `end` (a
  // grandchild in another process group may still hold them: then they are closed).
  void pump_until_eof(Clock::time_point end) {
    while ((out_fd_ >= 0 || err_fd_ >= 0) && Clock::now() < end) pump(10);
    close_fd(out_fd_);
    close_fd(err_fd_);
  }

  pid_t pid_ = -1;
  std::optional<int> status_;
  int out_fd_ = -1, err_fd_ = -1;
  std::string out_, err_;
  std::size_t out_read_ = 0;  // read_line's position in out_
};

struct RunResult {
  int status = -1;  // exit code; -1 if killed by a signal or timed out
  bool timed_out = false;
  std::string out, err;
};

// Runs a child to its end, at most `timeout`, both streams captured (`err` as given:
// Output::to_stdout merges it into `out`). A child still running at the deadline is
// killed, with its group, and the result says so on `err`.
inline RunResult run(Spawn spawn, std::chrono::milliseconds timeout) {
  if (spawn.err.kind == Output::Kind::null) spawn.err = Output::pipe();
  ChildGuard child(spawn);
  RunResult r;
  const auto status = child.wait(timeout);
  r.timed_out = !status;
  if (!status) child.kill();
  r.status = status ? exit_code(*status) : -1;
  r.out = child.out();
  r.err = child.err();
  if (r.timed_out) {
    r.err += "\n[test_support::run: killed after " +
             std::to_string(std::chrono::duration_cast<std::chrono::seconds>(timeout).count()) + " s: " +
             spawn.argv.back() + "]\n";
  }
  return r;
}

// `command` run by /bin/sh -c, its stdout in `out`, its stderr in `err` (or in `out`
// with merge_stderr).
inline RunResult run_shell(const std::string& command, std::chrono::milliseconds timeout, bool merge_stderr = false,
                           const std::filesystem::path& cwd = {}) {
  return run({{"/bin/sh", "-c", command}, {}, Output::pipe(), merge_stderr ? Output::to_stdout() : Output::pipe(), cwd},
             timeout);
}

}  // namespace test_support
