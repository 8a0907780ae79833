#pragma once

#include <Eigen/Core>
#include <map>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "citymatch/citygml/city_model.h"
#include "citymatch/citygml/texture_mapping.h"

namespace citymatch {

// `citymatch citygml extract MODEL... --out DIR ...`: one facade image per
// kept textured surface (and theme), cropped from its texture (atlas) to the
// bounding box of the polygon's st, plus DIR/texture_coords.json (the seed
// format, st recomputed for the crop) and DIR/facades.json (everything else).
struct ExtractOptions {
  std::vector<std::string> models;
  std::string out_dir;
  std::string theme;              // empty: every theme
  std::string surfaces = "wall";  // wall | roof | ground | other | all
  int min_texture_px = 0;         // minimum crop width and height (px)
  double min_area = 0.0;          // m^2
  double max_blank = 1.0;         // maximum blank fraction, [0, 1]
  std::string target_crs;         // e.g. "EPSG:6677"; empty: keep the model's CRS
  double height_offset = 0.0;     // m, added to every height
  bool write_images = true;       // off: report only (tests, dry runs)
  // Texture paths are confined to the model file's folder (after resolving
  // "..", absolute paths and symlinks): a surface whose texture lies
  // outside is skipped ("outside_texture") with a warning, since a model
  // from elsewhere could otherwise copy any readable image into the output.
  bool allow_outside_textures = false;
};

struct ExtractedFacade {
  std::string name;  // image file basename in out_dir, key in texture_coords.json
  std::string id;
  std::string surface_id;
  std::string building_id;
  std::string type;
  std::string theme;
  std::string model_file;
  std::string crs;
  std::string texture_path;  // source texture (atlas)
  int texture_width = 0, texture_height = 0;
  int crop_x = 0, crop_y = 0, width = 0, height = 0;  // crop in the texture (px)
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();
  double area = 0.0;              // m^2 (exterior minus interior rings)
  double texture_coverage = 0.0;  // polygon st area / whole texture
  double crop_coverage = 0.0;     // polygon pixels / crop pixels
  double blank_fraction = 0.0;    // blank pixels / polygon pixels
  double residual_rms = 0.0;      // affine st->xyz fit at the ring vertices (m)
  double residual_max = 0.0;
  double planarity = 0.0;  // max vertex distance from the best-fit plane (m)
  TexturedFace face;       // exterior ring, closed, st in crop coordinates
};

struct ExtractReport {
  int models_read = 0;
  int surfaces = 0;  // polygons read
  int textured = 0;  // (surface, theme) candidates with a texture
  int kept = 0;
  std::map<std::string, int> surfaces_by_type;
  std::map<std::string, int> skipped;  // reason -> count
  std::vector<std::string> errors;     // whole files that failed (then nothing is written)
  std::vector<std::string> warnings;   // per object, naming file and id
  std::vector<ExtractedFacade> facades;
  double seconds = 0.0;
  bool output_unchanged = false;  // a file failed, so nothing was written
  std::string Format() const;     // printable summary
  bool ok() const { return errors.empty(); }
};

// Blank pixels (the paper's "absent optical information") of an 8-bit RGB
// image inside `mask` (255 = polygon): pure black (all channels 0), pure
// white (all 255), and pixels of large uniform regions: a pixel whose 5x5
// neighbourhood varies by at most 2 grey levels in every channel, in a
// connected region of such pixels covering at least 64 px and 1% of the
// polygon. Real photographs have sensor noise and JPEG ringing, so
// exactly uniform patches of that size are fill colour, not facade.
// Returns blank pixels / mask pixels (0 when the mask is empty).
double BlankFraction(const cv::Mat& rgb, const cv::Mat& mask);

// Extracts from models already read (and transformed). Writes into
// options.out_dir unless write_images is off, all or nothing: the files are
// written to a staging folder beside it and moved in only when every one
// was written, so a failure (an Error thrown) leaves the folder unchanged.
ExtractReport ExtractFacades(const std::vector<CityModel>& models, const ExtractOptions& options);

// Reads every options.models file (a failing file becomes a report error,
// the others go on), transforms to options.target_crs, extracts, writes.
// When a file failed nothing is written (the report still lists what the
// others would give), so a failed run never replaces a previous output.
// Throws Error only for unusable options (no output folder, bad --surfaces,
// unknown target CRS).
ExtractReport RunCitygmlExtract(const ExtractOptions& options);

}  // namespace citymatch
