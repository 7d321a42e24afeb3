#include "editing/compositor.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <string>

namespace nrt {
namespace {

std::string Num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%g", v);
  return buf;
}

// Bilinear, periodic sample of a square-ish CV_32FC3 texton at lattice coordinates (a, b).
inline cv::Vec3f SampleTexton(const cv::Mat& m, float a, float b) {
  const int w = m.cols, h = m.rows;
  const float x = (a - std::floor(a)) * w - 0.5f, y = (b - std::floor(b)) * h - 0.5f;
  int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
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
  l.rgb = frame_linear.clone();
  l.matte = cv::Mat(frame_linear.size(), CV_32FC1, cv::Scalar::all(0));
  l.shading = cv::Mat(frame_linear.size(), CV_32FC3, cv::Scalar::all(1));
  l.st = cv::Mat(frame_linear.size(), CV_32FC2, cv::Scalar::all(0));
  l.unlit = cv::Mat(frame_linear.size(), CV_32FC3, cv::Scalar::all(0));
  return l;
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
  const float eps = static_cast<float>(options.epsilon);
  const cv::Scalar mean_m = cv::mean(median_texton);
  const cv::Vec3f median_mean{float(mean_m[0]), float(mean_m[1]), float(mean_m[2])};
  const float lo = static_cast<float>(options.mismatch_low);
  const float span = static_cast<float>(options.mismatch_high - options.mismatch_low);
  // The mip level is constant over a facet (its footprint is).
  std::vector<float> lod(field.facets.size());
  for (size_t f = 0; f < field.facets.size(); ++f) {
    lod[f] = insert.Lod(field.facets[f].footprint[0], field.facets[f].footprint[1]);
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
          // Textons the lattice calls occluded need stronger evidence to be replaced: the
          // thresholds shrink with their visibility below kVisibleThreshold.
          const float v = field.cell_visibility[field.facets[fc[x]].cell];
          const float k = v >= kVisibleThreshold ? 1.0f : (v / float(kVisibleThreshold)) * (v / float(kVisibleThreshold));
          const float t = k > 0 ? std::clamp((r - lo * k) / (span * k), 0.0f, 1.0f) : 1.0f;
          match = 1.0f - t * t * (3 - 2 * t);
        }
        const float alpha = cov[x] * match;
        if (alpha <= 0) continue;
        const cv::Vec4f n = insert.SampleAtLod(ab[x][0], ab[x][1], lod[fc[x]]);
        const cv::Vec3f L = options.apply_lighting ? g[x] : cv::Vec3f(1, 1, 1);
        const float keep = 1.0f - alpha * n[3];
        for (int c = 0; c < 3; ++c) {
          out[x][c] = out[x][c] * keep + alpha * L[c] * n[c];
          unlit[x][c] = unlit[x][c] * keep + alpha * n[c];
        }
        matte[x] = 1.0f - (1.0f - matte[x]) * keep;
        if (n[3] > 0) {
          shading[x] = g[x];
          st[x] = insert.St(ab[x][0], ab[x][1]);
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
