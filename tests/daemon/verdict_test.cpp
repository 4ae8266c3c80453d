// The detector's hysteresis: confirm judgements in a row to diagnose, clear in a row to
// clear, a single miss or hit resetting the other count.
#include "daemon/verdict.hpp"

#include <gtest/gtest.h>

namespace {

using regait::daemon::Verdict;
using Change = Verdict::Change;

TEST(Verdict, DiagnosesAfterConfirmInARowAndClearsAfterClearInARow) {
  Verdict v;
  EXPECT_EQ(v.update(true, 4, 3, 2), Change::none);
  EXPECT_EQ(v.update(false, 4, 3, 2), Change::none) << "a miss starts the count again";
  EXPECT_EQ(v.update(true, 4, 3, 2), Change::none);
  EXPECT_TRUE(v.pending());
  EXPECT_EQ(v.update(true, 4, 3, 2), Change::none);
  EXPECT_TRUE(v.would_diagnose(3));
  EXPECT_EQ(v.update(true, 7, 3, 2), Change::diagnosed);
  EXPECT_EQ(v.target, 7) << "the target of the judgement that diagnosed";
  EXPECT_FALSE(v.would_diagnose(3)) << "diagnosed already";
  EXPECT_EQ(v.update(true, 7, 3, 2), Change::none) << "diagnosed once";

  EXPECT_EQ(v.update(false, 7, 3, 2), Change::none);
  EXPECT_EQ(v.update(true, 7, 3, 2), Change::none) << "a hit while clearing starts it again";
  EXPECT_EQ(v.update(false, 7, 3, 2), Change::none);
  EXPECT_EQ(v.update(false, 7, 3, 2), Change::cleared);
  EXPECT_FALSE(v.diagnosed);
  EXPECT_FALSE(v.pending());
  EXPECT_EQ(v.update(false, 7, 3, 2), Change::none) << "cleared once";
}

TEST(Verdict, ConfidenceIsAHalfAtTheThresholdAndBelowOneBeyond) {
  using regait::daemon::confidence_of;
  EXPECT_DOUBLE_EQ(confidence_of(4, 4), 0.5);
  EXPECT_DOUBLE_EQ(confidence_of(1, 4), 0.5) << "never below a half: a candidate is past its threshold";
  EXPECT_DOUBLE_EQ(confidence_of(8, 4), 0.75);
  EXPECT_DOUBLE_EQ(confidence_of(1e9, 4), 0.99);
  EXPECT_DOUBLE_EQ(confidence_of(3, 0), 0.9);
}

}  // namespace
