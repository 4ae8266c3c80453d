// Small backends for tests: one that fails on chosen calls (ros2_control's
// test_controller_manager_hardware_error_handling style), recording every command.
#pragma once

#include <atomic>
#include <mutex>
#include <vector>

#include "hal/backend.hpp"

namespace hal_test {

using namespace regait::hal;

class FailingBackend final : public Backend {
 public:
  // read() calls numbered from 1; reads in [fail_from, fail_until) return error.
  std::uint64_t fail_read_from = 0, fail_read_until = 0;
  std::uint64_t fail_write_from = 0, fail_write_until = 0;
  int fail_configure_calls = 0;  // the first N on_configure calls fail
  bool throw_on_activate = false;
  std::atomic<std::uint64_t> reads{0}, writes{0}, configures{0}, activates{0}, deactivates{0}, errors{0};
  std::vector<Command> written;  // only from the tick thread; read after the loop stopped
  mutable std::mutex m;

  std::string name() const override { return "failing"; }
  bool on_configure() override { return ++configures > static_cast<std::uint64_t>(fail_configure_calls); }
  bool on_activate() override {
    ++activates;
    if (throw_on_activate) throw std::runtime_error("bus gone");
    return true;
  }
  bool on_deactivate() override {
    ++deactivates;
    return true;
  }
  bool on_error() override {
    ++errors;
    return true;
  }
  Status read(Frame& frame) noexcept override {
    const std::uint64_t n = ++reads;
    if (n >= fail_read_from && n < fail_read_until) return Status::error;
    frame.sequence = n;
    for (auto& j : frame.joints) j.position_units = 128;
    return Status::ok;
  }
  Status write(const Command& command) noexcept override {
    const std::uint64_t n = ++writes;
    if (n >= fail_write_from && n < fail_write_until) return Status::error;
    std::lock_guard lock(m);  // test double only
    written.push_back(command);
    return Status::ok;
  }
};

}  // namespace hal_test
