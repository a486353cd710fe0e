#include "varcal/util/logging.h"

namespace varcal {
namespace internal {

void ThrowCheckFailure(const char* file, int line, const std::string& message) {
  std::ostringstream stream;
  stream << file << ":" << line << ": Check failed: " << message;
  throw std::invalid_argument(stream.str());
}

namespace {
thread_local std::string first_option_failure;
}  // namespace

bool LogOptionFailure(const char* file, int line, const std::string& message) {
  VLOG(1) << file << ":" << line << ": Check failed: " << message;
  if (first_option_failure.empty()) first_option_failure = message;
  return false;
}

}  // namespace internal

std::string TakeOptionFailure() {
  std::string message;
  std::swap(message, internal::first_option_failure);
  return message;
}
}  // namespace varcal
