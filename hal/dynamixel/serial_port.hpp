// The backend's serial line: a tty in raw 8N1 at a standard baud rate, non-blocking,
// with nanosecond deadlines (ppoll) so the control tick can bound every wait. The
// tick-time calls (flush_input, write_all, read_some) neither allocate nor throw.
#pragma once

#include <cstdint>
#include <span>
#include <string>

namespace regait::hal::dynamixel {

class SerialPort {
 public:
  SerialPort() = default;
  ~SerialPort();
  SerialPort(const SerialPort&) = delete;
  SerialPort& operator=(const SerialPort&) = delete;

  // Opens `path` raw at `baud` bit/s (9600, 57600, 115200, 1000000, 2000000, 3000000,
  // 4000000). Throws std::runtime_error naming the port and the reason. Asks the driver
  // for low latency (ASYNC_LOW_LATENCY); note() says whether it took.
  void open(const std::string& path, long baud);
  void close() noexcept;
  bool is_open() const noexcept { return fd_ >= 0; }
  const std::string& note() const noexcept { return note_; }

  // Drops whatever was received and not read yet (a late reply to an earlier request).
  void flush_input() noexcept;
  // Writes all of `bytes` by `deadline_ns` (CLOCK_MONOTONIC); false on an error or timeout.
  bool write_all(std::span<const std::uint8_t> bytes, std::int64_t deadline_ns) noexcept;
  // Waits until `deadline_ns` for bytes and reads what is there: the count, 0 at the
  // deadline, -1 on an error (the adapter gone).
  long read_some(std::span<std::uint8_t> into, std::int64_t deadline_ns) noexcept;

 private:
  int fd_ = -1;
  std::string note_;
};

std::int64_t monotonic_ns() noexcept;

}  // namespace regait::hal::dynamixel
