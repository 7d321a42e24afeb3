// The lattice model shared by tracking, editing and evaluation.
//
// Coordinates are image pixels with pixel centres at integer coordinates (OpenCV's convention),
// in frames as a player shows them (rotation metadata applied).
//
// Texton (i, j) is the lattice cell whose corners are the lattice points (i, j), (i+1, j),
// (i, j+1), (i+1, j+1); `quad` lists them in that order. These are the paper's c1, c2, c3, c4
// (Lin & Liu 2007, Sec. 4.1): t1 runs from c1 to c2, t2 from c1 to c3, and the texton is the two
// triangles (c1, c2, c3) and (c2, c3, c4). Texton (0, 0) is the one the user marks.
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <opencv2/core.hpp>

namespace nrt {

// A texton counts as visible from this visibility on (nrt-lattice v1).
inline constexpr double kVisibleThreshold = 0.5;

// Tightly coupled textons share corners with their neighbours (cloth, wallpaper); loosely
// coupled ones move on their own (a crowd, a pattern under water). Paper Sec. 3, Fig. 2.
enum class Coupling { kTight, kLoose };

const char* CouplingName(Coupling coupling);
std::optional<Coupling> ParseCoupling(const std::string& name);

// The four corners of a texton: c1, c2, c3, c4 (lattice points (i,j), (i+1,j), (i,j+1),
// (i+1,j+1)), px.
using Quad = std::array<cv::Point2d, 4>;

// Corner k of the texton at cell (i, j) is lattice point (i + kCornerDi[k], j + kCornerDj[k]).
inline constexpr int kCornerDi[4] = {0, 1, 0, 1};
inline constexpr int kCornerDj[4] = {0, 0, 1, 1};

// Mean of the four corners (the paper's c_m, eq. 4).
cv::Point2d QuadCentre(const Quad& quad);
// Area of the quad c1 c2 c4 c3 (shoelace), px^2, positive for either orientation.
double QuadArea(const Quad& quad);
// Mean length of the four sides, px.
double QuadMeanSide(const Quad& quad);
// `quad` moved by `d`.
Quad TranslatedQuad(const Quad& quad, const cv::Point2d& d);
// The quad's lattice vectors: t1 the mean of c1c2 and c3c4, t2 the mean of c1c3 and c2c4.
std::pair<cv::Point2d, cv::Point2d> QuadLatticeVectors(const Quad& quad);
// Whether `p` lies inside (or on) the convex quad c1 c2 c4 c3, either orientation.
bool ConvexQuadContains(const Quad& quad, const cv::Point2d& p);
// +1 or -1: which way c1 -> c2 -> c4 turns (the lattice's handedness in the image).
double QuadOrientation(const Quad& quad);
// A convex quad c1 c2 c4 c3 turning as `orientation` (+1 or -1) says.
bool IsConvexQuad(const Quad& quad, double orientation);
// Every corner within the frame's pixels, [-0.5, size - 0.5] per axis (false for NaN).
bool QuadInsideFrame(const Quad& quad, cv::Size size);
// The sums of the least-squares similarity (Procrustes) taking `from`'s corners onto `to`'s,
// both about their centres r and f: re = sum r . f, im = sum r x f, rr = sum |r|^2. The map is
// z -> (re + i im) / rr z, a turn by atan2(im, re) and a scale of |re + i im| / rr.
struct QuadSimilaritySums {
  double re = 0.0, im = 0.0, rr = 0.0;
};
QuadSimilaritySums SimilaritySums(const Quad& from, const Quad& to);

struct Texton {
  int i = 0;
  int j = 0;
  // c1 = point (i, j), c2 = (i+1, j), c3 = (i, j+1), c4 = (i+1, j+1), in pixels.
  Quad quad;
  // Fraction in [0, 1]; kVisibleThreshold and above is visible.
  double visibility = 1.0;

  bool Visible() const { return visibility >= kVisibleThreshold; }
  cv::Point2d Centre() const { return QuadCentre(quad); }
  double Area() const { return QuadArea(quad); }
  double MeanSide() const { return QuadMeanSide(quad); }
};

// The textons of one frame.
struct Lattice {
  int frame_index = 0;
  std::vector<Texton> textons;

  // The texton at cell (i, j), or nullptr. Linear in the number of textons.
  const Texton* Find(int i, int j) const;
  // Index into `textons` by cell, for repeated lookups.
  std::map<std::pair<int, int>, int> IndexByCell() const;
  int NumVisible() const;
};

// A lattice point as the textons see it: how many hold it as a corner (4 inside the pattern,
// fewer on its edge) and where the last of them, in lattice order, puts it.
struct LatticePointUse {
  int textons = 0;
  cv::Point2d at{0, 0};
};
std::map<std::pair<int, int>, LatticePointUse> LatticePointUses(const Lattice& lattice);

// A whole shot: what an nrt-lattice v1 file holds.
struct LatticeSequence {
  int width = 0;
  int height = 0;
  double fps = 0.0;
  Coupling coupling = Coupling::kTight;
  std::vector<Lattice> frames;

  // The frame whose frame_index is `index`, or nullptr.
  const Lattice* FindFrame(int index) const;
};

}  // namespace nrt
