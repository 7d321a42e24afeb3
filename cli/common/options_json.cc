#include "cli/common/options_json.h"

#include <unistd.h>

#include <filesystem>
#include <vector>

#include "core/atomic_file.h"
#include "core/tracking_image.h"

#ifndef NRT_SOURCE_PRESET_DIR
#define NRT_SOURCE_PRESET_DIR ""
#endif

namespace nrt::cli {

using Json = nlohmann::json;

JsonFields::JsonFields(const Json& object, std::string source, std::string path)
    : object_(object), source_(std::move(source)), path_(std::move(path)) {}

std::string JsonFields::PathOf(const char* key) const {
  return path_.empty() ? std::string(key) : path_ + "." + key;
}

namespace {

template <typename T, typename Check>
Status ReadField(const Json& object,
                 const char* key,
                 const std::string& source,
                 const std::string& path,
                 const char* expected,
                 Check check,
                 T* value,
                 std::set<std::string>* consumed) {
  auto it = object.find(key);
  if (it == object.end()) return Status::Ok();
  consumed->insert(key);
  if (!check(*it)) return InvalidArgument(source + ": " + path + ": expected " + expected);
  *value = it->get<T>();
  return Status::Ok();
}

}  // namespace

Status JsonFields::Read(const char* key, double* value) {
  return ReadField(object_, key, source_, PathOf(key), "a number",
                   [](const Json& j) { return j.is_number(); }, value, &consumed_);
}
Status JsonFields::Read(const char* key, int* value) {
  return ReadField(object_, key, source_, PathOf(key), "an integer",
                   [](const Json& j) { return j.is_number_integer(); }, value, &consumed_);
}
Status JsonFields::Read(const char* key, bool* value) {
  return ReadField(object_, key, source_, PathOf(key), "true or false",
                   [](const Json& j) { return j.is_boolean(); }, value, &consumed_);
}
Status JsonFields::Read(const char* key, std::string* value) {
  return ReadField(object_, key, source_, PathOf(key), "a string",
                   [](const Json& j) { return j.is_string(); }, value, &consumed_);
}

StatusOr<const Json*> JsonFields::Object(const char* key) {
  auto it = object_.find(key);
  if (it == object_.end()) return static_cast<const Json*>(nullptr);
  consumed_.insert(key);
  if (!it->is_object()) return InvalidArgument(source_ + ": " + PathOf(key) + ": expected an object");
  return &*it;
}

Status JsonFields::Finish() const {
  for (auto it = object_.begin(); it != object_.end(); ++it) {
    if (!consumed_.count(it.key())) {
      return InvalidArgument(source_ + ": " + PathOf(it.key().c_str()) + ": unknown option");
    }
  }
  return Status::Ok();
}

namespace {
Status ReadShapePrior(JsonFields& f, const char* key, ShapePrior* prior);
Status ReadRobustLoss(JsonFields& f, const char* key, RobustLoss* loss);
}  // namespace

Status ApplyMeshAlignOptions(const Json& object,
                             const std::string& source,
                             const std::string& path,
                             MeshAlignOptions* o) {
  JsonFields f(object, source, path);
  NRT_RETURN_IF_ERROR(f.Read("num_levels", &o->num_levels));
  NRT_RETURN_IF_ERROR(f.Read("finest_level", &o->finest_level));
  NRT_RETURN_IF_ERROR(f.Read("max_iterations", &o->max_iterations));
  NRT_RETURN_IF_ERROR(f.Read("min_step_px", &o->min_step_px));
  NRT_RETURN_IF_ERROR(f.Read("min_relative_decrease", &o->min_relative_decrease));
  NRT_RETURN_IF_ERROR(f.Read("min_rms_step_px", &o->min_rms_step_px));
  NRT_RETURN_IF_ERROR(f.Read("pre_refresh_min_rms_step_px", &o->pre_refresh_min_rms_step_px));
  NRT_RETURN_IF_ERROR(f.Read("convergence_min_weight", &o->convergence_min_weight));
  NRT_RETURN_IF_ERROR(f.Read("initial_damping", &o->initial_damping));
  NRT_RETURN_IF_ERROR(f.Read("min_rejected_damping", &o->min_rejected_damping));
  NRT_RETURN_IF_ERROR(f.Read("estimate_gain_bias", &o->estimate_gain_bias));
  NRT_RETURN_IF_ERROR(f.Read("anchor_weight", &o->anchor_weight));
  NRT_RETURN_IF_ERROR(f.Read("shape_weight", &o->shape_weight));
  NRT_RETURN_IF_ERROR(ReadShapePrior(f, "shape_prior", &o->shape_prior));
  NRT_RETURN_IF_ERROR(f.Read("huber_threshold", &o->huber_threshold));
  NRT_RETURN_IF_ERROR(ReadRobustLoss(f, "robust_loss", &o->robust_loss));
  NRT_RETURN_IF_ERROR(f.Read("sample_stride", &o->sample_stride));
  NRT_RETURN_IF_ERROR(f.Read("curved_warp", &o->curved_warp));
  NRT_RETURN_IF_ERROR(f.Read("curved_refreshes", &o->curved_refreshes));
  NRT_RETURN_IF_ERROR(f.Finish());
  const Status valid = o->Validate();
  if (!valid.ok()) return InvalidArgument(source + ": " + path + ": " + valid.message());
  return Status::Ok();
}

Status ApplyDetectOptions(const Json& object,
                          const std::string& source,
                          const std::string& path,
                          DetectOptions* o) {
  JsonFields f(object, source, path);
  std::string coupling;
  NRT_RETURN_IF_ERROR(f.Read("coupling", &coupling));
  if (!coupling.empty()) {
    auto parsed = ParseCoupling(coupling);
    if (!parsed) return InvalidArgument(source + ": " + f.PathOf("coupling") + ": expected tight or loose");
    o->coupling = *parsed;
  }
  NRT_ASSIGN_OR_RETURN(const Json* align, f.Object("align"));
  if (align) NRT_RETURN_IF_ERROR(ApplyMeshAlignOptions(*align, source, f.PathOf("align"), &o->align));
  for (auto [key, target] : {std::pair{"candidate_align", &o->candidate_align},
                              std::pair{"loose_align", &o->loose_align},
                              std::pair{"seed_align", &o->seed_align}}) {
    NRT_ASSIGN_OR_RETURN(const Json* nested, f.Object(key));
    if (nested) NRT_RETURN_IF_ERROR(ApplyMeshAlignOptions(*nested, source, f.PathOf(key), target));
  }
  NRT_RETURN_IF_ERROR(f.Read("cross_creases", &o->cross_creases));
  NRT_RETURN_IF_ERROR(f.Read("crease_search_steps", &o->crease_search_steps));
  NRT_RETURN_IF_ERROR(f.Read("texton_kinds", &o->texton_kinds));
  NRT_RETURN_IF_ERROR(f.Read("texton_kinds_fallback_below", &o->texton_kinds_fallback_below));
  NRT_RETURN_IF_ERROR(f.Read("min_kind_ncc", &o->min_kind_ncc));
  NRT_RETURN_IF_ERROR(f.Read("min_kind_members", &o->min_kind_members));
  NRT_RETURN_IF_ERROR(f.Read("kind_search_fraction", &o->kind_search_fraction));
  NRT_RETURN_IF_ERROR(f.Read("fit_kind_outlines", &o->fit_kind_outlines));
  NRT_RETURN_IF_ERROR(f.Read("outline_search_fraction", &o->outline_search_fraction));
  NRT_RETURN_IF_ERROR(f.Read("min_ncc", &o->min_ncc));
  NRT_RETURN_IF_ERROR(f.Read("max_relative_dissimilarity", &o->max_relative_dissimilarity));
  NRT_RETURN_IF_ERROR(f.Read("min_relative_ncc_slack", &o->min_relative_ncc_slack));
  NRT_RETURN_IF_ERROR(f.Read("min_textons_for_relative_ncc", &o->min_textons_for_relative_ncc));
  NRT_RETURN_IF_ERROR(f.Read("loose_corner_matching", &o->loose_corner_matching));
  NRT_RETURN_IF_ERROR(f.Read("corner_patch_fraction", &o->corner_patch_fraction));
  NRT_RETURN_IF_ERROR(f.Read("corner_search_fraction", &o->corner_search_fraction));
  NRT_RETURN_IF_ERROR(f.Read("min_corner_ncc", &o->min_corner_ncc));
  NRT_RETURN_IF_ERROR(f.Read("min_edge_corner_ncc", &o->min_edge_corner_ncc));
  NRT_RETURN_IF_ERROR(f.Read("min_corner_mode_ncc", &o->min_corner_mode_ncc));
  NRT_RETURN_IF_ERROR(f.Read("min_contrast_ratio", &o->min_contrast_ratio));
  NRT_RETURN_IF_ERROR(f.Read("max_area_change", &o->max_area_change));
  NRT_RETURN_IF_ERROR(f.Read("max_side_change", &o->max_side_change));
  NRT_RETURN_IF_ERROR(f.Read("max_shared_corner_offset", &o->max_shared_corner_offset));
  NRT_RETURN_IF_ERROR(f.Read("max_corner_offset", &o->max_corner_offset));
  NRT_RETURN_IF_ERROR(f.Read("snap_points_to_corners", &o->snap_points_to_corners));
  NRT_RETURN_IF_ERROR(f.Read("snap_to_symmetry_centre", &o->snap_to_symmetry_centre));
  NRT_RETURN_IF_ERROR(f.Read("min_symmetry_ncc", &o->min_symmetry_ncc));
  NRT_RETURN_IF_ERROR(f.Read("max_edge_point_offset", &o->max_edge_point_offset));
  NRT_RETURN_IF_ERROR(f.Read("repeat_search_fraction", &o->repeat_search_fraction));
  NRT_RETURN_IF_ERROR(f.Read("min_repeat_ncc", &o->min_repeat_ncc));
  NRT_RETURN_IF_ERROR(f.Read("template_refinements", &o->template_refinements));
  NRT_RETURN_IF_ERROR(f.Read("min_inside_fraction", &o->min_inside_fraction));
  NRT_RETURN_IF_ERROR(f.Read("max_textons", &o->max_textons));
  NRT_RETURN_IF_ERROR(f.Read("max_rings", &o->max_rings));
  NRT_RETURN_IF_ERROR(f.Finish());
  const Status valid = o->Validate();
  if (!valid.ok()) return InvalidArgument(source + ": " + path + ": " + valid.message());
  return Status::Ok();
}

namespace {

// Reads the sub-object `key` with `apply` if present.
template <typename Apply>
Status ReadNested(JsonFields& f, const char* key, Apply apply) {
  NRT_ASSIGN_OR_RETURN(const Json* sub, f.Object(key));
  if (sub) NRT_RETURN_IF_ERROR(apply(*sub, f.PathOf(key)));
  return Status::Ok();
}

Status InvalidValue(const JsonFields& f, const char* key, const std::string& expected) {
  return InvalidArgument(f.source() + ": " + f.PathOf(key) + ": expected " + expected);
}

// One of `choices` by name; absent leaves `out` as it is; anything else names the choices.
template <typename E>
Status ReadChoice(JsonFields& f, const char* key, std::initializer_list<std::pair<const char*, E>> choices,
                  E* out) {
  std::string name;
  NRT_RETURN_IF_ERROR(f.Read(key, &name));
  if (name.empty()) return Status::Ok();
  std::string expected;
  for (const auto& [label, value] : choices) {
    if (name == label) {
      *out = value;
      return Status::Ok();
    }
    expected += (expected.empty() ? "" : " or ") + std::string(label);
  }
  return InvalidValue(f, key, expected);
}

Status ReadRobustLoss(JsonFields& f, const char* key, RobustLoss* loss) {
  return ReadChoice(f, key, {{"huber", RobustLoss::kHuber}, {"geman-mcclure", RobustLoss::kGemanMcClure}}, loss);
}

Status ReadShapePrior(JsonFields& f, const char* key, ShapePrior* prior) {
  return ReadChoice(f, key, {{"start", ShapePrior::kStart}, {"similarity", ShapePrior::kSimilarity}}, prior);
}

}  // namespace

Status ApplyTrackerOptions(const Json& object,
                           const std::string& source,
                           const std::string& path,
                           TrackerOptions* o) {
  JsonFields f(object, source, path);
  std::string coupling;
  NRT_RETURN_IF_ERROR(f.Read("coupling", &coupling));
  if (!coupling.empty()) {
    auto parsed = ParseCoupling(coupling);
    if (!parsed) return InvalidValue(f, "coupling", "tight or loose");
    o->coupling = *parsed;
  }
  std::string channel;
  NRT_RETURN_IF_ERROR(f.Read("channel", &channel));
  if (!channel.empty()) {
    auto parsed = ParseTrackingChannel(channel);
    if (!parsed) {
      return InvalidValue(f, "channel", "luma, chromaticity, chromaticity-r, chromaticity-g or chromaticity-b");
    }
    o->channel = *parsed;
  }
  NRT_RETURN_IF_ERROR(ReadNested(f, "detect", [&](const Json& j, const std::string& p) {
    return ApplyDetectOptions(j, source, p, &o->detect);
  }));
  NRT_RETURN_IF_ERROR(ReadNested(f, "align", [&](const Json& j, const std::string& p) {
    return ApplyMeshAlignOptions(j, source, p, &o->align);
  }));
  NRT_RETURN_IF_ERROR(ReadNested(f, "global_align", [&](const Json& j, const std::string& p) {
    return ApplyMeshAlignOptions(j, source, p, &o->global_align);
  }));
  NRT_RETURN_IF_ERROR(ReadNested(f, "drift_align", [&](const Json& j, const std::string& p) {
    return ApplyMeshAlignOptions(j, source, p, &o->drift_align);
  }));
  NRT_RETURN_IF_ERROR(ReadNested(f, "springs", [&](const Json& j, const std::string& p) {
    JsonFields g(j, source, p);
    NRT_RETURN_IF_ERROR(g.Read("weight", &o->springs.weight));
    NRT_RETURN_IF_ERROR(g.Read("rest_decay_per_frame", &o->springs.rest_decay_per_frame));
    int neighbours = 0;
    NRT_RETURN_IF_ERROR(g.Read("neighbours", &neighbours));
    if (neighbours != 0) {
      if (neighbours == 8) o->springs.neighbourhood = Neighbourhood::k8;
      else if (neighbours == 12) o->springs.neighbourhood = Neighbourhood::k12;
      else if (neighbours == 16) o->springs.neighbourhood = Neighbourhood::k16;
      else return InvalidValue(g, "neighbours", "8, 12 or 16");
    }
    return g.Finish();
  }));
  NRT_RETURN_IF_ERROR(ReadNested(f, "visibility", [&](const Json& j, const std::string& p) {
    JsonFields g(j, source, p);
    NRT_RETURN_IF_ERROR(g.Read("lambda", &o->visibility.lambda));
    return g.Finish();
  }));
  NRT_RETURN_IF_ERROR(ReadNested(f, "bp", [&](const Json& j, const std::string& p) {
    JsonFields g(j, source, p);
    NRT_RETURN_IF_ERROR(g.Read("max_iterations", &o->bp.max_iterations));
    NRT_RETURN_IF_ERROR(g.Read("damping", &o->bp.damping));
    NRT_RETURN_IF_ERROR(g.Read("tolerance", &o->bp.tolerance));
    return g.Finish();
  }));
  NRT_RETURN_IF_ERROR(ReadNested(f, "particles", [&](const Json& j, const std::string& p) {
    JsonFields g(j, source, p);
    NRT_RETURN_IF_ERROR(g.Read("num_particles", &o->particles.num_particles));
    NRT_RETURN_IF_ERROR(g.Read("sigma_fraction", &o->particles.sigma_fraction));
    NRT_RETURN_IF_ERROR(g.Read("score_level", &o->particles.score_level));
    NRT_RETURN_IF_ERROR(g.Read("appearance_weight", &o->particles.appearance_weight));
    return g.Finish();
  }));
  NRT_RETURN_IF_ERROR(ReadNested(f, "update", [&](const Json& j, const std::string& p) {
    JsonFields g(j, source, p);
    std::string mode;
    NRT_RETURN_IF_ERROR(g.Read("mode", &mode));
    if (mode == "per-texton") o->update.mode = TemplateMode::kPerTexton;
    else if (mode == "single") o->update.mode = TemplateMode::kSingle;
    else if (mode == "pca") o->update.mode = TemplateMode::kPca;
    else if (!mode.empty()) return InvalidValue(g, "mode", "per-texton, single or pca");
    NRT_RETURN_IF_ERROR(g.Read("enabled", &o->update.enabled));
    NRT_RETURN_IF_ERROR(g.Read("max_drift_px", &o->update.max_drift_px));
    NRT_RETURN_IF_ERROR(g.Read("pca_energy", &o->update.pca_energy));
    return g.Finish();
  }));
  NRT_RETURN_IF_ERROR(ReadNested(f, "occlusion", [&](const Json& j, const std::string& p) {
    JsonFields g(j, source, p);
    NRT_RETURN_IF_ERROR(g.Read("inlier_sigmas", &o->occlusion.inlier_sigmas));
    NRT_RETURN_IF_ERROR(g.Read("min_residual_scale", &o->occlusion.min_residual_scale));
    NRT_RETURN_IF_ERROR(g.Read("drop_inside_fraction", &o->occlusion.drop_inside_fraction));
    NRT_RETURN_IF_ERROR(g.Read("min_correlation", &o->occlusion.min_correlation));
    NRT_RETURN_IF_ERROR(g.Read("max_gain_change", &o->occlusion.max_gain_change));
    NRT_RETURN_IF_ERROR(g.Read("gain_adapt_frames", &o->occlusion.gain_adapt_frames));
    return g.Finish();
  }));
  NRT_RETURN_IF_ERROR(ReadNested(f, "local_motion", [&](const Json& j, const std::string& p) {
    JsonFields g(j, source, p);
    NRT_RETURN_IF_ERROR(g.Read("sigma_cells", &o->local_motion.sigma_cells));
    NRT_RETURN_IF_ERROR(g.Read("max_deviation_fraction", &o->local_motion.max_deviation_fraction));
    NRT_RETURN_IF_ERROR(g.Read("lattice_sigma_cells", &o->local_motion.lattice_sigma_cells));
    NRT_RETURN_IF_ERROR(g.Read("max_reentry_deviation_fraction",
                               &o->local_motion.max_reentry_deviation_fraction));
    NRT_RETURN_IF_ERROR(g.Read("max_side_reentry_deviation_fraction",
                               &o->local_motion.max_side_reentry_deviation_fraction));
    return g.Finish();
  }));
  NRT_RETURN_IF_ERROR(ReadNested(f, "lattice_points", [&](const Json& j, const std::string& p) {
    JsonFields g(j, source, p);
    NRT_RETURN_IF_ERROR(g.Read("enabled", &o->lattice_points.enabled));
    NRT_RETURN_IF_ERROR(g.Read("patch_fraction", &o->lattice_points.patch_fraction));
    NRT_RETURN_IF_ERROR(g.Read("search_fraction", &o->lattice_points.search_fraction));
    NRT_RETURN_IF_ERROR(g.Read("min_ncc", &o->lattice_points.min_ncc));
    NRT_RETURN_IF_ERROR(g.Read("max_correction_deviation", &o->lattice_points.max_correction_deviation));
    return g.Finish();
  }));
  NRT_RETURN_IF_ERROR(f.Read("grow_every_frames", &o->grow_every_frames));
  NRT_RETURN_IF_ERROR(f.Read("revive_occluded", &o->revive_occluded));
  NRT_RETURN_IF_ERROR(f.Read("revive_min_shift_fraction", &o->revive_min_shift_fraction));
  NRT_RETURN_IF_ERROR(f.Read("find_mirrored", &o->find_mirrored));
  NRT_RETURN_IF_ERROR(f.Read("max_mirrored_jump_fraction", &o->max_mirrored_jump_fraction));
  NRT_RETURN_IF_ERROR(f.Read("mirrored_extension_rings", &o->mirrored_extension_rings));
  NRT_RETURN_IF_ERROR(ReadNested(f, "fold_mirror", [&](const Json& j, const std::string& p) {
    JsonFields g(j, source, p);
    NRT_RETURN_IF_ERROR(g.Read("max_angle_deg", &o->fold_mirror.max_angle_deg));
    NRT_RETURN_IF_ERROR(g.Read("min_offset_fraction", &o->fold_mirror.min_offset_fraction));
    NRT_RETURN_IF_ERROR(g.Read("max_offset_fraction", &o->fold_mirror.max_offset_fraction));
    NRT_RETURN_IF_ERROR(g.Read("max_depth_cells", &o->fold_mirror.max_depth_cells));
    NRT_RETURN_IF_ERROR(g.Read("min_boundary_cells", &o->fold_mirror.min_boundary_cells));
    NRT_RETURN_IF_ERROR(g.Read("min_cell_ncc", &o->fold_mirror.min_cell_ncc));
    NRT_RETURN_IF_ERROR(g.Read("min_taken_ncc", &o->fold_mirror.min_taken_ncc));
    NRT_RETURN_IF_ERROR(g.Read("min_ncc_margin", &o->fold_mirror.min_ncc_margin));
    return g.Finish();
  }));
  NRT_RETURN_IF_ERROR(f.Read("loose_shape_weight", &o->loose_shape_weight));
  NRT_RETURN_IF_ERROR(ReadShapePrior(f, "loose_shape_prior", &o->loose_shape_prior));
  NRT_RETURN_IF_ERROR(ReadNested(f, "global_motion", [&](const Json& j, const std::string& p) {
    JsonFields g(j, source, p);
    NRT_RETURN_IF_ERROR(g.Read("enabled", &o->global_motion.enabled));
    NRT_RETURN_IF_ERROR(g.Read("max_level", &o->global_motion.max_level));
    NRT_RETURN_IF_ERROR(g.Read("min_texton_px", &o->global_motion.min_texton_px));
    NRT_RETURN_IF_ERROR(g.Read("search_textons", &o->global_motion.search_textons));
    NRT_RETURN_IF_ERROR(g.Read("margin_textons", &o->global_motion.margin_textons));
    NRT_RETURN_IF_ERROR(g.Read("min_peak_gap", &o->global_motion.min_peak_gap));
    NRT_RETURN_IF_ERROR(g.Read("min_region_textons", &o->global_motion.min_region_textons));
    return g.Finish();
  }));
  int seed = -1;
  NRT_RETURN_IF_ERROR(f.Read("seed", &seed));
  if (seed >= 0) o->seed = static_cast<uint64_t>(seed);
  NRT_RETURN_IF_ERROR(f.Finish());
  const Status valid = o->Validate();
  if (!valid.ok()) return InvalidArgument(source + ": " + valid.message());
  return Status::Ok();
}

namespace {

namespace fs = std::filesystem;

std::vector<fs::path> PresetDirectories() {
  std::vector<fs::path> dirs;
  if (const char* env = std::getenv("NRT_PRESET_DIR"); env && *env) dirs.emplace_back(env);
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) dirs.push_back(exe.parent_path().parent_path() / "share" / "nrt" / "presets");
  if (*NRT_SOURCE_PRESET_DIR) dirs.emplace_back(NRT_SOURCE_PRESET_DIR);
  return dirs;
}

}  // namespace

StatusOr<Preset> LoadPreset(const std::string& name_or_path) {
  std::string path;
  std::error_code ec;
  const bool looks_like_path = name_or_path.find('/') != std::string::npos ||
                               fs::path(name_or_path).extension() == ".json";
  if (looks_like_path) {
    path = name_or_path;
  } else {
    for (const fs::path& dir : PresetDirectories()) {
      const fs::path candidate = dir / (name_or_path + ".json");
      if (fs::is_regular_file(candidate, ec)) {
        path = candidate.string();
        break;
      }
    }
    if (path.empty()) {
      return InvalidArgument("preset \"" + name_or_path +
                             "\" not found (give a name from presets/ or a .json file)");
    }
  }
  NRT_ASSIGN_OR_RETURN(const std::string text, ReadWholeFile(path));
  Preset preset;
  preset.source = path;
  try {
    preset.root = Json::parse(text);
  } catch (const Json::parse_error& e) {
    return InvalidArgument(path + ": not valid JSON (byte " + std::to_string(e.byte) + ")");
  }
  if (!preset.root.is_object()) return InvalidArgument(path + ": a preset must be a JSON object");
  return preset;
}

}  // namespace nrt::cli
