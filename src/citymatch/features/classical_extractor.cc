// OpenCV SIFT / ORB / AKAZE configured as the glue-factory reference runs.
// The OpenCV detectors are created per Extract call: Feature2D objects keep
// internal buffers and are not safe to share between threads.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <numeric>
#include <opencv2/features2d.hpp>
#include <utility>

#include "citymatch/core/error.h"
#include "citymatch/features/features.h"
#include "citymatch/nn/torch_util.h"

namespace citymatch {
namespace {

void CheckInput(const std::string& name, const cv::Mat& gray_u8, const cv::Mat& mask) {
  if (gray_u8.empty() || gray_u8.type() != CV_8UC1) {
    ThrowError(name + " extractor expects a non-empty 8-bit grayscale image");
  }
  if (!mask.empty() && (mask.type() != CV_8UC1 || mask.size() != gray_u8.size())) {
    ThrowError(name + " extractor: the mask must be CV_8UC1 of the image's size");
  }
}

// Indices of the k largest responses, ties in the original order (so the
// result does not depend on the sort implementation).
std::vector<int> TopKByResponse(const std::vector<cv::KeyPoint>& kps, int k) {
  std::vector<int> order(kps.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return kps[a].response > kps[b].response; });
  if (static_cast<int>(order.size()) > k) order.resize(k);
  return order;
}

Features ToFeatures(const std::vector<cv::KeyPoint>& kps, const cv::Mat& descriptors,
                    const std::vector<int>& keep, bool binary, const cv::Mat& image) {
  Features f;
  f.binary = binary;
  f.image_width = image.cols;
  f.image_height = image.rows;
  f.keypoints.reserve(keep.size());
  f.scores.reserve(keep.size());
  const int cols = descriptors.empty() ? (binary ? 32 : 128) : descriptors.cols;
  const int type = descriptors.empty() ? (binary ? CV_8U : CV_32F) : descriptors.type();
  f.descriptors.create(static_cast<int>(keep.size()), cols, type);
  for (size_t r = 0; r < keep.size(); ++r) {
    const cv::KeyPoint& kp = kps[keep[r]];
    f.keypoints.emplace_back(kp.pt.x, kp.pt.y);
    f.scores.push_back(kp.response);
    descriptors.row(keep[r]).copyTo(f.descriptors.row(static_cast<int>(r)));
  }
  return f;
}

// glue-factory's filter_dog_point with nms_radius = 0: among keypoints that
// fall on the same integer pixel keep the highest score, then the smallest
// |orientation|. Exact ties on both survive, as in the reference.
std::vector<int> FilterDogPoints(const std::vector<cv::KeyPoint>& kps) {
  const size_t n = kps.size();
  std::vector<std::pair<long, long>> pixel(n);
  std::vector<float> abs_angle(n);
  for (size_t i = 0; i < n; ++i) {
    // np.round rounds half to even, as nearbyint in the default mode.
    const float x = kps[i].pt.x - 0.5f;
    const float y = kps[i].pt.y - 0.5f;
    pixel[i] = {std::lrint(std::nearbyint(y)), std::lrint(std::nearbyint(x))};
    abs_angle[i] = std::abs(kps[i].angle * static_cast<float>(M_PI / 180.0));
  }
  std::map<std::pair<long, long>, float> best_score;
  for (size_t i = 0; i < n; ++i) {
    auto it = best_score.find(pixel[i]);
    if (it == best_score.end()) {
      best_score.emplace(pixel[i], kps[i].response);
    } else {
      it->second = std::max(it->second, kps[i].response);
    }
  }
  std::vector<int> keep;
  for (size_t i = 0; i < n; ++i) {
    if (kps[i].response == best_score[pixel[i]]) keep.push_back(static_cast<int>(i));
  }
  std::map<std::pair<long, long>, float> best_angle;
  for (int i : keep) {
    auto it = best_angle.find(pixel[i]);
    if (it == best_angle.end()) {
      best_angle.emplace(pixel[i], abs_angle[i]);
    } else {
      it->second = std::min(it->second, abs_angle[i]);
    }
  }
  std::vector<int> out;
  for (int i : keep) {
    if (abs_angle[i] == best_angle[pixel[i]]) out.push_back(i);
  }
  return out;
}

// glue-factory's sift_to_rootsift with the same torch ops in the same order
// on the (1, N, 128) float32 tensor the reference builds: F.normalize(p=1),
// clip_(min=eps).sqrt_(), F.normalize(p=2), each normalize as
// x / linalg.vector_norm(x, p, -1, keepdim).clamp_min(eps).
void RootSiftInPlace(cv::Mat& desc) {
  if (desc.rows == 0) return;
  constexpr double kEps = 1e-6;
  torch::InferenceMode guard;
  CV_Assert(desc.isContinuous() && desc.type() == CV_32F);
  torch::Tensor x = torch::from_blob(desc.data, {1, desc.rows, desc.cols}, torch::kFloat32).clone();
  auto normalize = [&](const torch::Tensor& t, double p) {
    return t / at::linalg_vector_norm(t, p, {-1}, /*keepdim=*/true, c10::nullopt)
                   .clamp_min(kEps)
                   .expand_as(t);
  };
  x = normalize(x, 1.0);
  x.clip_(kEps).sqrt_();
  x = normalize(x, 2.0).contiguous();
  std::memcpy(desc.data, x.data_ptr<float>(), sizeof(float) * desc.total());
}

// torch.topk(scores, k).indices of the candidates `keep` (scores in that
// order): the reference's order of the kept keypoints, ties included.
std::vector<int> TorchTopK(const std::vector<cv::KeyPoint>& kps, const std::vector<int>& keep,
                           int k) {
  torch::InferenceMode guard;
  torch::Tensor scores = torch::empty({static_cast<int64_t>(keep.size())}, torch::kFloat32);
  float* s = scores.data_ptr<float>();
  for (size_t i = 0; i < keep.size(); ++i) s[i] = kps[keep[i]].response;
  const torch::Tensor idx = std::get<1>(torch::topk(scores, k)).contiguous();
  std::vector<int> out(k);
  for (int i = 0; i < k; ++i) out[i] = keep[idx.data_ptr<int64_t>()[i]];
  return out;
}

class SiftExtractor : public Extractor {
 public:
  explicit SiftExtractor(const ClassicalExtractorOptions& options) : options_(options) {}
  std::string name() const override { return "sift"; }

  Features Extract(const cv::Mat& gray_u8, const cv::Mat& mask) const override {
    CheckInput(name(), gray_u8, mask);
    cv::Ptr<cv::SIFT> sift =
        cv::SIFT::create(options_.max_keypoints, options_.sift_octave_layers,
                         options_.sift_contrast_threshold, options_.sift_edge_threshold);
    std::vector<cv::KeyPoint> kps;
    cv::Mat desc;
    sift->detectAndCompute(gray_u8, mask, kps, desc);
    std::vector<int> keep = FilterDogPoints(kps);
    if (static_cast<int>(keep.size()) > options_.max_keypoints) {
      // Top-k by score over the filtered set, in torch.topk's order.
      keep = TorchTopK(kps, keep, options_.max_keypoints);
    }
    Features f = ToFeatures(kps, desc, keep, /*binary=*/false, gray_u8);
    if (options_.rootsift) RootSiftInPlace(f.descriptors);
    return f;
  }

 private:
  ClassicalExtractorOptions options_;
};

class OrbExtractor : public Extractor {
 public:
  explicit OrbExtractor(const ClassicalExtractorOptions& options) : options_(options) {}
  std::string name() const override { return "orb"; }

  Features Extract(const cv::Mat& gray_u8, const cv::Mat& mask) const override {
    CheckInput(name(), gray_u8, mask);
    cv::Ptr<cv::ORB> orb = cv::ORB::create(options_.max_keypoints);
    std::vector<cv::KeyPoint> kps;
    cv::Mat desc;
    orb->detectAndCompute(gray_u8, mask, kps, desc);
    std::vector<int> keep(kps.size());
    std::iota(keep.begin(), keep.end(), 0);
    // ORB's per-level quotas normally stay under nfeatures; enforce the cap.
    if (static_cast<int>(keep.size()) > options_.max_keypoints) {
      keep = TopKByResponse(kps, options_.max_keypoints);
    }
    return ToFeatures(kps, desc, keep, /*binary=*/true, gray_u8);
  }

 private:
  ClassicalExtractorOptions options_;
};

class AkazeExtractor : public Extractor {
 public:
  explicit AkazeExtractor(const ClassicalExtractorOptions& options) : options_(options) {}
  std::string name() const override { return "akaze"; }

  Features Extract(const cv::Mat& gray_u8, const cv::Mat& mask) const override {
    CheckInput(name(), gray_u8, mask);
    cv::Ptr<cv::AKAZE> akaze = cv::AKAZE::create();
    std::vector<cv::KeyPoint> detected;
    akaze->detect(gray_u8, detected, mask);
    // The seed pipeline keeps AKAZE's detection order when no more than
    // max_keypoints are found and torch.topk's order otherwise (checked
    // against its per-pair match counts, which the order changes through
    // Hamming-distance ties). Selecting before describing saves the
    // descriptor work on keypoints that would be dropped anyway.
    std::vector<int> keep(detected.size());
    std::iota(keep.begin(), keep.end(), 0);
    if (static_cast<int>(keep.size()) > options_.max_keypoints) {
      keep = TorchTopK(detected, keep, options_.max_keypoints);
    }
    std::vector<cv::KeyPoint> kps;
    for (int i : keep) kps.push_back(detected[i]);
    cv::Mat desc;
    if (!kps.empty()) akaze->compute(gray_u8, kps, desc);
    std::vector<int> all(kps.size());
    std::iota(all.begin(), all.end(), 0);
    if (static_cast<size_t>(desc.rows) != kps.size()) {
      ThrowError("AKAZE described " + std::to_string(desc.rows) + " of " +
                 std::to_string(kps.size()) + " keypoints");
    }
    return ToFeatures(kps, desc, all, /*binary=*/true, gray_u8);
  }

 private:
  ClassicalExtractorOptions options_;
};

}  // namespace

std::unique_ptr<Extractor> CreateClassicalExtractor(const std::string& name,
                                                    const ClassicalExtractorOptions& options) {
  if (options.max_keypoints <= 0) ThrowError("max_keypoints must be positive");
  if (name == "sift") return std::make_unique<SiftExtractor>(options);
  if (name == "orb") return std::make_unique<OrbExtractor>(options);
  if (name == "akaze") return std::make_unique<AkazeExtractor>(options);
  ThrowError("unknown classical extractor '" + name + "' (known: sift, orb, akaze)");
}

}  // namespace citymatch
