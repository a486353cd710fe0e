// Fuzzes the opening of a whole database file (the schema and layout checks, the integrity check
// before writing) and every read of the template's rows: the input is the file's bytes.

#include "tests/fuzz/database_template.h"
#include "tests/fuzz/fuzz_utils.h"
#include "varcal/util/logging.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace varcal;
  const std::string path = ScratchDir() + "/file.db";
  WriteBytes(path, data, size);
  try {
    const Database database(path, Database::OpenMode::kReadWrite);
    ReadEverything(database);
  } catch (const InputError&) {
    // Refused with the one-line error a command prints.
  }
  return 0;
}
