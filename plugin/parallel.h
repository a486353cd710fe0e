#pragma once

#include "plugin/progress.h"

#include <algorithm>
#include <atomic>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

namespace varcal {

// Threads to use: num_threads > 0 as given, otherwise all cores.
inline int NumThreads(int num_threads) {
  return num_threads > 0 ? num_threads
                         : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
}

// Calls task(i) for i in [0, count) on num_threads threads, with progress on stderr. Each task
// writes only its own results, so the outcome does not depend on the number of threads. The first
// exception thrown by a task stops the loop and is rethrown.
template <typename Task>
void ParallelFor(size_t count, int num_threads, const std::string& label, const Task& task) {
  Progress progress(label, count);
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
      progress.Update(++done);
    }
  };
  std::vector<std::thread> threads;
  for (int k = 0; k < NumThreads(num_threads); ++k) threads.emplace_back(worker);
  for (auto& thread : threads) thread.join();
  if (failure) std::rethrow_exception(failure);
}

}  // namespace varcal
