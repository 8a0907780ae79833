#pragma once

// Matching a camera image against a rendering of the model at a pose
// prior: both are cropped to the neighbourhood of what the render shows,
// matched with a method of the registry, and the render-side keypoints are
// lifted to world points through the render's faces.

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <vector>

#include "citymatch/matching/method.h"
#include "citymatch/rendering/renderer.h"

namespace citymatch {

struct RenderMatchOptions {
  // The crop: the bounding box of the render's valid pixels grown by this
  // fraction of the image diagonal on each side (the prior's error moves the
  // content by about that much), the same rectangle in both images.
  double crop_margin = 0.08;
  // Both crops are downscaled (area filter) so their long side is at most
  // this (the method's reference size); <= 0: native. The method itself
  // must not resize (MethodOptions::resize = 0).
  int max_side = 1600;
  // Render keypoints closer than this to an invalid pixel (background,
  // occluder, another face's edge) are dropped: a wall's outline against the
  // render's black background is not in the camera image.
  int edge_px = 3;
  // Non-empty: this crop instead of the one around the valid pixels (the
  // rounds of one localization keep the first round's crop, so the image's
  // features are extracted once).
  cv::Rect crop;
};

// The camera image's features in one crop, kept across rounds.
struct ImageCropFeatures {
  cv::Rect crop;
  cv::Size size;
  Features features;
  double extract_seconds = 0.0;
};

struct RenderCorrespondences {
  // All of the method's matches, keypoints in full-image pixels:
  // keypoints0 in the render, keypoints1 in the camera image.
  PairMatches matches;
  cv::Rect crop;       // in both images
  double scale = 1.0;  // crop pixels per full-image pixel
  // The matches whose render keypoint lifts to a world point.
  std::vector<Eigen::Vector2d> image_points;
  std::vector<Eigen::Vector2d> render_points;
  std::vector<Eigen::Vector3d> world_points;  // model CRS
  std::vector<int> face;                      // index into RenderModel::faces()
  std::vector<int> match_index;               // into matches.matches
};

// Error when the image size differs from the rendering's camera. No
// textured pixel in the render gives no matches (not an error).
// `image_features` (sparse methods; may be null) holds the image's features
// of an earlier call: reused when the crop is the same, else replaced.
RenderCorrespondences MatchImageToRendering(const Method& method, const cv::Mat& image_rgb,
                                            const RenderModel& model, const Rendering& rendering,
                                            const RenderMatchOptions& options = {},
                                            ImageCropFeatures* image_features = nullptr);

}  // namespace citymatch
