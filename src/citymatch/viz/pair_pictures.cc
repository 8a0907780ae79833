#include "citymatch/viz/pair_pictures.h"

#include "citymatch/eval/output_paths.h"
#include "citymatch/image/image.h"
#include "citymatch/viz/match_image.h"
#include "citymatch/viz/plot.h"

namespace citymatch {

cv::Mat DrawPairPicture(const PairPicture& p) {
  DrawMatchesOptions options;
  options.title = p.title;
  options.metric = p.metric;
  return DrawMatches(p.rgb0.empty() ? LoadImageRGB(p.image0) : p.rgb0,
                     p.rgb1.empty() ? LoadImageRGB(p.image1) : p.rgb1, p.matches.keypoints0,
                     p.matches.keypoints1, p.matches.matches, p.inlier, options);
}

void WritePairPictures(const std::vector<PairPicture>& pictures, const std::string& out_dir) {
  for (size_t i = 0; i < pictures.size(); ++i) {
    WritePngRGB(PairPicturePath(out_dir, static_cast<int>(i)), DrawPairPicture(pictures[i]));
  }
}

}  // namespace citymatch
