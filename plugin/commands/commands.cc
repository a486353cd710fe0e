#include "plugin/commands.h"

namespace varcal {

const std::vector<Command>& Commands() {
  static const std::vector<Command> commands = {
      {"refine", "estimate relative pose and covariance of matched pairs (Trivedi)", &RunRefine},
      {"export", "write cameras, images and pairs of a database as JSON or CSV", &RunExport},
  };
  return commands;
}

}  // namespace varcal
