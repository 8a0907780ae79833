#pragma once

#include <Eigen/Core>
#include <map>
#include <string>
#include <vector>

namespace citymatch {

// A city model reduced to what facade extraction needs: planar surfaces with
// their rings in double precision, exactly as the file stores them (no
// tessellation, no duplicate-vertex removal; CityGML rings stay closed,
// CityJSON rings stay open), and their textures per theme.

enum class SurfaceType { kWall, kRoof, kGround, kOther };

std::string SurfaceTypeName(SurfaceType type);  // "wall", "roof", "ground", "other"

// One theme's texture of one surface: the image and one (s, t) per vertex of
// each ring (rings in the same order as Surface::rings). A ring without
// coordinates has an empty list.
struct SurfaceTexture {
  std::string theme;
  std::string image_uri;   // as written in the file
  std::string image_path;  // resolved against the model file's folder
  std::vector<std::vector<Eigen::Vector2d>> st;
};

struct Surface {
  // Unique per polygon: the CityGML polygon gml:id (when it has none,
  // generated: by libcitygml for 1.0/2.0, "genID_<file>_<line>_<column>";
  // for 3.0 "<surface_id or building_id>_<k>"); in CityJSON
  // "<object id>_g<geometry index>_s<surface index>".
  std::string id;
  std::string surface_id;   // thematic surface (WallSurface ...) id, may be empty
  std::string building_id;  // top-level city object (Building) id
  SurfaceType type = SurfaceType::kOther;
  int lod = -1;
  // rings[0] is the exterior ring, the rest are interior rings.
  std::vector<std::vector<Eigen::Vector3d>> rings;
  std::vector<std::string> ring_ids;  // CityGML LinearRing gml:ids (may be empty)
  std::vector<SurfaceTexture> textures;
};

struct CityModel {
  std::string file;
  std::string format;    // "CityGML" or "CityJSON <version>"
  std::string srs_name;  // as written (srsName / referenceSystem); empty when absent
  std::string crs;       // normalised for PROJ ("EPSG:6697"); empty when unknown
  std::vector<std::string> themes;
  std::vector<Surface> surfaces;
  // Problems that did not stop reading, each naming the file and object.
  std::vector<std::string> warnings;
};

// The surfaces of a model by polygon, as the CityGML readers (2.0 through
// libcitygml, 3.0) collect them: a polygon referenced again (an xlink from
// a solid) is kept once, with the thematic type if any of its references is
// thematic.
class PolygonSurfaces {
 public:
  explicit PolygonSurfaces(CityModel* model) : model_(model) {}
  // The polygon's surface id: its gml:id, or for one without,
  // "<surface_id or building_id>_<counter>".
  static std::string PolygonId(const std::string& gml_id, const std::string& building_id,
                               const std::string& surface_id, int counter);
  // True when surface `id` exists already (then given `type` and
  // `surface_id` if this reference is thematic and the first was not).
  bool Repeat(const std::string& id, const std::string& surface_id, SurfaceType type,
              bool thematic);
  // A new surface with its names, type and LoD (no rings yet).
  static Surface Start(const std::string& id, const std::string& building_id,
                       const std::string& surface_id, SurfaceType type, int lod);
  void Add(Surface s);

 private:
  CityModel* model_;
  std::map<std::string, size_t> index_;  // surface id -> model_->surfaces index
};

// Whether `s` has a texture of `theme` already (a theme with a front and a
// back texture keeps the front one).
bool HasTheme(const Surface& s, const std::string& theme);

// Reads CityGML 1.0/2.0 (libcitygml), CityGML 3.0 (Xerces-C, by the root
// element's namespace) or CityJSON 1.0-2.0 (by extension:
// .json / .city.json / .cityjson, else by a leading '{'). Throws Error naming
// the file for unreadable or malformed input; per-object problems become
// warnings (also logged).
CityModel ReadCityModel(const std::string& path);
CityModel ReadCityGml(const std::string& path);
CityModel ReadCityJson(const std::string& path);

// Writers (used by synth --procedural and tests). Textures are written as
// given (image_uri relative to the output file); rings are written as stored
// (CityGML closes open rings, CityJSON drops the closing duplicate).
// CityJSON vertices use `transform` with the given scale and
// translate = `origin`; coordinates must be multiples of the scale.
void WriteCityGml(const CityModel& model, const std::string& path);
void WriteCityJson(const CityModel& model, const std::string& path, double scale = 0.001,
                   const Eigen::Vector3d& origin = Eigen::Vector3d::Zero());

}  // namespace citymatch
