#pragma once

// Pictures of a localization against the rendered model.

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "citymatch/geometry/camera.h"
#include "citymatch/geometry/rigid3d.h"
#include "citymatch/rendering/renderer.h"

namespace citymatch {

// Draws the outline of every face of `model` seen from `cam_from_world`
// over `rgb` (clipped at the near plane, so nothing behind the camera is
// drawn mirrored; with distortion the edges are sampled and bent).
void DrawModelEdges(const RenderModel& model, const Camera& camera, const Rigid3d& cam_from_world,
                    const cv::Scalar& color, int thickness, cv::Mat* rgb);

struct Panel {
  cv::Mat rgb;  // empty: a grey panel saying `title`
  std::string title;
};

// Panels of equal size in a grid of `columns`, each scaled so the grid is
// at most `max_width` pixels wide, with its title drawn in the corner.
cv::Mat PanelGrid(const std::vector<Panel>& panels, int columns, int max_width);

}  // namespace citymatch
