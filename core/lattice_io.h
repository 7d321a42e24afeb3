// nrt-lattice v1: the one file format between tracking, editing, evaluation and pipelines.
//
//   {"format": "nrt-lattice", "version": 1, "width": W, "height": H, "fps": F,
//    "coupling": "tight" | "loose",
//    "frames": [{"index": k, "textons": [
//        {"i": I, "j": J, "quad": [[x,y],[x,y],[x,y],[x,y]], "visibility": v}, ...]}, ...]}
//
// Conventions are those of core/lattice.h. Readers ignore fields they do not know, so writers
// may add per-frame or per-texton extras. Coordinates are written rounded to 1e-4 px.
#pragma once

#include <string>

#include "core/lattice.h"
#include "core/status.h"

namespace nrt {

// Parses nrt-lattice v1 text. `source_name` (usually the file name) prefixes every error, which
// also names the JSON path of the first problem: "gt.json: frames[3].textons[0].quad[2]: expected
// [x, y] numbers".
StatusOr<LatticeSequence> ParseLatticeJson(const std::string& text, const std::string& source_name);

// Serialises `lattice` as nrt-lattice v1 text (one frame per line, for diffable files).
std::string FormatLatticeJson(const LatticeSequence& lattice);

StatusOr<LatticeSequence> ReadLatticeFile(const std::string& path);

// Writes atomically: to a temporary name beside `path`, renamed when complete.
Status WriteLatticeFile(const std::string& path, const LatticeSequence& lattice);

}  // namespace nrt
