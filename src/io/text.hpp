#pragma once
// Small text helpers of the readers in io/.
#include <string>
#include <vector>

namespace gameplan::detail {

/// The pieces of `text` between the separators (an empty piece where two separators meet).
inline std::vector<std::string> split(const std::string& text, char separator) {
  std::vector<std::string> pieces(1);
  for (char c : text) {
    if (c == separator)
      pieces.emplace_back();
    else
      pieces.back() += c;
  }
  return pieces;
}

}  // namespace gameplan::detail
