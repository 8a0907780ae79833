#include "citymatch/geometry/colmap_text.h"

#include <cerrno>
#include <climits>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>

#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/format.h"
#include "citymatch/geometry/pose_io.h"

namespace citymatch {

namespace {

// COLMAP's continuous pixel coordinates put the centre of the top-left pixel
// at (0.5, 0.5), OpenCV's at (0, 0).
constexpr double kColmapPixelOffset = 0.5;
constexpr double kQuaternionNormTolerance = 1e-6;

struct ModelSpec {
  const char* name;
  const char* params;  // for messages
  int num_params;
};

const ModelSpec kModels[] = {
    {"SIMPLE_PINHOLE", "f cx cy", 3},
    {"PINHOLE", "fx fy cx cy", 4},
    {"SIMPLE_RADIAL", "f cx cy k", 4},
    {"RADIAL", "f cx cy k1 k2", 5},
    {"OPENCV", "fx fy cx cy k1 k2 p1 p2", 8},
    {"FULL_OPENCV", "fx fy cx cy k1 k2 p1 p2 k3 k4 k5 k6", 12},
};

const ModelSpec* FindModel(const std::string& name) {
  for (const ModelSpec& m : kModels) {
    if (name == m.name) return &m;
  }
  return nullptr;
}

// A non-negative integer that fits an int (COLMAP's ids are uint32, ours int).
bool ParseId(const std::string& token, int* value) {
  if (token.empty() || token[0] == '-' || token[0] == '+') return false;
  errno = 0;
  char* end = nullptr;
  const long long v = std::strtoll(token.c_str(), &end, 10);
  if (errno != 0 || end != token.c_str() + token.size() || v < 0 || v > INT_MAX) return false;
  *value = static_cast<int>(v);
  return true;
}

bool ParsePositiveInt(const std::string& token, int* value) {
  return ParseId(token, value) && *value > 0;
}

bool IsComment(const std::vector<std::string>& tokens) {
  return !tokens.empty() && tokens[0][0] == '#';
}

std::string Field(const std::string& name, const std::string& token) {
  return name + " is not a finite number: '" + token + "'";
}

// ---------------------------------------------------------------- writing

std::string CameraLine(const std::string& file, const ColmapCamera& c) {
  const std::string who = "camera " + std::to_string(c.camera_id);
  const Camera& cam = c.camera;
  if (!cam.K.allFinite()) ThrowInputError(file, 0, who + ": K is not finite");
  const std::string defect = IntrinsicDefect(cam.K, /*allow_skew=*/false);
  if (!defect.empty()) ThrowInputError(file, 0, who + ": " + defect);
  if (cam.width <= 0 || cam.height <= 0) {
    ThrowInputError(file, 0,
                    who + ": image size must be positive, found " + std::to_string(cam.width) +
                        " x " + std::to_string(cam.height));
  }
  for (double d : cam.distortion) {
    if (!std::isfinite(d)) ThrowInputError(file, 0, who + ": distortion is not finite");
  }
  if (cam.distortion.size() > 8) {
    ThrowInputError(file, 0,
                    who + ": " + std::to_string(cam.distortion.size()) +
                        " distortion coefficients, COLMAP's FULL_OPENCV holds at most 8 "
                        "(k1 k2 p1 p2 k3 k4 k5 k6)");
  }
  std::vector<double> params = {cam.K(0, 0), cam.K(1, 1), cam.K(0, 2) + kColmapPixelOffset,
                                cam.K(1, 2) + kColmapPixelOffset};
  std::string model = "PINHOLE";
  if (cam.HasDistortion()) {
    const size_t n = cam.distortion.size() <= 4 ? 4 : 8;
    model = n == 4 ? "OPENCV" : "FULL_OPENCV";
    std::vector<double> d = cam.distortion;
    d.resize(n, 0.0);
    params.insert(params.end(), d.begin(), d.end());
  }
  std::string line = std::to_string(c.camera_id) + " " + model + " " + std::to_string(cam.width) +
                     " " + std::to_string(cam.height);
  for (double p : params) line += " " + FormatRoundTrip(p);
  return line + "\n";
}

std::string ImageLine(const std::string& file, const ColmapImage& im) {
  const std::string who = "image " + std::to_string(im.image_id) + " ('" + im.name + "')";
  if (im.name.empty()) {
    ThrowInputError(file, 0, "image " + std::to_string(im.image_id) + ": empty name");
  }
  for (char ch : im.name) {
    if (ch == ' ' || ch == '\t' || ch == '\n' || ch == '\r') {
      ThrowInputError(file, 0, who + ": COLMAP's text format allows no whitespace in a name");
    }
  }
  const Rigid3d& pose = im.cam_from_world;
  if (!pose.rotation.allFinite() || !pose.translation.allFinite()) {
    ThrowInputError(file, 0, who + ": cam_from_world is not finite");
  }
  const double defect = RotationDefect(pose.rotation);
  if (!(defect <= kPoseFileRotationTolerance)) {
    char buf[32];
    std::snprintf(buf, sizeof(buf), "%.1e", defect);
    ThrowInputError(file, 0,
                    who + ": R is not a rotation (max defect " + std::string(buf) + " > 1e-4)");
  }
  Eigen::Quaterniond q(pose.rotation);
  q.normalize();
  if (q.w() < 0.0) q.coeffs() = -q.coeffs();
  std::string line = std::to_string(im.image_id);
  for (double v : {q.w(), q.x(), q.y(), q.z()}) line += " " + FormatRoundTrip(v);
  AppendVector(pose.translation, &line);
  line += " " + std::to_string(im.camera_id) + " " + im.name + "\n";
  return line + "\n";  // the empty 2D-points line
}

// ---------------------------------------------------------------- reading

Camera CameraFromParams(const std::string& model, const std::vector<double>& p) {
  Camera cam;
  double fx, fy, cx, cy;
  if (model == "SIMPLE_PINHOLE" || model == "SIMPLE_RADIAL" || model == "RADIAL") {
    fx = fy = p[0];
    cx = p[1];
    cy = p[2];
    if (model == "SIMPLE_RADIAL") cam.distortion = {p[3], 0.0, 0.0, 0.0};
    if (model == "RADIAL") cam.distortion = {p[3], p[4], 0.0, 0.0};
  } else {
    fx = p[0];
    fy = p[1];
    cx = p[2];
    cy = p[3];
    // OPENCV and FULL_OPENCV order their coefficients as OpenCV does.
    cam.distortion.assign(p.begin() + 4, p.end());
  }
  cam.K << fx, 0.0, cx - kColmapPixelOffset, 0.0, fy, cy - kColmapPixelOffset, 0.0, 0.0, 1.0;
  return cam;
}

std::vector<ColmapCamera> ReadCameras(const std::string& file) {
  std::vector<ColmapCamera> cameras;
  std::map<int, int> first_line;
  const std::vector<std::string> lines = SplitLines(ReadFile(file));
  for (size_t li = 0; li < lines.size(); ++li) {
    const int line = static_cast<int>(li) + 1;
    const std::vector<std::string> tok = SplitWhitespace(lines[li]);
    if (tok.empty() || IsComment(tok)) continue;
    if (tok.size() < 4) {
      ThrowInputError(file, line,
                      "expected CAMERA_ID MODEL WIDTH HEIGHT PARAMS[], found " +
                          std::to_string(tok.size()) + " fields");
    }
    ColmapCamera c;
    if (!ParseId(tok[0], &c.camera_id)) {
      ThrowInputError(file, line, "CAMERA_ID is not a non-negative integer: '" + tok[0] + "'");
    }
    const ModelSpec* spec = FindModel(tok[1]);
    if (spec == nullptr) {
      ThrowInputError(file, line,
                      "unknown camera model '" + tok[1] +
                          "' (expected SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL, OPENCV or "
                          "FULL_OPENCV)");
    }
    int width = 0, height = 0;
    if (!ParsePositiveInt(tok[2], &width) || !ParsePositiveInt(tok[3], &height)) {
      ThrowInputError(
          file, line,
          "WIDTH and HEIGHT must be positive integers, found '" + tok[2] + "' '" + tok[3] + "'");
    }
    if (static_cast<int>(tok.size()) - 4 != spec->num_params) {
      ThrowInputError(file, line,
                      std::string(spec->name) + " expects " + std::to_string(spec->num_params) +
                          " parameters (" + spec->params + "), found " +
                          std::to_string(tok.size() - 4));
    }
    const std::vector<double> params = ParseFiniteFields(
        file, line, tok, 4, spec->num_params, [&](int field, const std::string& t) {
          return Field("parameter " + std::to_string(field - 4), t);
        });
    c.camera = CameraFromParams(spec->name, params);
    c.camera.width = width;
    c.camera.height = height;
    const std::string defect = IntrinsicDefect(c.camera.K, /*allow_skew=*/false);
    if (!defect.empty()) ThrowInputError(file, line, defect);
    const auto [it, inserted] = first_line.emplace(c.camera_id, line);
    if (!inserted) {
      ThrowInputError(file, line,
                      "duplicate camera id " + std::to_string(c.camera_id) + " (first on line " +
                          std::to_string(it->second) + ")");
    }
    cameras.push_back(c);
  }
  return cameras;
}

void CheckPointsLine(const std::string& file, int line, const std::string& text, int image_id) {
  const std::vector<std::string> tok = SplitWhitespace(text);
  const std::string who = "2D-points line of image " + std::to_string(image_id);
  if (tok.size() % 3 != 0) {
    ThrowInputError(
        file, line,
        who + ": expected X Y POINT3D_ID triples, found " + std::to_string(tok.size()) + " fields");
  }
  ParseFiniteFields(file, line, tok, 0, tok.size(), [&](int field, const std::string& t) {
    return who + ": " + Field("field " + std::to_string(field), t);
  });
}

std::vector<ColmapImage> ReadImages(const std::string& file, const std::string& cameras_file,
                                    const std::vector<ColmapCamera>& cameras) {
  std::map<int, int> camera_ids;
  for (const ColmapCamera& c : cameras) camera_ids.emplace(c.camera_id, 0);
  std::vector<ColmapImage> images;
  std::map<int, int> first_line;
  const std::vector<std::string> lines = SplitLines(ReadFile(file));
  static const char* const kFieldNames[] = {"IMAGE_ID", "QW", "QX", "QY",       "QZ",
                                            "TX",       "TY", "TZ", "CAMERA_ID"};
  for (size_t li = 0; li < lines.size(); ++li) {
    const int line = static_cast<int>(li) + 1;
    const std::vector<std::string> tok = SplitWhitespace(lines[li]);
    if (tok.empty() || IsComment(tok)) continue;
    if (tok.size() != 10) {
      ThrowInputError(file, line,
                      "expected 10 fields (IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME), found " +
                          std::to_string(tok.size()));
    }
    ColmapImage im;
    if (!ParseId(tok[0], &im.image_id)) {
      ThrowInputError(file, line, "IMAGE_ID is not a non-negative integer: '" + tok[0] + "'");
    }
    if (!ParseId(tok[8], &im.camera_id)) {
      ThrowInputError(file, line, "CAMERA_ID is not a non-negative integer: '" + tok[8] + "'");
    }
    const std::vector<double> v = ParseFiniteFields(
        file, line, tok, 1, 7,
        [&](int field, const std::string& t) { return Field(kFieldNames[field - 1], t); });
    Eigen::Quaterniond q(v[0], v[1], v[2], v[3]);
    const double norm = q.norm();
    if (!(std::abs(norm - 1.0) <= kQuaternionNormTolerance)) {
      ThrowInputError(
          file, line,
          "quaternion QW QX QY QZ has norm " + FormatRoundTrip(norm) + ", expected 1 (to 1e-6)");
    }
    q.normalize();
    im.cam_from_world = Rigid3d(q.toRotationMatrix(), Vector3dFrom(v, 4));
    im.name = tok[9];
    if (camera_ids.count(im.camera_id) == 0) {
      ThrowInputError(file, line,
                      "image " + std::to_string(im.image_id) + " names camera " +
                          std::to_string(im.camera_id) + ", which " + cameras_file +
                          " does not define");
    }
    const auto [it, inserted] = first_line.emplace(im.image_id, line);
    if (!inserted) {
      ThrowInputError(file, line,
                      "duplicate image id " + std::to_string(im.image_id) + " (first on line " +
                          std::to_string(it->second) + ")");
    }
    // COLMAP reads the next line, whatever it holds, as the image's points.
    if (li + 1 >= lines.size()) {
      ThrowInputError(file, line,
                      "image " + std::to_string(im.image_id) +
                          " has no 2D-points line after it (COLMAP expects one per image, empty "
                          "for none)");
    }
    ++li;
    CheckPointsLine(file, line + 1, lines[li], im.image_id);
    images.push_back(im);
  }
  return images;
}

}  // namespace

void WriteColmapTextModel(const std::string& dir, const ColmapTextModel& model) {
  const std::string cameras_file = JoinPath(dir, "cameras.txt");
  const std::string images_file = JoinPath(dir, "images.txt");
  const std::string points_file = JoinPath(dir, "points3D.txt");
  // Everything is checked and formatted before the first file is written.
  std::map<int, int> camera_ids;
  std::string cameras =
      "# Camera list with one line of data per camera:\n"
      "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"
      "# Number of cameras: " +
      std::to_string(model.cameras.size()) + "\n";
  for (const ColmapCamera& c : model.cameras) {
    if (!camera_ids.emplace(c.camera_id, 0).second) {
      ThrowInputError(cameras_file, 0, "duplicate camera id " + std::to_string(c.camera_id));
    }
    cameras += CameraLine(cameras_file, c);
  }
  std::map<int, int> image_ids;
  std::string images =
      "# Image list with two lines of data per image:\n"
      "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n"
      "#   POINTS2D[] as (X, Y, POINT3D_ID)\n"
      "# Number of images: " +
      std::to_string(model.images.size()) + ", mean observations per image: 0\n";
  for (const ColmapImage& im : model.images) {
    if (!image_ids.emplace(im.image_id, 0).second) {
      ThrowInputError(images_file, 0, "duplicate image id " + std::to_string(im.image_id));
    }
    if (camera_ids.count(im.camera_id) == 0) {
      ThrowInputError(images_file, 0,
                      "image " + std::to_string(im.image_id) + " names camera " +
                          std::to_string(im.camera_id) + ", which the model does not hold");
    }
    images += ImageLine(images_file, im);
  }
  const std::string points =
      "# 3D point list with one line of data per point:\n"
      "#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)\n"
      "# Number of points: 0, mean track length: 0\n";
  CreateDirectories(dir);
  WriteFileAtomic(cameras_file, cameras);
  WriteFileAtomic(images_file, images);
  WriteFileAtomic(points_file, points);
}

ColmapTextModel ReadColmapTextModel(const std::string& dir) {
  const std::string cameras_file = JoinPath(dir, "cameras.txt");
  ColmapTextModel model;
  model.cameras = ReadCameras(cameras_file);
  model.images = ReadImages(JoinPath(dir, "images.txt"), cameras_file, model.cameras);
  return model;
}

}  // namespace citymatch
