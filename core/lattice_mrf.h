// The lattice structure model (Lin & Liu 2007, Secs. 4.2.1, 4.2.3, 4.2.4): cloth-like springs
// between texton centres with time-adaptive rest lengths, and the geometric visibility score.
#pragma once

#include <array>
#include <opencv2/core.hpp>
#include <vector>

#include "core/lattice.h"
#include "core/lattice_prediction.h"
#include "core/status.h"

namespace nrt {

// Which lattice neighbours are joined by springs (paper Fig. 5, Sec. 6.5.1).
enum class Neighbourhood {
  k8,   // Structural (+-1, 0), (0, +-1) and shear (+-1, +-1).
  k12,  // k8 plus flexion (+-2, 0), (0, +-2): the paper's choice.
  k16,  // k12 plus the second diagonals (+-2, +-2).
};

// The offsets (di, dj) of one node's neighbours, both signs.
std::vector<CellKey> NeighbourOffsets(Neighbourhood neighbourhood);

struct SpringOptions {
  // Spring weight beta of eqs. (3), (11). Paper: 2. Applied to the squared length error
  // relative to the rest length, so it is independent of texton size (notes B).
  double weight = 2.0;
  // Rest-length decay gamma of eq. (14), per frame. Paper: 0.2.
  double rest_decay_per_frame = 0.2;
  Neighbourhood neighbourhood = Neighbourhood::k12;

  Status Validate() const;
};

// Springs between the textons of one lattice, with their rest lengths.
class SpringNetwork {
 public:
  struct Spring {
    int a = 0;  // Texton indices into the lattice the network was built from.
    int b = 0;
    double rest_length = 0.0;  // l_t^{ab} of eq. (14), px.
    double initial_length = 0.0;
  };

  // One spring per neighbouring pair present in `lattice`; rest lengths are the current
  // distances between texton centres (eq. 14 is initialised with the first frame).
  SpringNetwork(const Lattice& lattice, const SpringOptions& options);

  const std::vector<Spring>& springs() const { return springs_; }
  // Restores a rest length learned earlier (the tracker keeps them by texton pair while the
  // set of textons changes).
  void SetRestLength(size_t spring, double length) { springs_[spring].rest_length = length; }

  // log phi of eqs. (11)-(12): -beta ((|c_a - c_b| - l) / l)^2 v_a v_b.
  double LogPotential(const Spring& s,
                      const cv::Point2d& centre_a,
                      const cv::Point2d& centre_b,
                      double visibility_a,
                      double visibility_b) const;

  // LogPotential for every pair of `centres_a` (rows) and `centres_b` (columns), row-major into
  // `out` (centres_a.size() x centres_b.size()): an edge's table of particle pairs.
  void LogPotentials(const Spring& s,
                     const std::vector<cv::Point2d>& centres_a,
                     const std::vector<cv::Point2d>& centres_b,
                     double visibility_a,
                     double visibility_b,
                     double* out) const;

  // Eq. (14) in recursive form: l_{t+1} = (1 - e^-gamma) d_t + e^-gamma l_t, the exponentially
  // weighted mean of the measured lengths d of past frames. Only springs between two visible
  // textons learn (an occluded texton's position is a guess). `centres` and `visible` are per
  // texton, in lattice order.
  void UpdateRestLengths(const std::vector<cv::Point2d>& centres, const std::vector<bool>& visible);

 private:
  SpringOptions options_;
  std::vector<Spring> springs_;
};

struct VisibilityOptions {
  // lambda of eq. (8). Not given in the paper; 2 makes a 25 % change of both area and sides
  // give v = 0.5 (notes B).
  double lambda = 2.0;

  Status Validate() const;
};

// Geometric visibility score of eq. (8): v = 1 / (1 + lambda |s - s*| / s* +
// lambda / 4 sum_k |b_k - b*_k| / b*_k), s the area and b_k the sides of `quad`, * the texton's
// reference shape. In (0, 1].
double GeometricVisibility(const Quad& quad, const Quad& reference, const VisibilityOptions& o);

}  // namespace nrt
