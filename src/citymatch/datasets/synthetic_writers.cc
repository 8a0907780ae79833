// The procedural street as a textured city model (CityGML and CityJSON).
#include <algorithm>
#include <opencv2/core.hpp>

#include "citymatch/citygml/city_model.h"
#include "citymatch/core/file_util.h"
#include "citymatch/datasets/synthetic_internal.h"
#include "citymatch/geometry/polygon.h"
#include "citymatch/image/image.h"

namespace citymatch {
namespace synthetic_internal {

void WriteProceduralModel(const std::string& out_dir, const Eigen::Vector3d& offset,
                          const std::vector<ProceduralBuilding>& buildings) {
  constexpr int kGap = 2, kMaxAtlasWidth = 4096;
  std::vector<cv::Point> place(buildings.size());
  int x = 0, y = 0, row_h = 0, atlas_w = 0;
  for (size_t b = 0; b < buildings.size(); ++b) {
    const cv::Mat& t = *buildings[b].texture;
    if (x > 0 && x + t.cols > kMaxAtlasWidth) {
      x = 0;
      y += row_h + kGap;
      row_h = 0;
    }
    place[b] = cv::Point(x, y);
    x += t.cols + kGap;
    row_h = std::max(row_h, t.rows);
    atlas_w = std::max(atlas_w, x - kGap);
  }
  const int atlas_h = y + row_h;
  cv::Mat atlas = cv::Mat::zeros(atlas_h, atlas_w, CV_8UC3);
  for (size_t b = 0; b < buildings.size(); ++b) {
    buildings[b].texture->copyTo(atlas(cv::Rect(place[b], buildings[b].texture->size())));
  }
  const std::string model_dir = JoinPath(out_dir, "model");
  CreateDirectories(JoinPath(model_dir, "appearance"));
  const std::string atlas_uri = "appearance/atlas_0.jpg";
  WriteImageRGB(JoinPath(model_dir, atlas_uri), atlas);

  CityModel model;
  model.crs = "EPSG:25832";
  model.srs_name = "EPSG:25832";
  for (size_t b = 0; b < buildings.size(); ++b) {
    const ProceduralBuilding& pb = buildings[b];
    auto world = [&](const Eigen::Vector2d& p, double z) {
      return Eigen::Vector3d(offset.x() + p.x(), offset.y() + p.y(), offset.z() + z);
    };
    std::vector<std::pair<SurfaceType, std::vector<Eigen::Vector3d>>> rings;
    for (int k = 0; k < 4; ++k) {
      const Eigen::Vector2d& a = pb.footprint[k];
      const Eigen::Vector2d& c = pb.footprint[(k + 1) % 4];
      rings.push_back({SurfaceType::kWall,
                       {world(a, 0), world(c, 0), world(c, pb.height), world(a, pb.height)}});
    }
    std::vector<Eigen::Vector3d> roof, ground;
    for (int k = 0; k < 4; ++k) roof.push_back(world(pb.footprint[k], pb.height));
    for (int k = 3; k >= 0; --k) ground.push_back(world(pb.footprint[k], 0));
    rings.push_back({SurfaceType::kRoof, roof});
    rings.push_back({SurfaceType::kGround, ground});
    for (size_t j = 0; j < rings.size(); ++j) {
      Surface s;
      s.id = pb.id + "_g0_s" + std::to_string(j);
      s.surface_id = pb.id + "_" + SurfaceTypeName(rings[j].first) + std::to_string(j);
      s.building_id = pb.id;
      s.type = rings[j].first;
      s.lod = 2;
      s.rings.push_back(ClosedRing(rings[j].second));
      s.ring_ids.push_back(s.id + "_0");
      if (j == 0) {
        // Corners of the texture's continuous image area inside the atlas;
        // st rounded to float, which is what libcitygml keeps.
        const cv::Mat& t = *pb.texture;
        const double u0 = place[b].x, u1 = place[b].x + t.cols;
        const double v0 = place[b].y, v1 = place[b].y + t.rows;
        auto st = [&](double u, double v) {
          return Eigen::Vector2d(static_cast<float>(u / atlas_w),
                                 static_cast<float>(1.0 - v / atlas_h));
        };
        SurfaceTexture tex;
        tex.theme = "rgbTexture";
        tex.image_uri = atlas_uri;
        tex.st.push_back({st(u0, v1), st(u1, v1), st(u1, v0), st(u0, v0), st(u0, v1)});
        s.textures.push_back(tex);
      }
      model.surfaces.push_back(std::move(s));
    }
  }
  WriteCityGml(model, JoinPath(model_dir, "procedural.gml"));
  WriteCityJson(model, JoinPath(model_dir, "procedural.city.json"), 0.001, offset);
}

}  // namespace synthetic_internal
}  // namespace citymatch
