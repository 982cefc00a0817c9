// A minimal parallel loop for the project's embarrassingly parallel stages
// (rendering stations, solving station pairs): each index runs once, on one
// of `num_threads` threads, in no particular order. Results must be written
// to per-index slots for the output to be independent of the threads.
#pragma once

#include <algorithm>
#include <atomic>
#include <cstddef>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

namespace colmap_lidar {

// The project's one num_threads convention, COLMAP's: -1 (or any value
// below 1) means all cores, N > 0 means N threads.
inline int EffectiveNumThreads(int num_threads) {
  return num_threads > 0 ? num_threads
                         : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
}

// Runs body(0) ... body(count - 1) on EffectiveNumThreads(num_threads)
// threads. The first exception thrown by `body` stops the remaining indices
// and is rethrown here after all threads end.
template <typename Body>
void ParallelFor(size_t count, int num_threads, Body&& body) {
  const size_t threads_wanted = static_cast<size_t>(EffectiveNumThreads(num_threads));
  const size_t num_workers = std::max<size_t>(1, std::min(threads_wanted, count));
  std::atomic<size_t> next{0};
  std::atomic<bool> failed{false};
  std::exception_ptr error;
  std::mutex error_mutex;
  auto work = [&] {
    for (size_t i = next++; i < count && !failed; i = next++) {
      try {
        body(i);
      } catch (...) {
        std::lock_guard<std::mutex> lock(error_mutex);
        if (!error) error = std::current_exception();
        failed = true;
      }
    }
  };
  std::vector<std::thread> threads;
  for (size_t t = 0; t < num_workers; ++t) threads.emplace_back(work);
  for (std::thread& t : threads) t.join();
  if (error) std::rethrow_exception(error);
}

}  // namespace colmap_lidar
