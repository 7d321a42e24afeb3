#include "synth/pattern.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "core/check.h"
#include "core/color.h"

namespace nrt::synth {
namespace {

constexpr int kDrawScale = 4;  // Tiles are drawn at 4x and area-filtered down.
constexpr int kShift = 4;      // Sub-pixel bits for cv drawing calls.

cv::Scalar Srgb8(double r, double g, double b) {  // sRGB in [0, 1] -> OpenCV BGR 8-bit scalar.
  return cv::Scalar(b * 255.0, g * 255.0, r * 255.0);
}

cv::Point Fixed(double x, double y) {
  return cv::Point(static_cast<int>(std::lround(x * (1 << kShift))),
                   static_cast<int>(std::lround(y * (1 << kShift))));
}

// 8-bit BGR sRGB drawing canvas -> CV_32FC3 linear RGB tile of tile_px.
cv::Mat CanvasToLinearTile(const cv::Mat& canvas_bgr8, int tile_px) {
  cv::Mat rgb8, rgbf;
  cv::cvtColor(canvas_bgr8, rgb8, cv::COLOR_BGR2RGB);
  rgb8.convertTo(rgbf, CV_32F, 1.0 / 255.0);
  cv::Mat linear = SrgbToLinearExact(rgbf), tile;
  cv::resize(linear, tile, cv::Size(tile_px, tile_px), 0, 0, cv::INTER_AREA);
  return tile;
}

cv::Mat MaskToTile(const cv::Mat& mask8, int tile_px) {
  cv::Mat f, tile;
  mask8.convertTo(f, CV_32F, 1.0 / 255.0);
  cv::resize(f, tile, cv::Size(tile_px, tile_px), 0, 0, cv::INTER_AREA);
  return tile;
}

cv::Mat MakeChecker(int tile_px) {
  // Exact quadrants, no drawing filter needed (odd tile sizes split the middle column).
  const cv::Vec3f light(SrgbToLinear(0.92f), SrgbToLinear(0.90f), SrgbToLinear(0.86f));
  const cv::Vec3f dark(SrgbToLinear(0.10f), SrgbToLinear(0.13f), SrgbToLinear(0.22f));
  cv::Mat tile(tile_px, tile_px, CV_32FC3);
  const double half = tile_px / 2.0;
  for (int y = 0; y < tile_px; ++y) {
    for (int x = 0; x < tile_px; ++x) {
      // Fraction of the pixel in the left half / top half.
      const double fx = std::clamp(half - x, 0.0, 1.0);
      const double fy = std::clamp(half - y, 0.0, 1.0);
      const double w_light = fx * fy + (1 - fx) * (1 - fy);
      tile.at<cv::Vec3f>(y, x) = light * static_cast<float>(w_light) +
                                 dark * static_cast<float>(1.0 - w_light);
    }
  }
  return tile;
}

cv::Mat MakePlaid(int tile_px) {
  struct Band {
    double width;
    cv::Vec3d srgb;
  };
  // One repeat of a tartan sett; widths sum to 1.
  const std::array<Band, 7> bands = {{{0.30, {0.62, 0.08, 0.10}},
                                      {0.06, {0.95, 0.85, 0.30}},
                                      {0.14, {0.62, 0.08, 0.10}},
                                      {0.20, {0.08, 0.16, 0.40}},
                                      {0.04, {0.92, 0.92, 0.92}},
                                      {0.20, {0.05, 0.28, 0.12}},
                                      {0.06, {0.08, 0.16, 0.40}}}};
  const int n = tile_px * kDrawScale;
  std::vector<cv::Vec3d> line(n);
  double start = 0;
  for (const Band& band : bands) {
    const int x0 = static_cast<int>(std::lround(start * n));
    const int x1 = static_cast<int>(std::lround((start + band.width) * n));
    for (int x = x0; x < std::min(x1, n); ++x) line[x] = band.srgb;
    start += band.width;
  }
  cv::Mat canvas(n, n, CV_8UC3);
  for (int y = 0; y < n; ++y) {
    for (int x = 0; x < n; ++x) {
      // Twill weave: alternate warp and weft threads in a diagonal pattern, slightly darkened
      // where the crossing colours differ.
      const bool warp = ((x * 24 / n + y * 24 / n) / 2) % 2 == 0;  // 1/24-texton threads.
      const cv::Vec3d c = warp ? line[x] * 0.55 + line[y] * 0.45 : line[y] * 0.55 + line[x] * 0.45;
      canvas.at<cv::Vec3b>(y, x) = cv::Vec3b(cv::saturate_cast<uchar>(c[2] * 255),
                                             cv::saturate_cast<uchar>(c[1] * 255),
                                             cv::saturate_cast<uchar>(c[0] * 255));
    }
  }
  return CanvasToLinearTile(canvas, tile_px);
}

cv::Mat MakeDots(int tile_px) {
  const int n = tile_px * kDrawScale;
  cv::Mat canvas(n, n, CV_8UC3, Srgb8(0.85, 0.80, 0.62));
  cv::circle(canvas, Fixed(0.5 * n, 0.5 * n), static_cast<int>(0.3 * n * (1 << kShift)),
             Srgb8(0.12, 0.30, 0.55), cv::FILLED, cv::LINE_AA, kShift);
  return CanvasToLinearTile(canvas, tile_px);
}

// Draws `draw(offset)` at the 9 periodic offsets so shapes wrap across tile edges.
template <typename F>
void DrawWrapped(int n, F draw) {
  for (int dy = -1; dy <= 1; ++dy)
    for (int dx = -1; dx <= 1; ++dx) draw(cv::Point2d(dx * n, dy * n));
}

cv::Mat MakeMotif(int tile_px, uint64_t seed) {
  cv::RNG rng(seed * 0x9E3779B97F4A7C15ull + 17);
  const int n = tile_px * kDrawScale;
  auto random_colour = [&rng]() {
    return Srgb8(rng.uniform(0.05, 0.95), rng.uniform(0.05, 0.95), rng.uniform(0.05, 0.95));
  };
  cv::Mat canvas(n, n, CV_8UC3, Srgb8(rng.uniform(0.3, 0.7), rng.uniform(0.3, 0.7),
                                      rng.uniform(0.3, 0.7)));
  const int num_shapes = 6;
  for (int k = 0; k < num_shapes; ++k) {
    const int type = rng.uniform(0, 3);
    const cv::Scalar colour = random_colour();
    const cv::Point2d c(rng.uniform(0.0, 1.0) * n, rng.uniform(0.0, 1.0) * n);
    const double size = rng.uniform(0.10, 0.28) * n;
    const double angle = rng.uniform(0.0, CV_PI);
    const double aspect = rng.uniform(0.3, 1.0);
    DrawWrapped(n, [&](const cv::Point2d& o) {
      if (type == 0) {
        cv::ellipse(canvas, Fixed(c.x + o.x, c.y + o.y),
                    cv::Size(static_cast<int>(size * (1 << kShift)),
                             static_cast<int>(size * aspect * (1 << kShift))),
                    angle * 180 / CV_PI, 0, 360, colour, cv::FILLED, cv::LINE_AA, kShift);
      } else {
        const int corners = type == 1 ? 4 : 3;
        std::vector<cv::Point> poly;
        for (int v = 0; v < corners; ++v) {
          // Irregular polygons: each vertex at its own radius, so no shape is symmetric.
          const double phi = angle + 2 * CV_PI * v / corners;
          const double r = size * (v == 0 ? 1.0 : aspect + 0.2 * v);
          poly.push_back(Fixed(c.x + o.x + r * std::cos(phi), c.y + o.y + r * std::sin(phi)));
        }
        cv::fillPoly(canvas, std::vector<std::vector<cv::Point>>{poly}, colour, cv::LINE_AA,
                     kShift);
      }
    });
  }
  // A fixed asymmetric mark (an "L" near one corner) so no tile is rotation-symmetric.
  const double u = n / 16.0;
  std::vector<cv::Point> ell = {Fixed(2 * u, 2 * u), Fixed(6 * u, 2 * u), Fixed(6 * u, 3 * u),
                                Fixed(3 * u, 3 * u), Fixed(3 * u, 7 * u), Fixed(2 * u, 7 * u)};
  cv::fillPoly(canvas, std::vector<std::vector<cv::Point>>{ell}, Srgb8(0.98, 0.98, 0.95),
               cv::LINE_AA, kShift);
  return CanvasToLinearTile(canvas, tile_px);
}

void MakeSprite(int tile_px, cv::RNG& rng, cv::Mat* tile, cv::Mat* mask) {
  const int n = tile_px * kDrawScale;
  const cv::Scalar ground = Srgb8(0.42 + rng.uniform(-0.03, 0.03), 0.46, 0.36);
  cv::Mat canvas(n, n, CV_8UC3, ground);
  cv::Mat figure(n, n, CV_8UC1, cv::Scalar(0));
  const cv::Scalar shirt = Srgb8(rng.uniform(0.1, 0.95), rng.uniform(0.1, 0.9),
                                 rng.uniform(0.1, 0.95));
  const std::array<cv::Scalar, 3> skins = {Srgb8(0.95, 0.78, 0.62), Srgb8(0.72, 0.52, 0.38),
                                           Srgb8(0.45, 0.30, 0.22)};
  const cv::Scalar skin = skins[rng.uniform(0, 3)];
  const double body_w = rng.uniform(0.16, 0.24), body_h = rng.uniform(0.22, 0.30);
  const double head_r = rng.uniform(0.10, 0.13);
  const double lean = rng.uniform(-12.0, 12.0);
  auto draw = [&](cv::Mat& img, const cv::Scalar& body_colour, const cv::Scalar& head_colour) {
    cv::ellipse(img, Fixed(0.5 * n, 0.64 * n),
                cv::Size(static_cast<int>(body_w * n * (1 << kShift)),
                         static_cast<int>(body_h * n * (1 << kShift))),
                lean, 0, 360, body_colour, cv::FILLED, cv::LINE_AA, kShift);
    cv::circle(img, Fixed((0.5 + lean * 0.004) * n, 0.26 * n),
               static_cast<int>(head_r * n * (1 << kShift)), head_colour, cv::FILLED, cv::LINE_AA,
               kShift);
  };
  draw(canvas, shirt, skin);
  draw(figure, cv::Scalar(255), cv::Scalar(255));
  // A darker hair cap makes the head's orientation visible.
  cv::ellipse(canvas, Fixed((0.5 + lean * 0.004) * n, 0.23 * n),
              cv::Size(static_cast<int>(head_r * n * (1 << kShift)),
                       static_cast<int>(head_r * 0.6 * n * (1 << kShift))),
              0, 180, 360, Srgb8(0.12, 0.08, 0.05), cv::FILLED, cv::LINE_AA, kShift);
  *tile = CanvasToLinearTile(canvas, tile_px);
  *mask = MaskToTile(figure, tile_px);
}

}  // namespace

const char* PatternKindName(PatternKind kind) {
  switch (kind) {
    case PatternKind::kChecker: return "checker";
    case PatternKind::kPlaid: return "plaid";
    case PatternKind::kDots: return "dots";
    case PatternKind::kMotif: return "motif";
    case PatternKind::kImage: return "image";
    case PatternKind::kSprites: return "sprites";
  }
  return "?";
}

std::optional<PatternKind> ParsePatternKind(const std::string& name) {
  for (PatternKind k : {PatternKind::kChecker, PatternKind::kPlaid, PatternKind::kDots,
                        PatternKind::kMotif, PatternKind::kImage, PatternKind::kSprites}) {
    if (name == PatternKindName(k)) return k;
  }
  return std::nullopt;
}

Status PatternOptions::Validate() const {
  if (tile_px < 8 || tile_px > 1024) {
    return InvalidArgument("PatternOptions.tile_px = " + std::to_string(tile_px) +
                           ", must be in [8, 1024]");
  }
  if (kind == PatternKind::kImage) {
    if (image_linear.empty()) {
      return InvalidArgument("PatternOptions.image_linear is empty, the image pattern needs a tile");
    }
    if (image_linear.type() != CV_32FC3 || image_linear.cols < 2 || image_linear.rows < 2) {
      return InvalidArgument("PatternOptions.image_linear must be CV_32FC3, at least 2x2");
    }
  }
  return Status::Ok();
}

StatusOr<Pattern> Pattern::Create(const PatternOptions& options) {
  NRT_RETURN_IF_ERROR(options.Validate());
  Pattern p;
  p.kind_ = options.kind;
  p.seed_ = options.seed;
  switch (options.kind) {
    case PatternKind::kChecker: p.tiles_.push_back(MakeChecker(options.tile_px)); break;
    case PatternKind::kPlaid: p.tiles_.push_back(MakePlaid(options.tile_px)); break;
    case PatternKind::kDots: p.tiles_.push_back(MakeDots(options.tile_px)); break;
    case PatternKind::kMotif: p.tiles_.push_back(MakeMotif(options.tile_px, options.seed)); break;
    case PatternKind::kImage: p.tiles_.push_back(options.image_linear.clone()); break;
    case PatternKind::kSprites: {
      cv::RNG rng(options.seed * 0xD1B54A32D192ED03ull + 5);
      for (int v = 0; v < 4; ++v) {
        cv::Mat tile, mask;
        MakeSprite(options.tile_px, rng, &tile, &mask);
        p.tiles_.push_back(tile);
        p.masks_.push_back(mask);
      }
      break;
    }
  }
  return p;
}

StatusOr<Pattern> Pattern::FromTile(const cv::Mat& tile_linear) {
  PatternOptions options;
  options.kind = PatternKind::kImage;
  options.image_linear = tile_linear;
  return Create(options);
}

int Pattern::VariantOf(int i, int j) const {
  if (tiles_.size() <= 1) return 0;
  uint64_t h = seed_ * 0x9E3779B97F4A7C15ull;
  h ^= static_cast<uint64_t>(static_cast<uint32_t>(i)) * 0xBF58476D1CE4E5B9ull;
  h ^= static_cast<uint64_t>(static_cast<uint32_t>(j)) * 0x94D049BB133111EBull;
  h ^= h >> 31;
  h *= 0xBF58476D1CE4E5B9ull;
  h ^= h >> 29;
  return static_cast<int>(h % tiles_.size());
}

void SampleTilePeriodic(const cv::Mat& tile, double a, double b, float* out) {
  NRT_DCHECK(tile.depth() == CV_32F);
  const int w = tile.cols, h = tile.rows, ch = tile.channels();
  // Continuous tile coordinates with pixel centres at p + 0.5; u in [-0.5, w - 0.5], so the
  // neighbours wrap by at most one tile (no modulo in this hot path).
  const double u = (a - std::floor(a)) * w - 0.5;
  const double v = (b - std::floor(b)) * h - 0.5;
  int x0 = static_cast<int>(std::floor(u)), y0 = static_cast<int>(std::floor(v));
  const float tu = static_cast<float>(u - x0), tv = static_cast<float>(v - y0);
  int x1 = x0 + 1, y1 = y0 + 1;
  if (x0 < 0) x0 += w;
  if (x1 >= w) x1 -= w;
  if (y0 < 0) y0 += h;
  if (y1 >= h) y1 -= h;
  const float* r0 = tile.ptr<float>(y0);
  const float* r1 = tile.ptr<float>(y1);
  const float w00 = (1 - tu) * (1 - tv), w10 = tu * (1 - tv), w01 = (1 - tu) * tv, w11 = tu * tv;
  const float* p00 = r0 + x0 * ch;
  const float* p10 = r0 + x1 * ch;
  const float* p01 = r1 + x0 * ch;
  const float* p11 = r1 + x1 * ch;
  for (int c = 0; c < ch; ++c) out[c] = p00[c] * w00 + p10[c] * w10 + p01[c] * w01 + p11[c] * w11;
}

cv::Vec3f Pattern::Albedo(double a, double b) const {
  const int variant =
      tiles_.size() <= 1
          ? 0
          : VariantOf(static_cast<int>(std::floor(a)), static_cast<int>(std::floor(b)));
  cv::Vec3f out;
  SampleTilePeriodic(tiles_[variant], a, b, out.val);
  return out;
}

float Pattern::FigureMask(double a, double b) const {
  if (masks_.empty()) return 0.0f;
  const int variant = VariantOf(static_cast<int>(std::floor(a)), static_cast<int>(std::floor(b)));
  float m = 0;
  SampleTilePeriodic(masks_[variant], a, b, &m);
  return m;
}

cv::Mat RenderFlatTexton(const Pattern& pattern, int i, int j, int w, int h, int s) {
  NRT_CHECK(w > 0 && h > 0 && s > 0);
  cv::Mat linear(h, w, CV_32FC3);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      cv::Vec3f sum(0, 0, 0);
      for (int sy = 0; sy < s; ++sy)
        for (int sx = 0; sx < s; ++sx)
          sum += pattern.Albedo(i + (x + (sx + 0.5) / s) / w, j + (y + (sy + 0.5) / s) / h);
      linear.at<cv::Vec3f>(y, x) = sum * (1.0f / (s * s));
    }
  }
  return LinearToSrgbExact(linear);
}

cv::Mat MakeBackground(int width, int height, uint64_t seed) {
  NRT_CHECK(width > 0 && height > 0);
  cv::RNG rng(seed * 0x2545F4914F6CDD1Dull + 99);
  cv::Mat acc(height, width, CV_32FC3, cv::Scalar::all(0));
  double weight = 1.0, total = 0.0;
  for (int octave = 0; octave < 5; ++octave) {
    // Grid sizes that are not multiples of each other, so nothing lines up periodically.
    const int gx = 3 + octave * 5 + octave * octave * 3, gy = 2 + octave * 3 + octave * octave * 2;
    cv::Mat grid(gy, gx, CV_32FC3), up;
    rng.fill(grid, cv::RNG::UNIFORM, 0.0, 1.0);
    cv::resize(grid, up, acc.size(), 0, 0, cv::INTER_CUBIC);
    cv::scaleAdd(up, weight, acc, acc);
    total += weight;
    weight *= 0.55;
  }
  acc.convertTo(acc, CV_32F, 1.0 / total);
  // Map to muted mid tones (sRGB 0.2 .. 0.7) with a warm-grey bias, then linearise.
  cv::Mat mixed, encoded;
  cv::transform(acc, mixed, cv::Matx33f(0.5f, 0.3f, 0.2f, 0.3f, 0.5f, 0.2f, 0.2f, 0.3f, 0.5f));
  mixed.convertTo(encoded, CV_32F, 0.9, -0.2);
  cv::max(encoded, 0.0, encoded);
  cv::min(encoded, 1.0, encoded);
  encoded.convertTo(encoded, CV_32F, 0.6, 0.15);
  return SrgbToLinearExact(encoded);
}

}  // namespace nrt::synth
