#include "citymatch/citygml/extract.h"

#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>
#include <set>
#include <sstream>

#include "citymatch/citygml/crs.h"
#include "citymatch/citygml/reader_util.h"
#include "citymatch/citygml/texture_coords_io.h"
#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/format.h"
#include "citymatch/core/log.h"
#include "citymatch/core/staged_dir.h"
#include "citymatch/geometry/polygon.h"
#include "citymatch/image/image.h"

namespace citymatch {
namespace {

// Crop edges: an st exactly on a pixel edge must not pull in the neighbour.
constexpr double kPixelEdgeTolerance = 1e-3;
constexpr double kMinArea = 1e-6;        // m^2: below this a ring is degenerate
constexpr double kPlanarityWarn = 0.05;  // m

std::string Sanitize(const std::string& s) {
  std::string o;
  for (char c : s) {
    const bool ok = std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_' || c == '.';
    o += ok ? c : '_';
  }
  if (o.empty()) o = "surface";
  return o;
}

bool TypeSelected(const std::string& selection, SurfaceType type) {
  return selection == "all" || selection == SurfaceTypeName(type);
}

struct TextureCache {
  std::map<std::string, std::shared_ptr<cv::Mat>> images;  // null: failed
  std::map<std::string, std::string> failures;
  std::shared_ptr<cv::Mat> Get(const std::string& path, std::string* why) {
    auto it = images.find(path);
    if (it == images.end()) {
      std::shared_ptr<cv::Mat> img;
      try {
        if (!FileExists(path)) ThrowError("texture file not found: " + path);
        img = std::make_shared<cv::Mat>(LoadImageRGB(path));
      } catch (const std::exception& e) {
        // A broken image costs its surfaces only (OpenCV may throw too).
        failures[path] = e.what();
      }
      it = images.emplace(path, img).first;
    }
    if (!it->second && why) *why = failures[path];
    return it->second;
  }
};

cv::Point ToFixed(const Eigen::Vector2d& p) {
  // fillPoly with 8 fractional bits; pixel centres sit at integer positions.
  return cv::Point(static_cast<int>(std::lround((p.x() - 0.5) * 256)),
                   static_cast<int>(std::lround((p.y() - 0.5) * 256)));
}

nlohmann::json FacadeJson(const ExtractedFacade& f) {
  return {{"name", f.name},
          {"id", f.id},
          {"surface_id", f.surface_id},
          {"building_id", f.building_id},
          {"type", f.type},
          {"theme", f.theme},
          {"model", f.model_file},
          {"crs", f.crs},
          {"texture", f.texture_path},
          {"texture_size", {f.texture_width, f.texture_height}},
          {"crop", {f.crop_x, f.crop_y, f.width, f.height}},
          {"normal", {f.normal.x(), f.normal.y(), f.normal.z()}},
          {"area_m2", f.area},
          {"texture_coverage", f.texture_coverage},
          {"crop_coverage", f.crop_coverage},
          {"blank_fraction", f.blank_fraction},
          {"residual_rms_m", f.residual_rms},
          {"residual_max_m", f.residual_max},
          {"planarity_m", f.planarity},
          {"vertices", f.face.xyz.size()}};
}

}  // namespace

double BlankFraction(const cv::Mat& rgb, const cv::Mat& mask) {
  const int total = cv::countNonZero(mask);
  if (total == 0) return 0.0;
  cv::Mat lo, hi;
  const cv::Mat k = cv::getStructuringElement(cv::MORPH_RECT, cv::Size(5, 5));
  cv::erode(rgb, lo, k, cv::Point(-1, -1), 1, cv::BORDER_REPLICATE);
  cv::dilate(rgb, hi, k, cv::Point(-1, -1), 1, cv::BORDER_REPLICATE);
  cv::Mat range = hi - lo;
  std::vector<cv::Mat> ch;
  cv::split(range, ch);
  cv::Mat max_range = cv::max(cv::max(ch[0], ch[1]), ch[2]);
  cv::Mat uniform = (max_range <= 2) & mask;
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(uniform, labels, stats, centroids, 8, CV_32S);
  const int min_region = std::max(64, static_cast<int>(std::ceil(0.01 * total)));
  std::vector<uint8_t> large(n, 0);
  for (int i = 1; i < n; ++i) large[i] = stats.at<int>(i, cv::CC_STAT_AREA) >= min_region;
  int blank = 0;
  for (int y = 0; y < rgb.rows; ++y) {
    const cv::Vec3b* p = rgb.ptr<cv::Vec3b>(y);
    const uint8_t* m = mask.ptr<uint8_t>(y);
    const int* l = labels.ptr<int>(y);
    for (int x = 0; x < rgb.cols; ++x) {
      if (!m[x]) continue;
      const cv::Vec3b c = p[x];
      const bool black = c[0] == 0 && c[1] == 0 && c[2] == 0;
      const bool white = c[0] == 255 && c[1] == 255 && c[2] == 255;
      if (black || white || large[l[x]]) ++blank;
    }
  }
  return static_cast<double>(blank) / total;
}

namespace {

// The extraction of one set of models: each (surface, theme) candidate
// passes the checks in order, the first failing one naming the skip reason.
class FacadeExtractor {
 public:
  // `staging`: where the files go until the commit (null: nothing written).
  FacadeExtractor(const ExtractOptions& options, const StagedDir* staging)
      : options_(options), staging_(staging) {}
  void AddSurface(const CityModel& model, const Surface& s);
  // texture_coords.json and facades.json, unless write_images is off.
  void WriteIndex() const;
  ExtractReport& report() { return report_; }

 private:
  void AddTexture(const CityModel& model, const Surface& s, const SurfaceTexture& tex);
  void Skip(const std::string& reason, const std::string& message);
  void Warn(const std::string& message);
  // Texture coordinates: one per exterior-ring vertex, all within [0, 1].
  bool CheckSt(const std::string& where, const Surface& s, const SurfaceTexture& tex);
  // The facade's ring, area, normal and st area; false (skipped) for a
  // degenerate ring or st, or an area below min_area.
  bool DescribeGeometry(const std::string& where, const Surface& s, const SurfaceTexture& tex,
                        ExtractedFacade* f, double* st_area);
  // The crop of the texture's bounding box of st; false (skipped) for a
  // missing texture or a crop below min_texture_px.
  bool Crop(const std::string& where, const SurfaceTexture& tex, ExtractedFacade* f, cv::Mat* crop);
  // Polygon mask, coverages and blank fraction; false (skipped) when blank.
  bool MaskAndMeasure(const std::string& where, const Surface& s, const SurfaceTexture& tex,
                      const cv::Mat& crop, double st_area, ExtractedFacade* f);
  // Residuals of the affine st->xyz fit; false (skipped) without one.
  bool FitResiduals(const std::string& where, ExtractedFacade* f);
  void Keep(const Surface& s, const SurfaceTexture& tex, const cv::Mat& crop, ExtractedFacade f);

  const ExtractOptions& options_;
  const StagedDir* staging_;
  ExtractReport report_;
  TextureCache cache_;
  std::set<std::string> used_names_;
  std::map<std::string, TexturedFace> coords_;
};

void FacadeExtractor::Skip(const std::string& reason, const std::string& message) {
  ++report_.skipped[reason];
  if (!message.empty()) Warn(message);
}

void FacadeExtractor::Warn(const std::string& message) {
  report_.warnings.push_back(message);
  LogWarning(message);
}

void FacadeExtractor::AddSurface(const CityModel& model, const Surface& s) {
  ++report_.surfaces;
  ++report_.surfaces_by_type[SurfaceTypeName(s.type)];
  if (!TypeSelected(options_.surfaces, s.type)) {
    ++report_.skipped["type"];
    return;
  }
  if (s.textures.empty()) {
    ++report_.skipped["untextured"];
    return;
  }
  for (const SurfaceTexture& tex : s.textures) {
    if (!options_.theme.empty() && tex.theme != options_.theme) {
      ++report_.skipped["theme"];
      continue;
    }
    ++report_.textured;
    AddTexture(model, s, tex);
  }
}

void FacadeExtractor::AddTexture(const CityModel& model, const Surface& s,
                                 const SurfaceTexture& tex) {
  const std::string where = model.file + ": surface '" + s.id + "' (theme '" + tex.theme + "'): ";
  if (!options_.allow_outside_textures && !PathInsideFolder(DirName(model.file), tex.image_path)) {
    Skip("outside_texture", where + "texture '" + tex.image_uri + "' (" + tex.image_path +
                                ") lies outside the model's folder; not read (use "
                                "--allow-outside-textures to read it)");
    return;
  }
  if (!CheckSt(where, s, tex)) return;
  ExtractedFacade f;
  f.id = s.id;
  f.surface_id = s.surface_id;
  f.building_id = s.building_id;
  f.type = SurfaceTypeName(s.type);
  f.theme = tex.theme;
  f.model_file = model.file;
  f.crs = model.crs;
  f.texture_path = tex.image_path;
  double st_area = 0;
  if (!DescribeGeometry(where, s, tex, &f, &st_area)) return;
  cv::Mat crop;
  if (!Crop(where, tex, &f, &crop)) return;
  if (!MaskAndMeasure(where, s, tex, crop, st_area, &f)) return;
  if (!FitResiduals(where, &f)) return;
  Keep(s, tex, crop, std::move(f));
}

bool FacadeExtractor::CheckSt(const std::string& where, const Surface& s,
                              const SurfaceTexture& tex) {
  const std::vector<Eigen::Vector3d>& ring = s.rings[0];
  if (tex.st.empty() || tex.st[0].size() != ring.size()) {
    Skip("bad_st_count", where + std::to_string(tex.st.empty() ? 0 : tex.st[0].size()) +
                             " texture coordinates for " + std::to_string(ring.size()) +
                             " ring vertices");
    return false;
  }
  // The rule shared with the texture_coords.json reader (texture_mapping.h).
  double outside = 0.0;
  for (const auto& r : tex.st) outside = std::max(outside, StOutsideUnitSquare(r));
  if (outside > kStSlack) {
    Skip("st_out_of_range", where + "texture coordinates outside [0, 1] by up to " +
                                FormatShort(outside) + " (wrapping textures are not cropped)");
    return false;
  }
  if (outside > kStRounding) {
    Warn(where + "texture coordinates outside [0, 1] by up to " + FormatShort(outside) +
         "; kept (the crop is clamped to the texture)");
  }
  return true;
}

bool FacadeExtractor::DescribeGeometry(const std::string& where, const Surface& s,
                                       const SurfaceTexture& tex, ExtractedFacade* f,
                                       double* st_area) {
  const std::vector<Eigen::Vector3d>& ring = s.rings[0];
  f->face.xyz = ClosedRing(ring);
  f->face.st = tex.st[0];
  if (!IsClosedRing(ring)) f->face.st.push_back(f->face.st.front());
  f->area = RingArea(f->face.xyz);
  for (size_t r = 1; r < s.rings.size(); ++r) f->area -= RingArea(ClosedRing(s.rings[r]));
  f->normal = RingNormal(f->face.xyz);
  if (!(f->area > kMinArea) || f->normal.norm() == 0) {
    Skip("zero_area", where + "zero-area ring (" + FormatShort(f->area) + " m^2)");
    return false;
  }
  *st_area = std::abs(SignedArea2dAboutOrigin(f->face.st));
  for (size_t r = 1; r < tex.st.size(); ++r) {
    if (tex.st[r].size() == s.rings[r].size()) {
      *st_area -= std::abs(SignedArea2dAboutOrigin(tex.st[r]));
    }
  }
  if (!(*st_area > 1e-12)) {
    Skip("degenerate_st", where + "texture coordinates span no area");
    return false;
  }
  f->planarity = MaxPlaneDeviation(f->face.xyz, f->normal);
  if (f->planarity > kPlanarityWarn) {
    Warn(where + "non-planar ring (" + FormatShort(f->planarity) + " m off its plane)");
  }
  if (RingSelfIntersects(f->face.xyz, f->normal)) Warn(where + "self-intersecting ring");
  if (f->area < options_.min_area) {
    ++report_.skipped["small_area"];
    return false;
  }
  return true;
}

bool FacadeExtractor::Crop(const std::string& where, const SurfaceTexture& tex, ExtractedFacade* f,
                           cv::Mat* crop) {
  std::string why;
  std::shared_ptr<cv::Mat> image = cache_.Get(tex.image_path, &why);
  if (!image) {
    Skip("missing_texture", where + why);
    return false;
  }
  const int W = image->cols, H = image->rows;
  f->texture_width = W;
  f->texture_height = H;
  double u0 = INFINITY, u1 = -INFINITY, v0 = INFINITY, v1 = -INFINITY;
  for (const Eigen::Vector2d& p : f->face.st) {
    u0 = std::min(u0, p.x() * W);
    u1 = std::max(u1, p.x() * W);
    v0 = std::min(v0, (1 - p.y()) * H);
    v1 = std::max(v1, (1 - p.y()) * H);
  }
  const int x0 = std::clamp(static_cast<int>(std::floor(u0 + kPixelEdgeTolerance)), 0, W - 1);
  const int y0 = std::clamp(static_cast<int>(std::floor(v0 + kPixelEdgeTolerance)), 0, H - 1);
  const int x1 = std::clamp(static_cast<int>(std::ceil(u1 - kPixelEdgeTolerance)), x0 + 1, W);
  const int y1 = std::clamp(static_cast<int>(std::ceil(v1 - kPixelEdgeTolerance)), y0 + 1, H);
  f->crop_x = x0;
  f->crop_y = y0;
  f->width = x1 - x0;
  f->height = y1 - y0;
  if (f->width < options_.min_texture_px || f->height < options_.min_texture_px) {
    ++report_.skipped["small_texture"];
    return false;
  }
  *crop = (*image)(cv::Rect(x0, y0, f->width, f->height));
  return true;
}

bool FacadeExtractor::MaskAndMeasure(const std::string& where, const Surface& s,
                                     const SurfaceTexture& tex, const cv::Mat& crop, double st_area,
                                     ExtractedFacade* f) {
  const int W = f->texture_width, H = f->texture_height, x0 = f->crop_x, y0 = f->crop_y;
  // st of the crop: the same continuous image position, shifted and
  // rescaled, so every world point keeps its texture content.
  auto crop_st = [&](const Eigen::Vector2d& p) {
    const double u = p.x() * W - x0, v = (1 - p.y()) * H - y0;
    return Eigen::Vector2d(u / f->width, 1 - v / f->height);
  };
  auto crop_px = [&](const Eigen::Vector2d& p) {
    return Eigen::Vector2d(p.x() * W - x0, (1 - p.y()) * H - y0);
  };
  for (Eigen::Vector2d& p : f->face.st) p = crop_st(p);
  cv::Mat mask = cv::Mat::zeros(f->height, f->width, CV_8U);
  std::vector<cv::Point> poly;
  for (const Eigen::Vector2d& p : tex.st[0]) poly.push_back(ToFixed(crop_px(p)));
  cv::fillPoly(mask, std::vector<std::vector<cv::Point>>{poly}, 255, cv::LINE_8, 8);
  for (size_t r = 1; r < tex.st.size(); ++r) {
    if (tex.st[r].size() != s.rings[r].size() || tex.st[r].size() < 3) {
      Warn(where + "interior ring " + std::to_string(r) +
           " has no matching texture coordinates; not masked");
      continue;
    }
    std::vector<cv::Point> hole;
    for (const Eigen::Vector2d& p : tex.st[r]) hole.push_back(ToFixed(crop_px(p)));
    cv::fillPoly(mask, std::vector<std::vector<cv::Point>>{hole}, 0, cv::LINE_8, 8);
  }
  f->crop_coverage = static_cast<double>(cv::countNonZero(mask)) / (f->width * f->height);
  f->texture_coverage = st_area;
  f->blank_fraction = BlankFraction(crop, mask);
  if (f->blank_fraction > options_.max_blank) {
    ++report_.skipped["blank"];
    return false;
  }
  return true;
}

bool FacadeExtractor::FitResiduals(const std::string& where, ExtractedFacade* f) {
  // Residuals from a local origin: the fit then runs on small numbers.
  TexturedFace local = f->face;
  for (Eigen::Vector3d& x : local.xyz) x -= f->face.xyz[0];
  try {
    const TextureMapping fit = TextureMapping::AffineFit(local);
    f->residual_rms = fit.residual_rms();
    f->residual_max = fit.residual_max();
  } catch (const Error& e) {
    Skip("degenerate_st", where + e.what());
    return false;
  }
  try {
    TextureMapping::Seed(local);
  } catch (const Error& e) {
    Warn(where + "the seed texture mapping has no basis (" + e.what() + ")");
  }
  return true;
}

void FacadeExtractor::Keep(const Surface& s, const SurfaceTexture& tex, const cv::Mat& crop,
                           ExtractedFacade f) {
  std::string base = Sanitize(s.id) + (tex.theme.empty() ? "" : "_" + Sanitize(tex.theme));
  std::string name = base + ".png";
  for (int k = 2; used_names_.count(name); ++k) name = base + "_" + std::to_string(k) + ".png";
  used_names_.insert(name);
  f.name = name;
  f.face.name = name;
  if (staging_ != nullptr) WriteImageRGB(JoinPath(staging_->path(), name), crop.clone());
  coords_[name] = f.face;
  report_.facades.push_back(std::move(f));
  ++report_.kept;
}

void FacadeExtractor::WriteIndex() const {
  if (staging_ == nullptr) return;
  WriteFileAtomic(JoinPath(staging_->path(), "texture_coords.json"), FormatTextureCoords(coords_));
  nlohmann::json arr = nlohmann::json::array();
  for (const ExtractedFacade& f : report_.facades) arr.push_back(FacadeJson(f));
  WriteFileAtomic(JoinPath(staging_->path(), "facades.json"), arr.dump(1) + "\n");
}

}  // namespace

ExtractReport ExtractFacades(const std::vector<CityModel>& models, const ExtractOptions& options) {
  const auto t0 = std::chrono::steady_clock::now();
  std::unique_ptr<StagedDir> staging;
  if (options.write_images) staging = std::make_unique<StagedDir>(options.out_dir);
  FacadeExtractor extractor(options, staging.get());
  for (const CityModel& model : models) {
    for (const Surface& s : model.surfaces) extractor.AddSurface(model, s);
  }
  extractor.WriteIndex();
  // The index files last: until they are in place, readers see the old set.
  if (staging) staging->Commit({"facades.json", "texture_coords.json"});
  ExtractReport report = std::move(extractor.report());
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return report;
}

ExtractReport RunCitygmlExtract(const ExtractOptions& options) {
  const auto t0 = std::chrono::steady_clock::now();
  if (options.out_dir.empty() && options.write_images) {
    ThrowError("citygml extract: no output folder (--out)");
  }
  static const std::set<std::string> kSurfaces = {"wall", "roof", "ground", "other", "all"};
  if (!kSurfaces.count(options.surfaces)) {
    ThrowError("citygml extract: --surfaces must be wall, roof, ground, other or all, not '" +
               options.surfaces + "'");
  }
  if (!(options.max_blank >= 0 && options.max_blank <= 1)) {
    ThrowError("citygml extract: --max-blank must lie in [0, 1]");
  }
  if (!options.target_crs.empty() && !IsKnownCrs(NormalizeCrsName(options.target_crs))) {
    ThrowError("citygml extract: unknown target CRS '" + options.target_crs + "'");
  }
  if (options.models.empty()) ThrowError("citygml extract: no model files given");
  std::vector<CityModel> models;
  std::vector<std::string> errors, warnings;
  for (const std::string& path : options.models) {
    try {
      CityModel m = ReadCityModel(path);
      TransformModel(&m, options.target_crs, options.height_offset);
      warnings.insert(warnings.end(), m.warnings.begin(), m.warnings.end());
      models.push_back(std::move(m));
    } catch (const Error& e) {
      // An error, not a warning: the report prints it and the run fails.
      errors.push_back(e.what());
    }
  }
  // All or nothing: with a failed file the others are still checked and
  // reported, but the output folder is left as it was.
  ExtractOptions run = options;
  if (!errors.empty()) run.write_images = false;
  ExtractReport report = ExtractFacades(models, run);
  report.output_unchanged = options.write_images && !errors.empty();
  report.models_read = static_cast<int>(models.size());
  report.errors = errors;
  report.warnings.insert(report.warnings.begin(), warnings.begin(), warnings.end());
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return report;
}

std::string ExtractReport::Format() const {
  std::ostringstream o;
  o << "citygml extract: " << models_read << " model(s) read";
  if (!errors.empty()) o << ", " << errors.size() << " failed";
  o << "; " << surfaces << " surfaces (";
  bool first = true;
  for (const auto& [t, n] : surfaces_by_type) {
    o << (first ? "" : ", ") << t << " " << n;
    first = false;
  }
  o << "); " << textured << " textured candidates; " << kept << " facades kept\n";
  if (!skipped.empty()) {
    o << "skipped:";
    for (const auto& [reason, n] : skipped) o << " " << reason << "=" << n;
    o << "\n";
  }
  if (!facades.empty()) {
    double rms_max = 0, rms_sum = 0, max_max = 0;
    for (const ExtractedFacade& f : facades) {
      rms_max = std::max(rms_max, f.residual_rms);
      max_max = std::max(max_max, f.residual_max);
      rms_sum += f.residual_rms;
    }
    char buf[200];
    std::snprintf(
        buf, sizeof(buf),
        "affine st->xyz residual: mean RMS %.4f m, worst RMS %.4f m, worst vertex %.4f m\n",
        rms_sum / facades.size(), rms_max, max_max);
    o << buf;
  }
  for (const std::string& e : errors) o << "error: " << e << "\n";
  if (output_unchanged) o << "nothing written: the output folder is left unchanged\n";
  // The warnings themselves went to the log as they arose.
  if (!warnings.empty()) o << warnings.size() << " warning(s), see above\n";
  char buf[64];
  std::snprintf(buf, sizeof(buf), "time: %.2f s\n", seconds);
  o << buf;
  return o.str();
}

}  // namespace citymatch
