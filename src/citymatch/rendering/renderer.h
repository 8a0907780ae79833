#pragma once

// The textured model as a camera sees it. Every face of an LoD2 model is a
// plane, so the image of its texture is one homography, the depth of a pixel
// is a ray-plane intersection and the world point behind a render pixel is
// known in double precision, without depth-buffer quantisation.

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "citymatch/citygml/texture_mapping.h"
#include "citymatch/geometry/camera.h"
#include "citymatch/geometry/rigid3d.h"

namespace citymatch {

// One planar face, in the model's local frame (world minus offset()).
struct RenderFace {
  std::string name;
  std::vector<Eigen::Vector3d> ring;                 // open ring, local coordinates
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();  // unit; plane: normal . X = plane_d
  double plane_d = 0.0;
  // Textured faces: X_local = origin + basis (st - st_origin) (the seed
  // basis method, as the evaluation maps texture pixels), and the mip
  // pyramid of the texture (level 0 = the texture, 8-bit RGB; level l is
  // the area average of 2^l x 2^l texels). Occluders have no pyramid: they
  // hide what is behind them and are masked out of the render.
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  Eigen::Vector2d st_origin = Eigen::Vector2d::Zero();
  Eigen::Matrix<double, 3, 2> basis = Eigen::Matrix<double, 3, 2>::Zero();
  std::vector<cv::Mat> pyramid;
  bool textured() const { return !pyramid.empty(); }
};

class RenderModel {
 public:
  // A textured face (`texture` 8-bit RGB) or, with an empty texture, an
  // occluder. Error naming the face for a ring without a plane (fewer than
  // three distinct vertices, zero area) or, textured, without a seed basis.
  // The first face fixes the local origin (its first vertex).
  void AddFace(const TexturedFace& face, const cv::Mat& texture);

  const std::vector<RenderFace>& faces() const { return faces_; }
  // Local origin: world = local + offset, added back in double.
  const Eigen::Vector3d& offset() const { return offset_; }
  int FaceIndex(const std::string& name) const;  // -1 when absent
  // The translation of `cam_from_world` for local coordinates:
  // x_cam = R X_local + LocalTranslation (R offset + t, tens of metres).
  Eigen::Vector3d LocalTranslation(const Rigid3d& cam_from_world) const;

 private:
  std::vector<RenderFace> faces_;
  Eigen::Vector3d offset_ = Eigen::Vector3d::Zero();
};

struct RenderOptions {
  // Texture filtering: true picks the pyramid level per pixel from the
  // homography's Jacobian (trilinear between the two nearest levels), so
  // grazing walls do not alias; false samples level 0 bilinearly (what
  // `synth` draws).
  bool mipmap = true;
  double near_plane_m = 0.1;
  cv::Vec3b background = {0, 0, 0};
  cv::Vec3b occluder = {96, 96, 96};
};

struct Rendering {
  cv::Mat image;    // CV_8UC3 RGB
  cv::Mat face_id;  // CV_32S: index into RenderModel::faces(), -1 where nothing is drawn
  cv::Mat depth;    // CV_32F camera z in metres, 0 where nothing (for people; lifting is exact)
  cv::Mat valid;    // CV_8U, 255 where a textured face is visible (not background, not occluder)
  Camera camera;
  Rigid3d cam_from_world;            // world (model CRS)
  std::vector<long> visible_pixels;  // per face, after occlusion
};

// Renders the model: every face clipped at the near plane, projected with
// its exact plane homography and composited with a z-buffer. With
// distortion, the pinhole render is resampled into the distorted image
// (nearest for ids and depth). Error for a camera without a size.
Rendering RenderView(const RenderModel& model, const Camera& camera, const Rigid3d& cam_from_world,
                     const RenderOptions& options = {});

// The world point (model CRS, double) behind `pixel` (sub-pixel, OpenCV
// convention) of `rendering`: the camera ray through the pixel intersected
// with the plane of the face drawn at the nearest pixel. False where no
// textured face is drawn.
bool LiftRenderPixel(const RenderModel& model, const Rendering& rendering,
                     const Eigen::Vector2d& pixel, Eigen::Vector3d* world, int* face = nullptr);

// Face `face`'s ring in camera coordinates, clipped at the near plane
// (fewer than three vertices when no part of it is in front).
std::vector<Eigen::Vector3d> FaceInCamera(const RenderModel& model, int face,
                                          const Rigid3d& cam_from_world, double near_plane_m);

// The normalised camera ray (z = 1) of a pixel, undistorted when the camera
// has distortion.
Eigen::Vector3d PixelRay(const Camera& camera, const Eigen::Vector2d& pixel);

}  // namespace citymatch
