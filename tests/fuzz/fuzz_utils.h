#pragma once

// What every fuzz target shares: a scratch folder of the process, a reader of the fuzzer's bytes,
// and the rule that bad input may only end in InputError (the one-line error of every command);
// any other exception escapes to libFuzzer, which reports it as a crash.

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>

#include <unistd.h>

namespace varcal {

// A folder for this process's files, made once in the temporary folder (a few small files, each
// rewritten by every input, that stay there).
inline const std::string& ScratchDir() {
  static const std::string dir = [] {
    const std::string path =
        (std::filesystem::temp_directory_path() / ("varcal-fuzz-" + std::to_string(::getpid())))
            .string();
    std::filesystem::create_directories(path);
    return path;
  }();
  return dir;
}

inline void WriteBytes(const std::string& path, const uint8_t* data, size_t size) {
  std::ofstream(path, std::ios::binary | std::ios::trunc)
      .write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
}

// Takes fixed-size values and length-prefixed fields off the front of the fuzzer's input; past its
// end, values are zero and fields empty.
class FuzzInput {
 public:
  FuzzInput(const uint8_t* data, size_t size) : data_(data), size_(size) {}

  template <typename T>
  T Take() {
    T value{};
    const size_t n = std::min(sizeof(T), size_);
    std::memcpy(&value, data_, n);
    Advance(n);
    return value;
  }

  // A field: a uint16 length, then that many bytes (fewer at the end of the input).
  std::string TakeField() {
    const size_t n = std::min<size_t>(Take<uint16_t>(), size_);
    std::string field(reinterpret_cast<const char*>(data_), n);
    Advance(n);
    return field;
  }

  std::string TakeRest() {
    std::string rest(reinterpret_cast<const char*>(data_), size_);
    Advance(size_);
    return rest;
  }

 private:
  void Advance(size_t n) {
    data_ += n;
    size_ -= n;
  }

  const uint8_t* data_;
  size_t size_;
};

}  // namespace varcal
