// The Dynamixel backend (`hal.backend: "dynamixel"`): 12 XL430-W250 servos on one
// Protocol 2.0 bus through a serial adapter (docs/hardware.md). ros2_control's pattern:
//
//   on_configure  open the port; ping every servo (broadcast, then each missing one);
//                 check the EEPROM (return delay, position mode, position limits from the
//                 model's joint limits) and the indirect addresses of the state block, and
//                 write what differs, with that servo's torque off; clear a tripped bus
//                 watchdog
//   on_activate   goal = present position, torque on, bus watchdog armed
//   read (tick)   one Sync Read of Indirect Data 1..10 (position, load, temperature,
//                 voltage, bus watchdog: configure points the indirect addresses at them)
//                 from every servo; replies missing or refused are asked for
//                 again (a Sync Read of the missing ids) while the tick's budget lasts; an
//                 Alert bit gets a Read of Hardware Error Status; an overload shutdown a
//                 Reboot and torque back (at most max_reboots_per_minute per servo); a
//                 tripped bus watchdog (the loop held up) is cleared and armed again
//   write (tick)  one Sync Write of the 12 goal positions (torque switched when the
//                 command's torque flag changes)
//   on_deactivate torque off, or hold (torque on, watchdog off), as `torque_off_at_stop`
//   on_error      close the port (recover() configures again)
//
// A servo that has not answered for `missed_ticks_error` ticks in a row (not while it
// reboots), or a port that fails, makes read() return Status::error: the loop holds its
// fallback and recovers through the component, as with the SimHal.
//
// Units: a joint's servo units u (0..255, the model's rad_per_unit, neutral_units and
// direction) are the servo's ticks = 2048 + direction * angle(u + offset) * 4096 / 2pi,
// with `direction` (+1/-1, how the servo is mounted) and `offset` (calibration, in servo
// units) per joint from the configuration.
//
// The tick path (read, write) allocates nothing, takes no lock and logs nothing: what
// happened on it is counted in atomics and queued as events in a fixed ring, which the
// daemon's main thread logs through log_events() and shows through bus_stats().
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <memory>
#include <string>

#include "hal/backend.hpp"
#include "hal/bus_stats.hpp"
#include "hal/dynamixel/protocol.hpp"
#include "hal/dynamixel/serial_port.hpp"
#include "models/robot_model.hpp"

namespace regait::hal::dynamixel {

struct DynamixelOptions {
  std::string port = "/dev/ttyUSB0";
  long baud = 1000000;
  std::array<int, kJointCount> ids{1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12};  // per joint, model order
  std::array<int, kJointCount> directions{1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1};
  std::array<double, kJointCount> offsets_units{};
  int return_delay_us = 0;          // written to Return Delay Time (2-µs units)
  int watchdog_ms = 100;            // Bus Watchdog, rounded up to 20 ms (0: not armed)
  int max_reboots_per_minute = 3;   // per servo, after an overload shutdown
  int missed_ticks_error = 10;      // ticks in a row without a servo's reply (80 ms): error
  int read_budget_us = 6500;        // the tick's Sync Read with its retries, alerts and reboots
  bool torque_off_at_stop = false;  // on_deactivate: torque off (else hold)
  double reboot_timeout_s = 2.0;    // a rebooted servo silent longer than this: missing
};

class DynamixelHal final : public Backend, public BusMonitor {
 public:
  DynamixelHal(std::shared_ptr<const models::RobotModel> model, DynamixelOptions options);
  ~DynamixelHal() override;

  std::string name() const override { return "dynamixel"; }
  bool on_configure() override;
  bool on_activate() override;
  bool on_deactivate() override;
  bool on_error() override;
  Status read(Frame& frame) noexcept override;
  Status write(const Command& command) noexcept override;

  // Any thread.
  BusStats bus_stats() const override;
  // Logs the events the tick queued (hardware errors, reboots, torque back, servos that
  // stopped answering or answer again). Off the tick: the daemon's main thread.
  void log_events();

  // Units (public for tests).
  double units_to_ticks(int joint, double units) const noexcept;
  double ticks_to_units(int joint, double ticks) const noexcept;
  const DynamixelOptions& options() const noexcept { return options_; }

 private:
  enum class ServoState : std::uint8_t { ok, shutdown, rebooting };
  struct Event {
    enum Kind : std::uint8_t {
      hardware_error, reboot, torque_back, reboot_refused, silent, answering, reboot_lost, watchdog_cleared
    };
    Kind kind = hardware_error;
    std::uint8_t joint = 0;
    std::uint8_t bits = 0;
    std::uint8_t count = 0;  // reboots in the last minute
  };

  // Transactions (lifecycle and tick): all bounded by deadlines, allocation-free.
  bool send(std::span<const std::uint8_t> packet, std::int64_t deadline_ns) noexcept;
  // Waits for one status from `id` with `params` parameters; the error byte in *error.
  bool receive_status(int id, int params, std::int64_t deadline_ns, std::span<std::uint8_t> out,
                      std::uint8_t* error) noexcept;
  bool read_register(int joint, std::uint16_t address, std::uint16_t length, std::span<std::uint8_t> out,
                     std::int64_t deadline_ns, std::uint8_t* error = nullptr) noexcept;
  bool write_register(int joint, std::uint16_t address, std::span<const std::uint8_t> data,
                      std::int64_t deadline_ns, std::uint8_t* error = nullptr) noexcept;
  bool sync_write_byte(std::uint16_t address, std::uint8_t value) noexcept;
  bool sync_write_goals(const std::array<std::uint32_t, kJointCount>& goals) noexcept;
  // The sync read of the state block: fills state_ for the joints that answered; bit j of
  // the result set for each. `wanted`: a bit per joint.
  // `fresh`: drop what was received before (the tick's first request; a retry keeps it).
  std::uint32_t sync_read_state(std::uint32_t wanted, std::int64_t deadline_ns, bool fresh) noexcept;
  bool write_indirect_addresses(int joint, std::int64_t deadline_ns, bool& torque_off) noexcept;
  std::uint8_t watchdog_units() const noexcept;  // Bus Watchdog value armed (20-ms units), 0 if off
  void decode_state(int joint, std::span<const std::uint8_t> block, std::uint8_t error) noexcept;
  void handle_alerts(std::int64_t now, std::int64_t deadline_ns) noexcept;
  void push_event(Event event) noexcept;
  std::int64_t byte_ns() const noexcept;
  std::uint32_t goal_ticks(int joint, std::uint8_t units) const noexcept;
  void record_bus_time(double us) noexcept;

  std::shared_ptr<const models::RobotModel> model_;
  DynamixelOptions options_;
  SerialPort port_;
  std::array<int, 256> joint_of_id_{};  // -1: not ours

  // per joint limits in ticks (EEPROM Min/Max Position), from the model's joint limits
  std::array<std::uint32_t, kJointCount> min_ticks_{}, max_ticks_{};
  std::array<std::uint8_t, kJointCount> temperature_limit_{};

  // the tick's state
  std::array<std::uint8_t, 96> sync_read_packet_{};  // all twelve, built at configure
  std::size_t sync_read_size_ = 0;
  std::array<std::uint8_t, 1024> tx_{};
  std::array<std::uint8_t, 2048> rx_{};
  std::size_t rx_size_ = 0;
  std::array<std::uint8_t, kMaxPacketSize> body_{};
  struct JointState {
    double position_units = 0;
    double load = 0;
    double temperature_c = 0;
    double voltage_v = 0;
    std::uint8_t hardware_error = 0;
    bool alert = false;
    bool watchdog_tripped = false;  // Bus Watchdog reads -1
    bool watchdog_unarmed = false;  // reads another value than the one armed (a lost write)
    bool answered = false;  // ever
    int missed = 0;         // ticks in a row
    ServoState state = ServoState::ok;
    std::int64_t state_since_ns = 0;
    std::int64_t hardware_read_ns = 0;  // when Hardware Error Status was last read
    std::array<std::int64_t, 16> reboot_times{};  // ring of the last reboots
    int reboot_count = 0;
  };
  std::array<JointState, kJointCount> joints_{};
  bool torque_on_ = false;
  bool port_failed_ = false;  // a read or write on the port failed: error until recovered
  std::uint64_t sequence_ = 0;
  std::int64_t activated_ns_ = 0;
  std::int64_t read_ns_ = 0;  // this tick's read duration
  int alert_cursor_ = 0;

  // counters for bus_stats (tick writes, any thread reads)
  static constexpr int kBucketUs = 25;
  static constexpr int kBuckets = 800;  // 0..20 ms; the last also takes longer ticks
  std::array<std::atomic<std::uint32_t>, kBuckets> histogram_{};
  std::atomic<double> bus_sum_us_{0}, bus_max_us_{0};
  std::atomic<std::uint64_t> ticks_{0}, retries_{0}, missed_{0}, crc_errors_{0}, bad_packets_{0}, status_errors_{0},
      reboots_{0}, hardware_errors_{0}, watchdog_trips_{0};
  std::array<std::atomic<std::uint8_t>, kJointCount> hardware_error_{};
  std::array<std::atomic<bool>, kJointCount> torque_{};
  std::array<std::atomic<std::uint64_t>, kJointCount> joint_reboots_{};
  std::array<std::atomic<double>, kJointCount> voltage_{};

  // events: SPSC ring, the tick pushes, log_events() pops
  static constexpr std::size_t kEventRing = 64;
  std::array<Event, kEventRing> events_{};
  std::atomic<std::size_t> event_head_{0}, event_tail_{0};
  std::atomic<std::uint64_t> events_lost_{0};
  // log_events()'s own: what the last "bus.degraded" line counted
  std::uint64_t logged_retries_ = 0, logged_crc_ = 0, logged_missed_ = 0, logged_bad_ = 0;
  std::int64_t logged_at_ns_ = 0;
};

}  // namespace regait::hal::dynamixel
