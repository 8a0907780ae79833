#include "citymatch/citygml/texture_mapping.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include "citymatch/core/error.h"

namespace citymatch {

namespace {

// The seed's threshold: the second basis direction must be more than 60 deg
// away from the first.
constexpr double kSeedMaxAbsCos = 0.5;

// The ring without the closing duplicate of vertex 0 (if present): every
// vertex then counts once in fits and residuals.
int DistinctRingSize(const TexturedFace& face) {
  int n = static_cast<int>(std::min(face.st.size(), face.xyz.size()));
  if (n >= 2 && face.st[n - 1] == face.st[0] && face.xyz[n - 1] == face.xyz[0]) --n;
  return n;
}

void CheckFaceSizes(const TexturedFace& face) {
  if (face.st.size() != face.xyz.size()) {
    ThrowError("face '" + face.name + "': " + std::to_string(face.st.size()) +
               " texture coordinates but " + std::to_string(face.xyz.size()) + " vertices");
  }
}

// Rejects a basis whose columns do not span a plane: StFromWorld would divide
// by zero.
void CheckWorldBasis(const Eigen::Matrix<double, 3, 2>& basis, const std::string& name) {
  const double n0 = basis.col(0).norm();
  const double n1 = basis.col(1).norm();
  const double cross = basis.col(0).cross(basis.col(1)).norm();
  if (!basis.allFinite() || n0 == 0.0 || n1 == 0.0 || cross <= 1e-12 * n0 * n1) {
    ThrowError("face '" + name + "': the ring's world vertices do not span a plane");
  }
}

}  // namespace

double StOutsideUnitSquare(const std::vector<Eigen::Vector2d>& st) {
  double out = 0.0;
  for (const Eigen::Vector2d& p : st) {
    if (!p.allFinite()) return std::numeric_limits<double>::infinity();
    out = std::max({out, -p.minCoeff(), p.maxCoeff() - 1.0});
  }
  return out;
}

Eigen::Vector2d StFromPixel(const Eigen::Vector2d& pixel, int width, int height) {
  const double u = pixel.x() + 0.5;
  const double v = pixel.y() + 0.5;
  return Eigen::Vector2d(u / width, 1.0 - v / height);
}

Eigen::Vector2d PixelFromSt(const Eigen::Vector2d& st, int width, int height) {
  const double u = st.x() * width;
  const double v = (1.0 - st.y()) * height;
  return Eigen::Vector2d(u - 0.5, v - 0.5);
}

TextureMapping TextureMapping::Seed(const TexturedFace& face) {
  CheckFaceSizes(face);
  const int n = static_cast<int>(face.st.size());
  if (DistinctRingSize(face) < 3) {
    ThrowError("face '" + face.name + "': seed texture mapping needs at least 3 distinct vertices");
  }
  const Eigen::Vector2d e1 = face.st[1] - face.st[0];
  const double n1 = e1.norm();
  int k = -1;
  if (n1 > 0.0) {
    for (int i = 2; i < n; ++i) {
      const Eigen::Vector2d ei = face.st[i] - face.st[0];
      const double ni = ei.norm();
      // A zero direction (e.g. the closing duplicate) has no angle; the seed
      // code's NaN comparison skips it too.
      if (ni == 0.0) continue;
      if (std::abs(e1.dot(ei)) <= kSeedMaxAbsCos * n1 * ni) {
        k = i;
        break;
      }
    }
  }
  if (k < 0) {
    ThrowError("face '" + face.name +
               "': no seed basis: no vertex k >= 2 whose st direction has |cos| <= 0.5 with "
               "the direction of vertex 1");
  }
  Eigen::Matrix2d a;
  a.col(0) = e1;
  a.col(1) = face.st[k] - face.st[0];
  const double det = a.determinant();
  if (!std::isfinite(det) || std::abs(det) <= 1e-12 * a.col(0).norm() * a.col(1).norm()) {
    ThrowError("face '" + face.name + "': singular seed st basis (vertices 0, 1, " +
               std::to_string(k) + ")");
  }
  // X = X0 + [X1 - X0, Xk - X0] A^-1 (st - st0): fold A^-1 into the basis so
  // both constructions share one representation.
  Eigen::Matrix<double, 3, 2> edges;
  edges.col(0) = face.xyz[1] - face.xyz[0];
  edges.col(1) = face.xyz[k] - face.xyz[0];
  TextureMapping m;
  m.origin_ = face.xyz[0];
  m.st_origin_ = face.st[0];
  m.basis_ = edges * a.inverse();
  m.seed_k_ = k;
  CheckWorldBasis(m.basis_, face.name);
  m.ComputeResidual(face);
  return m;
}

TextureMapping TextureMapping::AffineFit(const TexturedFace& face) {
  CheckFaceSizes(face);
  const int n = DistinctRingSize(face);
  if (n < 3) {
    ThrowError("face '" + face.name +
               "': affine texture mapping needs at least 3 distinct vertices");
  }
  // Centre both sides; world coordinates relative to vertex 0 first, so the
  // ~5e6 magnitudes never enter a product.
  const Eigen::Vector3d ref = face.xyz[0];
  Eigen::Vector2d st_mean = Eigen::Vector2d::Zero();
  Eigen::Vector3d d_mean = Eigen::Vector3d::Zero();
  for (int i = 0; i < n; ++i) {
    st_mean += face.st[i];
    d_mean += face.xyz[i] - ref;
  }
  st_mean /= n;
  d_mean /= n;
  Eigen::MatrixXd s(n, 2);
  Eigen::MatrixXd y(n, 3);
  for (int i = 0; i < n; ++i) {
    s.row(i) = (face.st[i] - st_mean).transpose();
    y.row(i) = (face.xyz[i] - ref - d_mean).transpose();
  }
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(s, Eigen::ComputeThinU | Eigen::ComputeThinV);
  const Eigen::VectorXd sv = svd.singularValues();
  if (!(sv(0) > 0.0) || sv(1) <= 1e-12 * sv(0)) {
    ThrowError("face '" + face.name + "': texture coordinates of the ring are collinear");
  }
  // Centred least squares with an intercept: the fitted value at the mean st
  // is the mean of the vertices, which becomes the origin.
  const Eigen::Matrix<double, 2, 3> basis_t = svd.solve(y);
  TextureMapping m;
  m.origin_ = ref + d_mean;
  m.st_origin_ = st_mean;
  m.basis_ = basis_t.transpose();
  CheckWorldBasis(m.basis_, face.name);
  m.ComputeResidual(face);
  return m;
}

Eigen::Vector3d TextureMapping::WorldFromSt(const Eigen::Vector2d& st) const {
  return origin_ + basis_ * (st - st_origin_);
}

Eigen::Vector2d TextureMapping::StFromWorld(const Eigen::Vector3d& world) const {
  const Eigen::Vector3d d = world - origin_;
  const Eigen::Matrix2d btb = basis_.transpose() * basis_;
  return st_origin_ + btb.ldlt().solve(basis_.transpose() * d);
}

Eigen::Vector3d TextureMapping::WorldFromPixel(const Eigen::Vector2d& pixel, int width,
                                               int height) const {
  return WorldFromSt(StFromPixel(pixel, width, height));
}

Eigen::Vector2d TextureMapping::PixelFromWorld(const Eigen::Vector3d& world, int width,
                                               int height) const {
  return PixelFromSt(StFromWorld(world), width, height);
}

void TextureMapping::ComputeResidual(const TexturedFace& face) {
  const int n = DistinctRingSize(face);
  double sum_sq = 0.0;
  double max_err = 0.0;
  for (int i = 0; i < n; ++i) {
    // (origin - X_i) first: a difference of nearby large numbers, exact to
    // ~1e-10 m, then the small affine term.
    const Eigen::Vector3d r = (origin_ - face.xyz[i]) + basis_ * (face.st[i] - st_origin_);
    const double e = r.norm();
    sum_sq += e * e;
    max_err = std::max(max_err, e);
  }
  residual_rms_ = n > 0 ? std::sqrt(sum_sq / n) : 0.0;
  residual_max_ = max_err;
}

}  // namespace citymatch
