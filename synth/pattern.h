// Albedo patterns of the synthetic benchmark, in lattice coordinates.
//
// Lattice coordinates (a, b): texton (i, j) covers [i, i+1) x [j, j+1). A pattern is one tile per
// texton (a few variants for sprites), stored in linear light (the tiles are designed as
// sRGB-encoded albedo and linearised with core/color.h). Lattice coordinates (a, b) sample a tile
// of W x H pixels at ((a mod 1) * W, (b mod 1) * H), pixel p covering [p, p+1), bilinearly and
// periodically. Patterns are immutable after Create() and safe to share between threads.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "core/status.h"

namespace nrt::synth {

enum class PatternKind {
  kChecker,  // Two colours, 2 x 2 squares per texton.
  kPlaid,    // Multi-colour stripes in both directions (tartan-like), one repeat per texton.
  kDots,     // One disc per texton.
  kMotif,    // A seeded random tile of shapes, clearly asymmetric.
  kImage,    // A user tile image, one copy per texton.
  kSprites,  // Person-like figures on ground, a few seeded variants picked per texton (crowd).
};

const char* PatternKindName(PatternKind kind);
std::optional<PatternKind> ParsePatternKind(const std::string& name);

struct PatternOptions {
  // Which pattern.
  PatternKind kind = PatternKind::kChecker;
  // Resolution of one texton's tile, px per side (analytic kinds). Range [8, 1024].
  int tile_px = 128;
  // Seed for kMotif and kSprites; the same seed gives the same tiles.
  uint64_t seed = 1;
  // kImage: the tile, CV_32FC3 linear RGB (e.g. editing::ReadImageLinear). Any size >= 2x2.
  cv::Mat image_linear;

  Status Validate() const;
};

class Pattern {
 public:
  static StatusOr<Pattern> Create(const PatternOptions& options);

  // A pattern made from a given linear tile (replacement textures).
  static StatusOr<Pattern> FromTile(const cv::Mat& tile_linear);

  PatternKind kind() const { return kind_; }

  // Linear RGB albedo at lattice coordinates (a, b).
  cv::Vec3f Albedo(double a, double b) const;

  // Coverage in [0, 1] of the figure at (a, b) (kSprites; 0 for other kinds). Crowd scenes cast
  // shadows with it.
  float FigureMask(double a, double b) const;

  // Which tile variant texton (i, j) uses.
  int VariantOf(int i, int j) const;

  // The linear tile of one variant.
  const cv::Mat& Tile(int variant = 0) const { return tiles_[variant]; }
  int NumVariants() const { return static_cast<int>(tiles_.size()); }

 private:
  PatternKind kind_ = PatternKind::kChecker;
  uint64_t seed_ = 1;
  std::vector<cv::Mat> tiles_;  // CV_32FC3 linear.
  std::vector<cv::Mat> masks_;  // CV_32FC1, kSprites only.
};

// Bilinear, periodic sample of a CV_32FC3 or CV_32FC1 tile at lattice coordinates (a, b), as
// described at the top of this file. Returns channel values in out[0..channels).
void SampleTilePeriodic(const cv::Mat& tile, double a, double b, float* out);

// Texton (i, j) of `pattern` rendered flat and unshaded into a w x h template, sRGB-encoded
// CV_32FC3, area-filtered with s x s stratified samples per pixel. Template pixel (x, y) (centre
// at integers) covers lattice coordinates [i + x/w, i + (x+1)/w) x [j + y/h, j + (y+1)/h), so the
// template's corners (-0.5, -0.5), (w-0.5, -0.5), (-0.5, h-0.5), (w-0.5, h-0.5) are c1..c4.
cv::Mat RenderFlatTexton(const Pattern& pattern, int i, int j, int w, int h, int s = 4);

// A non-periodic background (smooth multi-octave colour noise), linear CV_32FC3, width x height.
cv::Mat MakeBackground(int width, int height, uint64_t seed);

}  // namespace nrt::synth
