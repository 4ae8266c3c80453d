// The guard every test's child process goes through (tests/common/child_guard.hpp): what
// it promises, on real processes.
#include "tests/common/child_guard.hpp"

#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>

namespace {

using namespace std::chrono_literals;
using test_support::ChildGuard;
using test_support::Output;
namespace fs = std::filesystem;

fs::path scratch(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("regait-guard-" + name + "-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

// Gone: no such process, or a zombie (reaped by whoever adopted it).
bool gone(pid_t pid) {
  std::ifstream stat("/proc/" + std::to_string(pid) + "/stat");
  std::string text;
  if (!std::getline(stat, text)) return true;
  const auto close = text.rfind(')');
  return close != std::string::npos && close + 2 < text.size() && text[close + 2] == 'Z';
}

TEST(ChildGuard, ItsDestructorKillsTheChildsWholeProcessGroup) {
  pid_t shell = 0, grandchild = 0;
  {
    // a shell that leaves a grandchild behind, as a daemon leaves an evolution child
    ChildGuard child({{"/bin/sh", "-c", "sleep 300 & echo $!; wait"}});
    shell = child.pid();
    const auto line = child.read_line(10s);
    ASSERT_TRUE(line) << "the shell said nothing";
    grandchild = std::stoi(*line);
    EXPECT_FALSE(gone(grandchild));
    EXPECT_EQ(::getpgid(grandchild), shell) << "the child leads its own process group";
  }  // as on an ASSERT that returns: the destructor
  EXPECT_TRUE(gone(shell));
  EXPECT_TRUE(test_support::wait_until([&] { return gone(grandchild); }, 5s)) << "the grandchild survived";
}

TEST(ChildGuard, TheChildDiesWithTheTestProcess) {
  // a process that starts a guarded child and is then killed (as ctest kills a test at its
  // TIMEOUT: no destructor runs) takes its child with it (PR_SET_PDEATHSIG)
  const fs::path dir = scratch("pdeathsig");
  const fs::path pid_file = dir / "pid";
  ChildGuard test_process([&] {
    ChildGuard child({{"/bin/sleep", "300"}});
    std::ofstream(pid_file) << child.pid() << "\n";
    ::raise(SIGKILL);
    return 0;
  });
  ASSERT_TRUE(test_process.wait(10s)) << "the stand-in test process did not die";
  pid_t orphan = 0;
  std::ifstream(pid_file) >> orphan;
  ASSERT_GT(orphan, 0);
  EXPECT_TRUE(test_support::wait_until([&] { return gone(orphan); }, 5s)) << "the child outlived its test";
}

TEST(ChildGuard, TheChildNeverHoldsTheTestsOwnStreams) {
  const fs::path dir = scratch("streams");
  ChildGuard child({{"/bin/sh", "-c", "readlink /proc/$$/fd/0 /proc/$$/fd/1; readlink /proc/$$/fd/2 >&2"},
                    {},
                    Output::pipe(),
                    Output::file(dir / "err")});
  ASSERT_TRUE(child.wait(10s));
  EXPECT_EQ(child.out().substr(0, child.out().find('\n')), "/dev/null") << "stdin";
  EXPECT_EQ(child.out().find(fs::read_symlink("/proc/self/fd/1").string() + "\n"), std::string::npos)
      << "stdout is the guard's pipe: " << child.out();
  std::ifstream err(dir / "err");
  std::string err_target;
  std::getline(err, err_target);
  EXPECT_EQ(err_target, (dir / "err").string());
}

TEST(ChildGuard, EveryWaitHasADeadline) {
  ChildGuard silent({{"/bin/sleep", "300"}});
  auto start = test_support::Clock::now();
  EXPECT_FALSE(silent.read_line(300ms)) << "nothing to read";
  EXPECT_FALSE(silent.wait(300ms)) << "still running";
  EXPECT_LT(test_support::Clock::now() - start, 5s);
  const int status = silent.kill();
  EXPECT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL);

  start = test_support::Clock::now();
  const auto r = test_support::run_shell("sleep 300", 500ms);
  EXPECT_TRUE(r.timed_out);
  EXPECT_EQ(r.status, -1);
  EXPECT_NE(r.err.find("killed after"), std::string::npos) << r.err;
  EXPECT_LT(test_support::Clock::now() - start, 5s);
}

TEST(ChildGuard, AChildThatWritesMoreThanAPipeHoldsStillEnds) {
  // 4 MB on stdout, nobody calling read_line: wait() drains the pipe meanwhile
  const auto r = test_support::run_shell("head -c 4000000 /dev/zero; echo done >&2", 30s);
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(r.out.size(), 4000000u);
  EXPECT_EQ(r.err, "done\n");
}

TEST(ChildGuard, RunsABareForkAndReportsItsExitCode) {
  ChildGuard child([] { return 7; });
  const auto status = child.wait(10s);
  ASSERT_TRUE(status);
  EXPECT_EQ(test_support::exit_code(*status), 7);
  EXPECT_EQ(test_support::run_shell("exit 3", 10s).status, 3);
  EXPECT_EQ(test_support::run({{"/nonexistent/program"}}, 10s).status, 127) << "exec failed in the child";
}

TEST(Deadline, WaitUntilWithinGivesUpOnTheSystemsOwnClock) {
  int ticks = 0;
  const auto start = test_support::Clock::now();
  EXPECT_FALSE(test_support::wait_until_within([] { return false; }, [&] { return ++ticks; }, 10, 30s, 1ms));
  EXPECT_LT(test_support::Clock::now() - start, 5s) << "gave up at 10 ticks, not at the wall backstop";
  EXPECT_TRUE(test_support::wait_until_within([&] { return ticks > 12; }, [&] { return ++ticks; }, 100, 30s, 1ms));
}

}  // namespace
