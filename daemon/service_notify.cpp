#include "daemon/service_notify.hpp"

#include <sys/socket.h>
#include <sys/un.h>
#include <time.h>
#include <unistd.h>

#include <cerrno>
#include <cstddef>
#include <cstdlib>
#include <cstring>
#include <utility>

#include "base/log.hpp"

namespace regait::daemon {

namespace {

// A positive decimal integer, all of `text`; nullopt otherwise.
std::optional<unsigned long long> positive(const char* text) {
  if (!text || !*text) return std::nullopt;
  errno = 0;
  char* end = nullptr;
  const unsigned long long v = std::strtoull(text, &end, 10);
  if (errno != 0 || *end != '\0' || v == 0 || text[0] == '-') return std::nullopt;
  return v;
}

}  // namespace

ServiceNotifier ServiceNotifier::from_environment(bool unset) {
  ServiceNotifier n;
  const char* socket = std::getenv("NOTIFY_SOCKET");
  const char* usec = std::getenv("WATCHDOG_USEC");
  const char* pid = std::getenv("WATCHDOG_PID");
  const std::string socket_name = socket ? socket : "";
  const std::string usec_text = usec ? usec : "";
  const std::string pid_text = pid ? pid : "";
  if (unset) {
    ::unsetenv("NOTIFY_SOCKET");
    ::unsetenv("WATCHDOG_USEC");
    ::unsetenv("WATCHDOG_PID");
  }
  if (socket_name.empty()) return n;

  // sd_notify(3): an absolute path, or '@' for Linux's abstract namespace
  sockaddr_un address{};
  address.sun_family = AF_UNIX;
  if ((socket_name[0] != '/' && socket_name[0] != '@') || socket_name.size() < 2 ||
      socket_name.size() > sizeof(address.sun_path) - (socket_name[0] == '/' ? 1 : 0)) {
    log::warn("service.notify_socket_invalid", {{"socket", socket_name},
                                                {"note", "expected an absolute path or @name; notifications off"}});
    return n;
  }
  std::memcpy(address.sun_path, socket_name.data(), socket_name.size());
  if (socket_name[0] == '@') address.sun_path[0] = '\0';
  // abstract names are exactly their bytes (no terminating NUL); paths include it
  const std::size_t length =
      offsetof(sockaddr_un, sun_path) + socket_name.size() + (socket_name[0] == '/' ? 1 : 0);
  const int fd = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd < 0) {
    log::warn("service.notify_socket_failed", {{"what", std::strerror(errno)}});
    return n;
  }
  // a receiver that stops reading must not hold the main thread for long
  const timeval send_timeout{2, 0};
  ::setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &send_timeout, sizeof send_timeout);
  n.fd_ = fd;
  n.socket_name_ = socket_name;
  n.address_.assign(reinterpret_cast<const char*>(&address), length);

  // sd_watchdog_enabled(3): WATCHDOG_PID, when set, names the process the watchdog is for
  const auto timeout = positive(usec_text.c_str());
  const auto for_pid = positive(pid_text.c_str());
  if (!usec_text.empty() && !timeout) {
    log::warn("service.watchdog_invalid", {{"WATCHDOG_USEC", usec_text}, {"note", "watchdog off"}});
  } else if (!pid_text.empty() && (!for_pid || static_cast<pid_t>(*for_pid) != ::getpid())) {
    log::info("service.watchdog_not_ours", {{"WATCHDOG_PID", pid_text}, {"pid", std::to_string(::getpid())}});
  } else if (timeout) {
    n.watchdog_ = std::chrono::microseconds(static_cast<std::int64_t>(*timeout));
  }
  return n;
}

ServiceNotifier::~ServiceNotifier() {
  if (fd_ >= 0) ::close(fd_);
}

ServiceNotifier::ServiceNotifier(ServiceNotifier&& other) noexcept
    : fd_(std::exchange(other.fd_, -1)),
      socket_name_(std::move(other.socket_name_)),
      address_(std::move(other.address_)),
      watchdog_(other.watchdog_),
      last_errno_(other.last_errno_) {}

ServiceNotifier& ServiceNotifier::operator=(ServiceNotifier&& other) noexcept {
  if (this != &other) {
    if (fd_ >= 0) ::close(fd_);
    fd_ = std::exchange(other.fd_, -1);
    socket_name_ = std::move(other.socket_name_);
    address_ = std::move(other.address_);
    watchdog_ = other.watchdog_;
    last_errno_ = other.last_errno_;
  }
  return *this;
}

bool ServiceNotifier::notify(std::string_view state) {
  if (fd_ < 0) return false;
  const ssize_t sent = ::sendto(fd_, state.data(), state.size(), MSG_NOSIGNAL,
                                reinterpret_cast<const sockaddr*>(address_.data()),
                                static_cast<socklen_t>(address_.size()));
  if (sent == static_cast<ssize_t>(state.size())) {
    last_errno_ = 0;
    return true;
  }
  const int e = sent < 0 ? errno : EMSGSIZE;
  if (e != last_errno_) {  // once per kind of failure, not every 200 ms
    log::warn("service.notify_failed", {{"socket", socket_name_}, {"what", std::strerror(e)}});
    last_errno_ = e;
  }
  return false;
}

bool ServiceNotifier::ready(std::string_view status) {
  return notify("READY=1\nSTATUS=" + std::string(status));
}

bool ServiceNotifier::status(std::string_view status) { return notify("STATUS=" + std::string(status)); }

bool ServiceNotifier::reloading() {
  // MONOTONIC_USEC lets systemd >= 253 (Type=notify-reload) match this reload to its
  // request; older versions ignore it
  timespec now{};
  ::clock_gettime(CLOCK_MONOTONIC, &now);
  const long long usec = static_cast<long long>(now.tv_sec) * 1'000'000 + now.tv_nsec / 1000;
  return notify("RELOADING=1\nMONOTONIC_USEC=" + std::to_string(usec));
}

bool ServiceNotifier::stopping() { return notify("STOPPING=1"); }

bool ServiceNotifier::watchdog() { return notify("WATCHDOG=1"); }

WatchdogFeeder::WatchdogFeeder(ServiceNotifier& notifier, std::chrono::microseconds period)
    : notifier_(notifier), period_(period) {}

bool WatchdogFeeder::healthy(std::uint64_t ticks_at_last_ping, const LoopStatus& loop) noexcept {
  // trials on the robot (recovery.on_robot) tick the HAL from their own thread while the
  // loop has lent it: their own deadlines (a stand-up, a rest) bound them
  if (loop.mode == LoopMode::trials) return true;
  return loop.ticks > ticks_at_last_ping &&
         (loop.mode == LoopMode::running || loop.mode == LoopMode::fallback || loop.mode == LoopMode::fallen);
}

bool WatchdogFeeder::poll(Clock::time_point now, const LoopStatus& loop) {
  if (last_ping_ && now - *last_ping_ < period_) return false;
  if (!healthy(ticks_at_last_ping_, loop)) {
    // once per spell of ill health; systemd acts after WatchdogSec without a ping
    if (last_ping_ && !unhealthy_logged_) {
      log::warn("service.watchdog_withheld", {{"mode", to_string(loop.mode)}, {"ticks", std::to_string(loop.ticks)},
                                              {"ticks_at_last_ping", std::to_string(ticks_at_last_ping_)}});
      unhealthy_logged_ = true;
    }
    return false;
  }
  if (!notifier_.watchdog()) return false;
  unhealthy_logged_ = false;
  last_ping_ = now;
  ticks_at_last_ping_ = loop.ticks;
  ++pings_;
  return true;
}

std::string service_status_line(const LoopStatus& loop, const SupervisorCounters& supervisor) {
  std::string line = std::string(to_string(loop.mode)) + ", " + std::to_string(loop.ticks) + " ticks, " +
                     std::to_string(loop.deadline_misses) + " deadline misses, genome " +
                     (loop.genome_hash.empty() ? std::string("none (fallback)") : loop.genome_hash.substr(0, 12)) +
                     ", " + (supervisor.condition.empty() ? std::string("intact body") : "condition " + supervisor.condition);
  if (supervisor.recover_run) line += ", recovering (run " + std::to_string(*supervisor.recover_run) + ")";
  return line;
}

}  // namespace regait::daemon
