#include "citymatch/localization/localize.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/calib3d.hpp>

#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/timer.h"
#include "citymatch/estimation/absolute_pose.h"
#include "citymatch/estimation/absolute_pose_covariance.h"
#include "citymatch/geometry/polygon.h"
#include "citymatch/geometry/pose_prior.h"
#include "citymatch/image/image.h"
#include "citymatch/localization/localize_internal.h"

namespace citymatch {
namespace localize_internal {

std::string Fmt(const char* fmt, double a, double b) {
  char buf[200];
  std::snprintf(buf, sizeof(buf), fmt, a, b);
  return buf;
}

LocalizeResult Fail(LocalizeResult r, const std::string& reason) {
  r.success = false;
  r.reason = reason;
  // Never leave a pose behind in a failed result.
  r.cam_from_world = Rigid3d();
  r.center.setZero();
  r.covariance.setZero();
  r.center_std_m.setZero();
  r.rotation_std_deg.setZero();
  return r;
}

// The matches of one plane that one homography verifies (all of them when
// the filter is off, none when too few agree).
std::vector<uchar> VerifyOnPlane(const std::vector<cv::Point2d>& src,
                                 const std::vector<cv::Point2d>& dst,
                                 const LocalizeOptions& options) {
  std::vector<uchar> keep(src.size(), 1);
  if (options.homography_threshold_px <= 0) return keep;
  if (static_cast<int>(src.size()) < std::max(4, options.min_facade_inliers)) {
    keep.assign(src.size(), 0);
    return keep;
  }
  cv::Mat mask;
  const cv::Mat h = cv::findHomography(src, dst, cv::RANSAC, options.homography_threshold_px, mask,
                                       10000, 0.9999);
  if (h.empty() || cv::countNonZero(mask) < options.min_facade_inliers) {
    keep.assign(src.size(), 0);
    return keep;
  }
  for (size_t i = 0; i < src.size(); ++i) keep[i] = mask.at<uchar>(static_cast<int>(i));
  return keep;
}

}  // namespace localize_internal

using localize_internal::Fail;
using localize_internal::Fmt;

nlohmann::json LocalizeResult::ToJson() const {
  nlohmann::json j;
  j["success"] = success;
  if (!success) {
    j["reason"] = reason;
  }
  j["num_candidates"] = num_candidates;
  j["num_correspondences"] = num_correspondences;
  nlohmann::json per = nlohmann::json::object();
  for (const FacadeLocalizeStats& f : facades) {
    per[f.name] = {
        {"matches", f.matches}, {"verified", f.verified}, {"inliers", success ? f.inliers : 0}};
  }
  j["facades"] = per;
  j["seconds"] = {{"extract", seconds_extract},
                  {"match", seconds_match},
                  {"pose", seconds_pose},
                  {"render", seconds_render},
                  {"total", seconds_total}};
  j["reference"] = reference;
  if (reference != "texture") {
    j["render_rounds"] = render_rounds;
    j["converged"] = converged;
    j["render_start_offset_m"] = Vector3Json(render_start_offset);
  } else {
    j["rotation_deg"] = rotation_deg;
  }
  if (!success) return j;
  j["cam_from_world"] = CamFromWorldJson(cam_from_world);
  j["center"] = Vector3Json(center);
  j["num_inliers"] = num_inliers;
  j["rmse_px"] = rmse_px;
  nlohmann::json cov = nlohmann::json::array();
  for (int i = 0; i < 6; ++i) {
    std::vector<double> row;
    for (int k = 0; k < 6; ++k) row.push_back(covariance(i, k));
    cov.push_back(row);
  }
  j["covariance"] = cov;
  j["covariance_parameters"] = {"rot_x_rad",  "rot_y_rad",  "rot_z_rad",
                                "center_e_m", "center_n_m", "center_u_m"};
  j["covariance_note"] =
      "rotation: left perturbation R = exp([w]x) R0 about the camera axes; centre: world axes";
  j["center_std_m"] = {center_std_m.x(), center_std_m.y(), center_std_m.z()};
  j["rotation_std_deg"] = {rotation_std_deg.x(), rotation_std_deg.y(), rotation_std_deg.z()};
  j["condition"] = condition;
  return j;
}

namespace {

// Why the inliers cannot carry a pose ("" when they can): spread in the
// image, covariance, its conditioning and standard deviations. Fills the
// covariance report and the condition of `result`.
std::string QualityFailure(const std::vector<Eigen::Vector2d>& p2,
                           const std::vector<Eigen::Vector3d>& p3, const Camera& camera,
                           const Rigid3d& pose, const LocalizeOptions& options,
                           PoseCovarianceReport* covariance, LocalizeResult* result) {
  // Spread of the inliers in the image: the smaller principal std must be
  // a fair part of the image, else the pose rests on a blob or a line.
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const Eigen::Vector2d& p : p2) mean += p;
  mean /= p2.size();
  Eigen::Matrix2d spread = Eigen::Matrix2d::Zero();
  for (const Eigen::Vector2d& p : p2) spread += (p - mean) * (p - mean).transpose();
  spread /= p2.size();
  const double minor = std::sqrt(
      std::max(0.0, Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(spread).eigenvalues()(0)));
  const double diag = std::hypot(camera.width, camera.height);
  if (minor < options.min_inlier_spread * diag) {
    return Fmt(
        "degenerate geometry: inliers span %.1f px across (need %.1f px); "
        "they lie on a line or in a tiny region",
        minor, options.min_inlier_spread * diag);
  }
  *covariance = EstimatePoseCovariance(p2, p3, camera, pose);
  const PoseCovarianceReport& cov = *covariance;
  if (!cov.valid) return "pose not trusted: " + cov.failure;
  result->condition = cov.condition;
  if (!(cov.condition <= options.max_condition)) {
    return Fmt("degenerate geometry: pose covariance is ill-conditioned (condition %.3g > %.3g)",
               cov.condition, options.max_condition);
  }
  const double c_std = cov.center_std_m.maxCoeff();
  const double r_std = cov.rotation_std_deg.maxCoeff();
  if (!(c_std <= options.max_center_std_m)) {
    return Fmt("pose not trusted: camera centre std %.3g m > %.3g m", c_std,
               options.max_center_std_m);
  }
  if (!(r_std <= options.max_rotation_std_deg)) {
    return Fmt("pose not trusted: rotation std %.3g deg > %.3g deg", r_std,
               options.max_rotation_std_deg);
  }
  return "";
}

// Why the camera centre is implausible ("" when it is not): outside the
// prior ball, or behind a facade that holds inliers (a mirrored solution
// behind a wall fits planar points too).
std::string PlausibilityFailure(const Eigen::Vector3d& center, const LocalizeResult& result,
                                const std::vector<Eigen::Vector3d>& normals,
                                const std::vector<Eigen::Vector3d>& facade_points,
                                const LocalizeOptions& options) {
  if (options.has_prior) {
    const double d = (center - options.prior_position).norm();
    if (!(d <= options.prior_radius_m)) {
      return Fmt("implausible pose: camera centre %.1f m from the prior position (radius %.1f m)",
                 d, options.prior_radius_m);
    }
  }
  if (normals.size() != result.facades.size() || facade_points.size() != result.facades.size()) {
    return "";
  }
  for (size_t f = 0; f < result.facades.size(); ++f) {
    if (result.facades[f].inliers < 4 || normals[f].squaredNorm() == 0) continue;
    if (normals[f].dot(center - facade_points[f]) <= 0) {
      return "implausible pose: the camera is behind facade " + result.facades[f].name +
             " which holds " + std::to_string(result.facades[f].inliers) + " inliers";
    }
  }
  return "";
}

RobustAbsolutePoseOptions PoseOptions(const LocalizeOptions& options) {
  RobustAbsolutePoseOptions o;
  o.pnp.ransac.estimator = ParseRobustEstimator(options.estimator);
  o.pnp.ransac.max_error = options.ransac_threshold_px;
  o.pnp.ransac.max_iterations = options.ransac_iterations;
  o.pnp.ransac.confidence = options.ransac_confidence;
  o.group_min_points = std::max(6, options.min_facade_inliers);
  if (options.has_prior) {
    // Hypotheses outside the prior ball cannot win (they would be rejected
    // afterwards and hide a plausible one).
    const Eigen::Vector3d c = options.prior_position;
    const double r = options.prior_radius_m;
    o.plausible = [c, r](const Rigid3d& pose) { return (pose.Center() - c).norm() <= r; };
  }
  return o;
}

}  // namespace

LocalizeResult LocalizeFromCorrespondences(const PooledCorrespondences& corr,
                                           const std::vector<std::string>& facade_names,
                                           const std::vector<Eigen::Vector3d>& normals,
                                           const std::vector<Eigen::Vector3d>& facade_points,
                                           const Camera& camera, const LocalizeOptions& options) {
  Timer timer;
  LocalizeResult result;
  for (const std::string& n : facade_names) result.facades.push_back({n, 0, 0});
  for (int f : corr.facade) {
    if (f >= 0 && f < static_cast<int>(result.facades.size())) ++result.facades[f].matches;
  }
  const int n = static_cast<int>(corr.points3d.size());
  result.num_correspondences = n;
  auto finish = [&](LocalizeResult r, const std::string& reason) {
    r.seconds_pose = timer.ElapsedSeconds();
    return Fail(r, reason);
  };
  if (n < options.min_inliers) {
    return finish(result, "too few matches: " + std::to_string(n) + " correspondences, need " +
                              std::to_string(options.min_inliers) + " inliers");
  }
  // The facades are the coplanar groups of the robust estimate.
  const RobustAbsolutePoseReport est = EstimateAbsolutePoseRobust(
      corr.points2d, corr.points3d, corr.facade, camera, PoseOptions(options));
  // The best fit lay outside the prior ball and nothing inside it is
  // acceptable: say so, not just that too few inliers were left.
  const auto outside_prior = [&](int inside) {
    if (est.implausible_inliers < std::max(options.min_inliers, inside + 1)) return std::string();
    const double d = (est.implausible_pose.Center() - options.prior_position).norm();
    return Fmt("implausible pose: the best fit puts the camera centre %.1f m from the prior "
               "position (radius %.1f m)",
               d, options.prior_radius_m) +
           " with " + std::to_string(est.implausible_inliers) + " inliers; within it only " +
           std::to_string(inside);
  };
  if (!est.success) {
    const std::string why = outside_prior(0);
    return finish(result, why.empty() ? "PnP + RANSAC failed: " + est.failure : why);
  }
  const Rigid3d& pose = est.cam_from_world;
  result.num_inliers = static_cast<int>(est.inliers.size());
  for (int i : est.inliers) {
    const int f = corr.facade[i];
    if (f >= 0 && f < static_cast<int>(result.facades.size())) ++result.facades[f].inliers;
  }
  if (result.num_inliers < options.min_inliers) {
    const std::string why = outside_prior(result.num_inliers);
    return finish(result, why.empty() ? "too few inliers: " + std::to_string(result.num_inliers) +
                                            " of " + std::to_string(n) + ", need " +
                                            std::to_string(options.min_inliers)
                                      : why);
  }
  std::vector<Eigen::Vector2d> p2;
  std::vector<Eigen::Vector3d> p3;
  for (int i : est.inliers) {
    p2.push_back(corr.points2d[i]);
    p3.push_back(corr.points3d[i]);
  }
  PoseCovarianceReport cov;
  std::string why = QualityFailure(p2, p3, camera, pose, options, &cov, &result);
  const Eigen::Vector3d center = pose.Center();
  if (why.empty()) why = PlausibilityFailure(center, result, normals, facade_points, options);
  if (!why.empty()) return finish(result, why);
  result.success = true;
  result.cam_from_world = pose;
  result.center = center;
  result.rmse_px = cov.rmse_px;
  result.covariance = cov.covariance;
  result.center_std_m = cov.center_std_m;
  result.rotation_std_deg = cov.rotation_std_deg;
  result.seconds_pose = timer.ElapsedSeconds();
  return result;
}

namespace {

// Camera, image and option checks; Error naming what is wrong.
cv::Mat LoadCameraImage(const LocalizeOptions& options, Camera* camera) {
  *camera = options.camera_file.empty() ? options.camera : ReadCameraJson(options.camera_file);
  if (camera->width < 1 || camera->height < 1) ThrowError("localize: camera has no image size");
  if (!FileExists(options.image_path)) ThrowError(options.image_path + ": image not found");
  cv::Mat image = LoadImageRGB(options.image_path);
  if (image.cols != camera->width || image.rows != camera->height) {
    ThrowError(options.image_path + ": image is " + std::to_string(image.cols) + "x" +
               std::to_string(image.rows) + " but the camera is " + std::to_string(camera->width) +
               "x" + std::to_string(camera->height));
  }
  if (options.has_prior && !(options.prior_radius_m > 0)) {
    ThrowError("localize: --prior-radius must be positive");
  }
  if (options.reference != "auto" && options.reference != "texture" &&
      options.reference != "render") {
    ThrowError("localize: --reference must be texture or render, got '" + options.reference + "'");
  }
  const bool render = options.reference == "render" ||
                      (options.reference == "auto" && options.has_prior_orientation);
  if (render && !options.has_prior_orientation) {
    ThrowError("localize: --reference render needs a prior with an orientation (--prior-pose)");
  }
  if (render && !IsRotation(options.prior_cam_from_world.rotation)) {
    ThrowError("localize: the prior's R is not a rotation");
  }
  if (options.rotations != 1 && options.rotations != 4) {
    ThrowError("localize: --rotations must be 1 or 4");
  }
  if (render && options.rotations != 1) {
    ThrowError(
        "localize: --rotations is for the texture reference (a render has the prior's roll)");
  }
  if (options.max_render_rounds < 1) ThrowError("localize: render rounds must be >= 1");
  return image;
}

// Matches the camera image to every candidate facade; per facade, the
// matches inside its polygon that a texture->image homography verifies go
// into the pool.

}  // namespace

MethodOptions LocalizeMethodOptions(const LocalizeOptions& options) {
  MethodOptions o = options.method_options;
  if (o.resize < 0) o.resize = ReferenceResize(options.method, Benchmark::kTum);
  return o;
}

LocalizeResult Localize(const LocalizeOptions& options) {
  Timer total;
  // A texture_coords.json may list more faces than the folder has textures
  // (the seed's lists 37, ships 10); only textured faces can be matched.
  const std::shared_ptr<const FacadeSet> loaded =
      options.facade_set ? options.facade_set
                         : std::make_shared<const FacadeSet>(
                               LoadFacadeSet(options.facades_dir, /*require_images=*/false));
  const FacadeSet& facades = *loaded;
  Camera camera;
  const cv::Mat image = LoadCameraImage(options, &camera);
  const std::string reference = options.reference == "auto"
                                    ? (options.has_prior_orientation ? "render" : "texture")
                                    : options.reference;
  LocalizeResult result =
      reference == "render" ? localize_internal::LocalizeRendered(options, facades, camera, image)
                            : localize_internal::LocalizeTextures(options, facades, camera, image);
  result.seconds_total = total.ElapsedSeconds();
  if (result.success && !options.out_file.empty()) {
    WriteFileAtomic(options.out_file, result.ToJson().dump(2) + "\n");
  }
  return result;
}

}  // namespace citymatch
