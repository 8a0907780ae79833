#include "citymatch/localization/localize.h"

#include <Eigen/Dense>
#include <algorithm>
#include <map>
#include <cmath>
#include <cstdio>
#include <opencv2/calib3d.hpp>

#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/log.h"
#include "citymatch/core/timer.h"
#include "citymatch/estimation/absolute_pose.h"
#include "citymatch/estimation/absolute_pose_covariance.h"
#include "citymatch/eval/pair_runner.h"
#include "citymatch/geometry/polygon.h"
#include "citymatch/image/image.h"
#include "citymatch/viz/match_image.h"

namespace citymatch {
namespace {

std::string Fmt(const char* fmt, double a, double b = 0) {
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

// Correspondences within `threshold` under `pose`, in front of the camera.
std::vector<int> InliersUnder(const PooledCorrespondences& c, const Camera& camera,
                              const Rigid3d& pose, const Eigen::Vector3d& origin,
                              double threshold) {
  std::vector<int> idx;
  const Eigen::Vector3d t_c = pose * origin;  // x_cam = R (X - o) + R o + t
  for (size_t i = 0; i < c.points3d.size(); ++i) {
    const Eigen::Vector3d x = pose.rotation * (c.points3d[i] - origin) + t_c;
    if (!(x.z() > 0)) continue;
    if ((camera.Project(x) - c.points2d[i]).norm() < threshold) idx.push_back(static_cast<int>(i));
  }
  return idx;
}

}  // namespace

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
                  {"total", seconds_total}};
  if (!success) return j;
  std::vector<double> r, t;
  for (int i = 0; i < 9; ++i) r.push_back(cam_from_world.rotation(i / 3, i % 3));
  for (int i = 0; i < 3; ++i) t.push_back(cam_from_world.translation(i));
  j["cam_from_world"] = {{"R", r}, {"t", t}};
  j["center"] = {center.x(), center.y(), center.z()};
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
  AbsolutePoseOptions pnp;
  pnp.ransac_threshold_px = options.ransac_threshold_px;
  pnp.max_iterations = options.ransac_iterations;
  pnp.confidence = options.ransac_confidence;
  pnp.refine = true;
  pnp.verify_final_pose = true;
  pnp.estimator = options.estimator;
  const AbsolutePoseReport est = EstimateAbsolutePose(corr.points2d, corr.points3d, camera, pnp);
  if (!est.success) return finish(result, "PnP + RANSAC failed: " + est.failure);

  // Inliers under the refitted pose, then least squares on them; twice, so
  // the inlier set and the pose agree.
  const Eigen::Vector3d origin = CentroidOf(corr.points3d);
  Rigid3d pose = est.cam_from_world;
  std::vector<int> inliers = InliersUnder(corr, camera, pose, origin, options.ransac_threshold_px);
  // Each facade is a plane, and for coplanar points a pose exists that puts
  // them all BEHIND the camera with the same projections; RANSAC (which
  // checks no cheirality) can settle on it. The per-facade verified sets are
  // nearly outlier-free, so a planar fit on each is a second hypothesis;
  // the pose with most inliers in front of the camera wins.
  {
    std::map<int, std::vector<int>> by_facade;
    for (int i = 0; i < n; ++i) by_facade[corr.facade[i]].push_back(i);
    for (const auto& [f, idx] : by_facade) {
      if (static_cast<int>(idx.size()) < std::max(6, options.min_facade_inliers)) continue;
      std::vector<Eigen::Vector2d> p2;
      std::vector<Eigen::Vector3d> p3;
      for (int i : idx) {
        p2.push_back(corr.points2d[i]);
        p3.push_back(corr.points3d[i]);
      }
      AbsolutePoseOptions one = pnp;
      one.max_iterations = 200;
      const AbsolutePoseReport r = EstimateAbsolutePose(p2, p3, camera, one);
      if (!r.success) continue;
      std::vector<int> cand =
          InliersUnder(corr, camera, r.cam_from_world, origin, options.ransac_threshold_px);
      if (cand.size() > inliers.size()) {
        inliers = std::move(cand);
        pose = r.cam_from_world;
      }
    }
  }
  for (int round = 0; round < 3 && static_cast<int>(inliers.size()) >= 6; ++round) {
    std::vector<Eigen::Vector2d> p2;
    std::vector<Eigen::Vector3d> p3;
    for (int i : inliers) {
      p2.push_back(corr.points2d[i]);
      p3.push_back(corr.points3d[i]);
    }
    pose = RefineAbsolutePose(p2, p3, camera, pose);
    const std::vector<int> next =
        InliersUnder(corr, camera, pose, origin, options.ransac_threshold_px);
    const bool same = next == inliers;
    inliers = next;
    if (same) break;
  }
  result.num_inliers = static_cast<int>(inliers.size());
  for (int i : inliers) {
    const int f = corr.facade[i];
    if (f >= 0 && f < static_cast<int>(result.facades.size())) ++result.facades[f].inliers;
  }
  if (result.num_inliers < options.min_inliers) {
    return finish(result, "too few inliers: " + std::to_string(result.num_inliers) + " of " +
                              std::to_string(n) + ", need " + std::to_string(options.min_inliers));
  }
  std::vector<Eigen::Vector2d> p2;
  std::vector<Eigen::Vector3d> p3;
  for (int i : inliers) {
    p2.push_back(corr.points2d[i]);
    p3.push_back(corr.points3d[i]);
  }
  // Spread of the inliers in the image: the smaller principal std must be
  // a fair part of the image, else the pose rests on a blob or a line.
  {
    Eigen::Vector2d mean = Eigen::Vector2d::Zero();
    for (const Eigen::Vector2d& p : p2) mean += p;
    mean /= p2.size();
    Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
    for (const Eigen::Vector2d& p : p2) cov += (p - mean) * (p - mean).transpose();
    cov /= p2.size();
    const double minor = std::sqrt(
        std::max(0.0, Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(cov).eigenvalues()(0)));
    const double diag = std::hypot(camera.width, camera.height);
    if (minor < options.min_inlier_spread * diag) {
      return finish(result, Fmt("degenerate geometry: inliers span %.1f px across (need %.1f px); "
                                "they lie on a line or in a tiny region",
                                minor, options.min_inlier_spread * diag));
    }
  }
  const PoseCovarianceReport cov = EstimatePoseCovariance(p2, p3, camera, pose);
  if (!cov.valid) return finish(result, "pose not trusted: " + cov.failure);
  result.condition = cov.condition;
  if (!(cov.condition <= options.max_condition)) {
    return finish(result, Fmt("degenerate geometry: pose covariance is ill-conditioned "
                              "(condition %.3g > %.3g)",
                              cov.condition, options.max_condition));
  }
  const double c_std = cov.center_std_m.maxCoeff();
  const double r_std = cov.rotation_std_deg.maxCoeff();
  if (!(c_std <= options.max_center_std_m)) {
    return finish(result, Fmt("pose not trusted: camera centre std %.3g m > %.3g m", c_std,
                              options.max_center_std_m));
  }
  if (!(r_std <= options.max_rotation_std_deg)) {
    return finish(result, Fmt("pose not trusted: rotation std %.3g deg > %.3g deg", r_std,
                              options.max_rotation_std_deg));
  }
  const Eigen::Vector3d center = pose.Center();
  if (options.has_prior) {
    const double d = (center - options.prior_position).norm();
    if (!(d <= options.prior_radius_m)) {
      return finish(result, Fmt("implausible pose: camera centre %.1f m from the prior "
                                "position (radius %.1f m)",
                                d, options.prior_radius_m));
    }
  }
  // The camera must be in front of every facade it rests on (a mirrored
  // solution behind a wall fits planar points too).
  if (normals.size() == facade_names.size() && facade_points.size() == facade_names.size()) {
    for (size_t f = 0; f < result.facades.size(); ++f) {
      if (result.facades[f].inliers < 4 || normals[f].squaredNorm() == 0) continue;
      if (normals[f].dot(center - facade_points[f]) <= 0) {
        return finish(result, "implausible pose: the camera is behind facade " +
                                  result.facades[f].name + " which holds " +
                                  std::to_string(result.facades[f].inliers) + " inliers");
      }
    }
  }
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

LocalizeResult Localize(const LocalizeOptions& options) {
  Timer total;
  // A texture_coords.json may list more faces than the folder has textures
  // (the seed's lists 37, ships 10); only textured faces can be matched.
  const FacadeSet facades = LoadFacadeSet(options.facades_dir, /*require_images=*/false);
  const Camera camera =
      options.camera_file.empty() ? options.camera : ReadCameraJson(options.camera_file);
  if (camera.width < 1 || camera.height < 1) ThrowError("localize: camera has no image size");
  if (!FileExists(options.image_path)) ThrowError(options.image_path + ": image not found");
  const cv::Mat image = LoadImageRGB(options.image_path);
  if (image.cols != camera.width || image.rows != camera.height) {
    ThrowError(options.image_path + ": image is " + std::to_string(image.cols) + "x" +
               std::to_string(image.rows) + " but the camera is " + std::to_string(camera.width) +
               "x" + std::to_string(camera.height));
  }
  if (options.has_prior && !(options.prior_radius_m > 0)) {
    ThrowError("localize: --prior-radius must be positive");
  }

  // Candidate facades.
  std::vector<std::string> names;
  std::vector<Eigen::Vector3d> normals, points;
  for (const auto& [name, face] : facades.faces) {
    if (!facades.image_paths.count(name)) continue;
    const std::vector<Eigen::Vector3d> ring = OpenRing(face.xyz);
    const Eigen::Vector3d normal = RingNormal(ring);
    if (options.has_prior) {
      if (DistanceToPolygon(ring, options.prior_position) >
          options.prior_radius_m + options.candidate_range_m) {
        continue;
      }
      // Facing: some point of the prior ball is on the facade's front side.
      if (normal.dot(options.prior_position - ring[0]) < -options.prior_radius_m) continue;
    }
    names.push_back(name);
    normals.push_back(normal);
    points.push_back(ring[0]);
  }
  const std::unique_ptr<Method> method = CreateMethod(options.method, options.method_options);
  if (method->needs_ground_truth() && options.ground_truth == nullptr) {
    ThrowError("localize: method " + options.method + " needs ground truth (test use only)");
  }
  LocalizeResult result;
  result.num_candidates = static_cast<int>(names.size());
  PooledCorrespondences corr;
  std::vector<PairMatches> kept(names.size());
  std::vector<int> matched(names.size(), 0);
  Timer timer;
  std::shared_ptr<const FeatureCache::Entry> cam_features;
  FeatureCache cache(options.feature_cache_dir,
                     MethodConfigString(options.method, options.method_options));
  if (method->sparse()) {
    cam_features = cache.Get(
        options.image_path, [&] { return image; }, *method);
    result.seconds_extract += cam_features->extract_seconds;
  }
  for (size_t f = 0; f < names.size(); ++f) {
    const TexturedFace& face = facades.faces.at(names[f]);
    const std::string tex_path = facades.ImagePath(names[f]);
    const cv::Mat tex = LoadImageRGB(tex_path);
    PairMatches pm;
    if (method->sparse()) {
      const auto tf = cache.Get(
          tex_path, [&] { return tex; }, *method);
      result.seconds_extract += tf->extract_seconds;
      Timer mt;
      pm.matches = method->MatchFeatures(tf->features, cam_features->features);
      result.seconds_match += mt.ElapsedSeconds();
      pm.keypoints0 = tf->features.keypoints;
      pm.keypoints1 = cam_features->features.keypoints;
    } else {
      PairGroundTruth gt;
      gt.face = &face;
      gt.texture_width = tex.cols;
      gt.texture_height = tex.rows;
      gt.camera = camera;
      if (options.ground_truth) gt.cam_from_world = *options.ground_truth;
      Timer mt;
      pm = method->MatchPair(tex, image, &gt);
      result.seconds_match += mt.ElapsedSeconds();
    }
    // Texture pixels outside the wall polygon (textures are rectangles,
    // rings need not be) have no world point.
    std::vector<Eigen::Vector2d> ring_px;
    for (const Eigen::Vector2d& st : face.st)
      ring_px.push_back(PixelFromSt(st, tex.cols, tex.rows));
    const TextureMapping mapping = TextureMapping::Seed(face);
    std::vector<cv::Point2d> src, dst;
    for (const Match& m : pm.matches) {
      const Eigen::Vector2d& t = pm.keypoints0[m.i0];
      if (!InsidePolygon2d(ring_px, t)) continue;
      src.emplace_back(t.x(), t.y());
      dst.emplace_back(pm.keypoints1[m.i1].x(), pm.keypoints1[m.i1].y());
    }
    matched[f] = static_cast<int>(src.size());
    std::vector<uchar> keep(src.size(), 1);
    if (options.homography_threshold_px > 0) {
      if (static_cast<int>(src.size()) < std::max(4, options.min_facade_inliers)) {
        keep.assign(src.size(), 0);
      } else {
        cv::Mat mask;
        const cv::Mat h = cv::findHomography(src, dst, cv::RANSAC, options.homography_threshold_px,
                                             mask, 10000, 0.9999);
        if (h.empty() || cv::countNonZero(mask) < options.min_facade_inliers) {
          keep.assign(src.size(), 0);
        } else {
          for (size_t i = 0; i < src.size(); ++i) keep[i] = mask.at<uchar>(static_cast<int>(i));
        }
      }
    }
    for (size_t i = 0; i < src.size(); ++i) {
      if (!keep[i]) continue;
      corr.points2d.emplace_back(dst[i].x, dst[i].y);
      corr.points3d.push_back(
          mapping.WorldFromPixel(Eigen::Vector2d(src[i].x, src[i].y), tex.cols, tex.rows));
      corr.facade.push_back(static_cast<int>(f));
    }
    kept[f] = std::move(pm);
  }
  const double extract = result.seconds_extract, match = result.seconds_match;
  if (names.empty()) {
    result = Fail(result, options.has_prior ? "no candidate facade within the prior radius "
                                              "facing the prior position"
                                            : "the facades folder holds no facade");
  } else {
    result = LocalizeFromCorrespondences(corr, names, normals, points, camera, options);
  }
  for (size_t f = 0; f < result.facades.size() && f < matched.size(); ++f) {
    result.facades[f].verified = result.facades[f].matches;
    result.facades[f].matches = matched[f];
  }
  result.seconds_extract = extract;
  result.seconds_match = match;
  result.num_candidates = static_cast<int>(names.size());
  result.seconds_total = total.ElapsedSeconds();

  if (!options.viz_file.empty() && !names.empty()) {
    size_t best = 0;
    for (size_t f = 0; f < result.facades.size(); ++f) {
      const auto score = [&](size_t k) {
        return std::make_pair(result.facades[k].inliers, result.facades[k].matches);
      };
      if (score(f) > score(best)) best = f;
    }
    // Inlier flags of the drawn facade's matches under the accepted pose
    // (all red when there is none).
    std::vector<bool> flags;
    const PairMatches& pm = kept[best];
    const TexturedFace& face = facades.faces.at(names[best]);
    const cv::Mat tex = LoadImageRGB(facades.ImagePath(names[best]));
    const TextureMapping mapping = TextureMapping::Seed(face);
    for (const Match& m : pm.matches) {
      bool ok = false;
      if (result.success) {
        const Eigen::Vector3d x =
            result.cam_from_world * mapping.WorldFromPixel(pm.keypoints0[m.i0], tex.cols, tex.rows);
        ok = x.z() > 0 &&
             (camera.Project(x) - pm.keypoints1[m.i1]).norm() < options.ransac_threshold_px;
      }
      flags.push_back(ok);
    }
    DrawMatchesOptions dm;
    dm.title = options.method + " | " + names[best];
    dm.metric = result.success ? Fmt("localized, %.0f inliers, rmse %.2f px", result.num_inliers,
                                     result.rmse_px)
                               : "failed: " + result.reason;
    const cv::Mat pic =
        DrawMatches(tex, image, pm.keypoints0, pm.keypoints1, pm.matches, flags, dm);
    WriteImageRGB(options.viz_file, pic);
  }
  if (result.success && !options.out_file.empty()) {
    WriteFileAtomic(options.out_file, result.ToJson().dump(2) + "\n");
  }
  return result;
}

}  // namespace citymatch
