// For the Dynamixel tests: a plain Protocol 2.0 client over a real pseudo-terminal (the
// codec and a serial port, nothing of the backend's logic), and the emulator it talks to.
#pragma once

#include <gtest/gtest.h>

#include <chrono>
#include <memory>
#include <thread>
#include <vector>

#include "hal/dynamixel/emulator.hpp"
#include "hal/dynamixel/protocol.hpp"
#include "hal/dynamixel/serial_port.hpp"
#include "hal/dynamixel/xl430.hpp"
#include "models/robot_model.hpp"

namespace dxl_test {

using namespace regait;
using namespace regait::hal::dynamixel;
using Bytes = std::vector<std::uint8_t>;

inline std::shared_ptr<const models::RobotModel> elvina() {
  static auto m = models::load_model_file(REGAIT_SOURCE_DIR "/models/elvina.json");
  return m;
}

struct Reply {
  ParseResult result = ParseResult::incomplete;
  std::uint8_t id = 0;
  std::uint8_t error = 0;
  Bytes params;
};

class Client {
 public:
  explicit Client(const std::string& path, long baud = 1000000) { port.open(path, baud); }

  // Sends `packet`, collects status packets for `wait_ms` or until `expect` arrived. The
  // default wait is long for a loaded machine; a test that expects no answer says how long.
  std::vector<Reply> transact(const Bytes& packet, std::size_t expect = 1, int wait_ms = 500) {
    port.flush_input();
    EXPECT_TRUE(port.write_all(packet, monotonic_ns() + 100'000'000));
    std::vector<Reply> out;
    Bytes rx;
    std::array<std::uint8_t, 512> chunk{};
    Bytes body(kMaxPacketSize);
    const std::int64_t deadline = monotonic_ns() + static_cast<std::int64_t>(wait_ms) * 1'000'000;
    while (out.size() < expect) {
      const long n = port.read_some(chunk, deadline);
      if (n <= 0) break;
      rx.insert(rx.end(), chunk.begin(), chunk.begin() + n);
      while (!rx.empty()) {
        rx.erase(rx.begin(), rx.begin() + static_cast<long>(find_header(rx)));
        StatusPacket s;
        const ParseResult r = parse_status(rx, body, s);
        if (r == ParseResult::incomplete) break;
        Reply reply;
        reply.result = r;
        reply.id = s.id;
        reply.error = s.error;
        reply.params.assign(s.params.begin(), s.params.end());
        out.push_back(reply);
        rx.erase(rx.begin(), rx.begin() + static_cast<long>(std::max<std::size_t>(1, std::min(s.size, rx.size()))));
      }
    }
    return out;
  }
  Reply one(const Bytes& packet, int wait_ms = 500) {
    auto r = transact(packet, 1, wait_ms);
    return r.empty() ? Reply{} : r.front();
  }
  void send(const Bytes& packet) { ASSERT_TRUE(port.write_all(packet, monotonic_ns() + 100'000'000)); }

  SerialPort port;
};

template <typename F>
Bytes built(F&& build) {
  Bytes out(kMaxPacketSize);
  out.resize(build(std::span<std::uint8_t>(out)));
  return out;
}
inline Bytes ping(int id) { return built([&](auto o) { return build_ping(o, static_cast<std::uint8_t>(id)); }); }
inline Bytes read(int id, int address, int length) {
  return built([&](auto o) {
    return build_read(o, static_cast<std::uint8_t>(id), static_cast<std::uint16_t>(address), static_cast<std::uint16_t>(length));
  });
}
inline Bytes write(int id, int address, Bytes data) {
  return built([&](auto o) { return build_write(o, static_cast<std::uint8_t>(id), static_cast<std::uint16_t>(address), data); });
}
inline Bytes write32(int id, int address, std::uint32_t v) {
  Bytes d(4);
  put32(d, 0, v);
  return write(id, address, d);
}

template <typename F>
bool wait_until(F&& condition, double seconds) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < end) {
    if (condition()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return condition();
}

}  // namespace dxl_test
