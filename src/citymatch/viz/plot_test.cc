#include "citymatch/viz/plot.h"

#include <gtest/gtest.h>

#include <limits>

namespace citymatch {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Pixels within `tol` of colour c in the region r.
int CountColor(const cv::Mat& img, const cv::Rect& r, const cv::Scalar& c, int tol = 40) {
  int n = 0;
  for (int y = r.y; y < r.y + r.height; ++y) {
    for (int x = r.x; x < r.x + r.width; ++x) {
      const cv::Vec3b p = img.at<cv::Vec3b>(y, x);
      if (std::abs(p[0] - c[0]) < tol && std::abs(p[1] - c[1]) < tol && std::abs(p[2] - c[2]) < tol)
        ++n;
    }
  }
  return n;
}

PlotOptions Options() {
  PlotOptions o;
  o.title = "test";
  o.x_label = "error [px]";
  o.x_max = 10;
  o.thresholds = {1, 5};
  o.threshold_unit = "px";
  return o;
}

TEST(PlotCumulativeErrors, DeterministicBytes) {
  const std::vector<ErrorCurve> curves = {{"a", {0.5, 2, kInf, 7}}, {"b", {1, 1, 3, 12}}};
  const cv::Mat a = PlotCumulativeErrors(curves, Options());
  const cv::Mat b = PlotCumulativeErrors(curves, Options());
  ASSERT_EQ(a.size(), cv::Size(900, 600));
  ASSERT_EQ(a.type(), CV_8UC3);
  EXPECT_EQ(EncodePngRGB(a), EncodePngRGB(b));
  // A different input changes the picture.
  const cv::Mat c = PlotCumulativeErrors({{"a", {0.5, 2, 3, 7}}}, Options());
  EXPECT_NE(EncodePngRGB(a), EncodePngRGB(c));
}

// Data area of the default layout (80 left, 25 right, 50 top, 65 bottom,
// inset 8): x = 0 at column 88, recall 1 at row 58, recall 0 at row 527.
const cv::Rect kArea(88, 58, 900 - 121, 600 - 131);

TEST(PlotCumulativeErrors, PerfectCurveRisesAtZeroAndRunsAlongRecallOne) {
  const cv::Mat img = PlotCumulativeErrors({{"perfect", {0, 0, 0}}}, Options());
  const cv::Scalar color = CurveColor(0);
  // Vertical at x = 0 from recall 0 to 1 (the left axis, lower half).
  EXPECT_GT(CountColor(img, cv::Rect(kArea.x - 2, kArea.y + kArea.height / 2, 5, 100), color), 80);
  // Along the top edge (recall 1), in the middle of the x range.
  EXPECT_GT(CountColor(img, cv::Rect(kArea.x + 300, kArea.y - 2, 100, 5), color), 90);
  // Nothing of the curve in the lower middle of the plot.
  EXPECT_EQ(CountColor(img, cv::Rect(kArea.x + 100, kArea.y + 300, 200, 150), color), 0);
}

TEST(PlotCumulativeErrors, FailuresStayAtTheBottom) {
  // Half the pairs fail: the curve goes up to 0.5 at x = 0 and stays there.
  const cv::Mat img = PlotCumulativeErrors({{"half", {0, kInf}}}, Options());
  const cv::Scalar color = CurveColor(0);
  const int y_half = kArea.y + kArea.height / 2;
  EXPECT_GT(CountColor(img, cv::Rect(kArea.x + 300, y_half - 2, 100, 5), color), 90);
  EXPECT_EQ(CountColor(img, cv::Rect(kArea.x + 300, kArea.y + 5, 100, 100), color), 0);
  // Second curve gets the second colour.
  const cv::Mat two = PlotCumulativeErrors({{"a", {0}}, {"b", {0, kInf}}}, Options());
  EXPECT_GT(CountColor(two, cv::Rect(kArea.x + 300, y_half - 2, 100, 5), CurveColor(1)), 90);
}

TEST(PlotCumulativeErrors, EmptyInputStillDrawsAxes) {
  const cv::Mat img = PlotCumulativeErrors({}, Options());
  EXPECT_GT(CountColor(img, cv::Rect(80, 50, 795, 485), cv::Scalar(0, 0, 0), 10), 1000);
}

}  // namespace
}  // namespace citymatch
