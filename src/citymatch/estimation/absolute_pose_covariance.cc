#include "citymatch/estimation/absolute_pose_covariance.h"

#include <Eigen/Dense>
#include <cmath>
#include <opencv2/calib3d.hpp>

#include "citymatch/estimation/absolute_pose.h"

namespace citymatch {
namespace {

using Matrix6d = Eigen::Matrix<double, 6, 6>;
using Vector6d = Eigen::Matrix<double, 6, 1>;

// Observations in pinhole pixels (see the header).
std::vector<Eigen::Vector2d> PinholeObservations(const std::vector<Eigen::Vector2d>& points2d,
                                                 const Camera& camera) {
  if (!camera.HasDistortion()) return points2d;
  std::vector<cv::Point2d> in, out;
  for (const Eigen::Vector2d& p : points2d) in.emplace_back(p.x(), p.y());
  cv::Mat k(3, 3, CV_64F);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) k.at<double>(r, c) = camera.K(r, c);
  cv::undistortPoints(in, out, k, camera.distortion, cv::noArray(), k);
  std::vector<Eigen::Vector2d> result;
  for (const cv::Point2d& p : out) result.emplace_back(p.x, p.y);
  return result;
}

Eigen::Matrix3d Skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d s;
  s << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return s;
}

// Centred problem: x_cam = R (Xc - Cc), Xc = X - origin, Cc = C - origin.
struct CentredProblem {
  Eigen::Matrix3d K;
  std::vector<Eigen::Vector2d> obs;
  std::vector<Eigen::Vector3d> pts;
};

// Residuals (projection - observation) and, when jac is given, their
// Jacobian; false when a point is not in front of the camera.
bool Evaluate(const CentredProblem& p, const Eigen::Matrix3d& r, const Eigen::Vector3d& c,
              Eigen::VectorXd* res, Eigen::MatrixXd* jac) {
  const int n = static_cast<int>(p.pts.size());
  res->resize(2 * n);
  if (jac) jac->resize(2 * n, 6);
  const Eigen::Matrix2d k2 = p.K.topLeftCorner<2, 2>();
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d x = r * (p.pts[i] - c);
    if (!(x.z() > 1e-9)) return false;
    const Eigen::Vector3d q = p.K * x;
    res->segment<2>(2 * i) = Eigen::Vector2d(q.x() / q.z(), q.y() / q.z()) - p.obs[i];
    if (jac) {
      Eigen::Matrix<double, 2, 3> dn;  // d(x/z, y/z) / dx
      dn << 1 / x.z(), 0, -x.x() / (x.z() * x.z()), 0, 1 / x.z(), -x.y() / (x.z() * x.z());
      const Eigen::Matrix<double, 2, 3> dp = k2 * dn;
      // d x / d w = -[x]x (left perturbation), d x / d C = -R.
      jac->block<2, 3>(2 * i, 0) = -dp * Skew(x);
      jac->block<2, 3>(2 * i, 3) = -dp * r;
    }
  }
  return true;
}

CentredProblem MakeProblem(const std::vector<Eigen::Vector2d>& points2d,
                           const std::vector<Eigen::Vector3d>& points3d, const Camera& camera,
                           Eigen::Vector3d* origin) {
  CentredProblem p;
  p.K = camera.K;
  p.obs = PinholeObservations(points2d, camera);
  *origin = CentroidOf(points3d);
  for (const Eigen::Vector3d& x : points3d) p.pts.push_back(x - *origin);
  return p;
}

}  // namespace

PoseCovarianceReport EstimatePoseCovariance(const std::vector<Eigen::Vector2d>& points2d,
                                            const std::vector<Eigen::Vector3d>& points3d,
                                            const Camera& camera, const Rigid3d& cam_from_world) {
  PoseCovarianceReport report;
  const int n = static_cast<int>(points3d.size());
  report.num_points = n;
  if (n < 4 || points2d.size() != points3d.size()) {
    report.failure = "covariance needs at least 4 correspondences (got " + std::to_string(n) + ")";
    return report;
  }
  Eigen::Vector3d origin;
  const CentredProblem p = MakeProblem(points2d, points3d, camera, &origin);
  const Eigen::Matrix3d& r = cam_from_world.rotation;
  const Eigen::Vector3d c = cam_from_world.Center() - origin;
  Eigen::VectorXd res;
  Eigen::MatrixXd jac;
  if (!Evaluate(p, r, c, &res, &jac)) {
    report.failure = "an inlier lies behind the camera";
    return report;
  }
  const double rss = res.squaredNorm();
  report.rmse_px = std::sqrt(rss / n);
  const int dof = 2 * n - 6;
  report.sigma_px = dof > 0 ? std::sqrt(rss / dof) : 0.0;
  const Matrix6d jtj = jac.transpose() * jac;
  const Vector6d d = jtj.diagonal();
  if (!jtj.allFinite() || (d.array() <= 0).any()) {
    report.failure = "degenerate geometry: a pose parameter has no effect on the residuals";
    return report;
  }
  const Vector6d scale = d.cwiseSqrt().cwiseInverse();
  const Matrix6d scaled = scale.asDiagonal() * jtj * scale.asDiagonal();
  Eigen::SelfAdjointEigenSolver<Matrix6d> eig(scaled);
  const double lo = eig.eigenvalues()(0), hi = eig.eigenvalues()(5);
  report.condition = lo > 0 ? hi / lo : std::numeric_limits<double>::infinity();
  if (!(lo > 1e-14 * hi)) {
    report.failure =
        "degenerate geometry: the pose is not determined by the inliers (J^T J singular)";
    return report;
  }
  // Inverse through the scaled eigen decomposition: better conditioned than
  // inverting J^T J directly when metres and radians differ by 1e3.
  const Matrix6d scaled_inv = eig.eigenvectors() * eig.eigenvalues().cwiseInverse().asDiagonal() *
                              eig.eigenvectors().transpose();
  report.covariance =
      report.sigma_px * report.sigma_px * (scale.asDiagonal() * scaled_inv * scale.asDiagonal());
  if (!report.covariance.allFinite()) {
    report.failure = "non-finite pose covariance";
    return report;
  }
  for (int k = 0; k < 3; ++k) {
    report.rotation_std_deg(k) = std::sqrt(std::max(0.0, report.covariance(k, k))) * 180.0 / M_PI;
    report.center_std_m(k) = std::sqrt(std::max(0.0, report.covariance(3 + k, 3 + k)));
  }
  report.valid = true;
  return report;
}

Rigid3d RefineAbsolutePose(const std::vector<Eigen::Vector2d>& points2d,
                           const std::vector<Eigen::Vector3d>& points3d, const Camera& camera,
                           const Rigid3d& cam_from_world, int max_iterations) {
  if (points3d.size() < 4 || points2d.size() != points3d.size()) return cam_from_world;
  Eigen::Vector3d origin;
  const CentredProblem p = MakeProblem(points2d, points3d, camera, &origin);
  Eigen::Matrix3d r = cam_from_world.rotation;
  Eigen::Vector3d c = cam_from_world.Center() - origin;
  Eigen::VectorXd res;
  Eigen::MatrixXd jac;
  if (!Evaluate(p, r, c, &res, &jac)) return cam_from_world;
  double cost = res.squaredNorm();
  double lambda = 1e-4;
  for (int it = 0; it < max_iterations; ++it) {
    const Matrix6d jtj = jac.transpose() * jac;
    const Vector6d g = jac.transpose() * res;
    bool improved = false;
    for (int tries = 0; tries < 10 && !improved; ++tries) {
      Matrix6d a = jtj;
      a.diagonal() += lambda * jtj.diagonal();
      const Vector6d delta = -a.ldlt().solve(g);
      if (!delta.allFinite()) break;
      const Eigen::Matrix3d r_new = RotationFromAngleAxis(delta.head<3>()) * r;
      const Eigen::Vector3d c_new = c + delta.tail<3>();
      Eigen::VectorXd res_new;
      if (Evaluate(p, r_new, c_new, &res_new, nullptr) && res_new.squaredNorm() < cost) {
        const double gain = cost - res_new.squaredNorm();
        r = r_new;
        c = c_new;
        Evaluate(p, r, c, &res, &jac);
        cost = res.squaredNorm();
        lambda = std::max(1e-10, lambda * 0.3);
        improved = true;
        if (gain < 1e-12 * (1 + cost)) it = max_iterations;  // converged
      } else {
        lambda *= 10;
      }
    }
    if (!improved) break;
  }
  const Eigen::Vector3d center = c + origin;
  return Rigid3d(r, -(r * center));
}

}  // namespace citymatch
