// What a backend behind a servo bus tells about the bus (the Dynamixel backend:
// hal/dynamixel/dynamixel_hal.hpp): per-tick bus time, retries, lost and corrupt
// replies, the servos' hardware errors and reboots. Read off the tick, from any thread;
// the daemon's /api/status and /metrics show it (docs/hardware.md).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "hal/frame.hpp"

namespace regait::hal {

struct BusStats {
  std::string port;
  long baud = 0;
  std::uint64_t ticks = 0;           // ticks measured (a read and its write)
  std::uint64_t retries = 0;         // requests sent again within a tick for missing replies
  std::uint64_t missed_replies = 0;  // replies still missing at the end of a tick's budget
  std::uint64_t crc_errors = 0;      // replies refused for their CRC
  std::uint64_t bad_packets = 0;     // other refusals: length, stuffing, unexpected packets
  std::uint64_t status_errors = 0;   // replies whose error byte reported a processing error
  std::uint64_t reboots = 0;         // servos rebooted after a shutdown
  std::uint64_t hardware_errors = 0; // Hardware Error Status changes to non-zero
  std::uint64_t watchdog_trips = 0;  // servos found stopped by their bus watchdog (each trip once)
  // Per-tick bus time (the sync read with its retries + the sync write), µs.
  double p50_us = 0, p99_us = 0, max_us = 0, sum_us = 0;
  std::vector<double> bucket_bounds_us;       // for a Prometheus histogram (+Inf implied)
  std::vector<std::uint64_t> bucket_counts;   // per bucket, not cumulative; bounds + 1
  std::array<int, kJointCount> ids{};
  std::array<std::uint8_t, kJointCount> hardware_error{};  // Hardware Error Status as last read
  std::array<bool, kJointCount> torque{};                  // torque on as the backend last set it
  std::array<std::uint64_t, kJointCount> joint_reboots{};
  std::array<double, kJointCount> voltage_v{};             // Present Input Voltage
};

class BusMonitor {
 public:
  virtual ~BusMonitor() = default;
  virtual BusStats bus_stats() const = 0;
};

}  // namespace regait::hal
