#include <gtest/gtest.h>

#include "tests/hal/test_backends.hpp"

namespace {

using namespace regait::hal;
using hal_test::FailingBackend;

std::pair<HardwareComponent, FailingBackend*> component() {
  auto b = std::make_unique<FailingBackend>();
  FailingBackend* raw = b.get();
  return {HardwareComponent(std::move(b)), raw};
}

TEST(HardwareComponent, LifecycleInOrder) {
  auto [c, b] = component();
  Frame f;
  EXPECT_EQ(c.state(), State::unconfigured);
  EXPECT_EQ(c.read(f), Status::error) << "only ACTIVE reads";
  EXPECT_EQ(b->reads, 0u) << "the backend is not called outside ACTIVE";
  EXPECT_FALSE(c.activate()) << "activate needs INACTIVE";
  ASSERT_TRUE(c.configure());
  EXPECT_EQ(c.state(), State::inactive);
  EXPECT_EQ(c.write(Command{}), Status::error) << "only ACTIVE accepts commands";
  EXPECT_EQ(b->writes, 0u);
  ASSERT_TRUE(c.activate());
  EXPECT_EQ(c.state(), State::active);
  EXPECT_EQ(c.read(f), Status::ok);
  EXPECT_EQ(c.write(Command{}), Status::ok);
  EXPECT_FALSE(c.configure()) << "configure needs UNCONFIGURED";
  ASSERT_TRUE(c.deactivate());
  EXPECT_EQ(c.state(), State::inactive);
  EXPECT_EQ(c.write(Command{}), Status::error);
  EXPECT_EQ(b->writes, 1u);
}

TEST(HardwareComponent, ReadFailingOnTheNthCallGoesToErrorAndRecovers) {
  auto [c, b] = component();
  b->fail_read_from = 3;
  b->fail_read_until = 4;
  ASSERT_TRUE(c.configure() && c.activate());
  Frame f;
  EXPECT_EQ(c.read(f), Status::ok);
  EXPECT_EQ(c.read(f), Status::ok);
  EXPECT_EQ(c.read(f), Status::error);
  EXPECT_EQ(c.state(), State::error);
  EXPECT_EQ(c.write(Command{}), Status::error) << "no commands in ERROR";
  EXPECT_EQ(b->writes, 0u);
  EXPECT_FALSE(c.activate()) << "ERROR must be recovered first";
  ASSERT_TRUE(c.recover());
  EXPECT_EQ(b->errors, 1u);
  EXPECT_EQ(c.last_error(), "read returned error");
  EXPECT_EQ(c.state(), State::inactive);
  ASSERT_TRUE(c.activate());
  EXPECT_EQ(c.read(f), Status::ok);
}

TEST(HardwareComponent, WriteFailingGoesToError) {
  auto [c, b] = component();
  b->fail_write_from = 2;
  b->fail_write_until = 3;
  ASSERT_TRUE(c.configure() && c.activate());
  EXPECT_EQ(c.write(Command{}), Status::ok);
  EXPECT_EQ(c.write(Command{}), Status::error);
  EXPECT_EQ(c.state(), State::error);
}

TEST(HardwareComponent, FailingAndThrowingLifecycleCallsGoToError) {
  {
    auto [c, b] = component();
    b->fail_configure_calls = 2;
    EXPECT_FALSE(c.configure());
    EXPECT_EQ(c.state(), State::error);
    EXPECT_EQ(c.last_error(), "on_configure failed");
    EXPECT_FALSE(c.recover()) << "the second configure fails too";
    EXPECT_EQ(c.state(), State::error);
    EXPECT_TRUE(c.recover());
    EXPECT_EQ(c.state(), State::inactive);
  }
  {
    auto [c, b] = component();
    b->throw_on_activate = true;
    ASSERT_TRUE(c.configure());
    EXPECT_FALSE(c.activate());
    EXPECT_EQ(c.state(), State::error);
    EXPECT_EQ(c.last_error(), "on_activate threw: bus gone");
  }
}

// A calibration correction shifts what is sent and what is read, never outside the
// servo's range (the correction of a servo reaching command + units: daemon/offset_probe.hpp).
TEST(HardwareComponent, ACorrectionShiftsCommandsAndReadingsWithinTheServoRange) {
  auto [c, b] = component();
  c.set_correction(0, 40);
  c.set_correction(1, -40);
  c.set_correction(2, 3);
  c.set_correction(kJointCount, 5);  // no such joint: ignored
  EXPECT_EQ(c.correction(kJointCount), 0);
  EXPECT_EQ(c.corrections()[1], -40);
  ASSERT_TRUE(c.configure() && c.activate());
  Command cmd;
  cmd.targets.fill(128);
  cmd.targets[0] = 10;
  cmd.targets[1] = 250;
  Frame f;
  ASSERT_EQ(c.read(f), Status::ok);
  ASSERT_EQ(c.write(cmd), Status::ok);
  EXPECT_EQ(f.joints[0].position_units, 168);  // the backend reads 128
  EXPECT_EQ(f.joints[1].position_units, 88);
  EXPECT_EQ(f.joints[2].position_units, 131);
  EXPECT_EQ(f.joints[3].position_units, 128);
  ASSERT_EQ(b->written.size(), 1u);
  EXPECT_EQ(b->written[0].targets[0], 0) << "10 - 40, clamped";
  EXPECT_EQ(b->written[0].targets[1], 255) << "250 + 40, clamped";
  EXPECT_EQ(b->written[0].targets[2], 125);
  EXPECT_EQ(b->written[0].targets[3], 128);
  c.set_correction(2, 0);
  ASSERT_EQ(c.write(cmd), Status::ok);
  EXPECT_EQ(b->written[1].targets[2], 128) << "taken back";
}

}  // namespace
