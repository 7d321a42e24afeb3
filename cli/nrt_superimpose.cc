// nrt-superimpose: writes text onto a tracked near-regular texture, so that it folds, moves and
// is lit with the surface.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include <CLI/CLI.hpp>

#include "cli/common/tool.h"
#include "cli/editing_session.h"
#include "core/color.h"
#include "editing/lattice_texture.h"
#include "editing/text_render.h"

namespace nrt::cli {
namespace {

constexpr const char* kTool = "nrt-superimpose";

constexpr const char* kExamples = R"txt(
Examples:
  nrt-superimpose shirt.mp4 --lattice lattice.json --text USA -o out.mp4
  nrt-superimpose shirt.mp4 --texton "$(cat init.txt)" --text "No. 7" --at -2,-1 --height 2 -o out.mp4
  nrt-superimpose flag.mp4 --lattice l.json --text HELLO --color "#ff3020" --font F.ttf -o out.mp4 --exr exr/out.####.exr

The text's top-left corner is corner c1 of texton --at I,J and its capital letters are --height
textons tall. It is rendered with FreeType (OpenImageIO) in lattice space, then warped, lit by
the surface's shading and composited like a texture; occluders stay in front. --color is the
text's colour (sRGB) under the surface's usual light.
)txt";

StatusOr<cv::Vec3f> ParseColour(const std::string& text) {
  unsigned r = 0, g = 0, b = 0;
  char extra = 0;
  if (text.size() != 7 || std::sscanf(text.c_str(), "#%2x%2x%2x%c", &r, &g, &b, &extra) != 3) {
    return InvalidArgument("--color expects #RRGGBB, got \"" + text + "\"");
  }
  return cv::Vec3f(SrgbToLinear(r / 255.0f), SrgbToLinear(g / 255.0f), SrgbToLinear(b / 255.0f));
}

int Main(int argc, char** argv) {
  CLI::App app("Superimposes text on a tracked near-regular texture, following its folds, "
               "shading and occluders.",
               kTool);
  app.footer(kExamples);
  EditFlags flags;
  std::string text, font = DefaultFontPath(), at_text = "0,0", colour_text = "#F7F2E0";
  double height_textons = 1.0;
  AddEditFlags(app, &flags);
  app.add_option("--text", text, "Text to write (UTF-8, one line)")->required();
  app.add_option("--font", font, "TrueType/OpenType font file")->capture_default_str();
  app.add_option("--at", at_text, "I,J: texton whose corner c1 is the text's top-left")
      ->capture_default_str();
  app.add_option("--height", height_textons, "Capital height in textons")
      ->check(CLI::Range(0.05, 1000.0))
      ->capture_default_str();
  app.add_option("--color", colour_text, "Text colour #RRGGBB (sRGB)")->capture_default_str();
  app.set_version_flag("--version", VersionString());
  if (auto code = ParseCommandLine(app, kTool, argc, argv)) return *code;

  auto at = ParseIntPair(at_text, "--at");
  if (!at.ok()) return Fail(kTool, at.status());
  auto colour = ParseColour(colour_text);
  if (!colour.ok()) return Fail(kTool, colour.status());
  // Fail on a missing font or text without glyphs before any work.
  if (auto probe = RenderTextAlpha(text, font, 16); !probe.ok()) {
    const Status& s = probe.status();
    // A font without the glyphs is bad input (exit 1); an empty --text is bad usage (2).
    return Fail(kTool, text.empty() ? s : Status(s.code() == StatusCode::kInvalidArgument
                                                     ? StatusCode::kUnsupported
                                                     : s.code(),
                                                 s.message()));
  }

  return RunEdit(kTool, flags, [&](int, const LatticeSequence& lattices) -> StatusOr<LatticeTexture> {
    // Twice the on-screen resolution, so the matte never limits sharpness (mip-mapped down).
    const double side = MeanTextonSidePx(lattices);
    const int height_px = std::clamp(static_cast<int>(std::lround(height_textons * side * 2)), 8, 2048);
    NRT_ASSIGN_OR_RETURN(const cv::Mat alpha, RenderTextAlpha(text, font, height_px));
    cv::Mat rgba(alpha.size(), CV_32FC4);
    for (int y = 0; y < alpha.rows; ++y) {
      for (int x = 0; x < alpha.cols; ++x) {
        const float a = alpha.at<float>(y, x);
        rgba.at<cv::Vec4f>(y, x) = cv::Vec4f((*colour)[0] * a, (*colour)[1] * a, (*colour)[2] * a, a);
      }
    }
    TexturePlacement placement;
    placement.periodic = false;
    placement.origin_a = at->first;
    placement.origin_b = at->second;
    placement.span_b = height_textons;  // The rendered box, as nrt-synth lays it.
    placement.span_a = placement.span_b * alpha.cols / alpha.rows;
    return LatticeTexture::Create(rgba, placement);
  });
}

}  // namespace
}  // namespace nrt::cli

int main(int argc, char** argv) { return nrt::cli::Main(argc, argv); }
