#include "varcal/util/text_file.h"

#include "varcal/util/logging.h"

#include <fstream>
#include <iomanip>
#include <sstream>

namespace varcal {

std::string CsvField(const std::string& text) {
  if (text.find_first_of(",\"\n") == std::string::npos) return text;
  std::string quoted = "\"";
  for (const char c : text) quoted += c == '"' ? std::string("\"\"") : std::string(1, c);
  return quoted + "\"";
}

void WriteTextFile(const std::string& path, const std::string& text, const std::string& hint) {
  const std::string suffix = hint.empty() ? "" : " (" + hint + ")";
  std::ofstream stream(path);
  if (!stream) throw InputError("cannot write " + path + suffix);
  stream << text;
  stream.close();
  if (!stream) throw InputError("writing " + path + " failed" + suffix);
}

std::string FormatFixed(double value, int precision) {
  std::ostringstream stream;
  stream << std::fixed << std::setprecision(precision) << value;
  return stream.str();
}

}  // namespace varcal
