#include "cli/common/options_json.h"

#include <unistd.h>

#include <filesystem>
#include <vector>

#include "core/atomic_file.h"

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

Status ApplyMeshAlignOptions(const Json& object,
                             const std::string& source,
                             const std::string& path,
                             MeshAlignOptions* o) {
  JsonFields f(object, source, path);
  NRT_RETURN_IF_ERROR(f.Read("num_levels", &o->num_levels));
  NRT_RETURN_IF_ERROR(f.Read("finest_level", &o->finest_level));
  NRT_RETURN_IF_ERROR(f.Read("max_iterations", &o->max_iterations));
  NRT_RETURN_IF_ERROR(f.Read("min_step_px", &o->min_step_px));
  NRT_RETURN_IF_ERROR(f.Read("initial_damping", &o->initial_damping));
  NRT_RETURN_IF_ERROR(f.Read("estimate_gain_bias", &o->estimate_gain_bias));
  NRT_RETURN_IF_ERROR(f.Read("anchor_weight", &o->anchor_weight));
  NRT_RETURN_IF_ERROR(f.Read("huber_threshold", &o->huber_threshold));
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
  NRT_ASSIGN_OR_RETURN(const Json* candidate, f.Object("candidate_align"));
  if (candidate) {
    NRT_RETURN_IF_ERROR(ApplyMeshAlignOptions(*candidate, source, f.PathOf("candidate_align"),
                                              &o->candidate_align));
  }
  NRT_RETURN_IF_ERROR(f.Read("min_ncc", &o->min_ncc));
  NRT_RETURN_IF_ERROR(f.Read("max_area_change", &o->max_area_change));
  NRT_RETURN_IF_ERROR(f.Read("max_side_change", &o->max_side_change));
  NRT_RETURN_IF_ERROR(f.Read("max_shared_corner_offset", &o->max_shared_corner_offset));
  NRT_RETURN_IF_ERROR(f.Read("snap_points_to_corners", &o->snap_points_to_corners));
  NRT_RETURN_IF_ERROR(f.Read("min_inside_fraction", &o->min_inside_fraction));
  NRT_RETURN_IF_ERROR(f.Read("max_textons", &o->max_textons));
  NRT_RETURN_IF_ERROR(f.Read("max_rings", &o->max_rings));
  NRT_RETURN_IF_ERROR(f.Finish());
  const Status valid = o->Validate();
  if (!valid.ok()) return InvalidArgument(source + ": " + path + ": " + valid.message());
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
