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
#include <stdexcept>
#include <string>
#include <thread>
#include <utility>
#include <vector>

namespace colmap_lidar {

// The project's one num_threads convention, COLMAP's: -1 (or any value
// below 1) means all cores, N > 0 means N threads, but never more than the
// machine's cores (more only wait on each other, and each costs a stack).
inline int EffectiveNumThreads(int num_threads) {
  const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  return num_threads > 0 ? std::min(num_threads, cores) : cores;
}

namespace internal {

// ParallelFor with the threads started by start(work), which returns a
// std::thread running `work` (a seam for tests: the default is std::thread's
// constructor). When a thread cannot be started (start throws), the ones
// already running stop after their current index and are joined, and
// std::runtime_error says which thread failed and why.
template <typename Body, typename Start>
void ParallelForStartingWith(size_t count, int num_threads, Body&& body, Start&& start) {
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
  threads.reserve(num_workers);  // no reallocation with a thread running
  std::string start_error;
  for (size_t t = 0; t < num_workers; ++t) {
    try {
      threads.push_back(start(work));
    } catch (const std::exception& e) {
      failed = true;
      start_error = "cannot start thread " + std::to_string(t + 1) + " of " +
                    std::to_string(num_workers) + " (" + e.what() +
                    "); the machine or its limits allow fewer: lower --num_threads";
      break;
    }
  }
  for (std::thread& t : threads) t.join();
  if (!start_error.empty()) throw std::runtime_error(start_error);
  if (error) std::rethrow_exception(error);
}

}  // namespace internal

// Runs body(0) ... body(count - 1) on EffectiveNumThreads(num_threads)
// threads (at most one per index). The first exception thrown by `body`
// stops the remaining indices and is rethrown here after all threads end; a
// thread that cannot be started is std::runtime_error, after the others
// end.
template <typename Body>
void ParallelFor(size_t count, int num_threads, Body&& body) {
  internal::ParallelForStartingWith(count, num_threads, std::forward<Body>(body),
                                    [](auto& work) { return std::thread(work); });
}

}  // namespace colmap_lidar
