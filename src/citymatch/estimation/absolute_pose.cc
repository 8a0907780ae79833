#include "citymatch/estimation/absolute_pose.h"

#include <opencv2/calib3d.hpp>

#include "citymatch/core/error.h"
#include "citymatch/geometry/polygon.h"

namespace citymatch {

const std::vector<double>& AbsolutePoseSweepThresholds() {
  static const std::vector<double> kThresholds = {4, 8, 12, 20, 30};
  return kThresholds;
}

AbsolutePoseReport EstimateAbsolutePose(const std::vector<Eigen::Vector2d>& points2d,
                                        const std::vector<Eigen::Vector3d>& points3d,
                                        const Camera& camera, const AbsolutePoseOptions& options) {
  if (points2d.size() != points3d.size()) {
    ThrowError("EstimateAbsolutePose: " + std::to_string(points2d.size()) + " 2D points but " +
               std::to_string(points3d.size()) + " 3D points");
  }
  if (!(options.ransac_threshold_px > 0)) {
    ThrowError("EstimateAbsolutePose: RANSAC threshold must be > 0, got " +
               std::to_string(options.ransac_threshold_px));
  }
  for (size_t i = 0; i < points2d.size(); ++i) {
    if (!points2d[i].allFinite() || !points3d[i].allFinite()) {
      ThrowError("EstimateAbsolutePose: correspondence " + std::to_string(i) +
                 " has a non-finite coordinate");
    }
  }
  AbsolutePoseReport report;
  const int n = static_cast<int>(points2d.size());
  report.inlier_mask.assign(n, 0);
  if (n < std::max(options.min_matches, 4)) {
    report.failure = "too few matches (" + std::to_string(n) + " < " +
                     std::to_string(std::max(options.min_matches, 4)) + ")";
    return report;
  }
  report.origin = CentroidOf(points3d);

  cv::Mat object(n, 3, CV_64F), image(n, 2, CV_64F);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d d = points3d[i] - report.origin;
    object.at<double>(i, 0) = d.x();
    object.at<double>(i, 1) = d.y();
    object.at<double>(i, 2) = d.z();
    image.at<double>(i, 0) = points2d[i].x();
    image.at<double>(i, 1) = points2d[i].y();
  }
  cv::Mat K(3, 3, CV_64F);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) K.at<double>(r, c) = camera.K(r, c);
  cv::Mat dist;
  if (camera.HasDistortion()) dist = cv::Mat(camera.distortion, true).reshape(1, 1);

  cv::Mat rvec, tvec;
  std::vector<int> inliers;
  bool ok = false;
  if (options.estimator != "opencv" && options.estimator != "magsac") {
    ThrowError("unknown absolute-pose estimator '" + options.estimator +
               "' (known: opencv, magsac)");
  }
  try {
    if (options.estimator == "opencv") {
      ok = cv::solvePnPRansac(object, image, K, dist, rvec, tvec, false, options.max_iterations,
                              static_cast<float>(options.ransac_threshold_px), options.confidence,
                              inliers, cv::SOLVEPNP_ITERATIVE);
    } else {
      cv::UsacParams params;
      params.sampler = cv::SAMPLING_UNIFORM;
      params.score = cv::SCORE_METHOD_MAGSAC;
      params.loMethod = cv::LOCAL_OPTIM_SIGMA;
      params.threshold = options.ransac_threshold_px;
      params.confidence = options.confidence;
      params.maxIterations = options.max_iterations;
      cv::Mat inlier_mat;
      ok = cv::solvePnPRansac(object, image, K, dist, rvec, tvec, inlier_mat, params);
      inliers.clear();
      for (int i = 0; i < inlier_mat.rows * inlier_mat.cols; ++i) {
        inliers.push_back(inlier_mat.at<int>(i));
      }
    }
  } catch (const cv::Exception& e) {
    report.failure = std::string("solvePnPRansac failed: ") + e.what();
    return report;
  }
  if (!ok || inliers.empty()) {
    report.failure = "RANSAC found no pose";
    return report;
  }
  rvec.convertTo(rvec, CV_64F);
  tvec.convertTo(tvec, CV_64F);
  // Correspondences within the threshold and in front of the camera.
  auto count_inliers = [&](const cv::Mat& rv, const cv::Mat& tv) {
    std::vector<cv::Point2d> projected;
    cv::projectPoints(object, rv, tv, K, dist, projected);
    cv::Mat r_mat;
    cv::Rodrigues(rv, r_mat);
    int count = 0;
    for (int i = 0; i < n; ++i) {
      const double z = r_mat.at<double>(2, 0) * object.at<double>(i, 0) +
                       r_mat.at<double>(2, 1) * object.at<double>(i, 1) +
                       r_mat.at<double>(2, 2) * object.at<double>(i, 2) + tv.at<double>(2);
      const double dx = projected[i].x - image.at<double>(i, 0);
      const double dy = projected[i].y - image.at<double>(i, 1);
      if (z > 0 && std::sqrt(dx * dx + dy * dy) < options.ransac_threshold_px) ++count;
    }
    return count;
  };
  cv::Mat obj_in(static_cast<int>(inliers.size()), 3, CV_64F);
  cv::Mat img_in(static_cast<int>(inliers.size()), 2, CV_64F);
  for (size_t j = 0; j < inliers.size(); ++j) {
    object.row(inliers[j]).copyTo(obj_in.row(static_cast<int>(j)));
    image.row(inliers[j]).copyTo(img_in.row(static_cast<int>(j)));
  }
  if (options.verify_final_pose && inliers.size() >= 4) {
    cv::Mat rv2, tv2;
    bool ok2 = false;
    try {
      ok2 = cv::solvePnP(obj_in, img_in, K, dist, rv2, tv2, false, cv::SOLVEPNP_SQPNP);
    } catch (const cv::Exception&) {
      ok2 = false;
    }
    if (ok2) {
      rv2.convertTo(rv2, CV_64F);
      tv2.convertTo(tv2, CV_64F);
      if (count_inliers(rv2, tv2) > count_inliers(rvec, tvec)) {
        rvec = rv2;
        tvec = tv2;
      }
    }
  }
  if (options.refine && inliers.size() >= 4) {
    cv::Mat rv = rvec.clone(), tv = tvec.clone();
    cv::solvePnPRefineLM(obj_in, img_in, K, dist, rv, tv);
    // Levenberg-Marquardt from a poor start can leave the basin; keep the
    // refinement only when it does not lose inliers (checked always when
    // verifying, as the reference path has no such check).
    if (!options.verify_final_pose || count_inliers(rv, tv) >= count_inliers(rvec, tvec)) {
      rvec = rv;
      tvec = tv;
    }
  }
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
  {
    std::vector<cv::Point2d> projected;
    cv::projectPoints(object, rvec, tvec, K, dist, projected);
    for (int i = 0; i < n; ++i) {
      const double dx = projected[i].x - image.at<double>(i, 0);
      const double dy = projected[i].y - image.at<double>(i, 1);
      // Points behind the camera never count.
      const Eigen::Vector3d x_cam = rotation * (points3d[i] - report.origin) + t;
      if (x_cam.z() > 0 && std::sqrt(dx * dx + dy * dy) < options.ransac_threshold_px) {
        ++report.num_inliers_final;
      }
    }
  }
  report.success = true;
  return report;
}

}  // namespace citymatch
