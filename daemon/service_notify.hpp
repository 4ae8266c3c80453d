// systemd's service notification protocol (sd_notify(3)), spoken directly: one datagram
// of "KEY=value" lines to the AF_UNIX socket named by $NOTIFY_SOCKET (a path, or an
// abstract name written "@name"). No libsystemd: the protocol is one sendto(), and the
// daemon then needs no systemd library to build or run off systemd (docs/daemon.md,
// "Service"). Everything is a no-op when $NOTIFY_SOCKET is unset: not under systemd.
//
// The watchdog (WatchdogSec= in the unit) is fed from the control loop's health, not
// from a timer: WatchdogFeeder pings only when the loop's tick counter advanced since the
// last ping and the loop is not in hal_error, so a stuck loop or a HAL that stays broken
// lets systemd restart the service.
//
// Threads: the main thread (the daemon's sigwait loop) owns both.
#pragma once

#include <chrono>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include "daemon/control_loop.hpp"
#include "daemon/supervisor.hpp"

namespace regait::daemon {

class ServiceNotifier {
 public:
  // Not under systemd: every call does nothing.
  ServiceNotifier() = default;
  // Reads $NOTIFY_SOCKET, $WATCHDOG_USEC and $WATCHDOG_PID and, with `unset`, removes them
  // from the environment so the evolution children do not inherit them (call before
  // starting threads). A malformed value is logged and ignored (no notifications / no
  // watchdog), never fatal.
  static ServiceNotifier from_environment(bool unset = true);
  ~ServiceNotifier();
  ServiceNotifier(ServiceNotifier&& other) noexcept;
  ServiceNotifier& operator=(ServiceNotifier&& other) noexcept;
  ServiceNotifier(const ServiceNotifier&) = delete;
  ServiceNotifier& operator=(const ServiceNotifier&) = delete;

  bool enabled() const noexcept { return fd_ >= 0; }
  const std::string& socket_name() const noexcept { return socket_name_; }
  // WatchdogSec= as systemd passed it (WATCHDOG_USEC), if the watchdog is meant for us.
  std::optional<std::chrono::microseconds> watchdog_timeout() const noexcept { return watchdog_; }

  // Sends `state` (newline-separated assignments). False if not enabled or the send failed
  // (logged once per kind of failure, never thrown: the robot keeps walking).
  bool notify(std::string_view state);
  bool ready(std::string_view status);      // READY=1 + STATUS=
  bool status(std::string_view status);     // STATUS=
  bool reloading();                         // RELOADING=1 + MONOTONIC_USEC=
  bool stopping();                          // STOPPING=1
  bool watchdog();                          // WATCHDOG=1

 private:
  int fd_ = -1;
  std::string socket_name_;  // as in $NOTIFY_SOCKET
  std::string address_;      // sockaddr_un bytes
  std::optional<std::chrono::microseconds> watchdog_;
  int last_errno_ = 0;       // the last send failure logged
};

// The watchdog's health rule. poll() is called often (the main loop runs every ≤ 200 ms);
// it pings once per period (half of WatchdogSec, as sd_watchdog_enabled(3) advises) when
// the loop is healthy: its tick counter moved since the last ping and it is not in
// hal_error. An unhealthy loop is not pinged; systemd restarts the service after
// WatchdogSec.
class WatchdogFeeder {
 public:
  using Clock = std::chrono::steady_clock;
  WatchdogFeeder(ServiceNotifier& notifier, std::chrono::microseconds period);
  // The wait the caller's loop should not exceed for pings to stay on time.
  std::chrono::microseconds period() const noexcept { return period_; }
  // True if a ping was sent now.
  bool poll(Clock::time_point now, const LoopStatus& loop);
  // The rule itself: ticks moved and the loop is running or holding its fallback.
  static bool healthy(std::uint64_t ticks_at_last_ping, const LoopStatus& loop) noexcept;
  std::uint64_t pings() const noexcept { return pings_; }

 private:
  ServiceNotifier& notifier_;
  std::chrono::microseconds period_;
  std::optional<Clock::time_point> last_ping_;
  std::uint64_t ticks_at_last_ping_ = 0;
  std::uint64_t pings_ = 0;
  bool unhealthy_logged_ = false;
};

// systemd's STATUS= line (systemctl status): "running, 1250 ticks, 0 deadline misses,
// genome 30e2be78aabb, intact body"
std::string service_status_line(const LoopStatus& loop, const SupervisorCounters& supervisor);

}  // namespace regait::daemon
