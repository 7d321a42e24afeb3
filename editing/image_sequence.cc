// Image sequences and single stills as FrameSources, read through OpenImageIO.
#include <climits>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "editing/media_internal.h"

namespace nrt::internal {
namespace {

namespace fs = std::filesystem;

// Reads the files of frame numbers first, first+1, ... in order; all must have one size.
class ImageListSource final : public FrameSource {
 public:
  ImageListSource(SourceInfo info, FramePattern pattern, std::string single_path)
      : info_(std::move(info)),
        pattern_(std::move(pattern)),
        single_path_(std::move(single_path)) {}

  const SourceInfo& info() const override { return info_; }

  StatusOr<bool> Next(Frame* frame) override {
    if (!error_.ok()) return error_;
    if (next_index_ >= info_.frame_count) return false;
    const std::string path = single_path_.empty()
                                 ? pattern_.Expand(info_.first_frame_number + next_index_)
                                 : single_path_;
    auto read = ReadImageWithInfo(path, /*keep_alpha=*/false);
    if (!read.ok()) {
      error_ = read.status();
      return error_;
    }
    cv::Mat& pixels = read->image.pixels;
    if (pixels.cols != info_.width || pixels.rows != info_.height) {
      error_ = CorruptData(path + ": frame size " + std::to_string(pixels.cols) + "x" +
                           std::to_string(pixels.rows) + " differs from the sequence's " +
                           std::to_string(info_.width) + "x" + std::to_string(info_.height));
      return error_;
    }
    frame->index = next_index_;
    frame->pts = next_index_;
    frame->time_s = next_index_ / info_.frame_rate.ToDouble();
    frame->rgb = std::move(pixels);
    ++next_index_;
    return true;
  }

 private:
  SourceInfo info_;
  FramePattern pattern_;
  std::string single_path_;  // Set for a still: the one frame.
  int next_index_ = 0;
  Status error_;
};

// Describes a source from its first image.
StatusOr<SourceInfo> InfoFromFirst(const std::string& described_path,
                                   const std::string& first_path,
                                   Rational frame_rate) {
  NRT_ASSIGN_OR_RETURN(ImageWithInfo first, ReadImageWithInfo(first_path, /*keep_alpha=*/false));
  SourceInfo info;
  info.path = described_path;
  info.width = first.image.pixels.cols;
  info.height = first.image.pixels.rows;
  info.frame_rate = frame_rate;
  info.time_base = {frame_rate.den, frame_rate.num};
  info.bit_depth = first.bit_depth;
  info.transfer = first.image.transfer;
  return info;
}

// Parses the digits of `name` between prefix and suffix; nullopt unless they are all digits of a
// width the pattern allows (exactly min_digits, or more without a leading zero).
std::optional<int> FrameNumberOf(const std::string& name,
                                 const std::string& prefix,
                                 const std::string& suffix,
                                 int min_digits) {
  if (name.size() <= prefix.size() + suffix.size()) return std::nullopt;
  if (name.compare(0, prefix.size(), prefix) != 0) return std::nullopt;
  if (name.compare(name.size() - suffix.size(), suffix.size(), suffix) != 0) return std::nullopt;
  const std::string digits =
      name.substr(prefix.size(), name.size() - prefix.size() - suffix.size());
  if (digits.size() > 9) return std::nullopt;
  for (char c : digits) {
    if (c < '0' || c > '9') return std::nullopt;
  }
  const int width = static_cast<int>(digits.size());
  if (width < min_digits) return std::nullopt;
  if (width > min_digits && digits[0] == '0') return std::nullopt;
  return std::stoi(digits);
}

}  // namespace

StatusOr<std::unique_ptr<FrameSource>> OpenImageSequenceSource(const std::string& pattern,
                                                               Rational frame_rate) {
  const auto parsed = ParseFramePattern(pattern);
  if (!parsed) return InvalidArgument(pattern + ": not an image-sequence pattern");
  const fs::path prefix_path(parsed->prefix);
  // The prefix may end inside the file name ("dir/shot.") or at a directory ("dir/").
  const bool prefix_is_dir = !parsed->prefix.empty() && parsed->prefix.back() == '/';
  const fs::path dir = prefix_is_dir ? prefix_path : prefix_path.parent_path();
  const std::string name_prefix = prefix_is_dir ? "" : prefix_path.filename().string();
  const fs::path dir_or_cwd = dir.empty() ? fs::path(".") : dir;
  std::error_code ec;
  if (!fs::is_directory(dir_or_cwd, ec)) {
    return NotFound(pattern + ": directory " + dir_or_cwd.string() + " does not exist");
  }
  int first = INT_MAX;
  for (fs::directory_iterator it(dir_or_cwd, ec), end; !ec && it != end; it.increment(ec)) {
    const auto number = FrameNumberOf(
        it->path().filename().string(), name_prefix, parsed->suffix, parsed->min_digits);
    if (number && *number < first) first = *number;
  }
  if (ec)
    return IoError(pattern + ": cannot list " + dir_or_cwd.string() + " (" + ec.message() + ")");
  if (first == INT_MAX) return NotFound(pattern + ": no files match the pattern");
  int64_t count = 0;
  while (fs::exists(parsed->Expand(first + static_cast<int>(count)), ec)) ++count;

  NRT_ASSIGN_OR_RETURN(SourceInfo info, InfoFromFirst(pattern, parsed->Expand(first), frame_rate));
  info.frame_count = count;
  info.first_frame_number = first;
  info.description = "image sequence " + std::to_string(first) + "-" +
                     std::to_string(first + count - 1) + " " + std::to_string(info.width) + "x" +
                     std::to_string(info.height) + " " + std::to_string(info.bit_depth) + "-bit";
  return std::unique_ptr<FrameSource>(
      std::make_unique<ImageListSource>(std::move(info), *parsed, std::string()));
}

StatusOr<std::unique_ptr<FrameSource>> OpenStillImageSource(const std::string& path,
                                                            Rational frame_rate) {
  NRT_ASSIGN_OR_RETURN(SourceInfo info, InfoFromFirst(path, path, frame_rate));
  info.frame_count = 1;
  info.description = "still " + std::to_string(info.width) + "x" + std::to_string(info.height) +
                     " " + std::to_string(info.bit_depth) + "-bit";
  return std::unique_ptr<FrameSource>(
      std::make_unique<ImageListSource>(std::move(info), FramePattern{}, path));
}

}  // namespace nrt::internal
