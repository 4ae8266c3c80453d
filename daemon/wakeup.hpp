// A wake-up call from the control tick to another thread (the detector's new diagnosis
// to the supervisor): an eventfd. notify() is one write(2), no allocation, no lock, so the
// tick may call it; the waiting side polls the descriptor, alone or beside others.
#pragma once

#include <poll.h>
#include <sys/eventfd.h>
#include <unistd.h>

#include <cerrno>
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <string>

namespace regait::daemon {

class Wakeup {
 public:
  Wakeup() : fd_(::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC)) {
    if (fd_ < 0) throw std::runtime_error(std::string("eventfd: ") + std::strerror(errno));
  }
  ~Wakeup() { ::close(fd_); }
  Wakeup(const Wakeup&) = delete;
  Wakeup& operator=(const Wakeup&) = delete;

  // Any thread, the tick's included.
  void notify() noexcept {
    const std::uint64_t one = 1;
    [[maybe_unused]] const ssize_t n = ::write(fd_, &one, sizeof one);  // a full counter is still a wake-up
  }
  // Waits at most `timeout_ms` for a notify() since the last wait; true if there was one.
  bool wait(int timeout_ms) noexcept {
    pollfd p{fd_, POLLIN, 0};
    if (::poll(&p, 1, timeout_ms) <= 0) return false;
    return consume();
  }
  // Takes a pending notification without waiting; true if there was one.
  bool consume() noexcept {
    std::uint64_t count = 0;
    return ::read(fd_, &count, sizeof count) == static_cast<ssize_t>(sizeof count);
  }
  int fd() const noexcept { return fd_; }

 private:
  int fd_;
};

}  // namespace regait::daemon
