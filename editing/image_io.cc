// Stills through OpenImageIO: ReadImage, ReadImageLinear, WriteImage.
#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <filesystem>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <string>

#include "core/atomic_file.h"
#include "core/color.h"
#include "editing/media.h"
#include "editing/media_internal.h"

namespace nrt {
namespace internal {
namespace {

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

std::string Extension(const std::string& path) {
  return Lower(std::filesystem::path(path).extension().string());
}

// OIIO's messages can span lines; a Status is one line.
std::string OneLine(std::string message) {
  std::replace(message.begin(), message.end(), '\n', ' ');
  while (!message.empty() && message.back() == ' ') message.pop_back();
  return message.empty() ? "unknown error" : message;
}

}  // namespace

bool IsStillImagePath(const std::string& path) {
  static const std::array<const char*, 14> kExtensions = {".png",
                                                          ".jpg",
                                                          ".jpeg",
                                                          ".tif",
                                                          ".tiff",
                                                          ".exr",
                                                          ".bmp",
                                                          ".tga",
                                                          ".hdr",
                                                          ".dpx",
                                                          ".webp",
                                                          ".ppm",
                                                          ".pgm",
                                                          ".sgi"};
  const std::string ext = Extension(path);
  return std::find(kExtensions.begin(), kExtensions.end(), ext) != kExtensions.end();
}

StatusOr<ImageWithInfo> ReadImageWithInfo(const std::string& path, bool keep_alpha) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) return NotFound(path + ": no such file");
  if (std::filesystem::is_directory(path, ec)) return InvalidArgument(path + ": is a directory");
  // Display files keep their alpha unassociated, as the contract says.
  OIIO::ImageSpec config;
  config.attribute("oiio:UnassociatedAlpha", 1);
  auto input = OIIO::ImageInput::open(path, &config);
  if (!input) {
    return CorruptData(path + ": cannot read image (" + OneLine(OIIO::geterror()) + ")");
  }
  const OIIO::ImageSpec& spec = input->spec();
  const int channels = spec.nchannels;
  if (spec.width <= 0 || spec.height <= 0 || channels <= 0 || spec.depth > 1) {
    return Unsupported(path + ": unsupported image layout");
  }
  cv::Mat all(spec.height, spec.width, CV_32FC(std::min(channels, CV_CN_MAX)));
  if (channels > CV_CN_MAX) return Unsupported(path + ": too many channels");
  if (!input->read_image(0, 0, 0, channels, OIIO::TypeDesc::FLOAT, all.data)) {
    return CorruptData(path + ": cannot read image (" + OneLine(input->geterror()) + ")");
  }
  input->close();

  // Colour channels: grey (1 or grey+alpha) or the first three; alpha per the header.
  int alpha = spec.alpha_channel;
  if (alpha < 0 && (channels == 2 || channels == 4)) alpha = channels - 1;
  const bool grey = channels == 1 || (channels == 2 && alpha == 1);
  std::vector<cv::Mat> planes;
  cv::split(all, planes);
  std::vector<cv::Mat> out;
  if (grey) {
    out = {planes[0], planes[0], planes[0]};
  } else if (channels >= 3) {
    out = {planes[0], planes[1], planes[2]};
  } else {
    return Unsupported(path + ": unsupported channel layout (" + std::to_string(channels) +
                       " channels)");
  }
  if (keep_alpha && alpha >= 0 && alpha < channels) out.push_back(planes[alpha]);

  ImageWithInfo result;
  cv::merge(out, result.image.pixels);
  const std::string format = input->format_name();
  const bool linear = format == "openexr" || format == "hdr" ||
                      spec.format.basetype == OIIO::TypeDesc::FLOAT ||
                      spec.format.basetype == OIIO::TypeDesc::HALF;
  result.image.transfer = linear ? Transfer::kLinear : Transfer::kSrgb;
  result.bit_depth = static_cast<int>(spec.format.size()) * 8;
  return result;
}

}  // namespace internal

StatusOr<Image> ReadImage(const std::string& path, bool keep_alpha) {
  NRT_ASSIGN_OR_RETURN(internal::ImageWithInfo read, internal::ReadImageWithInfo(path, keep_alpha));
  return std::move(read.image);
}

StatusOr<cv::Mat> ReadImageLinear(const std::string& path) {
  NRT_ASSIGN_OR_RETURN(Image image, ReadImage(path, /*keep_alpha=*/false));
  if (image.transfer == Transfer::kLinear) return image.pixels;
  return SrgbToLinear(image.pixels);
}

StatusOr<cv::Mat> ReadTextureLinear(const std::string& path) {
  NRT_ASSIGN_OR_RETURN(Image image, ReadImage(path, /*keep_alpha=*/true));
  const bool display = image.transfer != Transfer::kLinear;
  if (image.pixels.channels() == 3) return display ? SrgbToLinear(image.pixels) : image.pixels;
  if (!display) return image.pixels;
  std::vector<cv::Mat> planes;
  cv::split(image.pixels, planes);
  cv::Mat rgb;
  cv::merge(planes.data(), 3, rgb);
  cv::split(SrgbToLinear(rgb), planes.data());  // Colour back into planes 0..2; alpha stays.
  for (int c = 0; c < 3; ++c) planes[c] = planes[c].mul(planes[3]);
  cv::Mat rgba;
  cv::merge(planes, rgba);
  return rgba;
}

Status WriteImageOptions::Validate() const {
  if (bit_depth != 0 && bit_depth != 8 && bit_depth != 16 && bit_depth != 32) {
    return InvalidArgument("WriteImageOptions.bit_depth = " + std::to_string(bit_depth) +
                           ", must be 0, 8, 16 or 32");
  }
  return Status::Ok();
}

Status WriteImage(const std::string& path, const cv::Mat& pixels) {
  return WriteImage(path, pixels, WriteImageOptions{});
}

Status WriteImage(const std::string& path,
                  const cv::Mat& pixels,
                  const WriteImageOptions& options) {
  NRT_RETURN_IF_ERROR(options.Validate());
  if (pixels.empty() || pixels.depth() != CV_32F ||
      (pixels.channels() != 1 && pixels.channels() != 3 && pixels.channels() != 4)) {
    return InvalidArgument(path + ": WriteImage takes a non-empty CV_32FC1/3/4 image");
  }
  NRT_RETURN_IF_ERROR(CheckWritableOutput(path));
  const std::string ext = internal::Extension(path);
  const bool exr = ext == ".exr";
  const bool tiff = ext == ".tif" || ext == ".tiff";
  const bool jpeg = ext == ".jpg" || ext == ".jpeg";
  int bits = options.bit_depth;
  if (bits == 0) bits = exr ? 16 : tiff ? 16 : 8;
  if (jpeg && bits != 8) return InvalidArgument(path + ": JPEG is 8-bit only");
  if (ext == ".png" && bits == 32) return InvalidArgument(path + ": PNG is 8- or 16-bit");
  if (exr && bits == 8) return InvalidArgument(path + ": EXR is half or float");

  cv::Mat data = pixels.isContinuous() ? pixels : pixels.clone();
  OIIO::TypeDesc type = OIIO::TypeDesc::UINT8;
  if (exr) {
    type = bits == 32 ? OIIO::TypeDesc::FLOAT : OIIO::TypeDesc::HALF;
  } else {
    // Display formats: clamp to [0, 1] (OIIO would too, but NaN must not reach the encoder).
    cv::Mat clamped = data.clone();
    cv::patchNaNs(clamped, 0.0);
    cv::min(cv::max(clamped, 0.0), 1.0, data);
    type = bits == 8    ? OIIO::TypeDesc::UINT8
           : bits == 16 ? OIIO::TypeDesc::UINT16
                        : OIIO::TypeDesc::FLOAT;
  }
  const int channels = data.channels();
  OIIO::ImageSpec spec(data.cols, data.rows, channels, type);
  if (channels == 1) {
    spec.channelnames = {"Y"};
  } else if (channels == 3) {
    spec.channelnames = {"R", "G", "B"};
  } else {
    spec.channelnames = {"R", "G", "B", "A"};
    spec.alpha_channel = 3;
    if (!exr) spec.attribute("oiio:UnassociatedAlpha", 1);
  }
  if (exr) spec.attribute("compression", "zip");
  if (jpeg) spec.attribute("Compression", "jpeg:95");

  PendingFile pending(path);
  auto output = OIIO::ImageOutput::create(pending.temp_path());
  if (!output) {
    return Unsupported(path + ": cannot write this format (" + internal::OneLine(OIIO::geterror()) +
                       ")");
  }
  if (!output->open(pending.temp_path(), spec)) {
    return IoError(path + ": cannot open for writing (" + internal::OneLine(output->geterror()) +
                   ")");
  }
  if (!output->write_image(OIIO::TypeDesc::FLOAT, data.data)) {
    return IoError(path + ": write failed (" + internal::OneLine(output->geterror()) + ")");
  }
  if (!output->close()) {
    return IoError(path + ": write failed (" + internal::OneLine(output->geterror()) + ")");
  }
  return pending.Commit();
}

}  // namespace nrt
