#include "citymatch/citygml/city_model.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>

#include "citymatch/citygml/crs.h"
#include "citymatch/citygml/reader_util.h"
#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/format.h"
#include "citymatch/core/log.h"
#include "citymatch/geometry/polygon.h"

namespace citymatch {

std::string SurfaceTypeName(SurfaceType type) {
  switch (type) {
    case SurfaceType::kWall:
      return "wall";
    case SurfaceType::kRoof:
      return "roof";
    case SurfaceType::kGround:
      return "ground";
    default:
      return "other";
  }
}

std::string ResolveTexturePath(const std::string& model_file, const std::string& uri) {
  std::string p = uri;
  if (p.rfind("file://", 0) == 0) p = p.substr(7);
  std::string decoded;
  for (size_t i = 0; i < p.size(); ++i) {
    if (p[i] == '%' && i + 2 < p.size() && std::isxdigit(static_cast<unsigned char>(p[i + 1])) &&
        std::isxdigit(static_cast<unsigned char>(p[i + 2]))) {
      decoded += static_cast<char>(std::stoi(p.substr(i + 1, 2), nullptr, 16));
      i += 2;
    } else {
      decoded += p[i] == '\\' ? '/' : p[i];
    }
  }
  if (IsAbsolutePath(decoded)) return decoded;
  return JoinPath(DirName(model_file), decoded);
}

bool PathInsideFolder(const std::string& folder, const std::string& path) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::path root = fs::weakly_canonical(fs::absolute(folder.empty() ? "." : folder, ec), ec);
  if (ec) return false;
  const fs::path p = fs::weakly_canonical(fs::absolute(path, ec), ec);
  if (ec) return false;
  // Both are canonical, so a path inside the folder is relative to it
  // without "..".
  const fs::path rel = p.lexically_relative(root);
  return !rel.empty() && rel != "." && *rel.begin() != "..";
}

void CheckModelFileSize(const std::string& path, unsigned long long max_bytes) {
  std::error_code ec;
  const auto size = std::filesystem::file_size(path, ec);
  if (!ec && size > max_bytes) {
    ThrowError(path + ": " + std::to_string(size >> 20) + " MiB, larger than the " +
               std::to_string(max_bytes >> 20) + " MiB this reader accepts; split the model");
  }
}

void AddModelWarning(CityModel* model, const std::string& warning) {
  model->warnings.push_back(warning);
  LogWarning(warning);
}

void ResolveModelCrs(const std::string& path, const std::string& srs_key, CityModel* model) {
  model->crs = NormalizeCrsName(model->srs_name);
  if (model->crs.empty()) {
    AddModelWarning(model, path + ": no " + srs_key + "; coordinates are used as they are");
  } else if (!IsKnownCrs(model->crs)) {
    AddModelWarning(model, path + ": CRS '" + model->srs_name + "' is not known to PROJ");
  }
}

CityModel ReadCityModel(const std::string& path) {
  auto ends_with = [&](const std::string& suffix) {
    return path.size() >= suffix.size() &&
           path.compare(path.size() - suffix.size(), suffix.size(), suffix) == 0;
  };
  if (ends_with(".json") || ends_with(".cityjson") || ends_with(".JSON")) return ReadCityJson(path);
  if (ends_with(".gml") || ends_with(".xml") || ends_with(".GML")) return ReadCityGml(path);
  if (!FileExists(path)) ThrowError(path + ": city model file not found");
  CheckModelFileSize(path, kMaxCityGmlBytes);
  const std::string text = ReadFile(path);
  for (char c : text) {
    if (std::isspace(static_cast<unsigned char>(c))) continue;
    return c == '{' ? ReadCityJson(path) : ReadCityGml(path);
  }
  ThrowError(path + ": empty city model file");
}

// ---------------------------------------------------------------------------
// Writers.

namespace {

std::string Num(double v) { return FormatRoundTrip(v); }

std::string XmlEscape(const std::string& s) {
  std::string o;
  for (char c : s) {
    switch (c) {
      case '&':
        o += "&amp;";
        break;
      case '<':
        o += "&lt;";
        break;
      case '>':
        o += "&gt;";
        break;
      case '"':
        o += "&quot;";
        break;
      default:
        o += c;
    }
  }
  return o;
}

std::string ThematicElement(SurfaceType t) {
  switch (t) {
    case SurfaceType::kWall:
      return "bldg:WallSurface";
    case SurfaceType::kRoof:
      return "bldg:RoofSurface";
    case SurfaceType::kGround:
      return "bldg:GroundSurface";
    default:
      return "bldg:ClosureSurface";
  }
}

std::string CityJsonSemanticType(SurfaceType t) {
  switch (t) {
    case SurfaceType::kWall:
      return "WallSurface";
    case SurfaceType::kRoof:
      return "RoofSurface";
    case SurfaceType::kGround:
      return "GroundSurface";
    default:
      return "ClosureSurface";
  }
}

std::string RingId(const Surface& s, size_t r) {
  if (r < s.ring_ids.size() && !s.ring_ids[r].empty()) return s.ring_ids[r];
  return s.id + "_ring" + std::to_string(r);
}

std::string SrsUrl(const std::string& crs) {
  if (crs.rfind("EPSG:", 0) == 0 && crs.find('+') == std::string::npos) {
    return "https://www.opengis.net/def/crs/EPSG/0/" + crs.substr(5);
  }
  return crs;
}

}  // namespace

namespace {

// Envelope of all vertices: libcitygml reads the model's srsName from it.
void AppendEnvelope(const CityModel& model, const std::string& srs, std::ostringstream& o) {
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(INFINITY), hi = -lo;
  for (const Surface& s : model.surfaces) {
    for (const auto& ring : s.rings) {
      for (const Eigen::Vector3d& x : ring) {
        lo = lo.cwiseMin(x);
        hi = hi.cwiseMax(x);
      }
    }
  }
  if (model.surfaces.empty()) return;
  o << "<gml:boundedBy><gml:Envelope" << (srs.empty() ? "" : " srsName=\"" + XmlEscape(srs) + "\"")
    << " srsDimension=\"3\"><gml:lowerCorner>" << Num(lo.x()) << " " << Num(lo.y()) << " "
    << Num(lo.z()) << "</gml:lowerCorner><gml:upperCorner>" << Num(hi.x()) << " " << Num(hi.y())
    << " " << Num(hi.z()) << "</gml:upperCorner></gml:Envelope></gml:boundedBy>\n";
}

// Building ids in first-appearance order, and each building's surfaces.
std::vector<std::string> GroupByBuilding(
    const CityModel& model, std::map<std::string, std::vector<const Surface*>>* by_building) {
  std::vector<std::string> buildings;
  for (const Surface& s : model.surfaces) {
    if (!by_building->count(s.building_id)) buildings.push_back(s.building_id);
    (*by_building)[s.building_id].push_back(&s);
  }
  return buildings;
}

// One thematic surface (bldg:boundedBy) holding the polygon.
void AppendGmlSurface(const Surface& s, std::ostringstream& o) {
  const std::string elem = ThematicElement(s.type);
  const std::string sid = s.surface_id.empty() ? s.id + "_surface" : s.surface_id;
  o << "<bldg:boundedBy><" << elem << " gml:id=\"" << XmlEscape(sid) << "\">"
    << "<bldg:lod" << (s.lod >= 0 ? s.lod : 2) << "MultiSurface><gml:MultiSurface>"
    << "<gml:surfaceMember><gml:Polygon gml:id=\"" << XmlEscape(s.id) << "\">\n";
  for (size_t r = 0; r < s.rings.size(); ++r) {
    const char* side = r == 0 ? "gml:exterior" : "gml:interior";
    o << "<" << side << "><gml:LinearRing gml:id=\"" << XmlEscape(RingId(s, r))
      << "\"><gml:posList srsDimension=\"3\">";
    const auto ring = ClosedRing(s.rings[r]);
    for (size_t i = 0; i < ring.size(); ++i) {
      o << (i ? " " : "") << Num(ring[i].x()) << " " << Num(ring[i].y()) << " " << Num(ring[i].z());
    }
    o << "</gml:posList></gml:LinearRing></" << side << ">\n";
  }
  o << "</gml:Polygon></gml:surfaceMember></gml:MultiSurface></bldg:lod" << (s.lod >= 0 ? s.lod : 2)
    << "MultiSurface></" << elem << "></bldg:boundedBy>\n";
}

// The texture coordinates of one target polygon, ring by ring.
void AppendGmlTarget(const Surface& s, const SurfaceTexture& tex, std::ostringstream& o) {
  o << "<app:target uri=\"#" << XmlEscape(s.id) << "\"><app:TexCoordList>\n";
  for (size_t r = 0; r < s.rings.size() && r < tex.st.size(); ++r) {
    std::vector<Eigen::Vector2d> st = tex.st[r];
    // Close st with the ring.
    if (!IsClosedRing(s.rings[r]) && !st.empty()) st.push_back(st.front());
    o << "<app:textureCoordinates ring=\"#" << XmlEscape(RingId(s, r)) << "\">";
    for (size_t i = 0; i < st.size(); ++i) {
      o << (i ? " " : "") << Num(st[i].x()) << " " << Num(st[i].y());
    }
    o << "</app:textureCoordinates>\n";
  }
  o << "</app:TexCoordList></app:target>\n";
}

// One Appearance per theme, one ParameterizedTexture per image (an atlas
// is one texture with many targets, as producers write it).
void AppendGmlAppearances(const CityModel& model, std::ostringstream& o) {
  std::map<std::string, std::map<std::string, std::vector<std::pair<const Surface*, size_t>>>>
      by_theme;
  for (const Surface& s : model.surfaces) {
    for (size_t t = 0; t < s.textures.size(); ++t) {
      by_theme[s.textures[t].theme][s.textures[t].image_uri].push_back({&s, t});
    }
  }
  for (const auto& [theme, images] : by_theme) {
    o << "<app:appearanceMember><app:Appearance><app:theme>" << XmlEscape(theme)
      << "</app:theme>\n";
    for (const auto& [uri, targets] : images) {
      o << "<app:surfaceDataMember><app:ParameterizedTexture><app:imageURI>" << XmlEscape(uri)
        << "</app:imageURI>\n";
      for (const auto& [s, t] : targets) AppendGmlTarget(*s, s->textures[t], o);
      o << "</app:ParameterizedTexture></app:surfaceDataMember>\n";
    }
    o << "</app:Appearance></app:appearanceMember>\n";
  }
}

// CityJSON's shared vertex and texture-vertex lists, filled as surfaces are
// written.
class CityJsonLists {
 public:
  CityJsonLists(const std::string& path, double scale, const Eigen::Vector3d& origin)
      : path_(path), scale_(scale), origin_(origin) {}

  // Index of the quantised vertex (one entry per distinct vertex).
  int Vertex(const Eigen::Vector3d& x) {
    std::array<long long, 3> key;
    for (int k = 0; k < 3; ++k) {
      const double q = (x[k] - origin_[k]) / scale_;
      key[k] = std::llround(q);
      if (std::abs(q - key[k]) > 1e-6) {
        ThrowError(path_ + ": vertex coordinate " + Num(x[k]) + " is not a multiple of the scale");
      }
    }
    auto it = vertex_index_.find(key);
    if (it != vertex_index_.end()) return it->second;
    const int i = static_cast<int>(vertices_.size());
    vertices_.push_back({key[0], key[1], key[2]});
    vertex_index_[key] = i;
    return i;
  }
  int Texture(const std::string& uri) {
    auto it = texture_index_.find(uri);
    if (it != texture_index_.end()) return it->second;
    std::string ext = uri.substr(uri.find_last_of('.') + 1);
    for (char& c : ext) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
    const int i = static_cast<int>(textures_.size());
    textures_.push_back({{"type", ext == "JPEG" ? "JPG" : ext}, {"image", uri}});
    texture_index_[uri] = i;
    return i;
  }
  size_t Uv(const Eigen::Vector2d& st) {
    uvs_.push_back({st.x(), st.y()});
    return uvs_.size() - 1;
  }
  const nlohmann::json& vertices() const { return vertices_; }
  const nlohmann::json& textures() const { return textures_; }
  const nlohmann::json& uvs() const { return uvs_; }

 private:
  const std::string& path_;
  const double scale_;
  const Eigen::Vector3d origin_;
  nlohmann::json vertices_ = nlohmann::json::array();
  std::map<std::array<long long, 3>, int> vertex_index_;
  nlohmann::json textures_ = nlohmann::json::array();
  std::map<std::string, int> texture_index_;
  nlohmann::json uvs_ = nlohmann::json::array();
};

std::vector<std::string> ThemesInOrder(const CityModel& model) {
  std::vector<std::string> themes;
  for (const Surface& s : model.surfaces) {
    for (const SurfaceTexture& t : s.textures) {
      if (std::find(themes.begin(), themes.end(), t.theme) == themes.end()) {
        themes.push_back(t.theme);
      }
    }
  }
  return themes;
}

// The texture values of one surface for one theme: per ring [texture, uv...]
// or [null]. Rings are written open, so the closing st is dropped too.
nlohmann::json SurfaceTextureValues(const Surface& s, const std::string& theme,
                                    CityJsonLists* lists) {
  using nlohmann::json;
  const SurfaceTexture* tex = nullptr;
  for (const SurfaceTexture& t : s.textures) {
    if (t.theme == theme) tex = &t;
  }
  json rings_tex = json::array();
  for (size_t r = 0; r < s.rings.size(); ++r) {
    if (tex == nullptr || r >= tex->st.size() || tex->st[r].empty()) {
      rings_tex.push_back(json::array({nullptr}));
      continue;
    }
    json rt = json::array({lists->Texture(tex->image_uri)});
    const size_t n = IsClosedRing(s.rings[r]) ? s.rings[r].size() - 1 : s.rings[r].size();
    for (size_t i = 0; i < n && i < tex->st[r].size(); ++i) rt.push_back(lists->Uv(tex->st[r][i]));
    rings_tex.push_back(rt);
  }
  return rings_tex;
}

// One Building object: a MultiSurface with semantics and per-theme textures.
nlohmann::json CityJsonBuilding(const std::vector<const Surface*>& surfaces,
                                const std::vector<std::string>& themes, CityJsonLists* lists) {
  using nlohmann::json;
  json boundaries = json::array(), sem_surfaces = json::array(), sem_values = json::array();
  std::map<std::string, json> tex_values;
  for (const std::string& th : themes) tex_values[th] = json::array();
  int lod = 2;
  for (const Surface* s : surfaces) {
    if (s->lod >= 0) lod = s->lod;
    json surface = json::array();
    for (const auto& ring : s->rings) {
      json r = json::array();
      const size_t n = IsClosedRing(ring) ? ring.size() - 1 : ring.size();
      for (size_t i = 0; i < n; ++i) r.push_back(lists->Vertex(ring[i]));
      surface.push_back(r);
    }
    boundaries.push_back(surface);
    json sem = {{"type", CityJsonSemanticType(s->type)}};
    if (!s->surface_id.empty()) sem["id"] = s->surface_id;
    sem_values.push_back(sem_surfaces.size());
    sem_surfaces.push_back(sem);
    for (const std::string& th : themes) {
      tex_values[th].push_back(SurfaceTextureValues(*s, th, lists));
    }
  }
  json geom = {{"type", "MultiSurface"},
               {"lod", std::to_string(lod)},
               {"boundaries", boundaries},
               {"semantics", {{"surfaces", sem_surfaces}, {"values", sem_values}}}};
  for (const std::string& th : themes) geom["texture"][th]["values"] = tex_values[th];
  return {{"type", "Building"}, {"geometry", json::array({geom})}};
}

}  // namespace

void WriteCityGml(const CityModel& model, const std::string& path) {
  std::ostringstream o;
  o << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
    << "<core:CityModel xmlns:core=\"http://www.opengis.net/citygml/2.0\" "
       "xmlns:bldg=\"http://www.opengis.net/citygml/building/2.0\" "
       "xmlns:app=\"http://www.opengis.net/citygml/appearance/2.0\" "
       "xmlns:gml=\"http://www.opengis.net/gml\" "
       "xmlns:xlink=\"http://www.w3.org/1999/xlink\">\n";
  AppendEnvelope(model, model.srs_name.empty() ? model.crs : model.srs_name, o);
  // Buildings in first-appearance order; surfaces grouped by thematic id.
  std::map<std::string, std::vector<const Surface*>> by_building;
  for (const std::string& b : GroupByBuilding(model, &by_building)) {
    o << "<core:cityObjectMember>\n<bldg:Building gml:id=\"" << XmlEscape(b) << "\">\n";
    for (const Surface* s : by_building[b]) AppendGmlSurface(*s, o);
    o << "</bldg:Building>\n</core:cityObjectMember>\n";
  }
  AppendGmlAppearances(model, o);
  o << "</core:CityModel>\n";
  WriteFileAtomic(path, o.str());
}

void WriteCityJson(const CityModel& model, const std::string& path, double scale,
                   const Eigen::Vector3d& origin) {
  using nlohmann::json;
  json doc;
  doc["type"] = "CityJSON";
  doc["version"] = "2.0";
  doc["transform"] = {{"scale", {scale, scale, scale}},
                      {"translate", {origin.x(), origin.y(), origin.z()}}};
  if (!model.crs.empty()) doc["metadata"]["referenceSystem"] = SrsUrl(model.crs);
  CityJsonLists lists(path, scale, origin);
  const std::vector<std::string> themes = ThemesInOrder(model);
  json objects = json::object();
  std::map<std::string, std::vector<const Surface*>> by_building;
  for (const std::string& b : GroupByBuilding(model, &by_building)) {
    objects[b] = CityJsonBuilding(by_building[b], themes, &lists);
  }
  doc["CityObjects"] = objects;
  doc["vertices"] = lists.vertices();
  if (!lists.textures().empty()) {
    doc["appearance"]["textures"] = lists.textures();
    doc["appearance"]["vertices-texture"] = lists.uvs();
  }
  WriteFileAtomic(path, doc.dump() + "\n");
}

std::string PolygonSurfaces::PolygonId(const std::string& gml_id, const std::string& building_id,
                                       const std::string& surface_id, int counter) {
  if (!gml_id.empty()) return gml_id;
  return (surface_id.empty() ? building_id : surface_id) + "_" + std::to_string(counter);
}

bool PolygonSurfaces::Repeat(const std::string& id, const std::string& surface_id, SurfaceType type,
                             bool thematic) {
  const auto found = index_.find(id);
  if (found == index_.end()) return false;
  Surface& s = model_->surfaces[found->second];
  if (thematic && s.surface_id.empty()) {
    s.type = type;
    s.surface_id = surface_id;
  }
  return true;
}

Surface PolygonSurfaces::Start(const std::string& id, const std::string& building_id,
                               const std::string& surface_id, SurfaceType type, int lod) {
  Surface s;
  s.id = id;
  s.surface_id = surface_id;
  s.building_id = building_id;
  s.type = type;
  s.lod = lod;
  return s;
}

void PolygonSurfaces::Add(Surface s) {
  index_[s.id] = model_->surfaces.size();
  model_->surfaces.push_back(std::move(s));
}

bool HasTheme(const Surface& s, const std::string& theme) {
  for (const SurfaceTexture& t : s.textures) {
    if (t.theme == theme) return true;
  }
  return false;
}

}  // namespace citymatch
