#include "synth/scene.h"

#include <algorithm>
#include <cmath>

#include "core/check.h"
#include "core/color.h"

namespace nrt::synth {
namespace {

constexpr double kTwoPi = 2.0 * CV_PI;

double Deg(double d) { return d * CV_PI / 180.0; }

// One travelling sinusoid amp * sin(ka a + kb b - omega t + phase).
struct Wave {
  double amp, ka, kb, omega, phase;
};

double WaveSum(const std::vector<Wave>& waves, double a, double b, double t, double* d_a = nullptr,
               double* d_b = nullptr) {
  double v = 0, ga = 0, gb = 0;
  for (const Wave& w : waves) {
    const double arg = w.ka * a + w.kb * b - w.omega * t + w.phase;
    v += w.amp * std::sin(arg);
    const double c = w.amp * std::cos(arg);
    ga += c * w.ka;
    gb += c * w.kb;
  }
  if (d_a) *d_a = ga;
  if (d_b) *d_b = gb;
  return v;
}

// amp, wavelengths along a and b (textons; 0 = infinite), period (frames); random phase.
Wave MakeWave(cv::RNG& rng, double amp, double lambda_a, double lambda_b, double period) {
  return Wave{amp, lambda_a == 0 ? 0 : kTwoPi / lambda_a, lambda_b == 0 ? 0 : kTwoPi / lambda_b,
              kTwoPi / period, rng.uniform(0.0, kTwoPi)};
}

cv::RNG SceneRng(const SceneParams& p) {
  return cv::RNG(p.seed * 0x9E3779B97F4A7C15ull + static_cast<uint64_t>(p.kind) * 7919 + 3);
}

struct SurfacePoint {
  cv::Point2d x;
  float z = 0;
  float inv_w = 1;
  float shade = 1;
};

// A tightly coupled surface: one continuous sheet, meshed as a regular grid in (a, b).
class SurfaceScene : public Scene {
 public:
  using Scene::Scene;

  virtual SurfacePoint Point(double a, double b, double t) const = 0;

  void BuildMesh(double t, int subdiv, Mesh* mesh) const override {
    mesh->Clear();
    mesh->num_cells = NumCells();
    const int nu = NumCellsI() * subdiv + 1, nv = NumCellsJ() * subdiv + 1;
    mesh->vertices.resize(static_cast<size_t>(nu) * nv);
    for (int v = 0; v < nv; ++v) {
      const double b = params_.j0 + static_cast<double>(v) / subdiv;
      for (int u = 0; u < nu; ++u) {
        const double a = params_.i0 + static_cast<double>(u) / subdiv;
        const SurfacePoint p = Point(a, b, t);
        MeshVertex& mv = mesh->vertices[static_cast<size_t>(v) * nu + u];
        mv.x = p.x.x;
        mv.y = p.x.y;
        mv.z = p.z;
        mv.inv_w = p.inv_w;
        mv.a = static_cast<float>(a);
        mv.b = static_cast<float>(b);
        mv.shade = p.shade;
      }
    }
    mesh->triangles.reserve(static_cast<size_t>(nu - 1) * (nv - 1) * 2);
    mesh->triangle_cell.reserve(mesh->triangles.capacity());
    for (int v = 0; v + 1 < nv; ++v) {
      for (int u = 0; u + 1 < nu; ++u) {
        const int cell = CellIndex(params_.i0 + u / subdiv, params_.j0 + v / subdiv);
        const int p00 = v * nu + u, p10 = p00 + 1, p01 = p00 + nu, p11 = p01 + 1;
        // Split along the c2-c3 diagonal, like the texton's triangles (c1,c2,c3), (c2,c3,c4).
        mesh->AddTriangle(p00, p10, p01, cell);
        mesh->AddTriangle(p10, p11, p01, cell);
      }
    }
  }

  std::array<cv::Point2d, 4> Quad(int i, int j, double t) const override {
    return {Point(i, j, t).x, Point(i + 1, j, t).x, Point(i, j + 1, t).x,
            Point(i + 1, j + 1, t).x};
  }
};

// Travelling waves in 2D displacement plus a height field for shading.
class ClothScene : public SurfaceScene {
 public:
  ClothScene(const SceneParams& p, double amplitude_scale) : SurfaceScene(p) {
    cv::RNG rng = SceneRng(p);
    const double m = amplitude_scale;
    // Displacement amplitude ~0.3 texton per axis, long waves (8-12 textons): the texture
    // stretches by up to ~15 % and stays within ~0.015 texton of affine inside one texton, so a
    // texton's two GT triangles describe it.
    disp_a_ = {MakeWave(rng, 0.20 * m, 14.0, 20.0, 50), MakeWave(rng, 0.12 * m, -10.0, 16.0, 35)};
    disp_b_ = {MakeWave(rng, 0.18 * m, 16.0, -12.0, 42), MakeWave(rng, 0.10 * m, 9.0, 15.0, 30)};
    height_ = {MakeWave(rng, 0.30 * m, 9.0, 13.0, 44), MakeWave(rng, 0.18 * m, 6.0, -8.0, 36)};
    drift_phase_a_ = rng.uniform(0.0, kTwoPi);
    drift_phase_b_ = rng.uniform(0.0, kTwoPi);
    drift_ = 0.6 * m;
  }

  SurfacePoint Point(double a, double b, double t) const override {
    const double da = WaveSum(disp_a_, a, b, t) + drift_ * std::sin(kTwoPi * t / 120 + drift_phase_a_);
    const double db =
        WaveSum(disp_b_, a, b, t) + 0.5 * drift_ * std::sin(kTwoPi * t / 90 + drift_phase_b_);
    double ha = 0, hb = 0;
    WaveSum(height_, a, b, t, &ha, &hb);
    // Lambert on the height field's normal; a flat patch has shade 1.
    const cv::Vec3d n = cv::normalize(cv::Vec3d(-ha, -hb, 1.0));
    const cv::Vec3d light = cv::normalize(cv::Vec3d(-0.35, -0.45, 1.0));
    const double lambert = std::max(0.0, n.dot(light)) / light[2];
    SurfacePoint p;
    p.x = Base(a + da, b + db);
    p.shade = static_cast<float>(0.3 + 0.7 * lambert);
    return p;
  }

 protected:
  std::vector<Wave> disp_a_, disp_b_, height_;
  double drift_ = 0, drift_phase_a_ = 0, drift_phase_b_ = 0;
};

// Cloth under a moving spotlight, a horizontal gradient and a global gain swing 0.5x .. 1.5x.
class LightingScene : public ClothScene {
 public:
  explicit LightingScene(const SceneParams& p) : ClothScene(p, 0.8) {}

  float SurfaceShading(double, double, double x, double y, double t) const override {
    const double w = params_.width, h = params_.height;
    const double phase = kTwoPi * t / std::max(params_.num_frames, 4);
    const double cx = 0.5 * w + 0.32 * w * std::cos(phase), cy = 0.5 * h + 0.3 * h * std::sin(phase);
    const double sigma = 0.22 * w;
    const double r2 = (x - cx) * (x - cx) + (y - cy) * (y - cy);
    const double spot = 0.25 + 1.25 * std::exp(-r2 / (2 * sigma * sigma));
    const double gradient = 0.65 + 0.7 * (x / w);
    return static_cast<float>(spot * gradient);
  }

  double Gain(double t) const override {
    return 1.0 + 0.5 * std::sin(kTwoPi * t / std::max(params_.num_frames, 4));
  }
};

// Cloth with an opaque textured disc crossing it from left to right over the shot.
class OccluderScene : public ClothScene {
 public:
  explicit OccluderScene(const SceneParams& p) : ClothScene(p, 0.5) {
    radius_ = 2.3 * p.texton_px;
    light_ = cv::Vec3f(SrgbToLinear(0.88f), SrgbToLinear(0.50f), SrgbToLinear(0.18f));
    dark_ = cv::Vec3f(SrgbToLinear(0.32f), SrgbToLinear(0.16f), SrgbToLinear(0.08f));
  }

  cv::Point2d DiscCentre(double t) const {
    const double span = params_.width + 2 * radius_;
    const double f = params_.num_frames > 1 ? t / (params_.num_frames - 1) : 0.0;
    return {-radius_ - 1 + (span + 2) * f,
            0.5 * params_.height + 0.12 * params_.height *
                                       std::sin(kTwoPi * t / std::max(params_.num_frames, 4))};
  }

  bool Occluder(double x, double y, double t, cv::Vec3f* albedo) const override {
    const cv::Point2d c = DiscCentre(t);
    const double dx = x - c.x, dy = y - c.y;
    const double r = std::sqrt(dx * dx + dy * dy);
    if (r >= radius_) return false;
    // Rings and spokes: its own texture, not periodic with the pattern.
    const double rings = 0.5 + 0.5 * std::cos(kTwoPi * 3.3 * r / radius_);
    const double spokes = 0.5 + 0.5 * std::cos(7.0 * std::atan2(dy, dx));
    const float mix = static_cast<float>(std::clamp(0.65 * rings + 0.35 * spokes, 0.0, 1.0));
    *albedo = light_ * mix + dark_ * (1.0f - mix);
    return true;
  }

 private:
  double radius_ = 0;
  cv::Vec3f light_, dark_;
};

// A moving pleat: along direction e_u the sheet folds back over itself around a cylinder of
// radius r, runs back for w(t), folds forward again and continues on top (in front). Layer 0
// under the pleat and the reversed middle layer are hidden by the sheet itself.
class FoldScene : public SurfaceScene {
 public:
  explicit FoldScene(const SceneParams& p) : SurfaceScene(p) {
    const double phi = Deg(20.0);
    e_u_ = {std::cos(phi), std::sin(phi)};
    e_v_ = {-std::sin(phi), std::cos(phi)};
    radius_ = 0.15 * p.texton_px;
  }

  double PleatWidth(double t) const {
    const double w_max = 2.5 * params_.texton_px;
    return w_max * 0.5 * (1 - std::cos(kTwoPi * t / std::max(params_.num_frames, 4)));
  }
  double FoldLine(double t) const {
    const double f = params_.num_frames > 1 ? t / (params_.num_frames - 1) : 0.0;
    return params_.texton_px * (1.6 - 3.2 * f);
  }

  SurfacePoint Point(double a, double b, double t) const override {
    const cv::Point2d q = (a - centre_a_) * t1_ + (b - centre_b_) * t2_;
    const double u = q.dot(e_u_), v = q.dot(e_v_);
    const double r = radius_, w = PleatWidth(t), af = FoldLine(t);
    const double s = u - af;
    double U, Z, nu, nz;
    if (s < 0) {
      U = u, Z = 0, nu = 0, nz = 1;
    } else if (s < CV_PI * r) {
      const double th = s / r;
      U = af + r * std::sin(th), Z = r * (1 - std::cos(th)), nu = -std::sin(th), nz = std::cos(th);
    } else if (s < CV_PI * r + w) {
      U = af - (s - CV_PI * r), Z = 2 * r, nu = 0, nz = -1;
    } else if (s < 2 * CV_PI * r + w) {
      const double th = (s - CV_PI * r - w) / r;
      U = af - w - r * std::sin(th), Z = 3 * r - r * std::cos(th), nu = -std::sin(th),
      nz = -std::cos(th);
    } else {
      U = af - w + (s - 2 * CV_PI * r - w), Z = 4 * r, nu = 0, nz = 1;
    }
    U += w + CV_PI * r;  // Pinch from both sides so the pattern stays centred.
    SurfacePoint p;
    p.x = centre_px_ + U * e_u_ + v * e_v_;
    p.z = static_cast<float>(-Z);
    const cv::Vec3d light = cv::normalize(cv::Vec3d(-0.4, -0.3, 1.0));
    const double ndotl = nu * (e_u_.x * light[0] + e_u_.y * light[1]) + nz * light[2];
    p.shade = static_cast<float>(0.3 + 0.7 * std::abs(ndotl) / light[2]);
    return p;
  }

 private:
  cv::Point2d e_u_, e_v_;
  double radius_ = 0;
};

// A plane tilting about the horizontal image axis (and yawing a little) under a pinhole camera.
class PerspectiveScene : public SurfaceScene {
 public:
  explicit PerspectiveScene(const SceneParams& p) : SurfaceScene(p) {
    cv::RNG rng = SceneRng(p);
    yaw_phase_ = rng.uniform(0.0, kTwoPi);
    distance_px_ = 1.7 * std::max(p.width, p.height);
  }

  double Tilt(double t) const { return Deg(30.0 + 25.0 * std::sin(kTwoPi * t / 100.0)); }

  SurfacePoint Point(double a, double b, double t) const override {
    const cv::Point2d q = (a - centre_a_) * t1_ + (b - centre_b_) * t2_;
    const double th = Tilt(t), psi = Deg(12.0 * std::sin(kTwoPi * t / 80.0 + yaw_phase_));
    const cv::Vec3d x0(q.x, q.y * std::cos(th), q.y * std::sin(th));
    const cv::Vec3d x1(x0[0] * std::cos(psi) + x0[2] * std::sin(psi), x0[1],
                       -x0[0] * std::sin(psi) + x0[2] * std::cos(psi));
    const double depth = distance_px_ + x1[2];
    const cv::Vec3d n0(0, std::sin(th), -std::cos(th));
    const cv::Vec3d n(n0[0] * std::cos(psi) + n0[2] * std::sin(psi), n0[1],
                      -n0[0] * std::sin(psi) + n0[2] * std::cos(psi));
    const cv::Vec3d light = cv::normalize(cv::Vec3d(0.3, -0.6, -1.0));
    SurfacePoint p;
    p.x = centre_px_ + cv::Point2d(x1[0], x1[1]) * (distance_px_ / depth);
    p.z = static_cast<float>(depth);
    p.inv_w = static_cast<float>(distance_px_ / depth);
    p.shade = static_cast<float>(0.3 + 0.7 * std::max(0.0, n.dot(light)) / -light[2]);
    return p;
  }

 private:
  double yaw_phase_ = 0, distance_px_ = 1;
};

// Rigid oscillating translation (peak ~1.4 textons per frame) with a small rotation.
class FastScene : public SurfaceScene {
 public:
  explicit FastScene(const SceneParams& p) : SurfaceScene(p) {
    cv::RNG rng = SceneRng(p);
    for (double& ph : phase_) ph = rng.uniform(0.0, kTwoPi);
  }

  SurfacePoint Point(double a, double b, double t) const override {
    const cv::Point2d q = (a - centre_a_) * t1_ + (b - centre_b_) * t2_;
    const double rho = Deg(6.0) * std::sin(0.3 * t + phase_[2]);
    const cv::Point2d qr(q.x * std::cos(rho) - q.y * std::sin(rho),
                         q.x * std::sin(rho) + q.y * std::cos(rho));
    const cv::Point2d shift(2.0 * std::sin(0.7 * t + phase_[0]), 0.8 * std::sin(0.45 * t + phase_[1]));
    SurfacePoint p;
    p.x = centre_px_ + qr + shift * params_.texton_px;
    return p;
  }

  float SurfaceShading(double, double, double x, double y, double) const override {
    return static_cast<float>(0.85 + 0.25 * x / params_.width - 0.1 * y / params_.height);
  }

 private:
  double phase_[3] = {0, 0, 0};
};

// A flat pattern seen through rippling water: refraction as the gradient of a travelling wave
// height field (bijective: the sum of amp * k stays below 1), caustics as a moving bright network,
// a blur and a blue-green tint.
class UnderwaterScene : public SurfaceScene {
 public:
  explicit UnderwaterScene(const SceneParams& p) : SurfaceScene(p) {
    cv::RNG rng = SceneRng(p);
    const double amps[3] = {0.08, 0.07, 0.06}, lambdas[3] = {1.6, 2.1, 2.9},
                 periods[3] = {18, 23, 29};
    for (int k = 0; k < 3; ++k) {
      const double dir = rng.uniform(0.0, kTwoPi);
      ripples_.push_back({amps[k], kTwoPi / lambdas[k] * std::cos(dir),
                          kTwoPi / lambdas[k] * std::sin(dir), kTwoPi / periods[k],
                          rng.uniform(0.0, kTwoPi)});
    }
    const double base_dir = rng.uniform(0.0, kTwoPi);
    for (int k = 0; k < 3; ++k) {
      const double dir = base_dir + k * kTwoPi / 3;
      const double freq = kTwoPi * (0.85 + 0.1 * k);
      caustics_.push_back({1.0, freq * std::cos(dir), freq * std::sin(dir), kTwoPi / (21 + 4 * k),
                           rng.uniform(0.0, kTwoPi)});
    }
  }

  Coupling coupling() const override { return Coupling::kLoose; }

  SurfacePoint Point(double a, double b, double t) const override {
    cv::Point2d d(0, 0);
    for (const Wave& w : ripples_) {
      const double k = std::hypot(w.ka, w.kb);
      const double c = w.amp * std::cos(w.ka * a + w.kb * b - w.omega * t + w.phase);
      d += cv::Point2d(w.ka / k, w.kb / k) * c;
    }
    SurfacePoint p;
    p.x = Base(a, b) + d * params_.texton_px;
    return p;
  }

  float SurfaceShading(double a, double b, double, double, double t) const override {
    const double sum = WaveSum(caustics_, a, b, t);
    const double line = std::max(0.0, 1.0 - std::abs(sum) / 1.2);
    return static_cast<float>(0.75 + 1.0 * line * line * line);
  }

  cv::Vec3f Tint() const override { return {0.62f, 0.86f, 1.0f}; }
  double BlurSigmaPx() const override { return 0.9; }

 private:
  std::vector<Wave> ripples_, caustics_;
};

// A lattice of sprites, one per cell, each jittering on its own (translation, rotation, scale),
// drawn in depth order (lower rows in front), casting shadows that turn with a moving sun.
class CrowdScene : public Scene {
 public:
  explicit CrowdScene(const SceneParams& p) : Scene(p) {
    cv::RNG rng = SceneRng(p);
    jitter_.resize(NumCells());
    for (Jitter& j : jitter_) {
      for (int k = 0; k < 4; ++k) {
        j.freq[k] = rng.uniform(0.035, 0.11);
        j.phase[k] = rng.uniform(0.0, kTwoPi);
      }
      j.depth = rng.uniform(0.0, 0.6);
    }
  }

  Coupling coupling() const override { return Coupling::kLoose; }

  void BuildMesh(double t, int, Mesh* mesh) const override {
    mesh->Clear();
    mesh->num_cells = NumCells();
    for (int cell = 0; cell < NumCells(); ++cell) {
      const int i = CellI(cell), j = CellJ(cell);
      const std::array<cv::Point2d, 4> q = Quad(i, j, t);
      const int base = static_cast<int>(mesh->vertices.size());
      const float z = static_cast<float>(-(j + jitter_[cell].depth));
      for (int k = 0; k < 4; ++k) {
        MeshVertex v;
        v.x = q[k].x;
        v.y = q[k].y;
        v.z = z;
        v.a = static_cast<float>(i + (k & 1));
        v.b = static_cast<float>(j + (k >> 1));
        mesh->vertices.push_back(v);
      }
      mesh->AddTriangle(base, base + 1, base + 2, cell);
      mesh->AddTriangle(base + 1, base + 3, base + 2, cell);
    }
  }

  std::array<cv::Point2d, 4> Quad(int i, int j, double t) const override {
    const Jitter& jit = jitter_[CellIndex(i, j)];
    auto wave = [&](int k) { return std::sin(kTwoPi * jit.freq[k] * t + jit.phase[k]); };
    const double da = 0.12 * wave(0), db = 0.10 * wave(1);
    const double rho = Deg(7.0) * wave(2), scale = 0.92 + 0.05 * wave(3);
    const cv::Point2d centre = Base(i + 0.5 + da, j + 0.5 + db);
    std::array<cv::Point2d, 4> quad;
    for (int k = 0; k < 4; ++k) {
      const double oa = (k & 1) - 0.5, ob = (k >> 1) - 0.5;
      const cv::Point2d q = (oa * t1_ + ob * t2_) * scale;
      quad[k] = centre + cv::Point2d(q.x * std::cos(rho) - q.y * std::sin(rho),
                                     q.x * std::sin(rho) + q.y * std::cos(rho));
    }
    return quad;
  }

  float SurfaceShading(double a, double b, double, double, double t) const override {
    const Pattern* pattern = params_.pattern;
    if (pattern == nullptr) return 1.0f;
    const float here = pattern->FigureMask(a, b);
    if (here >= 0.999f) return 1.0f;
    const double sun = 0.6 + kTwoPi * t / 90.0;
    const double i = std::floor(a), j = std::floor(b);
    const double sa = std::clamp(a - 0.2 * std::cos(sun), i + 1e-4, i + 1 - 1e-4);
    const double sb = std::clamp(b - 0.2 * std::sin(sun) + 0.05, j + 1e-4, j + 1 - 1e-4);
    const float shadow = pattern->FigureMask(sa, sb);
    return 1.0f - 0.55f * shadow * (1.0f - here);
  }

 private:
  struct Jitter {
    double freq[4], phase[4], depth;
  };
  std::vector<Jitter> jitter_;
};

}  // namespace

const char* SceneKindName(SceneKind kind) {
  switch (kind) {
    case SceneKind::kCloth: return "cloth";
    case SceneKind::kPerspective: return "perspective";
    case SceneKind::kLighting: return "lighting";
    case SceneKind::kOccluder: return "occluder";
    case SceneKind::kFold: return "fold";
    case SceneKind::kFast: return "fast";
    case SceneKind::kUnderwater: return "underwater";
    case SceneKind::kCrowd: return "crowd";
  }
  return "?";
}

const std::vector<SceneKind>& AllSceneKinds() {
  static const std::vector<SceneKind> kinds = {
      SceneKind::kCloth, SceneKind::kPerspective, SceneKind::kLighting,   SceneKind::kOccluder,
      SceneKind::kFold,  SceneKind::kFast,        SceneKind::kUnderwater, SceneKind::kCrowd};
  return kinds;
}

std::optional<SceneKind> ParseSceneKind(const std::string& name) {
  for (SceneKind k : AllSceneKinds()) {
    if (name == SceneKindName(k)) return k;
  }
  return std::nullopt;
}

SceneDefaults DefaultsFor(SceneKind kind) {
  SceneDefaults d;
  switch (kind) {
    case SceneKind::kCloth: break;
    case SceneKind::kPerspective:
      d.pattern = PatternKind::kPlaid;
      d.extent_x = 0.85;
      d.extent_y = 1.1;
      break;
    case SceneKind::kLighting: break;
    case SceneKind::kOccluder:
      d.pattern = PatternKind::kDots;
      d.shear_deg = 20.0;  // The suite's sheared (non-orthogonal) lattice.
      break;
    case SceneKind::kFold:
      d.pattern = PatternKind::kPlaid;
      d.extent_x = 0.9;
      d.subdiv = 16;  // Resolves the fold's cylinders (radius 0.15 texton).
      break;
    case SceneKind::kFast:
      d.pattern = PatternKind::kMotif;
      d.extent_x = 0.75;  // The +-2 texton swing takes edge columns off the image at times.
      d.extent_y = 0.8;
      break;
    case SceneKind::kUnderwater:
      d.extent_x = 0.85;
      d.extent_y = 0.85;
      break;
    case SceneKind::kCrowd:
      d.pattern = PatternKind::kSprites;
      d.extent_x = 0.85;
      d.extent_y = 0.85;
      d.subdiv = 1;  // Each sprite is a planar patch.
      break;
  }
  return d;
}

Scene::Scene(const SceneParams& params) : params_(params) {
  const double sh = Deg(params.shear_deg);
  t1_ = cv::Point2d(params.texton_px, 0);
  t2_ = cv::Point2d(params.texton_px * std::sin(sh), params.texton_px * std::cos(sh));
  centre_px_ = cv::Point2d((params.width - 1) / 2.0, (params.height - 1) / 2.0);
  centre_a_ = (params.i0 + params.i1) / 2.0;
  centre_b_ = (params.j0 + params.j1) / 2.0;
}

cv::Point2d Scene::Base(double a, double b) const {
  return centre_px_ + (a - centre_a_) * t1_ + (b - centre_b_) * t2_;
}

float Scene::SurfaceShading(double, double, double, double, double) const { return 1.0f; }
bool Scene::Occluder(double, double, double, cv::Vec3f*) const { return false; }
double Scene::Gain(double) const { return 1.0; }
cv::Vec3f Scene::Tint() const { return {1.0f, 1.0f, 1.0f}; }
double Scene::BlurSigmaPx() const { return 0.0; }

std::unique_ptr<Scene> Scene::Create(const SceneParams& params) {
  switch (params.kind) {
    case SceneKind::kCloth: return std::make_unique<ClothScene>(params, 1.0);
    case SceneKind::kPerspective: return std::make_unique<PerspectiveScene>(params);
    case SceneKind::kLighting: return std::make_unique<LightingScene>(params);
    case SceneKind::kOccluder: return std::make_unique<OccluderScene>(params);
    case SceneKind::kFold: return std::make_unique<FoldScene>(params);
    case SceneKind::kFast: return std::make_unique<FastScene>(params);
    case SceneKind::kUnderwater: return std::make_unique<UnderwaterScene>(params);
    case SceneKind::kCrowd: return std::make_unique<CrowdScene>(params);
  }
  NRT_CHECK(false);
  return nullptr;
}

}  // namespace nrt::synth
