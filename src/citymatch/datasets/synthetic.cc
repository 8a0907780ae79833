#include "citymatch/datasets/synthetic.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <set>

#include "citymatch/citygml/texture_coords_io.h"
#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/log.h"
#include "citymatch/core/progress.h"
#include "citymatch/core/staged_dir.h"
#include "citymatch/datasets/synthetic_internal.h"
#include "citymatch/datasets/tum_facade.h"
#include "citymatch/geometry/polygon.h"
#include "citymatch/image/image.h"

namespace citymatch {
namespace {

using synthetic_internal::FacadePlane;
using synthetic_internal::ImageArea;
using synthetic_internal::kClosingTolerance;
using synthetic_internal::MixSeed;
using synthetic_internal::ProjectFace;
using synthetic_internal::RenderResult;
using synthetic_internal::RenderView;
using synthetic_internal::SceneFace;
using synthetic_internal::SeedPlane;
using synthetic_internal::ViewGeometry;

// ---------------------------------------------------------------------------
// Seed-layout helpers.

std::string Extension(const std::string& path) {
  const size_t slash = path.find_last_of('/');
  const size_t dot = path.find_last_of('.');
  if (dot == std::string::npos || (slash != std::string::npos && dot < slash)) return "";
  return path.substr(dot);
}

std::string ReplaceExtension(const std::string& path, const std::string& ext) {
  const std::string old = Extension(path);
  return path.substr(0, path.size() - old.size()) + ext;
}

// ---------------------------------------------------------------------------
// Image size of a seed camera from K. The principal points of the seed's
// cameras are not at the image centres, so the two known cameras are listed;
// others get twice the principal point.

cv::Size InferImageSize(const Eigen::Matrix3d& k) {
  struct Known {
    double cx, cy;
    int w, h;
  };
  static const Known kKnown[] = {{1228.631, 1041.748, 2464, 2056},   // car (3D Mapping)
                                 {2649.879, 1951.823, 5280, 3956}};  // UAV (DJI)
  for (const Known& c : kKnown) {
    if (std::abs(k(0, 2) - c.cx) < 2 && std::abs(k(1, 2) - c.cy) < 2) return {c.w, c.h};
  }
  return {2 * static_cast<int>(std::lround(k(0, 2) + 0.5)),
          2 * static_cast<int>(std::lround(k(1, 2) + 0.5))};
}

// Halves image and K until the long side fits; K keeps the pixel-centre
// convention: c' = (c + 0.5) f - 0.5.
void FitImageSize(int max_long_side, Eigen::Matrix3d* k, cv::Size* size) {
  double f = 1.0;
  while (max_long_side > 0 && std::max(size->width, size->height) * f > max_long_side) f *= 0.5;
  if (f == 1.0) return;
  Eigen::Matrix3d s = *k;
  s(0, 0) *= f;
  s(0, 1) *= f;
  s(1, 1) *= f;
  s(0, 2) = (s(0, 2) + 0.5) * f - 0.5;
  s(1, 2) = (s(1, 2) + 0.5) * f - 0.5;
  *k = s;
  *size = cv::Size(static_cast<int>(std::lround(size->width * f)),
                   static_cast<int>(std::lround(size->height * f)));
}

std::string ResolvePath(const std::string& root, const std::string& path) {
  return IsAbsolutePath(path) ? path : JoinPath(root, path);
}

bool SamePose(const TumPair& a, const TumPair& b) {
  return a.K == b.K && a.cam_from_world.rotation == b.cam_from_world.rotation &&
         a.cam_from_world.translation == b.cam_from_world.translation;
}

// Renders the lines of one pairs file. A camera image that several lines
// share (same path and pose) is rendered once with all of their facades, so
// facades occlude each other as in a real image and every line's GT stays
// exact.
class PairsSynthesizer {
 public:
  explicit PairsSynthesizer(const SynthFromPairsOptions& options);
  SynthReport Run();

 private:
  struct Rendered {
    std::string out_path;  // relative to out_dir
    Eigen::Matrix3d K;     // scaled with the image
    cv::Mat image;
    long pixels = 0;
    bool written = false;
  };
  struct FaceResult {
    std::shared_ptr<Rendered> render;
    long visible = 0;
    bool in_front = false;
  };

  const cv::Mat& TextureFor(const TumPair& p);
  const TexturedFace& EntryFor(const TumPair& p) const;
  ViewGeometry ViewFor(const TumPair& pair) const;
  // The facades of every line from i on that shares line i's image and has
  // no result yet; *lines gets their line indices.
  std::vector<SceneFace> FacesOfImage(size_t i, std::vector<size_t>* lines);
  std::string OutPathFor(const TumPair& pair);
  // Renders line i's image and records the result of each line it shows.
  void RenderImageOf(size_t i);
  // Handles line i: skips it with a message or writes its outputs.
  void AddPair(size_t i);
  void WriteOutput(const TumPair& pair, const TexturedFace& face, Rendered* r);
  bool NeededAfter(size_t i, const Rendered* r) const;

  const SynthFromPairsOptions& options_;
  const std::string& pairs_file_;
  const std::string root_;
  const std::string coords_file_;
  // Where the output goes until it is complete: a staging folder inside
  // out_dir, moved into place by Run() only when every pair is written, so
  // a run that fails half-way leaves an earlier dataset as it was.
  std::string write_dir_;
  std::vector<TumPair> pairs_;
  std::map<std::string, TexturedFace> coords_;
  nlohmann::json raw_coords_;
  std::map<std::string, cv::Mat> textures_;  // by resolved path
  std::map<size_t, FaceResult> result_for_pair_;
  std::set<std::string> used_out_paths_;
  SynthReport report_;
  std::vector<TumPair> out_pairs_;
  nlohmann::json out_coords_ = nlohmann::json::object();
  std::set<std::string> copied_textures_;
};

PairsSynthesizer::PairsSynthesizer(const SynthFromPairsOptions& options)
    : options_(options),
      pairs_file_(options.pairs_file),
      root_(DirName(options.pairs_file)),
      coords_file_(JoinPath(root_, "texture_coords.json")) {
  // The seed stores R to 6 decimals, so it is a rotation only to ~1e-6; a
  // renderer that used it as is would bake that defect into the "exact" GT
  // (0.05 deg of arccos noise in every rotation error). Project R onto
  // SO(3) and keep the camera centre the seed line implies.
  pairs_ = ReadTumPairs(pairs_file_);
  for (TumPair& p : pairs_) p.cam_from_world = NearestRotationKeepingCenter(p.cam_from_world);
  if (!FileExists(coords_file_)) {
    ThrowError(coords_file_ + ": texture_coords.json not found (expected beside " + pairs_file_ +
               ")");
  }
  coords_ = ReadTextureCoords(coords_file_);
  raw_coords_ = ReadRawTextureCoords(coords_file_);
}

const cv::Mat& PairsSynthesizer::TextureFor(const TumPair& p) {
  const std::string path = ResolvePath(root_, p.facade_path);
  auto it = textures_.find(path);
  if (it == textures_.end()) it = textures_.emplace(path, LoadImageRGB(path)).first;
  return it->second;
}

const TexturedFace& PairsSynthesizer::EntryFor(const TumPair& p) const {
  auto it = coords_.find(BaseName(p.facade_path));
  if (it == coords_.end()) {
    ThrowInputError(pairs_file_, p.line,
                    "facade '" + p.facade_path + "' has no entry in " + coords_file_);
  }
  return it->second;
}

ViewGeometry PairsSynthesizer::ViewFor(const TumPair& pair) const {
  ViewGeometry view;
  view.K = pair.K;
  view.R = pair.cam_from_world.rotation;
  view.t = pair.cam_from_world.translation;
  cv::Size size = InferImageSize(pair.K);
  FitImageSize(options_.max_long_side, &view.K, &size);
  view.width = size.width;
  view.height = size.height;
  return view;
}

std::vector<SceneFace> PairsSynthesizer::FacesOfImage(size_t i, std::vector<size_t>* lines) {
  const TumPair& pair = pairs_[i];
  std::vector<SceneFace> faces;
  for (size_t j = i; j < pairs_.size(); ++j) {
    if (pairs_[j].image_path != pair.image_path || !SamePose(pairs_[j], pair)) continue;
    if (result_for_pair_.count(j)) continue;
    const TexturedFace& e = EntryFor(pairs_[j]);
    SceneFace f;
    std::string why;
    if (!SeedPlane(e, &f.plane, &why)) continue;
    f.texture = &TextureFor(pairs_[j]);
    f.ring = OpenRingWithin(e.xyz, kClosingTolerance);
    faces.push_back(f);
    lines->push_back(j);
  }
  return faces;
}

std::string PairsSynthesizer::OutPathFor(const TumPair& pair) {
  std::string out_path = pair.image_path;
  if (!options_.image_extension.empty()) {
    out_path = ReplaceExtension(out_path, options_.image_extension);
  }
  if (used_out_paths_.count(out_path)) {  // same path, other pose: another image
    const std::string ext = Extension(out_path);
    out_path = ReplaceExtension(out_path, "") + "_l" + std::to_string(pair.line) + ext;
  }
  used_out_paths_.insert(out_path);
  return out_path;
}

void PairsSynthesizer::RenderImageOf(size_t i) {
  const TumPair& pair = pairs_[i];
  auto r = std::make_shared<Rendered>();
  const ViewGeometry view = ViewFor(pair);
  std::vector<size_t> face_pair;
  const std::vector<SceneFace> faces = FacesOfImage(i, &face_pair);
  // The unoccluded projected area bounds the visible one: skip the render
  // when no facade of this image can reach min_coverage.
  const double pixels = static_cast<double>(view.width) * view.height;
  double best = 0;
  for (const SceneFace& f : faces) best = std::max(best, ImageArea(f, view) / pixels);
  RenderResult res;
  if (best < 0.9 * options_.min_coverage) {
    for (const SceneFace& f : faces) {
      res.in_front.push_back(ProjectFace(f, view).in_front);
      res.visible_pixels.push_back(static_cast<long>(ImageArea(f, view)));
    }
  } else {
    res = RenderView(faces, view, MixSeed(options_.seed, pair.line), options_.photometric);
  }
  r->image = res.image;
  r->K = view.K;
  r->pixels = static_cast<long>(view.width) * view.height;
  r->out_path = OutPathFor(pair);
  for (size_t f = 0; f < faces.size(); ++f) {
    result_for_pair_[face_pair[f]] = {r, res.visible_pixels[f], res.in_front[f]};
  }
}

void PairsSynthesizer::AddPair(size_t i) {
  const TumPair& pair = pairs_[i];
  const std::string where = pairs_file_ + ":" + std::to_string(pair.line) + ": ";
  const TexturedFace& face = EntryFor(pair);
  FacadePlane plane;
  std::string why;
  if (!SeedPlane(face, &plane, &why)) {
    ++report_.skipped_other;
    report_.messages.push_back(where + "skipped: no texture mapping for '" + face.name +
                               "': " + why);
    return;
  }
  if (!result_for_pair_.count(i)) RenderImageOf(i);
  const FaceResult& fr = result_for_pair_.at(i);
  if (!fr.in_front) {
    ++report_.skipped_other;
    report_.messages.push_back(where + "skipped: facade '" + face.name +
                               "' is entirely behind the camera");
    return;
  }
  const double coverage = static_cast<double>(fr.visible) / fr.render->pixels;
  if (coverage < options_.min_coverage) {
    ++report_.skipped_coverage;
    char buf[64];
    std::snprintf(buf, sizeof(buf), "%.4f < %.4f", coverage, options_.min_coverage);
    report_.messages.push_back(where + "skipped: facade '" + face.name +
                               "' covers too little of the image (" + buf + ")");
    return;
  }
  Rendered& r = *fr.render;
  WriteOutput(pair, face, &r);
  // Free the image once no later line can need it.
  if (!NeededAfter(i, &r)) r.image.release();
}

void PairsSynthesizer::WriteOutput(const TumPair& pair, const TexturedFace& face, Rendered* r) {
  if (!r->written) {
    WriteImageRGB(JoinPath(write_dir_, r->out_path), r->image);
    r->written = true;
  }
  if (!copied_textures_.count(pair.facade_path)) {
    // Byte-identical copy: re-encoding would change the texture the GT
    // was rendered from.
    WriteFileAtomic(JoinPath(write_dir_, pair.facade_path),
                    ReadFile(ResolvePath(root_, pair.facade_path)));
    copied_textures_.insert(pair.facade_path);
  }
  out_coords_[face.name] = raw_coords_.at(face.name);
  TumPair out = pair;
  out.image_path = r->out_path;
  out.K = r->K;
  out_pairs_.push_back(out);
  ++report_.written;
}

bool PairsSynthesizer::NeededAfter(size_t i, const Rendered* r) const {
  for (size_t j = i + 1; j < pairs_.size(); ++j) {
    auto it = result_for_pair_.find(j);
    if (it != result_for_pair_.end() && it->second.render.get() == r) return true;
  }
  return false;
}

SynthReport PairsSynthesizer::Run() {
  StagedDir staged(options_.out_dir);
  write_dir_ = staged.path();
  Progress progress("synth", static_cast<int>(pairs_.size()));
  for (size_t i = 0; i < pairs_.size(); ++i) {
    if (options_.max_pairs > 0 && report_.written >= options_.max_pairs) break;
    progress.Update(static_cast<int>(i));
    AddPair(i);
  }
  progress.Update(static_cast<int>(pairs_.size()));
  progress.Finish();
  // Nothing rendered: an earlier dataset in the folder keeps its pairs.txt
  // and texture_coords.json instead of being emptied.
  if (report_.written == 0) {
    ThrowError(options_.pairs_file + ": no pair rendered (" +
               std::to_string(report_.skipped_coverage) + " below --min-coverage, " +
               std::to_string(report_.skipped_other) + " for other reasons); " + options_.out_dir +
               " was not written");
  }
  WriteFileAtomic(JoinPath(write_dir_, "texture_coords.json"), out_coords_.dump(2) + "\n");
  WriteFileAtomic(JoinPath(write_dir_, "pairs.txt"), FormatTumPairs(out_pairs_));
  // The image folders replace the earlier ones whole; pairs.txt goes last.
  staged.Commit({"texture_coords.json", "pairs.txt"});
  LogInfo("synth: wrote " + std::to_string(report_.written) + " pairs to " + options_.out_dir +
          " (" + std::to_string(report_.skipped_coverage) + " skipped for coverage, " +
          std::to_string(report_.skipped_other) + " other)");
  return report_;
}

}  // namespace

Rigid3d NearestRotationKeepingCenter(const Rigid3d& pose) {
  const Eigen::Matrix3d& m = pose.rotation;
  // The centre solves m C = -t exactly for the matrix as stored.
  const Eigen::Vector3d center = -(m.fullPivLu().solve(pose.translation));
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(m, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d r = svd.matrixU() * svd.matrixV().transpose();
  if (r.determinant() < 0) {
    Eigen::Matrix3d u = svd.matrixU();
    u.col(2) *= -1;
    r = u * svd.matrixV().transpose();
  }
  return Rigid3d(r, -(r * center));
}

SynthReport SynthesizeFromPairs(const SynthFromPairsOptions& options) {
  if (options.pairs_file.empty()) ThrowError("synth: no pairs file given");
  if (options.out_dir.empty()) ThrowError("synth: no output folder given");
  CheckOutputFolder(options.out_dir, "synth --out");
  return PairsSynthesizer(options).Run();
}

}  // namespace citymatch
