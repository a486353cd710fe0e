#pragma once

#include "plugin/progress.h"
#include "varcal/util/parallel.h"

#include <string>

namespace varcal {

// ParallelFor of varcal/util/parallel.h with progress on stderr under `label`.
template <typename Task>
void ParallelFor(size_t count, int num_threads, const std::string& label, const Task& task) {
  Progress progress(label, count);
  ParallelFor(count, num_threads, task, [&](size_t done, size_t) { progress.Update(done); });
}

}  // namespace varcal
