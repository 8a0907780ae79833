// The texture reference of localize: the camera image matched to each
// candidate facade's texture (optionally turned by 90-degree steps).
#include <Eigen/Dense>
#include <algorithm>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "citymatch/cache/feature_cache.h"
#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/log.h"
#include "citymatch/core/timer.h"
#include "citymatch/geometry/polygon.h"
#include "citymatch/image/image.h"
#include "citymatch/localization/localize_internal.h"
#include "citymatch/viz/match_image.h"

namespace citymatch {
namespace localize_internal {
namespace {

// The image turned clockwise by `deg` (0, 90, 180, 270).
cv::Mat TurnImage(const cv::Mat& image, int deg) {
  if (deg == 0) return image;
  cv::Mat out;
  cv::rotate(image, out,
             deg == 90    ? cv::ROTATE_90_CLOCKWISE
             : deg == 180 ? cv::ROTATE_180
                          : cv::ROTATE_90_COUNTERCLOCKWISE);
  return out;
}

// The pixel of the original w x h image that pixel p of the image turned
// clockwise by `deg` shows.
Eigen::Vector2d UnturnPixel(const Eigen::Vector2d& p, int deg, int w, int h) {
  switch (deg) {
    case 90:
      return {p.y(), h - 1 - p.x()};
    case 180:
      return {w - 1 - p.x(), h - 1 - p.y()};
    case 270:
      return {w - 1 - p.y(), p.x()};
    default:
      return p;
  }
}

class FacadeMatcher {
 public:
  // `rotation_deg`: the camera image is matched turned clockwise by this
  // much; keypoints come back in the original image.
  // `method` and `cache` are shared by the turns of one image (a texture is
  // extracted once).
  FacadeMatcher(const LocalizeOptions& options, const FacadeSet& facades, const Camera& camera,
                const cv::Mat& image, int rotation_deg, const Method& method, FeatureCache& cache)
      : options_(options),
        facades_(facades),
        camera_(camera),
        image_(image),
        rotation_deg_(rotation_deg),
        turned_(TurnImage(image, rotation_deg)),
        method_(&method),
        cache_(cache) {
    if (method_->needs_ground_truth() && options.ground_truth == nullptr) {
      ThrowError("localize: method " + options.method + " needs ground truth (test use only)");
    }
    if (method_->sparse()) {
      if (rotation_deg == 0) {
        camera_features_ = cache_.Get(
            options.image_path, [&] { return image_; }, *method_);
      } else {
        // The cache is keyed by the file: a turned image is extracted here.
        auto entry = std::make_shared<FeatureCache::Entry>();
        Timer t;
        entry->features = method_->Extract(turned_);
        entry->extract_seconds = t.ElapsedSeconds();
        camera_features_ = entry;
      }
      seconds_extract += camera_features_->extract_seconds;
    }
  }

  // The matches of facade `name` (all of them, for the picture); appends the
  // verified ones to `pool` with facade index `index`; returns how many lay
  // inside the polygon.
  int MatchFacade(const std::string& name, int index, PairMatches* pm, PooledCorrespondences* pool);

  double seconds_extract = 0.0, seconds_match = 0.0;

 private:
  PairMatches MatchTexture(const std::string& name, const cv::Mat& texture);

  const LocalizeOptions& options_;
  const FacadeSet& facades_;
  const Camera& camera_;
  const cv::Mat& image_;
  const int rotation_deg_;
  const cv::Mat turned_;
  const Method* method_;
  FeatureCache& cache_;
  std::shared_ptr<const FeatureCache::Entry> camera_features_;
};

PairMatches FacadeMatcher::MatchTexture(const std::string& name, const cv::Mat& texture) {
  const std::string tex_path = facades_.ImagePath(name);
  PairMatches pm;
  if (method_->sparse()) {
    const auto tf = cache_.Get(
        tex_path, [&] { return texture; }, *method_);
    seconds_extract += tf->extract_seconds;
    Timer mt;
    pm.matches = method_->MatchFeatures(tf->features, camera_features_->features);
    seconds_match += mt.ElapsedSeconds();
    pm.keypoints0 = tf->features.keypoints;
    pm.keypoints1 = camera_features_->features.keypoints;
    for (Eigen::Vector2d& p : pm.keypoints1) {
      p = UnturnPixel(p, rotation_deg_, image_.cols, image_.rows);
    }
    return pm;
  }
  PairGroundTruth gt;
  gt.face = &facades_.faces.at(name);
  gt.texture_width = texture.cols;
  gt.texture_height = texture.rows;
  gt.camera = camera_;
  if (options_.ground_truth) gt.cam_from_world = *options_.ground_truth;
  if (rotation_deg_ != 0 && method_->needs_ground_truth()) {
    ThrowError("localize: --rotations cannot be used with method " + options_.method);
  }
  Timer mt;
  pm = method_->MatchPair(texture, turned_, &gt);
  seconds_match += mt.ElapsedSeconds();
  for (Eigen::Vector2d& p : pm.keypoints1) {
    p = UnturnPixel(p, rotation_deg_, image_.cols, image_.rows);
  }
  return pm;
}

int FacadeMatcher::MatchFacade(const std::string& name, int index, PairMatches* pm,
                               PooledCorrespondences* pool) {
  const TexturedFace& face = facades_.faces.at(name);
  const cv::Mat tex = LoadImageRGB(facades_.ImagePath(name));
  *pm = MatchTexture(name, tex);
  // Texture pixels outside the wall polygon (textures are rectangles,
  // rings need not be) have no world point.
  std::vector<Eigen::Vector2d> ring_px;
  for (const Eigen::Vector2d& st : face.st) ring_px.push_back(PixelFromSt(st, tex.cols, tex.rows));
  const TextureMapping mapping = TextureMapping::Seed(face);
  std::vector<cv::Point2d> src, dst;
  for (const Match& m : pm->matches) {
    const Eigen::Vector2d& t = pm->keypoints0[m.i0];
    if (!InsidePolygon2d(ring_px, t)) continue;
    src.emplace_back(t.x(), t.y());
    dst.emplace_back(pm->keypoints1[m.i1].x(), pm->keypoints1[m.i1].y());
  }
  const std::vector<uchar> keep = VerifyOnPlane(src, dst, options_);
  for (size_t i = 0; i < src.size(); ++i) {
    if (!keep[i]) continue;
    pool->points2d.emplace_back(dst[i].x, dst[i].y);
    pool->points3d.push_back(
        mapping.WorldFromPixel(Eigen::Vector2d(src[i].x, src[i].y), tex.cols, tex.rows));
    pool->facade.push_back(index);
  }
  return static_cast<int>(src.size());
}

// The matches of the facade with most inliers (then most matches), green
// where they reproject within the threshold under the accepted pose (all
// red when there is none).
void WritePicture(const LocalizeOptions& options, const FacadeSet& facades, const Camera& camera,
                  const cv::Mat& image, const Candidates& candidates,
                  const std::vector<PairMatches>& kept, const LocalizeResult& result) {
  size_t best = 0;
  for (size_t f = 0; f < result.facades.size(); ++f) {
    const auto score = [&](size_t k) {
      return std::make_pair(result.facades[k].inliers, result.facades[k].matches);
    };
    if (score(f) > score(best)) best = f;
  }
  std::vector<bool> flags;
  const PairMatches& pm = kept[best];
  const TexturedFace& face = facades.faces.at(candidates.names[best]);
  const cv::Mat tex = LoadImageRGB(facades.ImagePath(candidates.names[best]));
  const TextureMapping mapping = TextureMapping::Seed(face);
  for (const Match& m : pm.matches) {
    bool ok = false;
    if (result.success) {
      const Eigen::Vector3d x =
          result.cam_from_world * mapping.WorldFromPixel(pm.keypoints0[m.i0], tex.cols, tex.rows);
      ok = x.z() > 0 &&
           (camera.Project(x) - pm.keypoints1[m.i1]).norm() < options.ransac_threshold_px;
    }
    flags.push_back(ok);
  }
  DrawMatchesOptions dm;
  dm.title = options.method + " | " + candidates.names[best];
  dm.metric = result.success
                  ? Fmt("localized, %.0f inliers, rmse %.2f px", result.num_inliers, result.rmse_px)
                  : "failed: " + result.reason;
  WriteImageRGB(options.viz_file,
                DrawMatches(tex, image, pm.keypoints0, pm.keypoints1, pm.matches, flags, dm));
}

// One pass of the texture reference with the image turned by `rotation_deg`.
LocalizeResult LocalizeTexturesOnce(const LocalizeOptions& options, const FacadeSet& facades,
                                    const Camera& camera, const cv::Mat& image,
                                    const Candidates& candidates, int rotation_deg,
                                    const Method& method, FeatureCache& cache,
                                    std::vector<PairMatches>* kept) {
  FacadeMatcher matcher(options, facades, camera, image, rotation_deg, method, cache);
  PooledCorrespondences corr;
  kept->assign(candidates.names.size(), PairMatches());
  std::vector<int> matched(candidates.names.size(), 0);
  for (size_t f = 0; f < candidates.names.size(); ++f) {
    matched[f] = matcher.MatchFacade(candidates.names[f], static_cast<int>(f), &(*kept)[f], &corr);
  }
  LocalizeResult result = LocalizeFromCorrespondences(corr, candidates.names, candidates.normals,
                                                      candidates.points, camera, options);
  for (size_t f = 0; f < result.facades.size() && f < matched.size(); ++f) {
    result.facades[f].verified = result.facades[f].matches;
    result.facades[f].matches = matched[f];
  }
  result.seconds_extract = matcher.seconds_extract;
  result.seconds_match = matcher.seconds_match;
  result.rotation_deg = rotation_deg;
  return result;
}

// Accepted beats failed; then more inliers.
bool Better(const LocalizeResult& a, const LocalizeResult& b) {
  if (a.success != b.success) return a.success;
  return a.num_inliers > b.num_inliers;
}

}  // namespace

LocalizeResult LocalizeTextures(const LocalizeOptions& options, const FacadeSet& facades,
                                const Camera& camera, const cv::Mat& image) {
  const Candidates candidates = SelectCandidates(facades, options);
  LocalizeResult result;
  if (candidates.names.empty()) {
    return Fail(result, options.has_prior ? "no candidate facade within the prior radius "
                                            "facing the prior position"
                                          : "the facades folder holds no facade");
  }
  const MethodOptions method_options = LocalizeMethodOptions(options);
  const std::unique_ptr<Method> method = CreateMethod(options.method, method_options);
  FeatureCache cache(options.feature_cache_dir, MethodConfigString(options.method, method_options));
  std::vector<PairMatches> kept;
  double extract = 0, match = 0;
  for (int k = 0; k < options.rotations; ++k) {
    std::vector<PairMatches> k_kept;
    LocalizeResult r = LocalizeTexturesOnce(options, facades, camera, image, candidates, 90 * k,
                                            *method, cache, &k_kept);
    extract += r.seconds_extract;
    match += r.seconds_match;
    if (k == 0 || Better(r, result)) {
      result = std::move(r);
      kept = std::move(k_kept);
    }
  }
  result.seconds_extract = extract;
  result.seconds_match = match;
  result.num_candidates = static_cast<int>(candidates.names.size());
  result.num_facades_tested = candidates.facades_tested;
  if (!options.viz_file.empty()) {
    WritePicture(options, facades, camera, image, candidates, kept, result);
  }
  return result;
}

}  // namespace localize_internal
}  // namespace citymatch
