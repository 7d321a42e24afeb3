// Private to editing/: the concrete frame sources behind OpenFrameSource and helpers shared by
// the media I/O files.
#pragma once

#include <memory>
#include <opencv2/core.hpp>
#include <optional>
#include <string>

#include "core/frame_source.h"
#include "core/status.h"
#include "editing/media.h"

namespace nrt::internal {

// A parsed sequence pattern: prefix + frame number padded to `min_digits` + suffix.
struct FramePattern {
  std::string prefix;
  std::string suffix;
  int min_digits = 1;
  std::string Expand(int frame_number) const;
};

// Parses the last pattern token ("%04d", "%d", "####", "#" = 4 digits, "@@@" = 3 digits) of the
// file-name part of `path`. nullopt if there is none.
std::optional<FramePattern> ParseFramePattern(const std::string& path);

// A still plus what the sequence reader needs to describe it.
struct ImageWithInfo {
  Image image;
  int bit_depth = 8;  // Of the file: 8, 16 (uint16 or half), 32 (float).
};
StatusOr<ImageWithInfo> ReadImageWithInfo(const std::string& path, bool keep_alpha);

// True for extensions OIIO reads as stills (png, jpg, jpeg, tif, tiff, exr, ...), any case.
bool IsStillImagePath(const std::string& path);

StatusOr<std::unique_ptr<FrameSource>> OpenVideoFrameSource(const std::string& path);
StatusOr<std::unique_ptr<FrameSource>> OpenImageSequenceSource(const std::string& pattern,
                                                               Rational frame_rate);
StatusOr<std::unique_ptr<FrameSource>> OpenStillImageSource(const std::string& path,
                                                            Rational frame_rate);

}  // namespace nrt::internal
