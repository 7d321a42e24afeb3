#include "editing/text_render.h"

#include <OpenImageIO/imagebuf.h>
#include <OpenImageIO/imagebufalgo.h>

#include <cmath>
#include <filesystem>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <string>

namespace nrt {
namespace {

// Font size (pixels per em, FreeType's unit) whose capital H is `cap_px` tall.
StatusOr<int> FontSizeForCapHeight(const std::string& font_path, int cap_px) {
  constexpr int kProbeSize = 200;
  const OIIO::ROI box = OIIO::ImageBufAlgo::text_size("H", kProbeSize, font_path);
  if (!box.defined() || box.height() <= 0) {
    return InvalidArgument(font_path + ": cannot measure glyphs (not a usable font?)");
  }
  return std::max(
      1, static_cast<int>(std::lround(static_cast<double>(cap_px) * kProbeSize / box.height())));
}

}  // namespace

std::string DefaultFontPath() { return "/usr/share/fonts/truetype/dejavu/DejaVuSans-Bold.ttf"; }

StatusOr<cv::Mat> RenderTextAlpha(const std::string& text,
                                  const std::string& font_path,
                                  int height_px) {
  if (text.empty()) return InvalidArgument("text to render is empty");
  if (height_px < 4 || height_px > 4096) {
    return InvalidArgument("text height " + std::to_string(height_px) +
                           " px, must be in [4, 4096]");
  }
  std::error_code ec;
  if (!std::filesystem::is_regular_file(font_path, ec)) {
    return NotFound(font_path + ": font file not found");
  }
  NRT_ASSIGN_OR_RETURN(const int font_size, FontSizeForCapHeight(font_path, height_px));
  const OIIO::ROI box = OIIO::ImageBufAlgo::text_size(text, font_size, font_path);
  if (!box.defined() || box.width() <= 0 || box.height() <= 0) {
    return InvalidArgument("no glyphs for \"" + text + "\" in font " + font_path);
  }
  // text_size gives the extent relative to the origin on the baseline; leave a margin for
  // anti-aliasing and crop to the touched pixels afterwards.
  const int margin = 2 + font_size / 8;
  const int width = box.width() + 2 * margin;
  const int height = box.height() + 2 * margin;
  OIIO::ImageBuf canvas(OIIO::ImageSpec(width, height, 1, OIIO::TypeDesc::FLOAT));
  OIIO::ImageBufAlgo::zero(canvas);
  const float white[1] = {1.0f};
  if (!OIIO::ImageBufAlgo::render_text(
          canvas, margin - box.xbegin, margin - box.ybegin, text, font_size, font_path, white)) {
    return InvalidArgument(font_path + ": cannot render \"" + text + "\" (" + canvas.geterror() +
                           ")");
  }
  cv::Mat alpha(height, width, CV_32FC1);
  if (!canvas.get_pixels(
          OIIO::ROI(0, width, 0, height, 0, 1, 0, 1), OIIO::TypeDesc::FLOAT, alpha.data)) {
    return Internal("text render: cannot read back pixels");
  }
  cv::min(cv::max(alpha, 0.0), 1.0, alpha);
  cv::Mat touched = alpha > 0.0f;
  const cv::Rect tight = cv::boundingRect(touched);
  if (tight.area() == 0) {
    return InvalidArgument("no glyphs for \"" + text + "\" in font " + font_path);
  }
  return alpha(tight).clone();
}

}  // namespace nrt
