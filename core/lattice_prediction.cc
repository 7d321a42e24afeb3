#include "core/lattice_prediction.h"

#include <cmath>

#include <opencv2/imgproc.hpp>

namespace nrt {

cv::Matx33d CellHomography(const Quad& quad) {
  // Closed form (Heckbert's square-to-quad mapping), with the corners in ring order
  // p0 = c1 (0,0), p1 = c2 (1,0), p2 = c4 (1,1), p3 = c3 (0,1).
  const cv::Point2d p0 = quad[0], p1 = quad[1], p2 = quad[3], p3 = quad[2];
  const cv::Point2d s = p0 - p1 + p2 - p3;  // Zero for a parallelogram (an affine cell).
  const cv::Point2d d1 = p1 - p2, d2 = p3 - p2;
  const double den = d1.x * d2.y - d2.x * d1.y;
  if (std::abs(den) > 1e-9 * (d1.dot(d1) + d2.dot(d2))) {
    const double g = (s.x * d2.y - d2.x * s.y) / den;
    const double h = (d1.x * s.y - s.x * d1.y) / den;
    return cv::Matx33d(p1.x - p0.x + g * p1.x, p3.x - p0.x + h * p3.x, p0.x,
                       p1.y - p0.y + g * p1.y, p3.y - p0.y + h * p3.y, p0.y,
                       g, h, 1.0);
  }
  // c2, c4 and c3 (nearly) on a line: no homography maps the cell there; the least-squares
  // solution is as good a prediction as any, and the aligner or the validation sorts it out.
  const cv::Point2f unit[4] = {{0, 0}, {1, 0}, {0, 1}, {1, 1}};
  const cv::Point2f dst[4] = {quad[0], quad[1], quad[2], quad[3]};
  return cv::Matx33d(cv::getPerspectiveTransform(unit, dst, cv::DECOMP_SVD));
}

Quad QuadFromHomography(const cv::Matx33d& h) {
  Quad quad;
  const cv::Vec3d unit[4] = {{0, 0, 1}, {1, 0, 1}, {0, 1, 1}, {1, 1, 1}};
  for (int k = 0; k < 4; ++k) {
    const cv::Vec3d p = h * unit[k];
    quad[k] = {p[0] / p[2], p[1] / p[2]};
  }
  return quad;
}

std::optional<Quad> PredictQuad(const std::map<CellKey, Quad>& known, int i, int j) {
  // Direction (di, dj) from the new cell towards its neighbours.
  constexpr int kDirs[4][2] = {{-1, 0}, {1, 0}, {0, -1}, {0, 1}};
  Quad sum{};
  int count = 0;
  for (const auto& d : kDirs) {
    auto near = known.find({i + d[0], j + d[1]});
    if (near == known.end()) continue;
    auto far = known.find({i + 2 * d[0], j + 2 * d[1]});
    Quad predicted;
    if (far != known.end()) {
      const cv::Matx33d a_near = CellHomography(near->second);
      const cv::Matx33d a_far = CellHomography(far->second);
      predicted = QuadFromHomography(a_near * a_far.inv() * a_near);
    } else {
      // Translate the neighbour by its own lattice vector pointing towards (i, j).
      const Quad& q = near->second;
      const auto [t1, t2] = QuadLatticeVectors(q);
      const cv::Point2d step = d[0] != 0 ? t1 * -d[0] : t2 * -d[1];
      for (int k = 0; k < 4; ++k) predicted[k] = q[k] + step;
    }
    for (int k = 0; k < 4; ++k) sum[k] += predicted[k];
    ++count;
  }
  if (count == 0) return std::nullopt;
  for (int k = 0; k < 4; ++k) sum[k] *= 1.0 / count;
  return sum;
}

}  // namespace nrt
