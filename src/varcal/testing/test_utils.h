#pragma once

#include <optional>
#include <string>

namespace varcal {

// A fresh, empty folder for the running test: <tmp>/varcal_test/<suite>.<test>/.
std::string CreateTestDir();

// The folder of real image sets (../shared/data beside the checkout), from the environment
// variable VARCAL_SHARED_DATA that ctest sets; nullopt when it is absent, so that tests can skip.
std::optional<std::string> SharedDataDir();
// The folder `name` of SharedDataDir() (e.g. "euroc_v1_01_stereo"); nullopt when either is absent.
std::optional<std::string> SharedDataset(const std::string& name);

// Debian's opencv-doc sample images (/usr/share/doc/opencv-doc/examples/data), if installed.
std::optional<std::string> OpenCVSampleDataDir();

}  // namespace varcal
