#include "editing/compositor.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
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
  // thresholds shrink with their visibility below kVisibleThreshold.
  const size_t num_facets = field.facets.size();
  std::vector<float> lod(num_facets), strictness(num_facets);
  for (size_t f = 0; f < num_facets; ++f) {
    const DeformationField::Facet& facet = field.facets[f];
    lod[f] = insert.Lod(facet.footprint[0], facet.footprint[1]);
    const float v = facet.cell >= 0 ? field.cell_visibility[facet.cell] : 0.0f;
    const float q = v / float(kVisibleThreshold);
    strictness[f] = v >= kVisibleThreshold ? 1.0f : q * q;
  }

  // One pass over the rows of the field's bounds. The occluder test needs the expected colour
  // of the rows above and below, kept in a ring of three row buffers (rows outside the bounds
  // have none: 0, as pixels outside the pattern); a stripe recomputes its two halo rows.
  const int w = roi.width;
  auto body = [&](const cv::Range& range) {
    std::vector<cv::Vec3f> gain_rows(3 * static_cast<size_t>(w));
    std::vector<cv::Vec3f> expected_rows(3 * static_cast<size_t>(w + 2));
    // Row y's gain and expected colour into slot k; false when the row is outside the bounds.
    auto fill_row = [&](int y, int k) {
      cv::Vec3f* g = gain_rows.data() + static_cast<size_t>(k) * w;
      cv::Vec3f* e = expected_rows.data() + static_cast<size_t>(k) * (w + 2) + 1;
      if (y < roi.y || y >= roi.y + roi.height) {
        std::fill(e - 1, e + w + 1, cv::Vec3f(0, 0, 0));
        return;
      }
      const cv::Vec2f* ab = field.ab.ptr<cv::Vec2f>(y) + roi.x;
      const float* cov = field.coverage.ptr<float>(y) + roi.x;
      for (int x = 0; x < w; ++x) {
        if (!(cov[x] > 0)) {
          e[x] = cv::Vec3f(0, 0, 0);
          continue;
        }
        const cv::Vec3f L = lighting.Sample(ab[x][0], ab[x][1]);
        g[x] = L;
        e[x] = L.mul(SampleTexton(median_texton, ab[x][0], ab[x][1]));
      }
      // Neighbours beyond the bounds are outside the pattern; at the frame's edge the pixel
      // is its own neighbour.
      e[-1] = roi.x > 0 ? cv::Vec3f(0, 0, 0) : e[0];
      e[w] = roi.x + w < size.width ? cv::Vec3f(0, 0, 0) : e[w - 1];
    };
    auto row_of = [&](int y) { return std::clamp(y, 0, size.height - 1); };
    int slot_prev = 0, slot_cur = 1, slot_next = 2;
    fill_row(row_of(range.start - 1), slot_prev);
    fill_row(range.start, slot_cur);
    for (int y = range.start; y < range.end; ++y) {
      fill_row(row_of(y + 1), slot_next);
      const cv::Vec3f* g = gain_rows.data() + static_cast<size_t>(slot_cur) * w;
      const cv::Vec3f* row[3] = {expected_rows.data() + static_cast<size_t>(slot_prev) * (w + 2) + 1,
                                 expected_rows.data() + static_cast<size_t>(slot_cur) * (w + 2) + 1,
                                 expected_rows.data() + static_cast<size_t>(slot_next) * (w + 2) + 1};
      const cv::Vec2f* ab = field.ab.ptr<cv::Vec2f>(y) + roi.x;
      const float* cov = field.coverage.ptr<float>(y) + roi.x;
      const int* fc = field.facet.ptr<int>(y) + roi.x;
      const cv::Vec3f* obs = frame_linear.ptr<cv::Vec3f>(y) + roi.x;
      cv::Vec3f* out = layers->rgb.ptr<cv::Vec3f>(y) + roi.x;
      float* matte = layers->matte.ptr<float>(y) + roi.x;
      cv::Vec3f* shading = layers->shading.ptr<cv::Vec3f>(y) + roi.x;
      cv::Vec2f* st = layers->st.ptr<cv::Vec2f>(y) + roi.x;
      cv::Vec3f* unlit = layers->unlit.ptr<cv::Vec3f>(y) + roi.x;
      for (int x = 0; x < w; ++x) {
        if (!(cov[x] > 0)) continue;
        float match = 1.0f;
        if (options.keep_occluders) {
          // The residual is the smallest over the expected colours of the pixel and its four
          // neighbours, so sub-pixel misfits and blur at the pattern's own edges do not count,
          // and it is relative to the local light level (L times the texton's mean colour), so
          // dark pattern parts are not over-weighted.
          const cv::Vec3f* cand[5] = {&row[1][x], &row[0][x], &row[2][x], &row[1][x - 1], &row[1][x + 1]};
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
      const int recycled = slot_prev;
      slot_prev = slot_cur;
      slot_cur = slot_next;
      slot_next = recycled;
    }
  };
  const cv::Range rows(roi.y, roi.y + roi.height);
  if (options.num_threads == 1) {
    body(rows);
  } else {
    cv::parallel_for_(rows, body, std::max(1.0, roi.height / 32.0));
  }
  return Status::Ok();
}

}  // namespace nrt
