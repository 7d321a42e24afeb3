// Spatiotemporal smoothing of the deformation fields (Lin & Liu 2007, Sec. 6.6), so that an
// edited shot does not flicker.
//
// Geometry: every lattice point (tight lattices; each texton's own corners for loose ones) is
// smoothed along its trajectory by a weighted local polynomial fit over a window of frames
// (Gaussian weights in time times the visibility of the textons that carry the point). A
// quadratic fit removes tracker jitter but keeps smooth motion with acceleration, where a plain
// Gaussian average would lag behind a waving cloth. Then, optionally, a light Laplacian pulls
// each interior point towards the mean of its four lattice neighbours.
//
// Lighting: observations of nearby frames are averaged on the lattice canvas, which follows
// each texton's trajectory by construction (TemporalWeights + SolveLighting).
#pragma once

#include <vector>

#include "core/lattice.h"
#include "core/status.h"

namespace nrt {

struct GeometrySmoothingOptions {
  // Gaussian sigma of the temporal weights, frames; 0 turns temporal smoothing off. Range
  // [0, 10]. Design notes: 1-2.
  double temporal_sigma_frames = 1.0;
  // Half window, frames; 0 = ceil(2 sigma). Range [0, 30].
  int temporal_radius_frames = 0;
  // Degree of the local fit: 0 Gaussian average, 1 linear, 2 quadratic. Range [0, 2].
  int degree = 2;
  // Weight of the Laplacian step towards the four neighbours' mean, per iteration; 0 = off.
  // Design notes: 0.1. Range [0, 1].
  double spatial_strength = 0.0;
  // Laplacian iterations. Range [0, 10].
  int spatial_iterations = 1;

  Status Validate() const;
};

// Smooths every frame of `sequence`; the same textons, labels and visibilities come out.
StatusOr<LatticeSequence> SmoothLatticeSequence(const LatticeSequence& sequence,
                                                const GeometrySmoothingOptions& options);

struct LightingSmoothingOptions {
  // Gaussian sigma over frames for the lighting observations; 0 = per frame. Range [0, 10].
  double temporal_sigma_frames = 1.0;
  // Half window, frames; 0 = ceil(2 sigma). Range [0, 30].
  int temporal_radius_frames = 0;

  Status Validate() const;
  // The half window actually used.
  int Radius() const;
};

// Weights of frames [centre - r, centre + r] clipped to [first, last], for the lighting
// solve: (frame, weight) pairs, weights summing to 1.
std::vector<std::pair<int, double>> TemporalWeights(int centre,
                                                    int first,
                                                    int last,
                                                    const LightingSmoothingOptions& options);

}  // namespace nrt
