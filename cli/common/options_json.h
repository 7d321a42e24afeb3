// Presets: JSON objects of the same shape as the options structs (STYLE rule 6), e.g.
//   {"detect": {"min_ncc": 0.6, "align": {"num_levels": 3}}}
// Unknown keys and wrongly typed values are errors that name the file and the JSON path.
#pragma once

#include <nlohmann/json.hpp>
#include <set>
#include <string>

#include "core/lattice_detector.h"
#include "core/lattice_tracker.h"
#include "core/mesh_align.h"
#include "core/status.h"

namespace nrt::cli {

// Reads the fields of one JSON object into options, remembering which keys it consumed so that
// Finish() can reject the rest.
class JsonFields {
 public:
  JsonFields(const nlohmann::json& object, std::string source, std::string path);

  Status Read(const char* key, double* value);
  Status Read(const char* key, int* value);
  Status Read(const char* key, bool* value);
  Status Read(const char* key, std::string* value);
  // The sub-object at `key`, if present (nullptr otherwise); an error if it is not an object.
  StatusOr<const nlohmann::json*> Object(const char* key);
  std::string PathOf(const char* key) const;
  const std::string& source() const { return source_; }
  Status Finish() const;

 private:
  const nlohmann::json& object_;
  std::string source_;
  std::string path_;
  std::set<std::string> consumed_;
};

Status ApplyMeshAlignOptions(const nlohmann::json& object,
                             const std::string& source,
                             const std::string& path,
                             MeshAlignOptions* options);
Status ApplyDetectOptions(const nlohmann::json& object,
                          const std::string& source,
                          const std::string& path,
                          DetectOptions* options);

// The whole tracker: {"coupling", "detect": {...}, "align": {...}, "global_align": {...},
// "springs": {...}, "visibility": {...}, "bp": {...}, "particles": {...}, "update": {...},
// "occlusion": {...}, "grow_every_frames", "find_mirrored", "fold_mirror": {...}, "seed"}.
Status ApplyTrackerOptions(const nlohmann::json& object,
                           const std::string& source,
                           const std::string& path,
                           TrackerOptions* options);

// A preset by name ("cloth" -> presets/cloth.json, looked up in $NRT_PRESET_DIR, then beside the
// executable's ../share/nrt/presets, then the source tree's presets/) or by file path.
struct Preset {
  std::string source;  // The file it came from.
  nlohmann::json root;
};
StatusOr<Preset> LoadPreset(const std::string& name_or_path);

}  // namespace nrt::cli
