#include "storage/process_marker.hpp"

#include <gtest/gtest.h>

#include <csignal>
#include <sys/wait.h>
#include <unistd.h>

namespace regait::storage {
namespace {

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
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    ::pause();
    ::_exit(0);
  }
  const auto marker = process_start_marker(child);
  ASSERT_TRUE(marker.has_value());
  EXPECT_TRUE(process_may_be_alive(child, marker));
  ::kill(child, SIGKILL);
  // Not reaped yet: a zombie, which will never write again.
  for (int i = 0; i < 200 && process_may_be_alive(child, marker); ++i) ::usleep(5000);
  EXPECT_FALSE(process_may_be_alive(child, marker));
  int status = 0;
  ::waitpid(child, &status, 0);
  EXPECT_FALSE(process_may_be_alive(child, marker));
  EXPECT_FALSE(process_may_be_alive(0, std::nullopt));
}

}  // namespace
}  // namespace regait::storage
