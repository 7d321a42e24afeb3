#include "editing/lighting_field.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <string>

#include "core/check.h"
#include "editing/vector_dispatch.h"

namespace nrt {
namespace {

// Weight of the canvas-wide ratio in the fill window: it matters only where the fill window saw
// (almost) nothing.
constexpr double kTotalWeight = 1e-6;

// A clipped sample is restored from its window only where at least this share of the window's
// seen samples is unclipped.
constexpr double kMinUnclippedShare = 0.1;

std::string Num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%g", v);
  return buf;
}

// From this sigma (canvas samples) a Gaussian blur runs at half the canvas's resolution.
constexpr double kHalfResolutionSigma = 4.0;

// GaussianBlur's kernel radius for `sigma` (its automatic size for float images).
int GaussianRadius(double sigma) { return (cvRound(sigma * 8 + 1) | 1) / 2; }

// Whether blurs of `sigma` on a canvas of `canvas` samples (and on its sub-images) run at half
// resolution: its sides must be even, so that the blocks tile it.
bool BlursAtHalfResolution(cv::Size canvas, double sigma) {
  return sigma >= kHalfResolutionSigma && canvas.width % 2 == 0 && canvas.height % 2 == 0 &&
         canvas.width >= 4 && canvas.height >= 4;
}

// The half-resolution Gaussian's sigma (coarse samples): `sigma` less the spreads of the 2 x 2
// block means and of the bilinear step back (variances 1/4 and 3/4 sample^2).
double CoarseSigma(double sigma) { return std::sqrt(sigma * sigma - 1.0) / 2; }

// The Gaussian of `sigma` samples with reflected borders. A wide one (the fill window, 12
// samples at the defaults, a 97-tap kernel) runs at half resolution: 2 x 2 block means, the
// Gaussian there, and bilinear back, whose own spreads (a variance of 1/4 and 3/4 sample^2) are
// taken off the Gaussian's, an eighth of the work and the same window to a fraction of a
// percent (the fill varies over textons, not samples). The block grid starts at the image's
// origin, so a sub-image of the canvas with an even origin and even sides is blurred as it is
// inside the whole canvas.
void GaussianBlurCanvas(const cv::Mat& src, double sigma, cv::Size canvas, cv::Mat* dst) {
  if (!BlursAtHalfResolution(canvas, sigma)) {
    cv::GaussianBlur(src, *dst, cv::Size(0, 0), sigma, sigma, cv::BORDER_REFLECT);
    return;
  }
  const double coarse_sigma = CoarseSigma(sigma);
  cv::Mat coarse;
  cv::resize(src, coarse, cv::Size(src.cols / 2, src.rows / 2), 0, 0, cv::INTER_AREA);
  cv::GaussianBlur(coarse, coarse, cv::Size(0, 0), coarse_sigma, coarse_sigma, cv::BORDER_REFLECT);
  cv::resize(coarse, *dst, src.size(), 0, 0, cv::INTER_LINEAR);
}

// How far (samples) GaussianBlurCanvas reaches: beyond this from a sample, it adds nothing.
int GaussianBlurCanvasReach(double sigma, cv::Size canvas) {
  if (!BlursAtHalfResolution(canvas, sigma)) return GaussianRadius(sigma);
  // The block, the coarse kernel's radius in coarse samples and the bilinear step back.
  return 1 + 2 * GaussianRadius(CoarseSigma(sigma)) + 2;
}

// Independent blurs run side by side (each is serial inside OpenCV at the canvas's size).
// `canvas` is the size of the canvas the images are (parts of); empty: the source's own.
struct BlurJob {
  const cv::Mat* src;
  double sigma_px;
  cv::Mat* dst;
  cv::Size canvas = cv::Size();
};
void BlurAll(const std::vector<BlurJob>& jobs) {
  cv::parallel_for_(cv::Range(0, static_cast<int>(jobs.size())), [&](const cv::Range& r) {
    for (int k = r.start; k < r.end; ++k) {
      const BlurJob& j = jobs[k];
      GaussianBlurCanvas(*j.src, j.sigma_px, j.canvas.empty() ? j.src->size() : j.canvas, j.dst);
    }
  });
}

// The median texton tiled over the canvas.
cv::Mat TileMedian(const cv::Mat& median, const LatticeCanvas& canvas) {
  cv::Mat tiled;
  cv::repeat(median, canvas.nj, canvas.ni, tiled);
  return tiled;
}

// The weighted products of the least-squares fit, w z M and w M M (w per sample; z and M per
// channel).
void WeightedProducts(const cv::Mat& weight, const cv::Mat& z, const cv::Mat& m, cv::Mat* wzm, cv::Mat* wmm) {
  cv::Mat w3;
  cv::merge(std::vector<cv::Mat>{weight, weight, weight}, w3);
  const cv::Mat wm = w3.mul(m);
  *wzm = wm.mul(z);
  *wmm = wm.mul(m);
}

// The camera clips where the light times the albedo exceeds its white, so a clipped sample
// (any channel at or above options.saturation) says only that the light is at least that
// bright. Left as it is, it would pull the gain down wherever the bright
// parts of the pattern clip, and the insert would come out too dark there. Its value is
// restored from the unclipped samples around it (the dark parts of the pattern): the local
// least-squares gain over them times the median texton, where that is brighter than what the
// camera recorded and enough of the window is unclipped. Returns aligned.rgb itself when
// nothing clipped.
cv::Mat RestoreClipped(const AlignedTextons& aligned, const cv::Mat& m, double sigma,
                       const LightingFieldOptions& options) {
  std::vector<cv::Mat> ch;
  cv::split(aligned.rgb, ch);
  const cv::Mat peak = cv::max(cv::max(ch[0], ch[1]), ch[2]);
  cv::Mat clipped = (peak >= options.saturation) & (aligned.weight > 0);
  if (cv::countNonZero(clipped) == 0) return aligned.rgb;
  cv::Mat unclipped_w = aligned.weight.clone();
  unclipped_w.setTo(0, clipped);
  cv::Mat wzm, wmm;
  WeightedProducts(unclipped_w, aligned.rgb, m, &wzm, &wmm);
  cv::Mat num, den, seen, all;
  BlurAll({{&wzm, sigma, &num}, {&wmm, sigma, &den}, {&unclipped_w, sigma, &seen}, {&aligned.weight, sigma, &all}});
  cv::Mat restored = aligned.rgb.clone();
  const float min_share = static_cast<float>(kMinUnclippedShare);
  for (int y = 0; y < restored.rows; ++y) {
    const uchar* c = clipped.ptr<uchar>(y);
    const float* sn = seen.ptr<float>(y);
    const float* sa = all.ptr<float>(y);
    const cv::Vec3f* n = num.ptr<cv::Vec3f>(y);
    const cv::Vec3f* d = den.ptr<cv::Vec3f>(y);
    const cv::Vec3f* mm = m.ptr<cv::Vec3f>(y);
    cv::Vec3f* out = restored.ptr<cv::Vec3f>(y);
    for (int x = 0; x < restored.cols; ++x) {
      if (!c[x] || !(sn[x] >= min_share * sa[x]) || !(sa[x] > 0)) continue;
      for (int k = 0; k < 3; ++k) {
        if (d[x][k] > 1e-20f) out[x][k] = std::max(out[x][k], n[x][k] / d[x][k] * mm[x][k]);
      }
    }
  }
  return restored;
}

// sum[i] = src[i] w + sum[i] for i < n: one observation's term of the window's weighted sums.
NRT_VECTOR_CLONES void AccumulateWeighted(const float* src, float w, int n, float* sum) {
  for (int i = 0; i < n; ++i) sum[i] = src[i] * w + sum[i];
}

// One canvas row's weighted sums over the window (3 floats a sample, `support` 1) and the
// window's totals, for GainRow.
struct GainRowInputs {
  const float *num, *den, *num_fill, *den_fill, *support;
  float inv_weight;  // 1 / the window's total weight.
  float lo, hi;      // The gain's clamp.
  double num_total[3], den_total[3];
  float global[3];  // The canvas-wide ratio, where the fill window saw nothing.
};

// The gain of a canvas row of n samples, 3 floats each: the local ratio where at least 3/4 of
// the window saw the sample, the fill window's where under 1/4, blended between.
NRT_VECTOR_CLONES void GainRow(const GainRowInputs& in, int n, float* gain) {
  for (int x = 0; x < n; ++x) {
    const float t = std::clamp((in.support[x] * in.inv_weight - 0.25f) * 2.0f, 0.0f, 1.0f);
    for (int ch = 0; ch < 3; ++ch) {
      const int i = 3 * x + ch;
      const double dd = in.den_fill[i] + kTotalWeight * in.den_total[ch];
      const double fill = dd > 1e-20 ? (in.num_fill[i] + kTotalWeight * in.num_total[ch]) / dd : in.global[ch];
      const double local = in.den[i] > 1e-20 ? in.num[i] / in.den[i] : fill;
      gain[i] = std::clamp(static_cast<float>(t * local + (1 - t) * fill), in.lo, in.hi);
    }
  }
}

}  // namespace

Status LightingFieldOptions::Validate() const {
  const std::string p = "LightingFieldOptions.";
  if (samples_per_texton < 2 || samples_per_texton > 64) {
    return InvalidArgument(p + "samples_per_texton = " + std::to_string(samples_per_texton) +
                           ", must be in [2, 64]");
  }
  if (!(sigma_textons > 0 && sigma_textons <= 4)) {
    return InvalidArgument(p + "sigma_textons = " + Num(sigma_textons) + ", must be in (0, 4]");
  }
  if (!(fill_sigma_textons > 0 && fill_sigma_textons <= 16)) {
    return InvalidArgument(p + "fill_sigma_textons = " + Num(fill_sigma_textons) +
                           ", must be in (0, 16]");
  }
  if (!(outlier_residual > 0 && outlier_residual <= 10)) {
    return InvalidArgument(p + "outlier_residual = " + Num(outlier_residual) +
                           ", must be in (0, 10]");
  }
  if (!(saturation > 0)) {
    return InvalidArgument(p + "saturation = " + Num(saturation) + ", must be > 0");
  }
  if (!(epsilon >= 0 && epsilon <= 1)) {
    return InvalidArgument(p + "epsilon = " + Num(epsilon) + ", must be in [0, 1]");
  }
  if (!(min_gain > 0 && max_gain > min_gain && std::isfinite(max_gain))) {
    return InvalidArgument(p + "min_gain = " + Num(min_gain) + ", max_gain = " + Num(max_gain) +
                           ", need 0 < min_gain < max_gain");
  }
  return Status::Ok();
}

LatticeCanvas CanvasFor(const LatticeSequence& sequence, int samples_per_texton) {
  int i0 = std::numeric_limits<int>::max(), j0 = i0;
  int i1 = std::numeric_limits<int>::min(), j1 = i1;
  for (const Lattice& l : sequence.frames) {
    for (const Texton& t : l.textons) {
      i0 = std::min(i0, t.i);
      j0 = std::min(j0, t.j);
      i1 = std::max(i1, t.i + 1);
      j1 = std::max(j1, t.j + 1);
    }
  }
  LatticeCanvas c;
  c.s = samples_per_texton;
  if (i1 <= i0) return c;
  c.i_begin = i0;
  c.j_begin = j0;
  c.ni = i1 - i0;
  c.nj = j1 - j0;
  return c;
}

AlignedTextons SampleAlignedTextons(const cv::Mat& frame_linear,
                                    const LatticeSurface& surface,
                                    const LatticeCanvas& canvas) {
  NRT_CHECK(frame_linear.type() == CV_32FC3);
  AlignedTextons out;
  out.canvas = canvas;
  const cv::Size size = canvas.size();
  cv::Mat map(size, CV_32FC2, cv::Scalar::all(-1e6));
  out.weight = cv::Mat(size, CV_32FC1, cv::Scalar::all(0));
  const int s = canvas.s;
  const float w_max = static_cast<float>(frame_linear.cols) - 0.5f;
  const float h_max = static_cast<float>(frame_linear.rows) - 0.5f;
  cv::parallel_for_(cv::Range(0, canvas.nj), [&](const cv::Range& rows) {
    std::vector<cv::Point2f> samples(static_cast<size_t>(s) * s);
    for (int cj = rows.start; cj < rows.end; ++cj) {
      for (int ci = 0; ci < canvas.ni; ++ci) {
        const int cell = surface.FindTracked(canvas.i_begin + ci, canvas.j_begin + cj);
        if (cell < 0) continue;
        const float w = surface.cells()[cell].visibility >= kVisibleThreshold ? 1.0f : 0.0f;
        surface.MapSamples(cell, s, samples.data());
        for (int y = 0; y < s; ++y) {
          cv::Vec2f* m = map.ptr<cv::Vec2f>(cj * s + y) + ci * s;
          float* wt = out.weight.ptr<float>(cj * s + y) + ci * s;
          for (int x = 0; x < s; ++x) {
            const cv::Point2f p = samples[y * s + x];
            m[x] = cv::Vec2f(p.x, p.y);
            const bool inside = p.x >= -0.5f && p.y >= -0.5f && p.x <= w_max && p.y <= h_max;
            wt[x] = inside ? w : 0.0f;
          }
        }
      }
    }
  });
  // In bands of canvas rows on the thread pool: cv::remap splits its work by output area, and
  // a canvas (a few hundred thousand samples) is too small for it to use more than one core.
  out.rgb.create(size, CV_32FC3);
  const int bands = std::max(1, std::min(size.height, 4 * cv::getNumThreads()));
  cv::parallel_for_(cv::Range(0, bands), [&](const cv::Range& r) {
    for (int b = r.start; b < r.end; ++b) {
      const cv::Range rows(size.height * b / bands, size.height * (b + 1) / bands);
      cv::Mat dst = out.rgb.rowRange(rows);
      cv::remap(frame_linear, dst, map.rowRange(rows), cv::noArray(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
    }
  });
  return out;
}

StatusOr<cv::Mat> MedianTexton(const AlignedTextons& aligned) {
  const LatticeCanvas& c = aligned.canvas;
  const int s = c.s;
  std::vector<cv::Rect> cells;
  for (int cj = 0; cj < c.nj; ++cj) {
    for (int ci = 0; ci < c.ni; ++ci) {
      const cv::Rect r(ci * s, cj * s, s, s);
      double min_w = 0;
      cv::minMaxLoc(aligned.weight(r), &min_w);
      if (min_w >= 1.0) cells.push_back(r);
    }
  }
  if (cells.empty()) return InvalidArgument("no visible texton inside the frame to take the median of");
  cv::Mat median(s, s, CV_32FC3);
  // Rows of the texton side by side: at the reference resolution (up to 64 x 64 samples over
  // hundreds of textons) this is the first frame's largest cost. Each texton's row is read
  // whole (3 s floats in a run) into one list per sample and channel, rather than a float of
  // every texton for each of them; each list keeps the textons' order.
  const size_t num_cells = cells.size();
  cv::parallel_for_(cv::Range(0, s), [&](const cv::Range& rows) {
    std::vector<float> values(static_cast<size_t>(3 * s) * num_cells);
    for (int y = rows.start; y < rows.end; ++y) {
      for (size_t k = 0; k < num_cells; ++k) {
        const float* row = aligned.rgb.ptr<float>(cells[k].y + y) + 3 * cells[k].x;
        for (int i = 0; i < 3 * s; ++i) values[i * num_cells + k] = row[i];
      }
      float* out = median.ptr<float>(y);
      for (int i = 0; i < 3 * s; ++i) {
        const auto begin = values.begin() + i * num_cells;
        const auto mid = begin + num_cells / 2;
        std::nth_element(begin, mid, begin + num_cells);
        out[i] = *mid;
      }
    }
  });
  return median;
}

LightingObservation ObserveLighting(const AlignedTextons& aligned,
                                    const cv::Mat& median,
                                    const LightingFieldOptions& options) {
  NRT_CHECK(median.rows == aligned.canvas.s && median.cols == aligned.canvas.s);
  LightingObservation obs;
  obs.canvas = aligned.canvas;
  const double sigma = options.sigma_textons * aligned.canvas.s;
  const cv::Mat m = TileMedian(median, aligned.canvas);
  cv::Mat weight = aligned.weight.clone();
  const cv::Mat z = RestoreClipped(aligned, m, sigma, options);
  // The first fit is over the wide window, where a few samples of an occluder are outvoted;
  // the second, local fit leaves out the samples that do not look like the pattern under the
  // first fit's light (an occluder over part of a texton, a fold's other layer).
  const double fill_sigma = options.fill_sigma_textons * aligned.canvas.s;
  cv::Mat num, den, wzm0, wmm0;
  WeightedProducts(weight, z, m, &wzm0, &wmm0);
  BlurAll({{&wzm0, fill_sigma, &num}, {&wmm0, fill_sigma, &den}});

  const float eps = static_cast<float>(options.epsilon);
  const float limit = static_cast<float>(options.outlier_residual);
  cv::Rect removed;  // Bounding box of the samples the first fit leaves out.
  for (int y = 0; y < weight.rows; ++y) {
    float* w = weight.ptr<float>(y);
    const cv::Vec3f* zr = z.ptr<cv::Vec3f>(y);
    const cv::Vec3f* mm = m.ptr<cv::Vec3f>(y);
    const cv::Vec3f* n = num.ptr<cv::Vec3f>(y);
    const cv::Vec3f* d = den.ptr<cv::Vec3f>(y);
    for (int x = 0; x < weight.cols; ++x) {
      if (w[x] <= 0) continue;
      float r = 0, e = 0;
      for (int ch = 0; ch < 3; ++ch) {
        const float g = d[x][ch] > 1e-12f ? n[x][ch] / d[x][ch] : 1.0f;
        const float expected = g * mm[x][ch];
        r += std::abs(zr[x][ch] - expected);
        e += expected + eps;
      }
      if (r > limit * e) {
        w[x] = 0;
        removed |= cv::Rect(x, y, 1, 1);
      }
    }
  }
  cv::Mat wzm = wzm0, wmm = wmm0;
  if (!removed.empty()) WeightedProducts(weight, z, m, &wzm, &wmm);
  // The wide blurs of the second fit differ from the first's only by the blur of the samples
  // left out (the blur is linear), which is zero beyond a kernel radius of their bounding box:
  // where that region is small, only it is blurred again and subtracted.
  // The region starts and ends on even samples, so that a half-resolution blur's blocks are
  // the whole canvas's.
  const int fill_reach = GaussianBlurCanvasReach(fill_sigma, wzm.size());
  const cv::Rect canvas_rect(0, 0, weight.cols, weight.rows);
  auto even_below = [](int v) { return v - (((v % 2) + 2) % 2); };
  auto even_above = [&](int v) { return even_below(v + 1); };
  cv::Rect region;
  if (!removed.empty()) {
    const int x0 = even_below(removed.x - fill_reach), y0 = even_below(removed.y - fill_reach);
    const int x1 = even_above(removed.x + removed.width + fill_reach);
    const int y1 = even_above(removed.y + removed.height + fill_reach);
    region = cv::Rect(x0, y0, x1 - x0, y1 - y0) & canvas_rect;
  }
  if (!removed.empty() && region.area() > canvas_rect.area() / 2) {
    // The two wide blurs first, so that two workers finish together.
    BlurAll({{&wzm, fill_sigma, &obs.num_fill},
             {&wmm, fill_sigma, &obs.den_fill},
             {&wzm, sigma, &obs.num},
             {&wmm, sigma, &obs.den},
             {&weight, sigma, &obs.support}});
  } else {
    obs.num_fill = num;
    obs.den_fill = den;
    cv::Mat dn, dd, bn, bd;
    if (!removed.empty()) {
      dn = wzm0(region) - wzm(region);
      dd = wmm0(region) - wmm(region);
    }
    std::vector<BlurJob> jobs = {{&wzm, sigma, &obs.num}, {&wmm, sigma, &obs.den}, {&weight, sigma, &obs.support}};
    if (!removed.empty()) {
      jobs.push_back({&dn, fill_sigma, &bn, wzm.size()});
      jobs.push_back({&dd, fill_sigma, &bd, wzm.size()});
    }
    BlurAll(jobs);
    if (!removed.empty()) {
      // Beyond the region's inner edges the left-out samples are more than a radius away, so
      // the region's own border (reflected zeros) is exact there; at the canvas's edges it is
      // the canvas's border.
      obs.num_fill(region) -= bn;
      obs.den_fill(region) -= bd;
    }
  }
  const double n_px = std::max(1.0, double(wzm.total()));
  const cv::Scalar nt = cv::sum(wzm), dt = cv::sum(wmm);
  obs.num_total = cv::Vec3d(nt[0], nt[1], nt[2]) / n_px;
  obs.den_total = cv::Vec3d(dt[0], dt[1], dt[2]) / n_px;
  return obs;
}

LightingField SolveLighting(const std::vector<const LightingObservation*>& observations,
                            const std::vector<double>& weights,
                            const LightingFieldOptions& options) {
  NRT_CHECK(!observations.empty() && observations.size() == weights.size());
  const LatticeCanvas canvas = observations[0]->canvas;
  const cv::Size size = canvas.size();
  const size_t num_obs = observations.size();
  cv::Vec3d nt(0, 0, 0), dt(0, 0, 0);
  double w_sum = 0;
  std::vector<float> w(num_obs);
  for (size_t k = 0; k < num_obs; ++k) {
    const LightingObservation& o = *observations[k];
    NRT_CHECK(o.num.size() == size);
    w[k] = static_cast<float>(weights[k]);
    w_sum += weights[k];
    nt += weights[k] * o.num_total;
    dt += weights[k] * o.den_total;
  }
  cv::Vec3f global(1, 1, 1);
  for (int ch = 0; ch < 3; ++ch) {
    if (dt[ch] > 1e-20) global[ch] = static_cast<float>(nt[ch] / dt[ch]);
  }
  cv::Mat gain(size, CV_32FC3);
  const float lo = static_cast<float>(options.min_gain), hi = static_cast<float>(options.max_gain);
  const float inv_w = w_sum > 0 ? static_cast<float>(1.0 / w_sum) : 0.0f;
  // One pass: the weighted sums of the observations (in frame order, float, as a chain of
  // scaleAdds would) and the ratio, row by row.
  cv::parallel_for_(cv::Range(0, size.height), [&](const cv::Range& rows) {
    const int width = size.width;
    std::vector<cv::Vec3f> n(width), d(width), nf(width), df(width);
    std::vector<float> sup(width);
    for (int y = rows.start; y < rows.end; ++y) {
      std::fill(n.begin(), n.end(), cv::Vec3f(0, 0, 0));
      std::fill(d.begin(), d.end(), cv::Vec3f(0, 0, 0));
      std::fill(nf.begin(), nf.end(), cv::Vec3f(0, 0, 0));
      std::fill(df.begin(), df.end(), cv::Vec3f(0, 0, 0));
      std::fill(sup.begin(), sup.end(), 0.0f);
      for (size_t k = 0; k < num_obs; ++k) {
        const LightingObservation& o = *observations[k];
        const float wk = w[k];
        const float* on = o.num.ptr<float>(y);
        const float* od = o.den.ptr<float>(y);
        const float* onf = o.num_fill.ptr<float>(y);
        const float* odf = o.den_fill.ptr<float>(y);
        const float* os = o.support.ptr<float>(y);
        float* pn = n[0].val;
        float* pd = d[0].val;
        float* pnf = nf[0].val;
        float* pdf = df[0].val;
        AccumulateWeighted(on, wk, 3 * width, pn);
        AccumulateWeighted(od, wk, 3 * width, pd);
        AccumulateWeighted(onf, wk, 3 * width, pnf);
        AccumulateWeighted(odf, wk, 3 * width, pdf);
        AccumulateWeighted(os, wk, width, sup.data());
      }
      const GainRowInputs in{n[0].val, d[0].val, nf[0].val, df[0].val, sup.data(), inv_w, lo, hi,
                             {nt[0], nt[1], nt[2]}, {dt[0], dt[1], dt[2]}, {global[0], global[1], global[2]}};
      GainRow(in, width, gain.ptr<float>(y));
    }
  });
  return LightingField(canvas, std::move(gain));
}

}  // namespace nrt
