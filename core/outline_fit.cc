#include "core/outline_fit.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include "core/image_pyramid.h"

namespace nrt {
namespace {

// Step between a profile's samples, px.
constexpr double kProfileStep = 0.25;
// Half-width of the derivative's window around its peak, px: an area-sampled step's derivative
// spans one pixel, bilinear sampling widens it to two.
constexpr double kPeakHalfWidth = 1.25;

// The sides as corner pairs, going round the quad: c1c2, c2c4, c4c3, c3c1.
constexpr int kSideFrom[4] = {0, 1, 3, 2};
constexpr int kSideTo[4] = {1, 3, 2, 0};

struct EdgePlace {
  double along = 0.0;   // Along the side from its first corner, px.
  double across = 0.0;  // Along the outward normal from the guessed side, px.
  double step = 0.0;    // Height of the step, in the side's sign.
};

// The derivative of the profile across the side at `base` (differences of samples kProfileStep
// apart, each placed midway); false when part of the profile is off the image.
bool Derivative(const cv::Mat& gray,
                const cv::Point2d& base,
                const cv::Point2d& normal,
                double reach,
                std::vector<double>* offsets,
                std::vector<double>* derivative) {
  const int n = static_cast<int>(std::ceil(reach / kProfileStep));
  offsets->clear();
  derivative->clear();
  float previous = 0.0f;
  for (int k = -n; k <= n; ++k) {
    const double d = k * kProfileStep;
    const cv::Point2d p = base + d * normal;
    float v = 0.0f;
    if (!SampleBilinear(gray, p.x, p.y, &v)) return false;
    if (k > -n) {
      offsets->push_back(d - 0.5 * kProfileStep);
      derivative->push_back(static_cast<double>(v - previous));
    }
    previous = v;
  }
  return true;
}

// The centroid of the derivative of sign `sign` around its strongest peak within `search` of
// the side, and the step there (the derivative's sum over the window).
std::optional<EdgePlace> StepIn(const std::vector<double>& offsets,
                                const std::vector<double>& derivative,
                                double sign,
                                double search) {
  int peak = -1;
  for (size_t m = 0; m < offsets.size(); ++m) {
    if (std::abs(offsets[m]) > search) continue;
    if (peak < 0 || sign * derivative[m] > sign * derivative[peak]) peak = static_cast<int>(m);
  }
  if (peak < 0 || sign * derivative[peak] <= 0.0) return std::nullopt;
  double sum = 0.0, moment = 0.0;
  for (size_t m = 0; m < offsets.size(); ++m) {
    if (std::abs(offsets[m] - offsets[peak]) > kPeakHalfWidth) continue;
    const double w = std::max(0.0, sign * derivative[m]);
    sum += w;
    moment += w * offsets[m];
  }
  EdgePlace place;
  place.across = moment / sum;
  place.step = sum;
  return place;
}

// One edge place seen across a side: the guessed side's point it was looked for from, the
// side's outward normal, and how far along that normal the edge was found.
struct Observation {
  int side = 0;
  cv::Point2d from, normal;
  double across = 0.0;
};

// The correction of the guess by a similarity, a point p moving by (a + b J) (p - centre) + t
// (J the quarter turn; a the change of scale, b the turn, to first order): x = (a, b, tx, ty).
// A similarity, not an affine map, so that three sides seen fix the fourth.
cv::Vec4d CorrectionRow(const Observation& o, const cv::Point2d& centre) {
  const cv::Point2d r = o.from - centre, jr(-r.y, r.x);
  return cv::Vec4d(o.normal.dot(r), o.normal.dot(jr), o.normal.x, o.normal.y);
}

double Residual(const Observation& o, const cv::Point2d& centre, const cv::Vec4d& x) {
  return o.across - CorrectionRow(o, centre).dot(x);
}

// The correction putting the sides in `use` through their observations: least squares when
// `from_scratch`, then from there (or from `x` as given) under Tukey's biweight at each of
// `scales` in turn (an observation of a neighbour's edge or a shadow's is a pixel or more off).
// False when they do not determine it.
bool FitCorrection(const std::vector<Observation>& obs,
                   const cv::Point2d& centre,
                   const std::array<bool, 4>& use,
                   const std::vector<double>& scales,
                   bool from_scratch,
                   cv::Vec4d* x) {
  for (size_t round = from_scratch ? 0 : 1; round <= scales.size(); ++round) {
    cv::Matx44d h = cv::Matx44d::zeros();
    cv::Vec4d g(0, 0, 0, 0);
    for (const Observation& o : obs) {
      if (!use[o.side]) continue;
      const cv::Vec4d j = CorrectionRow(o, centre);
      double w = 1.0;
      if (round > 0) {
        const double u = Residual(o, centre, *x) / scales[round - 1];
        w = std::abs(u) >= 1.0 ? 0.0 : (1 - u * u) * (1 - u * u);
      }
      if (w == 0.0) continue;
      h += w * j * j.t();
      g += w * o.across * j;
    }
    cv::Vec4d next;
    if (!cv::solve(h, g, next, cv::DECOMP_CHOLESKY)) return false;
    *x = next;
  }
  return true;
}

// The correction from the four sides or any three of them, whichever leaves the most
// observations within `inlier_px`: where a neighbour covers one side, what is seen there is its
// edge, and a fit of all four would split the difference between it and the other three.
// Then refined over all four under a narrow biweight.
bool FitSimilarityCorrection(const std::vector<Observation>& obs,
                             const cv::Point2d& centre,
                             double inlier_px,
                             cv::Vec4d* best) {
  const std::vector<double> widening = {
      2.0, 2.0, 1.0, 1.0, 2 * inlier_px, 2 * inlier_px, 2 * inlier_px};
  int best_count = -1;
  for (int left_out = -1; left_out < 4; ++left_out) {
    std::array<bool, 4> use = {true, true, true, true};
    if (left_out >= 0) use[left_out] = false;
    cv::Vec4d x(0, 0, 0, 0);
    if (!FitCorrection(obs, centre, use, widening, /*from_scratch=*/true, &x)) continue;
    int count = 0;
    for (const Observation& o : obs) count += std::abs(Residual(o, centre, x)) <= inlier_px;
    if (count > best_count) {
      best_count = count;
      *best = x;
    }
  }
  if (best_count < 0) return false;
  // From the chosen fit, so that the side it left out starts with the weights of outliers.
  return FitCorrection(obs, centre, {true, true, true, true}, {2 * inlier_px, 2 * inlier_px},
                       /*from_scratch=*/false, best);
}

// The profiles across one side of the guess.
struct SideProfiles {
  cv::Point2d from, along, normal;
  std::vector<double> offsets;  // The same for every profile of the side.
  std::vector<std::pair<double, std::vector<double>>> profiles;  // (along, derivative)
};

// The profiles across the four sides of `guess`, reaching `search` and the peak window beyond,
// and the sum over them of the strongest derivative within a pixel of the side (its sign is
// the outline's polarity). False when a side is too short or has fewer than four profiles
// inside the image.
bool ProfileSides(const cv::Mat& gray,
                  const Quad& guess,
                  double search,
                  const OutlineFitOptions& options,
                  std::array<SideProfiles, 4>* sides,
                  double* vote) {
  const cv::Point2d centre = QuadCentre(guess);
  const double reach = search + kPeakHalfWidth + kProfileStep;
  const double vote_reach = std::min(search, 1.0);
  *vote = 0.0;
  std::vector<double> offsets, derivative;
  for (int s = 0; s < 4; ++s) {
    SideProfiles& side = (*sides)[s];
    side = SideProfiles{};
    side.from = guess[kSideFrom[s]];
    const cv::Point2d to = guess[kSideTo[s]];
    const double length = cv::norm(to - side.from);
    if (length < 4.0) return false;
    side.along = (to - side.from) * (1.0 / length);
    side.normal = cv::Point2d(-side.along.y, side.along.x);
    if (side.normal.dot(0.5 * (side.from + to) - centre) < 0) side.normal = -side.normal;
    const double t0 = options.corner_margin_fraction * length, t1 = length - t0;
    for (double t = t0; t <= t1 + 1e-9; t += 1.0) {
      if (!Derivative(gray, side.from + t * side.along, side.normal, reach, &offsets, &derivative))
        continue;
      double strongest = 0.0;
      for (size_t m = 0; m < offsets.size(); ++m) {
        if (std::abs(offsets[m]) <= vote_reach && std::abs(derivative[m]) > std::abs(strongest)) {
          strongest = derivative[m];
        }
      }
      *vote += strongest;
      side.profiles.emplace_back(t, derivative);
      side.offsets = offsets;
    }
    if (side.profiles.size() < 4) return false;
  }
  return true;
}

// One fit of the outline within `search` of `guess`. With `judge`, nullopt unless three sides
// are seen along enough of their length; without, the fit only moves the guess closer (the
// coarse first pass, whose window may take in a neighbour's edge).
std::optional<Quad> FitOnce(const cv::Mat& gray,
                            const Quad& guess,
                            double search,
                            const OutlineFitOptions& options,
                            bool judge) {
  const cv::Point2d centre = QuadCentre(guess);
  std::array<SideProfiles, 4> sides;
  double vote = 0.0;
  if (!ProfileSides(gray, guess, search, options, &sides, &vote)) return std::nullopt;
  // Unless given, the polarity found near the guessed sides, over all four: one side alone can
  // be fooled where a neighbour stands a pixel or two off, its edge of the other sign as near
  // and as strong.
  const double sign = options.outward_step != 0 ? options.outward_step : (vote >= 0 ? 1.0 : -1.0);

  std::vector<Observation> observations;
  for (int s = 0; s < 4; ++s) {
    const SideProfiles& side = sides[s];
    std::vector<EdgePlace> places;
    for (const auto& [t, d] : side.profiles) {
      std::optional<EdgePlace> place = StepIn(side.offsets, d, sign, search);
      if (!place) continue;
      place->along = t;
      places.push_back(*place);
    }
    if (places.empty()) return std::nullopt;
    std::vector<double> steps;
    for (const EdgePlace& p : places) steps.push_back(p.step);
    std::nth_element(steps.begin(), steps.begin() + steps.size() / 2, steps.end());
    const double min_step = options.min_relative_step * steps[steps.size() / 2];
    for (const EdgePlace& p : places) {
      if (p.step < min_step) continue;
      observations.push_back({s, side.from + p.along * side.along, side.normal, p.across});
    }
  }
  cv::Vec4d x;
  if (!FitSimilarityCorrection(observations, centre, options.inlier_px, &x)) return std::nullopt;
  // Each side must be seen along enough of its length (all but one of them).
  std::array<int, 4> inliers{};
  for (const Observation& o : observations)
    inliers[o.side] += std::abs(Residual(o, centre, x)) <= options.inlier_px;
  int sides_seen = 0;
  for (int s = 0; s < 4; ++s) {
    const double needed =
        options.min_inlier_fraction * static_cast<double>(sides[s].profiles.size());
    sides_seen += inliers[s] >= std::max(4.0, needed);
  }
  if (judge && sides_seen < 3) return std::nullopt;
  const cv::Matx22d a(x[0], -x[1], x[1], x[0]);
  const cv::Point2d t(x[2], x[3]);
  Quad fitted;
  for (int k = 0; k < 4; ++k) fitted[k] = guess[k] + cv::Point2d(a * (guess[k] - centre)) + t;
  return fitted;
}

// `shape` turned, scaled and moved onto `guess` (least squares over the corners).
Quad SimilarOnto(const Quad& shape, const Quad& guess) {
  const cv::Point2d cs = QuadCentre(shape), cg = QuadCentre(guess);
  const QuadSimilaritySums sums = SimilaritySums(shape, guess);
  const double re = sums.re / std::max(sums.rr, 1e-12), im = sums.im / std::max(sums.rr, 1e-12);
  Quad out;
  for (int k = 0; k < 4; ++k) {
    const cv::Point2d r = shape[k] - cs;
    out[k] = cg + cv::Point2d(re * r.x - im * r.y, im * r.x + re * r.y);
  }
  return out;
}

}  // namespace

int OutlinePolarity(const cv::Mat& gray, const Quad& quad, const OutlineFitOptions& options) {
  CV_Assert(gray.type() == CV_32FC1);
  std::array<SideProfiles, 4> sides;
  double vote = 0.0;
  if (!ProfileSides(gray, quad, 1.0, options, &sides, &vote) || vote == 0.0) return 0;
  return vote > 0 ? 1 : -1;
}

std::optional<Quad> FitQuadOutline(const cv::Mat& gray,
                                   const Quad& guess,
                                   const OutlineFitOptions& options,
                                   const Quad* shape) {
  CV_Assert(gray.type() == CV_32FC1);
  const Quad start = shape ? SimilarOnto(*shape, guess) : guess;
  // Then once more from the fit, where the profiles cross the edges square and a narrower
  // window keeps neighbours' edges out.
  std::optional<Quad> fitted = FitOnce(gray, start, options.search_px, options, /*judge=*/false);
  if (fitted)
    fitted = FitOnce(gray, *fitted, std::min(options.search_px, 1.0), options, /*judge=*/true);
  if (!fitted) return std::nullopt;
  for (int k = 0; k < 4; ++k) {
    // The two passes together could carry a corner past the window it was looked for in.
    if (!(cv::norm((*fitted)[k] - guess[k]) <= options.search_px)) return std::nullopt;
  }
  if (!IsConvexQuad(*fitted, QuadOrientation(guess))) return std::nullopt;
  return fitted;
}

}  // namespace nrt
