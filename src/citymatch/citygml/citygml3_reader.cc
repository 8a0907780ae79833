// CityGML 3.0 (OGC 21-006r2, GML 3.2 encoding) through Xerces-C directly:
// libcitygml reads 1.0/2.0 only. The result is the CityModel the 1.0/2.0
// reader gives for the same content, so extraction does not know which
// version it read:
//
// - city objects are the elements of a CityGML 3.0 module below
//   core:cityObjectMember and their nested object properties (core:boundary,
//   bldg:buildingPart, ...); the thematic surfaces (con:WallSurface,
//   con:RoofSurface, con:GroundSurface, core:ClosureSurface, ...) are read
//   first, so a polygon a solid references again keeps its surface's type;
// - geometry comes from the lod<N>... properties (core:lod2MultiSurface,
//   core:lod1Solid, ...): every gml:Polygon below them, and xlink:href
//   references to polygons (or to geometries holding polygons) of the file;
// - textures come from app:Appearance (below core:appearanceMember or
//   core:appearance): app:surfaceData/app:ParameterizedTexture with
//   app:imageURI and app:textureParameterization/app:TextureAssociation,
//   whose app:target names the polygon and whose app:TexCoordList pairs
//   the k-th app:textureCoordinates with the k-th app:ring;
// - (s, t) are rounded to float as libcitygml stores them, so that a model
//   gives the same numbers in either encoding.
#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <map>
#include <regex>
#include <set>

#include "citymatch/citygml/city_model.h"
#include "citymatch/citygml/reader_util.h"
#include "citymatch/citygml/xml_tree.h"
#include "citymatch/core/error.h"
#include "citymatch/core/log.h"

namespace citymatch {
namespace {

const std::string kGml = "http://www.opengis.net/gml/3.2";
const std::string kXlink = "http://www.w3.org/1999/xlink";
const std::string kCore = "http://www.opengis.net/citygml/3.0";
const std::string kApp = "http://www.opengis.net/citygml/appearance/3.0";

bool IsCityGml3(const std::string& ns) {
  const std::string base = "http://www.opengis.net/citygml/";
  return ns.rfind(base, 0) == 0 && ns.size() >= base.size() + 3 &&
         ns.compare(ns.size() - 3, 3, "3.0") == 0;
}

// The thematic surfaces of 2.0's list, wherever 3.0 put them (construction,
// building or core module).
bool IsThematicSurface(const std::string& local) {
  static const std::set<std::string> kNames = {
      "WallSurface",    "RoofSurface",         "GroundSurface",
      "ClosureSurface", "FloorSurface",        "InteriorWallSurface",
      "CeilingSurface", "OuterCeilingSurface", "OuterFloorSurface"};
  return kNames.count(local) > 0;
}

SurfaceType TypeOf(const std::string& local) {
  if (local == "WallSurface") return SurfaceType::kWall;
  if (local == "RoofSurface") return SurfaceType::kRoof;
  if (local == "GroundSurface") return SurfaceType::kGround;
  return SurfaceType::kOther;
}

// "lod2MultiSurface" -> 2; -1 for other names.
int LodOf(const std::string& local) {
  if (local.size() < 5 || local.compare(0, 3, "lod") != 0 || local[3] < '0' || local[3] > '4' ||
      local.find("Implicit") != std::string::npos || local.find("Point") != std::string::npos) {
    return -1;
  }
  return local[3] - '0';
}

std::string WithoutHash(const std::string& uri) {
  const std::string t = TrimXml(uri);
  return !t.empty() && t[0] == '#' ? t.substr(1) : t;
}

const std::string* GmlId(const XmlElement& e) { return e.Attribute(kGml, "id"); }

// Whitespace-separated numbers; false at the first token that is not one.
template <typename T>
bool ParseNumbers(const std::string& text, std::vector<T>* out, std::string* bad) {
  const char* p = text.data();
  const char* end = p + text.size();
  while (true) {
    while (p < end && (*p == ' ' || *p == '\t' || *p == '\r' || *p == '\n')) ++p;
    if (p == end) return true;
    const char* tok = p;
    while (p < end && !(*p == ' ' || *p == '\t' || *p == '\r' || *p == '\n')) ++p;
    T v{};
    // from_chars takes no leading '+', which xs:double allows.
    const char* start = (p - tok > 1 && *tok == '+') ? tok + 1 : tok;
    const auto r = std::from_chars(start, p, v);
    if (r.ec != std::errc() || r.ptr != p || !std::isfinite(v)) {
      *bad = std::string(tok, std::min<size_t>(p - tok, 40));
      return false;
    }
    out->push_back(v);
  }
}

struct Geometry {
  int lod = -1;
  std::vector<const XmlElement*> polygons;
};

struct CityObject {
  std::string id;
  std::string local;
  std::vector<Geometry> geometries;
  std::vector<CityObject> children;
};

// One ParameterizedTexture's coordinates for one target polygon.
struct TextureTarget {
  std::string uri;
  std::map<std::string, std::vector<Eigen::Vector2d>> st_by_ring;
};

class Reader {
 public:
  Reader(const std::string& path, CityModel* model)
      : path_(path), model_(model), surfaces_(model) {}

  void Read(const XmlElement& root) {
    Index(root);
    std::vector<CityObject> objects;
    for (const auto& member : root.children) {
      if (!member->Is(kCore, "cityObjectMember")) continue;
      for (const auto& e : member->children) {
        if (!IsCityGml3(e->ns)) continue;
        objects.emplace_back();
        ReadObject(*e, &objects.back());
      }
    }
    ReadAppearances(root);
    for (const CityObject& o : objects) AddObject(o, o.id, true);
    for (const CityObject& o : objects) AddObject(o, o.id, false);
    model_->themes.assign(used_themes_.begin(), used_themes_.end());
    for (const std::string& t : all_themes_) {
      if (!used_themes_.count(t)) model_->themes.push_back(t);
    }
  }

 private:
  void Warn(int line, const std::string& what) {
    AddModelWarning(model_, FormatLocation(path_, line, what));
  }

  // gml:id -> element, for xlink:href (the first of a repeated id).
  void Index(const XmlElement& e) {
    ++elements_;
    if (const std::string* id = GmlId(e)) by_id_.emplace(*id, &e);
    for (const auto& c : e.children) Index(*c);
  }

  void ReadObject(const XmlElement& e, CityObject* o) {
    if (const std::string* id = GmlId(e)) o->id = *id;
    o->local = e.local;
    for (const auto& prop : e.children) {
      if (!IsCityGml3(prop->ns) || prop->local == "appearance") continue;
      const int lod = LodOf(prop->local);
      if (lod >= 0) {
        Geometry g;
        g.lod = lod;
        std::set<const XmlElement*> expanded;
        CollectElement(*prop, &g.polygons, &expanded);  // the property may be a reference
        if (!g.polygons.empty()) o->geometries.push_back(std::move(g));
        continue;
      }
      // Object properties hold city objects (an xlink:href one is a
      // reference to an object read where it stands).
      for (const auto& child : prop->children) {
        if (!IsCityGml3(child->ns) || child->local.empty() || !std::isupper(child->local[0])) {
          continue;
        }
        o->children.emplace_back();
        ReadObject(*child, &o->children.back());
      }
    }
  }

  // gml:Polygon elements below `e` in document order, following
  // xlink:href="#id" to polygons and geometries of this file. A geometry
  // reached twice within one property is expanded once (no cycles, no
  // exponential fan-out), and the references of the whole file are bounded
  // by its element count.
  void CollectPolygons(const XmlElement& e, std::vector<const XmlElement*>* out,
                       std::set<const XmlElement*>* expanded) {
    for (const auto& c : e.children) CollectElement(*c, out, expanded);
  }

  void CollectElement(const XmlElement& c, std::vector<const XmlElement*>* out,
                      std::set<const XmlElement*>* expanded) {
    if (c.Is(kGml, "Polygon")) {
      Push(&c, c, out);
      return;
    }
    const std::string* href = c.Attribute(kXlink, "href");
    if (href != nullptr && c.children.empty()) {
      auto it = by_id_.find(WithoutHash(*href));
      if (it == by_id_.end()) {
        Warn(c.line, "xlink:href '" + *href + "' names no element of the file; ignored");
      } else if (it->second->Is(kGml, "Polygon")) {
        Push(it->second, c, out);
      } else if (it->second->ns == kGml && expanded->insert(it->second).second) {
        CollectPolygons(*it->second, out, expanded);
      }
      return;
    }
    CollectPolygons(c, out, expanded);
  }

  void Push(const XmlElement* polygon, const XmlElement& where,
            std::vector<const XmlElement*>* out) {
    if (++polygon_refs_ > 4 * elements_ + 1000) {
      ThrowInputError(path_, where.line,
                      "geometry references (xlink:href) expand to more than " +
                          std::to_string(4 * elements_ + 1000) + " polygons for " +
                          std::to_string(elements_) + " elements");
    }
    out->push_back(polygon);
  }

  // A LinearRing's positions; false (with a warning) when they are not
  // usable.
  bool ReadRing(const XmlElement& ring, const std::string& polygon_id,
                std::vector<Eigen::Vector3d>* out) {
    std::vector<double> v;
    std::string bad;
    int dim = 3;
    if (const XmlElement* list = ring.Child(kGml, "posList")) {
      if (const std::string* d = list->Attribute("", "srsDimension")) dim = std::atoi(d->c_str());
      if (!ParseNumbers(list->text, &v, &bad)) {
        Warn(list->line, "polygon '" + polygon_id + "': '" + bad +
                             "' in gml:posList is not a number; polygon skipped");
        return false;
      }
    } else {
      for (const auto& pos : ring.children) {
        if (!pos->Is(kGml, "pos")) continue;
        if (!ParseNumbers(pos->text, &v, &bad)) {
          Warn(pos->line, "polygon '" + polygon_id + "': '" + bad +
                              "' in gml:pos is not a number; polygon skipped");
          return false;
        }
      }
    }
    if (dim != 3 || v.size() % 3 != 0) {
      Warn(ring.line, "polygon '" + polygon_id + "': " + std::to_string(v.size()) +
                          " coordinates do not make 3D positions; polygon skipped");
      return false;
    }
    if (v.size() < 12) {
      Warn(ring.line, "polygon '" + polygon_id + "': ring has " + std::to_string(v.size() / 3) +
                          " positions, a gml:LinearRing needs at least 4; polygon skipped");
      return false;
    }
    for (size_t i = 0; i + 2 < v.size(); i += 3) out->emplace_back(v[i], v[i + 1], v[i + 2]);
    return true;
  }

  void AddPolygon(const XmlElement& poly, const std::string& building_id,
                  const std::string& surface_id, SurfaceType type, bool thematic, int lod,
                  int counter) {
    const std::string id = PolygonSurfaces::PolygonId(GmlId(poly) ? *GmlId(poly) : "", building_id,
                                                      surface_id, counter);
    if (surfaces_.Repeat(id, surface_id, type, thematic)) return;
    Surface s = PolygonSurfaces::Start(id, building_id, surface_id, type, lod);
    std::vector<const XmlElement*> rings;
    for (const auto& side : poly.children) {
      const bool exterior = side->Is(kGml, "exterior");
      if (!exterior && !side->Is(kGml, "interior")) continue;
      const XmlElement* ring = side->Child(kGml, "LinearRing");
      if (ring == nullptr) {
        Warn(side->line,
             "polygon '" + id + "': no gml:LinearRing in gml:" + side->local + "; polygon skipped");
        return;
      }
      if (exterior) {
        rings.insert(rings.begin(), ring);
      } else {
        rings.push_back(ring);
      }
    }
    if (rings.empty() || !poly.Child(kGml, "exterior")) {
      Warn(poly.line, "polygon '" + id + "' has no exterior ring; skipped");
      return;
    }
    for (const XmlElement* r : rings) {
      std::vector<Eigen::Vector3d> ring;
      if (!ReadRing(*r, id, &ring)) return;
      s.rings.push_back(std::move(ring));
      s.ring_ids.push_back(GmlId(*r) ? *GmlId(*r) : "");
    }
    for (bool front : {true, false}) {
      auto themes = textures_.find({id, front});
      if (themes == textures_.end()) continue;
      for (const auto& [theme, target] : themes->second) {
        if (HasTheme(s, theme)) continue;
        SurfaceTexture tex;
        tex.theme = theme;
        tex.image_uri = target.uri;
        tex.image_path = ResolveTexturePath(model_->file, tex.image_uri);
        for (const std::string& ring_id : s.ring_ids) {
          auto st = target.st_by_ring.find(ring_id);
          tex.st.push_back(st == target.st_by_ring.end() || ring_id.empty()
                               ? std::vector<Eigen::Vector2d>()
                               : st->second);
        }
        used_themes_.insert(theme);
        s.textures.push_back(std::move(tex));
      }
    }
    surfaces_.Add(std::move(s));
  }

  void AddObject(const CityObject& o, const std::string& building_id, bool thematic_pass) {
    const bool thematic = IsThematicSurface(o.local);
    if (thematic == thematic_pass) {
      int counter = 0;
      for (const Geometry& g : o.geometries) {
        for (const XmlElement* p : g.polygons) {
          AddPolygon(*p, building_id, thematic ? o.id : "",
                     thematic ? TypeOf(o.local) : SurfaceType::kOther, thematic, g.lod, counter++);
        }
      }
    }
    for (const CityObject& c : o.children) AddObject(c, building_id, thematic_pass);
  }

  void ReadAppearances(const XmlElement& e) {
    if (e.Is(kApp, "Appearance")) {
      ReadAppearance(e);
      return;
    }
    for (const auto& c : e.children) ReadAppearances(*c);
  }

  void ReadAppearance(const XmlElement& app) {
    const XmlElement* theme_el = app.Child(kApp, "theme");
    const std::string theme = theme_el ? TrimXml(theme_el->text) : "";
    if (std::find(all_themes_.begin(), all_themes_.end(), theme) == all_themes_.end()) {
      all_themes_.push_back(theme);
    }
    for (const auto& data : app.children) {
      if (!data->Is(kApp, "surfaceData")) continue;
      const XmlElement* tex = nullptr;
      for (const auto& c : data->children) tex = c.get();
      if (tex == nullptr) {
        if (const std::string* href = data->Attribute(kXlink, "href")) {
          auto it = by_id_.find(WithoutHash(*href));
          if (it == by_id_.end()) {
            Warn(data->line, "app:surfaceData xlink:href '" + *href +
                                 "' names no element of the file; ignored");
            continue;
          }
          tex = it->second;
        }
      }
      if (tex != nullptr && tex->Is(kApp, "ParameterizedTexture")) ReadTexture(*tex, theme);
    }
  }

  void ReadTexture(const XmlElement& tex, const std::string& theme) {
    const XmlElement* uri_el = tex.Child(kApp, "imageURI");
    const std::string uri = uri_el ? TrimXml(uri_el->text) : "";
    if (uri.empty()) {
      Warn(tex.line, "app:ParameterizedTexture without app:imageURI; ignored");
      return;
    }
    const XmlElement* front_el = tex.Child(kApp, "isFront");
    const std::string front_text = front_el ? TrimXml(front_el->text) : "true";
    const bool front = !(front_text == "false" || front_text == "0");
    for (const auto& param : tex.children) {
      if (!param->Is(kApp, "textureParameterization")) continue;
      const XmlElement* assoc = param->Child(kApp, "TextureAssociation");
      if (assoc == nullptr) continue;
      const XmlElement* target_el = assoc->Child(kApp, "target");
      const std::string target = target_el ? WithoutHash(target_el->text) : "";
      const XmlElement* inner = assoc->Child(kApp, "textureParameterization");
      const XmlElement* list = inner ? inner->Child(kApp, "TexCoordList") : nullptr;
      if (target.empty() || list == nullptr) {
        // app:TexCoordGen (a matrix) is not read: no per-vertex coordinates.
        if (target.empty()) Warn(assoc->line, "app:TextureAssociation without app:target");
        continue;
      }
      std::vector<const XmlElement*> coords, ring_refs;
      for (const auto& c : list->children) {
        if (c->Is(kApp, "textureCoordinates")) coords.push_back(c.get());
        if (c->Is(kApp, "ring")) ring_refs.push_back(c.get());
      }
      if (coords.size() != ring_refs.size()) {
        Warn(list->line, "app:TexCoordList of target '" + target + "' has " +
                             std::to_string(coords.size()) + " app:textureCoordinates but " +
                             std::to_string(ring_refs.size()) +
                             " app:ring; the unpaired ones are ignored");
      }
      TextureTarget t;
      t.uri = uri;
      for (size_t k = 0; k < coords.size() && k < ring_refs.size(); ++k) {
        std::vector<float> v;
        std::string bad;
        if (!ParseNumbers(coords[k]->text, &v, &bad) || v.size() % 2 != 0) {
          Warn(coords[k]->line,
               "texture coordinates of ring '" + WithoutHash(ring_refs[k]->text) + "' " +
                   (bad.empty() ? "have an odd count" : "contain '" + bad + "'") + "; ignored");
          continue;
        }
        std::vector<Eigen::Vector2d> st;
        for (size_t i = 0; i + 1 < v.size(); i += 2) st.emplace_back(v[i], v[i + 1]);
        t.st_by_ring[WithoutHash(ring_refs[k]->text)] = std::move(st);
      }
      textures_[{target, front}].emplace(theme, std::move(t));
    }
  }

  const std::string& path_;
  CityModel* model_;
  std::map<std::string, const XmlElement*> by_id_;
  size_t elements_ = 0, polygon_refs_ = 0;
  PolygonSurfaces surfaces_;
  // (polygon id, front) -> theme -> texture (the first one of a theme).
  std::map<std::pair<std::string, bool>, std::map<std::string, TextureTarget>> textures_;
  std::set<std::string> used_themes_;
  std::vector<std::string> all_themes_;
};

}  // namespace

CityModel ReadCityGml3(const std::string& path, const std::string& text) {
  CheckModelFileSize(path, kMaxCityGml3Bytes);
  const std::unique_ptr<XmlElement> root = ParseXmlTree(path, text);
  if (!root->Is(kCore, "CityModel")) {
    ThrowInputError(path, root->line,
                    "the root element is '" + root->local + "' in namespace '" + root->ns +
                        "', not core:CityModel of CityGML 3.0 (" + kCore + ")");
  }
  CityModel model;
  model.file = path;
  model.format = "CityGML 3.0";
  // The model's envelope first, then the first srsName anywhere (as the
  // 1.0/2.0 reader does).
  if (const XmlElement* bounded = root->Child(kGml, "boundedBy")) {
    if (const XmlElement* env = bounded->Child(kGml, "Envelope")) {
      if (const std::string* srs = env->Attribute("", "srsName")) model.srs_name = *srs;
    }
  }
  if (model.srs_name.empty()) {
    static const std::regex kSrs(R"(srsName\s*=\s*"([^"]*)\")");
    std::smatch m;
    if (std::regex_search(text, m, kSrs)) model.srs_name = m[1].str();
  }
  ResolveModelCrs(path, "srsName", &model);
  Reader(path, &model).Read(*root);
  return model;
}

}  // namespace citymatch
