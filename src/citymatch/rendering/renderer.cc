#include "citymatch/rendering/renderer.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>

#include "citymatch/core/error.h"
#include "citymatch/geometry/polygon.h"

namespace citymatch {
namespace {

// The pyramid of an 8-bit RGB texture: each level the area average of the
// one below, halved (rounded up) until both sides are 1.
std::vector<cv::Mat> BuildPyramid(const cv::Mat& texture) {
  std::vector<cv::Mat> levels = {texture};
  while (levels.back().cols > 1 || levels.back().rows > 1) {
    const cv::Mat& prev = levels.back();
    const cv::Size next(std::max(1, (prev.cols + 1) / 2), std::max(1, (prev.rows + 1) / 2));
    cv::Mat down;
    cv::resize(prev, down, next, 0, 0, cv::INTER_AREA);
    levels.push_back(down);
  }
  return levels;
}

// Camera pixel ~ H * texture pixel for the points of a textured face, in
// the local frame: x_cam = R X_local + t_local.
Eigen::Matrix3d CameraFromTexturePixel(const RenderFace& face, const Eigen::Matrix3d& k,
                                       const Eigen::Matrix3d& r, const Eigen::Vector3d& t_local) {
  const int w = face.pyramid[0].cols, h = face.pyramid[0].rows;
  // st = S [x y 1]^T with s = (x + 0.5) / W, t = 1 - (y + 0.5) / H.
  Eigen::Matrix<double, 2, 3> s;
  s << 1.0 / w, 0, 0.5 / w, 0, -1.0 / h, 1.0 - 0.5 / h;
  Eigen::Matrix3d m = face.basis * s;  // X_local - origin = M [x y 1]^T
  m.col(2) -= face.basis * face.st_origin;
  Eigen::Matrix3d cam = r * m;
  cam.col(2) += r * face.origin + t_local;
  return k * cam;
}

// Bilinear sample with clamped coordinates (the border replicated).
inline void SampleBilinear(const cv::Mat& img, double x, double y, float* out) {
  const int w = img.cols, h = img.rows;
  x = std::clamp(x, 0.0, static_cast<double>(w - 1));
  y = std::clamp(y, 0.0, static_cast<double>(h - 1));
  const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
  const int x1 = std::min(x0 + 1, w - 1), y1 = std::min(y0 + 1, h - 1);
  const float fx = static_cast<float>(x - x0), fy = static_cast<float>(y - y0);
  const uchar* r0 = img.ptr<uchar>(y0);
  const uchar* r1 = img.ptr<uchar>(y1);
  for (int c = 0; c < 3; ++c) {
    const float top = r0[3 * x0 + c] + fx * (r0[3 * x1 + c] - r0[3 * x0 + c]);
    const float bottom = r1[3 * x0 + c] + fx * (r1[3 * x1 + c] - r1[3 * x0 + c]);
    out[c] = top + fy * (bottom - top);
  }
}

// Texel (x, y) of level 0 sampled at pyramid level `level`.
inline void SampleLevel(const std::vector<cv::Mat>& pyr, int level, double x, double y,
                        float* out) {
  const cv::Mat& l0 = pyr[0];
  const cv::Mat& img = pyr[level];
  const double sx = static_cast<double>(img.cols) / l0.cols;
  const double sy = static_cast<double>(img.rows) / l0.rows;
  SampleBilinear(img, (x + 0.5) * sx - 0.5, (y + 0.5) * sy - 0.5, out);
}

// A face as one view sees it.
struct FaceInView {
  int index = -1;
  std::vector<Eigen::Vector2d> polygon;  // clipped, pixels
  // 1 / z = inv_z . (x, y, 1): the inverse depth is affine in the pixel.
  Eigen::Vector3d inv_z = Eigen::Vector3d::Zero();
  Eigen::Matrix3d texture_from_camera = Eigen::Matrix3d::Identity();
};

// The ring in camera coordinates, clipped at the near plane.
std::vector<Eigen::Vector3d> ClippedRing(const RenderFace& face, const Eigen::Matrix3d& r,
                                         const Eigen::Vector3d& t_local, double near) {
  std::vector<Eigen::Vector3d> cam;
  for (const Eigen::Vector3d& x : face.ring) cam.push_back(r * x + t_local);
  return ClipPolygonNearPlane(cam, near);
}

bool ProjectFace(const RenderFace& face, int index, const Camera& pinhole, const Eigen::Matrix3d& r,
                 const Eigen::Vector3d& t_local, double near, FaceInView* out) {
  const std::vector<Eigen::Vector3d> cam = ClippedRing(face, r, t_local, near);
  if (cam.size() < 3) return false;
  std::vector<Eigen::Vector2d> img;
  for (const Eigen::Vector3d& x : cam) {
    const Eigen::Vector3d p = pinhole.K * x;
    img.emplace_back(p.x() / p.z(), p.y() / p.z());
  }
  const double w = pinhole.width, h = pinhole.height;
  img = ClipPolygonToBox(img, -1.0, -1.0, w, h);
  if (img.size() < 3) return false;
  // Plane in camera coordinates: n_c . X_cam = d_c.
  const Eigen::Vector3d n_c = r * face.normal;
  const double d_c = face.plane_d + n_c.dot(t_local);
  if (std::abs(d_c) < 1e-12) return false;  // seen edge-on through the centre
  out->index = index;
  out->polygon = img;
  out->inv_z = pinhole.K.inverse().transpose() * n_c / d_c;
  if (face.textured()) {
    out->texture_from_camera = CameraFromTexturePixel(face, pinhole.K, r, t_local).inverse();
  }
  return true;
}

// Pixels whose centre lies inside the polygon, in its bounding box `roi`.
cv::Mat RasterMask(const std::vector<Eigen::Vector2d>& poly, const cv::Rect& roi) {
  cv::Mat mask = cv::Mat::zeros(roi.size(), CV_8U);
  constexpr int kShift = 8;  // 1/256 px vertex precision
  std::vector<cv::Point> pts;
  for (const Eigen::Vector2d& p : poly) {
    pts.emplace_back(static_cast<int>(std::lround((p.x() - roi.x) * (1 << kShift))),
                     static_cast<int>(std::lround((p.y() - roi.y) * (1 << kShift))));
  }
  const cv::Point* ptr = pts.data();
  const int n = static_cast<int>(pts.size());
  cv::fillPoly(mask, &ptr, &n, 1, cv::Scalar(255), cv::LINE_8, kShift);
  return mask;
}

cv::Rect BoundingRoi(const std::vector<Eigen::Vector2d>& poly, int width, int height) {
  double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
  for (const Eigen::Vector2d& p : poly) {
    x0 = std::min(x0, p.x());
    y0 = std::min(y0, p.y());
    x1 = std::max(x1, p.x());
    y1 = std::max(y1, p.y());
  }
  const int ix0 = std::max(0, static_cast<int>(std::floor(x0)));
  const int iy0 = std::max(0, static_cast<int>(std::floor(y0)));
  const int ix1 = std::min(width - 1, static_cast<int>(std::ceil(x1)));
  const int iy1 = std::min(height - 1, static_cast<int>(std::ceil(y1)));
  if (ix1 < ix0 || iy1 < iy0) return cv::Rect();
  return cv::Rect(ix0, iy0, ix1 - ix0 + 1, iy1 - iy0 + 1);
}

// The colour of a textured pixel: the texel under the exact homography,
// filtered over the pixel's footprint.
inline void ShadePixel(const RenderFace& face, const Eigen::Matrix3d& h, double x, double y,
                       bool mipmap, float* out) {
  const double w = h(2, 0) * x + h(2, 1) * y + h(2, 2);
  const double u = (h(0, 0) * x + h(0, 1) * y + h(0, 2)) / w;
  const double v = (h(1, 0) * x + h(1, 1) * y + h(1, 2)) / w;
  const int top = static_cast<int>(face.pyramid.size()) - 1;
  double level = 0.0;
  if (mipmap && top > 0) {
    // Jacobian of the homography: texels per pixel along x and along y.
    const double ux = (h(0, 0) - u * h(2, 0)) / w, vx = (h(1, 0) - v * h(2, 0)) / w;
    const double uy = (h(0, 1) - u * h(2, 1)) / w, vy = (h(1, 1) - v * h(2, 1)) / w;
    const double rho2 = std::max(ux * ux + vx * vx, uy * uy + vy * vy);
    level = rho2 > 1.0 ? 0.5 * std::log2(rho2) : 0.0;
  }
  if (level <= 0.0) {
    SampleBilinear(face.pyramid[0], u, v, out);
    return;
  }
  if (level >= top) {
    SampleLevel(face.pyramid, top, u, v, out);
    return;
  }
  const int l0 = static_cast<int>(level);
  const float f = static_cast<float>(level - l0);
  float a[3], b[3];
  SampleLevel(face.pyramid, l0, u, v, a);
  SampleLevel(face.pyramid, l0 + 1, u, v, b);
  for (int c = 0; c < 3; ++c) out[c] = a[c] + f * (b[c] - a[c]);
}

// The nearest face per pixel (largest 1 / z > 0): its index and inverse
// depth (float).
void DepthPass(const std::vector<FaceInView>& in_view, cv::Mat* face_id, cv::Mat* inv_depth) {
  const int width = face_id->cols, height = face_id->rows;
  for (const FaceInView& f : in_view) {
    const cv::Rect roi = BoundingRoi(f.polygon, width, height);
    if (roi.area() == 0) continue;
    const cv::Mat mask = RasterMask(f.polygon, roi);
    for (int y = 0; y < roi.height; ++y) {
      const uchar* m = mask.ptr<uchar>(y);
      const int py = roi.y + y;
      int* ids = face_id->ptr<int>(py);
      float* iz = inv_depth->ptr<float>(py);
      const double row = f.inv_z.y() * py + f.inv_z.z();
      for (int x = 0; x < roi.width; ++x) {
        if (!m[x]) continue;
        const int px = roi.x + x;
        // Float (1e-7 relative) orders planes metres apart at street range.
        const float z_inv = static_cast<float>(f.inv_z.x() * px + row);
        if (z_inv > iz[px]) {
          iz[px] = z_inv;
          ids[px] = f.index;
        }
      }
    }
  }
}

// How many pixels of `face_id` each face holds.
std::vector<long> CountPixelsPerFace(const cv::Mat& face_id, size_t num_faces) {
  std::vector<long> n(num_faces, 0);
  for (int y = 0; y < face_id.rows; ++y) {
    const int* ids = face_id.ptr<int>(y);
    for (int x = 0; x < face_id.cols; ++x) {
      if (ids[x] >= 0) ++n[ids[x]];
    }
  }
  return n;
}

Rendering RenderPinhole(const RenderModel& model, const Camera& pinhole,
                        const Rigid3d& cam_from_world, const RenderOptions& options) {
  const int width = pinhole.width, height = pinhole.height;
  const Eigen::Matrix3d& r = cam_from_world.rotation;
  // x_cam = R (X_local + offset) + t: R offset + t is tens of metres, so no
  // term below carries the CRS magnitude.
  const Eigen::Vector3d t_local = model.LocalTranslation(cam_from_world);

  std::vector<FaceInView> in_view;
  for (size_t i = 0; i < model.faces().size(); ++i) {
    FaceInView f;
    if (ProjectFace(model.faces()[i], static_cast<int>(i), pinhole, r, t_local,
                    options.near_plane_m, &f)) {
      in_view.push_back(std::move(f));
    }
  }

  Rendering out;
  out.camera = pinhole;
  out.cam_from_world = cam_from_world;
  out.face_id = cv::Mat(height, width, CV_32S, cv::Scalar(-1));
  cv::Mat inv_depth = cv::Mat::zeros(height, width, CV_32F);
  DepthPass(in_view, &out.face_id, &inv_depth);

  std::vector<const FaceInView*> by_index(model.faces().size(), nullptr);
  for (const FaceInView& f : in_view) by_index[f.index] = &f;
  out.image = cv::Mat(height, width, CV_8UC3);
  out.depth = cv::Mat::zeros(height, width, CV_32F);
  out.valid = cv::Mat::zeros(height, width, CV_8U);
  // Colour pass, rows in parallel: each visible pixel is shaded once.
  cv::parallel_for_(cv::Range(0, height), [&](const cv::Range& rows) {
    for (int y = rows.start; y < rows.end; ++y) {
      const int* ids = out.face_id.ptr<int>(y);
      const float* iz = inv_depth.ptr<float>(y);
      cv::Vec3b* px = out.image.ptr<cv::Vec3b>(y);
      float* depth = out.depth.ptr<float>(y);
      uchar* valid = out.valid.ptr<uchar>(y);
      for (int x = 0; x < width; ++x) {
        const int id = ids[x];
        if (id < 0) {
          px[x] = options.background;
          continue;
        }
        depth[x] = static_cast<float>(1.0 / iz[x]);
        const RenderFace& face = model.faces()[id];
        if (!face.textured()) {
          px[x] = options.occluder;
          continue;
        }
        float c[3];
        ShadePixel(face, by_index[id]->texture_from_camera, x, y, options.mipmap, c);
        px[x] = cv::Vec3b(cv::saturate_cast<uchar>(c[0]), cv::saturate_cast<uchar>(c[1]),
                          cv::saturate_cast<uchar>(c[2]));
        valid[x] = 255;
      }
    }
  });
  out.visible_pixels = CountPixelsPerFace(out.face_id, model.faces().size());
  return out;
}

// For every pixel of the distorted image, where it lies in the pinhole
// image of the same K.
void UndistortionMaps(const Camera& camera, cv::Mat* map_x, cv::Mat* map_y) {
  std::vector<cv::Point2d> grid;
  grid.reserve(static_cast<size_t>(camera.width) * camera.height);
  for (int y = 0; y < camera.height; ++y) {
    for (int x = 0; x < camera.width; ++x) grid.emplace_back(x, y);
  }
  cv::Mat k(3, 3, CV_64F);
  for (int i = 0; i < 9; ++i) k.at<double>(i / 3, i % 3) = camera.K(i / 3, i % 3);
  std::vector<cv::Point2d> und;
  cv::undistortPoints(grid, und, k, camera.distortion, cv::noArray(), k,
                      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 50, 1e-10));
  *map_x = cv::Mat(camera.height, camera.width, CV_32F);
  *map_y = cv::Mat(camera.height, camera.width, CV_32F);
  for (int y = 0; y < camera.height; ++y) {
    for (int x = 0; x < camera.width; ++x) {
      const cv::Point2d& p = und[static_cast<size_t>(y) * camera.width + x];
      map_x->at<float>(y, x) = static_cast<float>(p.x);
      map_y->at<float>(y, x) = static_cast<float>(p.y);
    }
  }
}

}  // namespace

void RenderModel::AddFace(const TexturedFace& face, const cv::Mat& texture) {
  RenderFace f;
  f.name = face.name;
  const std::vector<Eigen::Vector3d> ring = OpenRing(face.xyz);
  if (ring.size() < 3) ThrowError("render: face " + face.name + " has fewer than 3 vertices");
  if (faces_.empty()) offset_ = ring[0];
  for (const Eigen::Vector3d& x : ring) f.ring.push_back(x - offset_);
  f.normal = RingNormal(f.ring);
  if (!(f.normal.norm() > 0.5) || !(RingArea(f.ring) > 0)) {
    ThrowError("render: face " + face.name + " has a degenerate ring (no plane)");
  }
  f.plane_d = f.normal.dot(RingCentroid(f.ring));
  if (!texture.empty()) {
    if (texture.type() != CV_8UC3) ThrowError("render: texture of " + face.name + " is not RGB8");
    const TextureMapping mapping = TextureMapping::Seed(face);
    f.origin = mapping.origin() - offset_;
    f.st_origin = mapping.st_origin();
    f.basis = mapping.basis();
    f.pyramid = BuildPyramid(texture);
    // The plane the texture mapping puts the texels on, so a lifted pixel
    // is the world point the mapping gives its texel (rings need not be
    // exactly planar).
    Eigen::Vector3d n = f.basis.col(0).cross(f.basis.col(1));
    if (!(n.norm() > 0)) ThrowError("render: face " + face.name + " has a singular texture basis");
    n.normalize();
    f.normal = n.dot(f.normal) < 0 ? -n : n;
    f.plane_d = f.normal.dot(f.origin);
  }
  faces_.push_back(std::move(f));
}

int RenderModel::FaceIndex(const std::string& name) const {
  for (size_t i = 0; i < faces_.size(); ++i) {
    if (faces_[i].name == name) return static_cast<int>(i);
  }
  return -1;
}

Eigen::Vector3d RenderModel::LocalTranslation(const Rigid3d& cam_from_world) const {
  return cam_from_world.rotation * offset_ + cam_from_world.translation;
}

std::vector<Eigen::Vector3d> FaceInCamera(const RenderModel& model, int face,
                                          const Rigid3d& cam_from_world, double near_plane_m) {
  return ClippedRing(model.faces().at(face), cam_from_world.rotation,
                     model.LocalTranslation(cam_from_world), near_plane_m);
}

Eigen::Vector3d PixelRay(const Camera& camera, const Eigen::Vector2d& pixel) {
  if (!camera.HasDistortion()) {
    const Eigen::Vector3d r = camera.K.inverse() * Eigen::Vector3d(pixel.x(), pixel.y(), 1.0);
    return r / r.z();
  }
  cv::Mat k(3, 3, CV_64F);
  for (int i = 0; i < 9; ++i) k.at<double>(i / 3, i % 3) = camera.K(i / 3, i % 3);
  std::vector<cv::Point2d> in = {cv::Point2d(pixel.x(), pixel.y())}, out;
  cv::undistortPoints(in, out, k, camera.distortion, cv::noArray(), cv::noArray(),
                      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 50, 1e-12));
  return Eigen::Vector3d(out[0].x, out[0].y, 1.0);
}

Rendering RenderView(const RenderModel& model, const Camera& camera, const Rigid3d& cam_from_world,
                     const RenderOptions& options) {
  if (camera.width < 1 || camera.height < 1) ThrowError("render: the camera has no image size");
  Camera pinhole = camera;
  pinhole.distortion.clear();
  Rendering out = RenderPinhole(model, pinhole, cam_from_world, options);
  if (!camera.HasDistortion()) return out;
  cv::Mat map_x, map_y;
  UndistortionMaps(camera, &map_x, &map_y);
  Rendering d = out;
  cv::remap(out.image, d.image, map_x, map_y, cv::INTER_LINEAR, cv::BORDER_CONSTANT,
            cv::Scalar(options.background[0], options.background[1], options.background[2]));
  cv::remap(out.face_id, d.face_id, map_x, map_y, cv::INTER_NEAREST, cv::BORDER_CONSTANT,
            cv::Scalar(-1));
  cv::remap(out.depth, d.depth, map_x, map_y, cv::INTER_NEAREST, cv::BORDER_CONSTANT,
            cv::Scalar(0));
  cv::remap(out.valid, d.valid, map_x, map_y, cv::INTER_NEAREST, cv::BORDER_CONSTANT,
            cv::Scalar(0));
  d.camera = camera;
  d.visible_pixels = CountPixelsPerFace(d.face_id, model.faces().size());
  return d;
}

bool LiftRenderPixel(const RenderModel& model, const Rendering& rendering,
                     const Eigen::Vector2d& pixel, Eigen::Vector3d* world, int* face) {
  const int x = static_cast<int>(std::lround(pixel.x()));
  const int y = static_cast<int>(std::lround(pixel.y()));
  if (!(x >= 0 && y >= 0 && x < rendering.face_id.cols && y < rendering.face_id.rows)) {
    return false;
  }
  const int id = rendering.face_id.at<int>(y, x);
  if (id < 0 || !model.faces()[id].textured()) return false;
  const RenderFace& f = model.faces()[id];
  const Eigen::Matrix3d& r = rendering.cam_from_world.rotation;
  const Eigen::Vector3d t_local = model.LocalTranslation(rendering.cam_from_world);
  const Eigen::Vector3d n_c = r * f.normal;
  const double d_c = f.plane_d + n_c.dot(t_local);
  const Eigen::Vector3d ray = PixelRay(rendering.camera, pixel);
  const double denom = n_c.dot(ray);
  if (std::abs(denom) < 1e-15) return false;
  const double z = d_c / denom;
  if (!(z > 0)) return false;
  const Eigen::Vector3d local = r.transpose() * (z * ray - t_local);
  *world = local + model.offset();
  if (face) *face = id;
  return true;
}

}  // namespace citymatch
