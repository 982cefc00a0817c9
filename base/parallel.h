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

// num_threads <= 0 means all cores. The first exception thrown by `body`
// stops the remaining indices and is rethrown here after all threads end.
template <typename Body>
void ParallelFor(size_t count, int num_threads, Body&& body) {
  const size_t threads_wanted =
      num_threads > 0 ? static_cast<size_t>(num_threads)
                      : std::max<size_t>(1, std::thread::hardware_concurrency());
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
