#include "storage/fault_key.hpp"

#include <gtest/gtest.h>

#include <algorithm>

#include "storage/error.hpp"

namespace regait::storage {
namespace {

TEST(FaultKey, ParsesTheCanonicalForm) {
  const auto entries = parse_fault_key("knee_l:locked@120;ankle_r:weak@0.4;imu:sensor_dead;hip_l:offset@-3,2.5");
  ASSERT_EQ(entries.size(), 4u);
  EXPECT_EQ(entries[0].target, "knee_l");
  EXPECT_EQ(entries[0].kind, "locked");
  EXPECT_EQ(entries[0].params, std::vector<double>{120});
  EXPECT_EQ(entries[1].params, std::vector<double>{0.4});
  EXPECT_EQ(entries[2].kind, "sensor_dead");
  EXPECT_TRUE(entries[2].params.empty());
  EXPECT_EQ(entries[3].params, (std::vector<double>{-3, 2.5}));
  EXPECT_TRUE(parse_fault_key("").empty());  // intact body
}

TEST(FaultKey, RefusesMalformedStringsNamingTheEntry) {
  for (const char* bad : {"knee_l", "knee_l:", ":locked", "knee_l:locked@", "knee_l:locked@x",
                          "knee_l:locked@1,", "a:b;", ";a:b", "kn ee:locked", "a:b@nan", "a:b@1e999"}) {
    try {
      parse_fault_key(bad);
      ADD_FAILURE() << bad << " was accepted";
    } catch (const StorageError& e) {
      EXPECT_EQ(e.kind(), StorageError::Kind::invalid_input);
      EXPECT_NE(std::string(e.what()).find(std::string("'") + bad + "'"), std::string::npos) << e.what();
    }
  }
}

ConditionSimilarity similarity(const std::string& wanted, const std::string& candidate) {
  return compare_fault_keys(wanted, parse_fault_key(wanted), candidate, parse_fault_key(candidate));
}

TEST(FaultKey, RankingExactThenSameJointsThenOverlapThenKindsThenFewestExtras) {
  const std::string wanted = "knee_l:locked@120;ankle_r:weak@0.4";
  // Worst first.
  std::vector<std::string> candidates = {
      "hip_l:limp",                          // nothing shared, one extra
      "",                                    // intact: nothing shared, no extra
      "knee_l:limp",                         // one joint shared, kind differs
      "knee_l:locked@120;hip_r:limp",        // one joint, same kind, one extra
      "knee_l:locked@100",                   // one joint, same kind, no extra
      "ankle_r:limp;knee_l:limp",            // same joints, no kinds
      "ankle_r:weak@0.5;knee_l:locked@120",  // same joints, same kinds, close params
      "ankle_r:weak@0.4;knee_l:locked@120",  // same joints, same kinds, same params
      "knee_l:locked@120;ankle_r:weak@0.4",  // exact
  };
  std::vector<std::string> shuffled(candidates.rbegin(), candidates.rend());
  std::rotate(shuffled.begin(), shuffled.begin() + 4, shuffled.end());
  std::stable_sort(shuffled.begin(), shuffled.end(), [&](const auto& a, const auto& b) {
    return nearer(similarity(wanted, a), similarity(wanted, b));
  });
  const std::vector<std::string> expected(candidates.rbegin(), candidates.rend());
  EXPECT_EQ(shuffled, expected);

  const auto exact = similarity(wanted, wanted);
  EXPECT_TRUE(exact.exact);
  EXPECT_EQ(exact.shared_targets, 2);
  EXPECT_EQ(exact.shared_kinds, 2);
  EXPECT_EQ(exact.extra_faults, 0);
  EXPECT_DOUBLE_EQ(exact.param_distance, 0.0);
}

TEST(FaultKey, IntactWantedPrefersTheFewestFaults) {
  EXPECT_TRUE(nearer(similarity("", ""), similarity("", "a:limp")));
  EXPECT_TRUE(nearer(similarity("", "a:limp"), similarity("", "a:limp;b:limp")));
}

}  // namespace
}  // namespace regait::storage
