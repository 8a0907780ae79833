#include "citymatch/eval/tum_benchmark.h"

#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <set>

#include "citymatch/cache/work_ledger.h"
#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/hash.h"
#include "citymatch/core/log.h"
#include "citymatch/core/timer.h"
#include "citymatch/datasets/facade_set.h"
#include "citymatch/datasets/tum_facade.h"
#include "citymatch/estimation/absolute_pose.h"
#include "citymatch/eval/metrics.h"
#include "citymatch/eval/record_util.h"
#include "citymatch/eval/text_table.h"
#include "citymatch/geometry/pose_prior.h"
#include "citymatch/image/image.h"
#include "citymatch/matching/render_match.h"
#include "citymatch/rendering/renderer.h"

namespace citymatch {
namespace {

using nlohmann::json;

constexpr double kInf = std::numeric_limits<double>::infinity();
const std::vector<double> kPrecisionThresholds = {5, 10, 30};
const std::vector<double> kRotationThresholds = {1, 3, 10};
const std::vector<double> kTranslationThresholds = {0.5, 1, 5};

}  // namespace

const std::vector<std::string>& TumSummaryKeys() {
  static const std::vector<std::string> kKeys = {
      "method",         "num_pairs",   "ransac_th",       "mprec@5px",      "mprec@10px",
      "mprec@30px",     "auc_R@1deg",  "auc_R@3deg",      "auc_R@10deg",    "auc_t@0.5m",
      "auc_t@1m",       "auc_t@5m",    "auc_center@0.5m", "auc_center@1m",  "auc_center@5m",
      "ransac_success", "mransac_inl", "mransac_inl%",    "mnum_keypoints", "mnum_matches",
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
    std::vector<double> rot, trans, center, success, inl, inl_final, inl_ratio, kps, matches;
    std::map<double, std::vector<double>> prec;
    for (const json& p : pairs) {
      rot.push_back(NumberOr(p, "abs_pose_error_R", kInf));
      trans.push_back(NumberOr(p, "abs_pose_error_t", kInf));
      center.push_back(NumberOr(p, "center_error", kInf));
      success.push_back(p.value("ransac_success", false) ? 1.0 : 0.0);
      inl.push_back(NumberOr(p, "ransac_inl", 0));
      inl_final.push_back(NumberOr(p, "ransac_inl_final", 0));
      inl_ratio.push_back(NumberOr(p, "ransac_inl%", 0));
      kps.push_back(NumberOr(p, "num_keypoints", 0));
      matches.push_back(NumberOr(p, "num_matches", 0));
      for (double t : kPrecisionThresholds) {
        prec[t].push_back(NumberOr(p, "prec@" + FormatThreshold(t) + "px", 0));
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

namespace {

// The world point of every match (its texture pixel through the texture
// mapping) and the camera pixel it was matched to.
struct WorldMatches {
  std::vector<Eigen::Vector2d> points2d;
  std::vector<Eigen::Vector3d> points3d;
};

// One pair matched against the model rendered at its prior.
struct RenderRun {
  PosePerturbation prior;
  Rendering rendering;  // of the last round
  RenderCorrespondences corr;
  int rounds = 0;
  double render_seconds = 0.0;
  double match_seconds = 0.0;  // extraction and matching, all rounds
};

class TumProtocol : public Protocol {
 public:
  explicit TumProtocol(const TumEvalOptions& options);
  // The EvalOptions RunEval runs with: in the render setting the method
  // does not resize (the crops are capped at the reference size instead).
  EvalOptions RunOptions() const;
  Benchmark benchmark() const override { return Benchmark::kTum; }
  int NumPairs() const override { return static_cast<int>(dataset_.pairs.size()); }
  std::string RecordConfig() const override { return config_; }
  std::string PairKey(int index) const override { return FormatTumPairs({dataset_.pairs[index]}); }
  std::vector<std::string> PairInputFiles(int index) const override;
  // The texture and the camera image (none in the render setting, which
  // matches renderings).
  bool PairImages(int index, std::string* path0, std::string* path1) const override {
    if (render_) return false;
    *path0 = dataset_.FacadeImagePath(dataset_.pairs[index]);
    *path1 = dataset_.CameraImagePath(dataset_.pairs[index]);
    return true;
  }
  // Every method runs on the textures, the oracle (which needs the facade
  // and the GT pose) included; renders have no oracle.
  void CheckMethod(const Method& method) const override;
  json EvaluatePair(int index, const MatchContext& matcher) const override;
  ProtocolSummary Summarize(const std::vector<json>& records) const override;
  PairPicture Picture(int index, const json& record, const json& summary,
                      const MatchContext& matcher) const override;

 private:
  PairMatches MatchPair(int index, const MatchContext& matcher) const;
  WorldMatches ToWorld(int index, const PairMatches& pm) const;
  json EstimateAt(double threshold, const WorldMatches& w, const Camera& camera,
                  const TumPair& pair, size_t num_matches) const;
  AbsolutePoseOptions PoseOptionsAt(double threshold) const;
  json PairRecord(int index, const Camera& camera, const WorldMatches& w,
                  const PairMatches& pm) const;
  const RenderModel& ModelFor(const TumPair& pair) const;
  RenderRun MatchRendered(int index, const MatchContext& matcher) const;
  void SetUpRender();

  TumEvalOptions options_;
  bool render_ = false;
  int render_max_side_ = 0;
  std::map<std::string, RenderModel> models_;  // by facade name; "" for the whole dataset
  RobustEstimator estimator_;
  TumDataset dataset_;
  std::map<std::string, TextureMapping> mappings_;
  std::set<std::string> unmappable_;  // facades skipped for want of a mapping
  int skipped_facade_pairs_ = 0;
  std::vector<double> thresholds_;
  std::string config_;
  std::vector<std::string> render_files_;  // render, scope all: every texture of the model
};

TumProtocol::TumProtocol(const TumEvalOptions& options) : options_(options) {
  if (options.mapping != "seed" && options.mapping != "affine") {
    ThrowError("--mapping must be 'seed' or 'affine', got '" + options.mapping + "'");
  }
  if (!(options.ransac_th > 0) && options.ransac_th != -1) {
    ThrowError("--ransac-th must be > 0, or -1 for the sweep; got " +
               FormatThreshold(options.ransac_th));
  }
  if (options.pnp_iterations < 1) ThrowError("--pnp-iterations must be >= 1");
  estimator_ = ParseRobustEstimator(options.estimator);
  TumLoadOptions load_options;
  load_options.max_pairs = options.max_pairs;
  load_options.skip_missing_camera_images = options.skip_missing_images;
  dataset_ = LoadTumDataset(options.data_dir, options.pairs, load_options);
  if (!dataset_.skipped_lines.empty()) {
    LogWarning(dataset_.pairs_file + ": skipped " + std::to_string(dataset_.skipped_lines.size()) +
               " pairs whose camera image is missing");
  }
  if (dataset_.pairs.empty()) ThrowError(dataset_.pairs_file + ": no pairs to evaluate");
  thresholds_ = options.ransac_th == -1 ? AbsolutePoseSweepThresholds()
                                        : std::vector<double>{options.ransac_th};
  // Texture mappings are fixed per face: build (and validate) them up front.
  // A facade without one (no seed basis, collinear st) is skipped with a
  // warning naming it and its first pairs line, and so are its pairs: no
  // match of theirs has a world point to score, so, like pairs whose camera
  // image is missing, they are left out of the metrics and counted in the
  // summary (skipped_facades, skipped_facade_pairs); the run goes on.
  std::vector<TumPair> mappable;
  for (const TumPair& pair : dataset_.pairs) {
    const TexturedFace& face = dataset_.FaceFor(pair);
    if (!mappings_.count(face.name) && !unmappable_.count(face.name)) {
      try {
        mappings_.emplace(face.name, options.mapping == "seed" ? TextureMapping::Seed(face)
                                                               : TextureMapping::AffineFit(face));
      } catch (const Error& e) {
        unmappable_.insert(face.name);
        LogWarning(FormatLocation(dataset_.pairs_file, pair.line,
                                  "facade skipped with its pairs: " + std::string(e.what())));
      }
    }
    if (unmappable_.count(face.name)) {
      ++skipped_facade_pairs_;
    } else {
      mappable.push_back(pair);
    }
  }
  dataset_.pairs = std::move(mappable);
  if (dataset_.pairs.empty()) {
    ThrowError(dataset_.pairs_file + ": no pairs to evaluate (no facade has a texture mapping)");
  }
  if (options.reference != "texture" && options.reference != "render") {
    ThrowError("--reference must be 'texture' or 'render', got '" + options.reference + "'");
  }
  render_ = options.reference == "render";
  if (render_) SetUpRender();
  config_ = "estimator=" + options.estimator + "|mapping=" + options.mapping +
            "|refine=" + (options.refine ? "1" : "0") +
            "|iters=" + std::to_string(options.pnp_iterations) + "|th=";
  for (double t : thresholds_) config_ += FormatThreshold(t) + ",";
  // The pairs themselves (their lines and files) key each record
  // (PairKey, PairInputFiles): a run of the first N pairs resumes into the
  // full run.
  config_ += "|pairs=" + dataset_.pairs_file;
  if (render_) {
    char buf[200];
    std::snprintf(buf, sizeof(buf),
                  "|reference=render|noise=%.17g,%.17g|seed=%llu|scope=%s|rounds=%d|side=%d",
                  options.prior_noise_m, options.prior_noise_deg,
                  static_cast<unsigned long long>(options.prior_seed), options.render_scope.c_str(),
                  options.render_rounds, render_max_side_);
    config_ += buf;
  }
}

void TumProtocol::SetUpRender() {
  const TumEvalOptions& o = options_;
  if (!(o.prior_noise_m >= 0 && std::isfinite(o.prior_noise_m)) ||
      !(o.prior_noise_deg >= 0 && o.prior_noise_deg <= 180)) {
    ThrowError("--prior-noise needs metres >= 0 and degrees in [0, 180]");
  }
  if (o.render_scope != "all" && o.render_scope != "pair") {
    ThrowError("--render-scope must be 'all' or 'pair', got '" + o.render_scope + "'");
  }
  if (o.render_rounds < 1 || o.render_rounds > 10) ThrowError("--render-rounds must be in [1, 10]");
  if (o.mapping != "seed")
    ThrowError("--reference render lifts pixels exactly; --mapping must be seed");
  render_max_side_ = o.resize < 0 ? ReferenceResize(o.method, Benchmark::kTum) : o.resize;
  const FacadeSet facades = LoadFacadeSet(o.data_dir, /*require_images=*/false);
  if (o.render_scope == "all") {
    models_.emplace("", LoadRenderModel(facades));
    for (const auto& entry : facades.image_paths) {
      render_files_.push_back(JoinPath(facades.root, entry.second));
    }
  } else {
    for (const TumPair& pair : dataset_.pairs) {
      const std::string& name = dataset_.FaceFor(pair).name;
      if (!models_.count(name)) models_.emplace(name, LoadRenderModel(facades, {name}));
    }
  }
}

std::vector<std::string> TumProtocol::PairInputFiles(int index) const {
  const TumPair& pair = dataset_.pairs[index];
  std::vector<std::string> files = {dataset_.CameraImagePath(pair), dataset_.FacadeImagePath(pair),
                                    JoinPath(dataset_.root, "texture_coords.json")};
  files.insert(files.end(), render_files_.begin(), render_files_.end());
  return files;
}

EvalOptions TumProtocol::RunOptions() const {
  EvalOptions o = options_;
  if (render_) o.resize = 0;
  return o;
}

void TumProtocol::CheckMethod(const Method& method) const {
  if (render_ && method.needs_ground_truth()) {
    ThrowError("method " + method.name() + " needs facade ground truth; it cannot match renders");
  }
}

const RenderModel& TumProtocol::ModelFor(const TumPair& pair) const {
  return models_.at(options_.render_scope == "all" ? "" : dataset_.FaceFor(pair).name);
}

RenderRun TumProtocol::MatchRendered(int index, const MatchContext& matcher) const {
  const TumPair& pair = dataset_.pairs[index];
  const cv::Mat image = LoadImageRGB(dataset_.CameraImagePath(pair));
  Camera camera;
  camera.K = pair.K;
  camera.width = image.cols;
  camera.height = image.rows;
  RenderRun run;
  run.prior = PerturbPose(pair.cam_from_world, options_.prior_noise_m, options_.prior_noise_deg,
                          options_.prior_seed, static_cast<uint64_t>(index));
  const RenderModel& model = ModelFor(pair);
  RenderMatchOptions match_options;
  match_options.max_side = render_max_side_;
  Rigid3d at = run.prior.cam_from_world;
  ImageCropFeatures image_features;
  for (int round = 0; round < options_.render_rounds; ++round) {
    Timer timer;
    run.rendering = RenderView(model, camera, at);
    run.render_seconds += timer.ElapsedSeconds();
    run.corr = MatchImageToRendering(matcher.method(), image, model, run.rendering, match_options,
                                     &image_features);
    run.match_seconds += run.corr.matches.extract_seconds + run.corr.matches.match_seconds;
    match_options.crop = run.corr.crop;  // later rounds: the same crop, the image extracted once
    ++run.rounds;
    if (round + 1 == options_.render_rounds) break;
    const AbsolutePoseReport report = EstimateAbsolutePose(
        run.corr.image_points, run.corr.world_points, camera, PoseOptionsAt(thresholds_[0]));
    if (!report.success) break;
    at = report.cam_from_world;
  }
  return run;
}

PairMatches TumProtocol::MatchPair(int index, const MatchContext& matcher) const {
  const TumPair& pair = dataset_.pairs[index];
  const std::string facade_path = dataset_.FacadeImagePath(pair);
  const std::string camera_path = dataset_.CameraImagePath(pair);
  if (!matcher.method().needs_ground_truth()) {
    return matcher.Match(index, facade_path, camera_path);
  }
  // Only the sizes are needed before matching: the oracle's ground truth is
  // the texture mapping and the GT pose.
  const cv::Size texture_size = ImageSizeOf(facade_path);
  const cv::Size camera_size = ImageSizeOf(camera_path);
  PairGroundTruth gt;
  gt.face = &dataset_.FaceFor(pair);
  gt.texture_width = texture_size.width;
  gt.texture_height = texture_size.height;
  gt.camera.K = pair.K;
  gt.camera.width = camera_size.width;
  gt.camera.height = camera_size.height;
  gt.cam_from_world = pair.cam_from_world;
  return matcher.Match(facade_path, camera_path, &gt);
}

Camera CameraOf(const TumPair& pair, const PairMatches& pm) {
  Camera camera;
  camera.K = pair.K;
  camera.width = pm.width1;
  camera.height = pm.height1;
  return camera;
}

WorldMatches TumProtocol::ToWorld(int index, const PairMatches& pm) const {
  const TumPair& pair = dataset_.pairs[index];
  const TextureMapping& mapping = mappings_.at(dataset_.FaceFor(pair).name);
  WorldMatches w;
  for (const Match& m : pm.matches) {
    if (m.i0 < 0 || m.i1 < 0 || m.i0 >= static_cast<int>(pm.keypoints0.size()) ||
        m.i1 >= static_cast<int>(pm.keypoints1.size())) {
      ThrowError("method " + options_.method + " returned a match index out of range");
    }
    w.points3d.push_back(mapping.WorldFromPixel(pm.keypoints0[m.i0], pm.width0, pm.height0));
    w.points2d.push_back(pm.keypoints1[m.i1]);
  }
  return w;
}

AbsolutePoseOptions TumProtocol::PoseOptionsAt(double threshold) const {
  AbsolutePoseOptions pose_options;
  pose_options.ransac.estimator = estimator_;
  pose_options.ransac.max_error = threshold;
  pose_options.ransac.max_iterations = options_.pnp_iterations;
  pose_options.ransac.refine = options_.refine;
  return pose_options;
}

json TumProtocol::EstimateAt(double threshold, const WorldMatches& w, const Camera& camera,
                             const TumPair& pair, size_t num_matches) const {
  const AbsolutePoseReport report =
      EstimateAbsolutePose(w.points2d, w.points3d, camera, PoseOptionsAt(threshold));
  json est;
  est["ransac_th"] = threshold;
  est["ransac_success"] = report.success;
  est["ransac_inl"] = report.num_inliers;
  est["ransac_inl_final"] = report.num_inliers_final;
  est["ransac_inl%"] =
      num_matches == 0 ? 0.0 : static_cast<double>(report.num_inliers) / num_matches;
  if (!report.success) {
    est["abs_pose_error_R"] = nullptr;
    est["abs_pose_error_t"] = nullptr;
    est["center_error"] = nullptr;
    est["failure"] = report.failure;
    return est;
  }
  const AbsolutePoseErrors e = ComputeAbsolutePoseErrors(
      report.cam_from_world, report.translation_centered, report.origin, pair.cam_from_world);
  est["abs_pose_error_R"] = FiniteOrNull(e.rotation_deg);
  est["abs_pose_error_t"] = FiniteOrNull(e.translation);
  est["center_error"] = FiniteOrNull(e.center);
  const Eigen::Matrix3d& r = report.cam_from_world.rotation;
  est["R"] = {r(0, 0), r(0, 1), r(0, 2), r(1, 0), r(1, 1), r(1, 2), r(2, 0), r(2, 1), r(2, 2)};
  const Eigen::Vector3d& tw = report.cam_from_world.translation;
  est["t"] = {tw.x(), tw.y(), tw.z()};
  const Eigen::Vector3d c = report.origin - r.transpose() * report.translation_centered;
  est["center"] = {c.x(), c.y(), c.z()};
  return est;
}

json TumProtocol::EvaluatePair(int index, const MatchContext& matcher) const {
  const TumPair& pair = dataset_.pairs[index];
  if (!render_) {
    const PairMatches pm = MatchPair(index, matcher);
    return PairRecord(index, CameraOf(pair, pm), ToWorld(index, pm), pm);
  }
  const RenderRun run = MatchRendered(index, matcher);
  WorldMatches w;
  w.points2d = run.corr.image_points;
  w.points3d = run.corr.world_points;
  json rec = PairRecord(index, run.rendering.camera, w, run.corr.matches);
  rec["num_raw_matches"] = run.corr.matches.matches.size();
  const Rigid3d& prior = run.prior.cam_from_world;
  const Eigen::Vector3d c = prior.Center();
  json p;
  p["position_m"] = options_.prior_noise_m;
  p["rotation_deg"] = options_.prior_noise_deg;
  p["direction"] = Vector3Json(run.prior.direction);
  p["axis"] = Vector3Json(run.prior.axis);
  p["center"] = Vector3Json(c);
  rec["prior"] = p;
  const int visible = cv::countNonZero(run.rendering.valid);
  rec["render"] = {
      {"rounds", run.rounds},
      {"valid_fraction", static_cast<double>(visible) / run.rendering.valid.total()},
      {"crop", {run.corr.crop.x, run.corr.crop.y, run.corr.crop.width, run.corr.crop.height}},
      {"crop_scale", run.corr.scale},
      {"seconds", run.render_seconds}};
  // Rendering and matching the render are this pair's own work.
  if (WorkLedger* ledger = CurrentWorkLedger()) {
    ledger->AddOwn(run.render_seconds + run.match_seconds);
  }
  return rec;
}

json TumProtocol::PairRecord(int index, const Camera& camera, const WorldMatches& w,
                             const PairMatches& pm) const {
  const TumPair& pair = dataset_.pairs[index];
  std::vector<double> reproj;
  for (size_t k = 0; k < w.points3d.size(); ++k) {
    reproj.push_back(ReprojectionError(camera, pair.cam_from_world, w.points3d[k], w.points2d[k]));
  }
  json rec;
  rec["index"] = index;
  rec["line"] = pair.line;
  rec["facade"] = pair.facade_path;
  rec["image"] = pair.image_path;
  rec["num_keypoints0"] = pm.keypoints0.size();
  rec["num_keypoints1"] = pm.keypoints1.size();
  rec["num_keypoints"] = (pm.keypoints0.size() + pm.keypoints1.size()) / 2.0;
  rec["num_matches"] = w.points3d.size();
  for (double t : kPrecisionThresholds) {
    rec["prec@" + FormatThreshold(t) + "px"] = FractionBelow(reproj, t);
  }
  json by_threshold = json::array();
  for (double th : thresholds_) {
    by_threshold.push_back(EstimateAt(th, w, camera, pair, w.points3d.size()));
  }
  rec["by_threshold"] = std::move(by_threshold);
  return rec;
}

ProtocolSummary TumProtocol::Summarize(const std::vector<json>& records) const {
  // One flat record per pair and threshold.
  std::vector<std::vector<json>> per_threshold(thresholds_.size());
  for (const json& rec : records) {
    for (size_t ti = 0; ti < thresholds_.size(); ++ti) {
      json flat = rec;
      flat.erase("by_threshold");
      for (auto it = rec["by_threshold"][ti].begin(); it != rec["by_threshold"][ti].end(); ++it) {
        flat[it.key()] = it.value();
      }
      per_threshold[ti].push_back(std::move(flat));
    }
  }
  size_t best = 0;
  ProtocolSummary out;
  out.summary = SummarizeTum(per_threshold, thresholds_, &best);
  json& s = out.summary;
  s["estimator"] = options_.estimator;
  s["mapping"] = options_.mapping;
  s["pose_refinement"] = options_.refine;
  s["pnp_iterations"] = options_.pnp_iterations;
  s["pairs_file"] = dataset_.pairs_file;
  s["skipped_missing_images"] = dataset_.skipped_lines.size();
  s["skipped_facades"] = unmappable_.size();
  s["skipped_facade_pairs"] = skipped_facade_pairs_;
  s["reference"] = options_.reference;
  if (render_) {
    s["prior_noise_m"] = options_.prior_noise_m;
    s["prior_noise_deg"] = options_.prior_noise_deg;
    s["prior_seed"] = options_.prior_seed;
    s["render_scope"] = options_.render_scope;
    s["render_rounds"] = options_.render_rounds;
    s["render_max_side"] = render_max_side_;
    std::vector<double> seconds;
    for (const json& rec : records) seconds.push_back(rec["render"].value("seconds", 0.0));
    s["render_seconds_per_pair"] = Mean(seconds);
  }
  out.pairs = std::move(per_threshold[best]);
  return out;
}

// Green where the match's world point reprojects within 30 px of its
// camera pixel under the GT pose.
PairPicture TumProtocol::Picture(int index, const json& record, const json& /*summary*/,
                                 const MatchContext& matcher) const {
  const TumPair& pair = dataset_.pairs[index];
  PairPicture pic;
  if (render_) {
    const RenderRun run = MatchRendered(index, matcher);
    pic.rgb0 = run.rendering.image;
    pic.image1 = dataset_.CameraImagePath(pair);
    pic.matches.keypoints0 = run.corr.render_points;
    pic.matches.keypoints1 = run.corr.image_points;
    for (size_t i = 0; i < run.corr.image_points.size(); ++i) {
      pic.matches.matches.push_back({static_cast<int>(i), static_cast<int>(i), 1.0f});
    }
    pic.inlier = ReprojectionInlierFlags(run.corr.world_points, run.corr.image_points,
                                         run.rendering.camera, pair.cam_from_world, 30.0);
    pic.title = options_.method + "  pair " + std::to_string(index) + "  render at the prior";
    char m[128];
    std::snprintf(m, sizeof(m), "green: reprojection < 30 px with the GT pose; P@30px %.3f",
                  NumberOr(record, "prec@30px", 0.0));
    pic.metric = m;
    return pic;
  }
  pic.image0 = dataset_.FacadeImagePath(pair);
  pic.image1 = dataset_.CameraImagePath(pair);
  pic.matches = MatchPair(index, matcher);
  const Camera camera = CameraOf(pair, pic.matches);
  const WorldMatches w = ToWorld(index, pic.matches);
  pic.inlier = ReprojectionInlierFlags(w.points3d, w.points2d, camera, pair.cam_from_world, 30.0);
  pic.title = options_.method + "  pair " + std::to_string(index);
  char metric[128];
  std::snprintf(metric, sizeof(metric), "green: reprojection < 30 px with the GT pose; P@30px %.3f",
                NumberOr(record, "prec@30px", 0.0));
  pic.metric = metric;
  return pic;
}

}  // namespace

EvalResult RunTumEval(const TumEvalOptions& options) {
  const TumProtocol protocol(options);
  return RunEval(protocol, protocol.RunOptions());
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
