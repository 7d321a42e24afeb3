// Image alignment of textons to their templates (Lin & Liu 2007, eqs. (6) and (7)).
//
// Minimises  sum_i v_i sum_p [g_i T_i(p) + b_i - I(W(p; A))]^2  over the mesh vertices A and a
// per-texton gain g_i and bias b_i, where W is the two-triangle piecewise-affine warp of each
// texton (texton_geometry.h). With shared vertices (tight coupling) this is eq. (7), one
// piecewise-affine warp over the whole lattice; with unshared vertices (loose coupling) it
// separates into eq. (6) per texton. The gain/bias terms make alignment robust to lighting
// change between the template and the frame; they are not in the paper, which assumes constant
// brightness and relies on template update instead.
//
// Solver: Gauss-Newton with Levenberg-Marquardt damping on the sparse normal equations (Eigen
// SimplicialLDLT), coarse to fine over a GrayPyramid. Deterministic; parallel over textons. The
// per-sample work is in normal_equations.h.
#pragma once

#include <memory>
#include <vector>

#include <opencv2/core.hpp>

#include "core/image_pyramid.h"
#include "core/normal_equations.h"
#include "core/status.h"
#include "core/texton_mesh.h"

namespace nrt {

enum class ShapePrior { kStart, kSimilarity };

struct MeshAlignOptions {
  // Pyramid levels used, coarse to fine; 1 = full resolution only. Must not exceed the
  // pyramid's levels (extra levels are ignored).
  int num_levels = 3;
  // Finest level refined (0 = full resolution); > 0 gives a quick coarse alignment only.
  int finest_level = 0;
  // Gauss-Newton iterations per level, >= 1.
  int max_iterations = 30;
  // Stop a level when no vertex moves more than this (px of level 0). Notes C: 0.01 px.
  double min_step_px = 0.01;
  // A level also ends when an accepted step lowers the cost by less than this fraction of it:
  // a vertex that slides along a weakly determined direction (the edge of an occluder) by a
  // tenth of a pixel an iteration would otherwise hold the whole mesh to max_iterations.
  double min_relative_decrease = 1e-5;
  // A level also ends when the judged vertices' root-mean-square step falls below this (px of
  // level 0; 0 = not): the mesh has settled, and what still moves by more than min_step_px is
  // a vertex or two sliding along a weakly determined direction, a pull on the whole mesh's
  // cost too small for the criterion above on a mesh of a hundred textons. That last step is
  // taken without evaluating it, and a rejected step under 3 times this ends the level too
  // (the cost's noise floor).
  double min_rms_step_px = 0.0;
  // The finest level's runs that a curved refresh follows (curved_refreshes) end at this RMS
  // step when it is the larger: the refresh runs the level again from where they end, and
  // only the last run needs to settle to min_rms_step_px. 0 = min_rms_step_px throughout.
  double pre_refresh_min_rms_step_px = 0.0;
  // Only vertices of a cell with at least this weight decide convergence (min_step_px). A
  // vertex held only by occluded cells has little more than the anchor to fix it and slides on
  // the occluder's texture; the tracker places such textons from their neighbours.
  double convergence_min_weight = 0.3;
  // Initial Levenberg-Marquardt damping, relative to the Hessian diagonal. Notes C: 1e-3.
  double initial_damping = 1e-3;
  // The least damping a step is retried at after a rejected one (relative to the Hessian's
  // diagonal, which changes the step only from about 1e-2 on). Near the optimum a rejected
  // step mostly overshoots it (the bilinear cost is rougher than its quadratic model there),
  // and about half the step, damping 1, is where the tracker's passes went on to accept it
  // (on the suite's perspective shot about three times in four rather than at 1e-2 or 1e-1).
  double min_rejected_damping = 1e-2;
  // Estimate per-texton gain and bias (robust to lighting change); false fixes g = 1, b = 0.
  bool estimate_gain_bias = true;
  // Weak pull of each vertex towards its starting position (per px^2, relative to the mean
  // Hessian diagonal); keeps textons with little texture or weight from wandering. 0 = off.
  double anchor_weight = 1e-4;
  // Pull of each texton's shape (its corners relative to their mean) towards its shape at the
  // start, leaving its translation free (relative to the mean Hessian diagonal, like the
  // anchor). A texton aligned on its own from a start a few pixels off can trade its shape for
  // a partial match with its identical neighbours (on a loose lattice it shrank by about a
  // pixel per pass); this holds the shape while it moves. 0 = off.
  double shape_weight = 0.0;
  // What the shape pull holds: kStart the corners' offsets from their mean as they start;
  // kSimilarity only the shape up to a rotation and a scale within 15 % (held beyond), of
  // TextonMesh::reference_shape where the mesh has one (else of the start). A sprite in a
  // crowd turns and nears the camera but keeps its outline; pulling it towards its first
  // frame's shape that way stops the small shape errors of each frame's alignment adding up.
  ShapePrior shape_prior = ShapePrior::kStart;
  // Scale of the robust loss on the residual (intensity units, images in [0, 1]): Huber's
  // threshold, beyond which residuals count linearly, so occluder pixels inside a texton pull
  // less; or Geman-McClure's c (robust_loss). 0 = plain least squares.
  double huber_threshold = 0.0;
  // Huber, or Geman-McClure, whose pull fades to nothing far beyond the scale (a moving shadow
  // inside a loose texton; normal_equations.h).
  RobustLoss robust_loss = RobustLoss::kHuber;
  // Use every n-th template sample along each axis on levels whose template is at least 16 px
  // a side (1 = all). 2 quarters the cost; the 8 + 2 unknowns of a texton stay well
  // determined by the remaining hundreds of samples.
  int sample_stride = 1;
  // Warp the inside of each texton with the curved warp (curved_warp.h: the Catmull-Rom patch
  // through the lattice points around it) instead of the plain two triangles. The vertices
  // are the same unknowns; on curved or stretching surfaces their fit is unbiased to second
  // order. Templates should be extracted with the same warp (ExtractAlignedTextons).
  bool curved_warp = true;
  // Times the finest level is run again with the curved warp's correction recomputed from the
  // vertices it converged to (the correction is held fixed within a run; see mesh_align.cc).
  int curved_refreshes = 0;

  Status Validate() const;
};

enum class AlignTermination { kConverged, kMaxIterations, kNoValidPixels };

struct MeshAlignResult {
  AlignTermination termination = AlignTermination::kNoValidPixels;
  int iterations = 0;           // Over all levels.
  int evaluations = 0;          // Cost and normal-equation evaluations, rejected steps included.
  double rms_residual = 0.0;    // Final weighted RMS of g T + b - I(W) (image units).
  std::vector<double> cell_rms;  // Per cell, unweighted, over its valid pixels.
  std::vector<double> cell_gain;
  std::vector<double> cell_bias;
  std::vector<double> cell_valid_fraction;  // Template samples that fell inside the image.

  bool Converged() const { return termination == AlignTermination::kConverged; }
};

// Templates at every pyramid level, built once and reused while the templates do not change.
struct TemplateBank {
  cv::Size size;                            // Level-0 template size (w, h).
  std::vector<std::vector<cv::Mat>> level;  // level[L][cell]: CV_32FC1 templates.

  // `templates` are CV_32FC1, all of `size`; one per mesh cell.
  static TemplateBank Build(const std::vector<cv::Mat>& templates, int num_levels);
};

// The normal equations' sparsity pattern and its symbolic analysis (fill-reducing ordering,
// elimination tree), kept by a caller that aligns meshes of one topology again and again (the
// tracker: three passes a frame over the same lattice). AlignMesh reuses them while the mesh's
// cells and vertex count are those they were made for, and remakes them otherwise; the result
// does not depend on what the workspace held.
class MeshAlignWorkspace {
 public:
  MeshAlignWorkspace();
  ~MeshAlignWorkspace();
  MeshAlignWorkspace(MeshAlignWorkspace&&) noexcept;
  MeshAlignWorkspace& operator=(MeshAlignWorkspace&&) noexcept;

  struct Analysis;
  std::unique_ptr<Analysis> analysis;
};

// Refines mesh->vertices in place. Cells with weight 0 contribute nothing (their vertices are
// held by the anchor and their neighbours). `workspace` may be null.
MeshAlignResult AlignMesh(const GrayPyramid& image,
                          const TemplateBank& templates,
                          const MeshAlignOptions& options,
                          TextonMesh* mesh,
                          MeshAlignWorkspace* workspace = nullptr);

}  // namespace nrt
