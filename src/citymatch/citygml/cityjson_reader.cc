// CityJSON 1.0 - 2.0 with nlohmann-json. Vertices are decoded with the
// optional (1.0) or mandatory (1.1+) `transform` in double precision.
// Texture values nest like the boundaries without the vertex level; each
// ring's list is [texture index, uv index per vertex] or [null].
//
// The file is untrusted input: every index is range-checked before use and
// every value type-checked. Problems of the file as a whole (header,
// transform, vertex and appearance lists) are an Error naming the file; a
// bad surface, geometry or object is skipped with a warning naming it, and
// the rest of the model is kept.

#include <cmath>
#include <cstdint>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <stdexcept>

#include "citymatch/citygml/city_model.h"
#include "citymatch/citygml/json_input.h"
#include "citymatch/citygml/reader_util.h"
#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"

namespace citymatch {

namespace {

using nlohmann::json;

// A problem confined to one surface, geometry or object: it is skipped.
struct LocalProblem : std::runtime_error {
  using std::runtime_error::runtime_error;
};

SurfaceType SemanticType(const std::string& t) {
  if (t == "WallSurface") return SurfaceType::kWall;
  if (t == "RoofSurface") return SurfaceType::kRoof;
  if (t == "GroundSurface") return SurfaceType::kGround;
  return SurfaceType::kOther;
}

// A short rendering of a value for messages.
std::string Brief(const json& v) {
  std::string s = v.dump();
  return s.size() > 40 ? s.substr(0, 37) + "..." : s;
}

// An index into a list of `n`: an integer in [0, n). Negative, fractional,
// huge and non-numeric values are not indices.
bool IndexIn(const json& v, size_t n, size_t* out) {
  if (v.is_number_unsigned()) {
    const uint64_t u = v.get<uint64_t>();
    if (u >= n) return false;
    *out = static_cast<size_t>(u);
    return true;
  }
  if (v.is_number_integer()) {
    const int64_t i = v.get<int64_t>();
    if (i < 0 || static_cast<uint64_t>(i) >= n) return false;
    *out = static_cast<size_t>(i);
    return true;
  }
  return false;
}

const json* Member(const json& object, const char* key) {
  if (!object.is_object()) return nullptr;
  const auto it = object.find(key);
  return it == object.end() ? nullptr : &*it;
}

struct Reader {
  CityModel* model;
  std::vector<Eigen::Vector3d> vertices;
  std::vector<Eigen::Vector2d> uvs;
  std::vector<std::string> texture_uris;

  void Warn(const std::string& object, const std::string& what) {
    AddModelWarning(model, model->file + ": object '" + object + "': " + what);
  }

  // Descends `depth` array levels of boundaries (and the parallel semantics
  // and texture values) down to surfaces ([ring][vertex]).
  void Descend(const json& boundaries, const json* semantics,
               const std::map<std::string, const json*>& tex, int depth, const std::string& obj_id,
               const std::string& building_id, const json& sem_surfaces, int geom_index, int lod,
               int* surface_counter) {
    if (depth > 0) {
      if (!boundaries.is_array()) {
        Warn(obj_id, "geometry " + std::to_string(geom_index) + ": boundaries " +
                         Brief(boundaries) + " are not an array; skipped");
        return;
      }
      for (size_t i = 0; i < boundaries.size(); ++i) {
        const json* sem = semantics && semantics->is_array() && i < semantics->size()
                              ? &(*semantics)[i]
                              : nullptr;
        std::map<std::string, const json*> sub;
        for (const auto& [theme, v] : tex) {
          sub[theme] = v && v->is_array() && i < v->size() ? &(*v)[i] : nullptr;
        }
        Descend(boundaries[i], sem, sub, depth - 1, obj_id, building_id, sem_surfaces, geom_index,
                lod, surface_counter);
      }
      return;
    }
    Surface s;
    s.id = obj_id + "_g" + std::to_string(geom_index) + "_s" + std::to_string((*surface_counter)++);
    s.building_id = building_id;
    s.lod = lod;
    try {
      SetSemantics(semantics, sem_surfaces, obj_id, &s);
      ReadRings(boundaries, &s);
      for (const auto& [theme, v] : tex) AddTexture(theme, v, obj_id, &s);
    } catch (const LocalProblem& e) {
      Warn(obj_id, "surface " + s.id + " skipped: " + e.what());
      return;
    }
    model->surfaces.push_back(std::move(s));
  }

  void SetSemantics(const json* semantics, const json& sem_surfaces, const std::string& obj_id,
                    Surface* s) {
    if (!semantics || semantics->is_null()) return;
    size_t k = 0;
    if (!IndexIn(*semantics, sem_surfaces.is_array() ? sem_surfaces.size() : 0, &k)) {
      Warn(obj_id, "surface " + s->id + ": semantic index " + Brief(*semantics) + " out of range");
      return;
    }
    const json& so = sem_surfaces[k];
    if (const json* type = Member(so, "type"); type && type->is_string()) {
      s->type = SemanticType(type->get<std::string>());
    }
    if (const json* id = Member(so, "id"); id && id->is_string()) {
      s->surface_id = id->get<std::string>();
    }
  }

  void ReadRings(const json& boundaries, Surface* s) {
    if (!boundaries.is_array() || boundaries.empty()) {
      throw LocalProblem("boundaries " + Brief(boundaries) + " are not a list of rings");
    }
    for (const json& ring : boundaries) {
      if (!ring.is_array()) throw LocalProblem("ring " + Brief(ring) + " is not an array");
      std::vector<Eigen::Vector3d> r;
      r.reserve(ring.size());
      for (const json& vi : ring) {
        size_t i = 0;
        if (!IndexIn(vi, vertices.size(), &i)) {
          throw LocalProblem("vertex index " + Brief(vi) + " out of range (" +
                             std::to_string(vertices.size()) + " vertices)");
        }
        r.push_back(vertices[i]);
      }
      s->rings.push_back(std::move(r));
    }
  }

  // The theme's texture of the surface from its per-ring values
  // ([texture index, uv index per vertex] or [null]); none when no ring has
  // one.
  void AddTexture(const std::string& theme, const json* v, const std::string& obj_id, Surface* s) {
    if (v == nullptr || !v->is_array()) return;
    SurfaceTexture t;
    t.theme = theme;
    size_t texture = SIZE_MAX;
    bool any = false;
    for (size_t r = 0; r < s->rings.size(); ++r) {
      std::vector<Eigen::Vector2d> st;
      if (r < v->size() && (*v)[r].is_array() && !(*v)[r].empty() && !(*v)[r][0].is_null()) {
        if (!ReadRingUvs((*v)[r], obj_id, s->id, &texture, &st)) continue;
        any = true;
      }
      t.st.push_back(std::move(st));
    }
    if (!any || texture == SIZE_MAX) return;
    t.image_uri = texture_uris[texture];
    if (t.image_uri.empty()) {
      Warn(obj_id, "surface " + s->id + ": texture " + std::to_string(texture) + " has no image");
      return;
    }
    t.image_path = ResolveTexturePath(model->file, t.image_uri);
    s->textures.push_back(std::move(t));
  }

  // One ring's [texture index, uv...]: false (ring dropped) for a texture
  // index out of range; an out-of-range uv index empties *st.
  bool ReadRingUvs(const json& rt, const std::string& obj_id, const std::string& surface_id,
                   size_t* texture, std::vector<Eigen::Vector2d>* st) {
    size_t ti = 0;
    if (!IndexIn(rt[0], texture_uris.size(), &ti)) {
      Warn(obj_id, "surface " + surface_id + ": texture index " + Brief(rt[0]) + " out of range");
      return false;
    }
    if (*texture != SIZE_MAX && ti != *texture) {
      Warn(obj_id, "surface " + surface_id + ": rings use different textures; the first is kept");
    }
    if (*texture == SIZE_MAX) *texture = ti;
    for (size_t i = 1; i < rt.size(); ++i) {
      size_t k = 0;
      if (!IndexIn(rt[i], uvs.size(), &k)) {
        Warn(obj_id,
             "surface " + surface_id + ": texture vertex index " + Brief(rt[i]) + " out of range");
        st->clear();
        break;
      }
      st->push_back(uvs[k]);
    }
    return true;
  }
};

int LodOf(const json& g) {
  const json* l = Member(g, "lod");
  if (l == nullptr) return -1;
  double lod = -1;
  if (l->is_number()) {
    lod = l->get<double>();
  } else if (l->is_string()) {
    try {
      lod = std::stod(l->get<std::string>());
    } catch (const std::exception&) {
      return -1;
    }
  }
  // CityJSON LoDs are 0 to 3 (with decimals: "2.2"); anything else is junk.
  return lod >= 0 && lod < 10 ? static_cast<int>(lod) : -1;
}

// The building is the top of the parents chain (BuildingPart -> Building).
std::string BuildingOf(const json& objects, const std::string& id) {
  std::string building = id;
  for (int guard = 0; guard < 16; ++guard) {
    const json* o = Member(objects, building.c_str());
    const json* parents = o ? Member(*o, "parents") : nullptr;
    if (!parents || !parents->is_array() || parents->empty() || !(*parents)[0].is_string()) break;
    building = (*parents)[0].get<std::string>();
  }
  return building;
}

// Array levels above the surfaces ([ring][vertex]); -1 for geometry types
// without surfaces.
int SurfaceDepth(const std::string& type) {
  if (type == "MultiSurface" || type == "CompositeSurface") return 1;
  if (type == "Solid") return 2;
  if (type == "MultiSolid" || type == "CompositeSolid") return 3;
  return -1;
}

// Three finite numbers of transform.<key>.
Eigen::Vector3d TransformVector(const std::string& path, const json& transform, const char* key) {
  const json* v = Member(transform, key);
  if (!v || !v->is_array() || v->size() != 3) {
    ThrowError(path + ": \"transform\": \"" + key + "\" must be [x, y, z]");
  }
  Eigen::Vector3d out;
  for (int k = 0; k < 3; ++k) {
    if (!(*v)[k].is_number()) {
      ThrowError(path + ": \"transform\": \"" + key + "\" must hold 3 numbers, found " + Brief(*v));
    }
    out[k] = (*v)[k].get<double>();
  }
  return out;
}

// Format, CRS and the vertices (decoded with the transform).
void ReadHeaderAndVertices(const std::string& path, const json& doc, CityModel* model,
                           Reader* reader) {
  const json* type = Member(doc, "type");
  if (!type || *type != "CityJSON") {
    ThrowError(path + ": not a CityJSON file (no \"type\": \"CityJSON\")");
  }
  const json* version_value = Member(doc, "version");
  const std::string version =
      version_value && version_value->is_string() ? version_value->get<std::string>() : "";
  if (version.empty() || !(version[0] == '1' || version[0] == '2')) {
    ThrowError(path + ": unsupported CityJSON version '" + version + "' (1.0 to 2.0 are read)");
  }
  model->format = "CityJSON " + version;
  const json* metadata = Member(doc, "metadata");
  if (const json* srs = metadata ? Member(*metadata, "referenceSystem") : nullptr) {
    if (srs->is_string()) {
      model->srs_name = srs->get<std::string>();
    } else {
      AddModelWarning(model, path + ": metadata.referenceSystem is not a string; ignored");
    }
  }
  ResolveModelCrs(path, "metadata.referenceSystem", model);
  Eigen::Vector3d scale(1, 1, 1), translate(0, 0, 0);
  if (const json* transform = Member(doc, "transform")) {
    scale = TransformVector(path, *transform, "scale");
    translate = TransformVector(path, *transform, "translate");
    if (!(scale.cwiseAbs().minCoeff() > 0)) {
      ThrowError(path + ": \"transform\": every \"scale\" must be non-zero");
    }
  } else if (version[0] != '1' || version == "1.1") {
    ThrowError(path + ": CityJSON " + version + " requires \"transform\"");
  }
  const json* vertices = Member(doc, "vertices");
  if (!vertices || !vertices->is_array()) ThrowError(path + ": \"vertices\" must be an array");
  reader->vertices.reserve(vertices->size());
  for (size_t i = 0; i < vertices->size(); ++i) {
    const json& v = (*vertices)[i];
    Eigen::Vector3d x;
    bool ok = v.is_array() && v.size() == 3;
    for (int k = 0; ok && k < 3; ++k) {
      ok = v[k].is_number();
      if (ok) x[k] = v[k].get<double>() * scale[k] + translate[k];
    }
    if (!ok || !x.allFinite()) {
      ThrowError(path + ": vertex " + std::to_string(i) + " " + Brief(v) +
                 (ok ? " is not finite after the transform" : " is not [x, y, z] numbers"));
    }
    reader->vertices.push_back(x);
  }
}

void ReadAppearance(const std::string& path, const json& doc, Reader* reader) {
  const json* app = Member(doc, "appearance");
  if (!app) return;
  if (const json* textures = Member(*app, "textures")) {
    if (!textures->is_array()) ThrowError(path + ": appearance.textures must be an array");
    for (const json& t : *textures) {
      const json* image = Member(t, "image");
      reader->texture_uris.push_back(image && image->is_string() ? image->get<std::string>() : "");
    }
  }
  if (const json* uvs = Member(*app, "vertices-texture")) {
    if (!uvs->is_array()) ThrowError(path + ": appearance.vertices-texture must be an array");
    reader->uvs.reserve(uvs->size());
    for (size_t i = 0; i < uvs->size(); ++i) {
      const json& uv = (*uvs)[i];
      if (!uv.is_array() || uv.size() != 2 || !uv[0].is_number() || !uv[1].is_number()) {
        ThrowError(path + ": appearance.vertices-texture[" + std::to_string(i) + "] " + Brief(uv) +
                   " is not [u, v]");
      }
      reader->uvs.emplace_back(uv[0].get<double>(), uv[1].get<double>());
    }
  }
}

// The surfaces of one geometry object of city object `id`.
void ReadGeometry(const json& g, int geom_index, const std::string& id, const std::string& building,
                  Reader* reader, std::set<std::string>* themes) {
  const json* sem_values = nullptr;
  json sem_surfaces = json::array();
  if (const json* semantics = Member(g, "semantics")) {
    if (const json* surfaces = Member(*semantics, "surfaces"); surfaces && surfaces->is_array()) {
      sem_surfaces = *surfaces;
    }
    sem_values = Member(*semantics, "values");
  }
  std::map<std::string, const json*> tex;
  if (const json* texture = Member(g, "texture"); texture && texture->is_object()) {
    for (auto t = texture->begin(); t != texture->end(); ++t) {
      tex[t.key()] = Member(t.value(), "values");
      themes->insert(t.key());
    }
  }
  const json* boundaries = Member(g, "boundaries");
  if (!boundaries) throw LocalProblem("no \"boundaries\"");
  const json* type = Member(g, "type");
  int counter = 0;
  reader->Descend(*boundaries, sem_values, tex, SurfaceDepth(type->get<std::string>()), id,
                  building, sem_surfaces, geom_index, LodOf(g), &counter);
}

void ReadObjects(const std::string& path, const json& doc, Reader* reader,
                 std::set<std::string>* themes) {
  const json* objects = Member(doc, "CityObjects");
  if (!objects || !objects->is_object()) ThrowError(path + ": \"CityObjects\" must be an object");
  for (auto it = objects->begin(); it != objects->end(); ++it) {
    const std::string id = it.key();
    const json* geometry = Member(it.value(), "geometry");
    if (!geometry) continue;
    if (!geometry->is_array()) {
      reader->Warn(id, "\"geometry\" is not an array; skipped");
      continue;
    }
    const std::string building = BuildingOf(*objects, id);
    for (size_t gi = 0; gi < geometry->size(); ++gi) {
      const json& g = (*geometry)[gi];
      const json* type = Member(g, "type");
      const std::string t = type && type->is_string() ? type->get<std::string>() : "";
      if (SurfaceDepth(t) < 0) {
        if (t != "MultiPoint" && t != "MultiLineString") {
          reader->Warn(id, "geometry type '" + t + "' is not read");
        }
        continue;
      }
      try {
        ReadGeometry(g, static_cast<int>(gi), id, building, reader, themes);
      } catch (const LocalProblem& e) {
        reader->Warn(id, "geometry " + std::to_string(gi) + " skipped: " + e.what());
      }
    }
  }
}

}  // namespace

CityModel ReadCityJson(const std::string& path) {
  if (!FileExists(path)) ThrowError(path + ": CityJSON file not found");
  CheckModelFileSize(path, kMaxCityJsonBytes);
  const json doc = ParseJsonInput(path, ReadFile(path));
  CityModel model;
  model.file = path;
  try {
    Reader reader{&model, {}, {}, {}};
    ReadHeaderAndVertices(path, doc, &model, &reader);
    ReadAppearance(path, doc, &reader);
    std::set<std::string> themes;
    ReadObjects(path, doc, &reader, &themes);
    model.themes.assign(themes.begin(), themes.end());
  } catch (const json::exception& e) {
    // Every access above is type-checked; this is a last line of defence.
    ThrowError(path + ": invalid CityJSON: " + e.what());
  }
  return model;
}

}  // namespace citymatch
