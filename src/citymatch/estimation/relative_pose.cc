#include "citymatch/estimation/relative_pose.h"

#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "citymatch/core/error.h"

namespace citymatch {
namespace {

// Puts cv::theRNG() in the state a fresh thread has and restores the
// caller's state on scope exit.
class ScopedFreshRng {
 public:
  ScopedFreshRng() : saved_(cv::theRNG().state) { cv::theRNG().state = cv::RNG().state; }
  ~ScopedFreshRng() { cv::theRNG().state = saved_; }

 private:
  uint64 saved_;
};

// Pixels -> normalised image coordinates with fx fy cx cy (n x 2, double).
cv::Mat NormalizedPoints(const std::vector<Eigen::Vector2d>& points, const Eigen::Matrix3d& K) {
  cv::Mat out(static_cast<int>(points.size()), 2, CV_64F);
  for (int i = 0; i < out.rows; ++i) {
    out.at<double>(i, 0) = (points[i].x() - K(0, 2)) / K(0, 0);
    out.at<double>(i, 1) = (points[i].y() - K(1, 2)) / K(1, 1);
  }
  return out;
}

bool AllCoincide(const cv::Mat& pts) {
  for (int i = 1; i < pts.rows; ++i) {
    if (std::abs(pts.at<double>(i, 0) - pts.at<double>(0, 0)) > 1e-12 ||
        std::abs(pts.at<double>(i, 1) - pts.at<double>(0, 1)) > 1e-12) {
      return false;
    }
  }
  return true;
}

}  // namespace

const std::vector<double>& RelativePoseSweepThresholds() {
  static const std::vector<double> kThresholds = {0.5, 1.0, 1.5, 2.0, 2.5, 3.0};
  return kThresholds;
}

RelativePoseReport EstimateRelativePose(const std::vector<Eigen::Vector2d>& points0,
                                        const std::vector<Eigen::Vector2d>& points1,
                                        const Eigen::Matrix3d& K0, const Eigen::Matrix3d& K1,
                                        const RelativePoseOptions& options) {
  RelativePoseReport report;
  const int n = static_cast<int>(points0.size());
  report.inlier_mask.assign(n, 0);
  if (points1.size() != points0.size()) {
    report.failure = "point counts differ";
    return report;
  }
  if (n < std::max(options.min_matches, 5)) {
    report.failure = "fewer than " + std::to_string(std::max(options.min_matches, 5)) +
                     " matches (" + std::to_string(n) + ")";
    return report;
  }
  if (!(options.ransac.max_error > 0)) {
    report.failure = "RANSAC threshold must be > 0";
    return report;
  }
  const double f_mean = (K0(0, 0) + K0(1, 1) + K1(0, 0) + K1(1, 1)) / 4.0;
  const double threshold = options.ransac.max_error / f_mean;

  const cv::Mat pts0 = NormalizedPoints(points0, K0);
  const cv::Mat pts1 = NormalizedPoints(points1, K1);
  if (!cv::checkRange(pts0) || !cv::checkRange(pts1)) {
    report.failure = "non-finite point";
    return report;
  }

  // Points that all coincide in one image constrain nothing: OpenCV still
  // returns essential matrices (and recoverPose counts every point), so the
  // pose would be arbitrary. The reference pipeline never sees such input
  // on real pairs; here it is a failure, not a pose.
  if (AllCoincide(pts0) || AllCoincide(pts1)) {
    report.failure = "degenerate: all points of one image coincide";
    return report;
  }

  const cv::Mat eye = cv::Mat::eye(3, 3, CV_64F);
  const int method =
      options.ransac.estimator == RobustEstimator::kMagsac ? cv::USAC_MAGSAC : cv::RANSAC;
  ScopedFreshRng fresh_rng;
  cv::Mat e_all, mask;
  try {
    e_all = cv::findEssentialMat(pts0, pts1, eye, method, options.ransac.confidence, threshold,
                                 options.ransac.max_iterations, mask);
  } catch (const cv::Exception& e) {
    // Degenerate configurations make some OpenCV paths assert; that is a
    // failed estimate, not a program error.
    report.failure = std::string("findEssentialMat: ") + e.what();
    return report;
  }
  if (e_all.empty() || e_all.rows % 3 != 0 || mask.empty()) {
    report.failure = "no essential matrix";
    return report;
  }
  report.num_candidates = e_all.rows / 3;
  int best = 0;
  for (int k = 0; k < report.num_candidates; ++k) {
    const cv::Mat e = e_all.rowRange(3 * k, 3 * k + 3).clone();
    cv::Mat r, t;
    int count = 0;
    try {
      // `mask` is deliberately shared across candidates (see the header).
      count = cv::recoverPose(e, pts0, pts1, eye, r, t, mask);
    } catch (const cv::Exception&) {
      continue;
    }
    if (count > best) {
      best = count;
      Eigen::Matrix3d rot;
      Eigen::Vector3d trans;
      for (int i = 0; i < 3; ++i) {
        trans(i) = t.at<double>(i);
        for (int j = 0; j < 3; ++j) rot(i, j) = r.at<double>(i, j);
      }
      report.cam1_from_cam0 = Rigid3d(rot, trans);
      const cv::Mat m = mask.reshape(1, n);
      for (int i = 0; i < n; ++i) report.inlier_mask[i] = m.at<uchar>(i) > 0 ? 1 : 0;
    }
  }
  if (best == 0) {
    report.failure = "no essential matrix with points in front of both cameras";
    report.inlier_mask.assign(n, 0);
    return report;
  }
  report.success = true;
  report.num_inliers = 0;
  for (char c : report.inlier_mask) report.num_inliers += c;
  return report;
}

}  // namespace citymatch
