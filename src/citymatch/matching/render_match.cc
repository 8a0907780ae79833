#include "citymatch/matching/render_match.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "citymatch/core/error.h"
#include "citymatch/core/timer.h"

namespace citymatch {
namespace {

// The crop of `img` at `crop`, downscaled by (sx, sy).
cv::Mat CropScaled(const cv::Mat& img, const cv::Rect& crop, cv::Size size) {
  cv::Mat c = img(crop);
  if (size == crop.size()) return c.clone();
  cv::Mat out;
  cv::resize(c, out, size, 0, 0, cv::INTER_AREA);
  return out;
}

// The crop both images are matched in (empty when nothing is left).
cv::Rect ChooseCrop(const Rendering& rendering, const RenderMatchOptions& options) {
  const cv::Rect image_box(0, 0, rendering.image.cols, rendering.image.rows);
  if (!options.crop.empty()) return options.crop & image_box;
  const cv::Rect shown = cv::boundingRect(rendering.valid);
  const int margin = static_cast<int>(
      std::lround(options.crop_margin * std::hypot(image_box.width, image_box.height)));
  return cv::Rect(shown.x - margin, shown.y - margin, shown.width + 2 * margin,
                  shown.height + 2 * margin) &
         image_box;
}

// The matches of the two crops; the image's features come from (and go to)
// `image_features` when it is given and the method is sparse.
PairMatches MatchCrops(const Method& method, const cv::Mat& render_crop, const cv::Mat& image_rgb,
                       const cv::Rect& crop, cv::Size size, ImageCropFeatures* image_features) {
  if (!method.sparse() || image_features == nullptr) {
    return method.MatchPair(render_crop, CropScaled(image_rgb, crop, size), nullptr);
  }
  PairMatches pm;
  if (image_features->crop != crop || image_features->size != size) {
    Timer t;
    image_features->features = method.Extract(CropScaled(image_rgb, crop, size));
    image_features->extract_seconds = t.ElapsedSeconds();
    image_features->crop = crop;
    image_features->size = size;
    pm.extract_seconds += image_features->extract_seconds;
  }
  Timer t;
  const Features f0 = method.Extract(render_crop);
  pm.extract_seconds += t.ElapsedSeconds();
  t.Restart();
  pm.matches = method.MatchFeatures(f0, image_features->features);
  pm.match_seconds = t.ElapsedSeconds();
  pm.keypoints0 = f0.keypoints;
  pm.keypoints1 = image_features->features.keypoints;
  return pm;
}

}  // namespace

RenderCorrespondences MatchImageToRendering(const Method& method, const cv::Mat& image_rgb,
                                            const RenderModel& model, const Rendering& rendering,
                                            const RenderMatchOptions& options,
                                            ImageCropFeatures* image_features) {
  if (image_rgb.cols != rendering.image.cols || image_rgb.rows != rendering.image.rows) {
    ThrowError("render match: the image is " + std::to_string(image_rgb.cols) + "x" +
               std::to_string(image_rgb.rows) + " but the rendering " +
               std::to_string(rendering.image.cols) + "x" + std::to_string(rendering.image.rows));
  }
  RenderCorrespondences out;
  if (cv::countNonZero(rendering.valid) == 0) return out;
  out.crop = ChooseCrop(rendering, options);
  if (out.crop.empty()) return out;
  const int long_side = std::max(out.crop.width, out.crop.height);
  out.scale = options.max_side > 0 && long_side > options.max_side
                  ? static_cast<double>(options.max_side) / long_side
                  : 1.0;
  const cv::Size size(std::max(1, static_cast<int>(std::lround(out.crop.width * out.scale))),
                      std::max(1, static_cast<int>(std::lround(out.crop.height * out.scale))));
  const double sx = static_cast<double>(size.width) / out.crop.width;
  const double sy = static_cast<double>(size.height) / out.crop.height;
  const cv::Mat render_crop = CropScaled(rendering.image, out.crop, size);
  PairMatches pm = MatchCrops(method, render_crop, image_rgb, out.crop, size, image_features);
  auto to_full = [&](std::vector<Eigen::Vector2d>* pts) {
    for (Eigen::Vector2d& p : *pts) {
      p = Eigen::Vector2d((p.x() + 0.5) / sx - 0.5 + out.crop.x,
                          (p.y() + 0.5) / sy - 0.5 + out.crop.y);
    }
  };
  to_full(&pm.keypoints0);
  to_full(&pm.keypoints1);
  pm.width0 = pm.width1 = image_rgb.cols;
  pm.height0 = pm.height1 = image_rgb.rows;
  out.matches = std::move(pm);

  cv::Mat inner = rendering.valid;
  if (options.edge_px > 0) {
    const int k = 2 * options.edge_px + 1;
    cv::erode(rendering.valid, inner, cv::Mat::ones(k, k, CV_8U));
  }
  const PairMatches& m = out.matches;
  for (size_t i = 0; i < m.matches.size(); ++i) {
    const Match& match = m.matches[i];
    if (match.i0 < 0 || match.i1 < 0 || match.i0 >= static_cast<int>(m.keypoints0.size()) ||
        match.i1 >= static_cast<int>(m.keypoints1.size())) {
      ThrowError("method " + method.name() + " returned a match index out of range");
    }
    const Eigen::Vector2d& r = m.keypoints0[match.i0];
    const int x = static_cast<int>(std::lround(r.x())), y = static_cast<int>(std::lround(r.y()));
    if (x < 0 || y < 0 || x >= inner.cols || y >= inner.rows || !inner.at<uchar>(y, x)) continue;
    Eigen::Vector3d world;
    int face = -1;
    if (!LiftRenderPixel(model, rendering, r, &world, &face)) continue;
    out.image_points.push_back(m.keypoints1[match.i1]);
    out.render_points.push_back(r);
    out.world_points.push_back(world);
    out.face.push_back(face);
    out.match_index.push_back(static_cast<int>(i));
  }
  return out;
}

}  // namespace citymatch
