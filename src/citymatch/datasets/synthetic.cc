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

#include "citymatch/citygml/texture_mapping.h"
#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/log.h"
#include "citymatch/core/progress.h"
#include "citymatch/core/timer.h"
#include "citymatch/datasets/tum_facade.h"
#include "citymatch/image/image.h"
#include "citymatch/geometry/rigid3d.h"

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

// The raw texture_coords.json entries, copied verbatim into the output so
// the output's numbers are exactly the input's strings.
nlohmann::json ReadRawCoords(const std::string& file) {
  try {
    return nlohmann::json::parse(ReadFile(file));
  } catch (const nlohmann::json::exception& e) {
    ThrowError(file + ": malformed JSON: " + e.what());
  }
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

// Ring without the closing vertex.
std::vector<Eigen::Vector3d> OpenRing(const std::vector<Eigen::Vector3d>& ring) {
  std::vector<Eigen::Vector3d> open = ring;
  if (open.size() > 1 && (open.front() - open.back()).norm() < 1e-9) open.pop_back();
  return open;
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

std::vector<Eigen::Vector3d> ClipNear(const std::vector<Eigen::Vector3d>& poly, double near_z) {
  std::vector<Eigen::Vector3d> out;
  const size_t n = poly.size();
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d& a = poly[i];
    const Eigen::Vector3d& b = poly[(i + 1) % n];
    const bool a_in = a.z() > near_z;
    const bool b_in = b.z() > near_z;
    if (a_in) out.push_back(a);
    if (a_in != b_in) out.push_back(a + (b - a) * ((near_z - a.z()) / (b.z() - a.z())));
  }
  return out;
}

// Clips a 2D polygon to an axis-aligned box; projection keeps straight
// lines for z > 0, so clipping after projection is exact, and it keeps the
// rasteriser's fixed-point coordinates in range.
std::vector<Eigen::Vector2d> ClipBox(std::vector<Eigen::Vector2d> poly, double x0, double y0,
                                     double x1, double y1) {
  for (int edge = 0; edge < 4 && !poly.empty(); ++edge) {
    auto inside = [&](const Eigen::Vector2d& p) {
      switch (edge) {
        case 0: return p.x() >= x0;
        case 1: return p.x() <= x1;
        case 2: return p.y() >= y0;
        default: return p.y() <= y1;
      }
    };
    auto cross = [&](const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
      double f = 0;
      switch (edge) {
        case 0: f = (x0 - a.x()) / (b.x() - a.x()); break;
        case 1: f = (x1 - a.x()) / (b.x() - a.x()); break;
        case 2: f = (y0 - a.y()) / (b.y() - a.y()); break;
        default: f = (y1 - a.y()) / (b.y() - a.y()); break;
      }
      return Eigen::Vector2d(a + (b - a) * f);
    };
    std::vector<Eigen::Vector2d> out;
    for (size_t i = 0; i < poly.size(); ++i) {
      const Eigen::Vector2d& a = poly[i];
      const Eigen::Vector2d& b = poly[(i + 1) % poly.size()];
      if (inside(a)) out.push_back(a);
      if (inside(a) != inside(b)) out.push_back(cross(a, b));
    }
    poly = std::move(out);
  }
  return poly;
}

constexpr double kNearPlane = 0.1;  // metres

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
  cam = ClipNear(cam, kNearPlane);
  if (cam.size() < 3) return out;
  out.in_front = true;
  std::vector<Eigen::Vector2d> img;
  for (const Eigen::Vector3d& x : cam) {
    out.depth += x.z() / cam.size();
    const Eigen::Vector3d p = view.K * x;
    img.emplace_back(p.x() / p.z(), p.y() / p.z());
  }
  const double w = view.width, h = view.height;
  out.image = ClipBox(img, -w, -h, 2 * w, 2 * h);
  return out;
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
        cv::Rect(static_cast<int>(bx) - half, static_cast<int>(std::min(by, hy)) - half,
                 2 * half, 2 * half + static_cast<int>(std::abs(hy - by))) &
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
  std::snprintf(buf, sizeof(buf), "synth render %dx%d: background %.3f s, %zu faces %.3f s, photometric %.3f s",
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

}  // namespace

// ---------------------------------------------------------------------------

SynthReport SynthesizeFromPairs(const SynthFromPairsOptions& options) {
  if (options.pairs_file.empty()) ThrowError("synth: no pairs file given");
  if (options.out_dir.empty()) ThrowError("synth: no output folder given");
  const std::string& pairs_file = options.pairs_file;
  const std::string root = DirName(pairs_file);
  const std::vector<TumPair> pairs = ReadTumPairs(pairs_file);
  const std::string coords_file = JoinPath(root, "texture_coords.json");
  if (!FileExists(coords_file)) {
    ThrowError(coords_file + ": texture_coords.json not found (expected beside " + pairs_file +
               ")");
  }
  const std::map<std::string, TexturedFace> coords = ReadTextureCoords(coords_file);
  const nlohmann::json raw_coords = ReadRawCoords(coords_file);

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
        f.ring = OpenRing(e.xyz);
        faces.push_back(f);
        face_pair.push_back(j);
      }
      RenderResult res = RenderView(faces, view, MixSeed(options.seed, pair.line),
                                    options.photometric);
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
  WriteFileAtomic(JoinPath(options.out_dir, "pairs.txt"), FormatTumPairs(out_pairs));  // last: marks completion
  LogInfo("synth: wrote " + std::to_string(report.written) + " pairs to " + options.out_dir +
          " (" + std::to_string(report.skipped_coverage) + " skipped for coverage, " +
          std::to_string(report.skipped_other) + " other)");
  return report;
}

SynthReport SynthesizeProcedural(const SynthProceduralOptions& options) {
  (void)options;
  ThrowError("synth --procedural: not implemented yet");
}

}  // namespace citymatch
