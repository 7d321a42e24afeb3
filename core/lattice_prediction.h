// Spatial prediction of a new texton from its neighbours along lattice rows and columns
// (Lin & Liu 2007, Sec. 5.1): A_{i+1} = (A_i A_{i-1}^{-1}) A_i.
//
// A_i is the 3x3 transform from the unit lattice cell to texton i's quad. We take it as the
// homography through the four corners rather than one triangle's affine: then the rule is
// exact for a lattice seen in perspective (A_k = H Tr(k) makes A_k A_{k-1}^{-1} = H Tr(1) H^-1
// the same for every k), and reduces to the paper's affine rule on an affine lattice. With a
// single neighbour the texton is its translate by the neighbour's own lattice vector.
#pragma once

#include <array>
#include <map>
#include <optional>
#include <utility>

#include <opencv2/core.hpp>

#include "core/lattice.h"

namespace nrt {

using CellKey = std::pair<int, int>;

// Homography mapping the unit cell's corners (0,0), (1,0), (0,1), (1,1) to quad c1..c4.
cv::Matx33d CellHomography(const Quad& quad);

// Applies a homography to the unit cell's corners.
Quad QuadFromHomography(const cv::Matx33d& h);

// Predicts the quad of cell (i, j) from known quads. Each of the four directions contributes
// when its neighbour exists: two neighbours in a row give the extrapolation rule, one gives the
// translate. The predictions are averaged corner by corner. nullopt if no neighbour is known.
std::optional<Quad> PredictQuad(const std::map<CellKey, Quad>& known, int i, int j);

}  // namespace nrt
