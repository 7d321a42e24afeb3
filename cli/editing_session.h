// What nrt-replace and nrt-superimpose share: the lattice inputs (files or tracking from
// --texton), smoothing flags, the frame loop over every patch, and the MP4/EXR outputs.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "core/lattice.h"
#include "core/status.h"
#include "editing/lattice_texture.h"
#include "editing/patch_editor.h"

namespace nrt::cli {

struct EditFlags {
  std::string input;
  std::vector<std::string> lattices;
  std::string texton;
  std::string preset;
  std::string output;
  std::string exr;
  std::string frames;    // --frames: a frame list (ParseFrameList); empty = every frame.
  int start_number = -1;  // --start-number: the first frame's number; -1 = the source's.
  bool skip_existing = false;  // --skip-existing: resume, EXR frames committed one by one.
  int crf = 18;
  int bit_depth = 8;
  std::string x264_preset = "medium";
  double smooth_frames = 1.0;
  double spatial_smooth = 0.0;
  double light_smooth_frames = 1.0;
  double light_sigma_textons = 0.25;
  bool no_lighting = false;
  bool no_occluders = false;
  double mismatch = 0.3;
  int min_occluder_radius = 1;  // CompositorOptions::min_occluder_radius_px.
  int min_hidden_match_radius = 4;  // CompositorOptions::min_hidden_match_radius_px.
  int threads = 0;
  bool json = false;
  bool quiet = false;
};

// Adds the shared flags to `app`.
void AddEditFlags(CLI::App& app, EditFlags* flags);

// Builds the insert of patch `patch` from its (smoothed) lattices.
using InsertFactory =
    std::function<StatusOr<LatticeTexture>(int patch, const LatticeSequence& lattices)>;

// Runs the whole edit: lattices (read, or tracked from --texton), geometry smoothing, one
// PatchEditor per lattice, the frame loop, MP4 and EXR outputs (committed only on success), the
// summary. Returns the exit code.
int RunEdit(const std::string& tool, const EditFlags& flags, const InsertFactory& make_insert);

// Mean texton side (px) of the first frame with textons.
double MeanTextonSidePx(const LatticeSequence& lattices);

}  // namespace nrt::cli
