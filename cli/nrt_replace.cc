// nrt-replace: re-textures a tracked near-regular texture, keeping its folds, shading and
// occluders.
#include <cstdio>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "cli/common/tool.h"
#include "cli/editing_session.h"
#include "editing/lattice_texture.h"
#include "editing/media.h"

namespace nrt::cli {
namespace {

constexpr const char* kTool = "nrt-replace";

constexpr const char* kExamples = R"txt(
Examples:
  nrt-replace shirt.mp4 --lattice lattice.json --texture plaid.png -o out.mp4
  nrt-replace shirt.mp4 --texton "$(cat init.txt)" --preset cloth --texture plaid.png -o out.mp4
  nrt-replace shot.mp4 --lattice l.json --texture logo.png --span 4,2 -o out.mp4 --exr exr/out.####.exr
  nrt-replace legs.mp4 --lattice left.json --texture a.png --lattice right.json --texture b.png -o out.mp4

One copy of the texture covers --span textons (default 1: lattice coordinates (a, b) sample the
texture at ((a mod 1) W, (b mod 1) H), nrt-synth's convention). The texture is linearised, laid
in lattice coordinates, lit by the shading measured on the surface and composited in linear
light; pixels that do not look like the pattern (occluders, the sheet folded over itself) keep
their colour, and so do those under the texture's transparent parts where it has alpha (a logo,
lace). EXR frames hold the composite R,G,B,A, the ST map st.u/st.v (float, Nuke's
convention: normalised, origin bottom-left) into the texture, the shading gain shading.R/G/B
and the insert's matte matte.A, ZIP-compressed.
)txt";

StatusOr<std::pair<double, double>> ParseSpan(const std::string& text) {
  double sx = 0, sy = 0;
  char comma = 0, extra = 0;
  const int n = std::sscanf(text.c_str(), "%lf%c%lf%c", &sx, &comma, &sy, &extra);
  if (n == 1) sy = sx;
  if (!((n == 1) || (n == 3 && comma == ',')) || !(sx > 0) || !(sy > 0)) {
    return InvalidArgument("--span expects SX or SX,SY (textons, > 0), got \"" + text + "\"");
  }
  return std::pair<double, double>(sx, sy);
}

int Main(int argc, char** argv) {
  CLI::App app("Replaces a tracked near-regular texture with another texture, keeping its "
               "folds, shading and occluders.",
               kTool);
  app.footer(kExamples);
  EditFlags flags;
  std::vector<std::string> textures;
  std::string span_text = "1";
  // Half a mip level sharper than the footprint: trilinear filtering over-blurs, and -0.5 is
  // closest to a 4 x 4 box-filtered render (measured on nrt-synth's cloth).
  double lod_bias = -0.5;
  AddEditFlags(app, &flags);
  app.add_option("--texture", textures,
                 "Replacement texture (PNG, JPEG, TIFF, EXR); one for all patches or one per --lattice")
      ->required();
  app.add_option("--span", span_text, "Textons one copy of the texture covers: SX or SX,SY")
      ->capture_default_str();
  app.add_option("--lod-bias", lod_bias, "Texture mip level bias (negative = sharper)")
      ->check(CLI::Range(-2.0, 2.0))
      ->capture_default_str();
  app.set_version_flag("--version", VersionString());
  if (auto code = ParseCommandLine(app, kTool, argc, argv)) return *code;

  auto span = ParseSpan(span_text);
  if (!span.ok()) return Fail(kTool, span.status());
  const size_t patches = flags.lattices.empty() ? 1 : flags.lattices.size();
  if (textures.size() != 1 && textures.size() != patches) {
    return Fail(kTool, InvalidArgument("give one --texture for all patches or one per --lattice (" +
                                       std::to_string(patches) + ")"));
  }
  // Read the textures before any work, so a bad one fails at once.
  std::vector<cv::Mat> images;
  for (const std::string& path : textures) {
    auto image = ReadTextureLinear(path);
    if (!image.ok()) {
      const Status& s = image.status();
      return Fail(kTool, s.code() == StatusCode::kInvalidArgument ? CorruptData(s.message()) : s);
    }
    images.push_back(*image);
  }
  TexturePlacement placement;
  placement.span_a = span->first;
  placement.span_b = span->second;
  placement.lod_bias = lod_bias;
  return RunEdit(kTool, flags, [&](int patch, const LatticeSequence&) -> StatusOr<LatticeTexture> {
    const cv::Mat& image = images[images.size() == 1 ? 0 : patch];
    auto texture = LatticeTexture::Create(image, placement);
    if (!texture.ok()) return InvalidArgument(textures[images.size() == 1 ? 0 : patch] + ": " +
                                              texture.status().message());
    return texture;
  });
}

}  // namespace
}  // namespace nrt::cli

int main(int argc, char** argv) { return nrt::cli::Main(argc, argv); }
