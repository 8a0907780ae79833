#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

namespace citymatch {

// One textured planar polygon of a city model: ring vertices in world
// coordinates (double, CRS metres) and their texture coordinates (s, t).
// The ring may be closed (first vertex repeated at the end) or open.
struct TexturedFace {
  std::string name;  // texture file basename (key in texture_coords.json)
  std::vector<Eigen::Vector2d> st;
  std::vector<Eigen::Vector3d> xyz;
};

// Texture coordinates outside [0, 1]. Within kStRounding (libcitygml keeps
// st as float) they count as inside. Up to kStSlack outside, readers of
// texture_coords.json and `citygml extract` alike keep the face with a
// warning (the TUM seed has s = -0.00085: the crop and the mapping are
// still well defined). Beyond that the texture wraps (repeats): extract
// skips the surface (a repeat cannot be cropped), and a reader keeps the
// entry with a warning (its mapping is defined; a texture pixel then maps
// to one repeat only). Non-finite st are an error in a reader and a
// skipped surface in extract.
constexpr double kStRounding = 1e-6;
constexpr double kStSlack = 0.01;
// The largest distance of any st of the list outside [0, 1] (0 inside;
// infinity for a non-finite value).
double StOutsideUnitSquare(const std::vector<Eigen::Vector2d>& st);

// Texture-coordinate convention (DESIGN.md): u = x + 0.5, v = y + 0.5,
// s = u / W, t = 1 - v / H for a pixel (x, y) of a W x H texture.
Eigen::Vector2d StFromPixel(const Eigen::Vector2d& pixel, int width, int height);
Eigen::Vector2d PixelFromSt(const Eigen::Vector2d& st, int width, int height);

// Maps texture coordinates to world coordinates on the face's plane and back.
// Two constructions:
//  - Seed(): the seed paper's basis method (PROTOCOLS.md), exact when the
//    ring's texture mapping is affine;
//  - AffineFit(): least squares over all ring vertices, with the RMS
//    residual (metres) of the fit at the vertices.
class TextureMapping {
 public:
  // Throws Error (naming face.name) when no valid basis exists: fewer than
  // three distinct vertices, or no vertex k >= 2 with |cos| <= 0.5, or a
  // singular st basis.
  static TextureMapping Seed(const TexturedFace& face);
  static TextureMapping AffineFit(const TexturedFace& face);

  Eigen::Vector3d WorldFromSt(const Eigen::Vector2d& st) const;
  // Inverse: the (s, t) of the orthogonal projection of X onto the plane.
  Eigen::Vector2d StFromWorld(const Eigen::Vector3d& world) const;

  Eigen::Vector3d WorldFromPixel(const Eigen::Vector2d& pixel, int width, int height) const;
  Eigen::Vector2d PixelFromWorld(const Eigen::Vector3d& world, int width, int height) const;

  // X = origin + basis * (st - st_origin).
  const Eigen::Vector3d& origin() const { return origin_; }
  const Eigen::Vector2d& st_origin() const { return st_origin_; }
  const Eigen::Matrix<double, 3, 2>& basis() const { return basis_; }
  // RMS distance (m) between the mapped st of each ring vertex and its xyz.
  double residual_rms() const { return residual_rms_; }
  double residual_max() const { return residual_max_; }
  // Seed method only: index of the second basis vertex k.
  int seed_k() const { return seed_k_; }

 private:
  Eigen::Vector3d origin_ = Eigen::Vector3d::Zero();
  Eigen::Vector2d st_origin_ = Eigen::Vector2d::Zero();
  Eigen::Matrix<double, 3, 2> basis_ = Eigen::Matrix<double, 3, 2>::Zero();
  double residual_rms_ = 0.0;
  double residual_max_ = 0.0;
  int seed_k_ = -1;
  void ComputeResidual(const TexturedFace& face);
};

}  // namespace citymatch
