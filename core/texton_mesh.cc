#include "core/texton_mesh.h"

#include <map>

#include "core/check.h"

namespace nrt {
namespace {

// Visibility from which a texton's corners count as measured.
constexpr double kMeasuredWeight = 0.95;

}  // namespace

TextonMesh TextonMesh::FromLattice(const Lattice& lattice, Coupling coupling) {
  TextonMesh mesh;
  std::map<std::pair<int, int>, int> vertex_of_point;  // Lattice point -> vertex (tight only).
  std::vector<int> uses;  // Textons that contributed to each vertex, for averaging.
  for (const Texton& t : lattice.textons) {
    Cell cell;
    cell.i = t.i;
    cell.j = t.j;
    cell.weight = t.visibility;
    for (int k = 0; k < 4; ++k) {
      if (coupling == Coupling::kTight) {
        const auto key = std::make_pair(t.i + kCornerDi[k], t.j + kCornerDj[k]);
        auto it = vertex_of_point.find(key);
        if (it == vertex_of_point.end()) {
          it = vertex_of_point.emplace(key, static_cast<int>(mesh.vertices.size())).first;
          mesh.vertices.push_back(cv::Point2d(0, 0));
          uses.push_back(0);
        }
        mesh.vertices[it->second] += t.quad[k];
        ++uses[it->second];
        cell.corner[k] = it->second;
      } else {
        cell.corner[k] = static_cast<int>(mesh.vertices.size());
        mesh.vertices.push_back(t.quad[k]);
        uses.push_back(1);
      }
    }
    mesh.cells.push_back(cell);
  }
  for (size_t v = 0; v < mesh.vertices.size(); ++v) mesh.vertices[v] *= 1.0 / uses[v];
  if (coupling == Coupling::kTight) {
    // A lattice point only seen through occluded textons has a predicted, not a measured,
    // position: it does not shape its neighbours' warps.
    std::vector<bool> measured(mesh.vertices.size(), false);
    for (const Cell& cell : mesh.cells) {
      if (cell.weight < kMeasuredWeight) continue;
      for (int k = 0; k < 4; ++k) measured[cell.corner[k]] = true;
    }
    mesh.neighbourhood.resize(mesh.cells.size());
    for (size_t c = 0; c < mesh.cells.size(); ++c) {
      for (int dj = -1; dj <= 2; ++dj) {
        for (int di = -1; di <= 2; ++di) {
          const auto it = vertex_of_point.find({mesh.cells[c].i + di, mesh.cells[c].j + dj});
          mesh.neighbourhood[c][4 * (dj + 1) + (di + 1)] =
              it == vertex_of_point.end() || !measured[it->second] ? -1 : it->second;
        }
      }
    }
  }
  return mesh;
}

std::array<cv::Point2d, 4> TextonMesh::Quad(int c) const {
  const Cell& cell = cells[c];
  return {vertices[cell.corner[0]], vertices[cell.corner[1]], vertices[cell.corner[2]],
          vertices[cell.corner[3]]};
}

void TextonMesh::WriteQuads(Lattice* lattice) const {
  NRT_CHECK(lattice->textons.size() == cells.size());
  for (size_t c = 0; c < cells.size(); ++c) lattice->textons[c].quad = Quad(static_cast<int>(c));
}

}  // namespace nrt
