#include "citymatch/localization/trajectory.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <tuple>

#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/utf8.h"
#include "citymatch/core/format.h"
#include "citymatch/core/hash.h"
#include "citymatch/core/log.h"
#include "citymatch/core/progress.h"
#include "citymatch/core/timer.h"
#include "citymatch/core/version.h"
#include "citymatch/datasets/facade_set.h"
#include "citymatch/geometry/colmap_text.h"
#include "citymatch/geometry/pose_prior.h"

namespace citymatch {
namespace {

// One image of the trajectory, in list order.
struct TrajectoryImage {
  const CameraListEntry* entry = nullptr;
  std::string path;  // resolved against the priors file's folder
};

std::string ResolveImagePath(const std::string& priors_file, const std::string& image) {
  return IsAbsolutePath(image) ? image : JoinPath(DirName(priors_file), image);
}

// The images to localize, in list order, with every input checked before
// any work starts (a bad line must not surface hours into a run).
std::vector<TrajectoryImage> SelectImages(const TrajectoryOptions& options,
                                          const std::vector<CameraListEntry>& entries) {
  std::map<std::string, const CameraListEntry*> by_name;
  for (const CameraListEntry& e : entries) {
    const auto [it, inserted] = by_name.emplace(e.image_path, &e);
    if (!inserted) {
      ThrowInputError(options.priors_file, e.line,
                      "image '" + e.image_path + "' is listed twice (first on line " +
                          std::to_string(it->second->line) + ")");
    }
  }
  std::vector<const CameraListEntry*> chosen;
  if (options.images_list.empty()) {
    for (const CameraListEntry& e : entries) chosen.push_back(&e);
  } else {
    if (!FileExists(options.images_list))
      ThrowError(options.images_list + ": images list not found");
    const std::vector<std::string> lines = SplitLines(ReadFile(options.images_list));
    std::map<std::string, int> seen;
    for (size_t i = 0; i < lines.size(); ++i) {
      const int line = static_cast<int>(i) + 1;
      const std::vector<std::string> tok = SplitWhitespace(lines[i]);
      if (tok.empty() || tok[0][0] == '#') continue;
      CheckUtf8Line(options.images_list, line, lines[i]);
      if (tok.size() != 1) {
        ThrowInputError(options.images_list, line,
                        "expected one image path, got " + std::to_string(tok.size()) + " fields");
      }
      const auto it = by_name.find(tok[0]);
      if (it == by_name.end()) {
        ThrowInputError(options.images_list, line,
                        "image '" + tok[0] + "' is not in the priors file " + options.priors_file);
      }
      const auto [s, inserted] = seen.emplace(tok[0], line);
      if (!inserted) {
        ThrowInputError(options.images_list, line,
                        "image '" + tok[0] + "' is listed twice (first on line " +
                            std::to_string(s->second) + ")");
      }
      chosen.push_back(it->second);
    }
  }
  std::vector<TrajectoryImage> images;
  for (const CameraListEntry* e : chosen) {
    TrajectoryImage im;
    im.entry = e;
    im.path = ResolveImagePath(options.priors_file, e->image_path);
    if (!FileExists(im.path)) {
      ThrowInputError(options.priors_file, e->line, "image not found: " + im.path);
    }
    if (e->camera.K(0, 1) != 0) {
      ThrowInputError(options.priors_file, e->line, "K has skew; the COLMAP model cannot hold it");
    }
    images.push_back(im);
  }
  return images;
}

double PriorRadius(const TrajectoryOptions& options) {
  return std::max(5.0, 3.0 * options.sigma_position_m);
}

// Everything a record depends on that is the same for every image.
nlohmann::json RunConfig(const TrajectoryOptions& options) {
  const LocalizeOptions& b = options.base;
  nlohmann::json method_settings = nlohmann::json::object();
  for (const auto& [k, v] : b.method_options.settings) method_settings[k] = v;
  const std::string facades_abs =
      std::filesystem::absolute(b.facades_dir).lexically_normal().string();
  const std::string coords = JoinPath(b.facades_dir, "texture_coords.json");
  nlohmann::json c;
  c["version"] = CITYMATCH_VERSION;
  c["facades_dir"] = facades_abs;
  c["texture_coords_fnv1a"] = FileExists(coords) ? HashHex(ReadFile(coords)) : "missing";
  c["method"] = b.method;
  c["method_settings"] = method_settings;
  c["method_config"] = MethodConfigString(b.method, LocalizeMethodOptions(b));
  c["reference"] = b.reference;
  c["sigma_position_m"] = options.sigma_position_m;
  c["sigma_rotation_deg"] = options.sigma_rotation_deg;
  c["prior_radius_m"] = PriorRadius(options);
  c["prior_noise_m"] = options.prior_noise_m;
  c["prior_noise_deg"] = options.prior_noise_deg;
  c["prior_seed"] = options.prior_seed;
  c["localize"] = {{"candidate_range_m", b.candidate_range_m},
                   {"max_render_rounds", b.max_render_rounds},
                   {"converged_m", b.converged_m},
                   {"converged_deg", b.converged_deg},
                   {"rotations", b.rotations},
                   {"homography_threshold_px", b.homography_threshold_px},
                   {"min_facade_inliers", b.min_facade_inliers},
                   {"ransac_threshold_px", b.ransac_threshold_px},
                   {"ransac_iterations", b.ransac_iterations},
                   {"ransac_confidence", b.ransac_confidence},
                   {"estimator", b.estimator},
                   {"min_inliers", b.min_inliers},
                   {"min_inlier_spread", b.min_inlier_spread},
                   {"max_center_std_m", b.max_center_std_m},
                   {"max_rotation_std_deg", b.max_rotation_std_deg},
                   {"max_condition", b.max_condition}};
  return c;
}

// The record key of one image: the run's config, then the image's own
// inputs (path, content, camera and prior as the file gives them).
std::string RecordKey(const std::string& config_dump, const TrajectoryImage& im) {
  const CameraListEntry& e = *im.entry;
  std::string s = config_dump + "|image=" + e.image_path + "|content=" + HashHex(ReadFile(im.path));
  s += "|size=" + std::to_string(e.camera.width) + "x" + std::to_string(e.camera.height);
  for (int i = 0; i < 9; ++i) s += "|K" + FormatRoundTrip(e.camera.K(i / 3, i % 3));
  for (int i = 0; i < 9; ++i) s += "|R" + FormatRoundTrip(e.cam_from_world.rotation(i / 3, i % 3));
  for (int i = 0; i < 3; ++i) s += "|t" + FormatRoundTrip(e.cam_from_world.translation(i));
  return HashHex(s);
}

nlohmann::json PoseJson(const Rigid3d& pose) {
  nlohmann::json j = CamFromWorldJson(pose);
  j["center"] = Vector3Json(pose.Center());
  return j;
}

// Records of an earlier run by image (unparsable lines are recomputed).
std::map<std::string, nlohmann::json> ReadStoredRecords(const std::string& path) {
  std::map<std::string, nlohmann::json> out;
  if (!FileExists(path)) return out;
  const std::vector<std::string> lines = SplitLines(ReadFile(path));
  for (size_t i = 0; i < lines.size(); ++i) {
    if (lines[i].empty()) continue;
    try {
      nlohmann::json j = nlohmann::json::parse(lines[i]);
      if (j.is_object() && j.contains("image") && j["image"].is_string() && j.contains("key")) {
        // The key first: json's operator= takes its argument by value, and
        // C++17 builds that (moving j) before evaluating the left side.
        const std::string image = j["image"].get<std::string>();
        out[image] = std::move(j);
        continue;
      }
    } catch (const nlohmann::json::exception&) {
    }
    LogWarning(
        FormatLocation(path, static_cast<int>(i) + 1, "unreadable stored record, recomputing it"));
  }
  return out;
}

void WriteResults(const std::string& path, const std::vector<nlohmann::json>& records) {
  std::string text;
  for (const nlohmann::json& r : records) {
    if (!r.is_null()) text += r.dump() + "\n";
  }
  WriteFileAtomic(path, text);
}

// The accepted poses as a COLMAP model, from the records' JSON so that the
// two agree exactly.
ColmapTextModel AcceptedModel(const std::vector<TrajectoryImage>& images,
                              const std::vector<nlohmann::json>& records) {
  ColmapTextModel model;
  std::map<std::tuple<std::vector<double>, int, int>, int> camera_ids;
  for (size_t i = 0; i < records.size(); ++i) {
    const nlohmann::json& r = records[i];
    if (!r.value("success", false)) continue;
    const Camera& cam = images[i].entry->camera;
    std::vector<double> k(cam.K.data(), cam.K.data() + 9);
    for (double d : cam.distortion) k.push_back(d);
    const auto key = std::make_tuple(k, cam.width, cam.height);
    auto it = camera_ids.find(key);
    if (it == camera_ids.end()) {
      const int id = static_cast<int>(camera_ids.size()) + 1;
      it = camera_ids.emplace(key, id).first;
      model.cameras.push_back({id, cam});
    }
    ColmapImage im;
    im.image_id = static_cast<int>(i) + 1;
    im.camera_id = it->second;
    im.name = images[i].entry->image_path;
    const nlohmann::json& p = r.at("cam_from_world");
    for (int e = 0; e < 9; ++e) im.cam_from_world.rotation(e / 3, e % 3) = p.at("R").at(e);
    for (int e = 0; e < 3; ++e) im.cam_from_world.translation(e) = p.at("t").at(e);
    model.images.push_back(im);
  }
  return model;
}

// Localizes one image of the trajectory from its (perturbed) prior; the
// record of results.jsonl.
nlohmann::json LocalizeImage(const TrajectoryOptions& options, const TrajectoryImage& image,
                             int index, const std::string& key, const std::string& viz_dir) {
  const CameraListEntry& e = *image.entry;
  const PosePerturbation noisy =
      PerturbPose(e.cam_from_world, options.prior_noise_m, options.prior_noise_deg,
                  options.prior_seed, static_cast<uint64_t>(e.line));
  LocalizeOptions lo = options.base;
  lo.image_path = image.path;
  lo.camera_file.clear();
  lo.camera = e.camera;
  lo.has_prior = true;
  lo.prior_position = noisy.cam_from_world.Center();
  lo.prior_radius_m = PriorRadius(options);
  lo.has_prior_orientation = true;
  lo.prior_cam_from_world = noisy.cam_from_world;
  lo.out_file.clear();
  lo.ground_truth = nullptr;
  lo.viz_file.clear();
  if (options.viz) {
    std::string base = BaseName(e.image_path);
    base = base.substr(0, base.find_last_of('.'));
    lo.viz_file = JoinPath(viz_dir, std::to_string(index) + "_" + base + ".png");
  }
  const LocalizeResult result = Localize(lo);

  nlohmann::json rec;
  rec["image"] = e.image_path;
  rec["index"] = index;
  rec["line"] = e.line;
  nlohmann::json prior = PoseJson(noisy.cam_from_world);
  prior["noise"] = {{"position_m", options.prior_noise_m},
                    {"rotation_deg", options.prior_noise_deg},
                    {"seed", options.prior_seed},
                    {"stream", e.line},
                    {"direction", Vector3Json(noisy.direction)},
                    {"axis_camera", Vector3Json(noisy.axis)}};
  prior["radius_m"] = lo.prior_radius_m;
  rec["prior"] = prior;
  rec["key"] = key;
  const nlohmann::json fields = result.ToJson();
  for (const auto& [k, v] : fields.items()) rec[k] = v;
  return rec;
}

}  // namespace

TrajectoryReport LocalizeTrajectory(const TrajectoryOptions& options) {
  if (options.out_dir.empty()) ThrowError("localize trajectory: an output folder is required");
  if (options.priors_file.empty()) ThrowError("localize trajectory: a priors file is required");
  if (!(options.sigma_position_m > 0) || !(options.sigma_rotation_deg > 0) ||
      !std::isfinite(options.sigma_position_m) || !std::isfinite(options.sigma_rotation_deg)) {
    ThrowError("localize trajectory: prior sigmas must be finite and positive");
  }
  if (!(options.prior_noise_m >= 0) || !(options.prior_noise_deg >= 0) ||
      !std::isfinite(options.prior_noise_m) || !std::isfinite(options.prior_noise_deg)) {
    ThrowError("localize trajectory: prior noise must be finite and >= 0");
  }
  const std::vector<CameraListEntry> entries = ReadCameraList(options.priors_file);
  const std::vector<TrajectoryImage> images = SelectImages(options, entries);
  // The facades folder is read once here too, so that a bad folder fails
  // before the first image rather than inside it.
  // Loaded once for every image: the facades and, for the render
  // reference, the render model (textures and their pyramids).
  TrajectoryOptions run = options;
  run.base.facade_set = std::make_shared<const FacadeSet>(
      LoadFacadeSet(options.base.facades_dir, /*require_images=*/false));
  if (run.base.reference != "texture") {
    run.base.render_model =
        std::make_shared<const RenderModel>(LoadRenderModel(*run.base.facade_set));
  }
  const nlohmann::json config = RunConfig(options);
  const std::string config_dump = config.dump();

  CreateDirectories(options.out_dir);
  const std::string results_path = JoinPath(options.out_dir, "results.jsonl");
  const std::string viz_dir = JoinPath(options.out_dir, "viz");
  if (options.viz) CreateDirectories(viz_dir);
  std::map<std::string, nlohmann::json> stored;
  if (!options.overwrite) stored = ReadStoredRecords(results_path);

  const int n = static_cast<int>(images.size());
  TrajectoryReport report;
  report.images = n;
  std::vector<nlohmann::json> records(n);
  std::vector<std::string> keys(n);
  for (int i = 0; i < n; ++i) {
    keys[i] = RecordKey(config_dump, images[i]);
    const auto it = stored.find(images[i].entry->image_path);
    if (it != stored.end() && it->second.value("key", std::string()) == keys[i]) {
      records[i] = it->second;
      records[i]["index"] = i;  // the list may have changed around it
      ++report.resumed;
    }
  }
  if (report.resumed > 0) {
    LogInfo("localize trajectory: resuming, " + std::to_string(report.resumed) + " of " +
            std::to_string(n) + " images already localized with this configuration");
  }

  Progress progress("localize trajectory", n);
  int done = report.resumed;
  if (options.progress) progress.Update(done);
  Timer run_timer;
  double computed_seconds = 0.0;
  int computed = 0;
  for (int i = 0; i < n; ++i) {
    if (!records[i].is_null()) continue;
    Timer t;
    records[i] = LocalizeImage(run, images[i], i, keys[i], viz_dir);
    computed_seconds += t.ElapsedSeconds();
    ++computed;
    WriteResults(results_path, records);
    if (options.progress) progress.Update(++done);
  }
  progress.Finish();
  // Also after a run that computed nothing: drops records of images no
  // longer listed or under another configuration.
  WriteResults(results_path, records);

  for (const nlohmann::json& r : records) {
    if (r.value("success", false)) {
      ++report.localized;
    } else {
      ++report.failed;
    }
  }
  WriteColmapTextModel(JoinPath(options.out_dir, "colmap"), AcceptedModel(images, records));

  double stored_seconds = 0.0;
  for (const nlohmann::json& r : records) {
    if (r.contains("seconds") && r["seconds"].contains("total")) {
      stored_seconds += r["seconds"]["total"].get<double>();
    }
  }
  nlohmann::json summary;
  summary["priors_file"] = options.priors_file;
  summary["images_list"] = options.images_list;
  summary["images"] = report.images;
  summary["localized"] = report.localized;
  summary["failed"] = report.failed;
  summary["resumed"] = report.resumed;
  summary["computed"] = computed;
  summary["fraction_localized"] =
      n > 0 ? nlohmann::json(static_cast<double>(report.localized) / n) : nlohmann::json(nullptr);
  // Measured in this run only for the images it computed; the records'
  // own Localize times cover the resumed ones.
  summary["seconds"] = {
      {"run", run_timer.ElapsedSeconds()},
      {"per_computed_image",
       computed > 0 ? nlohmann::json(computed_seconds / computed) : nlohmann::json(nullptr)},
      {"per_image_localize_records",
       n > 0 ? nlohmann::json(stored_seconds / n) : nlohmann::json(nullptr)}};
  summary["config"] = config;
  WriteFileAtomic(JoinPath(options.out_dir, "summary.json"), summary.dump(2) + "\n");
  report.records = std::move(records);
  return report;
}

}  // namespace citymatch
