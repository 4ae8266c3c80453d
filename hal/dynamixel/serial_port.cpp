#include "hal/dynamixel/serial_port.hpp"

#include <fcntl.h>
#include <linux/serial.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <stdexcept>

namespace regait::hal::dynamixel {

std::int64_t monotonic_ns() noexcept {
  timespec t{};
  clock_gettime(CLOCK_MONOTONIC, &t);
  return static_cast<std::int64_t>(t.tv_sec) * 1'000'000'000 + t.tv_nsec;
}

namespace {

bool speed_of(long baud, speed_t& speed) noexcept {
  switch (baud) {
    case 9600: speed = B9600; return true;
    case 57600: speed = B57600; return true;
    case 115200: speed = B115200; return true;
    case 1000000: speed = B1000000; return true;
    case 2000000: speed = B2000000; return true;
    case 3000000: speed = B3000000; return true;
    case 4000000: speed = B4000000; return true;
    default: return false;
  }
}

timespec remaining(std::int64_t deadline_ns) noexcept {
  const std::int64_t left = std::max<std::int64_t>(0, deadline_ns - monotonic_ns());
  return {static_cast<time_t>(left / 1'000'000'000), static_cast<long>(left % 1'000'000'000)};
}

}  // namespace

SerialPort::~SerialPort() { close(); }

void SerialPort::open(const std::string& path, long baud) {
  close();
  speed_t speed{};
  if (!speed_of(baud, speed))
    throw std::runtime_error(path + ": baud rate " + std::to_string(baud) +
                             " not supported (9600, 57600, 115200, 1000000, 2000000, 3000000, 4000000)");
  const int fd = ::open(path.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) throw std::runtime_error(path + ": " + std::strerror(errno));
  termios t{};
  if (::tcgetattr(fd, &t) != 0) {
    const std::string why = std::strerror(errno);
    ::close(fd);
    throw std::runtime_error(path + ": not a serial line (" + why + ")");
  }
  ::cfmakeraw(&t);
  t.c_cflag |= CLOCAL | CREAD;
  t.c_cflag &= ~static_cast<tcflag_t>(CSTOPB | PARENB | CRTSCTS);
  t.c_cc[VMIN] = 0;
  t.c_cc[VTIME] = 0;
  ::cfsetispeed(&t, speed);
  ::cfsetospeed(&t, speed);
  if (::tcsetattr(fd, TCSANOW, &t) != 0) {
    const std::string why = std::strerror(errno);
    ::close(fd);
    throw std::runtime_error(path + ": cannot set raw " + std::to_string(baud) + " bit/s: " + why);
  }
  // FTDI adapters hold received bytes up to their latency timer (16 ms by default);
  // ASYNC_LOW_LATENCY asks the driver for 1 ms. Not every tty has it (a pseudo-terminal
  // does not need it); the udev rule in packaging/ sets the timer too (docs/hardware.md).
  serial_struct serial{};
  if (::ioctl(fd, TIOCGSERIAL, &serial) == 0) {
    serial.flags |= ASYNC_LOW_LATENCY;
    note_ = ::ioctl(fd, TIOCSSERIAL, &serial) == 0 ? "low_latency" : std::string("low_latency refused: ") + std::strerror(errno);
  } else {
    note_ = "no serial driver settings (a pseudo-terminal?)";
  }
  ::tcflush(fd, TCIOFLUSH);
  fd_ = fd;
}

void SerialPort::close() noexcept {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

void SerialPort::flush_input() noexcept {
  if (fd_ < 0) return;
  // Read and dropped rather than tcflush(TCIFLUSH): on a pseudo-terminal that holds back
  // what we write next until the line's next write (seen: a request delivered 3.6 ms
  // late, once in ten ticks).
  std::uint8_t sink[256];
  while (::read(fd_, sink, sizeof sink) > 0) {
  }
}

bool SerialPort::write_all(std::span<const std::uint8_t> bytes, std::int64_t deadline_ns) noexcept {
  if (fd_ < 0) return false;
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd_, bytes.data() + done, bytes.size() - done);
    if (n > 0) {
      done += static_cast<std::size_t>(n);
      continue;
    }
    if (n < 0 && errno != EAGAIN && errno != EINTR) return false;
    if (monotonic_ns() >= deadline_ns) return false;
    pollfd p{fd_, POLLOUT, 0};
    const timespec left = remaining(deadline_ns);
    if (::ppoll(&p, 1, &left, nullptr) < 0 && errno != EINTR) return false;
  }
  return true;
}

long SerialPort::read_some(std::span<std::uint8_t> into, std::int64_t deadline_ns) noexcept {
  if (fd_ < 0) return -1;
  bool hung_up = false;
  while (true) {
    const ssize_t n = ::read(fd_, into.data(), into.size());
    if (n > 0) return static_cast<long>(n);
    if (n < 0 && errno != EAGAIN && errno != EINTR) return -1;
    if (hung_up) return -1;  // hung up and nothing left to read: the line is gone
    if (monotonic_ns() >= deadline_ns) return 0;
    pollfd p{fd_, POLLIN, 0};
    const timespec left = remaining(deadline_ns);
    const int r = ::ppoll(&p, 1, &left, nullptr);
    if (r < 0 && errno != EINTR) return -1;
    if (r == 0) return 0;
    if (p.revents & (POLLERR | POLLNVAL)) return -1;
    hung_up = (p.revents & POLLHUP) != 0;
  }
}

}  // namespace regait::hal::dynamixel
