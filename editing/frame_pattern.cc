#include <algorithm>
#include <string>

#include "editing/media.h"
#include "editing/media_internal.h"

namespace nrt {
namespace internal {

std::string FramePattern::Expand(int frame_number) const {
  std::string digits = std::to_string(frame_number < 0 ? -frame_number : frame_number);
  if (static_cast<int>(digits.size()) < min_digits) {
    digits.insert(0, static_cast<size_t>(min_digits) - digits.size(), '0');
  }
  if (frame_number < 0) digits.insert(0, 1, '-');
  return prefix + digits + suffix;
}

std::optional<FramePattern> ParseFramePattern(const std::string& path) {
  const size_t name_start =
      path.find_last_of('/') == std::string::npos ? 0 : path.find_last_of('/') + 1;
  // Scan the file name from the end for the last token.
  for (size_t end = path.size(); end > name_start; --end) {
    const size_t i = end - 1;
    const char c = path[i];
    if (c == '#' || c == '@') {
      size_t start = i;
      while (start > name_start && path[start - 1] == c) --start;
      const int run = static_cast<int>(i + 1 - start);
      FramePattern p;
      p.prefix = path.substr(0, start);
      p.suffix = path.substr(i + 1);
      p.min_digits = (c == '#' && run == 1) ? 4 : run;
      return p;
    }
    if (c == 'd') {
      // "%d" or "%0Nd".
      size_t j = i;
      while (j > name_start && path[j - 1] >= '0' && path[j - 1] <= '9') --j;
      if (j > name_start && path[j - 1] == '%') {
        int width = 0;
        for (size_t k = j; k < i; ++k) width = std::min(18, width * 10 + (path[k] - '0'));
        FramePattern p;
        p.prefix = path.substr(0, j - 1);
        p.suffix = path.substr(i + 1);
        p.min_digits = std::max(1, width);
        return p;
      }
    }
  }
  return std::nullopt;
}

}  // namespace internal

bool IsSequencePattern(const std::string& path) {
  return internal::ParseFramePattern(path).has_value();
}

std::string ExpandFramePattern(const std::string& pattern, int frame_number) {
  const auto parsed = internal::ParseFramePattern(pattern);
  return parsed ? parsed->Expand(frame_number) : pattern;
}

}  // namespace nrt
