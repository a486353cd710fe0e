#pragma once

#include <chrono>
#include <cstdio>
#include <memory>
#include <string>

namespace varcal {

// Progress of a long loop on stderr: items done, rate and time left, at most a few lines a second
// and always the last one.
class Progress {
 public:
  Progress(std::string label, size_t total)
      : label_(std::move(label)), total_(total), start_(Clock::now()), last_(start_) {}

  void Update(size_t done) {
    const auto now = Clock::now();
    if (done < total_ && now - last_ < std::chrono::milliseconds(500)) return;
    last_ = now;
    const double seconds = std::chrono::duration<double>(now - start_).count();
    const double rate = seconds > 0 ? done / seconds : 0;
    const double left = rate > 0 ? (total_ - done) / rate : 0;
    std::fprintf(
        stderr, "%s: %zu/%zu, %.1f/s, %.0f s left\n", label_.c_str(), done, total_, rate, left);
  }

 private:
  using Clock = std::chrono::steady_clock;
  std::string label_;
  size_t total_;
  Clock::time_point start_;
  Clock::time_point last_;
};

// Progress of work in labelled stages, as the library's controllers report it
// (StageProgressCallback: label, done, total): one Progress per stage, under "prefix: label" (or
// the label alone when the prefix is empty). Pass it as std::ref(progress).
class StagedProgress {
 public:
  explicit StagedProgress(std::string prefix) : prefix_(std::move(prefix)) {}

  void operator()(const std::string& label, size_t done, size_t total) {
    if (!progress_ || label != label_) {
      progress_ =
          std::make_unique<Progress>(prefix_.empty() ? label : prefix_ + ": " + label, total);
      label_ = label;
    }
    progress_->Update(done);
  }

 private:
  std::string prefix_;
  std::string label_;
  std::unique_ptr<Progress> progress_;
};

}  // namespace varcal
