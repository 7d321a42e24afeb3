#include "core/lattice.h"

#include <cmath>

namespace nrt {

const char* CouplingName(Coupling coupling) {
  return coupling == Coupling::kTight ? "tight" : "loose";
}

std::optional<Coupling> ParseCoupling(const std::string& name) {
  if (name == "tight") return Coupling::kTight;
  if (name == "loose") return Coupling::kLoose;
  return std::nullopt;
}

cv::Point2d QuadCentre(const Quad& quad) { return (quad[0] + quad[1] + quad[2] + quad[3]) * 0.25; }

double QuadArea(const Quad& quad) {
  // Boundary order c1 -> c2 -> c4 -> c3.
  const cv::Point2d ring[4] = {quad[0], quad[1], quad[3], quad[2]};
  double twice_area = 0.0;
  for (int k = 0; k < 4; ++k) {
    const cv::Point2d& a = ring[k];
    const cv::Point2d& b = ring[(k + 1) % 4];
    twice_area += a.x * b.y - b.x * a.y;
  }
  return std::abs(twice_area) * 0.5;
}

double QuadMeanSide(const Quad& quad) {
  const cv::Point2d ring[4] = {quad[0], quad[1], quad[3], quad[2]};
  double sum = 0.0;
  for (int k = 0; k < 4; ++k) sum += cv::norm(ring[(k + 1) % 4] - ring[k]);
  return sum * 0.25;
}

Quad TranslatedQuad(const Quad& quad, const cv::Point2d& d) {
  return {quad[0] + d, quad[1] + d, quad[2] + d, quad[3] + d};
}

namespace {
double Cross(const cv::Point2d& a, const cv::Point2d& b) { return a.x * b.y - a.y * b.x; }
}  // namespace

double QuadOrientation(const Quad& quad) { return Cross(quad[1] - quad[0], quad[3] - quad[1]) > 0 ? 1.0 : -1.0; }

bool IsConvexQuad(const Quad& quad, double orientation) {
  const cv::Point2d ring[4] = {quad[0], quad[1], quad[3], quad[2]};
  for (int k = 0; k < 4; ++k) {
    const cv::Point2d e1 = ring[(k + 1) % 4] - ring[k];
    const cv::Point2d e2 = ring[(k + 2) % 4] - ring[(k + 1) % 4];
    if (Cross(e1, e2) * orientation <= 0) return false;
  }
  return true;
}

std::pair<cv::Point2d, cv::Point2d> QuadLatticeVectors(const Quad& q) {
  return {(q[1] - q[0] + q[3] - q[2]) * 0.5, (q[2] - q[0] + q[3] - q[1]) * 0.5};
}

bool ConvexQuadContains(const Quad& quad, const cv::Point2d& p) {
  const cv::Point2d ring[4] = {quad[0], quad[1], quad[3], quad[2]};
  int sign = 0;
  for (int k = 0; k < 4; ++k) {
    const double cross = Cross(ring[(k + 1) % 4] - ring[k], p - ring[k]);
    const int s = cross > 0 ? 1 : cross < 0 ? -1 : 0;
    if (s == 0) continue;
    if (sign == 0) sign = s;
    if (s != sign) return false;
  }
  return true;
}

bool QuadInsideFrame(const Quad& quad, cv::Size size) {
  for (const cv::Point2d& p : quad) {
    if (!(p.x >= -0.5 && p.y >= -0.5 && p.x <= size.width - 0.5 && p.y <= size.height - 0.5)) {
      return false;
    }
  }
  return true;
}

QuadSimilaritySums SimilaritySums(const Quad& from, const Quad& to) {
  const cv::Point2d cr = QuadCentre(from), cf = QuadCentre(to);
  QuadSimilaritySums sums;
  for (int c = 0; c < 4; ++c) {
    const cv::Point2d r = from[c] - cr, f = to[c] - cf;
    sums.re += r.x * f.x + r.y * f.y;
    sums.im += r.x * f.y - r.y * f.x;
    sums.rr += r.dot(r);
  }
  return sums;
}

const Texton* Lattice::Find(int i, int j) const {
  for (const Texton& t : textons) {
    if (t.i == i && t.j == j) return &t;
  }
  return nullptr;
}

std::map<std::pair<int, int>, int> Lattice::IndexByCell() const {
  std::map<std::pair<int, int>, int> index;
  for (int k = 0; k < static_cast<int>(textons.size()); ++k) {
    index.emplace(std::make_pair(textons[k].i, textons[k].j), k);
  }
  return index;
}

int Lattice::NumVisible() const {
  int n = 0;
  for (const Texton& t : textons) n += t.Visible() ? 1 : 0;
  return n;
}

const Lattice* LatticeSequence::FindFrame(int index) const {
  for (const Lattice& f : frames) {
    if (f.frame_index == index) return &f;
  }
  return nullptr;
}

std::map<std::pair<int, int>, LatticePointUse> LatticePointUses(const Lattice& lattice) {
  std::map<std::pair<int, int>, LatticePointUse> uses;
  for (const Texton& t : lattice.textons) {
    for (int c = 0; c < 4; ++c) {
      LatticePointUse& use = uses[{t.i + kCornerDi[c], t.j + kCornerDj[c]}];
      ++use.textons;
      use.at = t.quad[c];
    }
  }
  return uses;
}

}  // namespace nrt
