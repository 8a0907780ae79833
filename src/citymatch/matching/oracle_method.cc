// The oracle: correspondences generated from the ground-truth geometry. It
// exercises everything after matching (texture mapping, PnP, metrics) with
// perfect input, so any imperfect metric it yields is a bug in that chain.
#include <algorithm>
#include <cmath>

#include "citymatch/core/error.h"
#include "citymatch/geometry/polygon.h"
#include "citymatch/matching/registry_internal.h"

namespace citymatch {
namespace internal {
namespace {

class OracleMethod : public Method {
 public:
  explicit OracleMethod(const MethodOptions& options) : options_(options) {}
  std::string name() const override { return "oracle"; }
  bool sparse() const override { return false; }
  bool needs_ground_truth() const override { return true; }

  PairMatches MatchPair(const cv::Mat& /*rgb0*/, const cv::Mat& /*rgb1*/,
                        const PairGroundTruth* gt) const override {
    if (gt == nullptr || gt->face == nullptr) {
      ThrowError("method oracle needs ground truth (a dataset with poses and texture coordinates)");
    }
    const TexturedFace& face = *gt->face;
    const int w = gt->texture_width, h = gt->texture_height;
    const TextureMapping mapping = TextureMapping::Seed(face);

    std::vector<Eigen::Vector2d> ring_px;
    for (const Eigen::Vector2d& st : face.st) ring_px.push_back(PixelFromSt(st, w, h));
    Eigen::Vector2d lo = ring_px.front(), hi = ring_px.front();
    for (const Eigen::Vector2d& p : ring_px) {
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
    lo = lo.cwiseMax(Eigen::Vector2d(0, 0));
    hi = hi.cwiseMin(Eigen::Vector2d(w - 1, h - 1));
    const double area = std::max(1.0, (hi - lo).prod());
    const double step = std::max(1.0, std::sqrt(area / std::max(1, options_.max_keypoints)));

    PairMatches out;
    for (double y = lo.y() + step / 2; y <= hi.y(); y += step) {
      for (double x = lo.x() + step / 2; x <= hi.x(); x += step) {
        const Eigen::Vector2d px(x, y);
        if (!InsidePolygon2d(ring_px, px)) continue;
        const Eigen::Vector3d world = mapping.WorldFromPixel(px, w, h);
        const Eigen::Vector3d x_cam = gt->cam_from_world * world;
        if (!(x_cam.z() > 0)) continue;
        const Eigen::Vector2d q = gt->camera.Project(x_cam);
        if (!(q.x() >= -0.5 && q.y() >= -0.5 && q.x() < gt->camera.width - 0.5 &&
              q.y() < gt->camera.height - 0.5)) {
          continue;
        }
        const int idx = static_cast<int>(out.keypoints0.size());
        out.keypoints0.push_back(px);
        out.keypoints1.push_back(q);
        out.matches.push_back({idx, idx, 1.0f});
      }
    }
    return out;
  }

 private:
  MethodOptions options_;
};

}  // namespace

std::unique_ptr<Method> CreateOracleMethod(const MethodOptions& options) {
  return std::make_unique<OracleMethod>(options);
}

}  // namespace internal
}  // namespace citymatch
