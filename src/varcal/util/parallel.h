#pragma once

#include <algorithm>
#include <atomic>
#include <exception>
#include <functional>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace varcal {

// Threads to use: num_threads > 0 as given, otherwise all cores.
inline int NumThreads(int num_threads) {
  return num_threads > 0 ? num_threads
                         : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
}

// Told how many of how many items are done (called under a lock, after each item).
using ProgressCallback = std::function<void(size_t done, size_t total)>;

// Told how far each labelled stage of a longer piece of work is ("detect", "match", ...): the
// library's controllers report through it, the front end shows it (plugin/progress.h).
using StageProgressCallback =
    std::function<void(const std::string& stage, size_t done, size_t total)>;

// The ProgressCallback of one stage of `progress` (none when `progress` is empty).
inline ProgressCallback StageProgress(const StageProgressCallback& progress, std::string stage) {
  if (!progress) return nullptr;
  return [progress, stage = std::move(stage)](size_t done, size_t total) {
    progress(stage, done, total);
  };
}

// Calls task(i) for i in [0, count) on num_threads threads. Each task writes only its own results,
// so the outcome does not depend on the number of threads. The first exception thrown by a task
// stops the loop and is rethrown.
template <typename Task>
void ParallelFor(size_t count,
                 int num_threads,
                 const Task& task,
                 const ProgressCallback& progress = nullptr) {
  std::atomic<size_t> next{0};
  size_t done = 0;
  std::mutex mutex;
  std::exception_ptr failure;
  auto worker = [&]() {
    for (size_t index; (index = next++) < count;) {
      try {
        task(index);
      } catch (...) {
        std::lock_guard<std::mutex> lock(mutex);
        if (!failure) failure = std::current_exception();
        next = count;
      }
      std::lock_guard<std::mutex> lock(mutex);
      ++done;
      if (progress) progress(done, count);
    }
  };
  std::vector<std::thread> threads;
  const int num_workers = std::min<int>(NumThreads(num_threads), std::max<size_t>(count, 1));
  for (int k = 0; k < num_workers; ++k) threads.emplace_back(worker);
  for (auto& thread : threads) thread.join();
  if (failure) std::rethrow_exception(failure);
}

}  // namespace varcal
