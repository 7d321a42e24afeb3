#include "core/lattice_tracker.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <set>

#include "core/bilinear_avx2.h"
#include "core/check.h"
#include "core/curved_warp.h"
#include "core/fold_mirror.h"
#include "core/image_pyramid.h"
#include "core/lattice_prediction.h"
#include "core/local_motion.h"
#include "core/order_statistics.h"
#include "core/template_pca.h"
#include "core/texton_geometry.h"
#include "core/texton_mesh.h"

namespace nrt {

Status ParticleOptions::Validate() const {
  if (num_particles < 1) return InvalidArgument("ParticleOptions.num_particles must be >= 1");
  if (!(sigma_fraction >= 0)) return InvalidArgument("ParticleOptions.sigma_fraction must be >= 0");
  if (score_level < 0) return InvalidArgument("ParticleOptions.score_level must be >= 0");
  if (!(appearance_weight > 0)) {
    return InvalidArgument("ParticleOptions.appearance_weight must be > 0");
  }
  return Status::Ok();
}

Status TemplateUpdateOptions::Validate() const {
  if (!(max_drift_px >= 0)) return InvalidArgument("TemplateUpdateOptions.max_drift_px must be >= 0");
  if (!(pca_energy > 0 && pca_energy <= 1)) {
    return InvalidArgument("TemplateUpdateOptions.pca_energy must be in (0, 1]");
  }
  return Status::Ok();
}

Status OcclusionOptions::Validate() const {
  if (!(inlier_sigmas > 0)) return InvalidArgument("OcclusionOptions.inlier_sigmas must be > 0");
  if (!(min_residual_scale > 0)) {
    return InvalidArgument("OcclusionOptions.min_residual_scale must be > 0");
  }
  if (!(drop_inside_fraction >= 0 && drop_inside_fraction <= 1)) {
    return InvalidArgument("OcclusionOptions.drop_inside_fraction must be in [0, 1]");
  }
  if (!(min_correlation >= -1 && min_correlation < 1)) {
    return InvalidArgument("OcclusionOptions.min_correlation must be in [-1, 1)");
  }
  if (!(max_gain_change == 0 || max_gain_change > 1)) {
    return InvalidArgument("OcclusionOptions.max_gain_change must be 0 or > 1");
  }
  if (gain_adapt_frames < 1) return InvalidArgument("OcclusionOptions.gain_adapt_frames must be >= 1");
  return Status::Ok();
}

Status TrackerOptions::Validate() const {
  NRT_RETURN_IF_ERROR(detect.Validate());
  NRT_RETURN_IF_ERROR(align.Validate());
  NRT_RETURN_IF_ERROR(global_align.Validate());
  NRT_RETURN_IF_ERROR(drift_align.Validate());
  NRT_RETURN_IF_ERROR(springs.Validate());
  NRT_RETURN_IF_ERROR(visibility.Validate());
  NRT_RETURN_IF_ERROR(bp.Validate());
  NRT_RETURN_IF_ERROR(particles.Validate());
  NRT_RETURN_IF_ERROR(update.Validate());
  NRT_RETURN_IF_ERROR(occlusion.Validate());
  NRT_RETURN_IF_ERROR(global_motion.Validate());
  NRT_RETURN_IF_ERROR(local_motion.Validate());
  NRT_RETURN_IF_ERROR(lattice_points.Validate());
  NRT_RETURN_IF_ERROR(fold_mirror.Validate());
  if (!(max_mirrored_jump_fraction > 0)) {
    return InvalidArgument("TrackerOptions.max_mirrored_jump_fraction must be > 0");
  }
  if (mirrored_extension_rings < 0) {
    return InvalidArgument("TrackerOptions.mirrored_extension_rings must be >= 0");
  }
  if (grow_every_frames < 0) return InvalidArgument("TrackerOptions.grow_every_frames must be >= 0");
  if (!(revive_min_shift_fraction >= 0)) {
    return InvalidArgument("TrackerOptions.revive_min_shift_fraction must be >= 0");
  }
  if (!(loose_shape_weight >= 0)) return InvalidArgument("TrackerOptions.loose_shape_weight must be >= 0");
  return Status::Ok();
}

namespace {

using Clock = std::chrono::steady_clock;


// Inlier fraction from which a texton counts as well seen (its residual scale and gain become
// the references of later frames).
constexpr double kWellSeenFraction = 0.9;
// Correlation of template and image from which the template's structure is clearly seen.
constexpr double kClearCorrelation = 0.9;

struct TextonTrack {
  int i = 0;
  int j = 0;
  Quad quad;      // Frame t-1 (after Track: frame t).
  Quad previous;  // Frame t-2.
  Quad first_quad;  // Where it started (its first template's frame).
  double visibility = 1.0;
  // This frame's visibility by its appearance when the lattice around it held it lost (0
  // otherwise): what it is seen with if growth confirms its place.
  double held_visibility = 0.0;
  cv::Mat first_template;    // T_1, level 0, CV_32FC1.
  cv::Mat current_template;  // T_t.
  double typical_scale = 0.0;  // Robust residual scale when well visible.
  double reference_gain = 1.0;  // Gain of the last frame it was well visible in (vs. T_1).
  int gain_jump_frames = 0;     // Consecutive frames its gain has been off the reference.
  std::unique_ptr<ParticleSet> particles;
};

Eigen::VectorXd ToVector(const cv::Point2d& p) { return Eigen::Vector2d(p.x, p.y); }
cv::Point2d ToPoint(const Eigen::VectorXd& v) { return {v[0], v[1]}; }

// A new track at texton `t`, moving from `previous` (its velocity), with its first template.
TextonTrack StartTrack(const Texton& t,
                       const Quad& previous,
                       const cv::Mat& first_template,
                       const TrackerOptions& options) {
  TextonTrack track;
  track.i = t.i;
  track.j = t.j;
  track.quad = t.quad;
  track.previous = previous;
  track.first_quad = t.quad;
  track.visibility = 1.0;
  track.first_template = first_template;
  track.current_template = first_template.clone();
  track.typical_scale = options.occlusion.min_residual_scale;
  track.particles = std::make_unique<ParticleSet>(options.particles.num_particles,
                                                  ToVector(QuadCentre(t.quad)),
                                                  ToVector(QuadCentre(previous)));
  return track;
}

// Fraction of template samples that the image explains at `quad` after a trimmed
// least-squares gain/bias fit: an estimate of the fraction of the texton that is seen.
struct Appearance {
  double inlier_fraction = 0.0;
  double inside_fraction = 0.0;
  double scale = 0.0;  // Robust residual scale.
  double gain = 0.0;   // Of the fit: image = gain * template + bias.
  double correlation = 0.0;  // Of template and image over the better half of the samples.
};

// Means, variances and covariance of template values t and image values i over the samples
// `use` marks.
struct Moments {
  int count = 0;
  double mean_t = 0, mean_i = 0, var_t = 0, var_i = 0, cov = 0;
};
// Sums of the template values t and image values i over some of the samples.
struct MomentSums {
  int count = 0;
  double st = 0, si = 0, stt = 0, sii = 0, sti = 0;

  Moments Finish() const {
    Moments m;
    m.count = count;
    if (count == 0) return m;
    const double n = count;
    m.mean_t = st / n;
    m.mean_i = si / n;
    m.var_t = stt / n - m.mean_t * m.mean_t;
    m.var_i = sii / n - m.mean_i * m.mean_i;
    m.cov = sti / n - m.mean_t * m.mean_i;
    return m;
  }
};

// MomentSums over the samples k < n with r[k] <= limit (every sample without r). Each sum runs
// in four partial sums, sample k in lane k % 4, added lane by lane at the end: four chains of
// additions side by side, and the same values with or without AVX2 (the vector path makes the
// same operations lane by lane, without FMA). A dropped sample adds t m and i m with m = 0 (a
// product, not a select: no branch on a coin toss; a sum plus a zero of either sign is the sum).
struct MomentLanes {
  double st[4] = {}, si[4] = {}, stt[4] = {}, sii[4] = {}, sti[4] = {};
  int count = 0;

  void Add(int lane, float t, float i, bool keep) {
    const double m = keep;
    const double td = t * m, id = i * m;
    st[lane] += td;
    si[lane] += id;
    stt[lane] += td * td;
    sii[lane] += id * id;
    sti[lane] += td * id;
    count += keep;
  }
  MomentSums Total() const {
    MomentSums s;
    s.count = count;
    s.st = ((st[0] + st[1]) + st[2]) + st[3];
    s.si = ((si[0] + si[1]) + si[2]) + si[3];
    s.stt = ((stt[0] + stt[1]) + stt[2]) + stt[3];
    s.sii = ((sii[0] + sii[1]) + sii[2]) + sii[3];
    s.sti = ((sti[0] + sti[1]) + sti[2]) + sti[3];
    return s;
  }
};

#ifdef NRT_HAVE_AVX2_BILINEAR
// The first n - n % 4 samples of SumMoments into `lanes`, four at a time.
__attribute__((target("avx2"))) size_t SumMomentsAvx2(const float* t, const float* i, size_t n, const float* r,
                                                      float limit, MomentLanes* lanes) {
  const size_t done = n - n % 4;
  __m256d st = _mm256_setzero_pd(), si = st, stt = st, sii = st, sti = st;
  const __m256d one = _mm256_set1_pd(1.0);
  const __m128 limit_v = _mm_set1_ps(limit);
  __m128i count = _mm_setzero_si128();
  for (size_t k = 0; k < done; k += 4) {
    __m256d m = one;
    if (r != nullptr) {
      const __m128 keep = _mm_cmple_ps(_mm_loadu_ps(r + k), limit_v);
      count = _mm_sub_epi32(count, _mm_castps_si128(keep));
      m = _mm256_and_pd(_mm256_castsi256_pd(_mm256_cvtepi32_epi64(_mm_castps_si128(keep))), one);
    }
    const __m256d td = _mm256_mul_pd(_mm256_cvtps_pd(_mm_loadu_ps(t + k)), m);
    const __m256d id = _mm256_mul_pd(_mm256_cvtps_pd(_mm_loadu_ps(i + k)), m);
    st = _mm256_add_pd(st, td);
    si = _mm256_add_pd(si, id);
    stt = _mm256_add_pd(stt, _mm256_mul_pd(td, td));
    sii = _mm256_add_pd(sii, _mm256_mul_pd(id, id));
    sti = _mm256_add_pd(sti, _mm256_mul_pd(td, id));
  }
  _mm256_storeu_pd(lanes->st, st);
  _mm256_storeu_pd(lanes->si, si);
  _mm256_storeu_pd(lanes->stt, stt);
  _mm256_storeu_pd(lanes->sii, sii);
  _mm256_storeu_pd(lanes->sti, sti);
  alignas(16) int counts[4];
  _mm_store_si128(reinterpret_cast<__m128i*>(counts), count);
  lanes->count = r != nullptr ? counts[0] + counts[1] + counts[2] + counts[3] : static_cast<int>(done);
  return done;
}
#endif

MomentSums SumMoments(const float* t, const float* i, size_t n, const float* r, float limit) {
  MomentLanes lanes;
  size_t k = 0;
#ifdef NRT_HAVE_AVX2_BILINEAR
  if (ProcessorHasAvx2()) k = SumMomentsAvx2(t, i, n, r, limit, &lanes);
#endif
  for (; k < n; ++k) lanes.Add(static_cast<int>(k % 4), t[k], i[k], r == nullptr || r[k] <= limit);
  return lanes.Total();
}

Appearance MeasureAppearance(const cv::Mat& image,
                             const cv::Mat& templ,
                             const std::vector<TemplateSample>& samples,
                             const Quad& quad,
                             double scale_cap,
                             const OcclusionOptions& options) {
  // Scratch reused across calls on the same thread (this runs for every texton, twice a frame).
  thread_local std::vector<float> t_values, i_values, abs_r;
  t_values.clear();
  i_values.clear();
  // Where every sample's bilinear neighbourhood is inside the image, the test per sample can
  // go (the same values either way).
  thread_local WarpedSamples w;
  w.Warp(templ, samples, quad);
  const size_t count = samples.size();
  if (w.InsideAt(image)) {
    t_values = w.t;
    i_values.resize(count);
    SampleBilinearInsideMany(image, w.x.data(), w.y.data(), count, i_values.data());
  } else {
    // The samples inside, in sample order (VisitWarpedSamples' selection).
    for (size_t k = 0; k < count; ++k) {
      float value = 0.0f;
      if (!SampleBilinear(image, w.x[k], w.y[k], &value)) continue;
      t_values.push_back(w.t[k]);
      i_values.push_back(value);
    }
  }
  Appearance a;
  const size_t n = t_values.size();
  a.inside_fraction = samples.empty() ? 0.0 : double(n) / samples.size();
  if (n < 8) return a;
  abs_r.resize(n);
  // Plain pointers: stores through them cannot alias the vectors themselves.
  const float* tv = t_values.data();
  const float* iv = i_values.data();
  float* r = abs_r.data();
  double gain = 1.0, bias = 0.0;
  // The moments over the samples the last round kept (all at first).
  Moments mo = SumMoments(tv, iv, n, nullptr, 0.0f).Finish();
  for (int round = 0; round < 3; ++round) {
    if (mo.count < 4) break;
    gain = mo.var_t > 1e-9 ? std::clamp(mo.cov / mo.var_t, 0.05, 20.0) : 1.0;
    bias = mo.mean_i - gain * mo.mean_t;
    for (size_t k = 0; k < n; ++k) r[k] = static_cast<float>(std::abs(gain * tv[k] + bias - iv[k]));
    // Keep the better half for the next fit: robust to up to half the texton occluded.
    const float median = KthSmallestNonNegative(r, n, n / 2);
    mo = SumMoments(tv, iv, n, r, median).Finish();
    a.scale = 1.4826 * median;
  }
  // A smooth occluder "explains" any template with a near-zero gain and its mean: the residual
  // test alone would call it seen. The template's structure must be there: the correlation of
  // template and image over the better half of the samples (the seen part of a partly occluded
  // texton) must reach min_correlation. `mo` is over that half.
  a.correlation = mo.var_t > 1e-12 && mo.var_i > 1e-12 ? mo.cov / std::sqrt(mo.var_t * mo.var_i) : 0.0;
  if (a.correlation < options.min_correlation) return a;  // Nothing of the texton is seen.
  const double scale = std::clamp(a.scale, options.min_residual_scale,
                                  std::max(options.min_residual_scale, scale_cap));
  const double threshold = options.inlier_sigmas * scale;
  int inliers = 0;
  for (size_t k = 0; k < n; ++k) inliers += abs_r[k] <= threshold ? 1 : 0;
  a.inlier_fraction = double(inliers) / samples.size();
  a.gain = gain;
  return a;
}

// The lattice's motion that the constant-velocity prediction implies: its bounding box and
// lattice vectors now, and the least-squares affine map of texton centres from `textons`
// (frame t-1) to `predicted` (frame t), as a translation of their centroid and a linear part.
LatticeMotionPrior PredictedMotion(const std::vector<TextonTrack>& textons, const Lattice& predicted) {
  LatticeMotionPrior prior;
  const int n = static_cast<int>(textons.size());
  cv::Point2d low(1e30, 1e30), high(-1e30, -1e30), moved(0, 0);
  for (int k = 0; k < n; ++k) {
    const Quad& q = textons[k].quad;
    prior.centre += QuadCentre(q) * (1.0 / n);
    moved += QuadCentre(predicted.textons[k].quad) * (1.0 / n);
    prior.t1 += 0.5 * ((q[1] - q[0]) + (q[3] - q[2])) * (1.0 / n);
    prior.t2 += 0.5 * ((q[2] - q[0]) + (q[3] - q[1])) * (1.0 / n);
    for (const cv::Point2d& c : q) {
      low = {std::min(low.x, c.x), std::min(low.y, c.y)};
      high = {std::max(high.x, c.x), std::max(high.y, c.y)};
    }
  }
  prior.box = cv::Rect2d(low, high);
  prior.translation = moved - prior.centre;
  cv::Matx22d pp = cv::Matx22d::zeros(), qp = cv::Matx22d::zeros();
  for (int k = 0; k < n; ++k) {
    const cv::Vec2d p(QuadCentre(textons[k].quad) - prior.centre);
    const cv::Vec2d q(QuadCentre(predicted.textons[k].quad) - moved);
    pp += p * p.t();
    qp += q * p.t();
  }
  // A single row or column of textons does not fix a linear map: keep the identity.
  if (cv::determinant(pp) > 1e-6 * std::pow(cv::trace(pp), 2)) prior.linear = qp * pp.inv();
  return prior;
}

// Shared corners of a tight lattice: a seen texton's corner wins over an occluded
// neighbour's guess. `T` has i, j, quad and visibility (Texton, TextonTrack).
template <typename T>
void ShareSeenCorners(std::vector<T>* textons) {
  std::map<CellKey, cv::Point2d> point;
  for (const T& t : *textons) {
    if (t.visibility < kVisibleThreshold) continue;
    for (int c = 0; c < 4; ++c) point[{t.i + kCornerDi[c], t.j + kCornerDj[c]}] = t.quad[c];
  }
  for (T& t : *textons) {
    if (t.visibility >= kVisibleThreshold) continue;
    for (int c = 0; c < 4; ++c) {
      auto it = point.find({t.i + kCornerDi[c], t.j + kCornerDj[c]});
      if (it != point.end()) t.quad[c] = it->second;
    }
  }
}

}  // namespace

struct LatticeTracker::State {
  std::vector<TextonTrack> textons;
  cv::Size template_size;
  cv::Mat median_template;  // For entering textons and the single-template mode.
  cv::Mat growth_template;  // The growth image's, when Track is given one.
  // Loose lattices followed by their lattice points: the neighbourhoods they are matched with,
  // cut around the marked texton's detected c1; empty when the textons are aligned as quads.
  cv::Mat point_patch;
  std::map<CellKey, cv::Mat> edge_point_patches;  // Their own, for points on the pattern's edge.
  std::map<std::pair<CellKey, CellKey>, double> rest_length;
  std::mt19937_64 rng;
  int frame_index = 0;
  std::vector<std::vector<TemplateSample>> samples_at_level;
  std::vector<cv::Size> size_at_level;
  int pyramid_levels = 1;
  std::vector<cv::Mat> previous_levels;  // The previous frame's pyramid, for the global motion.
  // The textons last reported mirrored (TrackerOptions::find_mirrored).
  std::map<CellKey, Quad> mirrored_quads;
  // Belief propagation's graph and scratch memory, kept from frame to frame so that their
  // megabytes are not allocated afresh for every frame.
  PairwiseMrf mrf;
  BeliefPropagationWorkspace bp_workspace;
  // The normal equations' analysis, shared by the frame's three alignment passes (one lattice).
  MeshAlignWorkspace align_workspace;

  Lattice CurrentLattice() const {
    Lattice lattice;
    lattice.frame_index = frame_index;
    for (const TextonTrack& t : textons) {
      Texton out;
      out.i = t.i;
      out.j = t.j;
      out.quad = t.quad;
      out.visibility = t.visibility;
      lattice.textons.push_back(out);
    }
    return lattice;
  }
};

LatticeTracker::LatticeTracker(const TrackerOptions& options)
    : options_(options), state_(std::make_unique<State>()) {}

LatticeTracker::~LatticeTracker() = default;

StatusOr<std::unique_ptr<LatticeTracker>> LatticeTracker::Create(const cv::Mat& gray,
                                                                  const TextonPoints& points,
                                                                  const TrackerOptions& options) {
  NRT_RETURN_IF_ERROR(options.Validate());
  DetectOptions detect = options.detect;
  detect.coupling = options.coupling;
  NRT_ASSIGN_OR_RETURN(DetectResult detection, DetectLattice(gray, points, detect));
  TrackerOptions with_coupling = options;
  with_coupling.detect = detect;
  return Start(gray, std::move(detection), with_coupling);
}

StatusOr<std::unique_ptr<LatticeTracker>> LatticeTracker::Create(const cv::Mat& gray,
                                                                  const Lattice& start,
                                                                  const TrackerOptions& options) {
  NRT_RETURN_IF_ERROR(options.Validate());
  TrackerOptions with_coupling = options;
  with_coupling.detect.coupling = options.coupling;
  NRT_ASSIGN_OR_RETURN(DetectResult detection, DescribeLattice(gray, start, with_coupling.detect));
  return Start(gray, std::move(detection), with_coupling);
}

// `options.detect.coupling` is `options.coupling`.
std::unique_ptr<LatticeTracker> LatticeTracker::Start(const cv::Mat& gray, DetectResult detection,
                                                      const TrackerOptions& options) {
  std::unique_ptr<LatticeTracker> tracker(new LatticeTracker(options));
  State& s = *tracker->state_;
  s.rng.seed(options.seed);
  s.template_size = detection.template_size;
  // Detection's final template is already the median texton of the first frame.
  s.median_template = detection.template_image;
  if (options.coupling == Coupling::kLoose && options.lattice_points.enabled &&
      detection.matched_lattice_points) {
    const Texton& marked = *detection.lattice.Find(0, 0);
    const cv::Mat gray_float = GrayToFloat(gray);
    const double side = QuadMeanSide(marked.quad);
    s.point_patch = ExtractLatticePointPatch(gray_float, marked.quad[0], side, options.lattice_points);
    // A point on the pattern's edge has background in its neighbourhood, which the marked
    // c1's lacks: such points are matched with their own neighbourhood of the first frame.
    for (const auto& [key, use] : LatticePointUses(detection.lattice)) {
      if (use.textons == 4) continue;
      s.edge_point_patches[key] = ExtractLatticePointPatch(gray_float, use.at, side, options.lattice_points);
    }
  }
  s.pyramid_levels = std::max({options.align.num_levels, options.global_align.num_levels,
                               options.particles.score_level + 1, options.global_motion.max_level + 1,
                               options.detect.candidate_align.num_levels});
  const TemplateBank sizes = TemplateBank::Build({s.median_template}, s.pyramid_levels);
  for (const auto& level : sizes.level) {
    s.size_at_level.push_back(level[0].size());
    s.samples_at_level.push_back(TemplateSamples(level[0].size()));
  }
  for (size_t k = 0; k < detection.lattice.textons.size(); ++k) {
    const Texton& t = detection.lattice.textons[k];
    s.textons.push_back(StartTrack(t, t.quad,
                                   options.update.mode == TemplateMode::kSingle
                                       ? s.median_template
                                       : detection.aligned[k],
                                   options));
  }
  if (options.global_motion.enabled) {
    for (const cv::Mat& level : BuildGrayPyramid(gray, s.pyramid_levels).image) {
      s.previous_levels.push_back(level.clone());
    }
  }
  tracker->detection_ = std::move(detection);
  tracker->first_ = s.CurrentLattice();
  return tracker;
}

void LatticeTracker::SetGrowthTemplate(const cv::Mat& growth_template) {
  state_->growth_template = GrayToFloat(growth_template).clone();
}

int LatticeTracker::ReportMirroredTextons(const GrayPyramid& pyramid, State& s, Lattice* out) const {
  const TrackerOptions& o = options_;
  std::map<CellKey, Quad> reported;
  std::map<CellKey, size_t> hidden;  // Hidden cells, by their index in *out.
  for (size_t k = 0; k < out->textons.size(); ++k) {
    if (!out->textons[k].Visible()) hidden[{out->textons[k].i, out->textons[k].j}] = k;
  }
  // Seen as the tracker sees a texton: its samples mostly explained, its structure clearly
  // there; not inside a seen texton (the layer in front); reported with that visibility.
  auto take = [&](const CellKey& cell, const Quad& quad) {
    const auto h = hidden.find(cell);
    if (h == hidden.end() || reported.count(cell)) return false;
    const cv::Point2d centre = QuadCentre(quad);
    for (const Texton& t : out->textons) {
      if (t.Visible() && ConvexQuadContains(t.quad, centre)) return false;
    }
    const Appearance a = MeasureAppearance(pyramid.image[0], s.median_template, s.samples_at_level[0], quad,
                                           2.0 * s.textons[h->second].typical_scale, o.occlusion);
    const double v = std::min(a.inlier_fraction, a.inside_fraction);
    if (v < kVisibleThreshold || a.correlation < kClearCorrelation) return false;
    // With the pattern's contrast (the template's, within the light's range), not a faint
    // background's chance correlation.
    const double r = o.fold_mirror.min_contrast_ratio;
    if (a.gain < r || a.gain * r > 1.0) return false;
    out->textons[h->second].quad = quad;
    out->textons[h->second].visibility = v;
    reported[cell] = quad;
    return true;
  };
  if (!hidden.empty()) {
    // The search's finds. The layer moves smoothly: a cell found last frame is found near
    // where it was, and where another cell was found last frame, the axis has slipped to an
    // alias of it.
    const FoldMirrorResult mirror = FindMirroredTextons(pyramid, s.median_template, *out, o.fold_mirror);
    for (const Texton& t : mirror.textons) {
      const cv::Point2d centre = QuadCentre(t.quad);
      const double near = o.max_mirrored_jump_fraction * QuadMeanSide(t.quad);
      bool consistent = true;
      for (const auto& [cell, last] : s.mirrored_quads) {
        const double d = cv::norm(centre - QuadCentre(last));
        if (cell == CellKey{t.i, t.j} ? d > near : d < near) consistent = false;
      }
      if (consistent) take({t.i, t.j}, t.quad);
    }
    // The last frame's that the search did not find again, aligned from where they were: the
    // search's axis, from one frame's boundary, need not find them every frame.
    std::vector<Texton> continuing;
    for (const auto& [cell, quad] : s.mirrored_quads) {
      if (!hidden.count(cell)) continue;
      Texton t;
      t.i = cell.first;
      t.j = cell.second;
      t.quad = quad;
      continuing.push_back(t);
    }
    for (const Texton& t : AlignMirroredTextons(pyramid, s.median_template, continuing, o.fold_mirror)) {
      take({t.i, t.j}, t.quad);
    }
    // Their hidden neighbours, where the frame shows them (partly, at the layer's edge), in the
    // mirrored lattice the found ones span.
    for (int ring = 0; ring < o.mirrored_extension_rings && !reported.empty(); ++ring) {
      const std::map<CellKey, Quad> known = reported;
      std::set<CellKey> next;
      for (const auto& [cell, quad] : known) {
        for (const auto& [di, dj] : {std::pair{1, 0}, std::pair{-1, 0}, std::pair{0, 1}, std::pair{0, -1}}) {
          const CellKey n{cell.first + di, cell.second + dj};
          if (hidden.count(n) && !known.count(n)) next.insert(n);
        }
      }
      for (const CellKey& n : next) {
        if (const std::optional<Quad> q = PredictQuad(known, n.first, n.second)) take(n, *q);
      }
    }
  }
  s.mirrored_quads = std::move(reported);
  return static_cast<int>(s.mirrored_quads.size());
}

StatusOr<Lattice> LatticeTracker::Track(const cv::Mat& gray_in, TrackFrameStats* stats,
                                        const cv::Mat& growth_gray) {
  const auto start = Clock::now();
  auto lap_start = start;
  auto lap = [&lap_start]() {
    const auto now = Clock::now();
    const double ms = std::chrono::duration<double, std::milli>(now - lap_start).count();
    lap_start = now;
    return ms;
  };
  State& s = *state_;
  const TrackerOptions& o = options_;
  const cv::Mat gray = GrayToFloat(gray_in);
  if (gray.type() != CV_32FC1) return InvalidArgument("LatticeTracker::Track needs a grey frame");
  if (!growth_gray.empty() && growth_gray.size() != gray.size()) {
    return InvalidArgument("LatticeTracker::Track: the growth image is not the frame's size");
  }
  ++s.frame_index;
  const GrayPyramid pyramid = BuildGrayPyramid(gray, s.pyramid_levels);
  const int n = static_cast<int>(s.textons.size());
  TrackFrameStats frame_stats;
  if (n == 0) {
    s.previous_levels.clear();
    // Every texton has left the frame: the lattice is lost (an outcome, not an error).
    if (stats) *stats = frame_stats;
    return s.CurrentLattice();
  }

  // 1. Constant-velocity prediction (eq. 20 without noise), corrected by a coarse alignment of
  //    the whole lattice to the frame.
  Lattice predicted = s.CurrentLattice();
  for (int k = 0; k < n; ++k) {
    const TextonTrack& t = s.textons[k];
    if (o.coupling == Coupling::kLoose) {
      // A loose texton's shape is its own, held by no neighbour: extrapolating its change from
      // one frame to the next turns the alignment's small errors in shape into a steady drift
      // (a lattice under water shrank by half a pixel a frame). It moves with the velocity of
      // its centre and keeps its shape.
      const cv::Point2d velocity = QuadCentre(t.quad) - QuadCentre(t.previous);
      predicted.textons[k].quad = TranslatedQuad(t.quad, velocity);
    } else {
      for (int c = 0; c < 4; ++c) predicted.textons[k].quad[c] = 2.0 * t.quad[c] - t.previous[c];
    }
    predicted.textons[k].visibility = t.visibility >= kVisibleThreshold ? 1.0 : 0.0;
  }
  // Global motion: the pattern's translation, whose edge against the background tells the
  // true shift from its aliases a texton away. It catches what the constant-velocity model
  // cannot: the first frame (no velocity yet) and accelerations of more than a fraction of a
  // texton per frame.
  if (o.global_motion.enabled && !s.previous_levels.empty()) {
    const LatticeMotionPrior prior = PredictedMotion(s.textons, predicted);
    const int level = GlobalMotionLevel(0.5 * (cv::norm(prior.t1) + cv::norm(prior.t2)),
                                        std::min<int>(pyramid.num_levels(), s.previous_levels.size()),
                                        o.global_motion);
    const GlobalMotion global =
        EstimateGlobalMotion(s.previous_levels[level], pyramid.image[level], 1.0 / (1 << level),
                             prior, o.global_motion);
    frame_stats.global_peak = global.peak;
    frame_stats.global_alias_peak = global.alias_peak;
    if (global.found) {
      const cv::Point2d correction = global.shift - prior.translation;
      for (Texton& t : predicted.textons) t.quad = TranslatedQuad(t.quad, correction);
      frame_stats.global_correction = true;
    }
  }
  if (o.global_motion.enabled) {
    // Deep copies: level 0 may share the caller's frame buffer, which it may reuse.
    s.previous_levels.clear();
    for (const cv::Mat& level_image : pyramid.image) s.previous_levels.push_back(level_image.clone());
  }
  std::vector<cv::Mat> current_templates(n);
  std::vector<cv::Mat> first_templates(n);
  for (int k = 0; k < n; ++k) {
    current_templates[k] = s.textons[k].current_template;
    first_templates[k] = s.textons[k].first_template;
  }
  if (o.update.mode == TemplateMode::kPca) {
    PcaTemplates pca = ProjectTemplates(current_templates, o.update.pca_energy);
    current_templates = std::move(pca.templates);
    frame_stats.template_bases = pca.num_bases;
  }
  // A lattice followed by its lattice points (lattice_point_tracking.h) is matched from the
  // prediction: the coarse pass, the particles and belief propagation move whole textons, and
  // their results would not be used.
  const bool by_points = !s.point_patch.empty();
  // The coarse pass's levels: no coarser than textons of about 8 px, below which a vertex that
  // only one texton holds (the lattice's outer corners) has too little image to stay put.
  MeshAlignOptions global = o.global_align;
  if (n > 0) {
    double side = 0.0;
    for (const TextonTrack& t : s.textons) side += QuadMeanSide(t.quad) / n;
    const int useful = 1 + static_cast<int>(std::floor(std::log2(std::max(side, 8.0) / 8.0)));
    global.num_levels = std::min(global.num_levels, useful);
    global.finest_level = std::min(global.finest_level, global.num_levels - 1);
  }
  // The particles' scoring level.
  const int score_level = std::min(o.particles.score_level, pyramid.num_levels() - 1);
  // The current templates' pyramid, once for the coarse pass, the particles and the coupled
  // refinement (each reads the levels it uses; a level does not depend on how many are built).
  TemplateBank current_bank;
  if (n > 0 && !by_points) {
    current_bank = TemplateBank::Build(current_templates,
                                       std::max({global.num_levels, score_level + 1, o.align.num_levels}));
  }
  Lattice coarse = predicted;
  if (n > 0 && predicted.NumVisible() > 0 && !by_points) {
    TextonMesh mesh = TextonMesh::FromLattice(predicted, o.coupling);
    AlignMesh(pyramid, current_bank, global, &mesh, &s.align_workspace);
    mesh.WriteQuads(&coarse);
    if (o.coupling == Coupling::kLoose) {
      // This pass is for the motion. A loose texton alone at a coarse level is a few pixels
      // across, too little to fix its shape (under water the pass shrank textons by half a
      // pixel a frame): it takes only the translation.
      for (int k = 0; k < n; ++k) {
        const cv::Point2d shift = QuadCentre(coarse.textons[k].quad) - QuadCentre(predicted.textons[k].quad);
        coarse.textons[k].quad = TranslatedQuad(predicted.textons[k].quad, shift);
      }
    }
  }

  frame_stats.global_ms = lap();

  // The springs between texton centres, with the rest lengths they have come to (eq. 14).
  SpringNetwork springs(predicted, o.springs);
  for (size_t e = 0; e < springs.springs().size(); ++e) {
    const SpringNetwork::Spring& sp = springs.springs()[e];
    const auto key = std::make_pair(CellKey{s.textons[sp.a].i, s.textons[sp.a].j},
                                    CellKey{s.textons[sp.b].i, s.textons[sp.b].j});
    auto it = s.rest_length.find(key);
    if (it != s.rest_length.end()) springs.SetRestLength(e, it->second);
  }
  Lattice inferred = coarse;
  if (!by_points) {
    // 2. Particles: second-order dynamics around each texton's track, shifted by the global
    //    correction, scored by the image likelihood at a coarse level.
    const double level_scale = 1.0 / (1 << score_level);
    const std::vector<TemplateSample> score_samples =
        TemplateSamples(current_bank.level[score_level][0].size());
    PairwiseMrf& mrf = s.mrf;
    mrf.num_states.assign(n, o.particles.num_particles);
    mrf.log_unary.resize(n);
    std::vector<std::vector<cv::Point2d>> particle_centre(n);
    for (int k = 0; k < n; ++k) {
      TextonTrack& t = s.textons[k];
      const double sigma = o.particles.sigma_fraction * QuadMeanSide(t.quad);
      t.particles->Predict(ConstantVelocityDynamics{Eigen::Vector2d(sigma, sigma)}, s.rng);
      // The particles' own prediction is the constant-velocity one, 2 c_{t-1} - c_{t-2}: move
      // them by everything the global motion and the coarse alignment added to it.
      const cv::Point2d constant_velocity = 2.0 * QuadCentre(t.quad) - QuadCentre(t.previous);
      t.particles->Shift(ToVector(QuadCentre(coarse.textons[k].quad) - constant_velocity));
    }
    cv::parallel_for_(cv::Range(0, n), [&](const cv::Range& range) {
      for (int k = range.start; k < range.end; ++k) {
        const TextonTrack& t = s.textons[k];
        const Quad& base = coarse.textons[k].quad;
        const cv::Point2d base_centre = QuadCentre(base);
        const double v = std::max(t.visibility, 0.1);
        auto& unary = mrf.log_unary[k];
        unary.resize(o.particles.num_particles);
        particle_centre[k].resize(o.particles.num_particles);
        Quad at_level = base;
        for (cv::Point2d& corner : at_level) corner *= level_scale;
        std::vector<cv::Point2d> shifts(o.particles.num_particles);
        for (int p = 0; p < o.particles.num_particles; ++p) {
          const cv::Point2d centre = ToPoint(t.particles->particle(p));
          particle_centre[k][p] = centre;
          shifts[p] = (centre - base_centre) * level_scale;
        }
        const std::vector<double> ncc = SampledNccAtShifts(
            pyramid.image[score_level], current_bank.level[score_level][k], score_samples, at_level, shifts);
        for (int p = 0; p < o.particles.num_particles; ++p) {
          unary[p] = -o.particles.appearance_weight * 2.0 * (1.0 - ncc[p]) / v;
        }
      }
    });

    frame_stats.particles_ms = lap();

    // 3. Belief propagation over the particles with the springs.
    mrf.edges.resize(springs.springs().size());
    cv::parallel_for_(cv::Range(0, static_cast<int>(mrf.edges.size())), [&](const cv::Range& r) {
      for (int e = r.start; e < r.end; ++e) {
        const SpringNetwork::Spring& sp = springs.springs()[e];
        PairwiseMrf::Edge& edge = mrf.edges[e];
        edge.a = sp.a;
        edge.b = sp.b;
        const int np = o.particles.num_particles;
        edge.log_potential.resize(size_t(np) * np);
        const double va = s.textons[sp.a].visibility;
        const double vb = s.textons[sp.b].visibility;
        springs.LogPotentials(sp, particle_centre[sp.a], particle_centre[sp.b], va, vb,
                              edge.log_potential.data());
      }
    });
    if (n > 0) {
      const BeliefPropagationResult bp = RunBeliefPropagation(mrf, o.bp, &s.bp_workspace);
      frame_stats.bp_iterations = bp.iterations;
      for (int k = 0; k < n; ++k) {
        TextonTrack& t = s.textons[k];
        const cv::Point2d mean = ToPoint(t.particles->Mean(bp.belief[k]));
        const cv::Point2d shift = mean - QuadCentre(coarse.textons[k].quad);
        inferred.textons[k].quad = TranslatedQuad(coarse.textons[k].quad, shift);
        t.particles->Resample(bp.belief[k], s.rng);
      }
    }
  }

  frame_stats.bp_ms = lap();

  // 4. Coupled refinement against the current templates, then drift correction against the
  //    first frame's (eqs. 21-22).
  Lattice refined = inferred;
  std::vector<double> drift(n, 0.0);
  MeshAlignResult final_alignment;
  if (n > 0) {
    if (by_points) {
      // From the prediction (the last points moved with their textons' velocity and the global
      // motion). The coarse pass and the particles move whole textons by what best fits their
      // warped insides, up to a look-alike lattice point half a diagonal away (under water:
      // 1.01 px rmse from the prediction, 1.18 from the coarse pass, 2.15 from the particles').
      refined = MatchLatticePoints(gray, s.point_patch, predicted, o.lattice_points,
                                   &s.edge_point_patches).lattice;
    } else {
      // Weights: the previous visibility, lowered at once where the inferred position already
      // shows something else (an occluder arriving), so that it does not drag its neighbours.
      cv::parallel_for_(cv::Range(0, n), [&](const cv::Range& range) {
        for (int k = range.start; k < range.end; ++k) {
          const TextonTrack& t = s.textons[k];
          const Appearance a = MeasureAppearance(gray, t.current_template, s.samples_at_level[0],
                                                 inferred.textons[k].quad, 2.0 * t.typical_scale,
                                                 o.occlusion);
          refined.textons[k].visibility =
              std::max(std::min(t.visibility, a.inlier_fraction), 0.05);
        }
      });
      TextonMesh mesh = TextonMesh::FromLattice(refined, o.coupling);
      // A loose texton's shape is held by no neighbour: its refinements pull it towards the shape
      // it starts from (MeshAlignOptions::shape_weight).
      MeshAlignOptions align = o.align, drift_align = o.drift_align;
      if (o.coupling == Coupling::kLoose) {
        align.shape_weight = drift_align.shape_weight = o.loose_shape_weight;
        align.shape_prior = drift_align.shape_prior = o.loose_shape_prior;
        if (o.loose_shape_prior == ShapePrior::kSimilarity) {
          for (int k = 0; k < n; ++k) mesh.reference_shape.push_back(s.textons[k].first_quad);
        }
      }
      AlignMesh(pyramid, current_bank, align, &mesh, &s.align_workspace);
      Lattice tracked = refined;
      mesh.WriteQuads(&tracked);
      final_alignment = AlignMesh(pyramid, TemplateBank::Build(first_templates, o.drift_align.num_levels),
                                  drift_align, &mesh, &s.align_workspace);
      mesh.WriteQuads(&refined);
      for (int k = 0; k < n; ++k) {
        for (int c = 0; c < 4; ++c) {
          drift[k] = std::max(drift[k], cv::norm(refined.textons[k].quad[c] - tracked.textons[k].quad[c]));
        }
      }
      frame_stats.rms_residual = final_alignment.rms_residual;
    }
  }

  frame_stats.refine_ms = lap();

  // 5. Visibility, occluded textons, templates, springs.
  std::vector<double> visibility(n, 0.0);
  std::vector<double> held(n, 0.0);  // The appearance visibility of textons held lost on re-entry.
  std::vector<double> inside(n, 0.0);
  std::vector<Appearance> appearance(n);
  cv::parallel_for_(cv::Range(0, n), [&](const cv::Range& range) {
    for (int k = range.start; k < range.end; ++k) {
      const TextonTrack& t = s.textons[k];
      appearance[k] = MeasureAppearance(gray, t.first_template, s.samples_at_level[0],
                                        refined.textons[k].quad, 2.0 * t.typical_scale, o.occlusion);
    }
  });
  if (by_points && n > 0) {
    // No alignment gave a residual: the robust residual scale of the seen textons stands in.
    double sum_sq = 0.0;
    int seen = 0;
    for (const Appearance& a : appearance) {
      if (a.inlier_fraction < kVisibleThreshold) continue;
      sum_sq += a.scale * a.scale;
      ++seen;
    }
    frame_stats.rms_residual = seen > 0 ? std::sqrt(sum_sq / seen) : 0.0;
  }
  // The free gain/bias fit lets an occluder "explain" a texton with a small gain where its
  // texture happens to correlate with the template. Light changes slowly in time: a texton's
  // gain, relative to the last one it had while well seen and after the whole lattice's median
  // change (a global light swing), may change by max_gain_change per frame; beyond that the
  // fit is of something else.
  if (o.occlusion.max_gain_change > 0 && n > 0) {
    std::vector<double> ratios;
    for (int k = 0; k < n; ++k) {
      if (appearance[k].inlier_fraction >= kWellSeenFraction) {
        ratios.push_back(appearance[k].gain / s.textons[k].reference_gain);
      }
    }
    if (!ratios.empty()) {
      std::nth_element(ratios.begin(), ratios.begin() + ratios.size() / 2, ratios.end());
      const double global = ratios[ratios.size() / 2];
      const double limit = o.occlusion.max_gain_change;
      cv::parallel_for_(cv::Range(0, n), [&](const cv::Range& range) {
        for (int k = range.start; k < range.end; ++k) {
          TextonTrack& t = s.textons[k];
          if (appearance[k].inlier_fraction <= 0) continue;
          const double expected = global * t.reference_gain;
          const double change = appearance[k].gain / expected;
          if (change * limit >= 1.0 && change <= limit) {
            t.gain_jump_frames = 0;
            continue;
          }
          // A change that lasts, with the template's structure clearly there, is the light (a
          // shadow falling on the surface), not an occluder passing by: it is accepted.
          const Appearance& a = appearance[k];
          if (a.inlier_fraction < kWellSeenFraction || a.correlation < kClearCorrelation) {
            t.gain_jump_frames = 0;
          } else if (++t.gain_jump_frames >= o.occlusion.gain_adapt_frames) {
            t.gain_jump_frames = 0;
            continue;
          }
          // The better half of the samples, which the fit follows, is of something else: more
          // than half the texton is hidden.
          appearance[k].inlier_fraction = 0.0;
        }
      });
    }
  }
  // The reference shape of eq. 8: a texton's last quad, but for one hidden in the last frame,
  // whose quad was a guess (a neighbour's motion, shared corners), the quad the lattice seen
  // then gives it; one coming out from under a fold was otherwise held hidden for frames by
  // its guess's shape (fold seeds 1-10: re-acquired within 3 frames 0.84 -> 0.90).
  // The textons' cells, in track order (also for the local motions below).
  std::vector<cv::Point> cells(n);
  std::vector<Quad> geometry_reference(n);
  {
    std::vector<bool> seen(n);
    for (int k = 0; k < n; ++k) {
      cells[k] = {s.textons[k].i, s.textons[k].j};
      geometry_reference[k] = s.textons[k].quad;
      seen[k] = s.textons[k].visibility >= kVisibleThreshold;
    }
    geometry_reference = SeenLatticeShapes(cells, geometry_reference, seen, o.local_motion);
  }
  for (int k = 0; k < n; ++k) {
    TextonTrack& t = s.textons[k];
    const Appearance& a = appearance[k];
    inside[k] = a.inside_fraction;
    double v = std::min(a.inlier_fraction, a.inside_fraction);
    const double v_geom = GeometricVisibility(refined.textons[k].quad, geometry_reference[k], o.visibility);
    if (v_geom < kVisibleThreshold) v = std::min(v, v_geom);
    visibility[k] = v;
    // The references of a well-seen texton, seen in this frame or the last. One hidden in both
    // can fit an occluder's edge with all its samples, at the occluder's gain, half out from
    // under it (occluder, texton (7, -3) at frame 47: inliers 1.0, gain 0.37, visibility 0.42
    // and 0.498); taking that gain held it hidden for the next five frames as a gain jump.
    if (a.inlier_fraction > kWellSeenFraction &&
        (v >= kVisibleThreshold || t.visibility >= kVisibleThreshold)) {
      t.typical_scale = 0.9 * t.typical_scale + 0.1 * std::max(a.scale, o.occlusion.min_residual_scale);
      t.reference_gain = a.gain;
    }
  }
  // Occluded textons move with the surface around them: the local affine motion of the visible
  // textons (the image at their own place shows the occluder). On a tightly coupled lattice, a
  // visible texton that moved unlike its neighbours has been dragged off by an occluder's
  // texture; one coming back from occlusion away from the place the lattice around it gives it
  // has come back onto a neighbouring texton. Either is lost this frame: the first placed like
  // an occluded texton, the second at the lattice's place, from which it is re-acquired.
  {
    std::vector<cv::Point2d> from(n), to(n);
    std::vector<Quad> quads(n);
    std::vector<bool> reliable(n), reentering(n, false);
    for (int k = 0; k < n; ++k) {
      from[k] = QuadCentre(s.textons[k].quad);
      to[k] = QuadCentre(refined.textons[k].quad);
      quads[k] = refined.textons[k].quad;
      reliable[k] = visibility[k] >= kVisibleThreshold;
    }
    const bool tight = o.coupling == Coupling::kTight;
    // The lattice fit is only needed for textons coming back from occlusion.
    bool any_returning = false;
    for (int k = 0; k < n; ++k) {
      any_returning |= tight && reliable[k] && s.textons[k].visibility < kVisibleThreshold;
    }
    std::vector<cv::Matx23d> motion = FitLocalMotions(cells, from, to, reliable, o.local_motion);
    std::vector<Quad> placed =
        any_returning ? FitLocalLattice(cells, quads, reliable, o.local_motion) : quads;
    auto max_corner_distance = [](const Quad& a, const Quad& b) {
      double d = 0.0;
      for (int c = 0; c < 4; ++c) d = std::max(d, cv::norm(a[c] - b[c]));
      return d;
    };
    bool lost_any = false;
    // Loosely coupled textons (a crowd, a pattern under water) move on their own: their
    // neighbours' motion is no test of them.
    for (int k = 0; k < n && tight; ++k) {
      if (!reliable[k]) continue;
      const double side = QuadMeanSide(s.textons[k].quad);
      const bool was_visible = s.textons[k].visibility >= kVisibleThreshold;
      bool lost = false;
      if (was_visible) {
        // Every corner, not just the centre: a texton pulled onto an occluder's texture is
        // usually distorted as well as displaced.
        Quad moved;
        for (int c = 0; c < 4; ++c) moved[c] = ApplyMotion(motion[k], s.textons[k].quad[c]);
        lost = max_corner_distance(quads[k], moved) > o.local_motion.max_deviation_fraction * side;
      } else {
        const double tolerance = o.local_motion.max_reentry_deviation_fraction * side;
        lost = max_corner_distance(quads[k], placed[k]) > tolerance;
        const double side_tolerance = o.local_motion.max_side_reentry_deviation_fraction * side;
        if (lost && side_tolerance > 0) {
          for (const Quad& q : FitOneSidedLattices(cells, quads, reliable, o.local_motion, k)) {
            lost &= max_corner_distance(quads[k], q) > side_tolerance;
          }
        }
        reentering[k] = lost;
      }
      if (lost) {
        reliable[k] = false;
        if (reentering[k]) held[k] = visibility[k];
        visibility[k] = std::min(visibility[k], 0.5 * kVisibleThreshold);
        ++frame_stats.lost;
        lost_any = true;
      }
    }
    if (lost_any) {
      motion = FitLocalMotions(cells, from, to, reliable, o.local_motion);
      if (std::find(reentering.begin(), reentering.end(), true) != reentering.end()) {
        placed = FitLocalLattice(cells, quads, reliable, o.local_motion);
      }
    }
    const bool any_reliable = std::find(reliable.begin(), reliable.end(), true) != reliable.end();
    for (int k = 0; k < n; ++k) {
      if (reliable[k]) continue;
      // With nothing visible at all, the constant-velocity prediction is all there is.
      if (!any_reliable) {
        refined.textons[k].quad = predicted.textons[k].quad;
      } else if (reentering[k]) {
        refined.textons[k].quad = placed[k];
      } else {
        for (int c = 0; c < 4; ++c) {
          refined.textons[k].quad[c] = ApplyMotion(motion[k], s.textons[k].quad[c]);
        }
      }
    }
  }
  if (o.coupling == Coupling::kTight && n > 0) {
    std::vector<Texton> judged = refined.textons;  // With this frame's visibility.
    for (int k = 0; k < n; ++k) judged[k].visibility = visibility[k];
    ShareSeenCorners(&judged);
    for (int k = 0; k < n; ++k) refined.textons[k].quad = judged[k].quad;
  }
  std::vector<cv::Point2d> centres(n);
  std::vector<bool> visible(n);
  // Updated templates are extracted with the aligner's warp, so that the next frame's
  // alignment compares like with like.
  std::vector<cv::Mat> refined_textons;
  if (o.update.enabled && o.update.mode != TemplateMode::kSingle && n > 0) {
    refined_textons = ExtractAlignedTextons(gray, TextonMesh::FromLattice(refined, o.coupling),
                                            s.template_size, o.align.curved_warp);
  }
  for (int k = 0; k < n; ++k) {
    TextonTrack& t = s.textons[k];
    const Quad& q = refined.textons[k].quad;
    centres[k] = QuadCentre(q);
    visible[k] = visibility[k] >= kVisibleThreshold;
    if (o.update.enabled && o.update.mode != TemplateMode::kSingle && visible[k] &&
        visibility[k] >= 0.9 && drift[k] <= o.update.max_drift_px) {
      t.current_template = refined_textons[k];
    }
    t.particles->Collapse(ToVector(centres[k]), ToVector(QuadCentre(t.quad)));
    t.previous = t.quad;
    t.quad = q;
    t.visibility = visibility[k];
    t.held_visibility = held[k];
  }
  springs.UpdateRestLengths(centres, visible);
  for (const SpringNetwork::Spring& sp : springs.springs()) {
    s.rest_length[{CellKey{s.textons[sp.a].i, s.textons[sp.a].j},
                   CellKey{s.textons[sp.b].i, s.textons[sp.b].j}}] = sp.rest_length;
  }

  frame_stats.visibility_ms = lap();

  // Textons that left the frame are dropped; new ones entering are grown.
  std::vector<TextonTrack> kept;
  for (int k = 0; k < n; ++k) {
    if (inside[k] < o.occlusion.drop_inside_fraction) {
      ++frame_stats.dropped;
      continue;
    }
    kept.push_back(std::move(s.textons[k]));
  }
  s.textons = std::move(kept);
  const bool grow_frame = o.grow_every_frames > 0 && s.frame_index % o.grow_every_frames == 0;
  // Occluded textons are tried again as entering ones are, predicted from the visible lattice
  // only: one coming out from under a fold does so where the visible side it joins puts it,
  // not where the guesses for its hidden neighbours (which it shares corners with) have
  // drifted to. Every frame, so that it is back as soon as it is seen; between the frames that
  // look for entering textons only the occluded cells are tried.
  std::set<CellKey> occluded_cells;
  for (const TextonTrack& t : s.textons) {
    if (o.revive_occluded && t.visibility < kVisibleThreshold) occluded_cells.insert({t.i, t.j});
  }
  if ((grow_frame || !occluded_cells.empty()) && !s.textons.empty()) {
    Lattice visible_lattice;
    std::set<CellKey> excluded;
    for (const TextonTrack& t : s.textons) {
      if (occluded_cells.count({t.i, t.j})) continue;
      excluded.insert({t.i, t.j});
      if (t.visibility < kVisibleThreshold) continue;
      Texton x;
      x.i = t.i;
      x.j = t.j;
      x.quad = t.quad;
      visible_lattice.textons.push_back(x);
    }
    const bool own_growth_image = !growth_gray.empty() && !s.growth_template.empty();
    const cv::Mat grow_on = own_growth_image ? GrayToFloat(growth_gray) : gray;
    const GrayPyramid grow_pyramid = own_growth_image ? BuildGrayPyramid(grow_on, s.pyramid_levels) : pyramid;
    // Entering and returning textons start where the lattice puts them, close, as the
    // tracker's own passes do: their alignments retry rejected steps as those do. (Fold seeds
    // 1-8 with the detector's damping instead: mean rmse 0.882 against 0.879 px, re-acquired
    // within 3 frames 0.891 against 0.870, alike within the seeds' spread; seed 1, the
    // preset's, 1.08 against 0.90 px.)
    DetectOptions growth = o.detect;
    for (MeshAlignOptions* a : {&growth.align, &growth.loose_align, &growth.seed_align, &growth.candidate_align}) {
      a->min_rejected_damping = kTrackerRejectedDamping;
    }
    const std::vector<Texton> added =
        GrowLattice(grow_on, grow_pyramid, visible_lattice, own_growth_image ? s.growth_template : s.median_template,
                    excluded, growth, /*max_rings=*/grow_frame ? 2 : 1, grow_frame ? nullptr : &occluded_cells);
    // Templates of the entering textons, warped with their tracked neighbours around them.
    std::vector<cv::Mat> added_textons;
    if (!added.empty() && o.update.mode != TemplateMode::kSingle) {
      Lattice with_added = visible_lattice;
      with_added.textons.insert(with_added.textons.end(), added.begin(), added.end());
      added_textons = ExtractAlignedTextons(gray, TextonMesh::FromLattice(with_added, o.coupling),
                                            s.template_size, o.align.curved_warp);
      added_textons.erase(added_textons.begin(), added_textons.end() - added.size());
    }
    for (size_t a_index = 0; a_index < added.size(); ++a_index) {
      const Texton& a = added[a_index];
      // Entering textons start with the velocity of the lattice around them.
      cv::Point2d velocity(0, 0);
      int count = 0;
      for (const TextonTrack& t : s.textons) {
        if (std::abs(t.i - a.i) <= 2 && std::abs(t.j - a.j) <= 2 && t.visibility >= kVisibleThreshold) {
          velocity += QuadCentre(t.quad) - QuadCentre(t.previous);
          ++count;
        }
      }
      const Quad previous = count > 0 ? TranslatedQuad(a.quad, -velocity * (1.0 / count)) : a.quad;
      auto occluded = std::find_if(s.textons.begin(), s.textons.end(), [&](const TextonTrack& t) {
        return t.i == a.i && t.j == a.j;
      });
      const bool revived = occluded != s.textons.end();
      // Found about where the tracker keeps it: its own visibility test brings it back, with
      // its templates. One the test held lost by the lattice around it although its appearance
      // was seen (coming out of a fold, beside a crease the lattice fits do not follow) is seen
      // now: growth has confirmed its place.
      if (revived && cv::norm(QuadCentre(a.quad) - QuadCentre(occluded->quad)) <=
                         o.revive_min_shift_fraction * QuadMeanSide(a.quad)) {
        if (occluded->held_visibility >= kVisibleThreshold) occluded->visibility = occluded->held_visibility;
        continue;
      }
      // Found away from there (out from under a fold, on the other side of it): it starts
      // afresh from the lattice's median texton, so that growth's placement error is not copied
      // into its templates (taken where growth put it, they held revived textons 2-3 px off:
      // occluder 0.33 against 0.29 px; its old ones brought the fold's back later). An entering
      // texton takes its own, warped with its neighbours.
      TextonTrack track = StartTrack(a, previous,
                                     o.update.mode == TemplateMode::kSingle || revived
                                         ? s.median_template
                                         : added_textons[a_index],
                                     o);
      if (revived) {
        *occluded = std::move(track);
        ++frame_stats.revived;
      } else {
        s.textons.push_back(std::move(track));
        ++frame_stats.added;
      }
    }
  }

  if (frame_stats.revived > 0 && o.coupling == Coupling::kTight) {
    // The revived textons' corners win too: the mesh averages shared corners, and a neighbour
    // still hidden under a fold holds a guess from the other side of it.
    ShareSeenCorners(&s.textons);
  }
  frame_stats.grow_ms = lap();
  Lattice out = s.CurrentLattice();
  if (o.find_mirrored && o.coupling == Coupling::kTight) {
    frame_stats.mirrored = ReportMirroredTextons(pyramid, s, &out);
  }
  frame_stats.mirror_ms = lap();
  frame_stats.textons = static_cast<int>(out.textons.size());
  frame_stats.visible = out.NumVisible();
  frame_stats.ms = std::chrono::duration<double, std::milli>(Clock::now() - start).count();
  if (stats) *stats = frame_stats;
  return out;
}

}  // namespace nrt
