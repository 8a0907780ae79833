#pragma once

// Test-only: the crop of boat1 the fixtures were made on, the fixtures, the
// weight files and the deterministic synthetic weights of
// scripts/fixtures/make_aliked_xfeat_fixtures.py.

#include <torch/torch.h>

#include <cmath>
#include <map>
#include <sstream>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "citymatch/core/test_paths.h"
#include "citymatch/core/file_util.h"
#include "citymatch/features/features.h"
#include "citymatch/image/image.h"
#include "citymatch/nn/torch_fixture_test_util.h"

namespace citymatch {
namespace testing_util {

inline std::string FeaturesTestdata(const std::string& file) {
  return JoinPath(JoinPath(DirName(__FILE__), "testdata"), file);
}

inline std::string SharedWeights(const std::string& file) {
  return std::string(CITYMATCH_SHARED_DIR) + "/weights/" + file;
}

// The 320x240 crop at (200, 100) of boat1.png as float RGB in [0, 1].
inline cv::Mat BoatCrop() {
  const cv::Mat rgb =
      LoadImageRGB(std::string(CITYMATCH_SHARED_DIR) + "/data/boat/boat1.png");
  return ToFloat(rgb(cv::Rect(200, 100, 320, 240)).clone());
}

inline double ImageSum(const cv::Mat& rgb_float) {
  const cv::Scalar s = cv::sum(rgb_float);
  return s[0] + s[1] + s[2];
}

inline int NameSeed(const std::string& name) {
  int seed = 0;
  for (size_t j = 0; j < name.size(); ++j) {
    seed = (seed + static_cast<int>(j + 1) * static_cast<unsigned char>(name[j])) % 9973;
  }
  return seed;
}

// See synthetic_tensor() in the fixture script.
inline torch::Tensor SyntheticTensor(const std::string& name, const std::vector<int64_t>& shape) {
  int64_t numel = 1;
  for (int64_t s : shape) numel *= s;
  const double s = 0.013 * NameSeed(name) + 0.5;
  auto ends_with = [&](const std::string& suffix) {
    return name.size() >= suffix.size() &&
           name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0;
  };
  torch::Tensor t = torch::empty({numel}, torch::kFloat);
  float* p = t.data_ptr<float>();
  for (int64_t i = 0; i < numel; ++i) {
    const double base = std::sin(0.7 * static_cast<double>(i) + s);
    double v;
    if (ends_with("running_var")) {
      v = 1.0 + 0.25 * base;
    } else if (ends_with("running_mean")) {
      v = 0.05 * base;
    } else if (shape.size() == 1) {
      v = ends_with(".weight") ? 1.0 + 0.1 * base : 0.05 * base;
    } else {
      v = base * std::sqrt(1.0 / static_cast<double>(numel / shape[0]));
    }
    p[i] = static_cast<float>(v);
  }
  return t.view(shape);
}

inline double MaxAbsDiff(const torch::Tensor& a, const torch::Tensor& b) {
  if (a.numel() == 0 && b.numel() == 0) return 0.0;
  return (a - b).abs().max().item<double>();
}

inline torch::Tensor KeypointsTensor(const Features& f) {
  torch::Tensor t = torch::empty({static_cast<int64_t>(f.size()), 2}, torch::kFloat);
  for (size_t i = 0; i < f.size(); ++i) {
    t[i][0] = static_cast<float>(f.keypoints[i].x());
    t[i][1] = static_cast<float>(f.keypoints[i].y());
  }
  return t;
}

inline torch::Tensor ScoresTensor(const Features& f) {
  return torch::tensor(std::vector<float>(f.scores.begin(), f.scores.end()));
}

inline torch::Tensor DescriptorRows(const Features& f, int64_t rows) {
  rows = std::min<int64_t>(rows, f.descriptors.rows);
  return torch::from_blob(f.descriptors.data, {rows, f.descriptors.cols}, torch::kFloat).clone();
}

// Compares our keypoints / scores with the reference's: the same set (each
// reference keypoint has one of ours within `tol` with a score within
// `tol`), at most `max_unmatched` exceptions, and the same order except
// among scores within `tie` of each other (a sort of near-equal scores may
// swap them). Returns "" when they agree, otherwise the first differences.
inline std::string CompareKeypoints(const Features& f, const torch::Tensor& ref_kp,
                                    const torch::Tensor& ref_scores, int max_unmatched = 0,
                                    double tol = 1e-4, double tie = 1e-5) {
  std::ostringstream out;
  const int64_t n = ref_kp.size(0);
  const auto kp = ref_kp.accessor<float, 2>();
  const auto sc = ref_scores.accessor<float, 1>();
  std::multimap<long, size_t> ours;  // by rounded x
  for (size_t i = 0; i < f.size(); ++i) ours.emplace(std::lround(f.keypoints[i].x()), i);
  int unmatched = 0;
  std::vector<bool> used(f.size(), false);
  for (int64_t i = 0; i < n; ++i) {
    bool found = false;
    const long x = std::lround(kp[i][0]);
    for (auto it = ours.lower_bound(x - 1); it != ours.end() && it->first <= x + 1; ++it) {
      const size_t j = it->second;
      if (!used[j] && std::abs(f.keypoints[j].x() - kp[i][0]) < tol &&
          std::abs(f.keypoints[j].y() - kp[i][1]) < tol && std::abs(f.scores[j] - sc[i]) < tol) {
        used[j] = found = true;
        break;
      }
    }
    if (!found && unmatched++ < 5) {
      out << "reference #" << i << " (" << kp[i][0] << ", " << kp[i][1] << ") score " << sc[i]
          << " not found; ";
    }
  }
  for (size_t j = 0; j < f.size(); ++j) {
    if (!used[j] && unmatched++ < 10) {
      out << "ours #" << j << " (" << f.keypoints[j].x() << ", " << f.keypoints[j].y()
          << ") score " << f.scores[j] << " not in the reference; ";
    }
  }
  if (unmatched > max_unmatched) return out.str();
  if (static_cast<int64_t>(f.size()) != n) return "";
  for (int64_t i = 0; i < n; ++i) {
    const bool same = std::abs(f.keypoints[i].x() - kp[i][0]) < tol &&
                      std::abs(f.keypoints[i].y() - kp[i][1]) < tol;
    if (!same && std::abs(f.scores[i] - sc[i]) > tie) {
      return "order differs at #" + std::to_string(i);
    }
  }
  return "";
}

// Compares the reference's first descriptor rows with ours wherever the
// keypoint at that index is the same (1e-4 abs); returns how many rows were
// compared, or -1 when one differs.
inline int64_t CompareDescriptorRows(const Features& f, const torch::Tensor& ref_kp,
                                     const torch::Tensor& ref_desc, double tol = 1e-4) {
  if (f.descriptors.cols != ref_desc.size(1)) return -1;
  const auto kp = ref_kp.accessor<float, 2>();
  int64_t compared = 0;
  for (int64_t i = 0; i < ref_desc.size(0) && i < static_cast<int64_t>(f.size()); ++i) {
    if (std::abs(f.keypoints[i].x() - kp[i][0]) > tol ||
        std::abs(f.keypoints[i].y() - kp[i][1]) > tol) {
      continue;
    }
    const torch::Tensor ours =
        torch::from_blob(const_cast<float*>(f.descriptors.ptr<float>(static_cast<int>(i))), {ref_desc.size(1)},
                         torch::kFloat);
    if ((ours - ref_desc[i]).abs().max().item<double>() > tol) return -1;
    ++compared;
  }
  return compared;
}

}  // namespace testing_util
}  // namespace citymatch
