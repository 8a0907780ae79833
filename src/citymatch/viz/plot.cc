#include "citymatch/viz/plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/eval/metrics.h"

namespace citymatch {
namespace {

constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;
constexpr int kShift = 4;  // subpixel bits for lines
const cv::Scalar kBlack(0, 0, 0);
const cv::Scalar kDark(40, 40, 40);
const cv::Scalar kGrid(225, 225, 225);
const cv::Scalar kThresholdLine(150, 150, 150);

cv::Point ToFixed(double x, double y) {
  return cv::Point(static_cast<int>(std::lround(x * (1 << kShift))),
                   static_cast<int>(std::lround(y * (1 << kShift))));
}

// A "nice" tick step (1, 2 or 5 times a power of ten) giving about
// `target` intervals on [0, range].
double NiceStep(double range, int target) {
  const double raw = range / target;
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  const double m = raw / p;
  const double nice = m < 1.5 ? 1 : m < 3 ? 2 : m < 7 ? 5 : 10;
  return nice * p;
}

// Shortest decimal form with up to 6 significant digits ("0.5", "10", "1e-04" never).
std::string FormatTick(double v) {
  if (std::fabs(v) < 1e-12) return "0";
  char buf[32];
  for (int decimals = 0; decimals <= 6; ++decimals) {
    std::snprintf(buf, sizeof(buf), "%.*f", decimals, v);
    if (std::fabs(std::atof(buf) - v) < 1e-9 * std::max(1.0, std::fabs(v))) return buf;
  }
  std::snprintf(buf, sizeof(buf), "%g", v);
  return buf;
}

void PutText(cv::Mat& img, const std::string& text, cv::Point origin, double scale,
             const cv::Scalar& color, int thickness = 1) {
  cv::putText(img, text, origin, kFont, scale, color, thickness, cv::LINE_AA);
}

cv::Size TextSize(const std::string& text, double scale, int thickness = 1) {
  int baseline = 0;
  return cv::getTextSize(text, kFont, scale, thickness, &baseline);
}

void DashedLine(cv::Mat& img, cv::Point2d a, cv::Point2d b, const cv::Scalar& color, double dash,
                double gap) {
  const cv::Point2d d = b - a;
  const double length = std::hypot(d.x, d.y);
  if (length <= 0) return;
  const cv::Point2d u = d / length;
  for (double s = 0; s < length; s += dash + gap) {
    const double e = std::min(length, s + dash);
    const cv::Point2d p = a + u * s, q = a + u * e;
    cv::line(img, ToFixed(p.x, p.y), ToFixed(q.x, q.y), color, 1, cv::LINE_AA, kShift);
  }
}

}  // namespace

cv::Scalar CurveColor(size_t k) {
  // matplotlib tab10, RGB: people read these plots next to Python ones.
  static const cv::Scalar kColors[] = {
      {31, 119, 180}, {255, 127, 14},  {44, 160, 44},   {214, 39, 40},  {148, 103, 189},
      {140, 86, 75},  {227, 119, 194}, {127, 127, 127}, {188, 189, 34}, {23, 190, 207}};
  return kColors[k % 10];
}

namespace {

constexpr double kTickScale = 0.5, kLabelScale = 0.6, kTitleScale = 0.7, kLegendScale = 0.5;

// Where things go: the axes box (`area`) and, inset from it, the data
// rectangle that x in [0, x_max] and recall in [0, 1] map onto.
struct PlotFrame {
  int width = 0, height = 0;
  double x_max = 1.0;
  cv::Rect area, data;
  double Px(double x) const { return data.x + x / x_max * data.width; }
  double Py(double r) const { return data.y + (1.0 - r) * data.height; }
};

PlotFrame MakeFrame(const PlotOptions& options) {
  PlotFrame f;
  f.width = std::max(300, options.width);
  f.height = std::max(200, options.height);
  f.x_max = options.x_max;
  if (!(f.x_max > 0)) {
    f.x_max = 1.0;
    if (!options.thresholds.empty()) {
      f.x_max = *std::max_element(options.thresholds.begin(), options.thresholds.end());
    }
  }
  if (!(f.x_max > 0) || !std::isfinite(f.x_max)) f.x_max = 1.0;
  // Plot area margins: y tick labels + rotated y label on the left, x tick
  // labels + x label below, title above.
  const int left = 80, right = 25, top = options.title.empty() ? 25 : 50, bottom = 65;
  f.area = cv::Rect(left, top, f.width - left - right, f.height - top - bottom);
  // Data inset from the axes box, so curves at recall 0 or 1 or at error 0
  // are not hidden under the box lines.
  constexpr int kInset = 8;
  f.data = cv::Rect(f.area.x + kInset, f.area.y + kInset, f.area.width - 2 * kInset,
                    f.area.height - 2 * kInset);
  return f;
}

void DrawGridAndTicks(const PlotFrame& f, cv::Mat& img) {
  const cv::Rect& area = f.area;
  const double x_step = NiceStep(f.x_max, 10);
  std::vector<double> x_ticks;
  for (int i = 0; i * x_step <= f.x_max * (1 + 1e-9); ++i) x_ticks.push_back(i * x_step);
  std::vector<double> y_ticks;
  for (int i = 0; i <= 10; ++i) y_ticks.push_back(i / 10.0);
  for (double x : x_ticks) {
    cv::line(img, ToFixed(f.Px(x), area.y), ToFixed(f.Px(x), area.br().y), kGrid, 1, cv::LINE_AA,
             kShift);
    const std::string s = FormatTick(x);
    const cv::Size ts = TextSize(s, kTickScale);
    cv::line(img, ToFixed(f.Px(x), area.br().y), ToFixed(f.Px(x), area.br().y + 5), kBlack, 1,
             cv::LINE_AA, kShift);
    PutText(img, s,
            cv::Point(static_cast<int>(std::lround(f.Px(x) - ts.width / 2.0)),
                      area.br().y + 10 + ts.height),
            kTickScale, kDark);
  }
  for (double r : y_ticks) {
    cv::line(img, ToFixed(area.x, f.Py(r)), ToFixed(area.br().x, f.Py(r)), kGrid, 1, cv::LINE_AA,
             kShift);
    const std::string s = FormatTick(r);
    const cv::Size ts = TextSize(s, kTickScale);
    cv::line(img, ToFixed(area.x - 5, f.Py(r)), ToFixed(area.x, f.Py(r)), kBlack, 1, cv::LINE_AA,
             kShift);
    PutText(
        img, s,
        cv::Point(area.x - 9 - ts.width, static_cast<int>(std::lround(f.Py(r) + ts.height / 2.0))),
        kTickScale, kDark);
  }
}

// The curve's vertices in fixed point, clipped at x_max (x beyond it is cut
// there; inf stays flat), with runs on one vertical merged.
std::vector<cv::Point> CurvePoints(const std::vector<double>& errors, const PlotFrame& f) {
  std::vector<double> e;
  for (double v : errors) e.push_back(std::isnan(v) ? HUGE_VAL : std::max(0.0, v));
  std::sort(e.begin(), e.end());
  const size_t n = e.size();
  if (n == 0) return {};
  std::vector<cv::Point> pts = {ToFixed(f.Px(0), f.Py(0))};
  double prev_x = 0.0, prev_r = 0.0;
  bool clipped = false;
  for (size_t i = 0; i < n && !clipped; ++i) {
    const double r = static_cast<double>(i + 1) / n;
    if (e[i] > f.x_max) {
      // Cut the segment to the next point at x_max (inf: stays flat).
      const double r_cut = std::isfinite(e[i])
                               ? prev_r + (r - prev_r) * (f.x_max - prev_x) / (e[i] - prev_x)
                               : prev_r;
      pts.push_back(ToFixed(f.Px(f.x_max), f.Py(r_cut)));
      clipped = true;
      break;
    }
    pts.push_back(ToFixed(f.Px(e[i]), f.Py(r)));
    prev_x = e[i];
    prev_r = r;
  }
  if (!clipped) pts.push_back(ToFixed(f.Px(f.x_max), f.Py(prev_r)));
  // Tied errors give runs of points on one vertical; their joints would
  // show as notches in the anti-aliased line.
  std::vector<cv::Point> merged;
  for (const cv::Point& p : pts) {
    if (merged.size() >= 2 && merged[merged.size() - 2].x == p.x && merged.back().x == p.x) {
      merged.back() = p;
    } else {
      merged.push_back(p);
    }
  }
  return merged;
}

// Curves, clipped to the plot area. The returned mask records where they
// run, so the legend can avoid them.
cv::Mat DrawCurves(const std::vector<ErrorCurve>& curves, const PlotFrame& f, cv::Mat& img) {
  cv::Mat curve_mask(f.height, f.width, CV_8U, cv::Scalar(0));
  for (size_t c = 0; c < curves.size(); ++c) {
    const std::vector<cv::Point> pts = CurvePoints(curves[c].errors, f);
    if (pts.empty()) continue;
    cv::polylines(img, pts, false, CurveColor(c), 2, cv::LINE_AA, kShift);
    cv::polylines(curve_mask, pts, false, cv::Scalar(255), 3, cv::LINE_8, kShift);
  }
  return curve_mask;
}

void DrawLabels(const PlotOptions& options, const PlotFrame& f, cv::Mat& img) {
  const cv::Rect& area = f.area;
  {
    const cv::Size ts = TextSize(options.x_label, kLabelScale);
    PutText(img, options.x_label, cv::Point(area.x + (area.width - ts.width) / 2, f.height - 14),
            kLabelScale, kBlack);
  }
  if (!options.y_label.empty()) {
    const cv::Size ts = TextSize(options.y_label, kLabelScale);
    cv::Mat label(ts.height + 10, ts.width + 4, CV_8UC3, cv::Scalar(255, 255, 255));
    PutText(label, options.y_label, cv::Point(2, ts.height + 3), kLabelScale, kBlack);
    cv::Mat rotated;
    cv::rotate(label, rotated, cv::ROTATE_90_COUNTERCLOCKWISE);
    const int x = 12;
    const int y = std::max(0, area.y + (area.height - rotated.rows) / 2);
    if (y + rotated.rows <= f.height && x + rotated.cols <= f.width) {
      rotated.copyTo(img(cv::Rect(x, y, rotated.cols, rotated.rows)));
    }
  }
  if (!options.title.empty()) {
    const cv::Size ts = TextSize(options.title, kTitleScale);
    PutText(img, options.title, cv::Point((f.width - ts.width) / 2, 18 + ts.height), kTitleScale,
            kBlack);
  }
}

// The legend heading ("AUC@1/5/10px (%)") and one line per curve with its
// AUCs in percent.
std::vector<std::string> LegendLines(const std::vector<ErrorCurve>& curves,
                                     const PlotOptions& options, std::string* heading) {
  *heading = "AUC (%)";
  if (!options.thresholds.empty()) {
    *heading = "AUC@";
    for (size_t i = 0; i < options.thresholds.size(); ++i) {
      *heading += (i ? "/" : "") + FormatTick(options.thresholds[i]);
    }
    *heading += options.threshold_unit + " (%)";
  }
  std::vector<std::string> lines;
  for (const ErrorCurve& curve : curves) {
    std::string line = curve.label;
    if (!options.thresholds.empty()) {
      const std::vector<double> aucs = ErrorAuc(curve.errors, options.thresholds);
      line += ": ";
      for (size_t i = 0; i < aucs.size(); ++i) {
        char buf[32];
        std::snprintf(buf, sizeof(buf), "%s%.1f", i ? " / " : "", 100.0 * aucs[i]);
        line += buf;
      }
    }
    lines.push_back(line);
  }
  return lines;
}

// Right / left / centre columns, bottom / top / middle rows: the candidate
// the curves cross least (good methods run along the top, weak ones along
// the bottom); earlier candidates win ties, so ties go to the lower right.
cv::Rect LegendBox(const PlotFrame& f, int box_w, int box_h, const cv::Mat& curve_mask) {
  const cv::Rect& area = f.area;
  const int xr = area.br().x - box_w - 10, xl = area.x + 10, xc = area.x + (area.width - box_w) / 2;
  const int yb = area.br().y - box_h - 10, yt = area.y + 10,
            ym = area.y + (area.height - box_h) / 2;
  const std::vector<cv::Rect> candidates = {
      {xr, yb, box_w, box_h}, {xl, yt, box_w, box_h}, {xr, yt, box_w, box_h},
      {xl, yb, box_w, box_h}, {xr, ym, box_w, box_h}, {xl, ym, box_w, box_h},
      {xc, yb, box_w, box_h}, {xc, yt, box_w, box_h}, {xc, ym, box_w, box_h}};
  cv::Rect box = candidates[0];
  int best_overlap = -1;
  for (const cv::Rect& c : candidates) {
    const cv::Rect r = c & cv::Rect(0, 0, f.width, f.height);
    const int overlap = r.area() > 0 ? cv::countNonZero(curve_mask(r)) : 0;
    if (best_overlap < 0 || overlap < best_overlap) {
      best_overlap = overlap;
      box = c;
    }
  }
  return box;
}

// The legend inside the plot, translucent so the grid stays visible.
void DrawLegend(const std::vector<ErrorCurve>& curves, const PlotOptions& options,
                const PlotFrame& f, const cv::Mat& curve_mask, cv::Mat& img) {
  std::string heading;
  const std::vector<std::string> lines = LegendLines(curves, options, &heading);
  const int row = 22, swatch = 26, pad = 10;
  int text_w = TextSize(heading, kLegendScale).width - swatch - 6;
  for (const std::string& l : lines) text_w = std::max(text_w, TextSize(l, kLegendScale).width);
  const int box_w = pad + swatch + 6 + text_w + pad;
  const int box_h = pad + row * static_cast<int>(lines.size() + 1) + pad / 2;
  const cv::Rect box = LegendBox(f, box_w, box_h, curve_mask);
  cv::Mat roi = img(box & cv::Rect(0, 0, f.width, f.height));
  cv::Mat white(roi.size(), roi.type(), cv::Scalar(255, 255, 255));
  cv::addWeighted(roi, 0.15, white, 0.85, 0.0, roi);
  cv::rectangle(img, box, cv::Scalar(160, 160, 160), 1, cv::LINE_8);
  PutText(img, heading, cv::Point(box.x + pad, box.y + pad + 12), kLegendScale, kBlack);
  for (size_t i = 0; i < lines.size(); ++i) {
    const int y = box.y + pad + row * static_cast<int>(i + 1) + 12;
    cv::line(img, ToFixed(box.x + pad, y - 5), ToFixed(box.x + pad + swatch, y - 5), CurveColor(i),
             2, cv::LINE_AA, kShift);
    PutText(img, lines[i], cv::Point(box.x + pad + swatch + 6, y), kLegendScale, kBlack);
  }
}

}  // namespace

cv::Mat PlotCumulativeErrors(const std::vector<ErrorCurve>& curves, const PlotOptions& options) {
  const PlotFrame frame = MakeFrame(options);
  cv::Mat img(frame.height, frame.width, CV_8UC3, cv::Scalar(255, 255, 255));
  DrawGridAndTicks(frame, img);
  // Thresholds the AUCs are reported at.
  for (double t : options.thresholds) {
    if (t > 0 && t <= frame.x_max) {
      DashedLine(img, {frame.Px(t), static_cast<double>(frame.area.y)},
                 {frame.Px(t), static_cast<double>(frame.area.br().y)}, kThresholdLine, 6, 4);
    }
  }
  const cv::Mat curve_mask = DrawCurves(curves, frame, img);
  // Axes box on top of grid and curves.
  cv::rectangle(img, frame.area, kBlack, 1, cv::LINE_8);
  DrawLabels(options, frame, img);
  if (!curves.empty()) DrawLegend(curves, options, frame, curve_mask, img);
  return img;
}

std::string EncodePngRGB(const cv::Mat& rgb) {
  if (rgb.empty() || rgb.type() != CV_8UC3) ThrowError("EncodePngRGB expects an 8-bit RGB image");
  cv::Mat bgr;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  std::vector<uchar> buffer;
  if (!cv::imencode(".png", bgr, buffer)) ThrowError("PNG encoding failed");
  return std::string(buffer.begin(), buffer.end());
}

void WritePngRGB(const std::string& path, const cv::Mat& rgb) {
  WriteFileAtomic(path, EncodePngRGB(rgb));
}

}  // namespace citymatch
