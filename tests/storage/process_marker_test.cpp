#include "storage/process_marker.hpp"

#include <gtest/gtest.h>

#include <csignal>
#include <unistd.h>

#include "tests/common/child_guard.hpp"

namespace regait::storage {
namespace {

using namespace std::chrono_literals;

TEST(ProcessMarker, ThisProcessIsAliveWithItsMarker) {
  const auto marker = process_start_marker(::getpid());
  ASSERT_TRUE(marker.has_value());
  EXPECT_NE(marker->find('/'), std::string::npos);
  EXPECT_TRUE(process_may_be_alive(::getpid(), marker));
  EXPECT_TRUE(process_may_be_alive(::getpid(), std::nullopt));
}

TEST(ProcessMarker, AnotherStartTimeOrBootIsAnotherProcess) {
  const auto marker = *process_start_marker(::getpid());
  const auto slash = marker.find('/');
  EXPECT_FALSE(process_may_be_alive(::getpid(), marker.substr(0, slash) + "/1"));
  EXPECT_FALSE(process_may_be_alive(::getpid(), "00000000-0000-0000-0000-000000000000" + marker.substr(slash)));
}

TEST(ProcessMarker, DeadAndZombieChildrenAreDead) {
  // a child that waits forever: its guard kills it if an ASSERT below returns first
  test_support::ChildGuard guard([] {
    ::pause();
    return 0;
  });
  const pid_t child = guard.pid();
  const auto marker = process_start_marker(child);
  ASSERT_TRUE(marker.has_value());
  EXPECT_TRUE(process_may_be_alive(child, marker));
  guard.signal(SIGKILL);
  // Not reaped yet: a zombie, which will never write again.
  EXPECT_TRUE(test_support::wait_until([&] { return !process_may_be_alive(child, marker); }, 5s, 5ms));
  ASSERT_TRUE(guard.wait(10s));
  EXPECT_FALSE(process_may_be_alive(child, marker));
  EXPECT_FALSE(process_may_be_alive(0, std::nullopt));
}

}  // namespace
}  // namespace regait::storage
