// varcal: relative poses with covariances for COLMAP projects (Thacker and Mayhew, 1991).

#include "plugin/commands.h"
#include "varcal/util/logging.h"

#include <cstring>
#include <exception>
#include <iomanip>
#include <iostream>

namespace {

void PrintHelp() {
  std::cout
      << "varcal: relative poses you can trust, with their covariance, for COLMAP projects\n\n"
         "Usage: varcal <command> [options]   (varcal <command> -h lists its options)\n\n"
         "Commands:\n";
  for (const auto& command : varcal::Commands()) {
    std::cout << "  " << std::left << std::setw(20) << command.name << command.summary << "\n";
  }
}

}  // namespace

int main(int argc, char** argv) {
  google::InitGoogleLogging(argv[0]);
  FLAGS_logtostderr = true;
  if (argc < 2 || std::strcmp(argv[1], "help") == 0 || std::strcmp(argv[1], "-h") == 0 ||
      std::strcmp(argv[1], "--help") == 0) {
    PrintHelp();
    return argc < 2 ? 2 : 0;
  }
  for (const auto& command : varcal::Commands()) {
    if (std::strcmp(argv[1], command.name) != 0) continue;
    try {
      return command.run(argc - 1, argv + 1);
    } catch (const varcal::InputError& error) {
      std::cerr << "varcal " << command.name << ": error: " << error.what() << "\n";
      return 2;
    } catch (const std::exception& error) {
      std::cerr << "varcal " << command.name << ": internal error: " << error.what() << "\n";
      return 1;
    }
  }
  std::cerr << "varcal: unknown command '" << argv[1] << "' (see varcal help)\n";
  return 2;
}
