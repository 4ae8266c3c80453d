// The Dynamixel backend against the bus emulator over a real pseudo-terminal: the
// lifecycle, positions following goals, the units mapping, every injected bus fault's
// error path and recovery, hardware errors, reboots, the watchdog, and a tick path
// that allocates nothing.
#include "hal/dynamixel/dynamixel_hal.hpp"

#include <gtest/gtest.h>
#include <pthread.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <new>

#include "dynamixel_test_util.hpp"
#include "hal/backend.hpp"

// Allocations counted on the calling thread only (the emulator's threads allocate freely).
namespace {
thread_local bool counting = false;
thread_local long allocations = 0;
}  // namespace
[[gnu::noinline]] void* operator new(std::size_t size) {
  if (counting) ++allocations;
  if (void* memory = std::malloc(size == 0 ? 1 : size)) return memory;
  throw std::bad_alloc();
}
[[gnu::noinline]] void operator delete(void* memory) noexcept { std::free(memory); }
[[gnu::noinline]] void operator delete(void* memory, std::size_t) noexcept { std::free(memory); }

namespace {

using namespace dxl_test;
using regait::hal::Command;
using regait::hal::Frame;
using regait::hal::HardwareComponent;
using regait::hal::State;
using regait::hal::Status;
namespace hal = regait::hal;

struct Rig {
  explicit Rig(const std::string& name, EmulatorOptions emu_options = {}, DynamixelOptions hal_options = {}) {
    emu_options.realtime_priority = 30;  // as hardware is, whatever else the machine runs (if permitted)
    emu_options.link =
        (std::filesystem::temp_directory_path() / ("regait-dxl-" + name + "-" + std::to_string(::getpid()))).string();
    emulator = std::make_unique<Emulator>(elvina(), emu_options);
    emulator->start();
    hal_options.port = emu_options.link;
    auto backend = std::make_unique<DynamixelHal>(elvina(), hal_options);
    bus = backend.get();
    component = std::make_unique<HardwareComponent>(std::move(backend));
    // the tick thread SCHED_FIFO, as the daemon's control loop runs (if permitted)
    sched_param param{};
    param.sched_priority = 20;
    realtime = pthread_setschedparam(pthread_self(), SCHED_FIFO, &param) == 0;
  }
  ~Rig() {
    sched_param param{};
    if (realtime) pthread_setschedparam(pthread_self(), SCHED_OTHER, &param);
  }
  // One control tick at 125 Hz: read, then write `command`.
  Status tick(const Command& command) {
    const auto next = last_tick + std::chrono::milliseconds(8);
    std::this_thread::sleep_until(next);
    last_tick = std::max(next, std::chrono::steady_clock::now() - std::chrono::milliseconds(8));
    Status r = component->read(frame);
    if (r == Status::ok) r = component->write(command);
    if (r != Status::ok && log_on_error) bus->log_events();  // why, on stderr
    return r;
  }
  Status ticks(int n, const Command& command) {
    for (int t = 0; t < n; ++t)
      if (const Status s = tick(command); s != Status::ok) return s;
    return Status::ok;
  }
  std::unique_ptr<Emulator> emulator;
  DynamixelHal* bus = nullptr;
  std::unique_ptr<HardwareComponent> component;
  Frame frame;
  bool log_on_error = true;
  bool realtime = false;
  std::chrono::steady_clock::time_point last_tick = std::chrono::steady_clock::now();
};

Command stand() {
  Command c;
  for (int j = 0; j < hal::kJointCount; ++j)
    c.targets[j] = static_cast<std::uint8_t>(std::lround(elvina()->joints[j].start_units));
  return c;
}

TEST(DynamixelHal, ConfiguresTheServosAndFollowsGoals) {
  Rig rig("follow");
  ASSERT_TRUE(rig.component->configure()) << rig.component->last_error();
  // EEPROM: return delay 0, the joint limits as position limits
  const auto truth = rig.emulator->truth();
  const int knee = elvina()->joint_index("knee_l");
  EXPECT_EQ(truth.servos[knee].return_delay_register, 0);
  EXPECT_NEAR(truth.servos[knee].min_position, rig.bus->units_to_ticks(knee, elvina()->joints[knee].units_of(-0.05)), 1);
  EXPECT_NEAR(truth.servos[knee].max_position, rig.bus->units_to_ticks(knee, elvina()->joints[knee].units_of(1.8)), 1);
  ASSERT_TRUE(rig.component->activate()) << rig.component->last_error();
  EXPECT_TRUE(wait_until([&] { return rig.emulator->truth().servos[0].torque; }, 5.0));
  EXPECT_TRUE(wait_until([&] { return rig.emulator->truth().servos[0].watchdog == 5; }, 5.0)) << "100 ms in 20-ms units";

  // the arms swing by +-30 units; the legs stand
  Command c = stand();
  const int shoulder = elvina()->joint_index("shoulder_l");
  double worst = 0;
  for (int t = 0; t < 300; ++t) {
    c.targets[shoulder] = static_cast<std::uint8_t>(128 + (t / 50 % 2 ? 30 : -30));
    ASSERT_EQ(rig.tick(c), Status::ok) << "tick " << t;
    if (t % 50 > 40) worst = std::max(worst, std::abs(rig.frame.joints[shoulder].position_units - c.targets[shoulder]));
  }
  EXPECT_LT(worst, 3.0) << "the shoulder reaches its goal within 40 ticks";
  EXPECT_EQ(rig.frame.sequence, 300u);
  EXPECT_FALSE(rig.frame.imu.present) << "the bus carries servos only";
  for (int j = 0; j < hal::kJointCount; ++j) {
    EXPECT_EQ(rig.frame.joints[j].errors & ~hal::kJointNoReply, 0) << j;
    EXPECT_GT(rig.frame.joints[j].temperature_c, 20);
  }
  EXPECT_TRUE(rig.emulator->truth().body_started);

  const hal::BusStats s = rig.bus->bus_stats();
  EXPECT_EQ(s.ticks, 300u);
  // wall-time figures depend on the machine's load (the suite runs two tests at once):
  // bounds a loaded machine keeps; bench/bus_bench.sh measures them
  EXPECT_LT(s.missed_replies, 360u) << "of 3600: late ones on a busy machine";
  // 26 + 12 x 21 bytes of Sync Read at 1 Mbps: 2.8 ms on the wire (the Sync Write's 74 bytes
  // are the line's afterwards, not the tick's)
  EXPECT_GT(s.p50_us, 2500);
  EXPECT_LT(s.p50_us, 8000);
  EXPECT_LT(s.p99_us, 16000) << "timing on a loaded test machine; bench/bus_bench.sh measures it";
  EXPECT_NEAR(s.voltage_v[0], 11.1, 0.05);
}

TEST(DynamixelHal, MapsServoUnitsToTicksWithEachJointsDirectionAndOffset) {
  // servos mounted the other way round on the right leg, horns off by a few units
  EmulatorOptions emu;
  DynamixelOptions cfg;
  for (int j = 5; j < 10; ++j) emu.directions[j] = cfg.directions[j] = -1;
  emu.offsets_units[2] = cfg.offsets_units[2] = 3.5;
  emu.offsets_units[7] = cfg.offsets_units[7] = -2;
  Rig rig("units", emu, cfg);
  ASSERT_TRUE(rig.component->configure() && rig.component->activate()) << rig.component->last_error();
  ASSERT_EQ(rig.ticks(5, stand()), Status::ok);
  for (int j = 0; j < hal::kJointCount; ++j)
    EXPECT_NEAR(rig.frame.joints[j].position_units, elvina()->joints[j].start_units, 1.0) << elvina()->joints[j].name;
  // round trip of the mapping
  for (int j = 0; j < hal::kJointCount; ++j)
    for (double u : {0.0, 64.0, 128.0, 200.5, 255.0}) EXPECT_NEAR(rig.bus->ticks_to_units(j, rig.bus->units_to_ticks(j, u)), u, 1e-9);
  // 1 unit is 0.01232 rad: 8.03 ticks
  EXPECT_NEAR(rig.bus->units_to_ticks(0, 129) - rig.bus->units_to_ticks(0, 128), 0.01232 * 4096 / (2 * M_PI), 1e-9);
  EXPECT_NEAR(rig.bus->units_to_ticks(6, 129) - rig.bus->units_to_ticks(6, 128), -0.01232 * 4096 / (2 * M_PI), 1e-9);
}

TEST(DynamixelHal, AnUncalibratedHornReadsOffByItsOffset) {
  EmulatorOptions emu;
  emu.offsets_units[0] = 4;
  Rig rig("uncalibrated", emu);
  ASSERT_TRUE(rig.component->configure() && rig.component->activate()) << rig.component->last_error();
  // the robot in its start pose: the servo without calibration reads 4 units off
  ASSERT_EQ(rig.component->read(rig.frame), Status::ok);
  EXPECT_NEAR(rig.frame.joints[0].position_units - elvina()->joints[0].start_units, 4, 1.0);
  EXPECT_NEAR(rig.frame.joints[1].position_units - elvina()->joints[1].start_units, 0, 1.0);
}

TEST(DynamixelHal, TheTickAllocatesNothing) {
  Rig rig("alloc");
  ASSERT_TRUE(rig.component->configure() && rig.component->activate()) << rig.component->last_error();
  const Command c = stand();
  rig.ticks(3, c);
  rig.emulator->command("drop 0.2");  // the retry path too
  allocations = 0;
  counting = true;
  for (int t = 0; t < 100; ++t) {
    rig.component->read(rig.frame);
    rig.component->write(c);
  }
  counting = false;
  EXPECT_EQ(allocations, 0);
}

TEST(DynamixelHal, DroppedAndCorruptRepliesAreAskedForAgainWithinTheTick) {
  Rig rig("retry");
  ASSERT_TRUE(rig.component->configure() && rig.component->activate()) << rig.component->last_error();
  rig.emulator->command("drop 0.05");
  rig.emulator->command("corrupt 0.05");  // one reply in ten lost, 1.2 a tick
  int errors = 0;
  for (int t = 0; t < 250; ++t)
    if (rig.tick(stand()) != Status::ok) {
      ++errors;
      break;
    }
  EXPECT_EQ(errors, 0) << "a lost reply now and then is no HAL error";
  const hal::BusStats s = rig.bus->bus_stats();
  EXPECT_GT(s.retries, 100u);
  EXPECT_GT(s.crc_errors, 50u);
  EXPECT_LT(s.missed_replies, 150u) << "of 3000 replies, 300 lost: most got on a retry (1 to 3 % missed measured)";
  EXPECT_LT(s.p50_us, 6500) << "retries stay inside the tick's read budget";
}

TEST(DynamixelHal, ASilentServoIsAnErrorAndRecoversWhenItAnswersAgain) {
  Rig rig("silent");
  ASSERT_TRUE(rig.component->configure() && rig.component->activate()) << rig.component->last_error();
  ASSERT_EQ(rig.ticks(20, stand()), Status::ok);
  // the count starts from a tick the knee answered (a reply late in an earlier tick would
  // otherwise be counted among the ten)
  const int knee = elvina()->joint_index("knee_l");
  for (int t = 0; t < 100 && (rig.frame.joints[knee].errors & hal::kJointNoReply); ++t)
    ASSERT_EQ(rig.tick(stand()), Status::ok);
  ASSERT_FALSE(rig.frame.joints[knee].errors & hal::kJointNoReply);
  rig.emulator->command("silence knee_l");
  rig.log_on_error = false;
  int ticks_to_error = 0;
  while (rig.tick(stand()) == Status::ok && ticks_to_error < 50) ++ticks_to_error;
  EXPECT_EQ(ticks_to_error, 9) << "the tenth tick without it (80 ms) is an error";
  EXPECT_EQ(rig.component->state(), State::error);
  testing::internal::CaptureStderr();
  rig.bus->log_events();
  const std::string log = testing::internal::GetCapturedStderr();
  EXPECT_NE(log.find("event=bus.servo_silent joint=knee_l id=3 missed_ticks=10"), std::string::npos) << log;
  EXPECT_FALSE(rig.component->recover()) << "still silent";
  EXPECT_NE(rig.component->last_error().find("knee_l (id 3) does not answer"), std::string::npos)
      << rig.component->last_error();
  // meanwhile the others' bus watchdog has stopped them
  EXPECT_TRUE(wait_until([&] { return rig.emulator->truth().servos[0].watchdog == 0xFF; }, 5.0));
  rig.emulator->command("answer knee_l");
  ASSERT_TRUE(rig.component->recover()) << rig.component->last_error();
  ASSERT_TRUE(rig.component->activate()) << rig.component->last_error();
  EXPECT_TRUE(wait_until([&] { return rig.emulator->truth().servos[0].watchdog == 5; }, 5.0)) << "cleared and armed again";
  EXPECT_EQ(rig.ticks(50, stand()), Status::ok);
}

TEST(DynamixelHal, AnOverloadShutdownIsRebootedAndTheTorqueComesBackAtMostNPerMinute) {
  EmulatorOptions emu;
  emu.boot_s = 0.05;
  DynamixelOptions cfg;
  cfg.max_reboots_per_minute = 2;
  Rig rig("reboot", emu, cfg);
  ASSERT_TRUE(rig.component->configure() && rig.component->activate()) << rig.component->last_error();
  const int knee = elvina()->joint_index("knee_l");
  ASSERT_EQ(rig.ticks(10, stand()), Status::ok);
  rig.log_on_error = false;
  testing::internal::CaptureStderr();
  for (int round = 1; round <= 3; ++round) {
    rig.emulator->command("overload knee_l");
    bool saw_bits = false, back = false;
    for (int t = 0; t < 125 && !back; ++t) {
      ASSERT_EQ(rig.tick(stand()), Status::ok) << "round " << round << " tick " << t;
      const auto e = rig.frame.joints[knee].errors;
      saw_bits |= (e & hal::kJointOverload) && (e & hal::kJointTorqueOff);
      back = saw_bits && e == 0;
    }
    EXPECT_TRUE(saw_bits) << "round " << round << ": the frame says overload, torque off";
    if (round <= 2) EXPECT_TRUE(back) << "round " << round << ": rebooted, torque back";
    else EXPECT_FALSE(back) << "the third in a minute: left shut down";
  }
  rig.bus->log_events();
  const std::string log = testing::internal::GetCapturedStderr();
  EXPECT_NE(log.find("event=bus.hardware_error joint=knee_l id=3 status=0x20 errors=overload"), std::string::npos) << log;
  EXPECT_NE(log.find("event=bus.reboot joint=knee_l id=3 reason=overload reboots_last_minute=1"), std::string::npos) << log;
  EXPECT_NE(log.find("event=bus.torque_back joint=knee_l"), std::string::npos) << log;
  EXPECT_NE(log.find("event=bus.reboot_refused joint=knee_l"), std::string::npos) << log;
  const hal::BusStats s = rig.bus->bus_stats();
  EXPECT_EQ(s.reboots, 2u);
  EXPECT_EQ(s.joint_reboots[knee], 2u);
  EXPECT_FALSE(s.torque[knee]);
  EXPECT_EQ(rig.emulator->truth().servos[knee].reboots, 2u);
}

TEST(DynamixelHal, HardwareErrorsReachTheFrame) {
  Rig rig("hardware");
  ASSERT_TRUE(rig.component->configure() && rig.component->activate()) << rig.component->last_error();
  rig.emulator->command("overheat ankle_roll_r");
  rig.emulator->command("voltage 5.5");
  const int ankle = elvina()->joint_index("ankle_roll_r");
  bool overheated = false, voltage = false, torque_off = false;
  for (int t = 0; t < 125 && !(overheated && voltage); ++t) {
    ASSERT_EQ(rig.tick(stand()), Status::ok);
    const auto e = rig.frame.joints[ankle].errors;
    if (!overheated && (e & hal::kJointOverheated)) torque_off = (e & hal::kJointTorqueOff) != 0;
    overheated |= (e & hal::kJointOverheated) != 0;
    voltage |= (rig.frame.joints[0].errors & hal::kJointInputVoltage) != 0;
  }
  EXPECT_TRUE(overheated);
  EXPECT_TRUE(torque_off) << "an overheating shutdown";
  EXPECT_TRUE(voltage) << "an alert without a shutdown";
  EXPECT_FALSE(rig.frame.joints[0].errors & hal::kJointTorqueOff);
}

TEST(DynamixelHal, StopsWithTorqueOffOrHolding) {
  {
    DynamixelOptions cfg;
    cfg.torque_off_at_stop = true;
    Rig rig("stop-off", {}, cfg);
    ASSERT_TRUE(rig.component->configure() && rig.component->activate()) << rig.component->last_error();
    ASSERT_EQ(rig.ticks(5, stand()), Status::ok);
    ASSERT_TRUE(rig.component->deactivate());
    ASSERT_TRUE(wait_until([&] { return !rig.emulator->truth().servos[4].torque; }, 0.5));
  }
  {
    Rig rig("stop-hold");
    ASSERT_TRUE(rig.component->configure() && rig.component->activate()) << rig.component->last_error();
    ASSERT_EQ(rig.ticks(5, stand()), Status::ok);
    ASSERT_TRUE(rig.component->deactivate());
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    const auto t = rig.emulator->truth();
    EXPECT_TRUE(t.servos[4].torque) << "holding";
    EXPECT_EQ(t.servos[4].watchdog, 0) << "and the watchdog off, so it keeps holding";
  }
}

TEST(DynamixelHal, AHungControllerIsStoppedByTheBusWatchdog) {
  Rig rig("hung");
  ASSERT_TRUE(rig.component->configure() && rig.component->activate()) << rig.component->last_error();
  ASSERT_EQ(rig.ticks(5, stand()), Status::ok);
  std::this_thread::sleep_for(std::chrono::milliseconds(200));  // no tick for 200 ms
  for (const auto& s : rig.emulator->truth().servos) EXPECT_EQ(s.watchdog, 0xFF) << "id " << s.id;
  // ticking again, the backend finds them stopped and arms them again
  rig.log_on_error = false;
  testing::internal::CaptureStderr();
  // A tick arms what its bus budget leaves time for; on a loaded machine that takes more
  // ticks, and a reply that comes after the tick's deadline is written again on the next
  // (the servo armed, the backend not yet sure of it).
  const auto all_armed = [&] {
    for (const auto& s : rig.emulator->truth().servos)
      if (s.watchdog != 5) return false;
    return rig.bus->bus_stats().watchdog_trips >= 12u;
  };
  ASSERT_EQ(rig.ticks(30, stand()), Status::ok);
  for (int more = 0; more < 30 && !all_armed(); ++more) ASSERT_EQ(rig.ticks(10, stand()), Status::ok);
  rig.bus->log_events();
  const std::string log = testing::internal::GetCapturedStderr();
  for (const auto& s : rig.emulator->truth().servos) EXPECT_EQ(s.watchdog, 5) << "id " << s.id;
  EXPECT_NE(log.find("event=bus.watchdog_cleared joint=knee_l id=3"), std::string::npos) << log;
  EXPECT_EQ(rig.bus->bus_stats().watchdog_trips, 12u);
}

TEST(DynamixelHal, NamesTheServoThatDoesNotAnswerAtConfigure) {
  EmulatorOptions emu;
  emu.ids[11] = 40;  // the right shoulder has another id than the configuration says
  Rig rig("missing", emu);
  EXPECT_FALSE(rig.component->configure());
  EXPECT_NE(rig.component->last_error().find("servo shoulder_r (id 12) does not answer a ping"), std::string::npos)
      << rig.component->last_error();
  // and a port that is not there
  DynamixelOptions cfg;
  cfg.port = "/nonexistent/tty";
  HardwareComponent none(std::make_unique<DynamixelHal>(elvina(), cfg));
  EXPECT_FALSE(none.configure());
  EXPECT_NE(none.last_error().find("/nonexistent/tty: No such file or directory"), std::string::npos) << none.last_error();
}

TEST(DynamixelHal, TheEmulatorGoneIsAnErrorNotACrash) {
  Rig rig("gone");
  ASSERT_TRUE(rig.component->configure() && rig.component->activate()) << rig.component->last_error();
  ASSERT_EQ(rig.ticks(5, stand()), Status::ok);
  rig.emulator->stop();
  Status s = Status::ok;
  for (int t = 0; t < 5 && s == Status::ok; ++t) s = rig.tick(stand());
  EXPECT_EQ(s, Status::error);
  EXPECT_FALSE(rig.component->recover());
}

}  // namespace
