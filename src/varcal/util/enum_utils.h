#pragma once

#include <initializer_list>
#include <string>

namespace varcal {

// The inverse of an enum's to-string function: sets *value to the one of `values` whose name is
// `name` and returns true, or returns false (leaving *value alone) when no name matches.
template <typename Enum, typename ToString>
bool EnumFromString(const std::string& name,
                    std::initializer_list<Enum> values,
                    ToString to_string,
                    Enum* value) {
  for (const Enum candidate : values) {
    if (name == to_string(candidate)) {
      *value = candidate;
      return true;
    }
  }
  return false;
}

}  // namespace varcal
