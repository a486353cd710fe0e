// varcal rig (placeholder until implemented)

#include "plugin/commands.h"
#include "varcal/util/logging.h"

namespace varcal {

int RunRig(int, char**) { throw InputError("varcal rig is not implemented yet"); }
void AddRigDefaultOptions(OptionManager*) {}

}  // namespace varcal
