#pragma once

// Internals of the synthetic dataset generator, shared by synthetic.cc
// (renders from a pairs file), synthetic_scene.cc (procedural street),
// synthetic_facades.cc (procedural facade textures), synthetic_render.cc
// and synthetic_writers.cc (the street as a city model).

#include <Eigen/Core>
#include <cstdint>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "citymatch/citygml/texture_mapping.h"

namespace citymatch {
namespace synthetic_internal {

// ---------------------------------------------------------------------------
// Deterministic randomness. cv::RNG's sequence is fixed by its 64-bit state
// and does not depend on the standard library, so output is byte-identical
// across builds for the same seed.

uint64_t MixSeed(uint64_t seed, uint64_t a, uint64_t b = 0);

class Rand {
 public:
  explicit Rand(uint64_t state) : rng_(state) {}
  double Uniform(double a, double b) { return a + (b - a) * rng_.uniform(0.0, 1.0); }
  int Int(int a, int b) { return a + static_cast<int>(rng_.uniform(0, b - a + 1)); }  // [a, b]
  bool Chance(double p) { return rng_.uniform(0.0, 1.0) < p; }
  double Gauss(double sigma) { return rng_.gaussian(sigma); }
  cv::RNG& cv_rng() { return rng_; }

 private:
  cv::RNG rng_;
};

// The plane of a face: X = origin + basis (st - st_origin), from the seed's
// basis method (PROTOCOLS.md), so the rendered GT is the GT that the
// evaluation uses.
struct FacadePlane {
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  Eigen::Vector2d st_origin = Eigen::Vector2d::Zero();
  Eigen::Matrix<double, 3, 2> basis = Eigen::Matrix<double, 3, 2>::Zero();
};

// False, with the reason in *why, when the face has no seed basis.
bool SeedPlane(const TexturedFace& face, FacadePlane* plane, std::string* why);

// ---------------------------------------------------------------------------
// Rendering (synthetic_render.cc).

struct ViewGeometry {
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  // cam_from_world
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  int width = 0;
  int height = 0;
};

struct SceneFace {
  const cv::Mat* texture = nullptr;  // 8-bit RGB
  FacadePlane plane;
  std::vector<Eigen::Vector3d> ring;  // open ring, world coordinates
};

constexpr double kNearPlane = 0.1;  // metres
// A last ring vertex this close (m) to the first is its closing duplicate.
constexpr double kClosingTolerance = 1e-9;

struct ProjectedFace {
  bool in_front = false;
  double depth = 0;                    // mean camera z of the clipped ring
  std::vector<Eigen::Vector2d> image;  // clipped polygon in pixels
};

ProjectedFace ProjectFace(const SceneFace& face, const ViewGeometry& view);

// Area (px^2) of the face's projection inside the image, ignoring occlusion.
double ImageArea(const SceneFace& face, const ViewGeometry& view);

struct RenderResult {
  cv::Mat image;
  std::vector<bool> in_front;
  std::vector<long> visible_pixels;  // after occlusion by nearer faces
};

// Draws every face (painter's order, far to near) over the background. Each
// facade pixel is the texture bilinearly sampled at the exact inverse
// homography, so the GT pose maps the ring onto what is drawn.
RenderResult RenderView(const std::vector<SceneFace>& faces, const ViewGeometry& view,
                        uint64_t seed, bool photometric);

// Multi-scale value noise in [0, 1] (float): random grids upsampled with
// bicubic interpolation, so nothing repeats.
cv::Mat FractalNoise(cv::Size size, double cell_px, int octaves, Rand& rng);

// Mostly a brightness change with a little tint, so colours stay plausible.
cv::Vec3f Jitter(const cv::Vec3f& c, double amount, Rand& rng);

// ---------------------------------------------------------------------------
// Procedural facades (synthetic_facades.cc). A facade is a grid of window axes over floors, with
// a ground floor of doors and shop windows; every element is drawn with
// per-window variation (reflections, blinds, curtains, shutters, dirt), so
// the texture repeats as real facades do without being periodic.

struct FacadeDesign {
  int floors = 4;
  int columns = 4;
  double margin = 1.2;   // m, left/right of the outer window axes
  double spacing = 2.8;  // m between window axes
  double ground_h = 4.0;
  double floor_h = 3.2;
  double attic_h = 1.0;
  double Width() const { return 2 * margin + columns * spacing; }
  double Height() const { return ground_h + floors * floor_h + attic_h; }
};

FacadeDesign RandomDesign(Rand& rng);
// An 8-bit RGB texture of the design, `long_side` pixels on its long side.
cv::Mat PaintFacade(const FacadeDesign& design, int long_side, Rand& rng);

// ---------------------------------------------------------------------------
// The procedural street as a textured city model (synthetic_writers.cc), written the way producers
// write them: one texture atlas shared by all street walls (shelf packed,
// 2 px gaps, black fill), a CityGML 2.0 file with one ParameterizedTexture
// targeting every textured polygon, and a CityJSON 2.0 file with the same
// atlas (millimetre transform). Polygon ids follow the CityJSON reader's
// "<object>_g<geometry>_s<surface>" scheme so both files give the same ids.

struct ProceduralBuilding {
  std::string id;
  Eigen::Vector2d footprint[4];  // local; edge 0 is the textured street wall
  double height = 0;
  const cv::Mat* texture = nullptr;
};

// Writes OUT/model/appearance/atlas_0.jpg, OUT/model/procedural.gml and
// OUT/model/procedural.city.json; `offset` is the world position of the
// buildings' local origin.
void WriteProceduralModel(const std::string& out_dir, const Eigen::Vector3d& offset,
                          const std::vector<ProceduralBuilding>& buildings);

}  // namespace synthetic_internal
}  // namespace citymatch
