// Strict parsing of numbers on the command line: the whole argument must be the number.
// std::stoi("2x") is 2 and std::stoull("-5") wraps to 18446744073709551611; a user who typed
// either meant something else, so both are refused with the option's name.
#pragma once

#include <cerrno>
#include <cstdlib>
#include <limits>
#include <stdexcept>
#include <string>

namespace gf::cli {

// A whole number in [minimum, maximum]; `option` names it in the error ("--threads").
inline long long whole_number(const std::string& text, const std::string& option,
                              long long minimum = std::numeric_limits<long long>::min(),
                              long long maximum = std::numeric_limits<long long>::max()) {
  const char* begin = text.c_str();
  char* end = nullptr;
  errno = 0;
  const long long value = std::strtoll(begin, &end, 10);
  // strtoll would skip leading blanks and take a '+': only an optional '-' and digits pass.
  const std::size_t first_digit = !text.empty() && text[0] == '-' ? 1 : 0;
  const bool digits_only = text.size() > first_digit &&
                           text.find_first_not_of("0123456789", first_digit) == std::string::npos;
  if (!digits_only || end != begin + text.size() || errno == ERANGE)
    throw std::invalid_argument(option + " takes a whole number, got '" + text + "'");
  if (value < minimum || value > maximum)
    throw std::invalid_argument(option + " takes a whole number from " + std::to_string(minimum) +
                                (maximum == std::numeric_limits<long long>::max()
                                     ? std::string(" up")
                                     : " to " + std::to_string(maximum)) +
                                ", got " + text);
  return value;
}

// A finite decimal number (no unit: the option's help says which).
inline double real_number(const std::string& text, const std::string& option) {
  const char* begin = text.c_str();
  char* end = nullptr;
  errno = 0;
  const double value = std::strtod(begin, &end);
  // Decimal digits, sign, point and exponent only: no blanks, hex, "nan" or "inf".
  const bool plain =
      !text.empty() && text.find_first_not_of("0123456789+-.eE") == std::string::npos;
  if (!plain || end != begin + text.size() || errno == ERANGE)
    throw std::invalid_argument(option + " takes a plain number, got '" + text + "'");
  return value;
}

}  // namespace gf::cli
