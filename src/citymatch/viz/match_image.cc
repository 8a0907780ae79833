#include "citymatch/viz/match_image.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/imgproc.hpp>

#include "citymatch/core/error.h"
#include "citymatch/eval/metrics.h"

namespace citymatch {
namespace {

cv::Mat AsRgb(const cv::Mat& image, const char* which) {
  if (image.empty() || image.depth() != CV_8U || (image.channels() != 3 && image.channels() != 1)) {
    ThrowError(std::string("DrawMatches: ") + which +
               " must be a non-empty 8-bit RGB or gray image");
  }
  if (image.channels() == 3) return image;
  cv::Mat rgb;
  cv::cvtColor(image, rgb, cv::COLOR_GRAY2RGB);
  return rgb;
}

cv::Mat ScaleToHeight(const cv::Mat& image, int height, double* scale) {
  *scale = static_cast<double>(height) / image.rows;
  const int width = std::max(1, static_cast<int>(std::lround(image.cols * *scale)));
  if (height == image.rows && width == image.cols) return image;
  cv::Mat out;
  // INTER_AREA averages when shrinking (no aliasing of facade textures).
  cv::resize(image, out, cv::Size(width, height), 0, 0,
             *scale < 1.0 ? cv::INTER_AREA : cv::INTER_LINEAR);
  return out;
}

// Subpixel coordinates for cv::line with shift bits, so lines are placed
// exactly instead of snapped to whole pixels.
constexpr int kShift = 4;
cv::Point ToFixed(double x, double y) {
  return cv::Point(static_cast<int>(std::lround(x * (1 << kShift))),
                   static_cast<int>(std::lround(y * (1 << kShift))));
}

}  // namespace

std::vector<int> SubsampleIndices(int n, int max_count) {
  std::vector<int> indices;
  if (n <= 0) return indices;
  if (max_count <= 0 || n <= max_count) {
    for (int i = 0; i < n; ++i) indices.push_back(i);
    return indices;
  }
  for (int k = 0; k < max_count; ++k) {
    indices.push_back(static_cast<int>((static_cast<long long>(k) * n) / max_count));
  }
  return indices;
}

cv::Mat DrawMatches(const cv::Mat& rgb0_in, const cv::Mat& rgb1_in,
                    const std::vector<Eigen::Vector2d>& keypoints0,
                    const std::vector<Eigen::Vector2d>& keypoints1, const Matches& matches,
                    const std::vector<bool>& inlier, const DrawMatchesOptions& options) {
  const cv::Mat rgb0 = AsRgb(rgb0_in, "image 0");
  const cv::Mat rgb1 = AsRgb(rgb1_in, "image 1");
  if (inlier.size() != matches.size()) {
    ThrowError("DrawMatches: " + std::to_string(inlier.size()) + " inlier flags for " +
               std::to_string(matches.size()) + " matches");
  }
  for (const Match& m : matches) {
    if (m.i0 < 0 || m.i1 < 0 || m.i0 >= static_cast<int>(keypoints0.size()) ||
        m.i1 >= static_cast<int>(keypoints1.size())) {
      ThrowError("DrawMatches: match (" + std::to_string(m.i0) + ", " + std::to_string(m.i1) +
                 ") out of range of " + std::to_string(keypoints0.size()) + " / " +
                 std::to_string(keypoints1.size()) + " keypoints");
    }
  }

  int height = std::max(rgb0.rows, rgb1.rows);
  if (options.max_height > 0) height = std::min(height, options.max_height);
  double s0 = 1.0, s1 = 1.0;
  const cv::Mat img0 = ScaleToHeight(rgb0, height, &s0);
  const cv::Mat img1 = ScaleToHeight(rgb1, height, &s1);
  const int gap = std::max(0, options.gap);
  const int width = img0.cols + gap + img1.cols;

  // Header: one line of text, scaled down for narrow canvases so it fits.
  int num_inliers = 0;
  for (bool b : inlier) num_inliers += b ? 1 : 0;
  char counts[160];
  std::snprintf(counts, sizeof(counts), "%zu matches | %d inliers (%.1f%%)", matches.size(),
                num_inliers, matches.empty() ? 0.0 : 100.0 * num_inliers / matches.size());
  std::string header = counts;
  if (!options.title.empty()) header = options.title + " | " + header;
  if (!options.metric.empty()) header += " | " + options.metric;
  const std::vector<int> drawn =
      SubsampleIndices(static_cast<int>(matches.size()), options.max_drawn_matches);
  if (drawn.size() < matches.size()) header += " | " + std::to_string(drawn.size()) + " drawn";

  const int font = cv::FONT_HERSHEY_SIMPLEX;
  double font_scale = 0.6;
  int baseline = 0;
  cv::Size text = cv::getTextSize(header, font, font_scale, 1, &baseline);
  if (text.width > width - 16) {
    font_scale *= static_cast<double>(width - 16) / text.width;
    text = cv::getTextSize(header, font, font_scale, 1, &baseline);
  }
  const int header_height = text.height + baseline + 14;

  cv::Mat canvas(header_height + height, width, CV_8UC3, cv::Scalar(255, 255, 255));
  cv::putText(canvas, header, cv::Point(8, 7 + text.height), font, font_scale,
              cv::Scalar(20, 20, 20), 1, cv::LINE_AA);
  img0.copyTo(canvas(cv::Rect(0, header_height, img0.cols, img0.rows)));
  img1.copyTo(canvas(cv::Rect(img0.cols + gap, header_height, img1.cols, img1.rows)));

  const double x_offset1 = img0.cols + gap;
  auto end_points = [&](const Match& m, cv::Point* p0, cv::Point* p1) {
    // Pixel-centre convention: (x + 0.5) s - 0.5.
    const Eigen::Vector2d& a = keypoints0[m.i0];
    const Eigen::Vector2d& b = keypoints1[m.i1];
    *p0 = ToFixed((a.x() + 0.5) * s0 - 0.5, (a.y() + 0.5) * s0 - 0.5 + header_height);
    *p1 = ToFixed((b.x() + 0.5) * s1 - 0.5 + x_offset1, (b.y() + 0.5) * s1 - 0.5 + header_height);
  };
  const int thickness = std::max(1, options.thickness);
  for (int pass = 0; pass < 2; ++pass) {
    const bool want_inlier = pass == 0;
    const cv::Scalar color = want_inlier ? kInlierColor : kOutlierColor;
    for (int k : drawn) {
      if (inlier[k] != want_inlier) continue;
      cv::Point p0, p1;
      end_points(matches[k], &p0, &p1);
      cv::line(canvas, p0, p1, color, thickness, cv::LINE_AA, kShift);
      if (options.point_radius > 0) {
        const int r = options.point_radius << kShift;
        cv::circle(canvas, p0, r, color, -1, cv::LINE_AA, kShift);
        cv::circle(canvas, p1, r, color, -1, cv::LINE_AA, kShift);
      }
    }
  }
  return canvas;
}

}  // namespace citymatch
