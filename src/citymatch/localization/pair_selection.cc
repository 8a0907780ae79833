#include "citymatch/localization/pair_selection.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <iterator>
#include <limits>
#include <memory>
#include <opencv2/imgproc.hpp>

#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/log.h"
#include "citymatch/geometry/polygon.h"

namespace citymatch {
namespace {

// Camera coordinates of the open ring, computed relative to vertex 0 so the
// 1e6 world magnitudes cancel exactly once.
std::vector<Eigen::Vector3d> RingInCamera(const std::vector<Eigen::Vector3d>& open,
                                          const Rigid3d& cam_from_world) {
  std::vector<Eigen::Vector3d> cam;
  if (open.empty()) return cam;
  const Eigen::Vector3d c0 = cam_from_world * open[0];
  for (const Eigen::Vector3d& x : open) cam.push_back(cam_from_world.rotation * (x - open[0]) + c0);
  return cam;
}

std::vector<Eigen::Vector2d> ProjectPinhole(const std::vector<Eigen::Vector3d>& cam,
                                            const Eigen::Matrix3d& k) {
  std::vector<Eigen::Vector2d> img;
  for (const Eigen::Vector3d& x : cam) {
    const Eigen::Vector3d p = k * x;
    img.emplace_back(p.x() / p.z(), p.y() / p.z());
  }
  return img;
}

}  // namespace

VisibleMeasure ParseVisibleMeasure(const std::string& name) {
  if (name == "facade") return VisibleMeasure::kFacadeFraction;
  if (name == "image") return VisibleMeasure::kImageCoverage;
  ThrowError("unknown visible measure '" + name + "' (expected facade or image)");
}

FacadeVisibility ComputeFacadeVisibility(const std::vector<Eigen::Vector3d>& ring,
                                         const Camera& camera, const Rigid3d& cam_from_world) {
  FacadeVisibility v;
  const std::vector<Eigen::Vector3d> open = OpenRing(ring);
  if (open.size() < 3) return v;
  const Eigen::Vector3d center = cam_from_world.Center();
  v.distance_m = DistanceToPolygon(open, center);
  const Eigen::Vector3d normal = RingNormal(open);
  v.view_angle_deg = AngleBetweenDeg(normal, center - RingCentroid(open));
  const std::vector<Eigen::Vector3d> cam = RingInCamera(open, cam_from_world);
  v.whole_ring_in_front = std::all_of(cam.begin(), cam.end(), [](const Eigen::Vector3d& x) {
    return x.z() > kVisibilityNearPlane;
  });
  const std::vector<Eigen::Vector3d> clipped = ClipPolygonNearPlane(cam, kVisibilityNearPlane);
  if (clipped.size() < 3) return v;
  v.partly_in_front = true;
  v.min_depth_m = v.max_depth_m = clipped[0].z();
  for (const Eigen::Vector3d& x : clipped) {
    v.min_depth_m = std::min(v.min_depth_m, x.z());
    v.max_depth_m = std::max(v.max_depth_m, x.z());
  }
  const std::vector<Eigen::Vector2d> img = ProjectPinhole(clipped, camera.K);
  v.projected_area_px = std::abs(SignedArea2d(img));
  v.image_polygon = ClipPolygonToBox(img, -0.5, -0.5, camera.width - 0.5, camera.height - 0.5);
  v.in_image_area_px = std::abs(SignedArea2d(v.image_polygon));
  v.visible_area_px = v.in_image_area_px;
  v.facade_fraction = v.projected_area_px > 0 ? v.visible_area_px / v.projected_area_px : 0.0;
  v.image_coverage = v.visible_area_px / (static_cast<double>(camera.width) * camera.height);
  return v;
}

CandidateSearch ParseCandidateSearch(const std::string& name) {
  if (name == "index") return CandidateSearch::kIndex;
  if (name == "brute-force") return CandidateSearch::kBruteForce;
  ThrowError("unknown candidate search '" + name + "' (expected index or brute-force)");
}

std::vector<FaceOcclusion> ComputeOcclusion(const std::vector<std::vector<Eigen::Vector3d>>& rings,
                                            const Camera& camera, const Rigid3d& cam_from_world,
                                            int raster_long_side) {
  std::vector<int> all(rings.size());
  for (size_t i = 0; i < rings.size(); ++i) all[i] = static_cast<int>(i);
  return ComputeOcclusion(rings, all, camera, cam_from_world, raster_long_side);
}

std::vector<FaceOcclusion> ComputeOcclusion(const std::vector<std::vector<Eigen::Vector3d>>& rings,
                                            const std::vector<int>& subset, const Camera& camera,
                                            const Rigid3d& cam_from_world, int raster_long_side) {
  const int long_side = std::max(camera.width, camera.height);
  const double s = raster_long_side > 0 ? std::min(1.0, double(raster_long_side) / long_side) : 1.0;
  const cv::Size size(std::max(1, static_cast<int>(std::ceil(camera.width * s))),
                      std::max(1, static_cast<int>(std::ceil(camera.height * s))));
  const cv::Rect image_rect(0, 0, size.width, size.height);
  const size_t n = subset.size();
  std::vector<long> pixels(n, 0), wins(n, 0);
  const Eigen::Matrix3d k_inv = camera.K.inverse();
  // Each face's mask covers only its bounding rectangle (a whole-image mask
  // per face costs more than the face itself), drawn with the points moved
  // by whole pixels, which cv::fillPoly's fixed-point rasterisation
  // reproduces exactly.
  constexpr int kShift = 8;
  std::vector<cv::Mat> masks(n);
  std::vector<cv::Rect> rois(n);
  std::vector<Eigen::Vector3d> normals(n);
  std::vector<double> plane_d(n), z_min(n), z_max(n);
  cv::Rect used;
  for (size_t i = 0; i < n; ++i) {
    const std::vector<Eigen::Vector3d>& ring = rings[subset[i]];
    const FacadeVisibility v = ComputeFacadeVisibility(ring, camera, cam_from_world);
    if (v.image_polygon.size() < 3) continue;
    const std::vector<Eigen::Vector3d> open = OpenRing(ring);
    // Plane in camera coordinates: n . x = d.
    normals[i] = cam_from_world.rotation * RingNormal(open);
    plane_d[i] = normals[i].dot(cam_from_world * open[0]);
    z_min[i] = v.min_depth_m;
    z_max[i] = v.max_depth_m;
    std::vector<cv::Point> pts;
    int x0 = std::numeric_limits<int>::max(), y0 = x0, x1 = std::numeric_limits<int>::min(),
        y1 = x1;
    for (const Eigen::Vector2d& p : v.image_polygon) {
      const Eigen::Vector2d q = (p.array() + 0.5) * s - 0.5;  // raster pixel coordinates
      pts.emplace_back(static_cast<int>(std::lround(q.x() * (1 << kShift))),
                       static_cast<int>(std::lround(q.y() * (1 << kShift))));
      x0 = std::min(x0, pts.back().x >> kShift);
      y0 = std::min(y0, pts.back().y >> kShift);
      x1 = std::max(x1, pts.back().x >> kShift);
      y1 = std::max(y1, pts.back().y >> kShift);
    }
    const cv::Rect box = cv::Rect(x0 - 1, y0 - 1, x1 - x0 + 3, y1 - y0 + 3) & image_rect;
    if (box.empty()) continue;
    for (cv::Point& p : pts) p -= cv::Point(box.x << kShift, box.y << kShift);
    cv::Mat mask = cv::Mat::zeros(box.size(), CV_8U);
    const cv::Point* ptr = pts.data();
    const int np = static_cast<int>(pts.size());
    cv::fillPoly(mask, &ptr, &np, 1, cv::Scalar(255), cv::LINE_8, kShift);
    const cv::Rect in_mask = cv::boundingRect(mask);
    if (in_mask.empty()) continue;
    rois[i] = in_mask + box.tl();
    masks[i] = mask(in_mask);
    used = used.empty() ? rois[i] : (used | rois[i]);
  }
  if (!used.empty()) {
    // The z-buffer spans only the pixels some face covers.
    cv::Mat depth(used.size(), CV_64F, cv::Scalar(std::numeric_limits<double>::infinity()));
    cv::Mat label(used.size(), CV_32S, cv::Scalar(-1));
    for (size_t i = 0; i < n; ++i) {
      if (masks[i].empty()) continue;
      const cv::Rect& roi = rois[i];
      const Eigen::Vector3d& nrm = normals[i];
      for (int y = roi.y; y < roi.y + roi.height; ++y) {
        const uchar* m = masks[i].ptr<uchar>(y - roi.y);
        double* z = depth.ptr<double>(y - used.y);
        int* l = label.ptr<int>(y - used.y);
        for (int x = roi.x; x < roi.x + roi.width; ++x) {
          if (!m[x - roi.x]) continue;
          ++pixels[i];
          const Eigen::Vector3d ray =
              k_inv * Eigen::Vector3d((x + 0.5) / s - 0.5, (y + 0.5) / s - 0.5, 1);
          const double denom = nrm.dot(ray);
          // A grazing pixel of the polygon's own edge: its far end rather
          // than a division by ~0.
          const double zf = std::abs(denom) > 1e-12 ? plane_d[i] / denom * ray.z() : z_max[i];
          const double zc = std::min(std::max(zf, z_min[i]), z_max[i]);
          const int ux = x - used.x;
          if (zc < z[ux]) {
            z[ux] = zc;
            l[ux] = static_cast<int>(i);
          }
        }
      }
    }
    for (int y = 0; y < used.height; ++y) {
      const int* l = label.ptr<int>(y);
      for (int x = 0; x < used.width; ++x) {
        if (l[x] >= 0) ++wins[l[x]];
      }
    }
  }
  std::vector<FaceOcclusion> out(n);
  for (size_t i = 0; i < n; ++i) {
    if (pixels[i] > 0) out[i].unoccluded_fraction = static_cast<double>(wins[i]) / pixels[i];
    out[i].visible_area_px = wins[i] / (s * s);
  }
  return out;
}

std::vector<TumPair> SelectedTumPairs(const PairSelectionReport& report, const FacadeSet& facades,
                                      const std::vector<CameraListEntry>& cameras) {
  std::vector<TumPair> pairs;
  for (const SelectedPair& p : report.pairs) {
    TumPair t;
    auto it = facades.image_paths.find(p.facade);
    t.facade_path = it != facades.image_paths.end() ? it->second : "facade/" + p.facade;
    t.image_path = p.image_path;
    t.K = cameras[p.camera_index].camera.K;
    t.cam_from_world = cameras[p.camera_index].cam_from_world;
    pairs.push_back(t);
  }
  return pairs;
}

PairSelectionReport SelectPairs(const FacadeSet& facades,
                                const std::vector<CameraListEntry>& cameras,
                                const PairSelectionOptions& options) {
  PairSelectionReport report;
  report.num_cameras = static_cast<int>(cameras.size());
  report.num_facades = static_cast<int>(facades.faces.size());
  std::vector<std::string> names;
  std::vector<std::vector<Eigen::Vector3d>> rings;
  for (const auto& [name, face] : facades.faces) {
    names.push_back(name);
    rings.push_back(OpenRing(face.xyz));
  }
  const bool use_index = options.candidate_search == CandidateSearch::kIndex;
  const std::shared_ptr<const FacadeIndex> index = use_index ? FacadeIndexOf(facades) : nullptr;
  std::vector<int> all(rings.size());
  for (size_t f = 0; f < rings.size(); ++f) all[f] = static_cast<int>(f);
  const double inf = std::numeric_limits<double>::infinity();
  const double max_distance = options.max_distance_m > 0 ? options.max_distance_m : inf;
  auto measure = [&](const FacadeVisibility& x) {
    return options.visible_measure == VisibleMeasure::kImageCoverage ? x.image_coverage
                                                                     : x.facade_fraction;
  };
  for (size_t c = 0; c < cameras.size(); ++c) {
    const CameraListEntry& cam = cameras[c];
    std::vector<int> candidates;
    if (use_index) {
      candidates = index->InView(
          ViewRegion(cam.camera, cam.cam_from_world, kVisibilityNearPlane, inf, max_distance));
      report.rejected_outside_view += static_cast<long long>(rings.size() - candidates.size());
    }
    const std::vector<int>& tested = use_index ? candidates : all;
    report.visibility_tests += static_cast<long long>(tested.size());
    // Pass 1: the tests without occlusion; the survivors wait for the depth
    // test, which needs to know how deep they reach.
    std::vector<std::pair<int, FacadeVisibility>> passed;
    double deepest = 0;
    for (int f : tested) {
      FacadeVisibility v = ComputeFacadeVisibility(rings[f], cam.camera, cam.cam_from_world);
      const bool in_front =
          options.require_whole_ring_in_front ? v.whole_ring_in_front : v.partly_in_front;
      if (!in_front || v.image_polygon.size() < 3) {
        ++report.rejected_behind;
        continue;
      }
      if (options.max_distance_m > 0 && v.distance_m > options.max_distance_m) {
        ++report.rejected_distance;
        continue;
      }
      if (v.view_angle_deg > options.max_angle_deg) {
        ++report.rejected_angle;
        continue;
      }
      if (measure(v) < options.min_visible) {
        ++report.rejected_visible;
        continue;
      }
      deepest = std::max(deepest, v.max_depth_m);
      passed.emplace_back(f, std::move(v));
    }
    // Pass 2: the depth test against the faces that can cover them.
    std::vector<FaceOcclusion> occlusion;
    std::vector<int> occluders;
    if (options.occlusion && !passed.empty()) {
      if (use_index) {
        occluders = index->InView(
            ViewRegion(cam.camera, cam.cam_from_world, kVisibilityNearPlane, deepest));
        // The candidates themselves are in that region; kept even if round-off
        // said otherwise.
        std::vector<int> merged;
        std::vector<int> own;
        for (const auto& p : passed) own.push_back(p.first);
        std::set_union(occluders.begin(), occluders.end(), own.begin(), own.end(),
                       std::back_inserter(merged));
        occluders.swap(merged);
      } else {
        occluders = all;
      }
      report.occluders_rasterised += static_cast<long long>(occluders.size());
      occlusion = ComputeOcclusion(rings, occluders, cam.camera, cam.cam_from_world,
                                   options.raster_long_side);
    }
    for (auto& [f, v] : passed) {
      if (options.occlusion) {
        const size_t slot =
            std::lower_bound(occluders.begin(), occluders.end(), f) - occluders.begin();
        v.visible_area_px = occlusion[slot].visible_area_px;
        v.facade_fraction = v.projected_area_px > 0 ? v.visible_area_px / v.projected_area_px : 0;
        v.image_coverage =
            v.visible_area_px / (static_cast<double>(cam.camera.width) * cam.camera.height);
        if (measure(v) < options.min_visible) {
          ++report.rejected_occluded;
          continue;
        }
      }
      SelectedPair p;
      p.facade = names[f];
      p.image_path = cam.image_path;
      p.camera_index = static_cast<int>(c);
      p.visibility = std::move(v);
      report.pairs.push_back(std::move(p));
    }
  }
  return report;
}

PairSelectionReport RunPairsSelection(const PairSelectionOptions& options) {
  if (!(options.min_visible >= 0 && options.min_visible <= 1)) {
    ThrowError("pairs: --min-visible must be in [0, 1]");
  }
  if (!(options.max_angle_deg >= 0 && options.max_angle_deg <= 180)) {
    ThrowError("pairs: --max-angle must be in [0, 180] degrees");
  }
  const FacadeSet facades = LoadFacadeSet(options.facades_dir, /*require_images=*/false);
  const std::vector<CameraListEntry> cameras = ReadCameraList(options.cameras_file);
  // An empty selection would replace an earlier pairs file with nothing.
  if (cameras.empty()) {
    ThrowError(options.cameras_file + ": no camera lines (empty file?); " +
               (options.out_file.empty() ? std::string("nothing selected")
                                         : options.out_file + " was not written"));
  }
  PairSelectionReport report = SelectPairs(facades, cameras, options);
  if (report.pairs.empty() && !options.out_file.empty()) {
    ThrowError(options.out_file + ": not written: no facade/camera pair passed the selection (" +
               std::to_string(report.rejected_behind) + " behind, " +
               std::to_string(report.rejected_distance) + " too far, " +
               std::to_string(report.rejected_angle) + " too oblique, " +
               std::to_string(report.rejected_visible) + " too little visible, " +
               std::to_string(report.rejected_occluded) + " occluded, " +
               std::to_string(report.rejected_outside_view) + " outside the view)");
  }
  if (!options.out_file.empty()) {
    WriteFileAtomic(options.out_file, FormatTumPairs(SelectedTumPairs(report, facades, cameras)));
  }
  LogInfo("pairs: " + std::to_string(report.pairs.size()) + " pairs from " +
          std::to_string(report.num_cameras) + " cameras x " + std::to_string(report.num_facades) +
          " facades");
  return report;
}

}  // namespace citymatch
