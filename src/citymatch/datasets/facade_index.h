#pragma once

#include <Eigen/Geometry>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "citymatch/geometry/camera.h"
#include "citymatch/geometry/rigid3d.h"

namespace citymatch {

// The part of space a camera can see: in front of it between two depths
// (camera z), inside the four planes through the camera centre and the
// image border ([-0.5, W - 0.5] x [-0.5, H - 0.5], pixel centres at
// integers, as pair selection clips), and within a distance of the centre.
// Lens distortion is ignored (as pair selection ignores it).
struct ViewRegion {
  ViewRegion(const Camera& camera, const Rigid3d& cam_from_world, double near_z,
             double far_z = std::numeric_limits<double>::infinity(),
             double max_distance_m = std::numeric_limits<double>::infinity());

  // False only when the box (expanded by a millimetre, against round-off)
  // holds no point of the region: a polygon inside such a box is behind
  // the near plane, outside the image or too far. Conservative: true may
  // still mean no overlap.
  bool MayIntersect(const Eigen::AlignedBox3d& box) const;
  // A box holding the whole region (unbounded when neither the far depth
  // nor the distance is finite).
  Eigen::AlignedBox3d Bounds() const;

  Eigen::Vector3d center;  // cam_from_world.Center(), for the distance
  Eigen::Vector3d apex;    // where R X + t = 0
  // Half-spaces n . (X - apex) >= offset, world frame: near, far, the four
  // image sides.
  std::vector<std::pair<Eigen::Vector3d, double>> half_spaces;
  double max_distance_m;
  Eigen::AlignedBox3d bounds;
};

// A Boost.Geometry R-tree over the bounding boxes of facade rings (world
// coordinates), bulk loaded (packed) once. Faces are numbered in the order
// given; every query returns ascending indices, so a caller that loops over
// them visits faces in the order a loop over all faces would.
class FacadeIndex {
 public:
  // `names` (empty, or one per ring) lets a caller go from an index back to
  // its face without a pass over all faces.
  explicit FacadeIndex(const std::vector<std::vector<Eigen::Vector3d>>& rings,
                       std::vector<std::string> names = {});
  ~FacadeIndex();
  FacadeIndex(const FacadeIndex&) = delete;
  FacadeIndex& operator=(const FacadeIndex&) = delete;

  size_t size() const { return boxes_.size(); }
  const Eigen::AlignedBox3d& box(size_t i) const { return boxes_[i]; }
  const std::vector<Eigen::AlignedBox3d>& boxes() const { return boxes_; }
  const std::string& name(size_t i) const { return names_.at(i); }

  // Faces whose box intersects `box` (closed boxes: touching counts).
  std::vector<int> Intersecting(const Eigen::AlignedBox3d& box) const;
  // Faces whose box may intersect the region (ViewRegion::MayIntersect).
  std::vector<int> InView(const ViewRegion& region) const;
  // Faces whose box comes within `radius` of `p`.
  std::vector<int> NearPoint(const Eigen::Vector3d& p, double radius) const;

 private:
  struct Tree;
  std::vector<Eigen::AlignedBox3d> boxes_;
  std::vector<std::string> names_;
  std::unique_ptr<Tree> tree_;
};

// The same answers by testing every box (the reference of the tests, and
// `--candidates brute-force`).
std::vector<int> InViewBruteForce(const std::vector<Eigen::AlignedBox3d>& boxes,
                                  const ViewRegion& region);
std::vector<int> NearPointBruteForce(const std::vector<Eigen::AlignedBox3d>& boxes,
                                     const Eigen::Vector3d& p, double radius);

// The box of a ring; empty box for an empty ring.
Eigen::AlignedBox3d RingBox(const std::vector<Eigen::Vector3d>& ring);

}  // namespace citymatch
