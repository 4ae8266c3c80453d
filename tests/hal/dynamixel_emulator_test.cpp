// The bus emulator over a real pseudo-terminal, spoken to by a plain Protocol 2.0
// client: what it answers is what the e-Manual says an XL430-W250 answers.
#include "hal/dynamixel/emulator.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>

#include "dynamixel_test_util.hpp"

namespace {

using namespace dxl_test;
using namespace regait::hal::dynamixel::xl430;

EmulatorOptions options(const std::string& name) {
  EmulatorOptions o;
  o.link = (std::filesystem::temp_directory_path() / ("regait-emu-" + name + "-" + std::to_string(::getpid()))).string();
  return o;
}

TEST(BusEmulator, LinksItsPtyAndAnswersPingsAsXl430s) {
  Emulator emu(elvina(), options("ping"));
  emu.start();
  const std::string link = options("ping").link;
  ASSERT_TRUE(std::filesystem::is_symlink(link));
  EXPECT_EQ(std::filesystem::read_symlink(link).string(), emu.slave_path());
  Client c(link);
  const Reply r = c.one(ping(3));
  ASSERT_EQ(r.result, ParseResult::ok);
  EXPECT_EQ(r.id, 3);
  EXPECT_EQ(r.error, 0);
  ASSERT_EQ(r.params.size(), 3u);
  EXPECT_EQ(get16(r.params, 0), kModelNumber);
  EXPECT_EQ(c.one(ping(13), 50).result, ParseResult::incomplete) << "no servo 13: no answer";
  emu.stop();
  EXPECT_FALSE(std::filesystem::exists(std::filesystem::symlink_status(link))) << "the link goes with it";
}

TEST(BusEmulator, BroadcastPingIsAnsweredByEveryServoInIdOrderAfterItsReturnDelay) {
  EmulatorOptions o = options("broadcast");
  o.ids = {12, 11, 10, 9, 8, 7, 6, 5, 4, 3, 2, 1};  // joint order is not id order
  Emulator emu(elvina(), o);
  emu.start();
  Client c(o.link);
  const auto t0 = std::chrono::steady_clock::now();
  const auto replies = c.transact(ping(kBroadcastId), 12, 200);
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_EQ(replies.size(), 12u);
  for (int k = 0; k < 12; ++k) EXPECT_EQ(replies[k].id, k + 1);
  // factory return delay 500 µs + 14 bytes at 1 Mbps, twelve times: about 7.7 ms on the wire
  EXPECT_GT(ms, 7.0);
  // with return delay 0 (register 9 written with torque off) the same takes about 1.7 ms
  for (int id = 1; id <= 12; ++id) ASSERT_EQ(c.one(write(id, kAddrReturnDelay, {0})).error, 0);
  // A loaded machine only adds time: the fastest of a few tries shows what the emulator waits.
  double fast_ms = 1e9;
  for (int attempt = 0; attempt < 8 && fast_ms >= ms - 3.0; ++attempt) {
    const auto t1 = std::chrono::steady_clock::now();
    ASSERT_EQ(c.transact(ping(kBroadcastId), 12, 200).size(), 12u);
    fast_ms = std::min(fast_ms, std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t1).count());
  }
  EXPECT_LT(fast_ms, ms - 3.0);
}

TEST(BusEmulator, ReadsTheControlTableAndReportsThePresentPosition) {
  Emulator emu(elvina(), options("read"));
  emu.start();
  Client c(options("read").link);
  const Reply model = c.one(read(1, kAddrModelNumber, 2));
  ASSERT_EQ(model.result, ParseResult::ok);
  EXPECT_EQ(get16(model.params, 0), 1060);
  const Reply shutdown = c.one(read(1, kAddrShutdown, 1));
  EXPECT_EQ(shutdown.params.at(0), kDefaultShutdown);
  // the knee's start pose: 96 units, neutral 64, 0.01232 rad/unit -> +0.394 rad -> 2048 + 257
  const int knee = elvina()->joint_index("knee_l");
  const Reply p = c.one(read(knee + 1, kAddrPresentPosition, 4));
  ASSERT_EQ(p.result, ParseResult::ok);
  EXPECT_NEAR(static_cast<double>(get32(p.params, 0)), 2048 + 32 * 0.01232 * 4096 / (2 * 3.14159265), 3);
  // a read past the table: Access Error
  EXPECT_EQ(c.one(read(1, 240, 20)).error, static_cast<int>(StatusError::access_error));
}

TEST(BusEmulator, RefusesWritesAsTheControlTableSays) {
  Emulator emu(elvina(), options("access"));
  emu.start();
  Client c(options("access").link);
  const auto error = [&](const Bytes& packet) { return static_cast<StatusError>(c.one(packet).error & 0x7F); };
  EXPECT_EQ(error(write(1, kAddrModelNumber, {1, 2})), StatusError::access_error) << "read-only";
  EXPECT_EQ(error(write(1, 14, {1})), StatusError::access_error) << "no item at 14";
  EXPECT_EQ(error(write(1, kAddrGoalPosition, {0, 8})), StatusError::data_length_error) << "half an item";
  EXPECT_EQ(error(write(1, kAddrTorqueEnable, {2})), StatusError::data_range_error);
  EXPECT_EQ(error(write32(1, kAddrMinPosition, 1000)), StatusError::none) << "EEPROM with torque off";
  EXPECT_EQ(error(write32(1, kAddrGoalPosition, 900)), StatusError::data_limit_error) << "below Min Position";
  EXPECT_EQ(error(write(1, kAddrTorqueEnable, {1})), StatusError::none);
  EXPECT_EQ(error(write32(1, kAddrMaxPosition, 3000)), StatusError::access_error) << "EEPROM locked with torque on";
  EXPECT_EQ(error(write32(1, kAddrGoalPosition, 2000)), StatusError::none);
  // an instruction it does not know
  EXPECT_EQ(error(built([](auto o) {
              PacketWriter w(o);
              w.begin(1, 0x7E);
              return w.finish();
            })),
            StatusError::instruction_error);
}

TEST(BusEmulator, AnswersABadCrcWithACrcErrorAndStuffsWhatItSends) {
  Emulator emu(elvina(), options("crc"));
  emu.start();
  Client c(options("crc").link);
  Bytes bad = read(2, kAddrPresentPosition, 4);
  bad.back() ^= 0xFF;
  const Reply r = c.one(bad);
  ASSERT_EQ(r.result, ParseResult::ok);
  EXPECT_EQ(r.id, 2);
  EXPECT_EQ(r.error & 0x7F, static_cast<int>(StatusError::crc_error));
  // Homing Offset -131073 is FF FF FD FF: the reply to its read carries a stuffed FD
  ASSERT_EQ(c.one(write32(2, kAddrHomingOffset, 0xFFFDFFFF)).error, 0);
  c.port.flush_input();
  c.send(read(2, kAddrHomingOffset, 4));
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  std::array<std::uint8_t, 64> raw{};
  const long n = c.port.read_some(raw, monotonic_ns() + 50'000'000);
  ASSERT_EQ(n, static_cast<long>(status_size(4) + 1)) << "one stuffed byte";
  const Bytes expected_params = {0x55, 0x00, 0xFF, 0xFF, 0xFD, 0xFD, 0xFF};
  EXPECT_EQ(Bytes(raw.begin() + 7, raw.begin() + 14), expected_params);
  EXPECT_EQ(get32(c.one(read(2, kAddrHomingOffset, 4)).params, 0), 0xFFFDFFFFu);
}

TEST(BusEmulator, IndirectAddressesReadScatteredItemsInOneBlock) {
  Emulator emu(elvina(), options("indirect"));
  emu.start();
  Client c(options("indirect").link);
  // Indirect Data 1..3 -> Present Temperature, Model Number's low byte is EEPROM: refused
  Bytes addresses(6);
  put16(addresses, 0, kAddrPresentTemperature);
  put16(addresses, 2, kAddrPresentInputVoltage);
  put16(addresses, 4, kAddrPresentInputVoltage + 1);
  ASSERT_EQ(c.one(write(1, kAddrIndirectAddress1, addresses)).error, 0);
  const Reply block = c.one(read(1, kAddrIndirectData1, 3));
  ASSERT_EQ(block.params.size(), 3u);
  EXPECT_NEAR(block.params[0], 25, 2);
  EXPECT_EQ(get16(block.params, 1), 111);
  EXPECT_EQ(c.one(write(1, kAddrIndirectAddress1, {10, 0})).error & 0x7F, static_cast<int>(StatusError::data_range_error))
      << "an EEPROM address";
  // writable through: Indirect Data 1 -> LED
  ASSERT_EQ(c.one(write(1, kAddrIndirectAddress1, {kAddrLed, 0})).error, 0);
  ASSERT_EQ(c.one(write(1, kAddrIndirectData1, {1})).error, 0);
  EXPECT_EQ(c.one(read(1, kAddrLed, 1)).params, Bytes{1});
  // locked while the torque is on, and back to the defaults after a reboot
  ASSERT_EQ(c.one(write(1, kAddrTorqueEnable, {1})).error, 0);
  EXPECT_EQ(c.one(write(1, kAddrIndirectAddress1, {kAddrLed, 0})).error & 0x7F, static_cast<int>(StatusError::access_error));
  c.one(built([](auto out) { return build_reboot(out, 1); }));
  std::this_thread::sleep_for(std::chrono::milliseconds(150));
  EXPECT_EQ(get16(c.one(read(1, kAddrIndirectAddress1, 2)).params, 0), kAddrIndirectData1);
}

TEST(BusEmulator, HonoursStatusReturnLevelAndBroadcasts) {
  Emulator emu(elvina(), options("srl"));
  emu.start();
  Client c(options("srl").link);
  c.transact(write(4, kAddrStatusReturnLevel, {1}), 1, 20);
  EXPECT_EQ(c.one(write(4, kAddrLed, {1}), 50).result, ParseResult::incomplete) << "level 1: no status for a write";
  EXPECT_EQ(c.one(read(4, kAddrLed, 1)).params, Bytes{1}) << "level 1: reads answered";
  ASSERT_EQ(c.transact(write(4, kAddrStatusReturnLevel, {0}), 1, 20).size(), 0u);
  EXPECT_EQ(c.one(read(4, kAddrLed, 1), 50).result, ParseResult::incomplete) << "level 0: no status for a read";
  EXPECT_EQ(c.one(ping(4)).result, ParseResult::ok) << "a ping always";
  // broadcast write: executed by all, answered by none
  EXPECT_EQ(c.transact(write(kBroadcastId, kAddrLed, {1}), 1, 20).size(), 0u);
  EXPECT_EQ(c.one(read(7, kAddrLed, 1)).params, Bytes{1});
}

TEST(BusEmulator, SyncAndBulkReadAnswerInTheOrderAsked) {
  Emulator emu(elvina(), options("sync"));
  emu.start();
  Client c(options("sync").link);
  const Bytes ids = {9, 2, 5};
  const auto replies = c.transact(built([&](auto o) { return build_sync_read(o, kAddrPresentPosition, 4, ids); }), 3);
  ASSERT_EQ(replies.size(), 3u);
  EXPECT_EQ(replies[0].id, 9);
  EXPECT_EQ(replies[1].id, 2);
  EXPECT_EQ(replies[2].id, 5);
  for (const auto& r : replies) EXPECT_EQ(r.params.size(), 4u);
  const BulkReadEntry entries[] = {{3, kAddrPresentInputVoltage, 2}, {1, kAddrPresentTemperature, 1}};
  const auto bulk = c.transact(built([&](auto o) { return build_bulk_read(o, entries); }), 2);
  ASSERT_EQ(bulk.size(), 2u);
  EXPECT_EQ(bulk[0].id, 3);
  EXPECT_EQ(get16(bulk[0].params, 0), 111) << "11.1 V";
  EXPECT_EQ(bulk[1].id, 1);
  EXPECT_NEAR(bulk[1].params.at(0), 25, 2) << "ambient";
}

TEST(BusEmulator, HoldsTheRobotUntilEveryServoHasTorqueThenFollowsGoals) {
  Emulator emu(elvina(), options("goals"));
  emu.start();
  Client c(options("goals").link);
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  EXPECT_FALSE(emu.truth().body_started);
  EXPECT_EQ(c.transact(write(kBroadcastId, kAddrTorqueEnable, {1}), 1, 20).size(), 0u);
  ASSERT_TRUE(wait_until([&] { return emu.truth().body_started; }, 5.0));
  // swing the left shoulder by 40 units (about 320 ticks) and watch it get there
  const int shoulder = elvina()->joint_index("shoulder_l");
  const std::uint32_t start = get32(c.one(read(shoulder + 1, kAddrPresentPosition, 4)).params, 0);
  ASSERT_EQ(c.one(write32(shoulder + 1, kAddrGoalPosition, start + 320)).error, 0);
  EXPECT_TRUE(wait_until([&] {
    const Reply r = c.one(read(shoulder + 1, kAddrPresentPosition, 4));
    return r.result == ParseResult::ok && std::abs(static_cast<int>(get32(r.params, 0)) - static_cast<int>(start + 320)) < 30;
  }, 10.0));
  EXPECT_GT(emu.truth().physics_ticks, 10u);
}

TEST(BusEmulator, BusWatchdogHoldsAndRefusesGoalsUntilCleared) {
  Emulator emu(elvina(), options("watchdog"));
  emu.start();
  Client c(options("watchdog").link);
  c.transact(write(kBroadcastId, kAddrTorqueEnable, {1}), 1, 10);
  ASSERT_EQ(c.one(write(5, kAddrBusWatchdog, {1})).error, 0);  // 20 ms
  // tripped 20 ms after the last packet, when the emulator's bus thread next looks: reads -1
  EXPECT_TRUE(wait_until([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(40));
    return c.one(read(5, kAddrBusWatchdog, 1)).params == Bytes{0xFF};
  }, 5.0)) << "tripped: reads -1";
  EXPECT_EQ(c.one(write32(5, kAddrGoalPosition, 2048)).error & 0x7F, static_cast<int>(StatusError::data_range_error));
  EXPECT_EQ(c.one(write(5, kAddrBusWatchdog, {0})).error, 0);
  EXPECT_EQ(c.one(write32(5, kAddrGoalPosition, 2048)).error, 0) << "cleared";
}

TEST(BusEmulator, AnOverloadShutsTheServoDownUntilARebootRestoresIt) {
  EmulatorOptions o = options("overload");
  o.boot_s = 1.0;  // long enough that a late bus thread still finds it booting
  Emulator emu(elvina(), o);
  emu.start();
  Client c(o.link);
  c.transact(write(kBroadcastId, kAddrTorqueEnable, {1}), 1, 10);
  EXPECT_EQ(emu.command("overload knee_l"), "knee_l overload (shutdown until reboot)");
  const int id = elvina()->joint_index("knee_l") + 1;
  ASSERT_TRUE(wait_until([&] { return c.one(read(id, kAddrTorqueEnable, 1)).params == Bytes{0}; }, 5.0));
  const Reply status = c.one(read(id, kAddrHardwareErrorStatus, 1));
  EXPECT_TRUE(status.error & kAlertBit) << "the Alert bit in every status";
  EXPECT_EQ(status.params, Bytes{kErrorOverload});
  EXPECT_EQ(c.one(write(id, kAddrTorqueEnable, {1})).error & 0x7F, static_cast<int>(StatusError::result_fail))
      << "only a reboot gives the torque back";
  const Reply reboot = c.one(built([&](auto out) { return build_reboot(out, static_cast<std::uint8_t>(id)); }));
  EXPECT_EQ(reboot.result, ParseResult::ok) << "the status comes before the reboot";
  EXPECT_EQ(c.one(ping(id), 20).result, ParseResult::incomplete) << "booting: off the bus";
  std::this_thread::sleep_for(std::chrono::milliseconds(1100));
  const Reply after = c.one(read(id, kAddrHardwareErrorStatus, 1));
  ASSERT_EQ(after.result, ParseResult::ok);
  EXPECT_EQ(after.error, 0);
  EXPECT_EQ(after.params, Bytes{0});
  EXPECT_EQ(c.one(write(id, kAddrTorqueEnable, {1})).error, 0);
  EXPECT_EQ(emu.truth().servos[id - 1].reboots, 1u);
}

TEST(BusEmulator, DropsCorruptsAndFallsSilentOnCommand) {
  Emulator emu(elvina(), options("faults"));
  emu.start();
  Client c(options("faults").link);
  emu.command("drop 1 id:6");
  EXPECT_EQ(c.one(ping(6), 20).result, ParseResult::incomplete);
  EXPECT_EQ(c.one(ping(7)).result, ParseResult::ok) << "only servo 6";
  emu.command("drop 0 all");
  emu.command("corrupt 1 6");
  EXPECT_EQ(c.one(ping(6)).result, ParseResult::bad_crc);
  emu.command("bus-ok");
  EXPECT_EQ(c.one(ping(6)).result, ParseResult::ok);
  emu.command("silence hip_pitch_l");
  const int id = elvina()->joint_index("hip_pitch_l") + 1;
  EXPECT_EQ(c.one(ping(id), 20).result, ParseResult::incomplete);
  EXPECT_TRUE(emu.truth().servos[id - 1].silent);
  emu.command("answer hip_pitch_l");
  EXPECT_EQ(c.one(ping(id)).result, ParseResult::ok);
  EXPECT_THROW(emu.command("drop 2"), std::invalid_argument);
  EXPECT_THROW(emu.command("silence nobody"), std::invalid_argument);
  EXPECT_THROW(emu.command("fly"), std::invalid_argument);
  EXPECT_THROW(emu.command("fault knee_l:sideways"), regait::models::FaultError);
  const auto t = emu.truth();
  EXPECT_GE(t.dropped, 1u);
  EXPECT_GE(t.corrupted, 1u);
}

TEST(BusEmulator, ALineAtAnotherBaudRateCarriesNothingTheServosUnderstand) {
  Emulator emu(elvina(), options("baud"));
  emu.start();
  Client slow(options("baud").link, 57600);
  EXPECT_EQ(slow.one(ping(1), 30).result, ParseResult::incomplete);
  // the emulator's bus thread counts them when it reads them: wait for it
  EXPECT_TRUE(wait_until([&] { return emu.truth().baud_mismatch_bytes > 0; }, 2.0));
  Client fast(options("baud").link, 1000000);
  EXPECT_EQ(fast.one(ping(1)).result, ParseResult::ok);
}

TEST(BusEmulator, RefusesToReplaceAFileThatIsNotALink) {
  EmulatorOptions o = options("file");
  { std::ofstream(o.link) << "mine"; }
  Emulator emu(elvina(), o);
  EXPECT_THROW(emu.start(), std::runtime_error);
  EXPECT_TRUE(std::filesystem::is_regular_file(o.link));
  std::filesystem::remove(o.link);
}

}  // namespace
