#include "citymatch/viz/render_overlay.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>


namespace citymatch {

void DrawModelEdges(const RenderModel& model, const Camera& camera, const Rigid3d& cam_from_world,
                    const cv::Scalar& color, int thickness, cv::Mat* rgb) {
  constexpr int kSteps = 16;  // samples per edge, so distortion bends it
  for (size_t f = 0; f < model.faces().size(); ++f) {
    const std::vector<Eigen::Vector3d> cam =
        FaceInCamera(model, static_cast<int>(f), cam_from_world, RenderOptions().near_plane_m);
    if (cam.size() < 3) continue;
    std::vector<cv::Point> pts;
    for (size_t i = 0; i < cam.size(); ++i) {
      const Eigen::Vector3d& a = cam[i];
      const Eigen::Vector3d& b = cam[(i + 1) % cam.size()];
      const int steps = camera.HasDistortion() ? kSteps : 1;
      for (int k = 0; k < steps; ++k) {
        const Eigen::Vector3d x = a + (b - a) * (static_cast<double>(k) / steps);
        const Eigen::Vector2d p = camera.Project(x);
        // Far outside the image the polyline would overflow int pixels.
        const double lim = 1e5;
        pts.emplace_back(static_cast<int>(std::lround(std::clamp(p.x(), -lim, lim) * 16)),
                         static_cast<int>(std::lround(std::clamp(p.y(), -lim, lim) * 16)));
      }
    }
    const cv::Point* ptr = pts.data();
    const int n = static_cast<int>(pts.size());
    cv::polylines(*rgb, &ptr, &n, 1, true, color, thickness, cv::LINE_AA, 4);
  }
}

cv::Mat PanelGrid(const std::vector<Panel>& panels, int columns, int max_width) {
  int w = 1, h = 1;
  for (const Panel& p : panels) {
    if (p.rgb.empty()) continue;
    w = std::max(w, p.rgb.cols);
    h = std::max(h, p.rgb.rows);
  }
  columns = std::max(1, columns);
  const int rows = static_cast<int>((panels.size() + columns - 1) / columns);
  const double s = std::min(1.0, static_cast<double>(max_width) / (columns * w));
  const int pw = std::max(1, static_cast<int>(w * s)), ph = std::max(1, static_cast<int>(h * s));
  cv::Mat grid(rows * ph, columns * pw, CV_8UC3, cv::Scalar(40, 40, 40));
  for (size_t i = 0; i < panels.size(); ++i) {
    const cv::Rect roi(static_cast<int>(i % columns) * pw, static_cast<int>(i / columns) * ph, pw,
                       ph);
    cv::Mat cell = grid(roi);
    if (!panels[i].rgb.empty()) cv::resize(panels[i].rgb, cell, cell.size(), 0, 0, cv::INTER_AREA);
    const double fs = std::max(0.5, pw / 900.0);
    cv::putText(cell, panels[i].title, cv::Point(10, static_cast<int>(30 * fs)),
                cv::FONT_HERSHEY_SIMPLEX, fs, cv::Scalar(0, 0, 0), 4, cv::LINE_AA);
    cv::putText(cell, panels[i].title, cv::Point(10, static_cast<int>(30 * fs)),
                cv::FONT_HERSHEY_SIMPLEX, fs, cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
  }
  return grid;
}

}  // namespace citymatch
