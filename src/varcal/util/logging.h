#pragma once

// Logging and checks, after COLMAP's util/logging.h. Everything that logs goes through this file so
// that a change of logging library touches one place.
//
// - THROW_CHECK*(...): preconditions (programmer errors); throws std::invalid_argument with
//   file:line. The library never aborts.
// - CHECK_OPTION*(...): for bool Check() const of option structs; logs the violated constraint and
//   returns false.
// - InputError: bad user input (missing or corrupt files, wrong schema, unknown camera model);
//   the command line turns it into a one-line message and exit status 2.

#include <sstream>
#include <stdexcept>
#include <string>

#include <glog/logging.h>

namespace varcal {

class InputError : public std::runtime_error {
 public:
  explicit InputError(const std::string& message) : std::runtime_error(message) {}
};

namespace internal {

[[noreturn]] void ThrowCheckFailure(const char* file, int line, const std::string& message);
// Logs a violated option constraint (VLOG(1)) and remembers the first one since the last
// TakeOptionFailure() of this thread; returns false.
bool LogOptionFailure(const char* file, int line, const std::string& message);

template <typename T1, typename T2>
std::string FormatComparison(const char* expression, const T1& a, const T2& b) {
  std::ostringstream stream;
  stream << expression << " (" << a << " vs. " << b << ")";
  return stream.str();
}

}  // namespace internal

// The first option constraint that failed in this thread since the last call ("" if none), e.g.
// "patch_radius >= 1 (0 vs. 1)", and forgets it: for one-line error messages.
std::string TakeOptionFailure();

}  // namespace varcal

#define VARCAL_THROW_CHECK_OP(a, b, op)                                                   \
  do {                                                                                    \
    const auto& varcal_a_ = (a);                                                          \
    const auto& varcal_b_ = (b);                                                          \
    if (!(varcal_a_ op varcal_b_)) {                                                      \
      ::varcal::internal::ThrowCheckFailure(                                              \
          __FILE__,                                                                       \
          __LINE__,                                                                       \
          ::varcal::internal::FormatComparison(#a " " #op " " #b, varcal_a_, varcal_b_)); \
    }                                                                                     \
  } while (false)

#define THROW_CHECK(condition)                                               \
  do {                                                                       \
    if (!(condition)) {                                                      \
      ::varcal::internal::ThrowCheckFailure(__FILE__, __LINE__, #condition); \
    }                                                                        \
  } while (false)
#define THROW_CHECK_EQ(a, b) VARCAL_THROW_CHECK_OP(a, b, ==)
#define THROW_CHECK_NE(a, b) VARCAL_THROW_CHECK_OP(a, b, !=)
#define THROW_CHECK_LT(a, b) VARCAL_THROW_CHECK_OP(a, b, <)
#define THROW_CHECK_LE(a, b) VARCAL_THROW_CHECK_OP(a, b, <=)
#define THROW_CHECK_GT(a, b) VARCAL_THROW_CHECK_OP(a, b, >)
#define THROW_CHECK_GE(a, b) VARCAL_THROW_CHECK_OP(a, b, >=)

#define VARCAL_CHECK_OPTION_OP(a, b, op)                                                          \
  do {                                                                                            \
    if (!((a)op(b))) {                                                                            \
      return ::varcal::internal::LogOptionFailure(                                                \
          __FILE__, __LINE__, ::varcal::internal::FormatComparison(#a " " #op " " #b, (a), (b))); \
    }                                                                                             \
  } while (false)

#define CHECK_OPTION(condition)                                                    \
  do {                                                                             \
    if (!(condition)) {                                                            \
      return ::varcal::internal::LogOptionFailure(__FILE__, __LINE__, #condition); \
    }                                                                              \
  } while (false)
#define CHECK_OPTION_EQ(a, b) VARCAL_CHECK_OPTION_OP(a, b, ==)
#define CHECK_OPTION_NE(a, b) VARCAL_CHECK_OPTION_OP(a, b, !=)
#define CHECK_OPTION_LT(a, b) VARCAL_CHECK_OPTION_OP(a, b, <)
#define CHECK_OPTION_LE(a, b) VARCAL_CHECK_OPTION_OP(a, b, <=)
#define CHECK_OPTION_GT(a, b) VARCAL_CHECK_OPTION_OP(a, b, >)
#define CHECK_OPTION_GE(a, b) VARCAL_CHECK_OPTION_OP(a, b, >=)
