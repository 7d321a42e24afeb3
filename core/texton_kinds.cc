#include "core/texton_kinds.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <opencv2/imgproc.hpp>
#include <tuple>
#include <vector>

#include "core/image_pyramid.h"
#include "core/mesh_align.h"
#include "core/order_statistics.h"
#include "core/outline_fit.h"
#include "core/patch_match.h"
#include "core/texton_geometry.h"
#include "core/texton_mesh.h"

namespace nrt {
namespace {

// Largest turn of a texton from the lattice's pose, rad: beyond it the alignment has rolled a
// texton round onto itself (a sprite's tile is nearly square).
constexpr double kMaxTurn = 25.0 * CV_PI / 180.0;

// Most kinds tried (with the background's cells, each of which starts one): every cell is
// matched against every kind, so without a bound a frame with no repeats at all would cost
// cells x cells searches. A crowd in a few costumes needs a handful.
constexpr int kMaxKinds = 16;

double Cross(const cv::Point2d& a, const cv::Point2d& b) { return a.x * b.y - a.y * b.x; }

// Where the marked texton's axis-aligned box repeats over the frame with NCC >= min_ncc: the
// displacements of the local maxima of the correlation, sub-pixel.
std::vector<cv::Point2d> RepeatsOfMarked(const cv::Mat& gray, const Quad& marked, double side,
                                         double min_ncc) {
  double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
  for (const cv::Point2d& p : marked) {
    x0 = std::min(x0, p.x);
    y0 = std::min(y0, p.y);
    x1 = std::max(x1, p.x);
    y1 = std::max(y1, p.y);
  }
  const cv::Rect box = cv::Rect(cv::Point(static_cast<int>(std::ceil(x0)), static_cast<int>(std::ceil(y0))),
                                cv::Point(static_cast<int>(std::floor(x1)) + 1, static_cast<int>(std::floor(y1)) + 1)) &
                       cv::Rect(0, 0, gray.cols, gray.rows);
  std::vector<cv::Point2d> out;
  if (box.width < 4 || box.height < 4) return out;
  cv::Mat response;
  cv::matchTemplate(gray, gray(box), response, cv::TM_CCOEFF_NORMED);
  const int r = std::max(2, static_cast<int>(std::lround(0.4 * side)));
  cv::Mat dilated;
  cv::dilate(response, dilated, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * r + 1, 2 * r + 1)));
  for (int y = 0; y < response.rows; ++y) {
    const float* v = response.ptr<float>(y);
    const float* d = dilated.ptr<float>(y);
    for (int x = 0; x < response.cols; ++x) {
      if (v[x] < min_ncc || v[x] < d[x]) continue;
      const cv::Point2d sub = SubpixelPeakOffset(response, {x, y});
      out.push_back(cv::Point2d(x - box.x, y - box.y) + sub);
    }
  }
  return out;
}

// One least-squares refit of the period (p1, p2) to the repeats within `reach` sides (and
// beyond half a side) whose lattice coordinates under it leave a residual under 0.35 side plus
// `slack` per unit of coordinate. Returns how many it used when they determine the period
// (three or more, in two directions), else 0 with p1 and p2 unchanged; -1 when (p1, p2) is
// degenerate.
int RefitPeriod(const std::vector<cv::Point2d>& repeats, double side, double reach, double slack,
                cv::Point2d* p1, cv::Point2d* p2) {
  const double det = Cross(*p1, *p2);
  if (std::abs(det) < 1e-9) return -1;
  double saa = 0, sab = 0, sbb = 0;
  cv::Point2d sad(0, 0), sbd(0, 0);
  int used = 0;
  for (const cv::Point2d& d : repeats) {
    if (cv::norm(d) > reach * side || cv::norm(d) < 0.5 * side) continue;
    const double a = std::round(Cross(d, *p2) / det);
    const double b = std::round(Cross(*p1, d) / det);
    const double tolerance = 0.35 * side + slack * (std::abs(a) + std::abs(b));
    if (cv::norm(d - a * *p1 - b * *p2) > tolerance) continue;
    saa += a * a;
    sab += a * b;
    sbb += b * b;
    sad += a * d;
    sbd += b * d;
    ++used;
  }
  const double m = saa * sbb - sab * sab;
  if (used < 3 || m < 1e-6) return 0;
  *p1 = (sbb * sad - sab * sbd) * (1.0 / m);
  *p2 = (saa * sbd - sab * sad) * (1.0 / m);
  return used;
}

// The lattice's period vectors from the repeats' displacements, starting from the texton's own
// sides, which are shorter than the period of loose textons (the gaps between sprites). The
// repeats are taken nearest first, widening the reach as the estimate firms up: until the first
// fit the rounding to lattice coordinates forgives a residual that grows with the coordinate
// (the sides' shortfall), after it only a fixed one. A far repeat rounded with the sides alone
// could take the wrong coordinate (84 px is 3 periods of 28 but 3.5 sides of 24). False with
// fewer than three usable repeats in two directions.
bool FitPeriod(const std::vector<cv::Point2d>& repeats, double side, cv::Point2d* p1, cv::Point2d* p2) {
  bool fitted = false;
  int last_used = 0;
  // The widening reaches, then every repeat until the set of those used stops growing.
  const std::vector<double> reaches = {1.6, 2.6, 4.0, 6.0, 10.0, 1e9, 1e9, 1e9, 1e9, 1e9, 1e9, 1e9};
  for (const double reach : reaches) {
    const double slack = fitted ? 0.0 : 0.15 * side;  // Per unit of lattice coordinate.
    const int used = RefitPeriod(repeats, side, reach, slack, p1, p2);
    if (used < 0) return false;
    if (used == 0) continue;  // Too few repeats within this reach.
    fitted = true;
    if (reach > 1e8 && used == last_used) break;
    last_used = used;
  }
  return fitted;
}

// Repeats explained by the period (p1, p2): those within `tolerance` sides (0.35 by default) of
// a lattice point, and the sum of their squared residuals.
std::pair<int, double> Explained(const std::vector<cv::Point2d>& repeats, double side, const cv::Point2d& p1,
                                 const cv::Point2d& p2, double tolerance = 0.35) {
  const double det = Cross(p1, p2);
  if (std::abs(det) < 1e-9) return {0, 0.0};
  int inliers = 0;
  double residual = 0.0;
  for (const cv::Point2d& d : repeats) {
    const double a = std::round(Cross(d, p2) / det), b = std::round(Cross(p1, d) / det);
    const double r = cv::norm(d - a * p1 - b * p2);
    if (r > tolerance * side) continue;
    ++inliers;
    residual += r * r;
  }
  return {inliers, residual};
}

// FitPeriod, then made robust to its weak start: with few near repeats one of them, jittered,
// can set a period vector a quarter off, which then explains only some of the far repeats. The
// lengths of both vectors are searched over 0.75-1.3 of the fit for the pair explaining the
// most repeats (then the smaller residual), and least squares over those refines it.
bool FitPeriodRobustly(const std::vector<cv::Point2d>& repeats, double side, cv::Point2d* p1, cv::Point2d* p2) {
  const double marked_area = std::abs(Cross(*p1, *p2));
  const double marked1 = cv::norm(*p1), marked2 = cv::norm(*p2);
  const cv::Point2d along1 = *p1 * (1.0 / std::max(marked1, 1e-9));
  const cv::Point2d along2 = *p2 * (1.0 / std::max(marked2, 1e-9));
  if (!FitPeriod(repeats, side, p1, p2)) return false;
  std::pair<int, double> best = Explained(repeats, side, *p1, *p2);
  cv::Point2d b1 = *p1, b2 = *p2;
  for (double f1 = 0.75; f1 <= 1.3; f1 += 0.02) {
    for (double f2 = 0.75; f2 <= 1.3; f2 += 0.02) {
      const std::pair<int, double> e = Explained(repeats, side, f1 * *p1, f2 * *p2);
      if (e.first > best.first || (e.first == best.first && e.second < best.second)) {
        best = e;
        b1 = f1 * *p1;
        b2 = f2 * *p2;
      }
    }
  }
  *p1 = b1;
  *p2 = b2;
  // Least squares over the repeats the chosen pair explains, until that set settles.
  auto settle = [&](cv::Point2d* q1, cv::Point2d* q2) {
    for (int round = 0; round < 5; ++round) {
      if (RefitPeriod(repeats, side, 1e9, 0.0, q1, q2) <= 0) break;
    }
  };
  settle(p1, p2);
  // A marked texton whose points are a few pixels off finds fewer repeats, and the fit from its
  // sides can settle on a vector half or two thirds of the period, beyond the lengths searched
  // above. Every displacement between two repeats, over one to three cells, is a candidate
  // period vector along the marked side it lies along; the plausible pair that, refitted, puts
  // the most repeats within a fifth of a side of the lattice wins (then the coarser lattice),
  // and replaces the fit only when it is another lattice and clearly better.
  auto tight = [&](const cv::Point2d& q1, const cv::Point2d& q2) { return Explained(repeats, side, q1, q2, 0.2).first; };
  // Candidates one to a pixel (a crowd's hundred repeats give thousands of displacements, most
  // of them the same few vectors jittered).
  std::map<std::pair<int, int>, cv::Point2d> candidates1, candidates2;
  std::vector<cv::Point2d> points = repeats;
  points.emplace_back(0, 0);
  for (size_t i = 0; i < points.size(); ++i) {
    for (size_t j = 0; j < points.size(); ++j) {
      // A displacement of k cells (the kind's members are seldom next to each other) gives
      // the candidate d / k.
      for (int k = 1; k <= 3; ++k) {
        const cv::Point2d d = (points[j] - points[i]) * (1.0 / k);
        const double length = cv::norm(d);
        if (length < 0.6 * side || length > 1.6 * side) continue;
        const std::pair<int, int> key(static_cast<int>(std::lround(d.x / 2)), static_cast<int>(std::lround(d.y / 2)));
        if (d.dot(along1) > 0.85 * length) candidates1.emplace(key, d);
        if (d.dot(along2) > 0.85 * length) candidates2.emplace(key, d);
      }
    }
  }
  // Loose textons' period is their side plus the gap between them: neither it nor its cell
  // is shorter or smaller than the marked texton's, less the clicks' error (a finer lattice
  // explains more repeats by chance), nor another basis of it (p1 - p2, p2): the vectors lie
  // along the marked sides, which name the lattice's rows and columns.
  auto plausible = [&](const cv::Point2d& q1, const cv::Point2d& q2) {
    const double cell = std::abs(Cross(q1, q2));
    return cell >= 0.85 * marked_area && cell <= 2.0 * marked_area && cv::norm(q1) >= 0.85 * marked1 &&
           cv::norm(q2) >= 0.85 * marked2 && q1.dot(along1) >= 0.85 * cv::norm(q1) &&
           q2.dot(along2) >= 0.85 * cv::norm(q2);
  };
  const cv::Point2d fit1 = *p1, fit2 = *p2;
  // A fit that is not a plausible period is replaced by any plausible candidate.
  const int fit_count = plausible(fit1, fit2) ? tight(fit1, fit2) : 0;
  int best_count = fit_count;
  double best_area = std::abs(Cross(*p1, *p2));
  // The pairs as they are first, then the best few refitted.
  std::vector<std::tuple<int, cv::Point2d, cv::Point2d>> pairs;
  for (const auto& [k1, c1] : candidates1) {
    for (const auto& [k2, c2] : candidates2) {
      if (std::abs(Cross(c1, c2)) < 0.5 * marked_area) continue;
      pairs.emplace_back(Explained(repeats, side, c1, c2).first, c1, c2);
    }
  }
  // Every pair is refitted while that stays cheap (few repeats, where the fit goes wrong); of
  // many, the 64 that explain the most as they are.
  const size_t refitted = pairs.size() * repeats.size() <= 400000 ? pairs.size() : std::min<size_t>(64, pairs.size());
  std::partial_sort(pairs.begin(), pairs.begin() + refitted, pairs.end(),
                    [](const auto& a, const auto& b) { return std::get<0>(a) > std::get<0>(b); });
  pairs.resize(refitted);
  for (const auto& [unrefined, c1, c2] : pairs) {
    cv::Point2d q1 = c1, q2 = c2;
    settle(&q1, &q2);
    if (!plausible(q1, q2)) continue;
    // A refinement of the fit is not another period: the fit stands unless a lattice a sixth
    // or more apart from it explains a fifth more repeats.
    if (cv::norm(q1 - fit1) < cv::norm(fit1) / 6 && cv::norm(q2 - fit2) < cv::norm(fit2) / 6) continue;
    const int count = tight(q1, q2);
    if (5 * count < 6 * fit_count) continue;
    const double area = std::abs(Cross(q1, q2));
    if (count > best_count || (count == best_count && area > 1.02 * best_area)) {
      best_count = count;
      best_area = area;
      *p1 = q1;
      *p2 = q2;
    }
  }
  return true;
}

struct Member {
  int i = 0, j = 0;
  Quad predicted;  // Its place on the fitted lattice.
  Quad quad;       // Where it was found.
  std::optional<Quad> unfitted;  // Where it was found before its outline was fitted.
};

struct Kind {
  cv::Mat templ;
  std::vector<Member> members;
};

// The best NCC of `templ` with the image at `quad` translated within `radius` px: a 2 px grid,
// then 1 px around its best, then a parabola per axis.
double BestShift(const cv::Mat& gray, const cv::Mat& templ, const std::vector<TemplateSample>& samples,
                 const Quad& quad, double radius, cv::Point2d* shift) {
  std::vector<cv::Point2d> grid;
  const int n = static_cast<int>(std::floor(radius / 2.0));
  for (int dy = -n; dy <= n; ++dy) {
    for (int dx = -n; dx <= n; ++dx) grid.emplace_back(2.0 * dx, 2.0 * dy);
  }
  std::vector<double> ncc = SampledNccAtShifts(gray, templ, samples, quad, grid);
  const size_t best = std::max_element(ncc.begin(), ncc.end()) - ncc.begin();
  const cv::Point2d coarse = grid[best];
  std::vector<cv::Point2d> fine;
  for (int dy = -1; dy <= 1; ++dy) {
    for (int dx = -1; dx <= 1; ++dx) fine.push_back(coarse + cv::Point2d(dx, dy));
  }
  ncc = SampledNccAtShifts(gray, templ, samples, quad, fine);
  const size_t f = std::max_element(ncc.begin(), ncc.end()) - ncc.begin();
  cv::Point2d at = fine[f];
  const int fx = static_cast<int>(f % 3), fy = static_cast<int>(f / 3);
  if (fx == 1) at.x += ParabolicPeakOffset(ncc[3 * fy], ncc[3 * fy + 1], ncc[3 * fy + 2]);
  if (fy == 1) at.y += ParabolicPeakOffset(ncc[fx], ncc[3 + fx], ncc[6 + fx]);
  *shift = at;
  return ncc[f];
}

// The similarity (turn, log of the scale, shift of the centre) that best takes quad `from` to
// `to` (Procrustes: z = sum conj(r) f / sum |r|^2 over the corners about their centres).
struct Similarity {
  double angle = 0.0, log_scale = 0.0;
  cv::Point2d shift{0, 0};
};

Similarity Relative(const Quad& from, const Quad& to) {
  const QuadSimilaritySums sums = SimilaritySums(from, to);
  Similarity s;
  s.angle = std::atan2(sums.im, sums.re);
  s.log_scale = std::log(std::max(1e-9, std::hypot(sums.re, sums.im) / std::max(sums.rr, 1e-12)));
  s.shift = QuadCentre(to) - QuadCentre(from);
  return s;
}

// The per-component median of `relative` over pairs: robust to a member that collapsed.
Similarity MedianSimilarity(std::vector<Similarity> relative) {
  auto median = [&](auto get) {
    std::vector<double> v;
    for (const Similarity& s : relative) v.push_back(get(s));
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    return v[v.size() / 2];
  };
  Similarity m;
  m.angle = median([](const Similarity& s) { return s.angle; });
  m.log_scale = median([](const Similarity& s) { return s.log_scale; });
  m.shift = {median([](const Similarity& s) { return s.shift.x; }),
             median([](const Similarity& s) { return s.shift.y; })};
  return m;
}

// `q` turned and scaled about its centre by `s`, then shifted by it.
Quad Applied(const Quad& q, const Similarity& s) {
  const cv::Point2d c = QuadCentre(q);
  const double k = std::exp(s.log_scale);
  const double ca = k * std::cos(s.angle), sa = k * std::sin(s.angle);
  Quad out;
  for (int i = 0; i < 4; ++i) {
    const cv::Point2d d = q[i] - c;
    out[i] = c + s.shift + cv::Point2d(ca * d.x - sa * d.y, sa * d.x + ca * d.y);
  }
  return out;
}

// The outline comparison of kinds' frames (below): the image over a quad grown about its centre
// by kContextGrowth, sampled in the quad's own cell coordinates on a kContextSamples square
// grid, so that a band across the texton's edge, inside and out, is in it. NaN off the frame.
constexpr int kContextSamples = 48;
constexpr double kContextGrowth = 1.4;
// The band compared: cell coordinates whose larger distance from the centre lies in
// [0.5 - kOutlineBand, 0.5 + kOutlineBand] (the edge at 0.5).
constexpr double kOutlineBand = 0.12;

cv::Mat ContextPatch(const cv::Mat& gray, const Quad& q) {
  cv::Mat map_x(kContextSamples, kContextSamples, CV_32FC1), map_y(kContextSamples, kContextSamples, CV_32FC1);
  for (int y = 0; y < kContextSamples; ++y) {
    const double v = 0.5 + ((y + 0.5) / kContextSamples - 0.5) * kContextGrowth;
    for (int x = 0; x < kContextSamples; ++x) {
      const double u = 0.5 + ((x + 0.5) / kContextSamples - 0.5) * kContextGrowth;
      const cv::Point2d p = (1 - u) * (1 - v) * q[0] + u * (1 - v) * q[1] + (1 - u) * v * q[2] + u * v * q[3];
      map_x.at<float>(y, x) = static_cast<float>(p.x);
      map_y.at<float>(y, x) = static_cast<float>(p.y);
    }
  }
  cv::Mat out;
  cv::remap(gray, out, map_x, map_y, cv::INTER_LINEAR, cv::BORDER_CONSTANT,
            cv::Scalar::all(std::numeric_limits<double>::quiet_NaN()));
  return out;
}

// The turn and scale about the centre, within +-5 degrees and +-6 %, at which `patch` best
// matches `ref` over the outline band (zero-mean correlation), coarse then fine: the
// similarity to apply to the quads `patch` was sampled at to bring them onto `ref`'s outline.
// (A shift searched as well made the crowd's kinds worse: their insides, which differ, move
// the band's balance more than a tenth of a pixel.)
Similarity OutlineOffset(const cv::Mat& patch, const cv::Mat& ref) {
  const double c = kContextSamples / 2.0 - 0.5;  // The centre, in sample coordinates.
  cv::Mat band(kContextSamples, kContextSamples, CV_8UC1);
  for (int y = 0; y < kContextSamples; ++y) {
    for (int x = 0; x < kContextSamples; ++x) {
      const double du = ((x + 0.5) / kContextSamples - 0.5) * kContextGrowth;
      const double dv = ((y + 0.5) / kContextSamples - 0.5) * kContextGrowth;
      const double d = std::max(std::abs(du), std::abs(dv));
      band.at<uchar>(y, x) = std::abs(d - 0.5) <= kOutlineBand && std::isfinite(ref.at<float>(y, x)) ? 255 : 0;
    }
  }
  cv::Mat warped;
  auto cost = [&](double angle, double log_scale) {
    // `patch` sampled at centre + s R(angle) (x - centre): the patch of quads turned and scaled so.
    const double k = std::exp(log_scale), ca = k * std::cos(angle), sa = k * std::sin(angle);
    const cv::Matx23d m(ca, -sa, c - ca * c + sa * c, sa, ca, c - sa * c - ca * c);
    cv::warpAffine(patch, warped, m, patch.size(), cv::INTER_LINEAR | cv::WARP_INVERSE_MAP,
                   cv::BORDER_CONSTANT, cv::Scalar::all(std::numeric_limits<double>::quiet_NaN()));
    // Over the band where the turned patch has samples; the kinds' grounds differ in level and
    // contrast, which the correlation leaves out.
    const cv::Mat use = band & (warped == warped);
    if (cv::countNonZero(use) < 16) return std::numeric_limits<double>::infinity();
    return -ZeroMeanNcc(warped, ref, use);
  };
  const double deg = CV_PI / 180;
  double best_angle = 0, best_scale = 0, best = cost(0, 0);
  auto search = [&](double a_half, double a_step, double s_half, double s_step) {
    const double a0 = best_angle, s0 = best_scale;
    for (double a = a0 - a_half; a <= a0 + a_half + 1e-9; a += a_step) {
      for (double s = s0 - s_half; s <= s0 + s_half + 1e-9; s += s_step) {
        const double e = cost(a, s);
        if (e < best) {
          best = e;
          best_angle = a;
          best_scale = s;
        }
      }
    }
  };
  search(5 * deg, 0.5 * deg, 0.06, 0.01);
  search(0.5 * deg, 0.1 * deg, 0.01, 0.0025);
  Similarity s;
  s.angle = best_angle;
  s.log_scale = best_scale;
  return s;
}

}  // namespace

StatusOr<DetectResult> DetectLatticeOfKinds(const cv::Mat& gray,
                                            const Quad& marked,
                                            const cv::Mat& marked_template,
                                            const DetectOptions& options) {
  NRT_RETURN_IF_ERROR(options.Validate());
  const cv::Size size = marked_template.size();
  const double side = QuadMeanSide(marked);
  const double orientation = QuadOrientation(marked);
  DetectResult result;
  result.template_size = size;
  result.refined_points = {marked[0], marked[1], marked[2]};
  // Each member found, with its kind's template.
  using Found = std::vector<std::pair<Member, const cv::Mat*>>;
  auto finish_with = [&](const Found& found) {
    for (const auto& [m, templ] : found) {
      Texton t;
      t.i = m.i;
      t.j = m.j;
      t.quad = m.quad;
      t.visibility = 1.0;
      result.lattice.textons.push_back(t);
      cv::Mat valid;
      result.aligned.push_back(ExtractAlignedTexton(gray, t.quad, size, &valid));
      result.ncc.push_back(ZeroMeanNcc(result.aligned.back(), *templ, valid));
    }
  };

  cv::Point2d p1 = 0.5 * (marked[1] - marked[0] + marked[3] - marked[2]);
  cv::Point2d p2 = 0.5 * (marked[2] - marked[0] + marked[3] - marked[1]);
  const std::vector<cv::Point2d> repeats = RepeatsOfMarked(gray, marked, side, options.min_kind_ncc);
  if (!FitPeriodRobustly(repeats, side, &p1, &p2)) {
    result.template_image = marked_template;
    finish_with({{Member{0, 0, marked, marked, std::nullopt}, &marked_template}});
    result.rings = 0;
    return result;
  }

  // Every cell of the fitted lattice inside the frame, nearest the marked one first so that
  // kinds are seeded near it.
  const int reach = static_cast<int>(std::ceil(std::hypot(gray.cols, gray.rows) /
                                               std::max(1.0, std::min(cv::norm(p1), cv::norm(p2))))) + 1;
  std::vector<Member> cells;
  for (int j = -reach; j <= reach; ++j) {
    for (int i = -reach; i <= reach; ++i) {
      Member m;
      m.i = i;
      m.j = j;
      m.predicted = TranslatedQuad(marked, i * p1 + j * p2);
      if (QuadInsideFrame(m.predicted, gray.size())) cells.push_back(m);
    }
  }
  std::stable_sort(cells.begin(), cells.end(), [](const Member& a, const Member& b) {
    return std::abs(a.i) + std::abs(a.j) < std::abs(b.i) + std::abs(b.j);
  });

  const std::vector<TemplateSample> samples = TemplateSamples(size);
  const double radius = options.kind_search_fraction * side;
  std::vector<Kind> kinds(1);
  kinds[0].templ = marked_template;
  // The kind whose template `cell` matches best near its place: its index (-1: none reaches
  // min_kind_ncc) and where.
  auto best_kind = [&](const std::vector<Kind>& among, const Member& cell, Quad* at) {
    int best = -1;
    double best_ncc = -1.0;
    for (size_t k = 0; k < among.size(); ++k) {
      cv::Point2d shift;
      const double ncc = BestShift(gray, among[k].templ, samples, cell.predicted, radius, &shift);
      if (ncc > best_ncc) {
        best_ncc = ncc;
        best = static_cast<int>(k);
        *at = TranslatedQuad(cell.predicted, shift);
      }
    }
    return best_ncc >= options.min_kind_ncc ? best : -1;
  };
  // First pass: kinds are created as cells that match none of them turn up.
  for (Member& cell : cells) {
    if (cell.i == 0 && cell.j == 0) {
      cell.quad = marked;
      kinds[0].members.push_back(cell);
      continue;
    }
    const int k = best_kind(kinds, cell, &cell.quad);
    if (k >= 0) {
      kinds[k].members.push_back(cell);
    } else if (static_cast<int>(kinds.size()) < kMaxKinds) {
      // A kind not seen yet, or background: what the cell shows at its lattice place.
      Kind kind;
      kind.templ = ExtractAlignedTexton(gray, cell.predicted, size);
      cell.quad = cell.predicted;
      kind.members.push_back(cell);
      kinds.push_back(std::move(kind));
    }
  }
  int rejected = 0;
  std::vector<Kind> kept;
  // A kind's contrast must be comparable to the marked kind's, as in DetectLattice: a smooth
  // background repeats well enough with itself.
  auto contrast = [](const cv::Mat& m) {
    cv::Scalar mean, sd;
    cv::meanStdDev(m, mean, sd);
    return sd[0];
  };
  const double marked_contrast = contrast(marked_template);
  auto comparable = [&](double c) {
    return c >= options.min_contrast_ratio * marked_contrast && c * options.min_contrast_ratio <= marked_contrast;
  };
  for (size_t k = 0; k < kinds.size(); ++k) {
    if (k > 0 && (static_cast<int>(kinds[k].members.size()) < options.min_kind_members ||
                  !comparable(contrast(kinds[k].templ)))) {
      rejected += static_cast<int>(kinds[k].members.size());
      continue;
    }
    kept.push_back(std::move(kinds[k]));
  }
  // Second pass, with every kind known: a cell that joined an earlier kind it only resembles
  // (before its own kind had turned up) goes to the one it matches best.
  for (Kind& kind : kept) kind.members.clear();
  for (Member& cell : cells) {
    if (cell.i == 0 && cell.j == 0) {
      kept[0].members.push_back(cell);
      continue;
    }
    const int k = best_kind(kept, cell, &cell.quad);
    if (k >= 0) {
      kept[k].members.push_back(cell);
    } else {
      ++rejected;
    }
  }
  for (size_t k = kept.size(); k-- > 1;) {
    if (static_cast<int>(kept[k].members.size()) >= options.min_kind_members) continue;
    rejected += static_cast<int>(kept[k].members.size());
    kept.erase(kept.begin() + static_cast<long>(k));
  }

  // The regular lattice through the marked kind's members, which its template (the user's
  // texton) places truly: where each cell would be without its own jitter. The marked texton
  // alone would carry its jitter into every place.
  {
    double sii = 0, sij = 0, sjj = 0, si = 0, sj = 0, n = 0;
    cv::Point2d sc(0, 0), sic(0, 0), sjc(0, 0);
    for (const Member& m : kept[0].members) {
      const cv::Point2d c = QuadCentre(m.quad);
      sii += m.i * m.i;
      sij += m.i * m.j;
      sjj += m.j * m.j;
      si += m.i;
      sj += m.j;
      n += 1;
      sc += c;
      sic += m.i * c;
      sjc += m.j * c;
    }
    // Normal equations of c = o + i p1 + j p2 for (o, p1, p2), per axis.
    cv::Matx33d a(n, si, sj, si, sii, sij, sj, sij, sjj);
    if (std::abs(cv::determinant(a)) > 1e-6) {
      const cv::Matx33d inv = a.inv();
      const cv::Vec3d bx(sc.x, sic.x, sjc.x), by(sc.y, sic.y, sjc.y);
      const cv::Vec3d x = inv * bx, y = inv * by;
      const cv::Point2d origin(x[0], y[0]), q1(x[1], y[1]), q2(x[2], y[2]);
      const Quad shape = TranslatedQuad(marked, -QuadCentre(marked));
      for (Kind& kind : kept) {
        for (Member& m : kind.members) m.predicted = TranslatedQuad(shape, origin + m.i * q1 + m.j * q2);
      }
    }
  }

  const GrayPyramid pyramid = BuildGrayPyramid(gray, options.loose_align.num_levels);
  // Each sprite turns and scales on its own: the alignment holds its outline up to a rotation
  // and scale (an anchor on the corners would keep the marked texton's pose).
  MeshAlignOptions align = options.loose_align;
  align.shape_prior = ShapePrior::kSimilarity;
  align.shape_weight = std::max(align.shape_weight, 1.0);
  align.curved_warp = false;
  // Aligns a kind's members to its median texton (the marked kind: first to the marked texton's).
  auto align_kind = [&](Kind& kind, bool median_first) {
    Lattice lattice;
    std::vector<cv::Mat> textons, masks;
    for (const Member& m : kind.members) {
      Texton t;
      t.quad = m.quad;
      lattice.textons.push_back(t);
      cv::Mat valid;
      textons.push_back(ExtractAlignedTexton(gray, m.quad, size, &valid));
      masks.push_back(valid);
    }
    if (median_first) kind.templ = NormalisedMedianTexton(textons, masks, kind.templ);
    TextonMesh mesh = TextonMesh::FromLattice(lattice, Coupling::kLoose);
    mesh.reference_shape.assign(kind.members.size(), marked);
    AlignMesh(pyramid, TemplateBank::Build(std::vector<cv::Mat>(kind.members.size(), kind.templ),
                                           align.num_levels),
              align, &mesh);
    for (size_t k = 0; k < kind.members.size(); ++k) {
      if (kind.members[k].i == 0 && kind.members[k].j == 0) continue;  // The marked one stays.
      kind.members[k].quad = mesh.Quad(static_cast<int>(k));
    }
  };
  const int rounds = std::max(1, options.template_refinements);
  for (size_t k = 0; k < kept.size(); ++k) {
    for (int round = 0; round < rounds; ++round) align_kind(kept[k], round > 0 || k > 0);
  }
  // A new kind's template was cut wherever its first member happened to sit, turned and scaled
  // as that member was: its members were found relative to that, all off their true places by
  // the same similarity. First estimate: the jitter averages out over a kind, so that
  // similarity is the kind's median similarity from the lattice's places less the marked
  // kind's (whose members its true template placed).
  auto from_lattice = [](const Kind& kind) {
    std::vector<Similarity> v;
    for (const Member& m : kind.members) v.push_back(Relative(m.predicted, m.quad));
    return MedianSimilarity(v);
  };
  const Similarity marked_kind = from_lattice(kept[0]);
  for (size_t k = 1; k < kept.size(); ++k) {
    const Similarity bias = from_lattice(kept[k]);
    const Similarity undo{marked_kind.angle - bias.angle, marked_kind.log_scale - bias.log_scale,
                          marked_kind.shift - bias.shift};
    for (Member& m : kept[k].members) m.quad = Applied(m.quad, undo);
    align_kind(kept[k], true);
  }
  // Second: with a few dozen members the jitter leaves a pixel or two. The kinds share the
  // texton's outline (a sprite's tile) while their insides differ: each member aligned to the
  // marked kind's template under Geman-McClure's loss, which lets the differing inside go,
  // moves by what its kind's frame is off; the kind's median of that is taken off.
  MeshAlignOptions outline = align;
  outline.robust_loss = RobustLoss::kGemanMcClure;
  outline.huber_threshold = 0.05;
  outline.num_levels = std::min(2, align.num_levels);
  auto correct_by_outline = [&](Kind& kind) {
    Lattice lattice;
    for (const Member& m : kind.members) {
      Texton t;
      t.quad = m.quad;
      lattice.textons.push_back(t);
    }
    TextonMesh mesh = TextonMesh::FromLattice(lattice, Coupling::kLoose);
    mesh.reference_shape.assign(kind.members.size(), marked);
    AlignMesh(pyramid,
              TemplateBank::Build(std::vector<cv::Mat>(kind.members.size(), kept[0].templ), outline.num_levels),
              outline, &mesh);
    std::vector<Similarity> moved;
    for (size_t i = 0; i < kind.members.size(); ++i) {
      moved.push_back(Relative(kind.members[i].quad, mesh.Quad(static_cast<int>(i))));
    }
    const Similarity off = MedianSimilarity(moved);
    for (Member& m : kind.members) m.quad = Applied(m.quad, off);
    align_kind(kind, true);
  };
  // Twice: the first pass starts a pixel or two off, where the loss's narrow basin is coarse.
  for (int pass = 0; pass < 2; ++pass) {
    for (size_t k = 1; k < kept.size(); ++k) correct_by_outline(kept[k]);
  }
  // Third: a template holds only the texton's inside, so its edge barely shows, and each
  // alignment above still leaves a kind a degree or two off. The image around the members,
  // edge and surroundings, shows it: each kind's median over its members of that context, turned
  // and scaled onto the marked kind's along a band across the edge, gives its frame's error.
  auto kind_context = [&](const Kind& kind) {
    std::vector<cv::Mat> patches;
    for (const Member& m : kind.members) patches.push_back(ContextPatch(gray, m.quad));
    return PixelwiseMedian(patches);
  };
  const cv::Mat marked_context = kind_context(kept[0]);
  // A turn in the quads' own coordinates is one the same way in the frame when c1 -> c2 -> c3
  // turn as the image's x -> y do, and the other way when the points were marked mirrored.
  const cv::Point2d t1 = marked[1] - marked[0], t2 = marked[2] - marked[0];
  const double handedness = t1.x * t2.y - t1.y * t2.x >= 0 ? 1.0 : -1.0;
  for (size_t k = 1; k < kept.size(); ++k) {
    Similarity off = OutlineOffset(kind_context(kept[k]), marked_context);
    off.angle *= handedness;
    for (Member& m : kept[k].members) m.quad = Applied(m.quad, off);
  }

  // Last, each member's own outline where it shows one: the edges of a sprite's tile place it
  // directly, free of its kind's frame error and of the jitter its inside leaves. The outline
  // is the marked texton's shape turned, scaled and moved (outline_fit.h). A kind's median move
  // is its frame's remaining error: it is applied to the members whose outline did not show
  // (two sides hidden by neighbours), and the fit is tried again from there, since a kind's
  // frame a pixel or two off leaves some outlines outside the search.
  if (options.fit_kind_outlines) {
    OutlineFitOptions fit;
    fit.search_px = std::max(1.0, options.outline_search_fraction * side);
    fit.outward_step = OutlinePolarity(gray, marked, fit);
    for (int pass = 0; pass < 2; ++pass) {
      for (Kind& kind : kept) {
        std::vector<Similarity> moved;
        std::vector<std::optional<Quad>> fitted(kind.members.size());
        for (size_t k = 0; k < kind.members.size(); ++k) {
          Member& m = kind.members[k];
          if (m.i == 0 && m.j == 0) continue;
          fitted[k] = FitQuadOutline(gray, m.quad, fit, &marked);
          if (fitted[k]) moved.push_back(Relative(m.quad, *fitted[k]));
        }
        const std::optional<Similarity> off =
            moved.size() >= 3 ? std::optional<Similarity>(MedianSimilarity(moved)) : std::nullopt;
        for (size_t k = 0; k < kind.members.size(); ++k) {
          Member& m = kind.members[k];
          if (!m.unfitted) m.unfitted = m.quad;
          if (fitted[k]) {
            m.quad = *fitted[k];
          } else if (off && !(m.i == 0 && m.j == 0)) {
            m.quad = Applied(m.quad, *off);
          }
        }
      }
    }
  }

  // Validation: inside the frame, convex, about the marked texton's area, still near its
  // lattice place, and like its kind.
  const double area = QuadArea(marked);
  auto valid_as = [&](const Member& m, const Quad& quad, const Kind& kind) {
    const double a = QuadArea(quad);
    // A sprite turns by a few degrees, not by a quarter turn onto the same area.
    const Similarity pose = Relative(m.predicted, quad);
    if (!(QuadInsideFrame(quad, gray.size()) && IsConvexQuad(quad, orientation) && a > 0.5 * area &&
          a < 2.0 * area && cv::norm(QuadCentre(quad) - QuadCentre(m.predicted)) <= 0.5 * side &&
          std::abs(pose.angle) <= kMaxTurn)) {
      return false;
    }
    cv::Mat valid;
    const cv::Mat t = ExtractAlignedTexton(gray, quad, size, &valid);
    return cv::countNonZero(valid) >= options.min_inside_fraction * valid.total() &&
           ZeroMeanNcc(t, kind.templ, valid) >= options.min_kind_ncc && comparable(contrast(t));
  };
  Found found;
  for (const Kind& kind : kept) {
    for (Member m : kind.members) {
      bool ok = (m.i == 0 && m.j == 0) || valid_as(m, m.quad, kind);
      // Placed by an outline that fails validation, a member goes back to where its kind's
      // template had put it, when that is valid: the outline it took was a neighbour's.
      if (!ok && m.unfitted && valid_as(m, *m.unfitted, kind)) {
        m.quad = *m.unfitted;
        ok = true;
      }
      if (!ok) {
        ++rejected;
        continue;
      }
      found.emplace_back(m, &kind.templ);
    }
  }
  // Texton (0, 0) first, the rest by cell.
  std::stable_sort(found.begin(), found.end(), [](const auto& x, const auto& y) {
    const Member& a = x.first;
    const Member& b = y.first;
    const bool a0 = a.i == 0 && a.j == 0, b0 = b.i == 0 && b.j == 0;
    if (a0 != b0) return a0;
    return std::make_pair(a.j, a.i) < std::make_pair(b.j, b.i);
  });
  result.template_image = kept[0].templ;
  result.rings = 1;
  result.rejected = rejected;
  finish_with(found);
  return result;
}

}  // namespace nrt
