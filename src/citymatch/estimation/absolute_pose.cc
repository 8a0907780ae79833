#include "citymatch/estimation/absolute_pose.h"

#include <map>
#include <opencv2/calib3d.hpp>

#include "citymatch/core/error.h"
#include "citymatch/estimation/absolute_pose_covariance.h"
#include "citymatch/geometry/polygon.h"

namespace citymatch {
namespace {

// The correspondences as OpenCV takes them, world points centred by their
// mean in double precision.
struct CenteredProblem {
  int n = 0;
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  cv::Mat object, image, K, dist;
};

CenteredProblem Center(const std::vector<Eigen::Vector2d>& points2d,
                       const std::vector<Eigen::Vector3d>& points3d, const Camera& camera) {
  CenteredProblem p;
  p.n = static_cast<int>(points2d.size());
  p.origin = CentroidOf(points3d);
  p.object.create(p.n, 3, CV_64F);
  p.image.create(p.n, 2, CV_64F);
  for (int i = 0; i < p.n; ++i) {
    const Eigen::Vector3d d = points3d[i] - p.origin;
    p.object.at<double>(i, 0) = d.x();
    p.object.at<double>(i, 1) = d.y();
    p.object.at<double>(i, 2) = d.z();
    p.image.at<double>(i, 0) = points2d[i].x();
    p.image.at<double>(i, 1) = points2d[i].y();
  }
  p.K.create(3, 3, CV_64F);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) p.K.at<double>(r, c) = camera.K(r, c);
  if (camera.HasDistortion()) p.dist = cv::Mat(camera.distortion, true).reshape(1, 1);
  return p;
}

// solvePnPRansac (or its USAC form); false with `failure` set when no pose.
bool RunOpenCv(const CenteredProblem& p, const RansacOptions& ransac, cv::Mat* rvec, cv::Mat* tvec,
               std::vector<int>* inliers, std::string* failure) {
  bool ok = false;
  try {
    if (ransac.estimator == RobustEstimator::kRansac) {
      ok = cv::solvePnPRansac(p.object, p.image, p.K, p.dist, *rvec, *tvec, false,
                              ransac.max_iterations, static_cast<float>(ransac.max_error),
                              ransac.confidence, *inliers, cv::SOLVEPNP_ITERATIVE);
    } else {
      cv::UsacParams params;
      params.sampler = cv::SAMPLING_UNIFORM;
      params.score = cv::SCORE_METHOD_MAGSAC;
      params.loMethod = cv::LOCAL_OPTIM_SIGMA;
      params.threshold = ransac.max_error;
      params.confidence = ransac.confidence;
      params.maxIterations = ransac.max_iterations;
      cv::Mat inlier_mat;
      ok = cv::solvePnPRansac(p.object, p.image, p.K, p.dist, *rvec, *tvec, inlier_mat, params);
      inliers->clear();
      for (int i = 0; i < inlier_mat.rows * inlier_mat.cols; ++i) {
        inliers->push_back(inlier_mat.at<int>(i));
      }
    }
  } catch (const cv::Exception& e) {
    *failure = std::string("solvePnPRansac failed: ") + e.what();
    return false;
  }
  if (!ok || inliers->empty()) {
    *failure = "RANSAC found no pose";
    return false;
  }
  rvec->convertTo(*rvec, CV_64F);
  tvec->convertTo(*tvec, CV_64F);
  return true;
}

// Correspondences within the threshold and in front of the camera.
int CountInliers(const CenteredProblem& p, const cv::Mat& rv, const cv::Mat& tv, double threshold) {
  std::vector<cv::Point2d> projected;
  cv::projectPoints(p.object, rv, tv, p.K, p.dist, projected);
  cv::Mat r_mat;
  cv::Rodrigues(rv, r_mat);
  int count = 0;
  for (int i = 0; i < p.n; ++i) {
    const double z = r_mat.at<double>(2, 0) * p.object.at<double>(i, 0) +
                     r_mat.at<double>(2, 1) * p.object.at<double>(i, 1) +
                     r_mat.at<double>(2, 2) * p.object.at<double>(i, 2) + tv.at<double>(2);
    const double dx = projected[i].x - p.image.at<double>(i, 0);
    const double dy = projected[i].y - p.image.at<double>(i, 1);
    if (z > 0 && std::sqrt(dx * dx + dy * dy) < threshold) ++count;
  }
  return count;
}

// Local optimisation and refinement on the RANSAC inliers (see the header).
void Polish(const CenteredProblem& p, const std::vector<int>& inliers, const RansacOptions& ransac,
            cv::Mat* rvec, cv::Mat* tvec) {
  if (inliers.size() < 4 || (!ransac.local_optimization && !ransac.refine)) return;
  cv::Mat obj_in(static_cast<int>(inliers.size()), 3, CV_64F);
  cv::Mat img_in(static_cast<int>(inliers.size()), 2, CV_64F);
  for (size_t j = 0; j < inliers.size(); ++j) {
    p.object.row(inliers[j]).copyTo(obj_in.row(static_cast<int>(j)));
    p.image.row(inliers[j]).copyTo(img_in.row(static_cast<int>(j)));
  }
  if (ransac.local_optimization) {
    cv::Mat rv2, tv2;
    bool ok2 = false;
    try {
      ok2 = cv::solvePnP(obj_in, img_in, p.K, p.dist, rv2, tv2, false, cv::SOLVEPNP_SQPNP);
    } catch (const cv::Exception&) {
      ok2 = false;
    }
    if (ok2) {
      rv2.convertTo(rv2, CV_64F);
      tv2.convertTo(tv2, CV_64F);
      if (CountInliers(p, rv2, tv2, ransac.max_error) >
          CountInliers(p, *rvec, *tvec, ransac.max_error)) {
        *rvec = rv2;
        *tvec = tv2;
      }
    }
  }
  if (ransac.refine) {
    cv::Mat rv = rvec->clone(), tv = tvec->clone();
    cv::solvePnPRefineLM(obj_in, img_in, p.K, p.dist, rv, tv);
    // Levenberg-Marquardt from a poor start can leave the basin; keep the
    // refinement only when it does not lose inliers (checked only with local
    // optimisation, as the reference path has no such check).
    if (!ransac.local_optimization || CountInliers(p, rv, tv, ransac.max_error) >=
                                          CountInliers(p, *rvec, *tvec, ransac.max_error)) {
      *rvec = rv;
      *tvec = tv;
    }
  }
}

void CheckInput(const std::vector<Eigen::Vector2d>& points2d,
                const std::vector<Eigen::Vector3d>& points3d, const AbsolutePoseOptions& options) {
  if (points2d.size() != points3d.size()) {
    ThrowError("EstimateAbsolutePose: " + std::to_string(points2d.size()) + " 2D points but " +
               std::to_string(points3d.size()) + " 3D points");
  }
  if (!(options.ransac.max_error > 0)) {
    ThrowError("EstimateAbsolutePose: RANSAC threshold must be > 0, got " +
               std::to_string(options.ransac.max_error));
  }
  for (size_t i = 0; i < points2d.size(); ++i) {
    if (!points2d[i].allFinite() || !points3d[i].allFinite()) {
      ThrowError("EstimateAbsolutePose: correspondence " + std::to_string(i) +
                 " has a non-finite coordinate");
    }
  }
}

}  // namespace

const std::vector<double>& AbsolutePoseSweepThresholds() {
  static const std::vector<double> kThresholds = {4, 8, 12, 20, 30};
  return kThresholds;
}

AbsolutePoseReport EstimateAbsolutePose(const std::vector<Eigen::Vector2d>& points2d,
                                        const std::vector<Eigen::Vector3d>& points3d,
                                        const Camera& camera, const AbsolutePoseOptions& options) {
  CheckInput(points2d, points3d, options);
  AbsolutePoseReport report;
  const int n = static_cast<int>(points2d.size());
  report.inlier_mask.assign(n, 0);
  if (n < std::max(options.min_matches, 4)) {
    report.failure = "too few matches (" + std::to_string(n) + " < " +
                     std::to_string(std::max(options.min_matches, 4)) + ")";
    return report;
  }
  const CenteredProblem p = Center(points2d, points3d, camera);
  report.origin = p.origin;
  cv::Mat rvec, tvec;
  std::vector<int> inliers;
  if (!RunOpenCv(p, options.ransac, &rvec, &tvec, &inliers, &report.failure)) return report;
  Polish(p, inliers, options.ransac, &rvec, &tvec);
  const Eigen::Vector3d r(rvec.at<double>(0), rvec.at<double>(1), rvec.at<double>(2));
  const Eigen::Vector3d t(tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2));
  if (!r.allFinite() || !t.allFinite()) {
    report.failure = "PnP returned a non-finite pose";
    return report;
  }
  const Eigen::Matrix3d rotation = RotationFromAngleAxis(r);
  report.translation_centered = t;
  // x_cam = R (X - o) + t  =>  translation in world = t - R o.
  report.cam_from_world = Rigid3d(rotation, t - rotation * report.origin);
  for (int idx : inliers) report.inlier_mask[idx] = 1;
  report.num_inliers = static_cast<int>(inliers.size());
  std::vector<cv::Point2d> projected;
  cv::projectPoints(p.object, rvec, tvec, p.K, p.dist, projected);
  for (int i = 0; i < n; ++i) {
    const double dx = projected[i].x - p.image.at<double>(i, 0);
    const double dy = projected[i].y - p.image.at<double>(i, 1);
    // Points behind the camera never count.
    const Eigen::Vector3d x_cam = rotation * (points3d[i] - report.origin) + t;
    if (x_cam.z() > 0 && std::sqrt(dx * dx + dy * dy) < options.ransac.max_error) {
      ++report.num_inliers_final;
    }
  }
  report.success = true;
  return report;
}

namespace {

// Correspondences within `threshold` under `pose`, in front of the camera;
// world points centred on `origin` first (x_cam = R (X - o) + R o + t).
std::vector<int> InliersUnder(const std::vector<Eigen::Vector2d>& points2d,
                              const std::vector<Eigen::Vector3d>& points3d, const Camera& camera,
                              const Rigid3d& pose, const Eigen::Vector3d& origin,
                              double threshold) {
  std::vector<int> idx;
  const Eigen::Vector3d t_c = pose * origin;
  for (size_t i = 0; i < points3d.size(); ++i) {
    const Eigen::Vector3d x = pose.rotation * (points3d[i] - origin) + t_c;
    if (!(x.z() > 0)) continue;
    if ((camera.Project(x) - points2d[i]).norm() < threshold) idx.push_back(static_cast<int>(i));
  }
  return idx;
}

template <typename T>
std::vector<T> Subset(const std::vector<T>& v, const std::vector<int>& idx) {
  std::vector<T> out;
  out.reserve(idx.size());
  for (int i : idx) out.push_back(v[i]);
  return out;
}

// The plausible hypothesis with most inliers from minimal samples (P3P on
// 4 points of the centred problem); false when none is plausible.
bool PlausibleRansac(const std::vector<Eigen::Vector2d>& points2d,
                     const std::vector<Eigen::Vector3d>& points3d, const Camera& camera,
                     const Eigen::Vector3d& origin, const RobustAbsolutePoseOptions& options,
                     Rigid3d* best, std::vector<int>* best_inliers) {
  const int n = static_cast<int>(points2d.size());
  if (n < 4) return false;
  cv::Mat k(3, 3, CV_64F);
  for (int i = 0; i < 9; ++i) k.at<double>(i / 3, i % 3) = camera.K(i / 3, i % 3);
  cv::RNG rng(options.seed);
  const double th = options.pnp.ransac.max_error;
  bool found = false;
  for (int it = 0; it < options.plausible_iterations; ++it) {
    int idx[4];
    for (int j = 0; j < 4; ++j) {
      bool again = true;
      while (again) {
        idx[j] = rng.uniform(0, n);
        again = false;
        for (int q = 0; q < j; ++q) again |= idx[q] == idx[j];
      }
    }
    std::vector<cv::Point3d> obj;
    std::vector<cv::Point2d> img;
    for (int j : idx) {
      const Eigen::Vector3d x = points3d[j] - origin;
      obj.emplace_back(x.x(), x.y(), x.z());
      img.emplace_back(points2d[j].x(), points2d[j].y());
    }
    cv::Mat rvec, tvec;
    bool ok = false;
    try {
      ok = cv::solvePnP(obj, img, k, camera.distortion, rvec, tvec, false, cv::SOLVEPNP_AP3P);
    } catch (const cv::Exception&) {
      ok = false;
    }
    if (!ok) continue;
    const Eigen::Matrix3d r = RotationFromAngleAxis(
        Eigen::Vector3d(rvec.at<double>(0), rvec.at<double>(1), rvec.at<double>(2)));
    const Eigen::Vector3d t(tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2));
    if (!r.allFinite() || !t.allFinite()) continue;
    const Rigid3d pose(r, t - r * origin);
    if (!options.plausible(pose)) continue;
    std::vector<int> inl = InliersUnder(points2d, points3d, camera, pose, origin, th);
    if (!found || inl.size() > best_inliers->size()) {
      *best = pose;
      *best_inliers = std::move(inl);
      found = true;
    }
  }
  return found;
}

}  // namespace

RobustAbsolutePoseReport EstimateAbsolutePoseRobust(const std::vector<Eigen::Vector2d>& points2d,
                                                    const std::vector<Eigen::Vector3d>& points3d,
                                                    const std::vector<int>& groups,
                                                    const Camera& camera,
                                                    const RobustAbsolutePoseOptions& options) {
  if (groups.size() != points2d.size())
    ThrowError("EstimateAbsolutePoseRobust: one group per point");
  RobustAbsolutePoseReport out;
  const AbsolutePoseReport est = EstimateAbsolutePose(points2d, points3d, camera, options.pnp);
  if (!est.success) {
    out.failure = est.failure;
    return out;
  }
  const double th = options.pnp.ransac.max_error;
  const Eigen::Vector3d origin = CentroidOf(points3d);
  Rigid3d pose = est.cam_from_world;
  std::vector<int> inliers = InliersUnder(points2d, points3d, camera, pose, origin, th);
  const auto plausible = [&](const Rigid3d& p) {
    return !options.plausible || options.plausible(p);
  };
  if (options.plausible) {
    if (!plausible(pose)) {
      out.implausible_inliers = static_cast<int>(inliers.size());
      out.implausible_pose = pose;
      inliers.clear();
    }
    Rigid3d alt;
    std::vector<int> alt_inliers;
    if (PlausibleRansac(points2d, points3d, camera, origin, options, &alt, &alt_inliers) &&
        alt_inliers.size() > inliers.size()) {
      pose = alt;
      inliers = std::move(alt_inliers);
    }
    if (inliers.empty()) {
      out.failure = "no plausible pose hypothesis";
      return out;
    }
  }
  std::map<int, std::vector<int>> by_group;
  for (size_t i = 0; i < groups.size(); ++i) by_group[groups[i]].push_back(static_cast<int>(i));
  for (const auto& [group, idx] : by_group) {
    if (static_cast<int>(idx.size()) < options.group_min_points) continue;
    AbsolutePoseOptions one = options.pnp;
    one.ransac.max_iterations = options.group_max_iterations;
    const AbsolutePoseReport r =
        EstimateAbsolutePose(Subset(points2d, idx), Subset(points3d, idx), camera, one);
    if (!r.success) continue;
    if (!plausible(r.cam_from_world)) continue;
    std::vector<int> cand = InliersUnder(points2d, points3d, camera, r.cam_from_world, origin, th);
    if (cand.size() > inliers.size()) {
      inliers = std::move(cand);
      pose = r.cam_from_world;
    }
  }
  for (int round = 0; round < options.refine_rounds && inliers.size() >= 6; ++round) {
    const Rigid3d refined =
        RefineAbsolutePose(Subset(points2d, inliers), Subset(points3d, inliers), camera, pose);
    if (!plausible(refined)) break;
    pose = refined;
    std::vector<int> next = InliersUnder(points2d, points3d, camera, pose, origin, th);
    const bool same = next == inliers;
    inliers = std::move(next);
    if (same) break;
  }
  out.success = true;
  out.cam_from_world = pose;
  out.inliers = std::move(inliers);
  return out;
}

}  // namespace citymatch
