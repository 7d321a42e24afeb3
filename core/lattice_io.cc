#include "core/lattice_io.h"

#include <cmath>
#include <nlohmann/json.hpp>
#include <sstream>

#include "core/atomic_file.h"

namespace nrt {
namespace {

using Json = nlohmann::json;
using OrderedJson = nlohmann::ordered_json;  // Writers keep the documented key order.

// Accumulates the JSON path of the value being read, for error messages.
class Reader {
 public:
  explicit Reader(std::string source) : source_(std::move(source)) {}

  Status Error(const std::string& path, const std::string& problem) const {
    return CorruptData(source_ + ": " + (path.empty() ? "" : path + ": ") + problem);
  }

  Status Member(const Json& object,
                const std::string& path,
                const char* key,
                const Json** out) const {
    auto it = object.find(key);
    if (it == object.end()) return Error(path, std::string("missing \"") + key + "\"");
    *out = &*it;
    return Status::Ok();
  }

  Status Number(const Json& object, const std::string& path, const char* key, double* out) const {
    const Json* v = nullptr;
    NRT_RETURN_IF_ERROR(Member(object, path, key, &v));
    if (!v->is_number()) return Error(Join(path, key), "expected a number");
    *out = v->get<double>();
    if (!std::isfinite(*out)) return Error(Join(path, key), "not a finite number");
    return Status::Ok();
  }

  Status Integer(const Json& object, const std::string& path, const char* key, int* out) const {
    const Json* v = nullptr;
    NRT_RETURN_IF_ERROR(Member(object, path, key, &v));
    if (!v->is_number_integer()) return Error(Join(path, key), "expected an integer");
    *out = v->get<int>();
    return Status::Ok();
  }

  static std::string Join(const std::string& path, const std::string& key) {
    return path.empty() ? key : path + "." + key;
  }
  static std::string Index(const std::string& path, size_t k) {
    return path + "[" + std::to_string(k) + "]";
  }

 private:
  std::string source_;
};

Status ParseTexton(const Reader& r, const Json& jt, const std::string& path, Texton* t) {
  if (!jt.is_object()) return r.Error(path, "expected an object");
  NRT_RETURN_IF_ERROR(r.Integer(jt, path, "i", &t->i));
  NRT_RETURN_IF_ERROR(r.Integer(jt, path, "j", &t->j));
  const Json* quad = nullptr;
  NRT_RETURN_IF_ERROR(r.Member(jt, path, "quad", &quad));
  const std::string quad_path = Reader::Join(path, "quad");
  if (!quad->is_array() || quad->size() != 4) {
    return r.Error(quad_path, "expected an array of 4 points");
  }
  for (size_t k = 0; k < 4; ++k) {
    const Json& p = (*quad)[k];
    if (!p.is_array() || p.size() != 2 || !p[0].is_number() || !p[1].is_number()) {
      return r.Error(Reader::Index(quad_path, k), "expected [x, y] numbers");
    }
    t->quad[k] = {p[0].get<double>(), p[1].get<double>()};
    if (!std::isfinite(t->quad[k].x) || !std::isfinite(t->quad[k].y)) {
      return r.Error(Reader::Index(quad_path, k), "not a finite number");
    }
  }
  NRT_RETURN_IF_ERROR(r.Number(jt, path, "visibility", &t->visibility));
  if (t->visibility < 0.0 || t->visibility > 1.0) {
    return r.Error(Reader::Join(path, "visibility"), "must be in [0, 1]");
  }
  return Status::Ok();
}

double Round4(double v) { return std::round(v * 1e4) / 1e4; }

}  // namespace

StatusOr<LatticeSequence> ParseLatticeJson(const std::string& text,
                                           const std::string& source_name) {
  const Reader r(source_name);
  Json root;
  try {
    root = Json::parse(text);
  } catch (const Json::parse_error& e) {
    return CorruptData(source_name + ": not valid JSON (byte " + std::to_string(e.byte) + ")");
  }
  if (!root.is_object()) return r.Error("", "expected a JSON object at the top level");

  const Json* format = nullptr;
  NRT_RETURN_IF_ERROR(r.Member(root, "", "format", &format));
  if (!format->is_string() || format->get<std::string>() != "nrt-lattice") {
    return r.Error("format", "expected \"nrt-lattice\"");
  }
  int version = 0;
  NRT_RETURN_IF_ERROR(r.Integer(root, "", "version", &version));
  if (version != 1) {
    return r.Error("version", "version " + std::to_string(version) + " is not supported (1 is)");
  }

  LatticeSequence seq;
  NRT_RETURN_IF_ERROR(r.Integer(root, "", "width", &seq.width));
  NRT_RETURN_IF_ERROR(r.Integer(root, "", "height", &seq.height));
  if (seq.width <= 0 || seq.height <= 0) return r.Error("width", "frame size must be positive");
  NRT_RETURN_IF_ERROR(r.Number(root, "", "fps", &seq.fps));
  if (seq.fps < 0.0) return r.Error("fps", "must be >= 0");
  const Json* coupling = nullptr;
  NRT_RETURN_IF_ERROR(r.Member(root, "", "coupling", &coupling));
  const auto parsed_coupling =
      coupling->is_string() ? ParseCoupling(coupling->get<std::string>()) : std::nullopt;
  if (!parsed_coupling) return r.Error("coupling", "expected \"tight\" or \"loose\"");
  seq.coupling = *parsed_coupling;

  const Json* frames = nullptr;
  NRT_RETURN_IF_ERROR(r.Member(root, "", "frames", &frames));
  if (!frames->is_array()) return r.Error("frames", "expected an array");
  seq.frames.reserve(frames->size());
  for (size_t f = 0; f < frames->size(); ++f) {
    const std::string fpath = Reader::Index("frames", f);
    const Json& jf = (*frames)[f];
    if (!jf.is_object()) return r.Error(fpath, "expected an object");
    Lattice lattice;
    NRT_RETURN_IF_ERROR(r.Integer(jf, fpath, "index", &lattice.frame_index));
    if (lattice.frame_index < 0) return r.Error(Reader::Join(fpath, "index"), "must be >= 0");
    const Json* textons = nullptr;
    NRT_RETURN_IF_ERROR(r.Member(jf, fpath, "textons", &textons));
    const std::string tpath = Reader::Join(fpath, "textons");
    if (!textons->is_array()) return r.Error(tpath, "expected an array");
    lattice.textons.resize(textons->size());
    for (size_t k = 0; k < textons->size(); ++k) {
      NRT_RETURN_IF_ERROR(
          ParseTexton(r, (*textons)[k], Reader::Index(tpath, k), &lattice.textons[k]));
    }
    seq.frames.push_back(std::move(lattice));
  }
  return seq;
}

std::string FormatLatticeJson(const LatticeSequence& seq) {
  // Built by hand around nlohmann's number formatting so each frame is one line.
  std::ostringstream out;
  OrderedJson header = {{"format", "nrt-lattice"},
                 {"version", 1},
                 {"width", seq.width},
                 {"height", seq.height},
                 {"fps", seq.fps},
                 {"coupling", CouplingName(seq.coupling)}};
  std::string head = header.dump();
  head.pop_back();  // Drop the closing brace; "frames" follows.
  out << head << ",\n \"frames\": [";
  for (size_t f = 0; f < seq.frames.size(); ++f) {
    const Lattice& lattice = seq.frames[f];
    OrderedJson jf;
    jf["index"] = lattice.frame_index;
    OrderedJson textons = OrderedJson::array();
    for (const Texton& t : lattice.textons) {
      OrderedJson quad = OrderedJson::array();
      for (const cv::Point2d& p : t.quad) quad.push_back({Round4(p.x), Round4(p.y)});
      textons.push_back(
          {{"i", t.i}, {"j", t.j}, {"quad", quad}, {"visibility", Round4(t.visibility)}});
    }
    jf["textons"] = std::move(textons);
    out << (f == 0 ? "\n  " : ",\n  ") << jf.dump();
  }
  out << "\n]}\n";
  return out.str();
}

StatusOr<LatticeSequence> ReadLatticeFile(const std::string& path) {
  NRT_ASSIGN_OR_RETURN(const std::string text, ReadWholeFile(path));
  return ParseLatticeJson(text, path);
}

Status WriteLatticeFile(const std::string& path, const LatticeSequence& lattice) {
  return WriteFileAtomically(path, FormatLatticeJson(lattice));
}

}  // namespace nrt
