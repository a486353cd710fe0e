// varcal compare (placeholder until implemented)

#include "plugin/commands.h"
#include "varcal/util/logging.h"

namespace varcal {

int RunCompare(int, char**) { throw InputError("varcal compare is not implemented yet"); }
void AddCompareDefaultOptions(OptionManager*) {}

}  // namespace varcal
