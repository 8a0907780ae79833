#pragma once

#include <string>
#include <vector>

#include "citymatch/datasets/facade_index.h"
#include "citymatch/datasets/facade_set.h"
#include "citymatch/datasets/tum_facade.h"

namespace citymatch {

// What `--min-visible F` is a fraction of.
enum class VisibleMeasure {
  // Visible projected area / projected area of the whole polygon (after
  // near-plane clipping): "F of the facade is in the image". Areas are image
  // areas (px^2), so nearer parts of an oblique wall weigh more, as they do
  // for matching.
  kFacadeFraction,
  // Visible projected area / image area: the coverage measure of
  // `synth --procedural` (min_coverage), so a selection at the generator's
  // threshold reproduces its pairs.txt.
  kImageCoverage,
};

// Parses "facade" / "image"; Error otherwise.
VisibleMeasure ParseVisibleMeasure(const std::string& name);

// Geometry of one facade polygon in one camera.
struct FacadeVisibility {
  bool whole_ring_in_front = false;  // every vertex at z > near
  bool partly_in_front = false;      // something left after near clipping
  double distance_m = 0.0;           // camera centre to the closest point of the polygon
  // Angle between the polygon's normal (Newell, ring orientation) and the
  // direction from the polygon centroid to the camera centre: 0 = head on,
  // > 90 = seen from behind.
  double view_angle_deg = 0.0;
  // Camera z range of the near-clipped polygon (0 when nothing is in front).
  double min_depth_m = 0.0, max_depth_m = 0.0;
  double projected_area_px = 0.0;  // near-clipped polygon, unbounded image plane
  double in_image_area_px = 0.0;   // ... clipped to the image (Sutherland-Hodgman)
  // Without occlusion: in_image_area_px. With occlusion: the pixels the
  // face wins in the z-buffer (the measure synth's coverage counts).
  double visible_area_px = 0.0;
  double facade_fraction = 0.0;                // visible_area / projected_area
  double image_coverage = 0.0;                 // visible_area / (width * height)
  std::vector<Eigen::Vector2d> image_polygon;  // in-image polygon, pixels
};

constexpr double kVisibilityNearPlane = 0.1;  // metres, as synth uses

// Closed-form visibility without occlusion. The image rectangle is
// [-0.5, W - 0.5] x [-0.5, H - 0.5] (pixel centres at integers). Lens
// distortion is ignored (straight edges stay straight only for a pinhole).
FacadeVisibility ComputeFacadeVisibility(const std::vector<Eigen::Vector3d>& ring,
                                         const Camera& camera, const Rigid3d& cam_from_world);

// Occlusion by depth test: every face in `rings` is rasterised with its
// per-pixel plane depth into one z-buffer (long side scaled to at most
// `raster_long_side` px; pixel-centre sampling as cv::fillPoly does it), in
// the order given; a tie goes to the earlier face. A pixel's depth is the
// plane depth clamped to the face's depth range (min_depth_m, max_depth_m):
// a boundary pixel's plane depth extrapolates beyond the face, without
// bound for a face seen edge-on. So a face wholly deeper than another's
// deepest point never takes a pixel from it, and occluders can be looked up
// in the facade index (faces in view up to the deepest candidate) with the
// very same result as rasterising every face.
struct FaceOcclusion {
  double unoccluded_fraction = 1.0;  // won pixels / rasterised pixels (1 when none)
  double visible_area_px = 0.0;      // won pixels, in image px^2 (scaled back)
};
std::vector<FaceOcclusion> ComputeOcclusion(const std::vector<std::vector<Eigen::Vector3d>>& rings,
                                            const Camera& camera, const Rigid3d& cam_from_world,
                                            int raster_long_side = 2048);
// The same for the faces rings[subset[i]] (ascending), result i for each.
std::vector<FaceOcclusion> ComputeOcclusion(const std::vector<std::vector<Eigen::Vector3d>>& rings,
                                            const std::vector<int>& subset, const Camera& camera,
                                            const Rigid3d& cam_from_world, int raster_long_side);

// How pair selection finds the facades a camera may see and, with
// occlusion, the faces that may hide them.
enum class CandidateSearch {
  // The facade index (R-tree over ring bounding boxes): facades whose box
  // meets the camera's view region (in front, inside the image's side
  // planes, within --max-distance); occluders: faces whose box meets the
  // view region up to the deepest facade that needs the depth test.
  kIndex,
  // Every facade tested with every camera, every face in the z-buffer (the
  // reference the index is tested against).
  kBruteForce,
};
CandidateSearch ParseCandidateSearch(const std::string& name);  // "index" / "brute-force"

struct PairSelectionOptions {
  std::string facades_dir;
  std::string cameras_file;
  std::string out_file;         // seed-format pairs; empty: not written
  double max_distance_m = 0.0;  // <= 0: no limit
  double min_visible = 0.02;    // see visible_measure
  double max_angle_deg = 90.0;  // 90: any front-facing view
  bool occlusion = false;
  VisibleMeasure visible_measure = VisibleMeasure::kFacadeFraction;
  // The seed pairs and synth require the whole ring in front of the camera
  // (evaluation projects the ring); off: a near-clipped polygon may pass.
  bool require_whole_ring_in_front = true;
  int raster_long_side = 2048;
  CandidateSearch candidate_search = CandidateSearch::kIndex;
};

struct SelectedPair {
  std::string facade;  // texture basename
  std::string image_path;
  int camera_index = 0;
  FacadeVisibility visibility;
};

struct PairSelectionReport {
  int num_cameras = 0;
  int num_facades = 0;
  std::vector<SelectedPair> pairs;  // camera order, then facade name order
  // Rejections, each (facade, camera) counted at its first failing test in
  // this order.
  long long rejected_behind = 0;
  long long rejected_distance = 0;
  long long rejected_angle = 0;
  long long rejected_visible = 0;
  long long rejected_occluded = 0;  // passed without occlusion, failed with it
  // kIndex: pairs whose facade box lies outside the camera's view region,
  // never tested one by one. Each would have failed as behind (or outside
  // the image) or too far, so rejected_behind + rejected_distance +
  // rejected_outside_view equals the brute force's rejected_behind +
  // rejected_distance; the other counts are the same. Always 0 for
  // kBruteForce.
  long long rejected_outside_view = 0;
  // Facade/camera pairs whose visibility was computed, and faces drawn into
  // z-buffers (summed over cameras): the work the index saves.
  long long visibility_tests = 0;
  long long occluders_rasterised = 0;
};

// The selected pairs as seed pairs-file lines: facade path below DIR (or
// facade/<basename> when the texture image is absent), camera image path,
// K and cam_from_world of the camera.
std::vector<TumPair> SelectedTumPairs(const PairSelectionReport& report, const FacadeSet& facades,
                                      const std::vector<CameraListEntry>& cameras);

// Runs the selection; writes out_file (atomically) when set. Errors for bad
// inputs name the file (see LoadFacadeSet, ReadCameraList). Texture images
// need not exist for selection, but the written pairs name their path below
// DIR when they do (otherwise facade/<basename>).
PairSelectionReport RunPairsSelection(const PairSelectionOptions& options);
PairSelectionReport SelectPairs(const FacadeSet& facades,
                                const std::vector<CameraListEntry>& cameras,
                                const PairSelectionOptions& options);

}  // namespace citymatch
