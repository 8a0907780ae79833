// The procedural city (`citymatch synth --procedural --city N`): blocks of
// box buildings on a street grid, every wall textured, cameras along the
// streets. Made for measuring pair selection and localization at city
// scale, so it is cheap to write: small textures, no rendered images.
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "citymatch/citygml/texture_coords_io.h"
#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/progress.h"
#include "citymatch/datasets/synthetic.h"
#include "citymatch/datasets/synthetic_internal.h"
#include "citymatch/geometry/polygon.h"
#include "citymatch/geometry/pose_io.h"
#include "citymatch/geometry/rigid3d.h"
#include "citymatch/image/image.h"

namespace citymatch {

using synthetic_internal::MixSeed;
using synthetic_internal::Rand;

namespace {

// The block grid: per block two rows (north and south edge) of kPerRow
// building slots, streets between blocks.
constexpr int kPerRow = 5;
constexpr double kSlotM = 20.0;    // along the street
constexpr double kRowDepthM = 16;  // across
constexpr double kCourtM = 8.0;    // between the two rows
constexpr double kStreetM = 20.0;  // wall to wall, about
constexpr double kBlockX = kPerRow * kSlotM;
constexpr double kBlockY = 2 * kRowDepthM + kCourtM;
constexpr double kPitchX = kBlockX + kStreetM;
constexpr double kPitchY = kBlockY + kStreetM;

double Millimetres(double v) { return std::round(v * 1000.0) / 1000.0; }

// A wall texture: plaster colour, a grid of windows, some noise, so each
// one differs (matching is not what this data is for; distinct names and
// images are).
cv::Mat PaintWall(double width_m, double height_m, int long_side, Rand& rng) {
  const double scale = long_side / std::max(width_m, height_m);
  const int w = std::max(8, static_cast<int>(std::lround(width_m * scale)));
  const int h = std::max(8, static_cast<int>(std::lround(height_m * scale)));
  const cv::Scalar wall(rng.Uniform(120, 230), rng.Uniform(110, 220), rng.Uniform(100, 210));
  cv::Mat img(h, w, CV_8UC3, wall);
  const double floor_m = rng.Uniform(2.8, 3.6), axis_m = rng.Uniform(2.2, 3.4);
  const cv::Scalar glass(rng.Uniform(20, 90), rng.Uniform(30, 100), rng.Uniform(40, 120));
  for (double y = 1.0; y + 1.6 < height_m; y += floor_m) {
    for (double x = 0.8; x + 1.2 < width_m; x += axis_m) {
      const cv::Point a(static_cast<int>(x * scale), static_cast<int>(h - (y + 1.6) * scale));
      const cv::Point b(static_cast<int>((x + 1.2) * scale), static_cast<int>(h - y * scale));
      cv::rectangle(img, a, b, glass, cv::FILLED);
    }
  }
  cv::Mat noise(h, w, CV_8UC3);
  rng.cv_rng().fill(noise, cv::RNG::NORMAL, cv::Scalar::all(0), cv::Scalar::all(6));
  img += noise;
  return img;
}

struct CityLayout {
  int blocks_x = 1, blocks_y = 1;
};

CityLayout Layout(int num_buildings) {
  const int blocks = (num_buildings + 2 * kPerRow - 1) / (2 * kPerRow);
  CityLayout l;
  // About square on the ground: columns / rows ~ pitch_y / pitch_x.
  l.blocks_x = std::max(1, static_cast<int>(std::ceil(std::sqrt(blocks * kPitchY / kPitchX))));
  l.blocks_y = (blocks + l.blocks_x - 1) / l.blocks_x;
  return l;
}

// Camera along a street: `along` metres from the street's start, heading
// forward-left or forward-right in turn, 2 m high, with jitter.
Rigid3d StreetCamera(const Eigen::Vector3d& start, const Eigen::Vector3d& dir, double along, int c,
                     Rand& rng) {
  const double deg = M_PI / 180.0;
  const Eigen::Vector3d side = Eigen::Vector3d::UnitZ().cross(dir);
  const Eigen::Vector3d center = start + along * dir + rng.Uniform(-3, 3) * side +
                                 Eigen::Vector3d(0, 0, rng.Uniform(1.9, 2.3));
  const double yaw = (c % 2 == 0 ? 1 : -1) * rng.Uniform(30, 60) * deg;
  const double pitch = rng.Uniform(3, 10) * deg;
  const Eigen::Vector3d heading = std::cos(yaw) * dir + std::sin(yaw) * side;
  const Eigen::Vector3d look =
      std::cos(pitch) * heading + std::sin(pitch) * Eigen::Vector3d::UnitZ();
  return LookAt(center, center + look, Eigen::Vector3d::UnitZ());
}

}  // namespace

SynthCityReport SynthesizeCity(const SynthCityOptions& options) {
  if (options.out_dir.empty()) ThrowError("synth --city: no output folder given");
  if (options.num_buildings < 1 || options.num_buildings > 10000000 || options.num_cameras < -1 ||
      options.texture_long_side < 8 || options.image_width < 16 || options.image_height < 16 ||
      !(options.focal_px > 0)) {
    ThrowError(
        "synth --city: invalid options (buildings 1 to 10^7, cameras, texture size >= 8, "
        "image size, focal)");
  }
  CheckOutputFolder(options.out_dir, "synth --out");
  const Eigen::Vector3d offset(options.origin_easting, options.origin_northing,
                               options.ground_height);
  const CityLayout layout = Layout(options.num_buildings);
  SynthCityReport report;
  report.extent_x_m = layout.blocks_x * kPitchX;
  report.extent_y_m = layout.blocks_y * kPitchY;

  std::map<std::string, TexturedFace> faces;
  nlohmann::json facades_json = nlohmann::json::array();
  Progress progress("synth --city", options.num_buildings);
  const Eigen::Vector2d st[4] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
  for (int b = 0; b < options.num_buildings; ++b) {
    progress.Update(b);
    // Each building draws from its own stream: the city of N buildings is
    // the first N buildings of any larger one.
    Rand rng(MixSeed(options.seed, 0xC17E, static_cast<uint64_t>(b)));
    const int block = b / (2 * kPerRow), slot = b % (2 * kPerRow);
    const int bx = block % layout.blocks_x, by = block / layout.blocks_x;
    const int row = slot / kPerRow, k = slot % kPerRow;
    const double x0 = bx * kPitchX + k * kSlotM + rng.Uniform(0, 1.5);
    const double width = rng.Uniform(12.0, kSlotM - 1.5 - (x0 - bx * kPitchX - k * kSlotM));
    const double depth = rng.Uniform(9.0, kRowDepthM);
    const double height = Millimetres(rng.Uniform(7.0, 28.0));
    // Row 0 stands on the block's south street, row 1 on its north street.
    const double setback = rng.Uniform(0, 1.0);
    const double y_street = by * kPitchY + (row == 0 ? setback : kBlockY - setback);
    const double y_back = row == 0 ? y_street + depth : y_street - depth;
    const double xa = Millimetres(x0), xb = Millimetres(x0 + width);
    const double ya = Millimetres(std::min(y_street, y_back)),
                 yb = Millimetres(std::max(y_street, y_back));
    // Counter-clockwise seen from above, so each wall's ring normal points out.
    const Eigen::Vector2d foot[4] = {{xa, ya}, {xb, ya}, {xb, yb}, {xa, yb}};
    char building_id[64];
    std::snprintf(building_id, sizeof(building_id), "city_s%llu_b%07d",
                  static_cast<unsigned long long>(options.seed), b);
    for (int w = 0; w < 4; ++w) {
      const Eigen::Vector2d& p = foot[w];
      const Eigen::Vector2d& q = foot[(w + 1) % 4];
      TexturedFace face;
      face.name = std::string(building_id) + "_w" + std::to_string(w) + ".jpg";
      const Eigen::Vector3d local[4] = {
          {p.x(), p.y(), 0}, {q.x(), q.y(), 0}, {q.x(), q.y(), height}, {p.x(), p.y(), height}};
      for (int v = 0; v <= 4; ++v) {
        face.xyz.push_back(offset + local[v % 4]);
        face.st.push_back(st[v % 4]);
      }
      const double wall_width = (q - p).norm();
      char dir[64];
      std::snprintf(dir, sizeof(dir), "facade/city/block%05d", block);
      const std::string rel = std::string(dir) + "/" + face.name;
      if (options.write_textures) {
        WriteImageRGB(JoinPath(options.out_dir, rel),
                      PaintWall(wall_width, height, options.texture_long_side, rng));
      }
      const Eigen::Vector3d normal = RingNormal(face.xyz);
      facades_json.push_back({{"name", face.name},
                              {"building_id", building_id},
                              {"type", "WallSurface"},
                              {"texture", rel},
                              {"normal", {normal.x(), normal.y(), normal.z()}},
                              {"area_m2", wall_width * height},
                              {"vertices", face.xyz.size()}});
      faces.emplace_hint(faces.end(), face.name, std::move(face));
      ++report.walls;
    }
    ++report.buildings;
  }
  progress.Update(options.num_buildings);
  progress.Finish();

  // Cameras: along the east-west streets (south of each block row, and
  // north of the last), then the north-south ones, evenly spaced.
  const int num_cameras = options.num_cameras >= 0
                              ? options.num_cameras
                              : std::max(1, static_cast<int>(options.num_buildings / 2.5));
  std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>> streets;  // start, direction
  const double len_x = layout.blocks_x * kPitchX, len_y = layout.blocks_y * kPitchY;
  for (int r = 0; r <= layout.blocks_y; ++r) {
    streets.emplace_back(offset + Eigen::Vector3d(-kStreetM / 2, r * kPitchY - kStreetM / 2, 0),
                         Eigen::Vector3d::UnitX());
  }
  for (int col = 0; col <= layout.blocks_x; ++col) {
    streets.emplace_back(offset + Eigen::Vector3d(col * kPitchX - kStreetM / 2, -kStreetM / 2, 0),
                         Eigen::Vector3d::UnitY());
  }
  const double total = (layout.blocks_y + 1) * len_x + (layout.blocks_x + 1) * len_y;
  Eigen::Matrix3d k = Eigen::Matrix3d::Identity();
  k(0, 0) = k(1, 1) = options.focal_px;
  k(0, 2) = (options.image_width - 1) * 0.5;
  k(1, 2) = (options.image_height - 1) * 0.5;
  std::string cameras_text;
  Rand rng(MixSeed(options.seed, 0xCA3E));
  for (int c = 0; c < num_cameras; ++c) {
    double s = (c + 0.5) * total / num_cameras;
    size_t i = 0;
    for (; i + 1 < streets.size(); ++i) {
      const double len = streets[i].second.x() != 0 ? len_x : len_y;
      if (s < len) break;
      s -= len;
    }
    const Rigid3d pose = StreetCamera(streets[i].first, streets[i].second, s, c, rng);
    char name[64];
    std::snprintf(name, sizeof(name), "car/city/cam%07d.jpg", c);
    cameras_text += FormatCameraLine(name, k, pose, options.image_width, options.image_height);
  }
  report.cameras = num_cameras;
  WriteFileAtomic(JoinPath(options.out_dir, "cameras.txt"), cameras_text);
  WriteFileAtomic(JoinPath(options.out_dir, "facades.json"), facades_json.dump(1) + "\n");
  // Last: a facades folder is complete once it has texture_coords.json.
  WriteFileAtomic(JoinPath(options.out_dir, "texture_coords.json"), FormatTextureCoords(faces));
  return report;
}

}  // namespace citymatch
