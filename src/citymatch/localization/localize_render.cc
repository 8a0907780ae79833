// The render reference of localize: the camera image matched to the model
// rendered at the prior, then at each estimate.
#include <algorithm>
#include <cstdio>
#include <memory>

#include "citymatch/core/error.h"
#include "citymatch/core/timer.h"
#include "citymatch/localization/localize_internal.h"
#include "citymatch/matching/render_match.h"
#include "citymatch/rendering/renderer.h"
#include "citymatch/viz/match_image.h"
#include "citymatch/viz/plot.h"
#include "citymatch/viz/render_overlay.h"

namespace citymatch {
namespace localize_internal {
namespace {

// The faces a render at (and near) the prior needs: with a prior and a
// render range, those near it (the facade index), else all.
std::shared_ptr<const RenderModel> NearModel(const LocalizeOptions& options,
                                             const FacadeSet& facades) {
  if (!options.has_prior || !(options.render_range_m > 0)) {
    return std::make_shared<const RenderModel>(LoadRenderModel(facades));
  }
  const std::shared_ptr<const FacadeIndex> index = FacadeIndexOf(facades);
  std::vector<std::string> near;
  for (int i :
       index->NearPoint(options.prior_position, options.prior_radius_m + options.render_range_m)) {
    near.push_back(index->name(i));
  }
  if (near.empty()) return std::make_shared<const RenderModel>();
  return std::make_shared<const RenderModel>(LoadRenderModel(facades, near));
}

// The render reference: render at the prior, match, verify per face, PnP;
// re-render at the estimate until it stops moving.
class RenderLocalizer {
 public:
  RenderLocalizer(const LocalizeOptions& options, const FacadeSet& facades, const Camera& camera,
                  const cv::Mat& image)
      : options_(options),
        camera_(camera),
        image_(image),
        model_ptr_(options.render_model ? options.render_model : NearModel(options, facades)),
        model_(*model_ptr_) {
    MethodOptions mo = LocalizeMethodOptions(options);
    match_options_.max_side = mo.resize;  // the crops are capped at the reference size
    mo.resize = 0;
    method_ = CreateMethod(options.method, mo);
    if (method_->needs_ground_truth()) {
      ThrowError("localize: method " + options.method +
                 " needs ground truth; it cannot match "
                 "renders");
    }
  }

  // Renders from `start` (the prior, or another estimate).
  LocalizeResult Run(const Rigid3d& start);
  void WritePicture(const LocalizeResult& result) const;

 private:
  LocalizeResult Round(const Rendering& rendering);

  const LocalizeOptions& options_;
  const Camera& camera_;
  const cv::Mat& image_;
  const std::shared_ptr<const RenderModel> model_ptr_;
  const RenderModel& model_;
  std::unique_ptr<Method> method_;
  RenderMatchOptions match_options_;
  cv::Rect crop_;  // of the first round
  ImageCropFeatures image_features_;
  double seconds_extract_ = 0, seconds_match_ = 0, seconds_render_ = 0;
};

LocalizeResult RenderLocalizer::Round(const Rendering& rendering) {
  RenderMatchOptions match_options = match_options_;
  match_options.crop = crop_;
  const RenderCorrespondences rc =
      MatchImageToRendering(*method_, image_, model_, rendering, match_options, &image_features_);
  crop_ = rc.crop;  // later rounds match in the same crop: the image is extracted once
  seconds_extract_ += rc.matches.extract_seconds;
  seconds_match_ += rc.matches.match_seconds;
  // The textured faces in view are the facades of this round.
  std::vector<int> slot(model_.faces().size(), -1);
  std::vector<std::string> names;
  std::vector<Eigen::Vector3d> normals, points;
  for (size_t f = 0; f < model_.faces().size(); ++f) {
    const RenderFace& face = model_.faces()[f];
    if (!face.textured() || rendering.visible_pixels[f] == 0) continue;
    slot[f] = static_cast<int>(names.size());
    names.push_back(face.name);
    normals.push_back(face.normal);
    points.push_back(face.ring[0] + model_.offset());
  }
  // Per face, the render -> image homography verifies the matches.
  PooledCorrespondences pool;
  std::vector<int> matched(names.size(), 0);
  for (size_t f = 0; f < slot.size(); ++f) {
    if (slot[f] < 0) continue;
    std::vector<cv::Point2d> src, dst;
    std::vector<size_t> idx;
    for (size_t i = 0; i < rc.face.size(); ++i) {
      if (rc.face[i] != static_cast<int>(f)) continue;
      src.emplace_back(rc.render_points[i].x(), rc.render_points[i].y());
      dst.emplace_back(rc.image_points[i].x(), rc.image_points[i].y());
      idx.push_back(i);
    }
    matched[slot[f]] = static_cast<int>(src.size());
    const std::vector<uchar> keep = VerifyOnPlane(src, dst, options_);
    for (size_t k = 0; k < idx.size(); ++k) {
      if (!keep[k]) continue;
      pool.points2d.push_back(rc.image_points[idx[k]]);
      pool.points3d.push_back(rc.world_points[idx[k]]);
      pool.facade.push_back(slot[f]);
    }
  }
  LocalizeResult r;
  if (names.empty()) {
    r = Fail(r, "no textured facade in view at the prior");
  } else {
    r = LocalizeFromCorrespondences(pool, names, normals, points, camera_, options_);
  }
  for (size_t f = 0; f < r.facades.size() && f < matched.size(); ++f) {
    r.facades[f].verified = r.facades[f].matches;
    r.facades[f].matches = matched[f];
  }
  r.num_candidates = static_cast<int>(names.size());
  return r;
}

LocalizeResult RenderLocalizer::Run(const Rigid3d& start) {
  // The crop of the first run is kept by later runs from other starts (a
  // sigma or so away): the image is extracted once per localization. The
  // times add up over all runs, so every result reports what it cost.
  Rigid3d at = start;
  LocalizeResult best;
  bool accepted = false;
  for (int round = 0; round < options_.max_render_rounds; ++round) {
    Timer t;
    Rendering rendering = RenderView(model_, camera_, at);
    seconds_render_ += t.ElapsedSeconds();
    LocalizeResult r = Round(rendering);
    r.render_rounds = round + 1;
    if (!r.success) {
      // A later round that fails keeps the pose of the one before.
      if (!accepted) best = r;
      break;
    }
    const double moved_m = (r.center - at.Center()).norm();
    const double moved_deg = RotationErrorDeg(r.cam_from_world.rotation, at.rotation);
    at = r.cam_from_world;
    best = r;
    accepted = true;
    if (moved_m < options_.converged_m && moved_deg < options_.converged_deg) {
      best.converged = true;
      break;
    }
  }
  best.reference = "render";
  best.seconds_extract = seconds_extract_;
  best.seconds_match = seconds_match_;
  best.seconds_render = seconds_render_;
  return best;
}

void RenderLocalizer::WritePicture(const LocalizeResult& result) const {
  const Rendering at_prior = RenderView(model_, camera_, options_.prior_cam_from_world);
  cv::Mat edges = image_.clone();
  const int thick = std::max(2, image_.cols / 600);
  DrawModelEdges(model_, camera_, options_.prior_cam_from_world, kOutlierColor, thick, &edges);
  std::vector<Panel> panels = {{image_, "image"}, {at_prior.image, "render at the prior"}};
  if (result.success) {
    DrawModelEdges(model_, camera_, result.cam_from_world, kInlierColor, thick, &edges);
    panels.push_back(
        {RenderView(model_, camera_, result.cam_from_world).image, "render at the estimate"});
  } else {
    panels.push_back({cv::Mat(), "no estimate: " + result.reason});
  }
  char title[200];
  std::snprintf(title, sizeof(title), "%s: prior (red)%s", options_.method.c_str(),
                result.success ? ", estimate (green)" : "");
  panels.push_back({edges, title});
  WritePngRGB(options_.viz_file, PanelGrid(panels, 2, 2400));
}

}  // namespace

LocalizeResult LocalizeRendered(const LocalizeOptions& options, const FacadeSet& facades,
                                const Camera& camera, const cv::Mat& image) {
  RenderLocalizer renderer(options, facades, camera, image);
  LocalizeResult result = renderer.Run(options.prior_cam_from_world);
  const double step =
      options.prior_search_m < 0 ? options.prior_radius_m / 3.0 : options.prior_search_m;
  // The prior's view can differ too much from the image (metres along the
  // view change the scale; up and down the visible floors).
  const Eigen::Vector3d offsets[] = {{0, 0, -1}, {0, 0, 1}, {-1, 0, 0},
                                     {1, 0, 0},  {0, 1, 0}, {0, -1, 0}};
  for (const Eigen::Vector3d& axis : offsets) {
    if (result.success || !(step > 0)) break;
    const Rigid3d& p = options.prior_cam_from_world;
    // Moving the centre by d (camera axes) changes t by -d.
    LocalizeResult r = renderer.Run(Rigid3d(p.rotation, p.translation - step * axis));
    if (!r.success) continue;
    r.render_start_offset = step * axis;
    result = r;
  }
  if (!result.success && options.render_fallback_to_texture) {
    LocalizeOptions texture = options;
    texture.viz_file.clear();
    const LocalizeResult first = LocalizeTextures(texture, facades, camera, image);
    if (first.success) {
      const LocalizeResult refined = renderer.Run(first.cam_from_world);
      result = refined.success ? refined : first;
      if (refined.success) result.reference = "texture+render";
      // The renderer's times cover all its runs; the textures' come on top.
      result.seconds_extract = refined.seconds_extract + first.seconds_extract;
      result.seconds_match = refined.seconds_match + first.seconds_match;
      result.seconds_render = refined.seconds_render;
    }
  }
  if (!options.viz_file.empty()) renderer.WritePicture(result);
  return result;
}

}  // namespace localize_internal
}  // namespace citymatch
