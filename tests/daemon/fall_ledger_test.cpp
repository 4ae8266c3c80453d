// The fall ledger (daemon/fall_ledger.hpp): falls in a thermal shutdown are the heat's,
// the others the gait's, each counted once and where it was seen.
#include <gtest/gtest.h>

#include "daemon/fall_ledger.hpp"

namespace {

using regait::daemon::FallLedger;

TEST(FallLedger, AFallWhileAServoReportsItsShutdownIsTheHeats) {
  FallLedger ledger(60);
  ledger.observe(0, 100, false);
  ledger.observe(1, 200, true);
  EXPECT_EQ(ledger.seen(), 1u);
  EXPECT_EQ(ledger.heat_falls(), 1u);
  EXPECT_EQ(ledger.gait_falls(), 0u);
  EXPECT_FALSE(ledger.undecided());
}

TEST(FallLedger, AFallTheReportFollowsWithinTheGraceIsTheHeats) {
  FallLedger ledger(60);
  ledger.observe(1, 200, false);
  EXPECT_TRUE(ledger.undecided());
  EXPECT_EQ(ledger.gait_falls_since(0), 0) << "not counted while undecided";
  ledger.observe(1, 250, true);
  EXPECT_EQ(ledger.heat_falls(), 1u);
  EXPECT_EQ(ledger.gait_falls(), 0u);
}

TEST(FallLedger, AFallNoReportFollowsIsTheGaitsAndCountedWhereItWasSeen) {
  FallLedger ledger(60);
  ledger.observe(1, 200, false);
  ledger.observe(1, 259, false);
  EXPECT_TRUE(ledger.undecided());
  ledger.observe(1, 260, false);
  EXPECT_FALSE(ledger.undecided());
  EXPECT_EQ(ledger.gait_falls(), 1u);
  EXPECT_EQ(ledger.gait_falls_since(200), 1);
  EXPECT_EQ(ledger.gait_falls_since(201), 0) << "seen at tick 200, before a record that starts at 201";
  // a shutdown reported later does not take it back
  ledger.observe(1, 300, true);
  EXPECT_EQ(ledger.heat_falls(), 0u);
  EXPECT_EQ(ledger.gait_falls(), 1u);
}

TEST(FallLedger, SeveralFallsInOnePollAreCountedEach) {
  FallLedger ledger(0);  // no grace: decided at once
  ledger.observe(2, 100, false);
  ledger.observe(5, 400, true);
  ledger.observe(6, 500, false);
  EXPECT_EQ(ledger.seen(), 6u);
  EXPECT_EQ(ledger.gait_falls(), 3u);
  EXPECT_EQ(ledger.heat_falls(), 3u);
  EXPECT_EQ(ledger.gait_falls_since(101), 1);
  EXPECT_EQ(ledger.gait_falls_since(0), 3);
}

TEST(FallLedger, KeepsCountingPastTheTicksItKeeps) {
  FallLedger ledger(0);
  for (std::uint64_t f = 1; f <= 3000; ++f) ledger.observe(f, f * 10, false);
  EXPECT_EQ(ledger.gait_falls(), 3000u);
  EXPECT_EQ(ledger.gait_falls_since(29'991), 1);
}

}  // namespace
