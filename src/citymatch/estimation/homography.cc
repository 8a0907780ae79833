#include "citymatch/estimation/homography.h"

#include <Eigen/Dense>
#include <cmath>
#include <limits>
#include <opencv2/calib3d.hpp>

#include "citymatch/core/error.h"

namespace citymatch {
namespace {

HomographyReport Failure(size_t n, const std::string& why) {
  HomographyReport r;
  r.failure = why;
  r.inlier_mask.assign(n, 0);
  return r;
}

// kornia's normalize_points: centre on the mean, scale the mean distance to
// sqrt(2) (with its 1e-8 guard).
Eigen::Matrix3d NormalizingTransform(const std::vector<Eigen::Vector2d>& points) {
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const Eigen::Vector2d& p : points) mean += p;
  mean /= static_cast<double>(points.size());
  double radius = 0.0;
  for (const Eigen::Vector2d& p : points) radius += (p - mean).norm();
  radius /= static_cast<double>(points.size());
  const double s = std::sqrt(2.0) / (radius + 1e-8);
  Eigen::Matrix3d t;
  t << s, 0, -s * mean.x(), 0, s, -s * mean.y(), 0, 0, 1;
  return t;
}

}  // namespace

HomographyReport EstimateHomographyDlt(const std::vector<Eigen::Vector2d>& points0,
                                       const std::vector<Eigen::Vector2d>& points1,
                                       const std::vector<double>& weights) {
  const size_t n = points0.size();
  if (points1.size() != n || weights.size() != n) {
    return Failure(n, "points and weights differ in count");
  }
  if (n < 4) return Failure(n, "fewer than 4 correspondences");
  const Eigen::Matrix3d t0 = NormalizingTransform(points0);
  const Eigen::Matrix3d t1 = NormalizingTransform(points1);

  // Accumulating A^T W A row pair by row pair gives the 9x9 normal matrix
  // without forming the 2n x 9 design matrix.
  Eigen::Matrix<double, 9, 9> m = Eigen::Matrix<double, 9, 9>::Zero();
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector2d p = (t0 * points0[i].homogeneous()).head<2>();
    const Eigen::Vector2d q = (t1 * points1[i].homogeneous()).head<2>();
    const double x1 = p.x(), y1 = p.y(), x2 = q.x(), y2 = q.y();
    Eigen::Matrix<double, 9, 1> ax, ay;
    ax << 0, 0, 0, -x1, -y1, -1, y2 * x1, y2 * y1, y2;
    ay << x1, y1, 1, 0, 0, 0, -x2 * x1, -x2 * y1, -x2;
    m.noalias() += weights[i] * (ax * ax.transpose() + ay * ay.transpose());
  }
  // kornia solves M h = 1 with an LU factorisation (one inverse-iteration
  // step towards the smallest eigenvector); matching it keeps DLT errors
  // comparable with the reference.
  // Partial pivoting as LAPACK getrf: on noise-free data M is singular up to
  // rounding, the solution is huge but points along the null vector, which
  // is the point. An exactly zero pivot shows up as a non-finite result.
  const Eigen::PartialPivLU<Eigen::Matrix<double, 9, 9>> lu(m);
  const Eigen::Matrix<double, 9, 1> h = lu.solve(Eigen::Matrix<double, 9, 1>::Ones());
  Eigen::Matrix3d hn;
  hn << h(0), h(1), h(2), h(3), h(4), h(5), h(6), h(7), h(8);
  Eigen::Matrix3d hm = t1.inverse() * hn * t0;
  hm /= hm(2, 2) + 1e-8;
  if (!hm.allFinite()) return Failure(n, "non-finite DLT solution");
  HomographyReport r;
  r.success = true;
  r.image1_from_image0 = hm;
  r.inlier_mask.assign(n, 1);
  r.num_inliers = static_cast<int>(n);
  return r;
}

HomographyReport EstimateHomographyRobust(const std::vector<Eigen::Vector2d>& points0,
                                          const std::vector<Eigen::Vector2d>& points1,
                                          const HomographyOptions& options) {
  CheckRansacOptions(options.ransac, "homography");
  const int method =
      options.ransac.estimator == RobustEstimator::kMagsac ? cv::USAC_MAGSAC : cv::RANSAC;
  const size_t n = points0.size();
  if (points1.size() != n) return Failure(n, "point sets differ in count");
  if (n < 4) return Failure(n, "fewer than 4 correspondences");
  // glue-factory hands OpenCV float32 keypoints; OpenCV would convert to
  // float32 anyway, doing it here keeps the rounding identical.
  std::vector<cv::Point2f> src(n), dst(n);
  for (size_t i = 0; i < n; ++i) {
    src[i] = cv::Point2f(static_cast<float>(points0[i].x()), static_cast<float>(points0[i].y()));
    dst[i] = cv::Point2f(static_cast<float>(points1[i].x()), static_cast<float>(points1[i].y()));
  }
  cv::Mat h, mask;
  try {
    h = cv::findHomography(src, dst, method, options.ransac.max_error, mask,
                           options.ransac.max_iterations, options.ransac.confidence);
  } catch (const cv::Exception& e) {
    return Failure(n, std::string("OpenCV: ") + e.what());
  }
  if (h.empty()) return Failure(n, "no homography found");
  HomographyReport r;
  r.success = true;
  h.convertTo(h, CV_64F);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) r.image1_from_image0(i, j) = h.at<double>(i, j);
  r.inlier_mask.assign(n, 0);
  if (!mask.empty()) {
    for (size_t i = 0; i < n && i < mask.total(); ++i) {
      r.inlier_mask[i] = mask.at<uchar>(static_cast<int>(i)) ? 1 : 0;
      r.num_inliers += r.inlier_mask[i];
    }
  }
  return r;
}

}  // namespace citymatch
