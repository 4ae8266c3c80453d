#include "daemon/bounded_cache.hpp"

#include <gtest/gtest.h>

namespace {

using regait::daemon::BoundedCache;

TEST(BoundedCache, HoldsAtMostItsCapacityDroppingTheLeastRecentlyUsed) {
  BoundedCache<int> cache(3);
  cache.put("a", 1);
  cache.put("b", 2);
  cache.put("c", 3);
  ASSERT_EQ(cache.find("a"), 1);  // a is now the most recently used
  cache.put("d", 4);              // drops b
  EXPECT_EQ(cache.size(), 3u);
  EXPECT_FALSE(cache.find("b"));
  EXPECT_EQ(cache.find("a"), 1);
  EXPECT_EQ(cache.find("c"), 3);
  EXPECT_EQ(cache.find("d"), 4);
  cache.put("c", 30);  // an update keeps the size
  EXPECT_EQ(cache.size(), 3u);
  EXPECT_EQ(cache.find("c"), 30);
  for (int i = 0; i < 1000; ++i) cache.put(std::to_string(i), i);
  EXPECT_EQ(cache.size(), 3u);
  EXPECT_EQ(cache.find("999"), 999);
  EXPECT_THROW(BoundedCache<int>(0), std::invalid_argument);
}

}  // namespace
