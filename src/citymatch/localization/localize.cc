#include "citymatch/localization/localize.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <opencv2/calib3d.hpp>

#include "citymatch/cache/feature_cache.h"
#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/log.h"
#include "citymatch/core/timer.h"
#include "citymatch/estimation/absolute_pose.h"
#include "citymatch/estimation/absolute_pose_covariance.h"
#include "citymatch/geometry/polygon.h"
#include "citymatch/image/image.h"
#include "citymatch/matching/render_match.h"
#include "citymatch/rendering/renderer.h"
#include "citymatch/viz/match_image.h"
#include "citymatch/viz/plot.h"
#include "citymatch/viz/render_overlay.h"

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
                  {"render", seconds_render},
                  {"total", seconds_total}};
  j["reference"] = reference;
  if (reference != "texture") {
    j["render_rounds"] = render_rounds;
    j["converged"] = converged;
    j["render_start_offset_m"] = {render_start_offset.x(), render_start_offset.y(),
                                  render_start_offset.z()};
  } else {
    j["rotation_deg"] = rotation_deg;
  }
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

// The facades a localization matches against: those with a texture, and,
// with a prior, near it and facing it.
struct Candidates {
  std::vector<std::string> names;
  std::vector<Eigen::Vector3d> normals, points;  // one ring point each
};

Candidates SelectCandidates(const FacadeSet& facades, const LocalizeOptions& options) {
  Candidates c;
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
    c.names.push_back(name);
    c.normals.push_back(normal);
    c.points.push_back(ring[0]);
  }
  return c;
}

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
// The image turned clockwise by `deg` (0, 90, 180, 270).
cv::Mat TurnImage(const cv::Mat& image, int deg) {
  if (deg == 0) return image;
  cv::Mat out;
  cv::rotate(image, out,
             deg == 90    ? cv::ROTATE_90_CLOCKWISE
             : deg == 180 ? cv::ROTATE_180
                          : cv::ROTATE_90_COUNTERCLOCKWISE);
  return out;
}

// The pixel of the original w x h image that pixel p of the image turned
// clockwise by `deg` shows.
Eigen::Vector2d UnturnPixel(const Eigen::Vector2d& p, int deg, int w, int h) {
  switch (deg) {
    case 90:
      return {p.y(), h - 1 - p.x()};
    case 180:
      return {w - 1 - p.x(), h - 1 - p.y()};
    case 270:
      return {w - 1 - p.y(), p.x()};
    default:
      return p;
  }
}

class FacadeMatcher {
 public:
  // `rotation_deg`: the camera image is matched turned clockwise by this
  // much; keypoints come back in the original image.
  // `method` and `cache` are shared by the turns of one image (a texture is
  // extracted once).
  FacadeMatcher(const LocalizeOptions& options, const FacadeSet& facades, const Camera& camera,
                const cv::Mat& image, int rotation_deg, const Method& method, FeatureCache& cache)
      : options_(options),
        facades_(facades),
        camera_(camera),
        image_(image),
        rotation_deg_(rotation_deg),
        turned_(TurnImage(image, rotation_deg)),
        method_(&method),
        cache_(cache) {
    if (method_->needs_ground_truth() && options.ground_truth == nullptr) {
      ThrowError("localize: method " + options.method + " needs ground truth (test use only)");
    }
    if (method_->sparse()) {
      if (rotation_deg == 0) {
        camera_features_ = cache_.Get(
            options.image_path, [&] { return image_; }, *method_);
      } else {
        // The cache is keyed by the file: a turned image is extracted here.
        auto entry = std::make_shared<FeatureCache::Entry>();
        Timer t;
        entry->features = method_->Extract(turned_);
        entry->extract_seconds = t.ElapsedSeconds();
        camera_features_ = entry;
      }
      seconds_extract += camera_features_->extract_seconds;
    }
  }

  // The matches of facade `name` (all of them, for the picture); appends the
  // verified ones to `pool` with facade index `index`; returns how many lay
  // inside the polygon.
  int MatchFacade(const std::string& name, int index, PairMatches* pm, PooledCorrespondences* pool);

  double seconds_extract = 0.0, seconds_match = 0.0;

 private:
  PairMatches MatchTexture(const std::string& name, const cv::Mat& texture);

  const LocalizeOptions& options_;
  const FacadeSet& facades_;
  const Camera& camera_;
  const cv::Mat& image_;
  const int rotation_deg_;
  const cv::Mat turned_;
  const Method* method_;
  FeatureCache& cache_;
  std::shared_ptr<const FeatureCache::Entry> camera_features_;
};

PairMatches FacadeMatcher::MatchTexture(const std::string& name, const cv::Mat& texture) {
  const std::string tex_path = facades_.ImagePath(name);
  PairMatches pm;
  if (method_->sparse()) {
    const auto tf = cache_.Get(
        tex_path, [&] { return texture; }, *method_);
    seconds_extract += tf->extract_seconds;
    Timer mt;
    pm.matches = method_->MatchFeatures(tf->features, camera_features_->features);
    seconds_match += mt.ElapsedSeconds();
    pm.keypoints0 = tf->features.keypoints;
    pm.keypoints1 = camera_features_->features.keypoints;
    for (Eigen::Vector2d& p : pm.keypoints1) {
      p = UnturnPixel(p, rotation_deg_, image_.cols, image_.rows);
    }
    return pm;
  }
  PairGroundTruth gt;
  gt.face = &facades_.faces.at(name);
  gt.texture_width = texture.cols;
  gt.texture_height = texture.rows;
  gt.camera = camera_;
  if (options_.ground_truth) gt.cam_from_world = *options_.ground_truth;
  if (rotation_deg_ != 0 && method_->needs_ground_truth()) {
    ThrowError("localize: --rotations cannot be used with method " + options_.method);
  }
  Timer mt;
  pm = method_->MatchPair(texture, turned_, &gt);
  seconds_match += mt.ElapsedSeconds();
  for (Eigen::Vector2d& p : pm.keypoints1) {
    p = UnturnPixel(p, rotation_deg_, image_.cols, image_.rows);
  }
  return pm;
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

int FacadeMatcher::MatchFacade(const std::string& name, int index, PairMatches* pm,
                               PooledCorrespondences* pool) {
  const TexturedFace& face = facades_.faces.at(name);
  const cv::Mat tex = LoadImageRGB(facades_.ImagePath(name));
  *pm = MatchTexture(name, tex);
  // Texture pixels outside the wall polygon (textures are rectangles,
  // rings need not be) have no world point.
  std::vector<Eigen::Vector2d> ring_px;
  for (const Eigen::Vector2d& st : face.st) ring_px.push_back(PixelFromSt(st, tex.cols, tex.rows));
  const TextureMapping mapping = TextureMapping::Seed(face);
  std::vector<cv::Point2d> src, dst;
  for (const Match& m : pm->matches) {
    const Eigen::Vector2d& t = pm->keypoints0[m.i0];
    if (!InsidePolygon2d(ring_px, t)) continue;
    src.emplace_back(t.x(), t.y());
    dst.emplace_back(pm->keypoints1[m.i1].x(), pm->keypoints1[m.i1].y());
  }
  const std::vector<uchar> keep = VerifyOnPlane(src, dst, options_);
  for (size_t i = 0; i < src.size(); ++i) {
    if (!keep[i]) continue;
    pool->points2d.emplace_back(dst[i].x, dst[i].y);
    pool->points3d.push_back(
        mapping.WorldFromPixel(Eigen::Vector2d(src[i].x, src[i].y), tex.cols, tex.rows));
    pool->facade.push_back(index);
  }
  return static_cast<int>(src.size());
}

// The matches of the facade with most inliers (then most matches), green
// where they reproject within the threshold under the accepted pose (all
// red when there is none).
void WritePicture(const LocalizeOptions& options, const FacadeSet& facades, const Camera& camera,
                  const cv::Mat& image, const Candidates& candidates,
                  const std::vector<PairMatches>& kept, const LocalizeResult& result) {
  size_t best = 0;
  for (size_t f = 0; f < result.facades.size(); ++f) {
    const auto score = [&](size_t k) {
      return std::make_pair(result.facades[k].inliers, result.facades[k].matches);
    };
    if (score(f) > score(best)) best = f;
  }
  std::vector<bool> flags;
  const PairMatches& pm = kept[best];
  const TexturedFace& face = facades.faces.at(candidates.names[best]);
  const cv::Mat tex = LoadImageRGB(facades.ImagePath(candidates.names[best]));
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
  dm.title = options.method + " | " + candidates.names[best];
  dm.metric = result.success
                  ? Fmt("localized, %.0f inliers, rmse %.2f px", result.num_inliers, result.rmse_px)
                  : "failed: " + result.reason;
  WriteImageRGB(options.viz_file,
                DrawMatches(tex, image, pm.keypoints0, pm.keypoints1, pm.matches, flags, dm));
}

}  // namespace

MethodOptions LocalizeMethodOptions(const LocalizeOptions& options) {
  MethodOptions o = options.method_options;
  if (o.resize < 0) o.resize = ReferenceResize(options.method, Benchmark::kTum);
  return o;
}

namespace {

// One pass of the texture reference with the image turned by `rotation_deg`.
LocalizeResult LocalizeTexturesOnce(const LocalizeOptions& options, const FacadeSet& facades,
                                    const Camera& camera, const cv::Mat& image,
                                    const Candidates& candidates, int rotation_deg,
                                    const Method& method, FeatureCache& cache,
                                    std::vector<PairMatches>* kept) {
  FacadeMatcher matcher(options, facades, camera, image, rotation_deg, method, cache);
  PooledCorrespondences corr;
  kept->assign(candidates.names.size(), PairMatches());
  std::vector<int> matched(candidates.names.size(), 0);
  for (size_t f = 0; f < candidates.names.size(); ++f) {
    matched[f] = matcher.MatchFacade(candidates.names[f], static_cast<int>(f), &(*kept)[f], &corr);
  }
  LocalizeResult result = LocalizeFromCorrespondences(corr, candidates.names, candidates.normals,
                                                      candidates.points, camera, options);
  for (size_t f = 0; f < result.facades.size() && f < matched.size(); ++f) {
    result.facades[f].verified = result.facades[f].matches;
    result.facades[f].matches = matched[f];
  }
  result.seconds_extract = matcher.seconds_extract;
  result.seconds_match = matcher.seconds_match;
  result.rotation_deg = rotation_deg;
  return result;
}

// Accepted beats failed; then more inliers.
bool Better(const LocalizeResult& a, const LocalizeResult& b) {
  if (a.success != b.success) return a.success;
  return a.num_inliers > b.num_inliers;
}

LocalizeResult LocalizeTextures(const LocalizeOptions& options, const FacadeSet& facades,
                                const Camera& camera, const cv::Mat& image) {
  const Candidates candidates = SelectCandidates(facades, options);
  LocalizeResult result;
  if (candidates.names.empty()) {
    return Fail(result, options.has_prior ? "no candidate facade within the prior radius "
                                            "facing the prior position"
                                          : "the facades folder holds no facade");
  }
  const MethodOptions method_options = LocalizeMethodOptions(options);
  const std::unique_ptr<Method> method = CreateMethod(options.method, method_options);
  FeatureCache cache(options.feature_cache_dir, MethodConfigString(options.method, method_options));
  std::vector<PairMatches> kept;
  double extract = 0, match = 0;
  for (int k = 0; k < options.rotations; ++k) {
    std::vector<PairMatches> k_kept;
    LocalizeResult r = LocalizeTexturesOnce(options, facades, camera, image, candidates, 90 * k,
                                            *method, cache, &k_kept);
    extract += r.seconds_extract;
    match += r.seconds_match;
    if (k == 0 || Better(r, result)) {
      result = std::move(r);
      kept = std::move(k_kept);
    }
  }
  result.seconds_extract = extract;
  result.seconds_match = match;
  result.num_candidates = static_cast<int>(candidates.names.size());
  if (!options.viz_file.empty()) {
    WritePicture(options, facades, camera, image, candidates, kept, result);
  }
  return result;
}

// The render reference: render at the prior, match, verify per face, PnP;
// re-render at the estimate until it stops moving.
class RenderLocalizer {
 public:
  RenderLocalizer(const LocalizeOptions& options, const FacadeSet& facades, const Camera& camera,
                  const cv::Mat& image)
      : options_(options),
        camera_(camera),
        image_(image),
        model_ptr_(options.render_model
                       ? options.render_model
                       : std::make_shared<const RenderModel>(LoadRenderModel(facades))),
        model_(*model_ptr_) {
    MethodOptions mo = LocalizeMethodOptions(options);
    match_options_.max_side = mo.resize;  // the crops are capped at the reference size
    mo.resize = 0;
    method_ = CreateMethod(options.method, mo);
    if (method_->needs_ground_truth()) {
      ThrowError("localize: method " + options.method +
                 " needs ground truth; it cannot match "
                 "renders");
    }
  }

  // Renders from `start` (the prior, or another estimate).
  LocalizeResult Run(const Rigid3d& start);
  void WritePicture(const LocalizeResult& result) const;

 private:
  LocalizeResult Round(const Rendering& rendering);

  const LocalizeOptions& options_;
  const Camera& camera_;
  const cv::Mat& image_;
  const std::shared_ptr<const RenderModel> model_ptr_;
  const RenderModel& model_;
  std::unique_ptr<Method> method_;
  RenderMatchOptions match_options_;
  cv::Rect crop_;  // of the first round
  ImageCropFeatures image_features_;
  double seconds_extract_ = 0, seconds_match_ = 0, seconds_render_ = 0;
};

LocalizeResult RenderLocalizer::Round(const Rendering& rendering) {
  RenderMatchOptions match_options = match_options_;
  match_options.crop = crop_;
  const RenderCorrespondences rc =
      MatchImageToRendering(*method_, image_, model_, rendering, match_options, &image_features_);
  crop_ = rc.crop;  // later rounds match in the same crop: the image is extracted once
  seconds_extract_ += rc.matches.extract_seconds;
  seconds_match_ += rc.matches.match_seconds;
  // The textured faces in view are the facades of this round.
  std::vector<int> slot(model_.faces().size(), -1);
  std::vector<std::string> names;
  std::vector<Eigen::Vector3d> normals, points;
  for (size_t f = 0; f < model_.faces().size(); ++f) {
    const RenderFace& face = model_.faces()[f];
    if (!face.textured() || rendering.visible_pixels[f] == 0) continue;
    slot[f] = static_cast<int>(names.size());
    names.push_back(face.name);
    normals.push_back(face.normal);
    points.push_back(face.ring[0] + model_.offset());
  }
  // Per face, the render -> image homography verifies the matches.
  PooledCorrespondences pool;
  std::vector<int> matched(names.size(), 0);
  for (size_t f = 0; f < slot.size(); ++f) {
    if (slot[f] < 0) continue;
    std::vector<cv::Point2d> src, dst;
    std::vector<size_t> idx;
    for (size_t i = 0; i < rc.face.size(); ++i) {
      if (rc.face[i] != static_cast<int>(f)) continue;
      src.emplace_back(rc.render_points[i].x(), rc.render_points[i].y());
      dst.emplace_back(rc.image_points[i].x(), rc.image_points[i].y());
      idx.push_back(i);
    }
    matched[slot[f]] = static_cast<int>(src.size());
    const std::vector<uchar> keep = VerifyOnPlane(src, dst, options_);
    for (size_t k = 0; k < idx.size(); ++k) {
      if (!keep[k]) continue;
      pool.points2d.push_back(rc.image_points[idx[k]]);
      pool.points3d.push_back(rc.world_points[idx[k]]);
      pool.facade.push_back(slot[f]);
    }
  }
  LocalizeResult r;
  if (names.empty()) {
    r = Fail(r, "no textured facade in view at the prior");
  } else {
    r = LocalizeFromCorrespondences(pool, names, normals, points, camera_, options_);
  }
  for (size_t f = 0; f < r.facades.size() && f < matched.size(); ++f) {
    r.facades[f].verified = r.facades[f].matches;
    r.facades[f].matches = matched[f];
  }
  r.num_candidates = static_cast<int>(names.size());
  return r;
}

LocalizeResult RenderLocalizer::Run(const Rigid3d& start) {
  // The crop of the first run is kept by later runs from other starts (a
  // sigma or so away): the image is extracted once per localization.
  seconds_extract_ = seconds_match_ = seconds_render_ = 0;
  Rigid3d at = start;
  LocalizeResult best;
  bool accepted = false;
  for (int round = 0; round < options_.max_render_rounds; ++round) {
    Timer t;
    Rendering rendering = RenderView(model_, camera_, at);
    seconds_render_ += t.ElapsedSeconds();
    LocalizeResult r = Round(rendering);
    r.render_rounds = round + 1;
    if (!r.success) {
      // A later round that fails keeps the pose of the one before.
      if (!accepted) best = r;
      break;
    }
    const double moved_m = (r.center - at.Center()).norm();
    const double moved_deg = RotationErrorDeg(r.cam_from_world.rotation, at.rotation);
    at = r.cam_from_world;
    best = r;
    accepted = true;
    if (moved_m < options_.converged_m && moved_deg < options_.converged_deg) {
      best.converged = true;
      break;
    }
  }
  best.reference = "render";
  best.seconds_extract = seconds_extract_;
  best.seconds_match = seconds_match_;
  best.seconds_render = seconds_render_;
  return best;
}

void RenderLocalizer::WritePicture(const LocalizeResult& result) const {
  const Rendering at_prior = RenderView(model_, camera_, options_.prior_cam_from_world);
  cv::Mat edges = image_.clone();
  const int thick = std::max(2, image_.cols / 600);
  DrawModelEdges(model_, camera_, options_.prior_cam_from_world, kOutlierColor, thick, &edges);
  std::vector<Panel> panels = {{image_, "image"}, {at_prior.image, "render at the prior"}};
  if (result.success) {
    DrawModelEdges(model_, camera_, result.cam_from_world, kInlierColor, thick, &edges);
    panels.push_back(
        {RenderView(model_, camera_, result.cam_from_world).image, "render at the estimate"});
  } else {
    panels.push_back({cv::Mat(), "no estimate: " + result.reason});
  }
  char title[200];
  std::snprintf(title, sizeof(title), "%s: prior (red)%s", options_.method.c_str(),
                result.success ? ", estimate (green)" : "");
  panels.push_back({edges, title});
  WritePngRGB(options_.viz_file, PanelGrid(panels, 2, 2400));
}

}  // namespace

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
  LocalizeResult result;
  if (reference == "render") {
    RenderLocalizer renderer(options, facades, camera, image);
    result = renderer.Run(options.prior_cam_from_world);
    const double step =
        options.prior_search_m < 0 ? options.prior_radius_m / 3.0 : options.prior_search_m;
    // The prior's view can differ too much from the image (metres along
    // the view change the scale; up and down the visible floors).
    const Eigen::Vector3d offsets[] = {{0, 0, -1}, {0, 0, 1}, {-1, 0, 0},
                                       {1, 0, 0},  {0, 1, 0}, {0, -1, 0}};
    for (const Eigen::Vector3d& axis : offsets) {
      if (result.success || !(step > 0)) break;
      const Rigid3d& p = options.prior_cam_from_world;
      // Moving the centre by d (camera axes) changes t by -d.
      const Rigid3d start(p.rotation, p.translation - step * axis);
      LocalizeResult r = renderer.Run(start);
      if (!r.success) continue;
      r.render_start_offset = step * axis;
      r.seconds_extract += result.seconds_extract;
      r.seconds_match += result.seconds_match;
      r.seconds_render += result.seconds_render;
      result = r;
    }
    if (!result.success && options.render_fallback_to_texture) {
      LocalizeOptions texture = options;
      texture.viz_file.clear();
      const LocalizeResult first = LocalizeTextures(texture, facades, camera, image);
      if (first.success) {
        LocalizeResult refined = renderer.Run(first.cam_from_world);
        refined.seconds_extract += first.seconds_extract;
        refined.seconds_match += first.seconds_match;
        if (refined.success) {
          refined.reference = "texture+render";
          result = refined;
        } else {
          result = first;
          result.reference = "texture";
        }
      }
    }
    if (!options.viz_file.empty()) renderer.WritePicture(result);
  } else {
    result = LocalizeTextures(options, facades, camera, image);
  }
  result.seconds_total = total.ElapsedSeconds();
  if (result.success && !options.out_file.empty()) {
    WriteFileAtomic(options.out_file, result.ToJson().dump(2) + "\n");
  }
  return result;
}

}  // namespace citymatch
