// varcal import (placeholder until implemented)

#include "plugin/commands.h"
#include "varcal/util/logging.h"

namespace varcal {

int RunImport(int, char**) { throw InputError("varcal import is not implemented yet"); }
void AddImportDefaultOptions(OptionManager*) {}

}  // namespace varcal
