#include "citymatch/features/torch_features.h"

#include <cstring>

namespace citymatch {
namespace internal {

Features ToFeatures(const torch::Tensor& xy, const torch::Tensor& scores,
                    const torch::Tensor& descriptors, int width, int height) {
  Features f;
  const torch::Tensor xy_c = xy.to(torch::kFloat32).contiguous();
  const torch::Tensor s_c = scores.to(torch::kFloat32).contiguous();
  const torch::Tensor d_c = descriptors.to(torch::kFloat32).contiguous();
  const int64_t n = xy_c.size(0);
  const float* p = xy_c.data_ptr<float>();
  const float* s = s_c.data_ptr<float>();
  f.keypoints.resize(n);
  f.scores.assign(s, s + n);
  for (int64_t i = 0; i < n; ++i) f.keypoints[i] = Eigen::Vector2d(p[2 * i], p[2 * i + 1]);
  const int dim = static_cast<int>(d_c.size(1));
  f.descriptors = cv::Mat(static_cast<int>(n), dim, CV_32F);
  if (n > 0) std::memcpy(f.descriptors.data, d_c.data_ptr<float>(), sizeof(float) * n * dim);
  f.image_width = width;
  f.image_height = height;
  return f;
}

}  // namespace internal
}  // namespace citymatch
