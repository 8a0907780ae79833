#include "citymatch/datasets/facade_set.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <set>

#include "citymatch/citygml/json_input.h"
#include "citymatch/citygml/texture_coords_io.h"
#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/log.h"
#include "citymatch/core/utf8.h"
#include "citymatch/geometry/polygon.h"
#include "citymatch/geometry/pose_io.h"
#include "citymatch/image/image.h"

namespace citymatch {
namespace {

namespace fs = std::filesystem;

// Image sides must fit the int of Camera (a larger double converted to int
// is undefined behaviour).
constexpr double kMaxImageSide = std::numeric_limits<int>::max();
const std::string kMaxSideText = std::to_string(std::numeric_limits<int>::max());

bool IsImageFile(const fs::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
  return ext == ".jpg" || ext == ".jpeg" || ext == ".png" || ext == ".ppm" || ext == ".tif" ||
         ext == ".tiff" || ext == ".bmp";
}

}  // namespace

std::string FacadeSet::ImagePath(const std::string& name) const {
  return JoinPath(root, RelativeImagePath(name));
}

std::string FacadeSet::RelativeImagePath(const std::string& name) const {
  auto it = image_paths.find(name);
  if (it == image_paths.end()) {
    ThrowError(root + ": no texture image '" + name + "' below the facades folder");
  }
  return it->second;
}

FacadeSet LoadFacadeSet(const std::string& dir, bool require_images) {
  FacadeSet set;
  set.root = dir;
  const std::string coords = JoinPath(dir, "texture_coords.json");
  if (!FileExists(coords)) ThrowError(coords + ": not found (a facades folder needs it)");
  set.faces = ReadTextureCoords(coords);
  // Index the images below DIR by basename. Two files with one basename
  // would make the texture ambiguous, so that is an error for a face that
  // uses it.
  std::map<std::string, std::vector<std::string>> found;
  std::error_code ec;
  const fs::path dir_path(dir);
  for (auto it = fs::recursive_directory_iterator(dir, ec); !ec && it != fs::end(it);
       it.increment(ec)) {
    if (!it->is_regular_file() || !IsImageFile(it->path())) continue;
    const std::string name = it->path().filename().string();
    if (set.faces.count(name)) {
      // fs::relative canonicalises both paths (a readlink per path
      // component, the bulk of loading a city's facades); below DIR nothing
      // but a symlinked file can make it differ from the lexical answer.
      const fs::path rel = it->is_symlink() ? fs::relative(it->path(), dir)
                                            : it->path().lexically_relative(dir_path);
      found[name].push_back(rel.generic_string());
    }
  }
  for (auto& [name, paths] : found) {
    std::sort(paths.begin(), paths.end());
    if (paths.size() > 1) {
      ThrowError(dir + ": texture '" + name + "' is ambiguous: " + paths[0] + " and " + paths[1]);
    }
    set.image_paths[name] = paths[0];
  }
  if (require_images) {
    for (const auto& [name, face] : set.faces) {
      if (!set.image_paths.count(name)) {
        ThrowError(coords + ": entry '" + name + "': no texture image of that name below " + dir);
      }
    }
  }
  const std::string extra = JoinPath(dir, "facades.json");
  if (FileExists(extra)) {
    set.extra = ParseJsonInput(extra, ReadFile(extra));
    if (!set.extra.is_object() && !set.extra.is_array()) {
      ThrowError(extra + ": expected a JSON object or array");
    }
  }
  set.index = BuildFacadeIndex(set);
  return set;
}

std::vector<std::vector<Eigen::Vector3d>> FacadeRings(const FacadeSet& set) {
  std::vector<std::vector<Eigen::Vector3d>> rings;
  rings.reserve(set.faces.size());
  for (const auto& [name, face] : set.faces) rings.push_back(OpenRing(face.xyz));
  return rings;
}

std::shared_ptr<const FacadeIndex> BuildFacadeIndex(const FacadeSet& set) {
  std::vector<std::string> names;
  names.reserve(set.faces.size());
  for (const auto& [name, face] : set.faces) names.push_back(name);
  return std::make_shared<const FacadeIndex>(FacadeRings(set), std::move(names));
}

std::shared_ptr<const FacadeIndex> FacadeIndexOf(const FacadeSet& set) {
  if (set.index && set.index->size() == set.faces.size()) return set.index;
  return BuildFacadeIndex(set);
}

RenderModel LoadRenderModel(const FacadeSet& set, const std::vector<std::string>& only,
                            std::vector<std::string>* skipped) {
  for (const std::string& name : only) {
    if (!set.faces.count(name)) ThrowError(set.root + ": no facade '" + name + "' to render");
  }
  const std::set<std::string> wanted(only.begin(), only.end());
  const std::string coords = JoinPath(set.root, "texture_coords.json");
  RenderModel model;
  for (const auto& [name, face] : set.faces) {
    if (!wanted.empty() && !wanted.count(name)) continue;
    std::string problem;
    cv::Mat texture;
    try {
      if (set.image_paths.count(name)) texture = LoadImageRGB(set.ImagePath(name));
      model.AddFace(face, texture);
      continue;
    } catch (const Error& e) {
      problem = e.what();
    }
    if (skipped) skipped->push_back(name);
    try {
      model.AddFace(face, cv::Mat());
      LogWarning(coords + ": facade '" + name + "' drawn untextured (an occluder): " + problem);
    } catch (const Error& e) {
      LogWarning(coords + ": facade '" + name + "' not rendered: " + e.what());
    }
  }
  return model;
}

std::vector<CameraListEntry> ReadCameraList(const std::string& file) {
  if (!FileExists(file)) ThrowError(file + ": cameras file not found");
  const std::vector<std::string> lines = SplitLines(ReadFile(file));
  std::vector<CameraListEntry> out;
  for (size_t li = 0; li < lines.size(); ++li) {
    const int line = static_cast<int>(li) + 1;
    const std::vector<std::string> tok = SplitWhitespace(lines[li]);
    if (tok.empty() || tok[0][0] == '#') continue;
    CheckUtf8Line(file, line, lines[li]);
    if (tok.size() != 24) {
      ThrowInputError(file, line,
                      "expected 24 fields `image_path K(9) R(9) t(3) width height`, got " +
                          std::to_string(tok.size()));
    }
    const std::vector<double> v =
        ParseFiniteFields(file, line, tok, 1, 23, [](int field, const std::string& token) {
          return "field " + std::to_string(field) + " '" + token + "' is not a finite number";
        });
    CameraListEntry e;
    e.line = line;
    e.image_path = tok[0];
    e.camera.K = Matrix3dFromRowMajor(v, 0);
    e.cam_from_world.rotation = Matrix3dFromRowMajor(v, 9);
    e.cam_from_world.translation = Vector3dFrom(v, 18);
    if (v[21] != std::floor(v[21]) || v[22] != std::floor(v[22]) || v[21] < 1 || v[22] < 1 ||
        v[21] > kMaxImageSide || v[22] > kMaxImageSide) {
      ThrowInputError(file, line, "width and height must be integers from 1 to " + kMaxSideText);
    }
    e.camera.width = static_cast<int>(v[21]);
    e.camera.height = static_cast<int>(v[22]);
    if (!(e.camera.K(0, 0) > 0) || !(e.camera.K(1, 1) > 0) || e.camera.K(2, 2) != 1.0 ||
        e.camera.K(1, 0) != 0 || e.camera.K(2, 0) != 0 || e.camera.K(2, 1) != 0) {
      ThrowInputError(file, line,
                      "K must be upper triangular with positive focal lengths and K22 = 1");
    }
    if (!IsRotation(e.cam_from_world.rotation)) {
      ThrowInputError(file, line, "R is not a rotation matrix");
    }
    out.push_back(e);
  }
  return out;
}

std::string FormatCameraList(const std::vector<CameraListEntry>& cameras) {
  std::string out;
  for (const CameraListEntry& e : cameras) {
    out += FormatCameraLine(e.image_path, e.camera.K, e.cam_from_world, e.camera.width,
                            e.camera.height);
  }
  return out;
}

Camera ReadCameraJson(const std::string& file) {
  if (!FileExists(file)) ThrowError(file + ": camera file not found");
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(ReadFile(file));
  } catch (const nlohmann::json::exception& e) {
    ThrowError(file + ": malformed JSON: " + e.what());
  }
  if (!j.is_object())
    ThrowError(file + ": expected a JSON object with fx, fy, cx, cy, width, height");
  auto number = [&](const char* key) {
    if (!j.contains(key) || !j[key].is_number()) {
      ThrowError(file + ": key '" + key + "' missing or not a number");
    }
    const double v = j[key].get<double>();
    if (!std::isfinite(v)) ThrowError(file + ": key '" + key + "' is not finite");
    return v;
  };
  Camera cam;
  cam.K(0, 0) = number("fx");
  cam.K(1, 1) = number("fy");
  cam.K(0, 2) = number("cx");
  cam.K(1, 2) = number("cy");
  const double w = number("width"), h = number("height");
  if (!(cam.K(0, 0) > 0) || !(cam.K(1, 1) > 0)) ThrowError(file + ": fx and fy must be positive");
  if (w < 1 || h < 1 || w != std::floor(w) || h != std::floor(h) || w > kMaxImageSide ||
      h > kMaxImageSide) {
    ThrowError(file + ": width and height must be integers from 1 to " + kMaxSideText);
  }
  cam.width = static_cast<int>(w);
  cam.height = static_cast<int>(h);
  if (j.contains("distortion") && !j["distortion"].is_null()) {
    const nlohmann::json& d = j["distortion"];
    if (!d.is_array()) ThrowError(file + ": 'distortion' must be an array [k1, k2, p1, p2, ...]");
    for (const auto& v : d) {
      if (!v.is_number() || !std::isfinite(v.get<double>())) {
        ThrowError(file + ": 'distortion' holds a non-number");
      }
      cam.distortion.push_back(v.get<double>());
    }
    const size_t n = cam.distortion.size();
    if (n != 0 && n != 4 && n != 5 && n != 8) {
      ThrowError(file + ": 'distortion' needs 4, 5 or 8 coefficients (OpenCV order), got " +
                 std::to_string(n));
    }
    if (std::all_of(cam.distortion.begin(), cam.distortion.end(),
                    [](double v) { return v == 0; })) {
      cam.distortion.clear();
    }
  }
  return cam;
}

}  // namespace citymatch
