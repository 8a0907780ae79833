#pragma once

#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace citymatch {

// One method's per-pair errors; +inf (or NaN) marks a failed pair.
struct ErrorCurve {
  std::string label;
  std::vector<double> errors;
};

struct PlotOptions {
  std::string title;
  std::string x_label = "error";
  std::string y_label = "recall";
  double x_max = 0.0;              // <= 0: the largest threshold (or 1 without thresholds)
  std::vector<double> thresholds;  // dashed vertical lines; the legend lists the AUC at each
  std::string threshold_unit;      // shown in the legend heading, e.g. "px", "deg", "m"
  int width = 900;
  int height = 600;
};

// Cumulative error curves, recall (fraction of pairs with error <= x) over
// error, drawn as the piecewise-linear curve that ErrorAuc integrates: the
// points (0, 0), (e_i, (i+1)/N) of the sorted errors, held at the final
// recall up to x_max. One colour per curve (matplotlib's tab10 order), a
// legend with AUC@thresholds in percent. Output: 8-bit RGB, deterministic
// (same input, same pixels).
cv::Mat PlotCumulativeErrors(const std::vector<ErrorCurve>& curves, const PlotOptions& options);

// The RGB colour of curve k (cycling through ten colours).
cv::Scalar CurveColor(size_t k);

// PNG bytes of an 8-bit RGB image (cv::imencode, default compression, so
// identical pixels give identical bytes).
std::string EncodePngRGB(const cv::Mat& rgb);
// Writes an 8-bit RGB image as PNG atomically.
void WritePngRGB(const std::string& path, const cv::Mat& rgb);

}  // namespace citymatch
