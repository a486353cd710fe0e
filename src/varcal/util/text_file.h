#pragma once

// Small helpers for the text files that reports write (CSV, JSON).

#include <string>

namespace varcal {

// A CSV field: as it is, or quoted (with doubled quotes) when it holds a comma, a quote or a
// newline.
std::string CsvField(const std::string& text);

// value with `precision` digits after the point (std::fixed), e.g. FormatFixed(0.12345, 3) =
// "0.123".
std::string FormatFixed(double value, int precision);

// Writes text to path, replacing the file. Throws InputError naming the path (and `hint`, e.g.
// "check --output_path", when given) when the file cannot be written.
void WriteTextFile(const std::string& path, const std::string& text, const std::string& hint = "");

}  // namespace varcal
