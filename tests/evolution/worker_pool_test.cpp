#include "evolution/worker_pool.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <stdexcept>
#include <string>

namespace regait::evolution {
namespace {

TEST(WorkerPool, RunsEveryItemExactlyOnceOverManyBatches) {
  for (int threads : {1, 2, 3, 5}) {
    WorkerPool pool(threads);
    EXPECT_EQ(pool.threads(), threads);
    for (std::size_t count : {0u, 1u, 2u, 7u, 64u}) {
      for (int batch = 0; batch < 20; ++batch) {
        std::vector<std::atomic<int>> runs(count);
        pool.run(count, [&](std::size_t i) { runs[i].fetch_add(1); });
        for (const std::atomic<int>& run : runs) ASSERT_EQ(run.load(), 1);
      }
    }
  }
}

TEST(WorkerPool, RethrowsTheLowestFailedItemAfterRunningAll) {
  for (int threads : {1, 2, 4}) {
    WorkerPool pool(threads);
    std::atomic<int> ran{0};
    try {
      pool.run(16, [&](std::size_t i) {
        ran.fetch_add(1);
        if (i == 5 || i == 11) throw std::runtime_error("item " + std::to_string(i));
      });
      FAIL() << "no exception";
    } catch (const std::runtime_error& error) {
      EXPECT_STREQ(error.what(), "item 5");
    }
    EXPECT_EQ(ran.load(), 16);
    std::atomic<int> after{0};
    pool.run(8, [&](std::size_t) { after.fetch_add(1); });  // still usable
    EXPECT_EQ(after.load(), 8);
  }
}

TEST(WorkerPool, RejectsZeroThreads) { EXPECT_THROW(WorkerPool(0), std::invalid_argument); }

}  // namespace
}  // namespace regait::evolution
