// Text as an alpha matte, rendered with FreeType through OpenImageIO, for superimposing text on a
// tracked texture (render in texture space, then warp with the lattice so it folds with the
// cloth).
#pragma once

#include <opencv2/core.hpp>
#include <string>

#include "core/status.h"

namespace nrt {

// The font nrt ships with (Debian fonts-dejavu-core), so renders match across machines.
std::string DefaultFontPath();  // "/usr/share/fonts/truetype/dejavu/DejaVuSans-Bold.ttf"

// Renders one line of UTF-8 `text` as anti-aliased coverage: a CV_32FC1 image with values in
// [0, 1] (1 = inside a glyph), cropped tightly to the pixels the glyphs touch (no margin).
// `height_px` is the cap height: a capital "H" of the font is height_px pixels tall (to within a
// pixel of anti-aliasing), so "USA" is height_px tall; descenders and accents extend beyond it.
// Errors: NotFound for a missing font file, InvalidArgument for empty text, height_px outside
// [4, 4096], or text that renders no glyph pixels ("no glyphs for \" \" in font F").
// Thread-safe.
StatusOr<cv::Mat> RenderTextAlpha(const std::string& text,
                                  const std::string& font_path,
                                  int height_px);

}  // namespace nrt
