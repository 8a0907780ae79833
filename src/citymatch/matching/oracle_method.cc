// The oracle: correspondences generated from the ground-truth geometry. It
// exercises everything after matching (texture mapping, PnP, metrics) with
// perfect input, so any imperfect metric it yields is a bug in that chain.
#include <algorithm>
#include <cmath>

#include "citymatch/core/error.h"
#include "citymatch/geometry/polygon.h"
#include "citymatch/matching/registry.h"

namespace citymatch {
namespace internal {
namespace {

struct OracleOptions {
  int max_matches = 2048;  // about this many grid points over the texture polygon
};

class OracleMatcher : public DenseMatcher {
 public:
  explicit OracleMatcher(const OracleOptions& options) : options_(options) {}

  PairMatches Match(const cv::Mat& /*rgb0*/, const cv::Mat& /*rgb1*/,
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
    const double step = std::max(1.0, std::sqrt(area / std::max(1, options_.max_matches)));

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
  OracleOptions options_;
};

void BindOracle(OracleOptions* o, OptionFields* f) {
  f->Add("max_matches", &o->max_matches, "grid points over the texture polygon");
}
void CheckOracle(const OracleOptions& o, const OptionFields& f) {
  RequireField(f, "max_matches", o.max_matches > 0, "a positive count");
}

}  // namespace

void RegisterOracleComponent() {
  MatcherSpec spec;
  spec.name = "oracle";
  spec.description = "matches generated from the ground-truth geometry (validates the evaluation)";
  spec.dense = true;
  spec.needs_ground_truth = true;
  spec.budget_field = "max_matches";
  spec.options = OptionsFactory<OracleOptions>(BindOracle, CheckOracle);
  spec.create_dense = [](const ComponentOptions& o, const ComponentContext&) {
    return std::make_unique<OracleMatcher>(OptionsAs<OracleOptions>(o));
  };
  RegisterMatcher(spec);
  RegisterMethod({"oracle", "", "oracle", {}, {}, ""});
}

}  // namespace internal
}  // namespace citymatch
