#include "citymatch/datasets/synthetic.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <numeric>
#include <opencv2/imgproc.hpp>
#include <set>
#include <sstream>

#include "citymatch/citygml/city_model.h"
#include "citymatch/citygml/texture_coords_io.h"
#include "citymatch/citygml/texture_mapping.h"
#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/log.h"
#include "citymatch/core/progress.h"
#include "citymatch/core/timer.h"
#include "citymatch/datasets/tum_facade.h"
#include "citymatch/geometry/polygon.h"
#include "citymatch/geometry/pose_io.h"
#include "citymatch/geometry/rigid3d.h"
#include "citymatch/image/image.h"

namespace citymatch {
namespace {

// ---------------------------------------------------------------------------
// Deterministic randomness. cv::RNG's sequence is fixed by its 64-bit state
// and does not depend on the standard library, so output is byte-identical
// across builds for the same seed.

uint64_t SplitMix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

uint64_t MixSeed(uint64_t seed, uint64_t a, uint64_t b = 0) {
  uint64_t s = SplitMix64(seed ^ SplitMix64(a + 0x1234567ull) ^ SplitMix64(b + 0x89ABCDEFull));
  return s == 0 ? 1 : s;  // cv::RNG maps state 0 to a fixed other state
}

class Rand {
 public:
  explicit Rand(uint64_t state) : rng_(state) {}
  double Uniform(double a, double b) { return a + (b - a) * rng_.uniform(0.0, 1.0); }
  int Int(int a, int b) { return a + static_cast<int>(rng_.uniform(0, b - a + 1)); }  // [a, b]
  bool Chance(double p) { return rng_.uniform(0.0, 1.0) < p; }
  double Gauss(double sigma) { return rng_.gaussian(sigma); }
  cv::RNG& cv_rng() { return rng_; }

 private:
  cv::RNG rng_;
};

// ---------------------------------------------------------------------------
// Seed-layout helpers.

std::string Extension(const std::string& path) {
  const size_t slash = path.find_last_of('/');
  const size_t dot = path.find_last_of('.');
  if (dot == std::string::npos || (slash != std::string::npos && dot < slash)) return "";
  return path.substr(dot);
}

std::string ReplaceExtension(const std::string& path, const std::string& ext) {
  const std::string old = Extension(path);
  return path.substr(0, path.size() - old.size()) + ext;
}

// The plane of a face: X = origin + basis (st - st_origin), from the seed's
// basis method (PROTOCOLS.md), so the rendered GT is the GT that the
// evaluation uses.
struct FacadePlane {
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  Eigen::Vector2d st_origin = Eigen::Vector2d::Zero();
  Eigen::Matrix<double, 3, 2> basis = Eigen::Matrix<double, 3, 2>::Zero();
};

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

// ---------------------------------------------------------------------------
// Rendering.

struct ViewGeometry {
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  // cam_from_world
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  int width = 0;
  int height = 0;
};

struct SceneFace {
  const cv::Mat* texture = nullptr;  // 8-bit RGB
  FacadePlane plane;
  std::vector<Eigen::Vector3d> ring;  // open ring, world coordinates
};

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

constexpr double kNearPlane = 0.1;  // metres
// A last ring vertex this close (m) to the first is its closing duplicate.
constexpr double kClosingTolerance = 1e-9;

struct ProjectedFace {
  bool in_front = false;
  double depth = 0;                    // mean camera z of the clipped ring
  std::vector<Eigen::Vector2d> image;  // clipped polygon in pixels
};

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

// Area (px^2) of the face's projection inside the image, ignoring occlusion.
double ImageArea(const SceneFace& face, const ViewGeometry& view) {
  const ProjectedFace p = ProjectFace(face, view);
  if (!p.in_front) return 0;
  const std::vector<Eigen::Vector2d> in =
      ClipPolygonToBox(p.image, -0.5, -0.5, view.width - 0.5, view.height - 0.5);
  return std::abs(SignedArea2dAboutOrigin(in));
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

// Multi-scale value noise in [0, 1] (float): random grids upsampled with
// bicubic interpolation, so nothing repeats.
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

// Mostly a brightness change with a little tint, so colours stay plausible.
cv::Vec3f Jitter(const cv::Vec3f& c, double amount, Rand& rng) {
  const double b = rng.Gauss(amount);
  return cv::Vec3f(static_cast<float>(c[0] + b + rng.Gauss(amount * 0.25)),
                   static_cast<float>(c[1] + b + rng.Gauss(amount * 0.25)),
                   static_cast<float>(c[2] + b + rng.Gauss(amount * 0.25)));
}

// Sky above the horizon of the world's up direction, ground below, both with
// noise, and seeded blobs (trees, distant buildings, vehicles) near the
// horizon, so the background has texture but nothing that matches a facade.
cv::Mat RenderBackgroundAt(const ViewGeometry& view, Rand& rng) {
  const cv::Size size(view.width, view.height);
  const Eigen::Vector3d up = view.R * Eigen::Vector3d::UnitZ();  // up in camera frame
  const Eigen::Matrix3d k_inv = view.K.inverse();
  const double scale = std::max(view.width, view.height) / 1280.0;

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

  // Blobs along the horizon line (or the image middle if the horizon is off
  // screen): trees, distant houses, cars, poles.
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
      cv::ellipse(mask, cv::Point2d(bx, vy) - o, cv::Size2d(r, r * 0.35), 0, 0, 360,
                  cv::Scalar(255), cv::FILLED);
    } else {  // pole or sign
      col = Jitter({90, 90, 95}, 20, rng);
      cv::rectangle(mask, cv::Point2d(bx - 0.05 * r, by - r * 1.5) - o,
                    cv::Point2d(bx + 0.05 * r, hy + r * 0.6) - o, cv::Scalar(255), cv::FILLED);
    }
    for (int y = 0; y < box.height; ++y) {
      const uchar* m = mask.ptr<uchar>(y);
      cv::Vec3f* row = img.ptr<cv::Vec3f>(box.y + y);
      const float* gr = grain.ptr<float>(box.y + y);
      for (int x = 0; x < box.width; ++x) {
        if (m[x]) row[box.x + x] = col * (0.6f + 0.8f * gr[box.x + x]);
      }
    }
  }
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

struct RenderResult {
  cv::Mat image;
  std::vector<bool> in_front;
  std::vector<long> visible_pixels;  // after occlusion by nearer faces
};

// Draws every face (painter's order, far to near) over the background. Each
// facade pixel is the texture bilinearly sampled at the exact inverse
// homography, so the GT pose maps the ring onto what is drawn.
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

// ---------------------------------------------------------------------------
// Image size of a seed camera from K. The principal points of the seed's
// cameras are not at the image centres, so the two known cameras are listed;
// others get twice the principal point.

cv::Size InferImageSize(const Eigen::Matrix3d& k) {
  struct Known {
    double cx, cy;
    int w, h;
  };
  static const Known kKnown[] = {{1228.631, 1041.748, 2464, 2056},   // car (3D Mapping)
                                 {2649.879, 1951.823, 5280, 3956}};  // UAV (DJI)
  for (const Known& c : kKnown) {
    if (std::abs(k(0, 2) - c.cx) < 2 && std::abs(k(1, 2) - c.cy) < 2) return {c.w, c.h};
  }
  return {2 * static_cast<int>(std::lround(k(0, 2) + 0.5)),
          2 * static_cast<int>(std::lround(k(1, 2) + 0.5))};
}

// Halves image and K until the long side fits; K keeps the pixel-centre
// convention: c' = (c + 0.5) f - 0.5.
void FitImageSize(int max_long_side, Eigen::Matrix3d* k, cv::Size* size) {
  double f = 1.0;
  while (max_long_side > 0 && std::max(size->width, size->height) * f > max_long_side) f *= 0.5;
  if (f == 1.0) return;
  Eigen::Matrix3d s = *k;
  s(0, 0) *= f;
  s(0, 1) *= f;
  s(1, 1) *= f;
  s(0, 2) = (s(0, 2) + 0.5) * f - 0.5;
  s(1, 2) = (s(1, 2) + 0.5) * f - 0.5;
  *k = s;
  *size = cv::Size(static_cast<int>(std::lround(size->width * f)),
                   static_cast<int>(std::lround(size->height * f)));
}

std::string ResolvePath(const std::string& root, const std::string& path) {
  return IsAbsolutePath(path) ? path : JoinPath(root, path);
}

bool SamePose(const TumPair& a, const TumPair& b) {
  return a.K == b.K && a.cam_from_world.rotation == b.cam_from_world.rotation &&
         a.cam_from_world.translation == b.cam_from_world.translation;
}

// ---------------------------------------------------------------------------
// Procedural facades. A facade is a grid of window axes over floors, with
// a ground floor of doors and shop windows; every element is drawn with
// per-window variation (reflections, blinds, curtains, shutters, dirt), so
// the texture repeats as real facades do without being periodic.

struct FacadeDesign {
  int floors = 4;
  int columns = 4;
  double margin = 1.2;   // m, left/right of the outer window axes
  double spacing = 2.8;  // m between window axes
  double ground_h = 4.0;
  double floor_h = 3.2;
  double attic_h = 1.0;
  double Width() const { return 2 * margin + columns * spacing; }
  double Height() const { return ground_h + floors * floor_h + attic_h; }
};

FacadeDesign RandomDesign(Rand& rng) {
  FacadeDesign d;
  d.floors = rng.Int(2, 4);
  d.columns = rng.Int(3, 6);
  d.margin = rng.Uniform(0.8, 1.6);
  d.spacing = rng.Uniform(2.5, 3.2);
  d.ground_h = rng.Uniform(3.6, 4.6);
  d.floor_h = rng.Uniform(3.0, 3.5);
  d.attic_h = rng.Uniform(0.6, 1.4);
  return d;
}

class FacadePainter {
 public:
  FacadePainter(const FacadeDesign& d, int long_side, Rand& rng)
      : d_(d), rng_(rng), ppm_(long_side / std::max(d.Width(), d.Height())) {
    width_ = static_cast<int>(std::lround(d.Width() * ppm_));
    height_ = static_cast<int>(std::lround(d.Height() * ppm_));
    img_ = cv::Mat(height_, width_, CV_32FC3);
  }

  cv::Mat Paint() {
    PaintWall();
    PaintGroundFloor();
    PaintCornices();
    for (int f = 0; f < d_.floors; ++f) {
      for (int c = 0; c < d_.columns; ++c) PaintWindow(f, c);
    }
    PaintDrainpipes();
    PaintDirt();
    cv::Mat out;
    img_.convertTo(out, CV_8UC3);
    return out;
  }

 private:
  // Metres (x from the left edge, z above the ground) to pixels.
  cv::Point Px(double x, double z) const {
    return cv::Point(static_cast<int>(std::lround(x * ppm_)),
                     static_cast<int>(std::lround((d_.Height() - z) * ppm_)));
  }
  cv::Rect Box(double x0, double z0, double x1, double z1) const {
    const cv::Point a = Px(x0, z1), b = Px(x1, z0);
    return cv::Rect(a, b) & cv::Rect(0, 0, width_, height_);
  }
  void Fill(double x0, double z0, double x1, double z1, const cv::Vec3f& c) {
    const cv::Rect r = Box(x0, z0, x1, z1);
    if (r.area() > 0) img_(r).setTo(cv::Scalar(c[0], c[1], c[2]));
  }
  void Line(double x0, double z0, double x1, double z1, const cv::Vec3f& c, double width_m) {
    const int t = std::max(1, static_cast<int>(std::lround(width_m * ppm_)));
    cv::line(img_, Px(x0, z0), Px(x1, z1), cv::Scalar(c[0], c[1], c[2]), t, cv::LINE_AA);
  }
  double AxisX(int c) const { return d_.margin + (c + 0.5) * d_.spacing; }

  void PaintWall() {
    static const cv::Vec3f kPlaster[] = {{225, 210, 170}, {215, 180, 120}, {235, 220, 150},
                                         {225, 190, 180}, {200, 200, 195}, {190, 205, 180},
                                         {232, 230, 224}, {205, 160, 130}};
    brick_ = rng_.Chance(0.3);
    wall_ = brick_ ? Jitter({150, 75, 55}, 12, rng_) : Jitter(kPlaster[rng_.Int(0, 7)], 8, rng_);
    img_.setTo(cv::Scalar(wall_[0], wall_[1], wall_[2]));
    if (brick_) {
      const cv::Vec3f mortar = Jitter({190, 185, 175}, 8, rng_);
      img_.setTo(cv::Scalar(mortar[0], mortar[1], mortar[2]));
      const double bh = 0.075, bl = 0.25, gap = 0.012;
      for (int row = 0; row * bh < d_.Height(); ++row) {
        const double z0 = row * bh;
        const double off = (row % 2) * bl * 0.5;
        for (double x = -off; x < d_.Width(); x += bl) {
          Fill(x + gap, z0 + gap, x + bl, z0 + bh, wall_ * rng_.Uniform(0.82, 1.15));
        }
      }
    }
    surround_ = !brick_ && rng_.Chance(0.6);
    static const cv::Vec3f kFrames[] = {{240, 240, 236}, {75, 52, 38}, {45, 70, 50}, {60, 60, 65}};
    frame_ = kFrames[rng_.Int(0, 3)];
    shutters_ = rng_.Chance(0.35);
    shutter_ = rng_.Chance(0.5) ? Jitter({60, 95, 65}, 10, rng_) : Jitter({120, 85, 55}, 10, rng_);
    window_w_ = std::min(d_.spacing - 0.9, rng_.Uniform(1.0, 1.35));
    window_h_ = std::min(d_.floor_h - 1.3, rng_.Uniform(1.4, 1.75));
  }

  void PaintGroundFloor() {
    const cv::Vec3f stone = Jitter(brick_ ? cv::Vec3f(175, 170, 160) : wall_ * 0.85f, 8, rng_);
    Fill(0, 0, d_.Width(), d_.ground_h, stone);
    for (double z = 0.4; z < d_.ground_h - 0.3; z += 0.45) {  // rustication joints
      Line(0, z, d_.Width(), z, stone * 0.7f, 0.03);
    }
    Fill(0, 0, d_.Width(), 0.35, stone * 0.75f);  // plinth
    const int door = rng_.Int(0, d_.columns - 1);
    for (int c = 0; c < d_.columns; ++c) {
      const double x = AxisX(c);
      if (c == door || rng_.Chance(0.15)) {
        PaintDoor(x);
      } else if (rng_.Chance(0.65)) {
        PaintShopWindow(x);
      } else {
        PaintGlass(x - window_w_ / 2, 1.1, x + window_w_ / 2, 1.1 + window_h_);
        PaintFrame(x - window_w_ / 2, 1.1, x + window_w_ / 2, 1.1 + window_h_, true);
      }
    }
  }

  void PaintDoor(double x) {
    const double w = rng_.Uniform(1.0, 1.4),
                 h = std::min(d_.ground_h - 0.6, rng_.Uniform(2.2, 2.6));
    const cv::Vec3f wood = Jitter({95, 60, 38}, 15, rng_);
    Fill(x - w / 2 - 0.12, 0, x + w / 2 + 0.12, h + 0.12, wall_ * 0.6f);
    Fill(x - w / 2, 0.05, x + w / 2, h, wood);
    for (int side = 0; side < 2; ++side) {  // two leaves with panels
      const double x0 = x - w / 2 + side * w / 2;
      Fill(x0 + 0.08, 0.25, x0 + w / 2 - 0.08, h * 0.45, wood * 0.75f);
      Fill(x0 + 0.08, h * 0.5, x0 + w / 2 - 0.08, h - 0.1, wood * 0.8f);
    }
    Line(x, 0.05, x, h, wood * 0.5f, 0.02);
    if (rng_.Chance(0.6)) PaintGlass(x - w / 2, h + 0.15, x + w / 2, h + 0.55);
  }

  void PaintShopWindow(double x) {
    const double w = d_.spacing - rng_.Uniform(0.4, 0.8);
    const double top = std::min(d_.ground_h - 0.8, rng_.Uniform(2.6, 3.0));
    PaintGlass(x - w / 2, 0.45, x + w / 2, top);
    const cv::Vec3f frame = Jitter({50, 50, 55}, 10, rng_);
    PaintFrameColour(x - w / 2, 0.45, x + w / 2, top, frame, 0.08, false);
    if (rng_.Chance(0.7)) {  // sign band with "lettering"
      static const cv::Vec3f kSigns[] = {
          {180, 40, 40}, {30, 60, 120}, {230, 200, 60}, {40, 110, 60}, {30, 30, 30}};
      const cv::Vec3f sign = kSigns[rng_.Int(0, 4)];
      const double z0 = top + 0.15, z1 = std::min(d_.ground_h - 0.2, top + 0.6);
      Fill(x - w / 2, z0, x + w / 2, z1, sign);
      const cv::Vec3f ink =
          sign[0] + sign[1] + sign[2] > 350 ? cv::Vec3f(20, 20, 20) : cv::Vec3f(240, 240, 230);
      double lx = x - w / 2 + 0.2;
      while (lx < x + w / 2 - 0.3) {
        const double lw = rng_.Uniform(0.08, 0.22);
        Fill(lx, z0 + 0.1, lx + lw, z1 - 0.1, ink);
        lx += lw + rng_.Uniform(0.04, 0.12) + (rng_.Chance(0.15) ? 0.2 : 0);
      }
    }
  }

  void PaintCornices() {
    const cv::Vec3f light = Jitter(wall_ * 1.12f, 5, rng_);
    Fill(0, d_.ground_h - 0.1, d_.Width(), d_.ground_h + 0.2, light);
    Line(0, d_.ground_h - 0.12, d_.Width(), d_.ground_h - 0.12, wall_ * 0.55f, 0.04);
    const bool bands = rng_.Chance(0.6);
    for (int f = 1; bands && f < d_.floors; ++f) {
      const double z = d_.ground_h + f * d_.floor_h;
      Fill(0, z - 0.05, d_.Width(), z + 0.08, light);
    }
    const double zc = d_.Height() - d_.attic_h;
    Fill(0, zc, d_.Width(), zc + 0.4, light);
    Line(0, zc - 0.02, d_.Width(), zc - 0.02, wall_ * 0.5f, 0.06);
    for (double x = 0.1; x < d_.Width(); x += 0.3)
      Fill(x, zc + 0.05, x + 0.12, zc + 0.15, light * 0.8f);
    Fill(0, d_.Height() - 0.15, d_.Width(), d_.Height(), Jitter({120, 110, 105}, 10, rng_));
  }

  // Glass: dark interior, a vertical gradient of reflected sky and a slanted
  // highlight whose position and strength differ per window.
  void PaintGlass(double x0, double z0, double x1, double z1) {
    const cv::Rect r = Box(x0, z0, x1, z1);
    if (r.area() == 0) return;
    const cv::Vec3f dark = Jitter({35, 42, 52}, 8, rng_);
    const cv::Vec3f sky = Jitter({150, 170, 195}, 15, rng_);
    const double refl = rng_.Uniform(0.15, 0.6);
    const double band = rng_.Uniform(-0.5, 1.5), band_w = rng_.Uniform(0.08, 0.3);
    const double slope = rng_.Uniform(0.4, 1.2);
    for (int y = 0; y < r.height; ++y) {
      cv::Vec3f* row = img_.ptr<cv::Vec3f>(r.y + y);
      const double v = static_cast<double>(y) / r.height;
      for (int x = 0; x < r.width; ++x) {
        const double u = static_cast<double>(x) / r.width;
        double w = refl * (1.0 - v);
        const double dist = std::abs(u + slope * v - band);
        if (dist < band_w) w += 0.35 * (1 - dist / band_w);
        w = std::min(w, 0.95);
        row[r.x + x] = dark * static_cast<float>(1 - w) + sky * static_cast<float>(w);
      }
    }
    if (rng_.Chance(0.4)) {  // curtains
      const cv::Vec3f cloth = Jitter({215, 205, 185}, 20, rng_);
      const double cw = (x1 - x0) * rng_.Uniform(0.12, 0.3);
      Fill(x0, z0, x0 + cw, z1, cloth * 0.9f);
      if (rng_.Chance(0.7)) Fill(x1 - cw, z0, x1, z1, cloth);
    }
    if (rng_.Chance(0.3)) {  // roller blind pulled down part way
      const cv::Vec3f blind = Jitter({195, 190, 178}, 15, rng_);
      const double zb = z1 - (z1 - z0) * rng_.Uniform(0.1, 0.9);
      Fill(x0, zb, x1, z1, blind);
      for (double z = zb + 0.04; z < z1; z += 0.06) Line(x0, z, x1, z, blind * 0.85f, 0.01);
    }
  }

  void PaintFrameColour(double x0, double z0, double x1, double z1, const cv::Vec3f& c, double t,
                        bool mullions) {
    Fill(x0, z0, x1, z0 + t, c);
    Fill(x0, z1 - t, x1, z1, c);
    Fill(x0, z0, x0 + t, z1, c);
    Fill(x1 - t, z0, x1, z1, c);
    if (mullions) {
      const double xm = (x0 + x1) / 2, zt = z1 - (z1 - z0) * 0.3;
      Fill(xm - t / 2, z0, xm + t / 2, z1, c);
      Fill(x0, zt - t / 2, x1, zt + t / 2, c);
    }
  }
  void PaintFrame(double x0, double z0, double x1, double z1, bool mullions) {
    PaintFrameColour(x0, z0, x1, z1, frame_, 0.07, mullions && rng_.Chance(0.85));
  }

  void PaintWindow(int floor, int column) {
    const double x = AxisX(column) + rng_.Gauss(0.01);
    const double w = window_w_, h = window_h_;
    const double z0 = d_.ground_h + floor * d_.floor_h + rng_.Uniform(0.8, 0.95);
    const double x0 = x - w / 2, x1 = x + w / 2, z1 = z0 + h;
    if (surround_) Fill(x0 - 0.13, z0 - 0.1, x1 + 0.13, z1 + 0.15, wall_ * 1.1f);
    if (brick_) Fill(x0 - 0.05, z1, x1 + 0.05, z1 + 0.16, wall_ * 0.75f);  // soldier course
    const bool closed = shutters_ && rng_.Chance(0.12);
    if (closed) {
      PaintShutter(x0, z0, x, z1);
      PaintShutter(x, z0, x1, z1);
    } else {
      PaintGlass(x0, z0, x1, z1);
      PaintFrame(x0, z0, x1, z1, true);
      if (shutters_) {
        PaintShutter(x0 - w / 2 - 0.02, z0, x0 - 0.02, z1);
        PaintShutter(x1 + 0.02, z0, x1 + w / 2 + 0.02, z1);
      }
    }
    const cv::Vec3f sill = Jitter({215, 210, 200}, 8, rng_);
    Fill(x0 - 0.08, z0 - 0.08, x1 + 0.08, z0, sill);
    Line(x0 - 0.08, z0 - 0.1, x1 + 0.08, z0 - 0.1, wall_ * 0.6f, 0.025);
    if (rng_.Chance(0.5)) {  // rain streak under the sill
      const double sx = rng_.Uniform(x0, x1), len = rng_.Uniform(0.3, 1.2);
      Darken(sx - 0.08, z0 - 0.1 - len, sx + 0.08, z0 - 0.1, rng_.Uniform(0.8, 0.93));
    }
  }

  void PaintShutter(double x0, double z0, double x1, double z1) {
    const cv::Vec3f c = shutter_ * static_cast<float>(rng_.Uniform(0.92, 1.08));
    Fill(x0, z0, x1, z1, c);
    for (double z = z0 + 0.05; z < z1 - 0.03; z += 0.055)
      Line(x0 + 0.04, z, x1 - 0.04, z, c * 0.7f, 0.012);
    PaintFrameColour(x0, z0, x1, z1, c * 0.85f, 0.04, false);
  }

  void PaintDrainpipes() {
    const cv::Vec3f pipe = Jitter({150, 150, 150}, 15, rng_);
    const double gutter_z = d_.Height() - 0.2;
    std::vector<double> xs = {rng_.Uniform(0.2, d_.margin * 0.6)};
    if (rng_.Chance(0.5)) xs.push_back(d_.Width() - rng_.Uniform(0.2, d_.margin * 0.6));
    for (double x : xs) {
      Fill(x - 0.05, 0.1, x + 0.05, gutter_z, pipe);
      Fill(x - 0.05, 0.1, x - 0.02, gutter_z, pipe * 0.75f);
      for (double z = 1.5; z < gutter_z; z += rng_.Uniform(1.8, 2.2)) {
        Fill(x - 0.08, z, x + 0.08, z + 0.05, pipe * 0.6f);
      }
    }
  }

  void Darken(double x0, double z0, double x1, double z1, double factor) {
    const cv::Rect r = Box(x0, z0, x1, z1);
    if (r.area() > 0) img_(r) *= factor;
  }

  // Weathering: low-frequency dirt, darker towards the ground, and grain.
  void PaintDirt() {
    const cv::Size size(width_, height_);
    const cv::Mat dirt = FractalNoise(size, 1.5 * ppm_, 3, rng_);
    const cv::Mat grain = FractalNoise(size, 3.0, 2, rng_);
    for (int y = 0; y < height_; ++y) {
      cv::Vec3f* row = img_.ptr<cv::Vec3f>(y);
      const float* di = dirt.ptr<float>(y);
      const float* gr = grain.ptr<float>(y);
      const float ground = 1.0f - 0.12f * std::pow(static_cast<float>(y) / height_, 4.0f);
      for (int x = 0; x < width_; ++x) {
        const float f = (0.86f + 0.2f * di[x]) * ground;
        row[x] = row[x] * f + cv::Vec3f(1, 1, 1) * (14.0f * (gr[x] - 0.5f));
      }
    }
  }

  const FacadeDesign& d_;
  Rand& rng_;
  double ppm_;
  int width_ = 0, height_ = 0;
  cv::Mat img_;
  bool brick_ = false, surround_ = false, shutters_ = false;
  cv::Vec3f wall_, frame_, shutter_;
  double window_w_ = 1.2, window_h_ = 1.6;
};

// ---------------------------------------------------------------------------
// The procedural street as a textured city model, written the way producers
// write them: one texture atlas shared by all street walls (shelf packed,
// 2 px gaps, black fill), a CityGML 2.0 file with one ParameterizedTexture
// targeting every textured polygon, and a CityJSON 2.0 file with the same
// atlas (millimetre transform). Polygon ids follow the CityJSON reader's
// "<object>_g<geometry>_s<surface>" scheme so both files give the same ids.

struct ProceduralBuilding {
  std::string id;
  Eigen::Vector2d footprint[4];  // local; edge 0 is the textured street wall
  double height = 0;
  const cv::Mat* texture = nullptr;
};

void WriteProceduralModel(const std::string& out_dir, const Eigen::Vector3d& offset,
                          const std::vector<ProceduralBuilding>& buildings) {
  constexpr int kGap = 2, kMaxAtlasWidth = 4096;
  std::vector<cv::Point> place(buildings.size());
  int x = 0, y = 0, row_h = 0, atlas_w = 0;
  for (size_t b = 0; b < buildings.size(); ++b) {
    const cv::Mat& t = *buildings[b].texture;
    if (x > 0 && x + t.cols > kMaxAtlasWidth) {
      x = 0;
      y += row_h + kGap;
      row_h = 0;
    }
    place[b] = cv::Point(x, y);
    x += t.cols + kGap;
    row_h = std::max(row_h, t.rows);
    atlas_w = std::max(atlas_w, x - kGap);
  }
  const int atlas_h = y + row_h;
  cv::Mat atlas = cv::Mat::zeros(atlas_h, atlas_w, CV_8UC3);
  for (size_t b = 0; b < buildings.size(); ++b) {
    buildings[b].texture->copyTo(atlas(cv::Rect(place[b], buildings[b].texture->size())));
  }
  const std::string model_dir = JoinPath(out_dir, "model");
  CreateDirectories(JoinPath(model_dir, "appearance"));
  const std::string atlas_uri = "appearance/atlas_0.jpg";
  WriteImageRGB(JoinPath(model_dir, atlas_uri), atlas);

  CityModel model;
  model.crs = "EPSG:25832";
  model.srs_name = "EPSG:25832";
  for (size_t b = 0; b < buildings.size(); ++b) {
    const ProceduralBuilding& pb = buildings[b];
    auto world = [&](const Eigen::Vector2d& p, double z) {
      return Eigen::Vector3d(offset.x() + p.x(), offset.y() + p.y(), offset.z() + z);
    };
    std::vector<std::pair<SurfaceType, std::vector<Eigen::Vector3d>>> rings;
    for (int k = 0; k < 4; ++k) {
      const Eigen::Vector2d& a = pb.footprint[k];
      const Eigen::Vector2d& c = pb.footprint[(k + 1) % 4];
      rings.push_back({SurfaceType::kWall,
                       {world(a, 0), world(c, 0), world(c, pb.height), world(a, pb.height)}});
    }
    std::vector<Eigen::Vector3d> roof, ground;
    for (int k = 0; k < 4; ++k) roof.push_back(world(pb.footprint[k], pb.height));
    for (int k = 3; k >= 0; --k) ground.push_back(world(pb.footprint[k], 0));
    rings.push_back({SurfaceType::kRoof, roof});
    rings.push_back({SurfaceType::kGround, ground});
    for (size_t j = 0; j < rings.size(); ++j) {
      Surface s;
      s.id = pb.id + "_g0_s" + std::to_string(j);
      s.surface_id = pb.id + "_" + SurfaceTypeName(rings[j].first) + std::to_string(j);
      s.building_id = pb.id;
      s.type = rings[j].first;
      s.lod = 2;
      s.rings.push_back(ClosedRing(rings[j].second));
      s.ring_ids.push_back(s.id + "_0");
      if (j == 0) {
        // Corners of the texture's continuous image area inside the atlas;
        // st rounded to float, which is what libcitygml keeps.
        const cv::Mat& t = *pb.texture;
        const double u0 = place[b].x, u1 = place[b].x + t.cols;
        const double v0 = place[b].y, v1 = place[b].y + t.rows;
        auto st = [&](double u, double v) {
          return Eigen::Vector2d(static_cast<float>(u / atlas_w),
                                 static_cast<float>(1.0 - v / atlas_h));
        };
        SurfaceTexture tex;
        tex.theme = "rgbTexture";
        tex.image_uri = atlas_uri;
        tex.st.push_back({st(u0, v1), st(u1, v1), st(u1, v0), st(u0, v0), st(u0, v1)});
        s.textures.push_back(tex);
      }
      model.surfaces.push_back(std::move(s));
    }
  }
  WriteCityGml(model, JoinPath(model_dir, "procedural.gml"));
  WriteCityJson(model, JoinPath(model_dir, "procedural.city.json"), 0.001, offset);
}

}  // namespace

// ---------------------------------------------------------------------------

Rigid3d NearestRotationKeepingCenter(const Rigid3d& pose) {
  const Eigen::Matrix3d& m = pose.rotation;
  // The centre solves m C = -t exactly for the matrix as stored.
  const Eigen::Vector3d center = -(m.fullPivLu().solve(pose.translation));
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(m, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d r = svd.matrixU() * svd.matrixV().transpose();
  if (r.determinant() < 0) {
    Eigen::Matrix3d u = svd.matrixU();
    u.col(2) *= -1;
    r = u * svd.matrixV().transpose();
  }
  return Rigid3d(r, -(r * center));
}

SynthReport SynthesizeFromPairs(const SynthFromPairsOptions& options) {
  if (options.pairs_file.empty()) ThrowError("synth: no pairs file given");
  if (options.out_dir.empty()) ThrowError("synth: no output folder given");
  const std::string& pairs_file = options.pairs_file;
  const std::string root = DirName(pairs_file);
  // The seed stores R to 6 decimals, so it is a rotation only to ~1e-6; a
  // renderer that used it as is would bake that defect into the "exact" GT
  // (0.05 deg of arccos noise in every rotation error). Project R onto
  // SO(3) and keep the camera centre the seed line implies.
  std::vector<TumPair> pairs = ReadTumPairs(pairs_file);
  for (TumPair& p : pairs) p.cam_from_world = NearestRotationKeepingCenter(p.cam_from_world);
  const std::string coords_file = JoinPath(root, "texture_coords.json");
  if (!FileExists(coords_file)) {
    ThrowError(coords_file + ": texture_coords.json not found (expected beside " + pairs_file +
               ")");
  }
  const std::map<std::string, TexturedFace> coords = ReadTextureCoords(coords_file);
  const nlohmann::json raw_coords = ReadRawTextureCoords(coords_file);

  std::map<std::string, cv::Mat> textures;  // by resolved path
  auto texture_for = [&](const TumPair& p) -> const cv::Mat& {
    const std::string path = ResolvePath(root, p.facade_path);
    auto it = textures.find(path);
    if (it == textures.end()) it = textures.emplace(path, LoadImageRGB(path)).first;
    return it->second;
  };
  auto entry_for = [&](const TumPair& p) -> const TexturedFace& {
    auto it = coords.find(BaseName(p.facade_path));
    if (it == coords.end()) {
      ThrowInputError(pairs_file, p.line,
                      "facade '" + p.facade_path + "' has no entry in " + coords_file);
    }
    return it->second;
  };

  // A camera image that several lines share (same path and pose) is
  // rendered once with all of their facades, so facades occlude each other
  // as in a real image and every line's GT stays exact.
  struct Rendered {
    std::string out_path;  // relative to out_dir
    Eigen::Matrix3d K;     // scaled with the image
    cv::Mat image;
    long pixels = 0;
    bool written = false;
  };
  struct FaceResult {
    std::shared_ptr<Rendered> render;
    long visible = 0;
    bool in_front = false;
  };
  std::map<size_t, FaceResult> result_for_pair;
  std::set<std::string> used_out_paths;

  SynthReport report;
  std::vector<TumPair> out_pairs;
  nlohmann::json out_coords = nlohmann::json::object();
  std::set<std::string> copied_textures;
  Progress progress("synth", static_cast<int>(pairs.size()));
  for (size_t i = 0; i < pairs.size(); ++i) {
    if (options.max_pairs > 0 && report.written >= options.max_pairs) break;
    progress.Update(static_cast<int>(i));
    const TumPair& pair = pairs[i];
    const std::string where = pairs_file + ":" + std::to_string(pair.line) + ": ";
    const TexturedFace& face = entry_for(pair);
    FacadePlane plane;
    std::string why;
    if (!SeedPlane(face, &plane, &why)) {
      ++report.skipped_other;
      report.messages.push_back(where + "skipped: no texture mapping for '" + face.name +
                                "': " + why);
      continue;
    }

    if (!result_for_pair.count(i)) {
      auto r = std::make_shared<Rendered>();
      ViewGeometry view;
      view.K = pair.K;
      view.R = pair.cam_from_world.rotation;
      view.t = pair.cam_from_world.translation;
      cv::Size size = InferImageSize(pair.K);
      FitImageSize(options.max_long_side, &view.K, &size);
      view.width = size.width;
      view.height = size.height;
      std::vector<SceneFace> faces;
      std::vector<size_t> face_pair;
      for (size_t j = i; j < pairs.size(); ++j) {
        if (pairs[j].image_path != pair.image_path || !SamePose(pairs[j], pair)) continue;
        if (result_for_pair.count(j)) continue;
        const TexturedFace& e = entry_for(pairs[j]);
        SceneFace f;
        if (!SeedPlane(e, &f.plane, &why)) continue;
        f.texture = &texture_for(pairs[j]);
        f.ring = OpenRingWithin(e.xyz, kClosingTolerance);
        faces.push_back(f);
        face_pair.push_back(j);
      }
      // The unoccluded projected area bounds the visible one: skip the
      // render when no facade of this image can reach min_coverage.
      const double pixels = static_cast<double>(view.width) * view.height;
      double best = 0;
      for (const SceneFace& f : faces) best = std::max(best, ImageArea(f, view) / pixels);
      RenderResult res;
      if (best < 0.9 * options.min_coverage) {
        for (const SceneFace& f : faces) {
          res.in_front.push_back(ProjectFace(f, view).in_front);
          res.visible_pixels.push_back(static_cast<long>(ImageArea(f, view)));
        }
      } else {
        res = RenderView(faces, view, MixSeed(options.seed, pair.line), options.photometric);
      }
      r->image = res.image;
      r->K = view.K;
      r->pixels = static_cast<long>(view.width) * view.height;
      std::string out_path = pair.image_path;
      if (!options.image_extension.empty()) {
        out_path = ReplaceExtension(out_path, options.image_extension);
      }
      if (used_out_paths.count(out_path)) {  // same path, other pose: another image
        const std::string ext = Extension(out_path);
        out_path = ReplaceExtension(out_path, "") + "_l" + std::to_string(pair.line) + ext;
      }
      used_out_paths.insert(out_path);
      r->out_path = out_path;
      for (size_t f = 0; f < faces.size(); ++f) {
        result_for_pair[face_pair[f]] = {r, res.visible_pixels[f], res.in_front[f]};
      }
    }

    const FaceResult& fr = result_for_pair.at(i);
    if (!fr.in_front) {
      ++report.skipped_other;
      report.messages.push_back(where + "skipped: facade '" + face.name +
                                "' is entirely behind the camera");
      continue;
    }
    const double coverage = static_cast<double>(fr.visible) / fr.render->pixels;
    if (coverage < options.min_coverage) {
      ++report.skipped_coverage;
      char buf[64];
      std::snprintf(buf, sizeof(buf), "%.4f < %.4f", coverage, options.min_coverage);
      report.messages.push_back(where + "skipped: facade '" + face.name +
                                "' covers too little of the image (" + buf + ")");
      continue;
    }

    Rendered& r = *fr.render;
    if (!r.written) {
      WriteImageRGB(JoinPath(options.out_dir, r.out_path), r.image);
      r.written = true;
    }
    if (!copied_textures.count(pair.facade_path)) {
      // Byte-identical copy: re-encoding would change the texture the GT
      // was rendered from.
      WriteFileAtomic(JoinPath(options.out_dir, pair.facade_path),
                      ReadFile(ResolvePath(root, pair.facade_path)));
      copied_textures.insert(pair.facade_path);
    }
    out_coords[face.name] = raw_coords.at(face.name);
    TumPair out = pair;
    out.image_path = r.out_path;
    out.K = r.K;
    out_pairs.push_back(out);
    ++report.written;
    // Free the image once no later line can need it.
    bool needed = false;
    for (size_t j = i + 1; j < pairs.size() && !needed; ++j) {
      auto it = result_for_pair.find(j);
      needed = it != result_for_pair.end() && it->second.render.get() == &r;
    }
    if (!needed) r.image.release();
  }
  progress.Update(static_cast<int>(pairs.size()));
  progress.Finish();
  WriteFileAtomic(JoinPath(options.out_dir, "texture_coords.json"), out_coords.dump(2) + "\n");
  WriteFileAtomic(JoinPath(options.out_dir, "pairs.txt"),
                  FormatTumPairs(out_pairs));  // last: marks completion
  LogInfo("synth: wrote " + std::to_string(report.written) + " pairs to " + options.out_dir + " (" +
          std::to_string(report.skipped_coverage) + " skipped for coverage, " +
          std::to_string(report.skipped_other) + " other)");
  return report;
}

SynthReport SynthesizeProcedural(const SynthProceduralOptions& options) {
  if (options.out_dir.empty()) ThrowError("synth --procedural: no output folder given");
  if (options.num_buildings < 1 || options.num_cameras < 1 || options.image_width < 16 ||
      options.image_height < 16 || !(options.focal_px > 0) || options.texture_long_side < 64) {
    ThrowError("synth --procedural: invalid options (buildings, cameras, image size, focal)");
  }
  Rand rng(MixSeed(options.seed, 0xFACADE));
  const Eigen::Vector3d offset(options.origin_easting, options.origin_northing,
                               options.ground_height);

  // Buildings: boxes along both sides of a street running east (+x); only
  // the street-facing wall is textured. The wall rectangle covers the whole
  // texture, corner for corner: bottom-left (s, t) = (0, 0), top-right (1, 1).
  struct Building {
    std::string rel_path;
    TexturedFace face;
    cv::Mat texture;
    Eigen::Vector2d footprint[4];  // local, counter-clockwise seen from above
    double height = 0;
  };
  // Millimetre vertices, as city models store them: the CityGML and CityJSON
  // copies of the scene (CityJSON quantises to its transform) then hold the
  // very same coordinates as texture_coords.json.
  auto mm = [](double v) { return std::round(v * 1000.0) / 1000.0; };
  std::vector<Building> buildings;
  double cursor[2] = {rng.Uniform(0, 3), rng.Uniform(0, 3)};
  double street_end = 0;
  for (int b = 0; b < options.num_buildings; ++b) {
    const int side = b % 2;  // 0: north side (faces south), 1: south side (faces north)
    const FacadeDesign design = RandomDesign(rng);
    Building bld;
    char name[64];
    std::snprintf(name, sizeof(name), "synth_s%llu_bldg%02d.jpg",
                  static_cast<unsigned long long>(options.seed), b);
    bld.rel_path = std::string("facade/procedural/") + name;
    bld.face.name = name;
    FacadePainter painter(design, options.texture_long_side, rng);
    const cv::Mat tex = painter.Paint();
    const std::string tex_path = JoinPath(options.out_dir, bld.rel_path);
    WriteImageRGB(tex_path, tex);
    bld.texture = LoadImageRGB(tex_path);  // render from what readers will load

    const double y = mm((side == 0 ? 1 : -1) * (8.0 + rng.Uniform(0, 1.0)));
    const double xa = mm(cursor[side]), xb = mm(xa + design.Width());
    cursor[side] = xb + rng.Uniform(0.0, 2.5);
    street_end = std::max(street_end, xb);
    // Seen from the street the wall's left end is west on the north side and
    // east on the south side.
    const double left = side == 0 ? xa : xb, right = side == 0 ? xb : xa;
    const double h = mm(design.Height());
    const Eigen::Vector3d local[4] = {{left, y, 0}, {right, y, 0}, {right, y, h}, {left, y, h}};
    // The box behind the street wall; edge 0 of the footprint is the wall.
    const double depth = side == 0 ? 10.0 : -10.0;
    bld.footprint[0] = {left, y};
    bld.footprint[1] = {right, y};
    bld.footprint[2] = {right, y + depth};
    bld.footprint[3] = {left, y + depth};
    bld.height = h;
    const Eigen::Vector2d st[4] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
    for (int k = 0; k <= 4; ++k) {
      bld.face.xyz.push_back(offset + local[k % 4]);
      bld.face.st.push_back(st[k % 4]);
    }
    buildings.push_back(std::move(bld));
  }

  std::vector<SceneFace> faces;
  for (const Building& b : buildings) {
    SceneFace f;
    std::string why;
    if (!SeedPlane(b.face, &f.plane, &why)) ThrowError("synth --procedural: " + why);
    f.texture = &b.texture;
    f.ring = OpenRingWithin(b.face.xyz, kClosingTolerance);
    faces.push_back(f);
  }

  // Cameras: a car driving east, ~2 m high, looking forward-left and
  // forward-right in turn, with yaw/pitch/roll jitter.
  Eigen::Matrix3d k = Eigen::Matrix3d::Identity();
  k(0, 0) = options.focal_px;
  k(1, 1) = options.focal_px;
  k(0, 2) = (options.image_width - 1) * 0.5;
  k(1, 2) = (options.image_height - 1) * 0.5;
  const double deg = M_PI / 180.0;
  SynthReport report;
  std::vector<TumPair> out_pairs;
  std::map<std::string, TexturedFace> out_faces;
  std::string cameras_text;
  Progress progress("synth --procedural", options.num_cameras);
  for (int c = 0; c < options.num_cameras; ++c) {
    progress.Update(c);
    if (options.max_pairs > 0 && report.written >= options.max_pairs) break;
    const double frac =
        options.num_cameras > 1 ? static_cast<double>(c) / (options.num_cameras - 1) : 0.5;
    const Eigen::Vector3d center =
        offset + Eigen::Vector3d(-4.0 + frac * (street_end - 6.0), rng.Uniform(-1.5, 1.5),
                                 rng.Uniform(1.9, 2.3));
    const double heading = (c % 2 == 0 ? 1 : -1) * rng.Uniform(30, 55) * deg + rng.Gauss(2 * deg);
    const double pitch = rng.Uniform(4, 10) * deg;
    const Eigen::Vector3d dir(std::cos(pitch) * std::cos(heading),
                              std::cos(pitch) * std::sin(heading), std::sin(pitch));
    Rigid3d cam_from_world = LookAt(center, center + dir, Eigen::Vector3d::UnitZ());
    const Eigen::Matrix3d roll =
        Eigen::AngleAxisd(rng.Gauss(1.0 * deg), Eigen::Vector3d::UnitZ()).toRotationMatrix();
    cam_from_world.rotation = roll * cam_from_world.rotation;
    cam_from_world.translation = -(cam_from_world.rotation * center);

    ViewGeometry view;
    view.K = k;
    view.R = cam_from_world.rotation;
    view.t = cam_from_world.translation;
    view.width = options.image_width;
    view.height = options.image_height;
    const RenderResult res =
        RenderView(faces, view, MixSeed(options.seed, 1000 + c), options.photometric);
    char name[64];
    std::snprintf(name, sizeof(name), "car/procedural/cam%03d.jpg", c);
    const double pixels = static_cast<double>(view.width) * view.height;
    bool image_written = false;
    for (size_t f = 0; f < faces.size(); ++f) {
      // A pair needs its whole ring in front of the camera: evaluation
      // projects the ring, and a wall cut by the image plane is a poor pair.
      bool ring_in_front = true;
      for (const Eigen::Vector3d& x : faces[f].ring) {
        ring_in_front = ring_in_front && (cam_from_world * x).z() > kNearPlane;
      }
      if (!ring_in_front) {
        ++report.skipped_other;
        continue;
      }
      const double coverage = res.visible_pixels[f] / pixels;
      if (coverage < options.min_coverage) {
        ++report.skipped_coverage;
        continue;
      }
      if (options.max_pairs > 0 && report.written >= options.max_pairs) break;
      if (!image_written) {
        WriteImageRGB(JoinPath(options.out_dir, name), res.image);
        image_written = true;
        cameras_text += FormatCameraLine(name, k, cam_from_world, view.width, view.height);
      }
      TumPair p;
      p.facade_path = buildings[f].rel_path;
      p.image_path = name;
      p.K = k;
      p.cam_from_world = cam_from_world;
      out_pairs.push_back(p);
      out_faces[buildings[f].face.name] = buildings[f].face;
      ++report.written;
      char buf[160];
      std::snprintf(buf, sizeof(buf), "%s: %s covers %.3f", name, buildings[f].face.name.c_str(),
                    coverage);
      report.messages.push_back(buf);
    }
  }
  progress.Update(options.num_cameras);
  progress.Finish();
  // Every building's entry is written (a texture without a pair is harmless
  // and keeps facade/ and texture_coords.json consistent).
  for (const Building& b : buildings) out_faces[b.face.name] = b.face;
  {
    std::vector<ProceduralBuilding> model_buildings;
    for (size_t b = 0; b < buildings.size(); ++b) {
      ProceduralBuilding pb;
      char id[64];
      std::snprintf(id, sizeof(id), "synth_s%llu_bldg%02d",
                    static_cast<unsigned long long>(options.seed), static_cast<int>(b));
      pb.id = id;
      for (int k = 0; k < 4; ++k) pb.footprint[k] = buildings[b].footprint[k];
      pb.height = buildings[b].height;
      pb.texture = &buildings[b].texture;
      model_buildings.push_back(pb);
    }
    WriteProceduralModel(options.out_dir, offset, model_buildings);
  }
  WriteFileAtomic(JoinPath(options.out_dir, "cameras.txt"), cameras_text);
  WriteFileAtomic(JoinPath(options.out_dir, "texture_coords.json"), FormatTextureCoords(out_faces));
  WriteFileAtomic(JoinPath(options.out_dir, "pairs.txt"), FormatTumPairs(out_pairs));
  LogInfo("synth --procedural: wrote " + std::to_string(report.written) + " pairs to " +
          options.out_dir);
  return report;
}

}  // namespace citymatch
