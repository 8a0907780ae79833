#include "citymatch/viz/tum_pair_picture.h"

#include <cstdio>

#include "citymatch/core/error.h"
#include "citymatch/eval/output_paths.h"
#include "citymatch/image/image.h"
#include "citymatch/viz/match_image.h"
#include "citymatch/viz/plot.h"

namespace citymatch {

std::vector<bool> TumPairInlierFlags(const TumPairDetail& detail, double threshold_px) {
  if (detail.matches == nullptr || detail.world == nullptr) {
    ThrowError("TumPairInlierFlags: pair " + std::to_string(detail.index) +
               " has no matches or world points");
  }
  std::vector<Eigen::Vector2d> camera_pixels;
  camera_pixels.reserve(detail.matches->matches.size());
  for (const Match& m : detail.matches->matches) {
    camera_pixels.push_back(detail.matches->keypoints1.at(m.i1));
  }
  return ReprojectionInlierFlags(*detail.world, camera_pixels, detail.camera,
                                 detail.cam_from_world_gt, threshold_px);
}

cv::Mat DrawTumPairPicture(const std::string& method, const TumPairDetail& detail) {
  const std::vector<bool> flags = TumPairInlierFlags(detail);
  DrawMatchesOptions options;
  options.title = method + "  pair " + std::to_string(detail.index);
  const double precision = detail.record ? detail.record->value("prec@30px", 0.0) : 0.0;
  char metric[128];
  std::snprintf(metric, sizeof(metric), "green: reprojection < 30 px with the GT pose; P@30px %.3f",
                precision);
  options.metric = metric;
  return DrawMatches(LoadImageRGB(detail.facade_image), LoadImageRGB(detail.camera_image),
                     detail.matches->keypoints0, detail.matches->keypoints1,
                     detail.matches->matches, flags, options);
}

void WriteTumPairPicture(const std::string& out_dir, const std::string& method,
                         const TumPairDetail& detail) {
  WritePngRGB(PairPicturePath(out_dir, detail.index), DrawTumPairPicture(method, detail));
}

}  // namespace citymatch
