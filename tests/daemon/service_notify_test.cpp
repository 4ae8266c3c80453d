// systemd's notification protocol, spoken to a real AF_UNIX datagram socket standing in
// for systemd's: in process (ServiceNotifier, WatchdogFeeder), and through the real
// `regait daemon` binary run as a child with NOTIFY_SOCKET and WATCHDOG_USEC set.
#include "daemon/service_notify.hpp"

#include <gtest/gtest.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <cstddef>
#include <cstdlib>
#include <cstring>
#include <initializer_list>
#include <optional>
#include <string>
#include <vector>

#include "tests/daemon/daemon_process.hpp"

namespace {

using namespace regait;
using namespace std::chrono_literals;
namespace fs = std::filesystem;

// What systemd does on its side: a bound datagram socket, read with a timeout.
class NotifyReceiver {
 public:
  // `name`: a path, or "@name" for the abstract namespace.
  explicit NotifyReceiver(std::string name) : name_(std::move(name)) {
    fd_ = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    sockaddr_un a{};
    a.sun_family = AF_UNIX;
    std::memcpy(a.sun_path, name_.data(), name_.size());
    socklen_t length = static_cast<socklen_t>(offsetof(sockaddr_un, sun_path) + name_.size());
    if (name_[0] == '@') {
      a.sun_path[0] = '\0';
    } else {
      ++length;
      ::unlink(name_.c_str());
    }
    bound_ = ::bind(fd_, reinterpret_cast<const sockaddr*>(&a), length) == 0;
  }
  ~NotifyReceiver() {
    ::close(fd_);
    if (name_[0] != '@') ::unlink(name_.c_str());
  }
  bool bound() const { return bound_; }
  const std::string& name() const { return name_; }
  std::optional<std::string> receive(int timeout_ms) {
    pollfd p{fd_, POLLIN, 0};
    if (::poll(&p, 1, timeout_ms) != 1) return std::nullopt;
    char buffer[4096];
    const ssize_t n = ::recv(fd_, buffer, sizeof buffer, 0);
    if (n < 0) return std::nullopt;
    return std::string(buffer, static_cast<std::size_t>(n));
  }

 private:
  std::string name_;
  int fd_ = -1;
  bool bound_ = false;
};

struct Environment {  // sets variables for one test, restores "unset" after
  Environment(std::initializer_list<std::pair<std::string, std::string>> vars) : vars_(vars) {
    for (const auto& [k, v] : vars_) ::setenv(k.c_str(), v.c_str(), 1);
  }
  ~Environment() {
    for (const auto& [k, v] : vars_) ::unsetenv(k.c_str());
  }
  std::vector<std::pair<std::string, std::string>> vars_;
};

daemon::LoopStatus loop_at(std::uint64_t ticks, daemon::LoopMode mode) {
  daemon::LoopStatus s;
  s.ticks = ticks;
  s.mode = mode;
  return s;
}

TEST(ServiceNotifier, NotUnderSystemdEverythingIsANoOp) {
  ::unsetenv("NOTIFY_SOCKET");
  auto n = daemon::ServiceNotifier::from_environment();
  EXPECT_FALSE(n.enabled());
  EXPECT_FALSE(n.watchdog_timeout().has_value());
  EXPECT_FALSE(n.ready("x"));
  EXPECT_FALSE(n.watchdog());
}

TEST(ServiceNotifier, SendsToAPathSocketAndUnsetsTheEnvironment) {
  const fs::path dir = daemon_test::scratch_dir("notify-path");
  NotifyReceiver systemd((dir / "notify").string());
  ASSERT_TRUE(systemd.bound());
  Environment env({{"NOTIFY_SOCKET", systemd.name()}, {"WATCHDOG_USEC", "3000000"}});
  auto n = daemon::ServiceNotifier::from_environment();
  ASSERT_TRUE(n.enabled());
  EXPECT_EQ(std::getenv("NOTIFY_SOCKET"), nullptr) << "children must not inherit it";
  EXPECT_EQ(std::getenv("WATCHDOG_USEC"), nullptr);
  ASSERT_TRUE(n.watchdog_timeout());
  EXPECT_EQ(n.watchdog_timeout()->count(), 3'000'000);

  EXPECT_TRUE(n.ready("running, 1 ticks"));
  EXPECT_EQ(systemd.receive(1000), "READY=1\nSTATUS=running, 1 ticks");
  EXPECT_TRUE(n.watchdog());
  EXPECT_EQ(systemd.receive(1000), "WATCHDOG=1");
  EXPECT_TRUE(n.reloading());
  const auto reloading = systemd.receive(1000);
  ASSERT_TRUE(reloading);
  EXPECT_EQ(reloading->rfind("RELOADING=1\nMONOTONIC_USEC=", 0), 0u) << *reloading;
  EXPECT_TRUE(n.stopping());
  EXPECT_EQ(systemd.receive(1000), "STOPPING=1");
}

TEST(ServiceNotifier, SendsToAnAbstractSocket) {
  NotifyReceiver systemd("@regait-notify-test-" + std::to_string(::getpid()));
  ASSERT_TRUE(systemd.bound());
  Environment env({{"NOTIFY_SOCKET", systemd.name()}});
  auto n = daemon::ServiceNotifier::from_environment();
  ASSERT_TRUE(n.enabled());
  EXPECT_FALSE(n.watchdog_timeout().has_value()) << "no WATCHDOG_USEC: no watchdog";
  EXPECT_TRUE(n.status("hello"));
  EXPECT_EQ(systemd.receive(1000), "STATUS=hello");
}

TEST(ServiceNotifier, WatchdogForAnotherPidOrMalformedIsOff) {
  const fs::path dir = daemon_test::scratch_dir("notify-pid");
  NotifyReceiver systemd((dir / "notify").string());
  {
    Environment env({{"NOTIFY_SOCKET", systemd.name()}, {"WATCHDOG_USEC", "1000000"},
                     {"WATCHDOG_PID", std::to_string(::getpid() + 1)}});
    EXPECT_FALSE(daemon::ServiceNotifier::from_environment().watchdog_timeout().has_value());
  }
  {
    Environment env({{"NOTIFY_SOCKET", systemd.name()}, {"WATCHDOG_USEC", "1000000"},
                     {"WATCHDOG_PID", std::to_string(::getpid())}});
    EXPECT_TRUE(daemon::ServiceNotifier::from_environment().watchdog_timeout().has_value());
  }
  for (const char* bad : {"0", "-5", "12abc", ""}) {
    Environment env({{"NOTIFY_SOCKET", systemd.name()}, {"WATCHDOG_USEC", bad}});
    EXPECT_FALSE(daemon::ServiceNotifier::from_environment().watchdog_timeout().has_value()) << bad;
  }
  {
    Environment env({{"NOTIFY_SOCKET", "relative/path"}});
    EXPECT_FALSE(daemon::ServiceNotifier::from_environment().enabled());
  }
}

TEST(WatchdogFeeder, PingsOnlyWhenTheLoopTicksAndIsNotInHalError) {
  using daemon::LoopMode;
  EXPECT_TRUE(daemon::WatchdogFeeder::healthy(0, loop_at(10, LoopMode::running)));
  EXPECT_TRUE(daemon::WatchdogFeeder::healthy(0, loop_at(10, LoopMode::fallback)));
  EXPECT_FALSE(daemon::WatchdogFeeder::healthy(10, loop_at(10, LoopMode::running))) << "stuck";
  EXPECT_FALSE(daemon::WatchdogFeeder::healthy(0, loop_at(10, LoopMode::hal_error)));
  EXPECT_FALSE(daemon::WatchdogFeeder::healthy(0, loop_at(0, LoopMode::starting)));
  EXPECT_FALSE(daemon::WatchdogFeeder::healthy(0, loop_at(10, LoopMode::stopped)));

  const fs::path dir = daemon_test::scratch_dir("feeder");
  NotifyReceiver systemd((dir / "notify").string());
  Environment env({{"NOTIFY_SOCKET", systemd.name()}, {"WATCHDOG_USEC", "2000000"}});
  auto n = daemon::ServiceNotifier::from_environment();
  daemon::WatchdogFeeder feeder(n, *n.watchdog_timeout() / 2);
  EXPECT_EQ(feeder.period(), 1s);
  const auto t0 = daemon::WatchdogFeeder::Clock::time_point{} + 100s;  // time is the caller's: no sleeping
  EXPECT_FALSE(feeder.poll(t0, loop_at(0, LoopMode::starting)));
  EXPECT_TRUE(feeder.poll(t0, loop_at(5, LoopMode::running)));
  EXPECT_EQ(systemd.receive(1000), "WATCHDOG=1");
  EXPECT_FALSE(feeder.poll(t0 + 500ms, loop_at(70, LoopMode::running))) << "within the period";
  EXPECT_FALSE(feeder.poll(t0 + 1100ms, loop_at(5, LoopMode::running))) << "ticks did not move";
  EXPECT_FALSE(feeder.poll(t0 + 1200ms, loop_at(90, LoopMode::hal_error))) << "HAL in error";
  EXPECT_TRUE(feeder.poll(t0 + 1300ms, loop_at(100, LoopMode::running))) << "healthy again";
  EXPECT_EQ(systemd.receive(1000), "WATCHDOG=1");
  EXPECT_EQ(feeder.pings(), 2u);
  EXPECT_FALSE(systemd.receive(50).has_value()) << "nothing else was sent";
}

TEST(ServiceNotifier, StatusLineSaysModeTicksGenomeAndCondition) {
  daemon::LoopStatus s = loop_at(1250, daemon::LoopMode::running);
  s.deadline_misses = 2;
  s.genome_hash = "30e2be78aabbccddeeff";
  daemon::SupervisorCounters c;
  EXPECT_EQ(daemon::service_status_line(s, c), "running, 1250 ticks, 2 deadline misses, genome 30e2be78aabb, intact body");
  c.condition = "knee_l:locked@120";
  c.recover_run = 7;
  EXPECT_EQ(daemon::service_status_line(s, c),
            "running, 1250 ticks, 2 deadline misses, genome 30e2be78aabb, condition knee_l:locked@120, recovering (run 7)");
}

// The binary under a stand-in systemd: READY=1 once the loop runs, then watchdog pings
// (WATCHDOG_USEC 0.4 s: a ping every 0.2 s while it ticks), then STOPPING=1.
TEST(DaemonBinary, NotifiesReadyWatchdogAndStoppingToNotifySocket) {
  const fs::path dir = daemon_test::scratch_dir("notify-binary");
  NotifyReceiver systemd((dir / "notify").string());
  ASSERT_TRUE(systemd.bound());
  const fs::path config = daemon_test::write_test_config(dir);
  daemon_test::DaemonProcess daemon(dir / "daemon.log", {"--config", config.string(), "--run-for", "3"},
                                    {{"NOTIFY_SOCKET", systemd.name()}, {"WATCHDOG_USEC", "400000"},
                                     {"WATCHDOG_PID", "$PID"}});
  std::vector<std::string> messages;
  const auto deadline = test_support::Clock::now() + 60s;  // --run-for 3, and the start-up under load
  while (test_support::Clock::now() < deadline) {
    const auto m = systemd.receive(20000);
    if (!m) break;
    messages.push_back(*m);
    if (*m == "STOPPING=1") break;
  }
  const auto status = daemon.wait(20s);
  ASSERT_TRUE(status) << daemon.log();
  EXPECT_TRUE(WIFEXITED(*status) && WEXITSTATUS(*status) == 0) << daemon.log();
  ASSERT_FALSE(messages.empty()) << daemon.log();

  std::size_t ready = messages.size(), stopping = messages.size();
  int pings_after_ready = 0, status_lines = 0;
  for (std::size_t i = 0; i < messages.size(); ++i) {
    const std::string& m = messages[i];
    if (m.rfind("READY=1\n", 0) == 0 && ready == messages.size()) ready = i;
    if (m == "STOPPING=1") stopping = i;
    if (m == "WATCHDOG=1" && i > ready && i < stopping) ++pings_after_ready;
    if (m.find("STATUS=") != std::string::npos) {
      ++status_lines;
      EXPECT_NE(m.find(" ticks, "), std::string::npos) << m;
    }
  }
  ASSERT_LT(ready, messages.size()) << "no READY=1\n" << daemon.log();
  EXPECT_NE(messages[ready].find("STATUS=running, "), std::string::npos) << messages[ready];
  EXPECT_GE(pings_after_ready, 2) << "the loop ticked for seconds: the watchdog must have been fed\n" << daemon.log();
  ASSERT_LT(stopping, messages.size()) << "no STOPPING=1";
  EXPECT_EQ(stopping, messages.size() - 1) << "STOPPING=1 comes last";
  EXPECT_GE(status_lines, 2) << "READY's STATUS and at least one summary's";
  for (std::size_t i = 0; i < ready; ++i) EXPECT_NE(messages[i], "WATCHDOG=1") << "no ping before the loop runs";
  EXPECT_TRUE(daemon.log_has("event=service.notify socket=")) << daemon.log();
}

// Without NOTIFY_SOCKET the daemon runs exactly as before and says nothing of systemd.
TEST(DaemonBinary, WithoutNotifySocketNothingIsSent) {
  const fs::path dir = daemon_test::scratch_dir("notify-none");
  const fs::path config = daemon_test::write_test_config(dir);
  ::unsetenv("NOTIFY_SOCKET");
  daemon_test::DaemonProcess daemon(dir / "daemon.log", {"--config", config.string(), "--run-for", "1"});
  const auto status = daemon.wait(20s);
  ASSERT_TRUE(status) << daemon.log();
  EXPECT_TRUE(WIFEXITED(*status) && WEXITSTATUS(*status) == 0) << daemon.log();
  EXPECT_FALSE(daemon.log_has("service.")) << daemon.log();
  EXPECT_TRUE(daemon.log_has("event=daemon.stop ")) << daemon.log();
}

}  // namespace
