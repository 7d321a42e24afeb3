#include "synth/renderer.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <string>

#include "core/check.h"
#include "core/color.h"
#include "synth/raster.h"

namespace nrt::synth {
namespace {

constexpr int kBandRowsPx = 8;

std::string Num(double v) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%g", v);
  return buf;
}

// Bilinear sample of a CV_32FC1 image at continuous coordinates (pixel centres at p + 0.5),
// zero outside.
float SampleAlpha(const cv::Mat& alpha, double u, double v) {
  const double x = u - 0.5, y = v - 0.5;
  const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
  const float tx = static_cast<float>(x - x0), ty = static_cast<float>(y - y0);
  auto at = [&](int xx, int yy) {
    if (xx < 0 || yy < 0 || xx >= alpha.cols || yy >= alpha.rows) return 0.0f;
    return alpha.at<float>(yy, xx);
  };
  return (at(x0, y0) * (1 - tx) + at(x0 + 1, y0) * tx) * (1 - ty) +
         (at(x0, y0 + 1) * (1 - tx) + at(x0 + 1, y0 + 1) * tx) * ty;
}

template <typename F>
void ForRange(int n, int num_threads, F body) {
  if (num_threads == 1) {
    body(cv::Range(0, n));
  } else {
    cv::parallel_for_(cv::Range(0, n), body);
  }
}

}  // namespace

Status SynthOptions::Validate() const {
  if (width < 16 || height < 16 || width > 8192 || height > 8192) {
    return InvalidArgument("SynthOptions size " + std::to_string(width) + "x" +
                           std::to_string(height) + " is out of range [16, 8192]");
  }
  if (width % 2 != 0 || height % 2 != 0) {
    return InvalidArgument("SynthOptions size " + std::to_string(width) + "x" +
                           std::to_string(height) + " must be even in both dimensions (H.264)");
  }
  if (num_frames < 1) {
    return InvalidArgument("SynthOptions.num_frames = " + std::to_string(num_frames) +
                           ", must be >= 1");
  }
  if (!(fps > 0) || !std::isfinite(fps)) {
    return InvalidArgument("SynthOptions.fps = " + Num(fps) + ", must be > 0");
  }
  if (!(texton_px >= 4) || !std::isfinite(texton_px)) {
    return InvalidArgument("SynthOptions.texton_px = " + Num(texton_px) + ", must be >= 4");
  }
  if (texton_px * 2 > std::min(width, height)) {
    return InvalidArgument("SynthOptions.texton_px = " + Num(texton_px) +
                           " is too large for the frame: at most half the smaller side");
  }
  if (shear_deg && !(std::abs(*shear_deg) < 60)) {
    return InvalidArgument("SynthOptions.shear_deg = " + Num(*shear_deg) +
                           ", must be in (-60, 60)");
  }
  if (noise_sigma && (!(*noise_sigma >= 0) || !std::isfinite(*noise_sigma))) {
    return InvalidArgument("SynthOptions.noise_sigma = " + Num(*noise_sigma) + ", must be >= 0");
  }
  if (supersample < 1 || supersample > 8) {
    return InvalidArgument("SynthOptions.supersample = " + std::to_string(supersample) +
                           ", must be in [1, 8]");
  }
  if (subdiv < 0 || subdiv > 64) {
    return InvalidArgument("SynthOptions.subdiv = " + std::to_string(subdiv) +
                           ", must be in [0, 64]");
  }
  if (num_threads < 0) {
    return InvalidArgument("SynthOptions.num_threads = " + std::to_string(num_threads) +
                           ", must be >= 0");
  }
  if (pattern == PatternKind::kImage && pattern_image_linear.empty()) {
    return InvalidArgument("SynthOptions.pattern = image needs pattern_image_linear (a tile)");
  }
  if (!replace_texture_linear.empty() &&
      (replace_texture_linear.type() != CV_32FC3 || replace_texture_linear.cols < 2 ||
       replace_texture_linear.rows < 2)) {
    return InvalidArgument("SynthOptions.replace_texture_linear must be CV_32FC3, at least 2x2");
  }
  if (text) {
    if (text->alpha.empty() || text->alpha.type() != CV_32FC1) {
      return InvalidArgument("SynthOptions.text.alpha must be a non-empty CV_32FC1 image");
    }
    if (!(text->height_textons > 0) || !std::isfinite(text->height_textons)) {
      return InvalidArgument("SynthOptions.text.height_textons = " + Num(text->height_textons) +
                             ", must be > 0");
    }
  }
  return Status::Ok();
}

StatusOr<std::unique_ptr<SynthRenderer>> SynthRenderer::Create(const SynthOptions& options) {
  NRT_RETURN_IF_ERROR(options.Validate());
  std::unique_ptr<SynthRenderer> r(new SynthRenderer());
  const SceneDefaults defaults = DefaultsFor(options.scene);
  r->options_ = options;
  SynthOptions& o = r->options_;
  if (!o.pattern) o.pattern = defaults.pattern;
  if (!o.shear_deg) o.shear_deg = defaults.shear_deg;
  if (!o.noise_sigma) o.noise_sigma = defaults.noise_sigma;
  if (o.subdiv == 0) o.subdiv = defaults.subdiv;

  PatternOptions po;
  po.kind = *o.pattern;
  po.seed = o.seed;
  po.image_linear = o.pattern_image_linear;
  // Tiles a little finer than the texton on screen, so the tile never limits sharpness.
  po.tile_px = std::clamp(static_cast<int>(std::ceil(o.texton_px * 4 / 16.0)) * 16, 32, 512);
  NRT_ASSIGN_OR_RETURN(r->pattern_, Pattern::Create(po));
  if (!o.replace_texture_linear.empty()) {
    NRT_ASSIGN_OR_RETURN(Pattern rep, Pattern::FromTile(o.replace_texture_linear));
    r->replacement_ = std::move(rep);
  }
  if (o.text) {
    r->text_alpha_ = o.text->alpha;
    for (int c = 0; c < 3; ++c) r->text_colour_linear_[c] = SrgbToLinear(o.text->colour_srgb[c]);
  }

  SceneParams sp;
  sp.kind = o.scene;
  sp.width = o.width;
  sp.height = o.height;
  sp.num_frames = o.num_frames;
  sp.texton_px = o.texton_px;
  sp.shear_deg = *o.shear_deg;
  sp.seed = o.seed;
  const int ni = std::max(2, static_cast<int>(std::lround(defaults.extent_x * o.width / o.texton_px)));
  const int nj =
      std::max(2, static_cast<int>(std::lround(defaults.extent_y * o.height / o.texton_px)));
  sp.i0 = -(ni / 2);
  sp.i1 = sp.i0 + ni;
  sp.j0 = -(nj / 2);
  sp.j1 = sp.j0 + nj;
  sp.pattern = &r->pattern_;
  r->scene_ = Scene::Create(sp);
  r->background_ = MakeBackground(o.width, o.height, o.seed + 1000);

  // Label (0, 0): the fully visible texton nearest the pattern's middle in frame 0.
  NRT_ASSIGN_OR_RETURN(const Lattice frame0, r->GroundTruth(0));
  double best_vis = -1, best_dist = std::numeric_limits<double>::infinity();
  for (const Texton& t : frame0.textons) {
    const double dist = std::hypot(t.i + 0.5 - (sp.i0 + sp.i1) / 2.0, t.j + 0.5 - (sp.j0 + sp.j1) / 2.0);
    const double vis = std::min(t.visibility, 0.999);  // All nearly full ones rank equal.
    if (vis > best_vis + 1e-12 || (std::abs(vis - best_vis) <= 1e-12 && dist < best_dist)) {
      best_vis = vis;
      best_dist = dist;
      r->origin_ = cv::Point(t.i, t.j);
    }
  }
  return r;
}

StatusOr<Lattice> SynthRenderer::GroundTruth(int index) const {
  NRT_ASSIGN_OR_RETURN(SynthFrame f, RenderImpl(index, false));
  return std::move(f.gt);
}

StatusOr<SynthFrame> SynthRenderer::Render(int index) const { return RenderImpl(index, true); }

StatusOr<SynthFrame> SynthRenderer::RenderImpl(int index, bool shade) const {
  if (index < 0 || index >= options_.num_frames) {
    return OutOfRange("frame " + std::to_string(index) + " is out of range [0, " +
                      std::to_string(options_.num_frames) + ")");
  }
  const double t = index;
  const int S = options_.supersample, W = options_.width, H = options_.height;
  const Scene& scene = *scene_;
  Mesh mesh;
  scene.BuildMesh(t, options_.subdiv, &mesh);
  const BandRasterizer raster(W, H, S, kBandRowsPx);
  const std::vector<std::vector<int>> bins = raster.Bin(mesh);
  const int num_bands = raster.num_bands();
  const int num_cells = mesh.num_cells;
  std::vector<int64_t> seen(static_cast<size_t>(num_bands) * num_cells, 0);

  const bool want_rep = shade && replacement_.has_value();
  const bool want_text = shade && !text_alpha_.empty();
  SynthFrame out;
  out.index = index;
  cv::Mat linear, replaced, text;
  if (shade) {
    linear.create(H, W, CV_32FC3);
    out.pattern_mask.create(H, W, CV_32FC1);
  }
  if (want_rep) replaced.create(H, W, CV_32FC3);
  if (want_text) {
    text.create(H, W, CV_32FC3);
    out.text_mask.create(H, W, CV_32FC1);
  }
  // Text placement in internal lattice coordinates.
  const double text_a0 = want_text ? options_.text->i + origin_.x : 0;
  const double text_b0 = want_text ? options_.text->j + origin_.y : 0;
  const double text_scale = want_text ? text_alpha_.rows / options_.text->height_textons : 0;

  ForRange(num_bands, options_.num_threads, [&](const cv::Range& range) {
    std::vector<SurfaceSample> samples;
    std::vector<float> zbuf;
    for (int band = range.start; band < range.end; ++band) {
      raster.RasterizeBand(mesh, bins[band], band, &samples, &zbuf);
      int64_t* band_seen = seen.data() + static_cast<size_t>(band) * num_cells;
      const int y0 = raster.BandStart(band), rows = raster.BandRows(band);
      const int row_s = raster.samples_per_row();
      const float inv_n = 1.0f / (S * S);
      for (int y = y0; y < y0 + rows; ++y) {
        for (int x = 0; x < W; ++x) {
          cv::Vec3f acc(0, 0, 0), acc_rep(0, 0, 0), acc_text(0, 0, 0);
          float cover = 0, text_cover = 0;
          const cv::Vec3f bg = shade ? background_.at<cv::Vec3f>(y, x) : cv::Vec3f();
          for (int ky = 0; ky < S; ++ky) {
            const double py = y - 0.5 + (ky + 0.5) / S;
            const SurfaceSample* srow = samples.data() + static_cast<size_t>((y - y0) * S + ky) * row_s;
            for (int kx = 0; kx < S; ++kx) {
              const double px = x - 0.5 + (kx + 0.5) / S;
              const SurfaceSample& s = srow[x * S + kx];
              cv::Vec3f occ;
              if (scene.Occluder(px, py, t, &occ)) {
                if (shade) {
                  acc += occ;
                  acc_rep += occ;
                  acc_text += occ;
                }
                continue;
              }
              if (s.cell < 0) {
                if (shade) {
                  acc += bg;
                  acc_rep += bg;
                  acc_text += bg;
                }
                continue;
              }
              ++band_seen[s.cell];
              if (!shade) continue;
              const float lit = s.shade * scene.SurfaceShading(s.a, s.b, px, py, t);
              const cv::Vec3f albedo = pattern_.Albedo(s.a, s.b);
              acc += albedo * lit;
              cover += 1;
              if (want_rep) acc_rep += replacement_->Albedo(s.a, s.b) * lit;
              if (want_text) {
                const float al = SampleAlpha(text_alpha_, (s.a - text_a0) * text_scale,
                                             (s.b - text_b0) * text_scale);
                acc_text += (albedo * (1 - al) + text_colour_linear_ * al) * lit;
                text_cover += al;
              }
            }
          }
          if (!shade) continue;
          linear.at<cv::Vec3f>(y, x) = acc * inv_n;
          out.pattern_mask.at<float>(y, x) = cover * inv_n;
          if (want_rep) replaced.at<cv::Vec3f>(y, x) = acc_rep * inv_n;
          if (want_text) {
            text.at<cv::Vec3f>(y, x) = acc_text * inv_n;
            out.text_mask.at<float>(y, x) = text_cover * inv_n;
          }
        }
      }
    }
  });

  // Ground truth.
  const std::vector<double> areas = CellAreas(mesh);
  out.gt.frame_index = index;
  out.gt.textons.reserve(num_cells);
  for (int cell = 0; cell < num_cells; ++cell) {
    int64_t count = 0;
    for (int band = 0; band < num_bands; ++band) count += seen[static_cast<size_t>(band) * num_cells + cell];
    Texton tx;
    const int i = scene.CellI(cell), j = scene.CellJ(cell);
    tx.i = i - origin_.x;
    tx.j = j - origin_.y;
    tx.quad = scene.Quad(i, j, t);
    const double full = areas[cell] * S * S;
    tx.visibility = full > 1e-9 ? std::clamp(count / full, 0.0, 1.0) : 0.0;
    out.gt.textons.push_back(tx);
  }
  if (!shade) return out;

  // Camera: gain and tint in linear light, optional blur, sRGB encoding, noise.
  const double gain = scene.Gain(t);
  const cv::Vec3f tint = scene.Tint();
  const cv::Scalar factor(gain * tint[0], gain * tint[1], gain * tint[2]);
  const double blur = scene.BlurSigmaPx();
  cv::Mat noise;
  if (*options_.noise_sigma > 0) {
    noise.create(H, W, CV_32FC3);
    cv::RNG rng(options_.seed * 0x9E3779B97F4A7C15ull + static_cast<uint64_t>(index) * 0x632BE59BD9B4E019ull + 11);
    rng.fill(noise, cv::RNG::NORMAL, 0.0, *options_.noise_sigma);
  }
  auto finish = [&](cv::Mat& lin, cv::Mat* encoded_out, cv::Mat* linear_out) {
    cv::multiply(lin, factor, lin);
    if (blur > 0) cv::GaussianBlur(lin, lin, cv::Size(0, 0), blur, blur, cv::BORDER_REFLECT);
    cv::max(lin, 0.0, lin);
    cv::Mat enc = LinearToSrgbExact(lin);
    if (!noise.empty()) enc += noise;
    if (linear_out) {
      cv::Mat pos;
      cv::max(enc, 0.0, pos);
      *linear_out = SrgbToLinearExact(pos);
    }
    cv::max(enc, 0.0, enc);
    cv::min(enc, 1.0, enc);
    *encoded_out = enc;
  };
  finish(linear, &out.rgb, &out.linear);
  if (want_rep) finish(replaced, &out.replaced, nullptr);
  if (want_text) finish(text, &out.text, nullptr);
  return out;
}

std::array<cv::Point2d, 3> SynthRenderer::InitPoints() const {
  const auto q = scene_->Quad(origin_.x, origin_.y, 0.0);
  return {q[0], q[1], q[2]};
}

LatticeSequence SynthRenderer::EmptySequence() const {
  LatticeSequence seq;
  seq.width = options_.width;
  seq.height = options_.height;
  seq.fps = options_.fps;
  seq.coupling = scene_->coupling();
  return seq;
}

}  // namespace nrt::synth
