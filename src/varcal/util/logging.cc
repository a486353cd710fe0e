#include "varcal/util/logging.h"

namespace varcal {
namespace internal {

void ThrowCheckFailure(const char* file, int line, const std::string& message) {
  std::ostringstream stream;
  stream << file << ":" << line << ": Check failed: " << message;
  throw std::invalid_argument(stream.str());
}

bool LogOptionFailure(const char* file, int line, const std::string& message) {
  LOG(ERROR) << file << ":" << line << ": Check failed: " << message;
  return false;
}

}  // namespace internal
}  // namespace varcal
