#include <filesystem>
#include <string>

#include "editing/media.h"
#include "editing/media_internal.h"

namespace nrt {

Status FrameSourceOptions::Validate() const {
  if (still_frame_rate.num <= 0 || still_frame_rate.den <= 0) {
    return InvalidArgument(
        "FrameSourceOptions.still_frame_rate = " + std::to_string(still_frame_rate.num) + "/" +
        std::to_string(still_frame_rate.den) + ", must be > 0");
  }
  return Status::Ok();
}

StatusOr<std::unique_ptr<FrameSource>> OpenFrameSource(const std::string& path) {
  return OpenFrameSource(path, FrameSourceOptions{});
}

StatusOr<std::unique_ptr<FrameSource>> OpenFrameSource(const std::string& path,
                                                       const FrameSourceOptions& options) {
  NRT_RETURN_IF_ERROR(options.Validate());
  if (path.empty()) return InvalidArgument("input path is empty");
  // An existing file is itself even if its name looks like a pattern ("take#2.mp4").
  std::error_code ec;
  const bool is_file = std::filesystem::is_regular_file(path, ec);
  if (!is_file && IsSequencePattern(path)) {
    return internal::OpenImageSequenceSource(path, options.still_frame_rate);
  }
  if (internal::IsStillImagePath(path)) {
    return internal::OpenStillImageSource(path, options.still_frame_rate);
  }
  return internal::OpenVideoFrameSource(path);
}

}  // namespace nrt
