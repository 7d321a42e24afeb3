// Scene models of the synthetic benchmark: how the pattern surface moves, deforms, is lit and is
// occluded over time. Internal to the renderer (synth/renderer.h is the public entry point) but
// usable on its own: everything is an exact function of (lattice coordinates, frame time).
//
// A scene maps lattice coordinates (a, b) (texton (i, j) covers [i, i+1] x [j, j+1]) and frame
// time t (frames, from 0) to an image position x(a, b, t) (px, pixel centres at integers), a
// depth z (smaller is nearer; self-occlusion) and a shading multiplier s (linear light), plus a
// global gain g(t), a tint, and an optional external occluder drawn in front of everything.
// The base placement is the lattice basis t1 = texton_px * (1, 0), t2 = texton_px *
// (sin shear, cos shear), with the pattern's centre at the image centre.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "core/lattice.h"
#include "synth/pattern.h"
#include "synth/raster.h"

namespace nrt::synth {

enum class SceneKind {
  kCloth,        // Slowly waving cloth: travelling waves in 2D, height-field shading. Tight.
  kPerspective,  // A plane tilting about a horizontal axis under a pinhole camera. Tight.
  kLighting,     // Cloth under a moving spotlight, a gradient and a global gain swing. Tight.
  kOccluder,     // An external textured disc crossing the pattern. Tight.
  kFold,         // A moving pleat: the sheet folds over itself (self-occlusion). Tight.
  kFast,         // Rigid oscillation with a peak speed of ~1.4 textons per frame. Tight.
  kUnderwater,   // A flat pattern seen through rippling water: refraction, blur, caustics. Loose.
  kCrowd,        // A lattice of person-like sprites each jittering alone, moving shadows. Loose.
};

const char* SceneKindName(SceneKind kind);
std::optional<SceneKind> ParseSceneKind(const std::string& name);
const std::vector<SceneKind>& AllSceneKinds();

// Per-scene defaults, used where SynthOptions leaves a field unset.
struct SceneDefaults {
  PatternKind pattern = PatternKind::kChecker;
  double shear_deg = 0.0;
  // Pattern extent as a fraction of the image width / height (in textons, rounded).
  double extent_x = 0.8;
  double extent_y = 0.8;
  // Mesh subdivisions per texton side.
  int subdiv = 8;
  // Sensor noise sigma (sRGB-encoded units).
  double noise_sigma = 0.004;
};
SceneDefaults DefaultsFor(SceneKind kind);

// Resolved parameters a scene model is built from.
struct SceneParams {
  SceneKind kind = SceneKind::kCloth;
  int width = 640;
  int height = 360;
  int num_frames = 60;
  double texton_px = 32;
  double shear_deg = 0;
  uint64_t seed = 1;
  // Cells [i0, i1) x [j0, j1) in internal indices; internal (0, 0) is near the middle.
  int i0 = 0, i1 = 1, j0 = 0, j1 = 1;
  // The albedo pattern (crowd shadows use its figure mask). Not owned; outlives the scene.
  const Pattern* pattern = nullptr;
};

class Scene {
 public:
  virtual ~Scene() = default;

  static std::unique_ptr<Scene> Create(const SceneParams& params);

  virtual Coupling coupling() const { return Coupling::kTight; }

  // The surface mesh at frame time t, `subdiv` sub-quads per texton side. Triangle cells index
  // CellIndex(i, j).
  virtual void BuildMesh(double t, int subdiv, Mesh* mesh) const = 0;

  // The exact image positions of texton (i, j)'s corners c1..c4 at time t.
  virtual std::array<cv::Point2d, 4> Quad(int i, int j, double t) const = 0;

  // An extra per-sample shading multiplier on the surface (spotlights, caustics, shadows).
  virtual float SurfaceShading(double a, double b, double x, double y, double t) const;

  // True if the external occluder covers image point (x, y) at t; sets its linear albedo.
  virtual bool Occluder(double x, double y, double t, cv::Vec3f* albedo) const;

  // Global gain on the whole frame (light intensity / exposure), linear.
  virtual double Gain(double t) const;

  // Per-channel linear colour multiplier on the whole frame (water absorption).
  virtual cv::Vec3f Tint() const;

  // Gaussian blur of the linear frame, px (0 = none).
  virtual double BlurSigmaPx() const;

  const SceneParams& params() const { return params_; }
  int NumCellsI() const { return params_.i1 - params_.i0; }
  int NumCellsJ() const { return params_.j1 - params_.j0; }
  int NumCells() const { return NumCellsI() * NumCellsJ(); }
  int CellIndex(int i, int j) const { return (j - params_.j0) * NumCellsI() + (i - params_.i0); }
  int CellI(int cell) const { return params_.i0 + cell % NumCellsI(); }
  int CellJ(int cell) const { return params_.j0 + cell / NumCellsI(); }

 protected:
  explicit Scene(const SceneParams& params);

  // Base placement of a lattice-plane point (no deformation).
  cv::Point2d Base(double a, double b) const;

  SceneParams params_;
  cv::Point2d t1_, t2_, centre_px_;
  double centre_a_ = 0, centre_b_ = 0;
};

}  // namespace nrt::synth
