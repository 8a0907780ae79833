// CityGML 1.0 / 2.0 through libcitygml, keeping the original rings.
//
// libcitygml tessellates polygons and drops ring vertices unless told not
// to: with tesselate = false and optimize = false, Polygon::finish() leaves
// every LinearRing as parsed (closing vertex included) and the texture
// coordinates stay in the TextureTargetDefinitions, keyed by ring gml:id.
// libcitygml runs Xerces without namespace processing, so undeclared
// prefixes (PLATEAU's `energy:`) are accepted; we only warn about them.

#include <citygml/appearance.h>
#include <citygml/citygml.h>
#include <citygml/citygmllogger.h>
#include <citygml/citymodel.h>
#include <citygml/cityobject.h>
#include <citygml/geometry.h>
#include <citygml/linearring.h>
#include <citygml/polygon.h>
#include <citygml/texture.h>
#include <citygml/texturecoordinates.h>
#include <citygml/texturetargetdefinition.h>

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <regex>
#include <set>
#include <sstream>

#include "citymatch/citygml/city_model.h"
#include "citymatch/citygml/reader_util.h"
#include "citymatch/citygml/xml_guard.h"
#include "citymatch/citygml/xml_tree.h"
#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/log.h"

namespace citymatch {

namespace {

// Collects libcitygml's messages: errors decide whether the file failed,
// warnings are passed on naming the file.
class CollectingLogger : public citygml::CityGMLLogger {
 public:
  CollectingLogger() : citygml::CityGMLLogger(LOGLEVEL::LL_WARNING) {}
  void log(LOGLEVEL level, const std::string& message, const char*, int) const override {
    std::lock_guard<std::mutex> lock(mutex_);
    if (level == LOGLEVEL::LL_ERROR) {
      errors_.push_back(message);
    } else if (level == LOGLEVEL::LL_WARNING) {
      warnings_.push_back(message);
    }
  }
  std::vector<std::string> errors() const { return errors_; }
  std::vector<std::string> warnings() const { return warnings_; }

 private:
  mutable std::mutex mutex_;
  mutable std::vector<std::string> errors_;
  mutable std::vector<std::string> warnings_;
};

SurfaceType TypeOf(citygml::CityObject::CityObjectsType t) {
  using T = citygml::CityObject::CityObjectsType;
  switch (t) {
    case T::COT_WallSurface:
      return SurfaceType::kWall;
    case T::COT_RoofSurface:
      return SurfaceType::kRoof;
    case T::COT_GroundSurface:
      return SurfaceType::kGround;
    default:
      return SurfaceType::kOther;
  }
}

bool IsThematicSurface(citygml::CityObject::CityObjectsType t) {
  using T = citygml::CityObject::CityObjectsType;
  return t == T::COT_WallSurface || t == T::COT_RoofSurface || t == T::COT_GroundSurface ||
         t == T::COT_ClosureSurface || t == T::COT_FloorSurface ||
         t == T::COT_InteriorWallSurface || t == T::COT_CeilingSurface ||
         t == T::COT_OuterCeilingSurface || t == T::COT_OuterFloorSurface;
}

int LineOf(const std::string& text, size_t pos) {
  return 1 + static_cast<int>(std::count(text.begin(), text.begin() + pos, '\n'));
}

// Element and attribute prefixes used in the text but never bound by an
// xmlns:prefix declaration, with the line of the first use.
std::map<std::string, int> UndeclaredPrefixes(const std::string& text) {
  std::set<std::string> declared = {"xml", "xmlns"};
  static const std::regex kDecl(R"(xmlns:([A-Za-z_][\w.\-]*)\s*=)");
  for (auto it = std::sregex_iterator(text.begin(), text.end(), kDecl);
       it != std::sregex_iterator(); ++it) {
    declared.insert((*it)[1].str());
  }
  std::map<std::string, int> out;
  static const std::regex kUse(R"(<\/?([A-Za-z_][\w.\-]*):[A-Za-z_])");
  for (auto it = std::sregex_iterator(text.begin(), text.end(), kUse); it != std::sregex_iterator();
       ++it) {
    const std::string p = (*it)[1].str();
    if (!declared.count(p) && !out.count(p)) out[p] = LineOf(text, it->position());
  }
  return out;
}

struct Walker {
  CityModel* model;
  PolygonSurfaces surfaces;
  std::set<std::string> themes;

  void AddWarning(const std::string& w) { AddModelWarning(model, w); }

  void AddPolygon(const citygml::Polygon& poly, const std::string& building_id,
                  const std::string& surface_id, SurfaceType type, bool thematic, int lod,
                  int counter) {
    const std::string id =
        PolygonSurfaces::PolygonId(poly.getId(), building_id, surface_id, counter);
    if (surfaces.Repeat(id, surface_id, type, thematic)) return;
    Surface s = PolygonSurfaces::Start(id, building_id, surface_id, type, lod);
    std::vector<std::shared_ptr<const citygml::LinearRing>> rings;
    if (poly.exteriorRing() != nullptr) rings.push_back(poly.exteriorRing());
    for (const auto& r : poly.interiorRings()) rings.push_back(r);
    if (poly.exteriorRing() == nullptr) {
      AddWarning(model->file + ": polygon '" + id + "' has no exterior ring; skipped");
      return;
    }
    for (const auto& r : rings) {
      std::vector<Eigen::Vector3d> ring;
      for (const TVec3d& v : r->getVertices()) ring.emplace_back(v.x, v.y, v.z);
      s.rings.push_back(std::move(ring));
      s.ring_ids.push_back(r->getId());
    }
    for (bool front : {true, false}) {
      for (const std::string& theme : poly.getAllTextureThemes(front)) {
        auto def = poly.getTextureTargetDefinitionForTheme(theme, front);
        if (def == nullptr || def->getAppearance() == nullptr) continue;
        if (HasTheme(s, theme)) continue;
        SurfaceTexture tex;
        tex.theme = theme;
        tex.image_uri = def->getAppearance()->getUrl();
        tex.image_path = ResolveTexturePath(model->file, tex.image_uri);
        for (const auto& r : rings) {
          std::vector<Eigen::Vector2d> st;
          auto coords = def->getTextureCoordinatesForID(r->getId());
          if (coords == nullptr) {
            for (unsigned i = 0; i < def->getTextureCoordinatesCount(); ++i) {
              if (def->getTextureCoordinates(i)->targets(*r)) {
                coords = def->getTextureCoordinates(i);
                break;
              }
            }
          }
          if (coords != nullptr) {
            // libcitygml stores (s, t) as float; double from there on.
            for (const TVec2f& c : coords->getCoords()) st.emplace_back(c.x, c.y);
          }
          tex.st.push_back(std::move(st));
        }
        themes.insert(theme);
        s.textures.push_back(std::move(tex));
      }
    }
    surfaces.Add(std::move(s));
  }

  void AddGeometry(const citygml::Geometry& g, const std::string& building_id,
                   const std::string& surface_id, SurfaceType type, bool thematic, int* counter) {
    for (unsigned i = 0; i < g.getPolygonsCount(); ++i) {
      AddPolygon(*g.getPolygon(i), building_id, surface_id, type, thematic,
                 static_cast<int>(g.getLOD()), (*counter)++);
    }
    for (unsigned i = 0; i < g.getGeometriesCount(); ++i) {
      AddGeometry(g.getGeometry(i), building_id, surface_id, type, thematic, counter);
    }
  }

  // Thematic surfaces first, so a polygon that a solid references again keeps
  // the type of its WallSurface.
  void AddObject(const citygml::CityObject& obj, const std::string& building_id,
                 bool thematic_pass) {
    const bool thematic = IsThematicSurface(obj.getType());
    if (thematic == thematic_pass) {
      int counter = 0;
      for (unsigned i = 0; i < obj.getGeometriesCount(); ++i) {
        AddGeometry(obj.getGeometry(i), building_id, thematic ? obj.getId() : "",
                    thematic ? TypeOf(obj.getType()) : SurfaceType::kOther, thematic, &counter);
      }
    }
    for (unsigned i = 0; i < obj.getChildCityObjectsCount(); ++i) {
      AddObject(obj.getChildCityObject(i), building_id, thematic_pass);
    }
  }
};

}  // namespace

namespace {

void WarnUndeclaredPrefixes(const std::string& path, const std::string& text, CityModel* model) {
  for (const auto& [prefix, line] : UndeclaredPrefixes(text)) {
    AddModelWarning(model, FormatLocation(path, line,
                                          "undeclared XML namespace prefix '" + prefix +
                                              "' (not conformant); accepted, since libcitygml "
                                              "parses without namespace processing"));
  }
}

// libcitygml 2.x dereferences a null pointer when an externalReference's
// children are misplaced (externalObject inside informationSystem, found by
// fuzzing). citymatch uses no external references, so their elements are
// blanked before the text reaches libcitygml, newlines kept so that lines
// in messages stay right; an unclosed one blanks the rest of the file, which
// the XML parser then reports.
std::string WithoutExternalReferences(std::string text) {
  const std::string kName = "externalReference";
  for (size_t lt = text.find('<'); lt != std::string::npos; lt = text.find('<', lt + 1)) {
    size_t end = lt + 1;
    while (end < text.size() && !std::isspace(static_cast<unsigned char>(text[end])) &&
           text[end] != '>' && text[end] != '/') {
      ++end;
    }
    const std::string qname = text.substr(lt + 1, end - lt - 1);
    if (qname != kName &&
        (qname.size() <= kName.size() ||
         qname.compare(qname.size() - kName.size() - 1, std::string::npos, ":" + kName) != 0)) {
      continue;
    }
    const size_t close = text.find("</" + qname, end);
    const size_t gt = close == std::string::npos ? close : text.find('>', close);
    const size_t stop = gt == std::string::npos ? text.size() : gt + 1;
    for (size_t i = lt; i < stop; ++i) {
      if (text[i] != '\n') text[i] = ' ';
    }
  }
  // Stray tags of its parser (an end tag without its start, a child outside
  // it, any prefix: libcitygml matches local names) reach the same code, so
  // every remaining start or end tag with one of these local names is
  // blanked too (found by fuzzing).
  static const char* const kParts[] = {"externalReference", "externalObject", "informationSystem"};
  for (size_t lt = text.find('<'); lt != std::string::npos; lt = text.find('<', lt + 1)) {
    size_t begin = lt + 1;
    if (begin < text.size() && text[begin] == '/') ++begin;
    size_t end = begin;
    while (end < text.size() && !std::isspace(static_cast<unsigned char>(text[end])) &&
           text[end] != '>' && text[end] != '/' && text[end] != '<') {
      ++end;
    }
    const std::string qname = text.substr(begin, end - begin);
    const size_t colon = qname.rfind(':');
    const std::string local = colon == std::string::npos ? qname : qname.substr(colon + 1);
    if (std::find(std::begin(kParts), std::end(kParts), local) == std::end(kParts)) continue;
    const size_t gt = text.find('>', end);
    const size_t stop = gt == std::string::npos ? text.size() : gt + 1;
    for (size_t i = lt; i < stop; ++i) {
      if (text[i] != '\n') text[i] = ' ';
    }
  }
  return text;
}

// libcitygml's model of the text, keeping the rings as parsed.
std::shared_ptr<const citygml::CityModel> Parse(const std::string& path, const std::string& text,
                                                const std::shared_ptr<CollectingLogger>& logger) {
  citygml::ParserParams params;
  params.tesselate = false;
  params.optimize = false;
  params.keepVertices = true;
  params.pruneEmptyObjects = false;
  try {
    std::istringstream stream(text);
    return citygml::load(stream, params, logger);
  } catch (const std::exception& e) {
    ThrowError(path + ": CityGML parser failed: " + e.what());
  } catch (...) {
    // Xerces exceptions do not derive from std::exception, and libcitygml
    // passes them on without their position: our scanner finds the line.
    const auto errors = logger->errors();
    std::string what;
    const int line = FindXmlSyntaxError(text, &what);
    if (line == 0) what = errors.empty() ? "the XML parser gave no position" : errors.front();
    ThrowInputError(path, line, "malformed XML: " + what);
  }
}

// libcitygml reports XML-level failures and also unsupported content
// (e.g. core:externalReference/informationSystem in TUM2TWIN files) as
// errors; only the former, or no model at all, make the file unusable. The
// rest become warnings.
void CheckParserMessages(const std::string& path, const citygml::CityModel* city,
                         const CollectingLogger& logger, CityModel* model) {
  std::vector<std::string> fatal, other;
  for (const std::string& e : logger.errors()) {
    const bool xml = e.rfind("SAXParser Exception", 0) == 0 || e.rfind("XML Exception", 0) == 0 ||
                     e.rfind("Unexpected Exception", 0) == 0 || e.rfind("Could not", 0) == 0;
    (xml ? fatal : other).push_back(e);
  }
  if (city == nullptr || !fatal.empty()) {
    std::string what =
        fatal.empty() ? (other.empty() ? "no CityModel found" : other.front()) : fatal.front();
    ThrowError(path + ": malformed CityGML: " + what);
  }
  std::vector<std::string> messages = other;
  for (const std::string& w : logger.warnings()) messages.push_back(w);
  for (const std::string& w : messages) {
    // ADE and other elements libcitygml does not model are skipped by
    // design; listing each one would bury the real problems.
    if (w.find("unknown node") != std::string::npos ||
        w.find("Skipping element") != std::string::npos) {
      LogDebug(path + ": " + w);
      continue;
    }
    AddModelWarning(model, path + ": " + w);
  }
}

// libcitygml takes the srsName from the model's envelope only; many files
// put it on the geometries.
std::string SrsName(const citygml::CityModel& city, const std::string& text) {
  std::string srs = city.getSRSName();
  if (srs.empty()) {
    static const std::regex kSrs(R"(srsName\s*=\s*"([^"]*)\")");
    std::smatch m;
    if (std::regex_search(text, m, kSrs)) srs = m[1].str();
  }
  return srs;
}

}  // namespace

CityModel ReadCityGml(const std::string& path) {
  if (!FileExists(path)) ThrowError(path + ": CityGML file not found");
  CheckModelFileSize(path, kMaxCityGmlBytes);
  {
    // A 3.0 file above its (smaller) limit is refused from its head, before
    // the whole text is read.
    std::error_code ec;
    if (std::filesystem::file_size(path, ec) > kMaxCityGml3Bytes && !ec) {
      std::ifstream in(path, std::ios::binary);
      std::string head(1 << 20, '\0');
      in.read(&head[0], static_cast<std::streamsize>(head.size()));
      head.resize(static_cast<size_t>(in.gcount()));
      if (FindXmlRoot(head).ns == "http://www.opengis.net/citygml/3.0") {
        CheckModelFileSize(path, kMaxCityGml3Bytes);
      }
    }
  }
  const std::string text = ReadFile(path);
  // Before Xerces sees it: no entity expansion, no external DTD.
  CheckXmlIsSafe(path, text);
  // The version from the root element's namespace: 3.0 is read here, 1.0
  // and 2.0 (and roots without a CityGML namespace, which libcitygml
  // reports) by libcitygml.
  const XmlRootInfo root = FindXmlRoot(text);
  const std::string kCityGmlNs = "http://www.opengis.net/citygml/";
  if (root.ns.rfind(kCityGmlNs, 0) == 0) {
    const std::string version = root.ns.substr(kCityGmlNs.size());
    if (version == "3.0") return ReadCityGml3(path, text);
    if (version != "1.0" && version != "2.0") {
      ThrowInputError(path, root.line,
                      "unknown CityGML version: the root element " + root.qname +
                          " is in namespace '" + root.ns +
                          "'; citymatch reads CityGML 1.0, 2.0 and 3.0");
    }
  }
  CityModel model;
  model.file = path;
  model.format = "CityGML";
  WarnUndeclaredPrefixes(path, text, &model);
  auto logger = std::make_shared<CollectingLogger>();
  const std::shared_ptr<const citygml::CityModel> city =
      Parse(path, WithoutExternalReferences(text), logger);
  CheckParserMessages(path, city.get(), *logger, &model);
  model.srs_name = SrsName(*city, text);
  ResolveModelCrs(path, "srsName", &model);

  Walker walker{&model, PolygonSurfaces(&model), {}};
  for (const citygml::CityObject* root : city->getRootCityObjects()) {
    walker.AddObject(*root, root->getId(), true);
  }
  for (const citygml::CityObject* root : city->getRootCityObjects()) {
    walker.AddObject(*root, root->getId(), false);
  }
  model.themes.assign(walker.themes.begin(), walker.themes.end());
  for (const std::string& t : city->themes()) {
    if (!walker.themes.count(t)) model.themes.push_back(t);
  }
  return model;
}

}  // namespace citymatch
