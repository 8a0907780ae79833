#pragma once

#include <Eigen/Core>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace citymatch {

// Keypoints, scores and descriptors of one image. Keypoint coordinates are
// pixels (OpenCV convention) of the image the features belong to.
struct Features {
  std::vector<Eigen::Vector2d> keypoints;
  std::vector<float> scores;
  cv::Mat descriptors;  // one row per keypoint: CV_32F, or CV_8U for binary
  bool binary = false;
  int image_width = 0;
  int image_height = 0;
  // The resize the extractor applied before detection (new / original
  // size); keypoints are reported in original resolution regardless.
  double scale_x = 1.0;
  double scale_y = 1.0;

  size_t size() const { return keypoints.size(); }
};

// Detects and describes keypoints on an 8-bit grayscale image (already
// resized), honouring an optional detection mask (CV_8U, 255 = allowed).
class Extractor {
 public:
  virtual ~Extractor() = default;
  virtual std::string name() const = 0;
  virtual Features Extract(const cv::Mat& gray_u8, const cv::Mat& mask) const = 0;
};

struct ClassicalExtractorOptions {
  int max_keypoints = 2048;
  // SIFT (glue-factory's OpenCV SIFT configuration).
  double sift_contrast_threshold = 0.00666666;  // as the seed's sift+FLANN.yaml passes it
  int sift_octave_layers = 4;  // glue-factory passes num_octaves=4 as nOctaveLayers
  double sift_edge_threshold = 10;
  bool rootsift = true;
};

// "sift", "orb", "akaze". Throws Error for an unknown name.
std::unique_ptr<Extractor> CreateClassicalExtractor(const std::string& name,
                                                    const ClassicalExtractorOptions& options);

}  // namespace citymatch
