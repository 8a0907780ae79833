#include "citymatch/datasets/facade_index.h"

#include <algorithm>
#include <boost/geometry.hpp>
#include <boost/geometry/index/rtree.hpp>
#include <cmath>
#include <iterator>
#include <limits>

namespace citymatch {
namespace {

namespace bg = boost::geometry;
namespace bgi = boost::geometry::index;

using BPoint = bg::model::point<double, 3, bg::cs::cartesian>;
using BBox = bg::model::box<BPoint>;
using Value = std::pair<BBox, int>;

// Against round-off between the box tests here and the per-vertex tests of
// the callers (world coordinates ~1e6 m, differences formed in another order).
constexpr double kMarginM = 1e-3;

BBox ToBoost(const Eigen::AlignedBox3d& b) {
  return BBox(BPoint(b.min().x(), b.min().y(), b.min().z()),
              BPoint(b.max().x(), b.max().y(), b.max().z()));
}

Eigen::AlignedBox3d Expanded(const Eigen::AlignedBox3d& b, double m) {
  return Eigen::AlignedBox3d((b.min().array() - m).matrix(), (b.max().array() + m).matrix());
}

double SquaredDistance(const Eigen::AlignedBox3d& b, const Eigen::Vector3d& p) {
  const Eigen::Vector3d d = (b.min() - p).cwiseMax(Eigen::Vector3d::Zero()).cwiseMax(p - b.max());
  return d.squaredNorm();
}

}  // namespace

Eigen::AlignedBox3d RingBox(const std::vector<Eigen::Vector3d>& ring) {
  Eigen::AlignedBox3d box;  // empty
  for (const Eigen::Vector3d& x : ring) box.extend(x);
  return box;
}

ViewRegion::ViewRegion(const Camera& camera, const Rigid3d& cam_from_world, double near_z,
                       double far_z, double max_distance)
    : center(cam_from_world.Center()), max_distance_m(max_distance) {
  // The tests follow the camera map x = R X + t itself: a pose read from a
  // file has R orthonormal only to ~1e-6, and with t ~ 1e6 m, R^T in place
  // of R^-1 would move the apex by metres.
  const Eigen::Matrix3d& r = cam_from_world.rotation;
  const Eigen::Vector3d& t = cam_from_world.translation;
  const Eigen::Matrix3d r_inv = r.inverse();
  apex = -(r_inv * t);
  const Eigen::Vector3d at_apex = r * apex + t;  // ~0; its round-off is kept
  const Eigen::Matrix3d& k = camera.K;
  const double w = camera.width, h = camera.height;
  // Each half-space n_cam . x >= offset, as n . (X - apex) >= offset'.
  auto add = [&](const Eigen::Vector3d& n_cam, double offset) {
    half_spaces.emplace_back(r.transpose() * n_cam, offset - n_cam.dot(at_apex));
  };
  add(Eigen::Vector3d::UnitZ(), near_z);
  if (std::isfinite(far_z)) add(-Eigen::Vector3d::UnitZ(), -far_z);
  // u >= -0.5 <=> fx x + skew y + (cx + 0.5) z >= 0 for z > 0, and so on.
  add({k(0, 0), k(0, 1), k(0, 2) + 0.5}, 0.0);
  add({-k(0, 0), -k(0, 1), w - 0.5 - k(0, 2)}, 0.0);
  add({0, k(1, 1), k(1, 2) + 0.5}, 0.0);
  add({0, -k(1, 1), h - 0.5 - k(1, 2)}, 0.0);

  const double inf = std::numeric_limits<double>::infinity();
  bounds = Eigen::AlignedBox3d(Eigen::Vector3d::Constant(-inf), Eigen::Vector3d::Constant(inf));
  if (std::isfinite(far_z)) {
    // The pyramid from the apex to the image rectangle at far_z.
    Eigen::AlignedBox3d pyramid(apex, apex);
    const Eigen::Matrix3d k_inv = k.inverse();
    for (double u : {-0.5, w - 0.5}) {
      for (double v : {-0.5, h - 0.5}) {
        const Eigen::Vector3d ray = k_inv * Eigen::Vector3d(u, v, 1.0);
        pyramid.extend(apex + r_inv * (ray / ray.z() * far_z));
      }
    }
    bounds = pyramid;
  }
  if (std::isfinite(max_distance)) {
    bounds = bounds.intersection(Eigen::AlignedBox3d((center.array() - max_distance).matrix(),
                                                     (center.array() + max_distance).matrix()));
  }
  bounds = Expanded(bounds, kMarginM);
}

bool ViewRegion::MayIntersect(const Eigen::AlignedBox3d& raw) const {
  if (raw.isEmpty()) return false;
  const Eigen::AlignedBox3d box = Expanded(raw, kMarginM);
  if (!box.intersects(bounds)) return false;
  if (std::isfinite(max_distance_m) &&
      SquaredDistance(box, center) > max_distance_m * max_distance_m) {
    return false;
  }
  const Eigen::Vector3d mid = box.center() - apex;
  const Eigen::Vector3d half = box.sizes() / 2;
  for (const auto& [n, offset] : half_spaces) {
    if (n.dot(mid) + n.cwiseAbs().dot(half) < offset) return false;
  }
  return true;
}

Eigen::AlignedBox3d ViewRegion::Bounds() const { return bounds; }

struct FacadeIndex::Tree {
  bgi::rtree<Value, bgi::rstar<16>> rtree;
};

FacadeIndex::FacadeIndex(const std::vector<std::vector<Eigen::Vector3d>>& rings,
                         std::vector<std::string> names)
    : names_(std::move(names)), tree_(std::make_unique<Tree>()) {
  std::vector<Value> values;
  values.reserve(rings.size());
  boxes_.reserve(rings.size());
  for (size_t i = 0; i < rings.size(); ++i) {
    boxes_.push_back(RingBox(rings[i]));
    if (!boxes_.back().isEmpty()) values.emplace_back(ToBoost(boxes_.back()), static_cast<int>(i));
  }
  // The range constructor packs the tree (bulk loading), much faster to
  // build and to query than inserting one box at a time.
  tree_->rtree = bgi::rtree<Value, bgi::rstar<16>>(values.begin(), values.end());
}

FacadeIndex::~FacadeIndex() = default;

std::vector<int> FacadeIndex::Intersecting(const Eigen::AlignedBox3d& box) const {
  std::vector<int> out;
  if (box.isEmpty()) return out;
  std::vector<Value> hits;
  tree_->rtree.query(bgi::intersects(ToBoost(box)), std::back_inserter(hits));
  for (const Value& v : hits) out.push_back(v.second);
  std::sort(out.begin(), out.end());
  return out;
}

std::vector<int> FacadeIndex::InView(const ViewRegion& region) const {
  std::vector<int> out;
  if (tree_->rtree.empty()) return out;
  // An unbounded region is clipped to the model (boxes of +-inf are left
  // to the box test, not to the tree).
  Eigen::AlignedBox3d all;
  const BBox b = tree_->rtree.bounds();
  all.extend(Eigen::Vector3d(bg::get<bg::min_corner, 0>(b), bg::get<bg::min_corner, 1>(b),
                             bg::get<bg::min_corner, 2>(b)));
  all.extend(Eigen::Vector3d(bg::get<bg::max_corner, 0>(b), bg::get<bg::max_corner, 1>(b),
                             bg::get<bg::max_corner, 2>(b)));
  // MayIntersect expands each box by the margin, so the tree's query box
  // is expanded by it too.
  const Eigen::AlignedBox3d query =
      Expanded(region.Bounds(), kMarginM).intersection(Expanded(all, 1.0));
  if (query.isEmpty()) return out;
  std::vector<Value> hits;
  tree_->rtree.query(bgi::intersects(ToBoost(query)) && bgi::satisfies([&](const Value& v) {
                       return region.MayIntersect(boxes_[v.second]);
                     }),
                     std::back_inserter(hits));
  out.reserve(hits.size());
  for (const Value& v : hits) out.push_back(v.second);
  std::sort(out.begin(), out.end());
  return out;
}

std::vector<int> FacadeIndex::NearPoint(const Eigen::Vector3d& p, double radius) const {
  std::vector<int> out;
  const Eigen::AlignedBox3d query((p.array() - radius).matrix(), (p.array() + radius).matrix());
  for (int i : Intersecting(query)) {
    if (SquaredDistance(boxes_[i], p) <= radius * radius) out.push_back(i);
  }
  return out;
}

std::vector<int> InViewBruteForce(const std::vector<Eigen::AlignedBox3d>& boxes,
                                  const ViewRegion& region) {
  std::vector<int> out;
  for (size_t i = 0; i < boxes.size(); ++i) {
    if (region.MayIntersect(boxes[i])) out.push_back(static_cast<int>(i));
  }
  return out;
}

std::vector<int> NearPointBruteForce(const std::vector<Eigen::AlignedBox3d>& boxes,
                                     const Eigen::Vector3d& p, double radius) {
  std::vector<int> out;
  for (size_t i = 0; i < boxes.size(); ++i) {
    if (!boxes[i].isEmpty() && SquaredDistance(boxes[i], p) <= radius * radius) {
      out.push_back(static_cast<int>(i));
    }
  }
  return out;
}

}  // namespace citymatch
