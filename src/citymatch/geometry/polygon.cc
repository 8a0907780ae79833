#include "citymatch/geometry/polygon.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>

namespace citymatch {
namespace {

// Newell's sum on coordinates relative to vertex 0 (twice the vector area).
// `noise` bounds what rounding of the stored absolute coordinates (half an
// ulp of ~5e6, i.e. ~5e-10 m) can contribute, so a collinear ring at UTM
// magnitude is recognised as such.
Eigen::Vector3d NewellSum(const std::vector<Eigen::Vector3d>& ring, double* noise) {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  *noise = 0.0;
  const size_t n = ring.size();
  if (n < 3) return sum;
  const Eigen::Vector3d ref = ring[0];
  double max_abs = 0.0;
  double edge_sum = 0.0;
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d a = ring[i] - ref;
    const Eigen::Vector3d b = ring[(i + 1) % n] - ref;
    sum += a.cross(b);
    max_abs = std::max(max_abs, ring[i].cwiseAbs().maxCoeff());
    edge_sum += a.norm() + b.norm();
  }
  *noise = 8.0 * std::numeric_limits<double>::epsilon() * max_abs * edge_sum;
  return sum;
}

double DistanceToSegment(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                         const Eigen::Vector3d& p) {
  const Eigen::Vector3d ab = b - a;
  const double len2 = ab.squaredNorm();
  const double f = len2 > 0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return (a + f * ab - p).norm();
}

bool SegmentsCross(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& c,
                   const Eigen::Vector2d& d) {
  auto orient = [](const Eigen::Vector2d& p, const Eigen::Vector2d& q, const Eigen::Vector2d& r) {
    const double v = (q - p).x() * (r - p).y() - (q - p).y() * (r - p).x();
    return (v > 0) - (v < 0);
  };
  return orient(a, b, c) * orient(a, b, d) < 0 && orient(c, d, a) * orient(c, d, b) < 0;
}

}  // namespace

bool IsClosedRing(const std::vector<Eigen::Vector3d>& ring) {
  return ring.size() >= 2 && ring.front() == ring.back();
}

std::vector<Eigen::Vector3d> ClosedRing(const std::vector<Eigen::Vector3d>& ring) {
  std::vector<Eigen::Vector3d> out = ring;
  if (!out.empty() && !IsClosedRing(out)) out.push_back(out.front());
  return out;
}

std::vector<Eigen::Vector3d> OpenRing(const std::vector<Eigen::Vector3d>& ring) {
  std::vector<Eigen::Vector3d> out = ring;
  if (out.size() > 1 && out.front() == out.back()) out.pop_back();
  return out;
}

std::vector<Eigen::Vector3d> OpenRingWithin(const std::vector<Eigen::Vector3d>& ring,
                                            double tolerance) {
  std::vector<Eigen::Vector3d> out = ring;
  if (out.size() > 1 && (out.front() - out.back()).norm() < tolerance) out.pop_back();
  return out;
}

Eigen::Vector3d CentroidOf(const std::vector<Eigen::Vector3d>& points) {
  if (points.empty()) return Eigen::Vector3d::Zero();
  const Eigen::Vector3d ref = points.front();
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& p : points) sum += p - ref;
  return ref + sum / static_cast<double>(points.size());
}

Eigen::Vector3d RingCentroid(const std::vector<Eigen::Vector3d>& ring) {
  return CentroidOf(OpenRing(ring));
}

Eigen::Vector3d RingNormal(const std::vector<Eigen::Vector3d>& ring) {
  double noise = 0.0;
  const Eigen::Vector3d sum = NewellSum(ring, &noise);
  const double norm = sum.norm();
  if (!(norm > noise)) return Eigen::Vector3d::Zero();
  return sum / norm;
}

double RingArea(const std::vector<Eigen::Vector3d>& ring) {
  double noise = 0.0;
  return 0.5 * NewellSum(ring, &noise).norm();
}

double MaxPlaneDeviation(const std::vector<Eigen::Vector3d>& ring, const Eigen::Vector3d& normal) {
  if (ring.empty() || normal.norm() == 0) return 0;
  const Eigen::Vector3d c = CentroidOf(ring);
  double m = 0;
  for (const auto& x : ring) m = std::max(m, std::abs((x - c).dot(normal)));
  return m;
}

bool RingSelfIntersects(const std::vector<Eigen::Vector3d>& ring, const Eigen::Vector3d& normal) {
  std::vector<Eigen::Vector3d> r = ring;
  if (IsClosedRing(r)) r.pop_back();
  const size_t n = r.size();
  if (n < 4) return false;
  int drop = 0;
  normal.cwiseAbs().maxCoeff(&drop);
  const int a0 = (drop + 1) % 3, a1 = (drop + 2) % 3;
  std::vector<Eigen::Vector2d> p;
  for (const auto& x : r) p.emplace_back(x[a0] - r[0][a0], x[a1] - r[0][a1]);
  for (size_t i = 0; i < n; ++i) {
    for (size_t j = i + 2; j < n; ++j) {
      if (i == 0 && j == n - 1) continue;
      if (SegmentsCross(p[i], p[(i + 1) % n], p[j], p[(j + 1) % n])) return true;
    }
  }
  return false;
}

double DistanceToPolygon(const std::vector<Eigen::Vector3d>& ring, const Eigen::Vector3d& p) {
  const std::vector<Eigen::Vector3d> open = OpenRing(ring);
  if (open.empty()) return std::numeric_limits<double>::infinity();
  const Eigen::Vector3d o = open[0];
  const Eigen::Vector3d n = RingNormal(open);
  double best = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < open.size(); ++i) {
    best = std::min(best, DistanceToSegment(open[i] - o, open[(i + 1) % open.size()] - o, p - o));
  }
  if (n.squaredNorm() == 0 || open.size() < 3) return best;
  // Inside test in the plane: project onto two in-plane axes.
  const Eigen::Vector3d ax = (open[1] - o).normalized();
  const Eigen::Vector3d ay = n.cross(ax);
  std::vector<Eigen::Vector2d> poly;
  for (const Eigen::Vector3d& x : open) poly.emplace_back((x - o).dot(ax), (x - o).dot(ay));
  const Eigen::Vector3d q = p - o;
  if (InsidePolygon2d(poly, Eigen::Vector2d(q.dot(ax), q.dot(ay)))) {
    best = std::min(best, std::abs(q.dot(n)));
  }
  return best;
}

bool InsidePolygon2d(const std::vector<Eigen::Vector2d>& poly, const Eigen::Vector2d& p) {
  bool inside = false;
  const size_t n = poly.size();
  for (size_t i = 0, j = n - 1; i < n; j = i++) {
    const Eigen::Vector2d& a = poly[i];
    const Eigen::Vector2d& b = poly[j];
    if ((a.y() > p.y()) != (b.y() > p.y()) &&
        p.x() < (b.x() - a.x()) * (p.y() - a.y()) / (b.y() - a.y()) + a.x()) {
      inside = !inside;
    }
  }
  return inside;
}

double SignedArea2d(const std::vector<Eigen::Vector2d>& poly) {
  if (poly.size() < 3) return 0.0;
  double sum = 0.0;
  for (size_t i = 0; i < poly.size(); ++i) {
    const Eigen::Vector2d a = poly[i] - poly[0];
    const Eigen::Vector2d b = poly[(i + 1) % poly.size()] - poly[0];
    sum += a.x() * b.y() - a.y() * b.x();
  }
  return 0.5 * sum;
}

double SignedArea2dAboutOrigin(const std::vector<Eigen::Vector2d>& poly) {
  double sum = 0.0;
  for (size_t i = 0; i < poly.size(); ++i) {
    const Eigen::Vector2d& a = poly[i];
    const Eigen::Vector2d& b = poly[(i + 1) % poly.size()];
    sum += a.x() * b.y() - a.y() * b.x();
  }
  return 0.5 * sum;
}

std::vector<Eigen::Vector3d> ClipPolygonNearPlane(const std::vector<Eigen::Vector3d>& poly,
                                                  double near_z) {
  std::vector<Eigen::Vector3d> out;
  const size_t n = poly.size();
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d& a = poly[i];
    const Eigen::Vector3d& b = poly[(i + 1) % n];
    const bool a_in = a.z() > near_z, b_in = b.z() > near_z;
    if (a_in) out.push_back(a);
    if (a_in != b_in) out.push_back(a + (b - a) * ((near_z - a.z()) / (b.z() - a.z())));
  }
  return out;
}

std::vector<Eigen::Vector2d> ClipPolygonToBox(std::vector<Eigen::Vector2d> poly, double x0,
                                              double y0, double x1, double y1) {
  for (int edge = 0; edge < 4 && !poly.empty(); ++edge) {
    const int axis = edge / 2;
    const double bound = edge == 0 ? x0 : edge == 1 ? x1 : edge == 2 ? y0 : y1;
    const bool keep_above = edge % 2 == 0;
    auto inside = [&](const Eigen::Vector2d& p) {
      return keep_above ? p(axis) >= bound : p(axis) <= bound;
    };
    std::vector<Eigen::Vector2d> out;
    for (size_t i = 0; i < poly.size(); ++i) {
      const Eigen::Vector2d& a = poly[i];
      const Eigen::Vector2d& b = poly[(i + 1) % poly.size()];
      if (inside(a)) out.push_back(a);
      if (inside(a) != inside(b)) {
        const double f = (bound - a(axis)) / (b(axis) - a(axis));
        out.push_back(a + (b - a) * f);
      }
    }
    poly = std::move(out);
  }
  return poly;
}

}  // namespace citymatch
