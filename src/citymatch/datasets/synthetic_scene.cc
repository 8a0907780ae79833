// The procedural street scene (`citymatch synth --procedural`): buildings
// with procedural facades along both sides of a street, a car camera
// driving along it.
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>

#include "citymatch/citygml/texture_coords_io.h"
#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/log.h"
#include "citymatch/core/progress.h"
#include "citymatch/datasets/synthetic.h"
#include "citymatch/datasets/synthetic_internal.h"
#include "citymatch/datasets/tum_facade.h"
#include "citymatch/geometry/polygon.h"
#include "citymatch/geometry/pose_io.h"
#include "citymatch/geometry/rigid3d.h"
#include "citymatch/image/image.h"

namespace citymatch {

using synthetic_internal::FacadeDesign;
using synthetic_internal::kClosingTolerance;
using synthetic_internal::kNearPlane;
using synthetic_internal::MixSeed;
using synthetic_internal::PaintFacade;
using synthetic_internal::ProceduralBuilding;
using synthetic_internal::Rand;
using synthetic_internal::RandomDesign;
using synthetic_internal::RenderResult;
using synthetic_internal::RenderView;
using synthetic_internal::SceneFace;
using synthetic_internal::SeedPlane;
using synthetic_internal::ViewGeometry;
using synthetic_internal::WriteProceduralModel;

namespace {

// A street wall: the wall rectangle covers the whole texture, corner for
// corner: bottom-left (s, t) = (0, 0), top-right (1, 1).
struct Building {
  std::string rel_path;
  TexturedFace face;
  cv::Mat texture;
  Eigen::Vector2d footprint[4];  // local, counter-clockwise seen from above
  double height = 0;
  double east_end = 0;  // local x (m) of the wall's east end
};

// Millimetre vertices, as city models store them: the CityGML and CityJSON
// copies of the scene (CityJSON quantises to its transform) then hold the
// very same coordinates as texture_coords.json.
double Millimetres(double v) { return std::round(v * 1000.0) / 1000.0; }

void CheckOptions(const SynthProceduralOptions& options) {
  if (options.out_dir.empty()) ThrowError("synth --procedural: no output folder given");
  if (options.num_buildings < 1 || options.num_cameras < 1 || options.image_width < 16 ||
      options.image_height < 16 || !(options.focal_px > 0) || options.texture_long_side < 64) {
    ThrowError("synth --procedural: invalid options (buildings, cameras, image size, focal)");
  }
}

// Building b on side b % 2 (0: north side, faces south; 1: south side,
// faces north), starting at *cursor (local x, m), which moves on past it.
// Writes its texture and renders from what readers will load.
Building MakeBuilding(const SynthProceduralOptions& options, const Eigen::Vector3d& offset, int b,
                      double* cursor, Rand& rng) {
  const int side = b % 2;
  const FacadeDesign design = RandomDesign(rng);
  Building bld;
  char name[64];
  std::snprintf(name, sizeof(name), "synth_s%llu_bldg%02d.jpg",
                static_cast<unsigned long long>(options.seed), b);
  bld.rel_path = std::string("facade/procedural/") + name;
  bld.face.name = name;
  const cv::Mat tex = PaintFacade(design, options.texture_long_side, rng);
  const std::string tex_path = JoinPath(options.out_dir, bld.rel_path);
  WriteImageRGB(tex_path, tex);
  bld.texture = LoadImageRGB(tex_path);

  const double y = Millimetres((side == 0 ? 1 : -1) * (8.0 + rng.Uniform(0, 1.0)));
  const double xa = Millimetres(*cursor), xb = Millimetres(xa + design.Width());
  *cursor = xb + rng.Uniform(0.0, 2.5);
  bld.east_end = xb;
  // Seen from the street the wall's left end is west on the north side and
  // east on the south side.
  const double left = side == 0 ? xa : xb, right = side == 0 ? xb : xa;
  const double h = Millimetres(design.Height());
  const Eigen::Vector3d local[4] = {{left, y, 0}, {right, y, 0}, {right, y, h}, {left, y, h}};
  // The box behind the street wall; edge 0 of the footprint is the wall.
  const double depth = side == 0 ? 10.0 : -10.0;
  bld.footprint[0] = {left, y};
  bld.footprint[1] = {right, y};
  bld.footprint[2] = {right, y + depth};
  bld.footprint[3] = {left, y + depth};
  bld.height = h;
  const Eigen::Vector2d st[4] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
  for (int k = 0; k <= 4; ++k) {
    bld.face.xyz.push_back(offset + local[k % 4]);
    bld.face.st.push_back(st[k % 4]);
  }
  return bld;
}

// Boxes along both sides of a street running east (+x); only the
// street-facing wall is textured. *street_end: the easternmost wall end.
std::vector<Building> MakeBuildings(const SynthProceduralOptions& options,
                                    const Eigen::Vector3d& offset, Rand& rng, double* street_end) {
  std::vector<Building> buildings;
  double cursor[2] = {rng.Uniform(0, 3), rng.Uniform(0, 3)};
  *street_end = 0;
  for (int b = 0; b < options.num_buildings; ++b) {
    buildings.push_back(MakeBuilding(options, offset, b, &cursor[b % 2], rng));
    *street_end = std::max(*street_end, buildings.back().east_end);
  }
  return buildings;
}

std::vector<SceneFace> SceneFaces(const std::vector<Building>& buildings) {
  std::vector<SceneFace> faces;
  for (const Building& b : buildings) {
    SceneFace f;
    std::string why;
    if (!SeedPlane(b.face, &f.plane, &why)) ThrowError("synth --procedural: " + why);
    f.texture = &b.texture;
    f.ring = OpenRingWithin(b.face.xyz, kClosingTolerance);
    faces.push_back(f);
  }
  return faces;
}

Eigen::Matrix3d CarIntrinsics(const SynthProceduralOptions& options) {
  Eigen::Matrix3d k = Eigen::Matrix3d::Identity();
  k(0, 0) = options.focal_px;
  k(1, 1) = options.focal_px;
  k(0, 2) = (options.image_width - 1) * 0.5;
  k(1, 2) = (options.image_height - 1) * 0.5;
  return k;
}

// Camera c of a car driving east, ~2 m high, looking forward-left and
// forward-right in turn, with yaw/pitch/roll jitter.
Rigid3d CarPose(const SynthProceduralOptions& options, const Eigen::Vector3d& offset,
                double street_end, int c, Rand& rng) {
  const double deg = M_PI / 180.0;
  const double frac =
      options.num_cameras > 1 ? static_cast<double>(c) / (options.num_cameras - 1) : 0.5;
  const Eigen::Vector3d center =
      offset + Eigen::Vector3d(-4.0 + frac * (street_end - 6.0), rng.Uniform(-1.5, 1.5),
                               rng.Uniform(1.9, 2.3));
  const double heading = (c % 2 == 0 ? 1 : -1) * rng.Uniform(30, 55) * deg + rng.Gauss(2 * deg);
  const double pitch = rng.Uniform(4, 10) * deg;
  const Eigen::Vector3d dir(std::cos(pitch) * std::cos(heading),
                            std::cos(pitch) * std::sin(heading), std::sin(pitch));
  Rigid3d cam_from_world = LookAt(center, center + dir, Eigen::Vector3d::UnitZ());
  const Eigen::Matrix3d roll =
      Eigen::AngleAxisd(rng.Gauss(1.0 * deg), Eigen::Vector3d::UnitZ()).toRotationMatrix();
  cam_from_world.rotation = roll * cam_from_world.rotation;
  cam_from_world.translation = -(cam_from_world.rotation * center);
  return cam_from_world;
}

// What the cameras have produced so far.
struct ProceduralOutput {
  SynthReport report;
  std::vector<TumPair> pairs;
  std::map<std::string, TexturedFace> faces;
  std::string cameras_text;
};

// Renders camera c and adds a pair for every wall wholly in front of it that
// covers min_coverage of the image; the image is written with its first pair.
void AddCamera(const SynthProceduralOptions& options, const std::vector<Building>& buildings,
               const std::vector<SceneFace>& faces, int c, const Eigen::Matrix3d& k,
               const Rigid3d& cam_from_world, ProceduralOutput* out) {
  SynthReport& report = out->report;
  ViewGeometry view;
  view.K = k;
  view.R = cam_from_world.rotation;
  view.t = cam_from_world.translation;
  view.width = options.image_width;
  view.height = options.image_height;
  const RenderResult res =
      RenderView(faces, view, MixSeed(options.seed, 1000 + c), options.photometric);
  char name[64];
  std::snprintf(name, sizeof(name), "car/procedural/cam%03d.jpg", c);
  const double pixels = static_cast<double>(view.width) * view.height;
  bool image_written = false;
  for (size_t f = 0; f < faces.size(); ++f) {
    // A pair needs its whole ring in front of the camera: evaluation
    // projects the ring, and a wall cut by the image plane is a poor pair.
    bool ring_in_front = true;
    for (const Eigen::Vector3d& x : faces[f].ring) {
      ring_in_front = ring_in_front && (cam_from_world * x).z() > kNearPlane;
    }
    if (!ring_in_front) {
      ++report.skipped_other;
      continue;
    }
    const double coverage = res.visible_pixels[f] / pixels;
    if (coverage < options.min_coverage) {
      ++report.skipped_coverage;
      continue;
    }
    if (options.max_pairs > 0 && report.written >= options.max_pairs) break;
    if (!image_written) {
      WriteImageRGB(JoinPath(options.out_dir, name), res.image);
      image_written = true;
      out->cameras_text += FormatCameraLine(name, k, cam_from_world, view.width, view.height);
    }
    TumPair p;
    p.facade_path = buildings[f].rel_path;
    p.image_path = name;
    p.K = k;
    p.cam_from_world = cam_from_world;
    out->pairs.push_back(p);
    out->faces[buildings[f].face.name] = buildings[f].face;
    ++report.written;
    char buf[160];
    std::snprintf(buf, sizeof(buf), "%s: %s covers %.3f", name, buildings[f].face.name.c_str(),
                  coverage);
    report.messages.push_back(buf);
  }
}

// The street as a city model, then cameras.txt, texture_coords.json and
// pairs.txt (last: it marks completion).
void WriteOutputs(const SynthProceduralOptions& options, const Eigen::Vector3d& offset,
                  const std::vector<Building>& buildings, ProceduralOutput* out) {
  // Every building's entry is written (a texture without a pair is harmless
  // and keeps facade/ and texture_coords.json consistent).
  for (const Building& b : buildings) out->faces[b.face.name] = b.face;
  std::vector<ProceduralBuilding> model_buildings;
  for (size_t b = 0; b < buildings.size(); ++b) {
    ProceduralBuilding pb;
    char id[64];
    std::snprintf(id, sizeof(id), "synth_s%llu_bldg%02d",
                  static_cast<unsigned long long>(options.seed), static_cast<int>(b));
    pb.id = id;
    for (int k = 0; k < 4; ++k) pb.footprint[k] = buildings[b].footprint[k];
    pb.height = buildings[b].height;
    pb.texture = &buildings[b].texture;
    model_buildings.push_back(pb);
  }
  WriteProceduralModel(options.out_dir, offset, model_buildings);
  WriteFileAtomic(JoinPath(options.out_dir, "cameras.txt"), out->cameras_text);
  WriteFileAtomic(JoinPath(options.out_dir, "texture_coords.json"),
                  FormatTextureCoords(out->faces));
  WriteFileAtomic(JoinPath(options.out_dir, "pairs.txt"), FormatTumPairs(out->pairs));
}

}  // namespace

SynthReport SynthesizeProcedural(const SynthProceduralOptions& options) {
  CheckOptions(options);
  CheckOutputFolder(options.out_dir, "synth --out");
  Rand rng(MixSeed(options.seed, 0xFACADE));
  const Eigen::Vector3d offset(options.origin_easting, options.origin_northing,
                               options.ground_height);
  double street_end = 0;
  const std::vector<Building> buildings = MakeBuildings(options, offset, rng, &street_end);
  const std::vector<SceneFace> faces = SceneFaces(buildings);
  const Eigen::Matrix3d k = CarIntrinsics(options);
  ProceduralOutput out;
  Progress progress("synth --procedural", options.num_cameras);
  for (int c = 0; c < options.num_cameras; ++c) {
    progress.Update(c);
    if (options.max_pairs > 0 && out.report.written >= options.max_pairs) break;
    const Rigid3d cam_from_world = CarPose(options, offset, street_end, c, rng);
    AddCamera(options, buildings, faces, c, k, cam_from_world, &out);
  }
  progress.Update(options.num_cameras);
  progress.Finish();
  WriteOutputs(options, offset, buildings, &out);
  LogInfo("synth --procedural: wrote " + std::to_string(out.report.written) + " pairs to " +
          options.out_dir);
  return out.report;
}

}  // namespace citymatch
