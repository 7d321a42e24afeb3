#include "editing/compositor.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <opencv2/imgproc.hpp>
#include <string>

#if defined(__linux__)
#include <sys/mman.h>
#endif

namespace nrt {
namespace {

std::string Num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%g", v);
  return buf;
}

// Coverage from which a pixel counts as wholly inside the pattern (the blurred occluder
// comparison uses only those).
constexpr float kFullCoverage = 0.999f;

// The occluder test's thresholds on textons the lattice calls occluded shrink to this fraction
// at most.
constexpr float kMinStrictness = 0.5f;

// floor for the lattice's coordinate range (|x| < 2^31), cheaper than std::floor without SSE4.1.
inline int FloorToInt(float x) {
  const int i = static_cast<int>(x);
  return i - (x < i);
}

// Bilinear, periodic sample of a square-ish CV_32FC3 texton at lattice coordinates (a, b).
inline cv::Vec3f SampleTexton(const cv::Mat& m, float a, float b) {
  const int w = m.cols, h = m.rows;
  const float x = (a - FloorToInt(a)) * w - 0.5f, y = (b - FloorToInt(b)) * h - 0.5f;
  int x0 = FloorToInt(x), y0 = FloorToInt(y);
  const float tx = x - x0, ty = y - y0;
  int x1 = x0 + 1, y1 = y0 + 1;
  if (x0 < 0) x0 += w;
  if (x1 >= w) x1 -= w;
  if (y0 < 0) y0 += h;
  if (y1 >= h) y1 -= h;
  x0 = std::clamp(x0, 0, w - 1);
  x1 = std::clamp(x1, 0, w - 1);
  y0 = std::clamp(y0, 0, h - 1);
  y1 = std::clamp(y1, 0, h - 1);
  const cv::Vec3f* r0 = m.ptr<cv::Vec3f>(y0);
  const cv::Vec3f* r1 = m.ptr<cv::Vec3f>(y1);
  return (r0[x0] * (1 - tx) + r0[x1] * tx) * (1 - ty) + (r1[x0] * (1 - tx) + r1[x1] * tx) * ty;
}

#if defined(__linux__)
// Frame-sized layers are allocated anew for every frame. Fresh 4 KiB pages cost a page fault
// each on first touch (about 6500 per 1080p RGB float layer); mapping them as transparent huge
// pages where the kernel allows it (madvise mode) makes that a few dozen. The mapping comes
// zero-filled, so zero layers need no fill. Small buffers use OpenCV's default allocator.
class FrameLayerAllocator final : public cv::MatAllocator {
 public:
  static constexpr size_t kMinBytes = size_t(4) << 20;
  static constexpr size_t kHugePage = size_t(2) << 20;

  cv::UMatData* allocate(int dims, const int* sizes, int type, void* data0, size_t* step,
                         cv::AccessFlag flags, cv::UMatUsageFlags usage) const override {
    size_t total = CV_ELEM_SIZE(type);
    for (int i = 0; i < dims; ++i) total *= sizes[i];
    if (data0 || step == nullptr || total < kMinBytes) {
      return cv::Mat::getStdAllocator()->allocate(dims, sizes, type, data0, step, flags, usage);
    }
    size_t bytes = CV_ELEM_SIZE(type);
    for (int i = dims - 1; i >= 0; --i) {
      step[i] = bytes;
      bytes *= sizes[i];
    }
    // Over-allocate one huge page so that the region can be aligned to huge pages.
    const size_t length = total + kHugePage;
    void* base = mmap(nullptr, length, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (base == MAP_FAILED) {
      return cv::Mat::getStdAllocator()->allocate(dims, sizes, type, data0, step, flags, usage);
    }
    const uintptr_t aligned = (reinterpret_cast<uintptr_t>(base) + kHugePage - 1) & ~(kHugePage - 1);
    madvise(reinterpret_cast<void*>(aligned), total, MADV_HUGEPAGE);  // Advice only.
    cv::UMatData* u = new cv::UMatData(this);
    u->data = reinterpret_cast<uchar*>(aligned);
    u->origdata = reinterpret_cast<uchar*>(base);
    u->size = length;
    return u;
  }

  bool allocate(cv::UMatData* u, cv::AccessFlag, cv::UMatUsageFlags) const override {
    return u != nullptr;
  }

  void deallocate(cv::UMatData* u) const override {
    if (u == nullptr) return;
    munmap(u->origdata, u->size);
    delete u;
  }
};

// A zero-filled frame-sized Mat.
cv::Mat ZeroLayer(cv::Size size, int type) {
  static FrameLayerAllocator* const allocator = new FrameLayerAllocator();  // Never destroyed.
  cv::Mat m;
  m.allocator = allocator;
  m.create(size, type);
  if (m.u == nullptr || m.u->currAllocator != allocator) m.setTo(cv::Scalar::all(0));
  return m;
}
#else
cv::Mat ZeroLayer(cv::Size size, int type) { return cv::Mat(size, type, cv::Scalar::all(0)); }
#endif

}  // namespace

Status CompositorOptions::Validate() const {
  if (!(mismatch_low >= 0 && mismatch_high > mismatch_low && std::isfinite(mismatch_high))) {
    return InvalidArgument("CompositorOptions mismatch_low = " + Num(mismatch_low) +
                           ", mismatch_high = " + Num(mismatch_high) +
                           ", need 0 <= low < high");
  }
  if (!(mismatch_blur_px >= 0 && mismatch_blur_px <= 8)) {
    return InvalidArgument("CompositorOptions.mismatch_blur_px = " + Num(mismatch_blur_px) +
                           ", must be in [0, 8]");
  }
  if (!(clip_level > 0)) {
    return InvalidArgument("CompositorOptions.clip_level = " + Num(clip_level) + ", must be > 0");
  }
  if (!(epsilon >= 0 && epsilon <= 1)) {
    return InvalidArgument("CompositorOptions.epsilon = " + Num(epsilon) + ", must be in [0, 1]");
  }
  if (num_threads < 0) {
    return InvalidArgument("CompositorOptions.num_threads = " + std::to_string(num_threads) +
                           ", must be >= 0");
  }
  return Status::Ok();
}

CompositeLayers CompositeLayers::Start(const cv::Mat& frame_linear) {
  CompositeLayers l;
  const cv::Size size = frame_linear.size();
  l.rgb = ZeroLayer(size, frame_linear.type());
  frame_linear.copyTo(l.rgb);
  l.matte = ZeroLayer(size, CV_32FC1);
  l.shading = ZeroLayer(size, CV_32FC3);
  l.shading.setTo(cv::Scalar::all(1));
  l.st = ZeroLayer(size, CV_32FC2);
  l.unlit = ZeroLayer(size, CV_32FC3);
  return l;
}

void CompositeLayers::Restart(const cv::Mat& frame_linear) {
  const cv::Size size = frame_linear.size();
  if (rgb.size() != size || rgb.type() != frame_linear.type() || matte.size() != size ||
      shading.size() != size || st.size() != size || unlit.size() != size) {
    *this = Start(frame_linear);
    return;
  }
  frame_linear.copyTo(rgb);
  const cv::Rect r = touched & cv::Rect(0, 0, size.width, size.height);
  if (!r.empty()) {
    matte(r).setTo(cv::Scalar::all(0));
    shading(r).setTo(cv::Scalar::all(1));
    st(r).setTo(cv::Scalar::all(0));
    unlit(r).setTo(cv::Scalar::all(0));
  }
  touched = cv::Rect();
}

Status Composite(const cv::Mat& frame_linear,
                 const DeformationField& field,
                 const LightingField& lighting,
                 const cv::Mat& median_texton,
                 const LatticeTexture& insert,
                 const CompositorOptions& options,
                 CompositeLayers* layers) {
  NRT_RETURN_IF_ERROR(options.Validate());
  const cv::Size size = frame_linear.size();
  if (frame_linear.type() != CV_32FC3 || field.ab.size() != size || layers == nullptr ||
      layers->rgb.size() != size || lighting.empty() || median_texton.type() != CV_32FC3 ||
      median_texton.empty()) {
    return InvalidArgument("Composite: frame, field, lighting and layers must match (" +
                           std::to_string(size.width) + "x" + std::to_string(size.height) + ")");
  }
  const cv::Rect roi = field.bounds & cv::Rect(0, 0, size.width, size.height);
  if (roi.empty()) return Status::Ok();
  layers->touched |= roi;
  const float eps = static_cast<float>(options.epsilon);
  const cv::Scalar mean_m = cv::mean(median_texton);
  const cv::Vec3f median_mean{float(mean_m[0]), float(mean_m[1]), float(mean_m[2])};
  const float lo = static_cast<float>(options.mismatch_low);
  const float span = static_cast<float>(options.mismatch_high - options.mismatch_low);
  // Per facet: the mip level (its footprint is constant) and the occluder test's threshold
  // scale. Textons the lattice calls occluded need stronger evidence to be replaced: the
  // thresholds shrink with their visibility below kVisibleThreshold, to half at most, since a
  // tracker calls a texton occluded once more than half of it is hidden and the part still seen
  // must take the insert (the occluder itself misses the pattern by far more).
  const size_t num_facets = field.facets.size();
  std::vector<float> lod(num_facets), strictness(num_facets);
  for (size_t f = 0; f < num_facets; ++f) {
    const DeformationField::Facet& facet = field.facets[f];
    lod[f] = insert.Lod(facet.footprint[0], facet.footprint[1]);
    const float v = facet.cell >= 0 ? field.cell_visibility[facet.cell] : 0.0f;
    const float q = v / float(kVisibleThreshold);
    strictness[f] = v >= kVisibleThreshold ? 1.0f : std::max(kMinStrictness, q * q);
  }

  // The occluder test reads the expected colour of a pixel's neighbours and, when blurred, a
  // window of radius `blur_radius` around it: the expected colour, the gain and the comparison
  // images cover the bounds plus that halo (within the frame).
  const double blur_sigma = options.keep_occluders ? options.mismatch_blur_px : 0.0;
  const int blur_radius = blur_sigma > 0 ? static_cast<int>(std::ceil(3 * blur_sigma)) : 0;
  const int halo = blur_radius + 1;
  const cv::Rect ext = cv::Rect(roi.x - halo, roi.y - halo, roi.width + 2 * halo, roi.height + 2 * halo) &
                       cv::Rect(0, 0, size.width, size.height);
  const bool blur = blur_radius > 0;
  // Working images: frame-sized buffers kept between frames (the bounds move every frame), used
  // through views on ext.
  CompositeLayers::Scratch& scratch = layers->scratch;
  auto view = [&](cv::Mat* m, int type) {
    if (m->size() != size || m->type() != type) *m = ZeroLayer(size, type);
    return (*m)(ext);
  };
  cv::Mat gain = view(&scratch.gain, CV_32FC3);
  cv::Mat expected = view(&scratch.expected, CV_32FC3);
  cv::Mat weight = view(&scratch.weight, CV_32FC1);
  cv::Mat expected_w, observed_w, expected_blur, observed_blur, weight_blur;
  if (blur) {
    expected_w = view(&scratch.expected_w, CV_32FC3);
    observed_w = view(&scratch.observed_w, CV_32FC3);
    expected_blur = view(&scratch.expected_blur, CV_32FC3);
    observed_blur = view(&scratch.observed_blur, CV_32FC3);
    weight_blur = view(&scratch.weight_blur, CV_32FC1);
  }
  const float clip = static_cast<float>(options.clip_level);
  // Runs f over [begin, end) in `parts` pieces side by side, or serially.
  auto run = [&](int begin, int end, double parts, const std::function<void(const cv::Range&)>& f) {
    if (options.num_threads == 1) {
      f(cv::Range(begin, end));
    } else {
      cv::parallel_for_(cv::Range(begin, end), f, parts);
    }
  };
  auto run_rows = [&](int begin, int end, const std::function<void(const cv::Range&)>& f) {
    run(begin, end, std::max(1.0, (end - begin) / 32.0), f);
  };
  // Pass 1: the gain and the expected colour L * M (0 outside the pattern), and the weight of
  // each pixel in the blurred comparison: 1 where the pattern covers the whole pixel, so the
  // background of partly covered edge pixels does not leak into the pattern's comparison.
  run_rows(0, ext.height, [&](const cv::Range& range) {
    for (int yy = range.start; yy < range.end; ++yy) {
      const int y = ext.y + yy;
      const cv::Vec2f* ab = field.ab.ptr<cv::Vec2f>(y) + ext.x;
      const float* cov = field.coverage.ptr<float>(y) + ext.x;
      const cv::Vec3f* obs = frame_linear.ptr<cv::Vec3f>(y) + ext.x;
      cv::Vec3f* g = gain.ptr<cv::Vec3f>(yy);
      cv::Vec3f* e = expected.ptr<cv::Vec3f>(yy);
      float* wt = weight.ptr<float>(yy);
      cv::Vec3f* ew = blur ? expected_w.ptr<cv::Vec3f>(yy) : nullptr;
      cv::Vec3f* ow = blur ? observed_w.ptr<cv::Vec3f>(yy) : nullptr;
      for (int x = 0; x < ext.width; ++x) {
        if (!(cov[x] > 0)) {
          g[x] = cv::Vec3f(1, 1, 1);
          e[x] = cv::Vec3f(0, 0, 0);
          wt[x] = 0;
          if (blur) ew[x] = ow[x] = cv::Vec3f(0, 0, 0);
          continue;
        }
        const cv::Vec3f L = lighting.Sample(ab[x][0], ab[x][1]);
        g[x] = L;
        // The camera clips where the light times the albedo exceeds its white: so does the
        // expected colour, or a clipped highlight would look like an occluder.
        const cv::Vec3f m = L.mul(SampleTexton(median_texton, ab[x][0], ab[x][1]));
        for (int c = 0; c < 3; ++c) e[x][c] = std::min(m[c], clip);
        wt[x] = cov[x] >= kFullCoverage ? 1.0f : 0.0f;
        if (blur) {
          ew[x] = e[x] * wt[x];
          ow[x] = obs[x] * wt[x];
        }
      }
    }
  });
  // The images the occluder test compares. Blurred: both the frame and the expected colour,
  // normalised by the blurred weight over the fully covered pixels. The expected colour is
  // resampled twice (frame to median texton to frame), which softens the pattern's thin lines;
  // blurring both sides alike keeps a 1 px line of a plaid from reading as an occluder.
  cv::Mat observed_cmp = frame_linear(ext), expected_cmp = expected;
  if (blur) {
    const cv::Size k(2 * blur_radius + 1, 2 * blur_radius + 1);
    // In stripes side by side: a stripe's view reads its neighbours' rows for the kernel's
    // reach (views see their parent's pixels), and rows beyond ext are only reached by halo
    // pixels the test does not read.
    const int stripes = std::max(1, std::min(ext.height / 16, 4 * cv::getNumThreads()));
    auto blur_stripes = [&](const cv::Range& r) {
      for (int k_stripe = r.start; k_stripe < r.end; ++k_stripe) {
        const cv::Range rows(ext.height * k_stripe / stripes, ext.height * (k_stripe + 1) / stripes);
        cv::GaussianBlur(expected_w.rowRange(rows), expected_blur.rowRange(rows), k, blur_sigma, blur_sigma,
                         cv::BORDER_REPLICATE);
        cv::GaussianBlur(observed_w.rowRange(rows), observed_blur.rowRange(rows), k, blur_sigma, blur_sigma,
                         cv::BORDER_REPLICATE);
        cv::GaussianBlur(weight.rowRange(rows), weight_blur.rowRange(rows), k, blur_sigma, blur_sigma,
                         cv::BORDER_REPLICATE);
        for (int yy = rows.start; yy < rows.end; ++yy) {
          const float* wb = weight_blur.ptr<float>(yy);
          cv::Vec3f* eb = expected_blur.ptr<cv::Vec3f>(yy);
          cv::Vec3f* ob = observed_blur.ptr<cv::Vec3f>(yy);
          const cv::Vec3f* e = expected.ptr<cv::Vec3f>(yy);
          const cv::Vec3f* o = frame_linear.ptr<cv::Vec3f>(ext.y + yy) + ext.x;
          for (int x = 0; x < ext.width; ++x) {
            if (wb[x] > 1e-3f) {
              const float inv = 1.0f / wb[x];
              eb[x] *= inv;
              ob[x] *= inv;
            } else {  // No fully covered pixel near: compare the pixel itself.
              eb[x] = e[x];
              ob[x] = o[x];
            }
          }
        }
      }
    };
    run(0, stripes, stripes, blur_stripes);
    observed_cmp = observed_blur;
    expected_cmp = expected_blur;
  }
  const int ox = roi.x - ext.x;  // roi's first column in ext.
  // Pass 2: the occluder test and the composite, over the bounds.
  run_rows(roi.y, roi.y + roi.height, [&](const cv::Range& range) {
    for (int y = range.start; y < range.end; ++y) {
      const int yy = y - ext.y;
      const cv::Vec3f* g = gain.ptr<cv::Vec3f>(yy) + ox;
      // Rows above and below within ext; at the frame's edge the pixel is its own neighbour.
      const cv::Vec3f* row[3] = {expected_cmp.ptr<cv::Vec3f>(std::max(yy - 1, 0)) + ox,
                                 expected_cmp.ptr<cv::Vec3f>(yy) + ox,
                                 expected_cmp.ptr<cv::Vec3f>(std::min(yy + 1, ext.height - 1)) + ox};
      const cv::Vec3f* obs = observed_cmp.ptr<cv::Vec3f>(yy) + ox;
      const cv::Vec2f* ab = field.ab.ptr<cv::Vec2f>(y) + roi.x;
      const float* cov = field.coverage.ptr<float>(y) + roi.x;
      const int* fc = field.facet.ptr<int>(y) + roi.x;
      cv::Vec3f* out = layers->rgb.ptr<cv::Vec3f>(y) + roi.x;
      float* matte = layers->matte.ptr<float>(y) + roi.x;
      cv::Vec3f* shading = layers->shading.ptr<cv::Vec3f>(y) + roi.x;
      cv::Vec2f* st = layers->st.ptr<cv::Vec2f>(y) + roi.x;
      cv::Vec3f* unlit = layers->unlit.ptr<cv::Vec3f>(y) + roi.x;
      const int left_edge = -ox, right_edge = ext.width - ox - 1;  // Columns of ext's edges.
      for (int x = 0; x < roi.width; ++x) {
        if (!(cov[x] > 0)) continue;
        float match = 1.0f;
        if (options.keep_occluders) {
          // The residual is the smallest over the expected colours of the pixel and its four
          // neighbours, so sub-pixel misfits at the pattern's own edges do not count, and it is
          // relative to the local light level (L times the texton's mean colour), so dark
          // pattern parts are not over-weighted.
          const int xl = std::max(x - 1, left_edge), xr = std::min(x + 1, right_edge);
          const cv::Vec3f* cand[5] = {&row[1][x], &row[0][x], &row[2][x], &row[1][xl], &row[1][xr]};
          float best = 1e30f;
          for (const cv::Vec3f* e : cand) {
            const float d = std::abs(obs[x][0] - (*e)[0]) + std::abs(obs[x][1] - (*e)[1]) +
                            std::abs(obs[x][2] - (*e)[2]);
            best = std::min(best, d);
          }
          float den = 0;
          for (int c = 0; c < 3; ++c) den += g[x][c] * median_mean[c] + eps;
          const float r = best / den;
          const float k = strictness[fc[x]];
          const float t = k > 0 ? std::clamp((r - lo * k) / (span * k), 0.0f, 1.0f) : 1.0f;
          match = 1.0f - t * t * (3 - 2 * t);
        }
        const float alpha = cov[x] * match;
        if (alpha <= 0) continue;
        cv::Vec2f st_x;
        const cv::Vec4f n = insert.SampleAtLod(ab[x][0], ab[x][1], lod[fc[x]], &st_x);
        const cv::Vec3f L = options.apply_lighting ? g[x] : cv::Vec3f(1, 1, 1);
        const float keep = 1.0f - alpha * n[3];
        for (int c = 0; c < 3; ++c) {
          out[x][c] = out[x][c] * keep + alpha * L[c] * n[c];
          unlit[x][c] = unlit[x][c] * keep + alpha * n[c];
        }
        matte[x] = 1.0f - (1.0f - matte[x]) * keep;
        if (n[3] > 0) {
          shading[x] = g[x];
          st[x] = st_x;
        }
      }
    }
  });
  return Status::Ok();
}

}  // namespace nrt
