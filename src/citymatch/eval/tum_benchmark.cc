#include "citymatch/eval/tum_benchmark.h"

#include <cmath>
#include <cstdlib>
#include <mutex>
#include <cstdio>
#include <limits>
#include <map>
#include <sstream>

#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/log.h"
#include "citymatch/core/progress.h"
#include "citymatch/core/timer.h"
#include "citymatch/datasets/tum_facade.h"
#include "citymatch/estimation/absolute_pose.h"
#include "citymatch/eval/metrics.h"
#include "citymatch/eval/text_table.h"
#include "citymatch/eval/pair_runner.h"
#include "citymatch/nn/weights.h"
#include "citymatch/image/image.h"

namespace citymatch {
namespace {

using nlohmann::json;

constexpr double kInf = std::numeric_limits<double>::infinity();
const std::vector<double> kPrecisionThresholds = {5, 10, 30};
const std::vector<double> kRotationThresholds = {1, 3, 10};
const std::vector<double> kTranslationThresholds = {0.5, 1, 5};

// JSON has no infinity: failed pairs store null, read back as +inf.
json Finite(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }
double ValueOr(const json& j, const char* key, double fallback) {
  return j.contains(key) && j[key].is_number() ? j[key].get<double>() : fallback;
}

std::string FormatThreshold(double t) {
  std::ostringstream ss;
  ss << t;
  return ss.str();
}


}  // namespace

const std::vector<std::string>& TumSummaryKeys() {
  static const std::vector<std::string> kKeys = {
      "method",          "num_pairs",      "ransac_th",       "mprec@5px",
      "mprec@10px",      "mprec@30px",     "auc_R@1deg",      "auc_R@3deg",
      "auc_R@10deg",     "auc_t@0.5m",     "auc_t@1m",        "auc_t@5m",
      "auc_center@0.5m", "auc_center@1m",  "auc_center@5m",   "ransac_success",
      "mransac_inl",     "mransac_inl%",   "mnum_keypoints",  "mnum_matches",
      "time_per_pair_s"};
  return kKeys;
}

json SummarizeTum(const std::vector<std::vector<json>>& per_threshold,
                  const std::vector<double>& thresholds, size_t* best_index) {
  std::vector<json> summaries;
  double best_maa = -1.0;
  size_t best = 0;
  for (size_t ti = 0; ti < per_threshold.size(); ++ti) {
    const std::vector<json>& pairs = per_threshold[ti];
    std::vector<double> rot, trans, center, success, inl, inl_final, inl_ratio, kps, matches, time;
    std::map<double, std::vector<double>> prec;
    for (const json& p : pairs) {
      rot.push_back(ValueOr(p, "abs_pose_error_R", kInf));
      trans.push_back(ValueOr(p, "abs_pose_error_t", kInf));
      center.push_back(ValueOr(p, "center_error", kInf));
      success.push_back(p.value("ransac_success", false) ? 1.0 : 0.0);
      inl.push_back(ValueOr(p, "ransac_inl", 0));
      inl_final.push_back(ValueOr(p, "ransac_inl_final", 0));
      inl_ratio.push_back(ValueOr(p, "ransac_inl%", 0));
      kps.push_back(ValueOr(p, "num_keypoints", 0));
      matches.push_back(ValueOr(p, "num_matches", 0));
      time.push_back(ValueOr(p, "time_s", 0));
      for (double t : kPrecisionThresholds) {
        prec[t].push_back(ValueOr(p, ("prec@" + FormatThreshold(t) + "px").c_str(), 0));
      }
    }
    json s;
    s["num_pairs"] = pairs.size();
    s["ransac_th"] = thresholds[ti];
    for (double t : kPrecisionThresholds) s["mprec@" + FormatThreshold(t) + "px"] = Mean(prec[t]);
    const std::vector<double> auc_r = ErrorAuc(rot, kRotationThresholds);
    const std::vector<double> auc_t = ErrorAuc(trans, kTranslationThresholds);
    const std::vector<double> auc_c = ErrorAuc(center, kTranslationThresholds);
    double maa = 0.0;
    for (size_t i = 0; i < 3; ++i) {
      s["auc_R@" + FormatThreshold(kRotationThresholds[i]) + "deg"] = auc_r[i];
      s["auc_t@" + FormatThreshold(kTranslationThresholds[i]) + "m"] = auc_t[i];
      s["auc_center@" + FormatThreshold(kTranslationThresholds[i]) + "m"] = auc_c[i];
      maa += auc_r[i] + auc_t[i];
    }
    // The sweep criterion: the mean of the rotation and (reference)
    // translation AUCs.
    s["abs_pose_mAA"] = maa / 6.0;
    s["ransac_success"] = Mean(success);
    s["mransac_inl"] = Mean(inl);
    s["mransac_inl%"] = Mean(inl_ratio);
    s["mransac_inl_final"] = Mean(inl_final);
    s["mnum_keypoints"] = Mean(kps);
    s["mnum_matches"] = Mean(matches);
    s["time_per_pair_s"] = Mean(time);
    if (s["abs_pose_mAA"].get<double>() > best_maa) {
      best_maa = s["abs_pose_mAA"].get<double>();
      best = ti;
    }
    summaries.push_back(s);
  }
  if (best_index) *best_index = best;
  json out = summaries.empty() ? json::object() : summaries[best];
  if (thresholds.size() > 1) {
    out["best_ransac_th"] = thresholds[best];
    json sweep = json::object();
    for (size_t ti = 0; ti < summaries.size(); ++ti) {
      sweep[FormatThreshold(thresholds[ti])] = summaries[ti]["abs_pose_mAA"];
    }
    out["sweep_abs_pose_mAA"] = sweep;
  }
  return out;
}

std::string DefaultFeatureCacheDir() {
  if (const char* env = std::getenv("CITYMATCH_CACHE")) return JoinPath(env, "features");
  if (const char* xdg = std::getenv("XDG_CACHE_HOME")) {
    return JoinPath(JoinPath(xdg, "citymatch"), "features");
  }
  if (const char* home = std::getenv("HOME")) {
    return JoinPath(JoinPath(JoinPath(home, ".cache"), "citymatch"), "features");
  }
  return "";
}

TumEvalResult RunTumEval(const TumEvalOptions& options) {
  if (options.mapping != "seed" && options.mapping != "affine") {
    ThrowError("--mapping must be 'seed' or 'affine', got '" + options.mapping + "'");
  }
  if (!(options.ransac_th > 0) && options.ransac_th != -1) {
    ThrowError("--ransac-th must be > 0, or -1 for the sweep; got " +
               FormatThreshold(options.ransac_th));
  }
  if (options.estimator != "opencv" && options.estimator != "magsac") {
    ThrowError("--estimator must be 'opencv' or 'magsac', got '" + options.estimator + "'");
  }
  TumLoadOptions load_options;
  load_options.max_pairs = options.max_pairs;
  load_options.skip_missing_camera_images = options.skip_missing_images;
  const TumDataset dataset = LoadTumDataset(options.data_dir, options.pairs, load_options);
  if (!dataset.skipped_lines.empty()) {
    LogWarning(dataset.pairs_file + ": skipped " + std::to_string(dataset.skipped_lines.size()) +
               " pairs whose camera image is missing");
  }
  if (dataset.pairs.empty()) ThrowError(dataset.pairs_file + ": no pairs to evaluate");

  MethodOptions method_options;
  method_options.resize =
      options.resize < 0 ? ReferenceResize(options.method, "tum") : options.resize;
  method_options.settings = options.method_settings;
  const std::unique_ptr<Method> method = CreateMethod(options.method, method_options);
  const std::string method_config = MethodConfigString(options.method, method_options);

  std::vector<double> thresholds;
  if (options.ransac_th == -1) {
    thresholds = AbsolutePoseSweepThresholds();
  } else {
    thresholds = {options.ransac_th};
  }

  // Texture mappings are fixed per face: build (and validate) them up front,
  // so a bad ring is reported with its pairs line before any work starts.
  std::map<std::string, TextureMapping> mappings;
  for (const TumPair& pair : dataset.pairs) {
    const TexturedFace& face = dataset.FaceFor(pair);
    if (mappings.count(face.name)) continue;
    try {
      mappings.emplace(face.name, options.mapping == "seed" ? TextureMapping::Seed(face)
                                                            : TextureMapping::AffineFit(face));
    } catch (const Error& e) {
      ThrowInputError(dataset.pairs_file, pair.line, e.what());
    }
  }

  // Everything that determines a record: stored records of another
  // configuration are never reused.
  std::string config = "tum|" + method_config + "|estimator=" + options.estimator +
                       "|mapping=" + options.mapping + "|refine=" + (options.refine ? "1" : "0") +
                       "|iters=" + std::to_string(options.pnp_iterations) + "|th=";
  for (double t : thresholds) config += FormatThreshold(t) + ",";
  config += "|pairs=" + dataset.pairs_file + "|";
  {
    std::string listing;
    for (const TumPair& p : dataset.pairs) listing += p.facade_path + " " + p.image_path + "\n";
    config += HashHex(listing);
  }

  // Textures are shared by many pairs: their features are extracted once
  // (and kept on disk across runs when a cache folder is set).
  FeatureCache cache(options.cache_dir, method_config);

  auto evaluate = [&](int pi) -> json {
    const TumPair& pair = dataset.pairs[pi];
    const std::string facade_path = dataset.FacadeImagePath(pair);
    const std::string camera_path = dataset.CameraImagePath(pair);
    const TexturedFace& face = dataset.FaceFor(pair);
    const TextureMapping& mapping = mappings.at(face.name);

    PairGroundTruth gt;
    if (method->needs_ground_truth()) {
      // Only the sizes are needed before matching: the oracle's ground truth
      // is the texture mapping and the GT pose.
      const cv::Size texture_size = ImageSizeOf(facade_path);
      const cv::Size camera_size = ImageSizeOf(camera_path);
      gt.face = &face;
      gt.texture_width = texture_size.width;
      gt.texture_height = texture_size.height;
      gt.camera.K = pair.K;
      gt.camera.width = camera_size.width;
      gt.camera.height = camera_size.height;
      gt.cam_from_world = pair.cam_from_world;
    }
    const PairMatches pm = MatchImagePair(*method, cache, facade_path, camera_path,
                                          method->needs_ground_truth() ? &gt : nullptr);
    const int texture_w = pm.width0, texture_h = pm.height0;
    const int camera_w = pm.width1, camera_h = pm.height1;
    Camera camera;
    camera.K = pair.K;
    camera.width = camera_w;
    camera.height = camera_h;

    // Matched texture pixels -> world through the texture coordinates.
    std::vector<Eigen::Vector2d> points2d;
    std::vector<Eigen::Vector3d> points3d;
    std::vector<double> reproj;
    for (const Match& m : pm.matches) {
      if (m.i0 < 0 || m.i1 < 0 || m.i0 >= static_cast<int>(pm.keypoints0.size()) ||
          m.i1 >= static_cast<int>(pm.keypoints1.size())) {
        ThrowError("method " + options.method + " returned a match index out of range");
      }
      const Eigen::Vector3d world = mapping.WorldFromPixel(pm.keypoints0[m.i0], texture_w, texture_h);
      points3d.push_back(world);
      points2d.push_back(pm.keypoints1[m.i1]);
      reproj.push_back(ReprojectionError(camera, pair.cam_from_world, world, points2d.back()));
    }

    json rec;
    rec["index"] = pi;
    rec["line"] = pair.line;
    rec["facade"] = pair.facade_path;
    rec["image"] = pair.image_path;
    rec["num_keypoints0"] = pm.keypoints0.size();
    rec["num_keypoints1"] = pm.keypoints1.size();
    rec["num_keypoints"] = (pm.keypoints0.size() + pm.keypoints1.size()) / 2.0;
    rec["num_matches"] = pm.matches.size();
    for (double t : kPrecisionThresholds) {
      rec["prec@" + FormatThreshold(t) + "px"] = FractionBelow(reproj, t);
    }
    rec["time_extract_s"] = pm.extract_seconds;
    rec["time_match_s"] = pm.match_seconds;
    rec["time_s"] = pm.extract_seconds + pm.match_seconds;

    json by_threshold = json::array();
    for (double th : thresholds) {
      AbsolutePoseOptions pose_options;
      pose_options.ransac_threshold_px = th;
      pose_options.refine = options.refine;
      pose_options.max_iterations = options.pnp_iterations;
      pose_options.estimator = options.estimator;
      const AbsolutePoseReport report =
          EstimateAbsolutePose(points2d, points3d, camera, pose_options);
      json est;
      est["ransac_th"] = th;
      est["ransac_success"] = report.success;
      est["ransac_inl"] = report.num_inliers;
      est["ransac_inl_final"] = report.num_inliers_final;
      est["ransac_inl%"] =
          pm.matches.empty() ? 0.0 : static_cast<double>(report.num_inliers) / pm.matches.size();
      if (report.success) {
        const AbsolutePoseErrors e = ComputeAbsolutePoseErrors(
            report.cam_from_world, report.translation_centered, report.origin,
            pair.cam_from_world);
        est["abs_pose_error_R"] = Finite(e.rotation_deg);
        est["abs_pose_error_t"] = Finite(e.translation);
        est["center_error"] = Finite(e.center);
        const Eigen::Matrix3d& r = report.cam_from_world.rotation;
        est["R"] = {r(0, 0), r(0, 1), r(0, 2), r(1, 0), r(1, 1), r(1, 2), r(2, 0), r(2, 1), r(2, 2)};
        const Eigen::Vector3d& tw = report.cam_from_world.translation;
        est["t"] = {tw.x(), tw.y(), tw.z()};
        const Eigen::Vector3d c = report.origin - r.transpose() * report.translation_centered;
        est["center"] = {c.x(), c.y(), c.z()};
      } else {
        est["abs_pose_error_R"] = nullptr;
        est["abs_pose_error_t"] = nullptr;
        est["center_error"] = nullptr;
        est["failure"] = report.failure;
      }
      by_threshold.push_back(std::move(est));
    }
    rec["by_threshold"] = std::move(by_threshold);
    if (options.visualize && pi < options.viz_pairs) {
      TumPairDetail detail;
      detail.index = pi;
      detail.facade_image = facade_path;
      detail.camera_image = camera_path;
      detail.matches = &pm;
      detail.world = &points3d;
      detail.camera = camera;
      detail.cam_from_world_gt = pair.cam_from_world;
      detail.record = &rec;
      options.visualize(detail);
    }
    return rec;
  };

  PairRunnerOptions runner;
  runner.label = "eval tum " + options.method;
  runner.out_dir = options.out_dir;
  runner.config = config;
  runner.jobs = options.jobs;
  runner.overwrite = options.overwrite;
  runner.progress = options.progress;
  const std::vector<json> records =
      RunPairs(static_cast<int>(dataset.pairs.size()), evaluate, runner);

  // One flat record per pair and threshold.
  std::vector<std::vector<json>> per_threshold(thresholds.size());
  for (const json& rec : records) {
    for (size_t ti = 0; ti < thresholds.size(); ++ti) {
      json flat = rec;
      flat.erase("by_threshold");
      for (auto it = rec["by_threshold"][ti].begin(); it != rec["by_threshold"][ti].end(); ++it) {
        flat[it.key()] = it.value();
      }
      per_threshold[ti].push_back(std::move(flat));
    }
  }

  size_t best = 0;
  json summary = SummarizeTum(per_threshold, thresholds, &best);
  json ordered;
  ordered["method"] = options.method;
  AddWeightsProvenance(options.method, method_options.settings, &ordered);
  for (const std::string& key : TumSummaryKeys()) {
    if (key != "method" && summary.contains(key)) ordered[key] = summary[key];
  }
  for (auto it = summary.begin(); it != summary.end(); ++it) {
    if (!ordered.contains(it.key())) ordered[it.key()] = it.value();
  }
  ordered["benchmark"] = "tum";
  ordered["estimator"] = options.estimator;
  ordered["mapping"] = options.mapping;
  ordered["resize"] = method_options.resize;
  if (!method_options.settings.empty()) ordered["settings"] = method_options.settings;
  ordered["pose_refinement"] = options.refine;
  ordered["pnp_iterations"] = options.pnp_iterations;
  ordered["pairs_file"] = dataset.pairs_file;
  ordered["skipped_missing_images"] = dataset.skipped_lines.size();
  {
    std::vector<double> te, tm;
    for (const json& p : per_threshold[best]) {
      te.push_back(p["time_extract_s"].get<double>());
      tm.push_back(p["time_match_s"].get<double>());
    }
    ordered["time_extract_per_pair_s"] = Mean(te);
    ordered["time_match_per_pair_s"] = Mean(tm);
  }

  TumEvalResult result;
  result.summary = ordered;
  result.pairs = per_threshold[best];
  if (!options.out_dir.empty()) {
    CreateDirectories(options.out_dir);
    std::string lines;
    for (const json& p : result.pairs) lines += p.dump() + "\n";
    WriteFileAtomic(JoinPath(options.out_dir, "pairs.jsonl"), lines);
    WriteFileAtomic(JoinPath(options.out_dir, "summary.json"), ordered.dump(2) + "\n");
  }
  return result;
}

std::string FormatTumTable(const std::vector<json>& summaries) {
  return FormatSummaryTable({{"method", "method"},
                             {"num_pairs", "pairs"},
                             {"mprec@5px", "P@5px"},
                             {"mprec@10px", "P@10px"},
                             {"mprec@30px", "P@30px"},
                             {"auc_R@1deg", "R@1"},
                             {"auc_R@3deg", "R@3"},
                             {"auc_R@10deg", "R@10"},
                             {"auc_t@0.5m", "t@0.5m"},
                             {"auc_t@1m", "t@1m"},
                             {"auc_t@5m", "t@5m"},
                             {"auc_center@1m", "C@1m"},
                             {"ransac_success", "success"},
                             {"mransac_inl", "inl", "%.1f"},
                             {"mnum_matches", "matches", "%.1f"},
                             {"time_per_pair_s", "s/pair"}},
                            summaries);
}

}  // namespace citymatch
