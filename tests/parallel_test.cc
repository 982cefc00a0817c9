#include "base/parallel.h"

#include <atomic>
#include <chrono>
#include <mutex>
#include <set>
#include <string>
#include <system_error>
#include <thread>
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
  // The other indices take 50 us each (a second in all), so that the error
  // is seen long before they could all run.
  std::atomic<int> ran{0};
  EXPECT_THROW(ParallelFor(20000, 2,
                           [&](size_t i) {
                             ++ran;
                             if (i == 10) throw std::runtime_error("station 10 failed");
                             std::this_thread::sleep_for(std::chrono::microseconds(50));
                           }),
               std::runtime_error);
  EXPECT_LT(ran.load(), 20000);
}

TEST(ParallelFor, NeverMoreThreadsThanCores) {
  const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  EXPECT_EQ(EffectiveNumThreads(100000), cores);
  EXPECT_EQ(EffectiveNumThreads(-1), cores);
  EXPECT_EQ(EffectiveNumThreads(0), cores);
  EXPECT_EQ(EffectiveNumThreads(1), 1);
  // Each index records its thread: no more distinct ones than cores.
  std::mutex mutex;
  std::set<std::thread::id> ids;
  ParallelFor(200, 100000, [&](size_t) {
    std::this_thread::sleep_for(std::chrono::microseconds(200));
    std::lock_guard<std::mutex> lock(mutex);
    ids.insert(std::this_thread::get_id());
  });
  EXPECT_LE(static_cast<int>(ids.size()), cores);
}

// A thread that cannot be started (a process limit; here the second start
// throws as std::thread does then) is an error, after the running one is
// joined: before, the exception left a joinable thread behind and the
// process aborted.
TEST(ParallelFor, AThreadThatCannotStartIsAnErrorNotAnAbort) {
  if (std::thread::hardware_concurrency() < 2) GTEST_SKIP() << "needs two cores";
  std::atomic<int> ran{0};
  int started = 0;
  auto start = [&](auto& work) {
    if (++started == 2) {
      throw std::system_error(std::make_error_code(std::errc::resource_unavailable_try_again));
    }
    return std::thread(work);
  };
  try {
    internal::ParallelForStartingWith(1000, 2, [&](size_t) { ++ran; }, start);
    FAIL() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("cannot start thread 2 of 2"), std::string::npos)
        << e.what();
    EXPECT_NE(std::string(e.what()).find("--num_threads"), std::string::npos) << e.what();
  }
  EXPECT_EQ(started, 2);
  EXPECT_LE(ran.load(), 1000);
  // The first start failing too: nothing runs, the same error.
  started = 1;
  ran = 0;
  EXPECT_THROW(internal::ParallelForStartingWith(1000, 2, [&](size_t) { ++ran; }, start),
               std::runtime_error);
  EXPECT_EQ(ran.load(), 0);
}

}  // namespace
}  // namespace colmap_lidar
