// Rendering of the synthetic camera images: the facades drawn with their
// exact plane homographies over a procedural background, then a camera-like
// appearance change.
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/imgproc.hpp>

#include "citymatch/core/error.h"
#include "citymatch/core/log.h"
#include "citymatch/core/timer.h"
#include "citymatch/datasets/synthetic_internal.h"
#include "citymatch/geometry/polygon.h"

namespace citymatch {
namespace synthetic_internal {
namespace {

uint64_t SplitMix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

// Camera pixel ~ H * texture pixel, exact for points of the plane. The world
// origin is subtracted before anything else: R X + t = R (X - O) + (R O + t),
// where R O + t is a camera-frame offset of tens of metres, so no entry of H
// carries the 1e6 magnitude of the CRS coordinates.
Eigen::Matrix3d CameraFromTexture(const FacadePlane& plane, int tex_w, int tex_h,
                                  const ViewGeometry& view) {
  // st = S [x y 1]^T with s = (x + 0.5) / W, t = 1 - (y + 0.5) / H.
  Eigen::Matrix<double, 2, 3> s;
  s << 1.0 / tex_w, 0, 0.5 / tex_w, 0, -1.0 / tex_h, 1.0 - 0.5 / tex_h;
  Eigen::Matrix3d m = Eigen::Matrix3d::Zero();  // X - O = M [x y 1]^T
  m = plane.basis * s;
  m.col(2) -= plane.basis * plane.st_origin;
  const Eigen::Vector3d c = view.R * plane.origin + view.t;
  Eigen::Matrix3d cam = view.R * m;
  cam.col(2) += c;
  return view.K * cam;
}

cv::Mat RasterisePolygon(const std::vector<Eigen::Vector2d>& poly, cv::Size size) {
  cv::Mat mask = cv::Mat::zeros(size, CV_8U);
  if (poly.size() < 3) return mask;
  constexpr int kShift = 8;  // sub-pixel vertex precision of 1/256 px
  std::vector<cv::Point> pts;
  for (const Eigen::Vector2d& p : poly) {
    pts.emplace_back(static_cast<int>(std::lround(p.x() * (1 << kShift))),
                     static_cast<int>(std::lround(p.y() * (1 << kShift))));
  }
  const cv::Point* ptr = pts.data();
  const int n = static_cast<int>(pts.size());
  cv::fillPoly(mask, &ptr, &n, 1, cv::Scalar(255), cv::LINE_8, kShift);
  return mask;
}

// Sky above the horizon of the world's up direction and ground below, both
// with noise. `grain` is kept for the blobs.
cv::Mat PaintSkyAndGround(const ViewGeometry& view, const Eigen::Vector3d& up, double scale,
                          Rand& rng, cv::Mat* grain_out) {
  const cv::Size size(view.width, view.height);
  const Eigen::Matrix3d k_inv = view.K.inverse();

  const cv::Mat clouds = FractalNoise(size, 300 * scale, 4, rng);
  const cv::Mat grain = FractalNoise(size, 24 * scale, 3, rng);
  const cv::Mat coarse = FractalNoise(size, 160 * scale, 2, rng);

  const cv::Vec3f zenith = Jitter({70, 120, 190}, 12, rng);
  const cv::Vec3f horizon = Jitter({190, 205, 220}, 10, rng);
  const cv::Vec3f ground = Jitter({105, 102, 98}, 10, rng);
  const cv::Vec3f far_ground = Jitter({140, 135, 125}, 10, rng);
  const float cloud_amount = static_cast<float>(rng.Uniform(0.2, 0.9));

  cv::Mat img(size, CV_32FC3);
  for (int y = 0; y < size.height; ++y) {
    cv::Vec3f* row = img.ptr<cv::Vec3f>(y);
    const float* cl = clouds.ptr<float>(y);
    const float* gr = grain.ptr<float>(y);
    const float* co = coarse.ptr<float>(y);
    const Eigen::Vector3d row_ray = k_inv.col(1) * y + k_inv.col(2);
    for (int x = 0; x < size.width; ++x) {
      const Eigen::Vector3d ray = row_ray + k_inv.col(0) * x;
      const double sin_elev = up.dot(ray) / (ray.norm() * up.norm());
      cv::Vec3f c;
      if (sin_elev >= 0) {
        const float f = static_cast<float>(std::min(1.0, std::sqrt(sin_elev / 0.7)));
        c = horizon * (1 - f) + zenith * f;
        const float cloud = std::max(0.0f, (cl[x] - (1 - cloud_amount) * 0.6f - 0.25f) * 2.5f);
        const float w = std::min(1.0f, cloud);
        c = c * (1 - w) + cv::Vec3f(235, 235, 238) * (0.85f + 0.15f * gr[x]) * w;
      } else {
        const float f = static_cast<float>(std::min(1.0, -sin_elev / 0.3));
        c = far_ground * (1 - f) + ground * f;
        c *= 0.75f + 0.35f * co[x] + 0.25f * (gr[x] - 0.5f);
      }
      row[x] = c;
    }
  }
  *grain_out = grain;
  return img;
}

// One blob's shape, drawn into `mask` (whose top-left is `o` in the image);
// returns its colour.
cv::Vec3f DrawBlobShape(double bx, double by, double hy, double r, const cv::Point2d& o, Rand& rng,
                        cv::Mat* mask_out) {
  cv::Mat& mask = *mask_out;
  cv::Vec3f col;
  const int kind = rng.Int(0, 3);
  if (kind == 0) {  // tree crown + trunk
    col = Jitter({70, 100, 55}, 15, rng);
    cv::ellipse(mask, cv::Point2d(bx, by) - o, cv::Size2d(r, r * rng.Uniform(0.8, 1.3)),
                rng.Uniform(0, 180), 0, 360, cv::Scalar(255), cv::FILLED);
    cv::rectangle(mask, cv::Point2d(bx - r * 0.08, by) - o,
                  cv::Point2d(bx + r * 0.08, by + r * 2) - o, cv::Scalar(255), cv::FILLED);
  } else if (kind == 1) {  // distant building
    col = Jitter({170, 160, 145}, 25, rng);
    cv::rectangle(mask, cv::Point2d(bx - r, by - r * rng.Uniform(0.6, 1.5)) - o,
                  cv::Point2d(bx + r, hy + r * 0.2) - o, cv::Scalar(255), cv::FILLED);
  } else if (kind == 2) {  // vehicle
    col = Jitter({120, 120, 130}, 40, rng);
    const double vy = hy + rng.Uniform(0.2, 1.5) * r;
    cv::ellipse(mask, cv::Point2d(bx, vy) - o, cv::Size2d(r, r * 0.35), 0, 0, 360, cv::Scalar(255),
                cv::FILLED);
  } else {  // pole or sign
    col = Jitter({90, 90, 95}, 20, rng);
    cv::rectangle(mask, cv::Point2d(bx - 0.05 * r, by - r * 1.5) - o,
                  cv::Point2d(bx + 0.05 * r, hy + r * 0.6) - o, cv::Scalar(255), cv::FILLED);
  }
  return col;
}

// Blobs along the horizon line (or the image middle if the horizon is off
// screen): trees, distant houses, cars, poles, so the background has texture
// but nothing that matches a facade.
void PaintHorizonBlobs(const ViewGeometry& view, const Eigen::Vector3d& up, double scale,
                       const cv::Mat& grain, Rand& rng, cv::Mat* img_out) {
  cv::Mat& img = *img_out;
  const cv::Size size(view.width, view.height);
  const Eigen::Vector3d line = view.K.inverse().transpose() * up;  // l . (x, y, 1) = 0
  const int num_blobs = rng.Int(12, 28);
  for (int i = 0; i < num_blobs; ++i) {
    const double bx = rng.Uniform(0, size.width);
    double hy = size.height * 0.5;
    if (std::abs(line.y()) > 1e-12) hy = -(line.x() * bx + line.z()) / line.y();
    hy = std::clamp(hy, -0.2 * size.height, 1.2 * size.height);
    const double r = rng.Uniform(20, 140) * scale;
    const double by = hy + rng.Uniform(-1.2, 0.6) * r;
    // Drawn into a local mask around the blob: a full-size mask per blob
    // costs more than the rest of the background.
    const int half = static_cast<int>(std::ceil(3.2 * r)) + 2;
    const cv::Rect box =
        cv::Rect(static_cast<int>(bx) - half, static_cast<int>(std::min(by, hy)) - half, 2 * half,
                 2 * half + static_cast<int>(std::abs(hy - by))) &
        cv::Rect(0, 0, size.width, size.height);
    if (box.area() == 0) continue;
    cv::Mat mask = cv::Mat::zeros(box.size(), CV_8U);
    const cv::Point2d o(box.x, box.y);
    const cv::Vec3f col = DrawBlobShape(bx, by, hy, r, o, rng, &mask);
    for (int y = 0; y < box.height; ++y) {
      const uchar* m = mask.ptr<uchar>(y);
      cv::Vec3f* row = img.ptr<cv::Vec3f>(box.y + y);
      const float* gr = grain.ptr<float>(box.y + y);
      for (int x = 0; x < box.width; ++x) {
        if (m[x]) row[box.x + x] = col * (0.6f + 0.8f * gr[box.x + x]);
      }
    }
  }
}

// Sky, ground and horizon blobs; see PaintSkyAndGround and PaintHorizonBlobs.
cv::Mat RenderBackgroundAt(const ViewGeometry& view, Rand& rng) {
  const Eigen::Vector3d up = view.R * Eigen::Vector3d::UnitZ();  // up in camera frame
  const double scale = std::max(view.width, view.height) / 1280.0;
  cv::Mat grain;
  cv::Mat img = PaintSkyAndGround(view, up, scale, rng, &grain);
  PaintHorizonBlobs(view, up, scale, grain, rng, &img);
  cv::Mat out;
  img.convertTo(out, CV_8UC3);
  return out;
}

// Large images get their (smooth) background at half resolution: it is
// most of the render time and the sensor noise added later hides the
// upsampling.
cv::Mat RenderBackground(const ViewGeometry& view, Rand& rng) {
  if (std::max(view.width, view.height) <= 1600) return RenderBackgroundAt(view, rng);
  ViewGeometry half = view;
  half.width = (view.width + 1) / 2;
  half.height = (view.height + 1) / 2;
  half.K.row(0) *= 0.5;
  half.K.row(1) *= 0.5;
  half.K(0, 2) = (view.K(0, 2) + 0.5) * 0.5 - 0.5;
  half.K(1, 2) = (view.K(1, 2) + 0.5) * 0.5 - 0.5;
  cv::Mat out;
  cv::resize(RenderBackgroundAt(half, rng), out, cv::Size(view.width, view.height), 0, 0,
             cv::INTER_LINEAR);
  return out;
}

// Camera-like appearance change: per-channel gain, bias and gamma, a mild
// blur (it also softens the hard polygon edges) and sensor noise.
void ApplyPhotometric(cv::Mat* rgb, Rand& rng) {
  cv::Mat lut(1, 256, CV_8UC3);
  for (int c = 0; c < 3; ++c) {
    const double gain = rng.Uniform(0.85, 1.15);
    const double bias = rng.Uniform(-12, 12);
    const double gamma = rng.Uniform(0.85, 1.18);
    for (int v = 0; v < 256; ++v) {
      const double o = 255.0 * std::pow(v / 255.0, gamma) * gain + bias;
      lut.at<cv::Vec3b>(0, v)[c] = cv::saturate_cast<uchar>(o);
    }
  }
  cv::LUT(*rgb, lut, *rgb);
  const double sigma = rng.Uniform(0.5, 1.0);
  cv::GaussianBlur(*rgb, *rgb, cv::Size(0, 0), sigma);
  cv::Mat noise(rgb->size(), CV_16SC3);
  rng.cv_rng().fill(noise, cv::RNG::NORMAL, 0.0, rng.Uniform(1.5, 3.5));
  cv::Mat wide;
  rgb->convertTo(wide, CV_16SC3);
  wide += noise;
  wide.convertTo(*rgb, CV_8UC3);
}

}  // namespace

uint64_t MixSeed(uint64_t seed, uint64_t a, uint64_t b) {
  uint64_t s = SplitMix64(seed ^ SplitMix64(a + 0x1234567ull) ^ SplitMix64(b + 0x89ABCDEFull));
  return s == 0 ? 1 : s;  // cv::RNG maps state 0 to a fixed other state
}

bool SeedPlane(const TexturedFace& face, FacadePlane* plane, std::string* why) {
  try {
    const TextureMapping m = TextureMapping::Seed(face);
    plane->origin = m.origin();
    plane->st_origin = m.st_origin();
    plane->basis = m.basis();
    return true;
  } catch (const Error& e) {
    *why = e.what();
    return false;
  }
}

ProjectedFace ProjectFace(const SceneFace& face, const ViewGeometry& view) {
  ProjectedFace out;
  if (face.ring.size() < 3) return out;
  const Eigen::Vector3d c = view.R * face.plane.origin + view.t;
  std::vector<Eigen::Vector3d> cam;
  for (const Eigen::Vector3d& x : face.ring) cam.push_back(view.R * (x - face.plane.origin) + c);
  cam = ClipPolygonNearPlane(cam, kNearPlane);
  if (cam.size() < 3) return out;
  out.in_front = true;
  std::vector<Eigen::Vector2d> img;
  for (const Eigen::Vector3d& x : cam) {
    out.depth += x.z() / cam.size();
    const Eigen::Vector3d p = view.K * x;
    img.emplace_back(p.x() / p.z(), p.y() / p.z());
  }
  const double w = view.width, h = view.height;
  out.image = ClipPolygonToBox(img, -w, -h, 2 * w, 2 * h);
  return out;
}

double ImageArea(const SceneFace& face, const ViewGeometry& view) {
  const ProjectedFace p = ProjectFace(face, view);
  if (!p.in_front) return 0;
  const std::vector<Eigen::Vector2d> in =
      ClipPolygonToBox(p.image, -0.5, -0.5, view.width - 0.5, view.height - 0.5);
  return std::abs(SignedArea2dAboutOrigin(in));
}

cv::Mat FractalNoise(cv::Size size, double cell_px, int octaves, Rand& rng) {
  cv::Mat sum = cv::Mat::zeros(size, CV_32F);
  double amp = 1.0, total = 0.0, cell = cell_px;
  for (int o = 0; o < octaves; ++o) {
    const int gw = std::max(2, static_cast<int>(std::ceil(size.width / cell)) + 1);
    const int gh = std::max(2, static_cast<int>(std::ceil(size.height / cell)) + 1);
    cv::Mat grid(gh, gw, CV_32F);
    rng.cv_rng().fill(grid, cv::RNG::UNIFORM, 0.0, 1.0);
    cv::Mat up;
    cv::resize(grid, up, size, 0, 0, cv::INTER_CUBIC);
    sum += up * amp;
    total += amp;
    amp *= 0.5;
    cell = std::max(2.0, cell * 0.5);
  }
  sum /= total;
  cv::Mat clipped;
  cv::max(sum, 0.0, clipped);
  cv::min(clipped, 1.0, clipped);
  return clipped;
}

cv::Vec3f Jitter(const cv::Vec3f& c, double amount, Rand& rng) {
  const double b = rng.Gauss(amount);
  return cv::Vec3f(static_cast<float>(c[0] + b + rng.Gauss(amount * 0.25)),
                   static_cast<float>(c[1] + b + rng.Gauss(amount * 0.25)),
                   static_cast<float>(c[2] + b + rng.Gauss(amount * 0.25)));
}

RenderResult RenderView(const std::vector<SceneFace>& faces, const ViewGeometry& view,
                        uint64_t seed, bool photometric) {
  Rand rng(seed);
  RenderResult result;
  Timer timer;
  result.image = RenderBackground(view, rng);
  const double t_background = timer.ElapsedSeconds();
  result.in_front.assign(faces.size(), false);
  result.visible_pixels.assign(faces.size(), 0);
  const cv::Size size(view.width, view.height);

  std::vector<ProjectedFace> projected;
  std::vector<int> order;
  for (size_t i = 0; i < faces.size(); ++i) {
    projected.push_back(ProjectFace(faces[i], view));
    result.in_front[i] = projected.back().in_front;
    if (projected.back().in_front && projected.back().image.size() >= 3) order.push_back(i);
  }
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return projected[a].depth > projected[b].depth; });

  cv::Mat labels = cv::Mat::zeros(size, CV_16U);
  for (int i : order) {
    const cv::Mat mask = RasterisePolygon(projected[i].image, size);
    const cv::Rect roi = cv::boundingRect(mask);
    if (roi.area() == 0) continue;
    const cv::Mat& tex = *faces[i].texture;
    Eigen::Matrix3d h = CameraFromTexture(faces[i].plane, tex.cols, tex.rows, view);
    Eigen::Matrix3d shift = Eigen::Matrix3d::Identity();
    shift(0, 2) = -roi.x;
    shift(1, 2) = -roi.y;
    const Eigen::Matrix3d tex_from_roi = (shift * h).inverse();
    cv::Mat m(3, 3, CV_64F);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) m.at<double>(r, c) = tex_from_roi(r, c);
    cv::Mat warped;
    cv::warpPerspective(tex, warped, m, roi.size(), cv::INTER_LINEAR | cv::WARP_INVERSE_MAP,
                        cv::BORDER_REPLICATE);
    warped.copyTo(result.image(roi), mask(roi));
    labels(roi).setTo(cv::Scalar(i + 1), mask(roi));
  }
  for (int y = 0; y < size.height; ++y) {
    const uint16_t* l = labels.ptr<uint16_t>(y);
    for (int x = 0; x < size.width; ++x) {
      if (l[x]) ++result.visible_pixels[l[x] - 1];
    }
  }
  const double t_faces = timer.ElapsedSeconds();
  if (photometric) ApplyPhotometric(&result.image, rng);
  char buf[160];
  std::snprintf(buf, sizeof(buf),
                "synth render %dx%d: background %.3f s, %zu faces %.3f s, photometric %.3f s",
                view.width, view.height, t_background, faces.size(), t_faces - t_background,
                timer.ElapsedSeconds() - t_faces);
  LogDebug(buf);
  return result;
}

}  // namespace synthetic_internal
}  // namespace citymatch
