// The bus emulator (`regait bus-emulator`): the simulated robot behind a real serial
// line. It opens a pseudo-terminal pair, symlinks the slave at a path, and answers
// Protocol 2.0 on the master as 12 XL430-W250s whose shafts are the joints of the ODE
// robot (hal::SimHal as the body), stepped in real time at the model's control rate from
// the goal positions it receives.
//
// A second implementation of the protocol beside the backend's (hal/dynamixel/
// dynamixel_hal.hpp); the two share only the packet codec (protocol.hpp) and the control
// table's addresses (xl430.hpp). What it does as a real XL430 does (e-Manual):
//   - the control table 0..147 with its access rules: EEPROM writable only with torque
//     off (Access Error), read-only items (Access Error), ranges (Data Range Error), a
//     goal outside the position limits (Data Limit Error), partial items (Data Length
//     Error); ID and Baud Rate take effect at once; Status Return Level honoured;
//   - status packets with the error byte and the Alert bit while Hardware Error Status is
//     not 0; no status for broadcast Read/Write; broadcast Ping answered by every servo
//     in id order, each after its Return Delay Time; Sync Read and Bulk Read answered in
//     the order of the ids in the instruction; a packet with a bad CRC answered with a
//     CRC Error by the servo it addressed;
//   - the wire's time: replies are written when their last byte would have arrived at
//     the line rate of the Baud Rate register (10 bits per byte), after each servo's
//     return delay; a line whose speed (the slave's termios, set by the client) is not
//     the servos' baud rate carries nothing the servos understand;
//   - temperature from the servo model; Hardware Error Status bits (overheating at the
//     Temperature Limit, overload after 0.5 s at the torque limit, input voltage outside
//     the limits); a bit in Shutdown (63) clears Torque Enable, latched until Reboot;
//   - torque off makes the joint limp in the simulation (a `limp` body fault for as long
//     as it lasts); a Reboot takes the servo off the bus for boot_s and restores the RAM
//     area's defaults (torque off);
//   - the Bus Watchdog: with torque on and no instruction packet for N x 20 ms the servo
//     holds where it is, the register reads -1 and goal writes are refused (Data Range
//     Error) until 0 is written.
// Until every servo's torque has been enabled once the robot is held in its start pose
// (on a stand, as a person holds it): the physics starts when the servos take its weight.
//
// Faults on command (any thread): dropped replies and corrupt CRCs (a probability per
// servo), a servo that stops answering (it neither hears nor answers: disconnected), an
// overheating / overload / electrical shock shutdown, the supply voltage, and the body
// faults the SimHal knows. command() takes them as text lines (the CLI's control FIFO).
#pragma once

#include <array>
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "hal/frame.hpp"
#include "hal/sim_hal.hpp"
#include "models/fault_set.hpp"
#include "models/robot_model.hpp"

namespace regait::hal::dynamixel {

struct EmulatorOptions {
  std::string link;  // symlink to the slave ("" = none; slave_path() names it anyway)
  std::array<int, kJointCount> ids{1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12};  // per joint, model order
  // How each servo is mounted: +1 or -1 (its positive rotation against the model's joint
  // angle), and a horn misalignment in model servo units (what hal.dynamixel.offsets_units
  // calibrates away).
  std::array<int, kJointCount> directions{1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1};
  std::array<double, kJointCount> offsets_units{};
  int return_delay_register = 250;  // Return Delay Time (9) at power on: the factory 250 (500 µs)
  int baud_register = 3;            // Baud Rate (8): 3 = 1 Mbps
  bool pace = true;                 // emulate the wire's time (false: reply at once)
  double boot_s = 0.1;              // s off the bus after a Reboot
  double supply_v = 11.1;           // V, Present Input Voltage
  bool hold_until_torque = true;    // the body waits in its start pose for the servos' torque
  SimHalOptions sim;                // the body's stand-up after a fall
  models::FaultSet faults;          // body faults from the start
  std::uint32_t seed = 1;           // for dropped and corrupt replies
  int realtime_priority = 0;        // SCHED_FIFO for the bus and physics threads (0: none)
};

// What the emulator knows (its stderr summary, tests).
struct EmulatorServoTruth {
  int id = 0;
  bool torque = false;
  std::uint8_t hardware_error = 0;
  int temperature_c = 0;
  bool silent = false;
  bool watchdog_tripped = false;
  std::uint32_t goal_ticks = 0;
  std::uint32_t present_ticks = 0;
  std::uint64_t reboots = 0;
  int return_delay_register = 0;
  std::uint32_t min_position = 0, max_position = 0;
  std::uint8_t watchdog = 0;  // Bus Watchdog (98) as it reads: 0xFF tripped
};

struct EmulatorTruth {
  SimTruth body;                 // walked distance, falls, injected body faults
  bool body_started = false;     // the physics runs (torque has been enabled on every servo)
  std::uint64_t physics_ticks = 0;
  std::uint64_t late_ticks = 0;  // physics ticks that started a period or more late (caught up)
  std::uint64_t lost_ticks = 0;  // periods skipped when the body fell more than 200 ms behind
  std::uint64_t packets = 0;     // instruction packets understood
  std::uint64_t bad_packets = 0; // received with a bad CRC, stuffing or length
  std::uint64_t replies = 0;     // status packets written
  std::uint64_t dropped = 0;     // replies not sent (fault)
  std::uint64_t corrupted = 0;   // replies sent with a corrupt CRC (fault)
  std::uint64_t collisions = 0;  // replies not sent because the client spoke over them (also in dropped)
  std::uint64_t baud_mismatch_bytes = 0;  // bytes received at a line speed the servos do not use
  std::array<EmulatorServoTruth, kJointCount> servos{};
};

class Emulator {
 public:
  Emulator(std::shared_ptr<const models::RobotModel> model, EmulatorOptions options);
  ~Emulator();  // stops; removes the link
  Emulator(const Emulator&) = delete;
  Emulator& operator=(const Emulator&) = delete;

  // Opens the pseudo-terminal, links it, starts the bus and physics threads. Throws
  // std::runtime_error (with the reason) if the pty or the link cannot be made.
  void start();
  void stop();
  const std::string& slave_path() const noexcept { return slave_path_; }

  // ---- faults, any thread ----
  // `servo`: a joint index, or -1 for every servo.
  void set_drop_probability(int servo, double p);
  void set_corrupt_probability(int servo, double p);
  void set_silent(int servo, bool silent);
  // Latches Hardware Error Status bits as the servo's own protection would (a shutdown
  // if Shutdown (63) has the bit).
  void raise_hardware_error(int servo, std::uint8_t bits);
  void set_supply_voltage(double volts);
  void clear_bus_faults();  // drops, corruption, silence (not latched hardware errors)
  // Body faults (validated: throws models::FaultError).
  void inject_body(const models::FaultSet& faults);
  void clear_body(const models::FaultSet& faults);
  void clear_body_all();
  // One command line (the control FIFO's): returns what was done; throws
  // std::invalid_argument for a bad line (models::FaultError for a bad fault).
  //   drop P [SERVO|all]      corrupt P [SERVO|all]    silence SERVO|all   answer SERVO|all
  //   overheat SERVO          overload SERVO           shock SERVO         voltage V
  //   fault SPEC              clear SPEC|all           bus-ok              status
  // SERVO: a joint name (knee_l) or a servo id (id:3 or 3).
  std::string command(const std::string& line);

  EmulatorTruth truth() const;
  const models::RobotModel& model() const noexcept { return *model_; }

 private:
  struct Servo;
  struct Reply;
  void bus_thread() noexcept;
  void physics_thread() noexcept;
  void handle_bytes(std::int64_t now);
  void handle_packet(const std::uint8_t* bytes, std::size_t size, std::int64_t arrived_ns);
  void execute(std::uint8_t id, std::uint8_t instruction, const std::uint8_t* params, std::size_t n,
               std::vector<Reply>& replies, std::int64_t now);
  void send_replies(std::vector<Reply>& replies, std::int64_t end_of_instruction_ns);
  void physics_tick(std::int64_t now);
  void update_limp_faults();
  int servo_of_id(int id) const noexcept;  // joint index, -1
  int parse_servo(const std::string& word) const;
  double ticks_to_units(int joint, double ticks) const noexcept;
  double units_to_ticks(int joint, double units) const noexcept;

  std::shared_ptr<const models::RobotModel> model_;
  EmulatorOptions options_;
  std::unique_ptr<SimHal> body_;
  std::string slave_path_;
  int master_fd_ = -1;
  int slave_fd_ = -1;  // kept open: the master never sees a hangup between clients
  bool linked_ = false;

  mutable std::mutex mutex_;  // the servos, the faults, the counters below
  std::vector<Servo> servos_;
  std::mt19937 rng_;
  double supply_v_;
  models::FaultSet user_faults_;  // body faults asked for
  std::array<bool, kJointCount> limp_applied_{};  // torque-off joints made limp in the body
  bool faults_dirty_ = true;
  EmulatorTruth counters_;

  std::vector<std::uint8_t> rx_;  // bus thread only
  std::int64_t wire_free_ns_ = 0; // bus thread: when the line is idle again
  bool warned_baud_ = false;

  std::atomic<bool> stop_{false};
  // the physics thread's first frame is in the control table (1) or its body failed (-1)
  std::condition_variable physics_ready_cv_;
  int physics_ready_ = 0;  // guarded by mutex_
  std::atomic<bool> body_started_{false};
  std::thread bus_;
  std::thread physics_;
};

}  // namespace regait::hal::dynamixel
