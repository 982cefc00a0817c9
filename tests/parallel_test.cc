#include "base/parallel.h"

#include <atomic>
#include <stdexcept>
#include <vector>

#include <gtest/gtest.h>

namespace colmap_lidar {
namespace {

TEST(ParallelFor, RunsEveryIndexExactlyOnce) {
  for (const int threads : {0, 1, 2, 7}) {
    std::vector<std::atomic<int>> runs(1000);
    ParallelFor(runs.size(), threads, [&](size_t i) { ++runs[i]; });
    for (size_t i = 0; i < runs.size(); ++i) ASSERT_EQ(runs[i].load(), 1) << i;
  }
  ParallelFor(0, 2, [](size_t) { FAIL() << "no index to run"; });
}

TEST(ParallelFor, RethrowsTheFirstErrorAndStops) {
  std::atomic<int> ran{0};
  EXPECT_THROW(ParallelFor(100000, 2,
                           [&](size_t i) {
                             ++ran;
                             if (i == 10) throw std::runtime_error("station 10 failed");
                           }),
               std::runtime_error);
  EXPECT_LT(ran.load(), 100000);
}

}  // namespace
}  // namespace colmap_lidar
