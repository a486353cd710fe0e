// Fuzzes the line formats varcal reads: the first byte picks the reader (the pairs file with its
// optional angles, or the import list), the rest is the file.

#include "tests/fuzz/fuzz_utils.h"
#include "varcal/colmap_io/dataset_import.h"
#include "varcal/colmap_io/pairs_file.h"
#include "varcal/util/logging.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace varcal;
  FuzzInput input(data, size);
  const uint8_t choice = input.Take<uint8_t>();
  const std::string content = input.TakeRest();
  const std::string path = ScratchDir() + "/input.txt";
  WriteBytes(path, reinterpret_cast<const uint8_t*>(content.data()), content.size());
  try {
    if (choice % 2 == 0) {
      const std::map<std::string, image_t> image_ids = {{"a.png", 1}, {"b.png", 2}, {"c d.png", 3}};
      ReadImagePairsFile(path, image_ids);
      ReadImagePairAngles(path);
    } else {
      ReadImportList(path, "");
    }
  } catch (const InputError&) {
  }
  return 0;
}
