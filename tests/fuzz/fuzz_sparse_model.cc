// Fuzzes the readers of COLMAP model files: the input's first byte picks the file (cameras,
// images or points3D; binary or text), the rest is its content; the model's other two files are
// valid (tests/data/footprint_copr_model, and its conversion to binary).

#include "tests/fuzz/fuzz_utils.h"
#include "varcal/colmap_io/sparse_model.h"
#include "varcal/util/logging.h"

#include <array>

namespace varcal {
namespace {

struct ModelFolders {
  std::string text = ScratchDir() + "/model_text";
  std::string binary = ScratchDir() + "/model_binary";
  ModelFolders() {
    const SparseModel model =
        ReadSparseModelText(VARCAL_SOURCE_DIR "/tests/data/footprint_copr_model");
    std::filesystem::create_directories(text);
    std::filesystem::create_directories(binary);
    WriteSparseModelText(model, text);
    WriteSparseModelBinary(model, binary);
  }
};

}  // namespace
}  // namespace varcal

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace varcal;
  static const ModelFolders folders;
  constexpr std::array<const char*, 3> kFiles = {"cameras", "images", "points3D"};
  FuzzInput input(data, size);
  const uint8_t choice = input.Take<uint8_t>();
  const bool binary = (choice & 1) != 0;
  const std::string folder = binary ? folders.binary : folders.text;
  const std::string file =
      folder + "/" + kFiles[(choice >> 1) % kFiles.size()] + (binary ? ".bin" : ".txt");
  const std::string original = [&] {
    std::ifstream stream(file, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(stream), {});
  }();
  const std::string content = input.TakeRest();
  WriteBytes(file, reinterpret_cast<const uint8_t*>(content.data()), content.size());
  try {
    const SparseModel model = ReadSparseModel(folder);
    ReprojectionVariance(model);
  } catch (const InputError&) {
  }
  WriteBytes(file, reinterpret_cast<const uint8_t*>(original.data()), original.size());
  return 0;
}
