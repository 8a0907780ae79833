#pragma once

#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "citymatch/citygml/texture_mapping.h"
#include "citymatch/datasets/facade_index.h"
#include "citymatch/geometry/camera.h"
#include "citymatch/geometry/rigid3d.h"
#include "citymatch/rendering/renderer.h"

namespace citymatch {

// A facades folder in the seed layout: DIR/texture_coords.json and the
// texture images, found by basename anywhere below DIR (the seed keeps them
// in DIR/facade/<street>/<building>/). DIR/facades.json, when present, may
// add per-texture fields (surface id, normal, area, ...); it is optional and
// only passed through.
struct FacadeSet {
  std::string root;
  std::map<std::string, TexturedFace> faces;        // keyed by texture basename
  std::map<std::string, std::string> image_paths;   // basename -> path relative to root
  nlohmann::json extra = nlohmann::json::object();  // facades.json entries by basename
  // R-tree over the faces' ring boxes, face i = the i-th entry of `faces`
  // (name order); LoadFacadeSet builds it. Use FacadeIndexOf, which builds
  // one for a set assembled by hand.
  std::shared_ptr<const FacadeIndex> index;

  // Path of the texture image below root; Error naming the basename when the
  // texture was not found.
  std::string ImagePath(const std::string& name) const;
  std::string RelativeImagePath(const std::string& name) const;
};

// Throws Error naming the file for a missing or malformed texture_coords.json
// and, when `require_images`, for a face without a texture image below DIR.
// A malformed facades.json is an error too (a half-read file must not
// silently change the selection).
FacadeSet LoadFacadeSet(const std::string& dir, bool require_images);

// An index of set.faces, with their names.
std::shared_ptr<const FacadeIndex> BuildFacadeIndex(const FacadeSet& set);
// set.index when it matches set.faces (one box per face), else a new index.
std::shared_ptr<const FacadeIndex> FacadeIndexOf(const FacadeSet& set);
// The faces' open rings in name order (the index's numbering).
std::vector<std::vector<Eigen::Vector3d>> FacadeRings(const FacadeSet& set);

// The facades as a render model: every face of texture_coords.json,
// textured where its image is below the folder, else an occluder (the seed
// lists untextured faces too). A non-empty `only` keeps just these faces
// (by name; Error for a name the folder does not have). One bad facade does
// not stop a run (`citygml extract` keeps such facades with a warning too):
// a face whose texture cannot be read or mapped (no seed basis) is drawn
// untextured, as an occluder, and a ring the renderer cannot draw at all is
// left out; both with a warning naming the file and the face, and listed in
// *skipped when given.
RenderModel LoadRenderModel(const FacadeSet& set, const std::vector<std::string>& only = {},
                            std::vector<std::string>* skipped = nullptr);

// One camera of a cameras file: `image_path K(9) R(9) t(3) width height`,
// K and R row-major, (R, t) = cam_from_world.
struct CameraListEntry {
  std::string image_path;
  Camera camera;  // K, width, height (no distortion in this format)
  Rigid3d cam_from_world;
  int line = 0;  // 1-based line in the file
};

// Errors ("file:line: ...") for a wrong token count, unparsable or
// non-finite numbers, R not a rotation, non-positive focal lengths or image
// sizes. Empty lines and lines starting with '#' are skipped; CRLF accepted.
std::vector<CameraListEntry> ReadCameraList(const std::string& file);
// Full double precision, LF.
std::string FormatCameraList(const std::vector<CameraListEntry>& cameras);

// A CAM.json of `localize`: {"fx", "fy", "cx", "cy", "width", "height",
// optional "distortion": [k1, k2, p1, p2[, k3...]]}. Errors name the file and
// the missing or invalid key.
Camera ReadCameraJson(const std::string& file);

}  // namespace citymatch
