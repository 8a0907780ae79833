// CityJSON 1.0 - 2.0 with nlohmann-json. Vertices are decoded with the
// optional (1.0) or mandatory (1.1+) `transform` in double precision.
// Texture values nest like the boundaries without the vertex level; each
// ring's list is [texture index, uv index per vertex] or [null].

#include <map>
#include <nlohmann/json.hpp>
#include <set>

#include "citymatch/citygml/city_model.h"
#include "citymatch/citygml/reader_util.h"
#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"

namespace citymatch {

namespace {

using nlohmann::json;

SurfaceType SemanticType(const std::string& t) {
  if (t == "WallSurface") return SurfaceType::kWall;
  if (t == "RoofSurface") return SurfaceType::kRoof;
  if (t == "GroundSurface") return SurfaceType::kGround;
  return SurfaceType::kOther;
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
    if (!boundaries.is_array()) {
      ThrowError(model->file + ": object '" + obj_id + "': boundaries are not arrays");
    }
    if (depth > 0) {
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
    SetSemantics(semantics, sem_surfaces, obj_id, &s);
    ReadRings(boundaries, obj_id, &s);
    for (const auto& [theme, v] : tex) AddTexture(theme, v, obj_id, &s);
    model->surfaces.push_back(std::move(s));
  }

  void SetSemantics(const json* semantics, const json& sem_surfaces, const std::string& obj_id,
                    Surface* s) {
    if (!semantics || !semantics->is_number_integer()) return;
    const int k = semantics->get<int>();
    if (k >= 0 && static_cast<size_t>(k) < sem_surfaces.size()) {
      const json& so = sem_surfaces[k];
      s->type = SemanticType(so.value("type", ""));
      if (so.contains("id") && so["id"].is_string()) s->surface_id = so["id"].get<std::string>();
    } else {
      Warn(obj_id, "surface " + s->id + ": semantic index " + std::to_string(k) + " out of range");
    }
  }

  void ReadRings(const json& boundaries, const std::string& obj_id, Surface* s) {
    for (const json& ring : boundaries) {
      std::vector<Eigen::Vector3d> r;
      if (!ring.is_array()) {
        ThrowError(model->file + ": object '" + obj_id + "': a ring is not an array");
      }
      for (const json& vi : ring) {
        if (!vi.is_number_integer() || vi.get<long long>() < 0 ||
            vi.get<size_t>() >= vertices.size()) {
          ThrowError(model->file + ": object '" + obj_id + "': surface " + s->id +
                     ": vertex index out of range");
        }
        r.push_back(vertices[vi.get<size_t>()]);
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
    int texture = -1;
    bool any = false;
    for (size_t r = 0; r < s->rings.size(); ++r) {
      std::vector<Eigen::Vector2d> st;
      if (r < v->size() && (*v)[r].is_array() && !(*v)[r].empty() &&
          (*v)[r][0].is_number_integer()) {
        if (!ReadRingUvs((*v)[r], obj_id, s->id, &texture, &st)) continue;
        any = true;
      }
      t.st.push_back(std::move(st));
    }
    if (!any || texture < 0) return;
    t.image_uri = texture_uris[texture];
    t.image_path = ResolveTexturePath(model->file, t.image_uri);
    s->textures.push_back(std::move(t));
  }

  // One ring's [texture index, uv...]: false (ring dropped) for a texture
  // index out of range; an out-of-range uv index empties *st.
  bool ReadRingUvs(const json& rt, const std::string& obj_id, const std::string& surface_id,
                   int* texture, std::vector<Eigen::Vector2d>* st) {
    const int ti = rt[0].get<int>();
    if (ti < 0 || static_cast<size_t>(ti) >= texture_uris.size()) {
      Warn(obj_id,
           "surface " + surface_id + ": texture index " + std::to_string(ti) + " out of range");
      return false;
    }
    if (*texture >= 0 && ti != *texture) {
      Warn(obj_id, "surface " + surface_id + ": rings use different textures; the first is kept");
    }
    if (*texture < 0) *texture = ti;
    for (size_t i = 1; i < rt.size(); ++i) {
      if (!rt[i].is_number_integer() || rt[i].get<long long>() < 0 ||
          rt[i].get<size_t>() >= uvs.size()) {
        Warn(obj_id, "surface " + surface_id + ": texture vertex index out of range");
        st->clear();
        break;
      }
      st->push_back(uvs[rt[i].get<size_t>()]);
    }
    return true;
  }
};

int LodOf(const json& g) {
  if (!g.contains("lod")) return -1;
  const json& l = g["lod"];
  try {
    if (l.is_number()) return static_cast<int>(l.get<double>());
    if (l.is_string()) return static_cast<int>(std::stod(l.get<std::string>()));
  } catch (...) {
  }
  return -1;
}

// The building is the top of the parents chain (BuildingPart -> Building).
std::string BuildingOf(const json& objects, const std::string& id, const json& obj) {
  std::string building = id;
  for (int guard = 0; guard < 16; ++guard) {
    const json& o = objects.contains(building) ? objects[building] : obj;
    if (!o.contains("parents") || !o["parents"].is_array() || o["parents"].empty()) break;
    building = o["parents"][0].get<std::string>();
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

// Format, CRS and the vertices (decoded with the transform).
void ReadHeaderAndVertices(const std::string& path, const json& doc, CityModel* model,
                           Reader* reader) {
  if (!doc.is_object() || doc.value("type", "") != "CityJSON") {
    ThrowError(path + ": not a CityJSON file (no \"type\": \"CityJSON\")");
  }
  const std::string version = doc.value("version", "");
  if (version.empty() || !(version[0] == '1' || version[0] == '2')) {
    ThrowError(path + ": unsupported CityJSON version '" + version + "' (1.0 to 2.0 are read)");
  }
  model->format = "CityJSON " + version;
  if (doc.contains("metadata") && doc["metadata"].contains("referenceSystem")) {
    model->srs_name = doc["metadata"]["referenceSystem"].get<std::string>();
  }
  ResolveModelCrs(path, "metadata.referenceSystem", model);
  Eigen::Vector3d scale(1, 1, 1), translate(0, 0, 0);
  if (doc.contains("transform")) {
    // at(): a const operator[] on a missing key or index is undefined.
    for (int k = 0; k < 3; ++k) {
      scale[k] = doc["transform"].at("scale").at(k).get<double>();
      translate[k] = doc["transform"].at("translate").at(k).get<double>();
    }
  } else if (version[0] != '1' || version == "1.1") {
    ThrowError(path + ": CityJSON " + version + " requires \"transform\"");
  }
  for (const json& v : doc.at("vertices")) {
    if (!v.is_array() || v.size() != 3) ThrowError(path + ": a vertex is not [x, y, z]");
    Eigen::Vector3d x;
    for (int k = 0; k < 3; ++k) x[k] = v[k].get<double>() * scale[k] + translate[k];
    reader->vertices.push_back(x);
  }
}

void ReadAppearance(const json& doc, Reader* reader) {
  if (!doc.contains("appearance")) return;
  const json& app = doc["appearance"];
  if (app.contains("textures")) {
    for (const json& t : app["textures"]) reader->texture_uris.push_back(t.value("image", ""));
  }
  if (app.contains("vertices-texture")) {
    for (const json& uv : app["vertices-texture"]) {
      reader->uvs.emplace_back(uv.at(0).get<double>(), uv.at(1).get<double>());
    }
  }
}

// The surfaces of one geometry object of city object `id`.
void ReadGeometry(const json& g, int geom_index, const std::string& id, const std::string& building,
                  Reader* reader, std::set<std::string>* themes) {
  const json* sem_values = nullptr;
  json sem_surfaces = json::array();
  if (g.contains("semantics")) {
    sem_surfaces = g["semantics"].value("surfaces", json::array());
    if (g["semantics"].contains("values")) sem_values = &g["semantics"]["values"];
  }
  std::map<std::string, const json*> tex;
  if (g.contains("texture")) {
    for (auto t = g["texture"].begin(); t != g["texture"].end(); ++t) {
      tex[t.key()] = t.value().contains("values") ? &t.value()["values"] : nullptr;
      themes->insert(t.key());
    }
  }
  int counter = 0;
  reader->Descend(g.at("boundaries"), sem_values, tex, SurfaceDepth(g.value("type", "")), id,
                  building, sem_surfaces, geom_index, LodOf(g), &counter);
}

void ReadObjects(const json& doc, Reader* reader, std::set<std::string>* themes) {
  const json& objects = doc.at("CityObjects");
  for (auto it = objects.begin(); it != objects.end(); ++it) {
    const std::string id = it.key();
    const json& obj = it.value();
    const std::string building = BuildingOf(objects, id, obj);
    if (!obj.contains("geometry")) continue;
    int geom_index = 0;
    for (const json& g : obj["geometry"]) {
      const std::string type = g.value("type", "");
      if (SurfaceDepth(type) < 0) {
        if (type != "MultiPoint" && type != "MultiLineString") {
          reader->Warn(id, "geometry type '" + type + "' is not read");
        }
      } else {
        ReadGeometry(g, geom_index, id, building, reader, themes);
      }
      ++geom_index;
    }
  }
}

}  // namespace

CityModel ReadCityJson(const std::string& path) {
  if (!FileExists(path)) ThrowError(path + ": CityJSON file not found");
  json doc;
  try {
    doc = json::parse(ReadFile(path));
  } catch (const json::exception& e) {  // parse_error, or out_of_range for 1e999
    ThrowError(path + ": malformed JSON: " + e.what());
  }
  CityModel model;
  model.file = path;
  try {
    Reader reader{&model, {}, {}, {}};
    ReadHeaderAndVertices(path, doc, &model, &reader);
    ReadAppearance(doc, &reader);
    std::set<std::string> themes;
    ReadObjects(doc, &reader, &themes);
    model.themes.assign(themes.begin(), themes.end());
  } catch (const json::exception& e) {
    ThrowError(path + ": invalid CityJSON: " + e.what());
  }
  return model;
}

}  // namespace citymatch
