#include "citymatch/eval/megadepth_benchmark.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <sstream>

#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/timer.h"
#include "citymatch/datasets/calibrated_pairs.h"
#include "citymatch/estimation/relative_pose.h"
#include "citymatch/eval/metrics.h"
#include "citymatch/eval/text_table.h"
#include "citymatch/eval/pair_runner.h"
#include "citymatch/nn/weights.h"
#include "citymatch/image/image.h"

namespace citymatch {
namespace {

using nlohmann::json;

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kRadToDeg = 180.0 / M_PI;
const std::vector<double> kEpiThresholds = {1e-4, 5e-4, 1e-3};
const std::vector<std::string> kEpiKeys = {"epi_prec@1e-4", "epi_prec@5e-4", "epi_prec@1e-3"};
const std::vector<double> kAucThresholds = {5, 10, 20};

// JSON has no infinity: a failed estimate stores null, read back as +inf.
json Finite(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }
double ValueOr(const json& j, const char* key, double fallback) {
  return j.contains(key) && j[key].is_number() ? j[key].get<double>() : fallback;
}

json MatrixJson(const Eigen::Matrix3d& m) {
  return {m(0, 0), m(0, 1), m(0, 2), m(1, 0), m(1, 1), m(1, 2), m(2, 0), m(2, 1), m(2, 2)};
}

// Normalised image coordinates with the pinhole parameters only, as the
// reference Camera (it keeps fx fy cx cy).
Eigen::Vector2d Normalize(const Eigen::Vector2d& p, const Eigen::Matrix3d& K) {
  return Eigen::Vector2d((p.x() - K(0, 2)) / K(0, 0), (p.y() - K(1, 2)) / K(1, 1));
}

// numpy's round(x, 4): round half to even on x * 1e4.
double Round4(double x) { return std::nearbyint(x * 1e4) / 1e4; }

}  // namespace

std::string FormatMegaDepthThreshold(double th) {
  std::ostringstream ss;
  ss << th;
  return ss.str();
}

Eigen::Matrix3d EssentialFromPose(const Rigid3d& cam1_from_cam0) {
  const Eigen::Vector3d& t = cam1_from_cam0.translation;
  Eigen::Matrix3d tx;
  tx << 0, -t.z(), t.y(), t.z(), 0, -t.x(), -t.y(), t.x(), 0;
  return tx * cam1_from_cam0.rotation;
}

double SymmetricEpipolarDistance(const Eigen::Vector2d& x0, const Eigen::Vector2d& x1,
                                 const Eigen::Matrix3d& E) {
  const Eigen::Vector3d p0 = x0.homogeneous();
  const Eigen::Vector3d p1 = x1.homogeneous();
  const Eigen::Vector3d e_p0 = E * p0;
  const Eigen::Vector3d et_p1 = E.transpose() * p1;
  // The clamp keeps a point on the epipole from dividing by zero; the
  // reference clamps the squared norms at 1e-6.
  const double d0 = std::max(e_p0.x() * e_p0.x() + e_p0.y() * e_p0.y(), 1e-6);
  const double d1 = std::max(et_p1.x() * et_p1.x() + et_p1.y() * et_p1.y(), 1e-6);
  return std::abs(p1.dot(e_p0)) * (1.0 / std::sqrt(d0) + 1.0 / std::sqrt(d1)) / 2.0;
}

double TranslationAngleErrorFolded(const Eigen::Vector3d& t_est, const Eigen::Vector3d& t_gt) {
  const double n = std::max(t_est.norm() * t_gt.norm(), 1e-10);
  const double c = std::clamp(t_est.dot(t_gt) / n, -1.0, 1.0);
  const double e = std::acos(c) * kRadToDeg;
  return std::min(e, 180.0 - e);
}

Eigen::Matrix3d ScaleIntrinsics(const Eigen::Matrix3d& K, double scale_x, double scale_y) {
  Eigen::Matrix3d out = K;
  out.row(0) *= scale_x;
  out.row(1) *= scale_y;
  return out;
}

json EvaluateMegaDepthPair(const PairMatches& pm, const Eigen::Matrix3d& K0,
                           const Eigen::Matrix3d& K1, const Rigid3d& cam1_from_cam0,
                           const std::vector<double>& thresholds, const std::string& estimator) {
  const Eigen::Matrix3d k0 = ScaleIntrinsics(K0, pm.scale0_x, pm.scale0_y);
  const Eigen::Matrix3d k1 = ScaleIntrinsics(K1, pm.scale1_x, pm.scale1_y);
  std::vector<Eigen::Vector2d> pts0, pts1;
  pts0.reserve(pm.matches.size());
  pts1.reserve(pm.matches.size());
  for (const Match& m : pm.matches) {
    if (m.i0 < 0 || m.i1 < 0 || m.i0 >= static_cast<int>(pm.keypoints0.size()) ||
        m.i1 >= static_cast<int>(pm.keypoints1.size())) {
      ThrowError("a match index is out of range of the keypoints");
    }
    pts0.push_back(ToResizedResolution(pm.keypoints0[m.i0], pm.scale0_x, pm.scale0_y));
    pts1.push_back(ToResizedResolution(pm.keypoints1[m.i1], pm.scale1_x, pm.scale1_y));
  }

  const Eigen::Matrix3d E = EssentialFromPose(cam1_from_cam0);
  std::vector<double> epi;
  epi.reserve(pts0.size());
  for (size_t i = 0; i < pts0.size(); ++i) {
    epi.push_back(SymmetricEpipolarDistance(Normalize(pts0[i], k0), Normalize(pts1[i], k1), E));
  }

  json rec;
  rec["num_keypoints0"] = pm.keypoints0.size();
  rec["num_keypoints1"] = pm.keypoints1.size();
  rec["num_keypoints"] = (pm.keypoints0.size() + pm.keypoints1.size()) / 2.0;
  rec["num_matches"] = pm.matches.size();
  for (size_t i = 0; i < kEpiThresholds.size(); ++i) {
    rec[kEpiKeys[i]] = FractionBelow(epi, kEpiThresholds[i]);
  }

  json poses = json::object();
  for (double th : thresholds) {
    RelativePoseOptions po;
    po.estimator = estimator;
    po.ransac_threshold_px = th;
    Timer timer;
    const RelativePoseReport report = EstimateRelativePose(pts0, pts1, k0, k1, po);
    json p;
    p["ransac_th"] = th;
    p["success"] = report.success;
    if (report.success) {
      const double e_r = RotationErrorDeg(report.cam1_from_cam0.rotation, cam1_from_cam0.rotation);
      const double e_t = TranslationAngleErrorFolded(report.cam1_from_cam0.translation,
                                                     cam1_from_cam0.translation);
      p["rotation_error"] = Finite(e_r);
      p["translation_error"] = Finite(e_t);
      p["rel_pose_error"] = Finite(std::max(e_r, e_t));
      p["ransac_inl"] = report.num_inliers;
      p["ransac_inl%"] = static_cast<double>(report.num_inliers) / pts0.size();
      p["R"] = MatrixJson(report.cam1_from_cam0.rotation);
      const Eigen::Vector3d& t = report.cam1_from_cam0.translation;
      p["t"] = {t.x(), t.y(), t.z()};
    } else {
      // The reference's failure values: infinite error, no inliers.
      p["rotation_error"] = nullptr;
      p["translation_error"] = nullptr;
      p["rel_pose_error"] = nullptr;
      p["ransac_inl"] = 0;
      p["ransac_inl%"] = 0.0;
      p["failure"] = report.failure;
    }
    p["time_pose_s"] = timer.ElapsedSeconds();
    poses[FormatMegaDepthThreshold(th)] = p;
  }
  rec["poses"] = poses;
  return rec;
}

const std::vector<std::string>& MegaDepthSummaryKeys() {
  static const std::vector<std::string> kKeys = {"method",
                                                 "estimator",
                                                 "ransac_th",
                                                 "best_ransac_th",
                                                 "num_pairs",
                                                 "rel_pose_error@5deg",
                                                 "rel_pose_error@10deg",
                                                 "rel_pose_error@20deg",
                                                 "rel_pose_error_mAA",
                                                 "mepi_prec@1e-4",
                                                 "mepi_prec@5e-4",
                                                 "mepi_prec@1e-3",
                                                 "mnum_keypoints",
                                                 "mnum_matches",
                                                 "mransac_inl",
                                                 "mransac_inl%",
                                                 "mrel_pose_error",
                                                 "time_per_pair_s"};
  return kKeys;
}

json SummarizeMegaDepth(const std::vector<json>& records, const std::vector<double>& thresholds) {
  json s;
  s["num_pairs"] = records.size();
  for (size_t i = 0; i < kEpiKeys.size(); ++i) {
    std::vector<double> v;
    for (const json& r : records) v.push_back(ValueOr(r, kEpiKeys[i].c_str(), 0.0));
    s["m" + kEpiKeys[i]] = Mean(v);
  }
  {
    std::vector<double> kp, matches, time;
    for (const json& r : records) {
      kp.push_back(ValueOr(r, "num_keypoints", 0.0));
      matches.push_back(ValueOr(r, "num_matches", 0.0));
      time.push_back(ValueOr(r, "time_s", 0.0));
    }
    s["mnum_keypoints"] = Mean(kp);
    s["mnum_matches"] = Mean(matches);
    s["time_per_pair_s"] = Mean(time);
  }
  if (thresholds.empty()) return s;

  struct PerThreshold {
    std::vector<double> aucs;
    double maa = 0.0;
    double maa_rounded = 0.0;
    std::vector<double> errors, inl, inl_ratio;
  };
  std::vector<PerThreshold> per(thresholds.size());
  size_t best = 0;
  for (size_t ti = 0; ti < thresholds.size(); ++ti) {
    PerThreshold& pt = per[ti];
    const std::string key = FormatMegaDepthThreshold(thresholds[ti]);
    for (const json& r : records) {
      const json* p = nullptr;
      if (r.contains("poses") && r["poses"].contains(key)) p = &r["poses"][key];
      pt.errors.push_back(p ? ValueOr(*p, "rel_pose_error", kInf) : kInf);
      pt.inl.push_back(p ? ValueOr(*p, "ransac_inl", 0.0) : 0.0);
      pt.inl_ratio.push_back(p ? ValueOr(*p, "ransac_inl%", 0.0) : 0.0);
    }
    pt.aucs = ErrorAuc(pt.errors, kAucThresholds);
    for (double a : pt.aucs) {
      pt.maa += a / pt.aucs.size();
      pt.maa_rounded += Round4(a) / pt.aucs.size();
    }
    if (pt.maa_rounded > per[best].maa_rounded) best = ti;
  }
  const PerThreshold& b = per[best];
  for (size_t i = 0; i < kAucThresholds.size(); ++i) {
    s["rel_pose_error@" + FormatMegaDepthThreshold(kAucThresholds[i]) + "deg"] = b.aucs[i];
  }
  s["rel_pose_error_mAA"] = b.maa;
  s["mransac_inl"] = Median(b.inl);
  s["mransac_inl%"] = Median(b.inl_ratio);
  // Median of errors with +inf failures: Median sorts, so inf stays on top.
  s["mrel_pose_error"] = Finite(Median(b.errors));
  s["best_ransac_th"] = thresholds[best];
  if (thresholds.size() > 1) {
    json sweep = json::object();
    for (size_t ti = 0; ti < thresholds.size(); ++ti) {
      sweep[FormatMegaDepthThreshold(thresholds[ti])] = per[ti].maa;
    }
    s["sweep_rel_pose_error_mAA"] = sweep;
  }
  return s;
}

MethodOptions MegaDepthMethodOptions(const MegaDepthEvalOptions& options) {
  MethodOptions mo;
  mo.resize = options.resize < 0 ? ReferenceResize(options.method, "megadepth") : options.resize;
  mo.settings = options.method_settings;
  mo.resize_side = ResizeSide::kLong;
  mo.max_keypoints = 2048;
  mo.black_white_mask = false;  // photos, not textures with black padding
  return mo;
}

std::vector<PairPicture> MegaDepthPairPictures(const MegaDepthEvalOptions& options, int n,
                                               double th) {
  CalibratedPairsDataset dataset = LoadCalibratedPairs(options.data_dir, options.pairs);
  const MethodOptions mo = MegaDepthMethodOptions(options);
  const std::unique_ptr<Method> method = CreateMethod(options.method, mo);
  FeatureCache cache(options.cache_dir,
                     MethodConfigString(options.method, mo));
  std::vector<PairPicture> out;
  for (int i = 0; i < std::min<int>(n, dataset.pairs.size()); ++i) {
    const CalibratedPair& pair = dataset.pairs[i];
    PairPicture pic;
    pic.image0 = dataset.ImagePath(pair.name0);
    pic.image1 = dataset.ImagePath(pair.name1);
    pic.matches = MatchImagePair(*method, cache, pic.image0, pic.image1);
    const PairMatches& pm = pic.matches;
    std::vector<Eigen::Vector2d> pts0, pts1;
    for (const Match& m : pm.matches) {
      pts0.push_back(ToResizedResolution(pm.keypoints0[m.i0], pm.scale0_x, pm.scale0_y));
      pts1.push_back(ToResizedResolution(pm.keypoints1[m.i1], pm.scale1_x, pm.scale1_y));
    }
    RelativePoseOptions po;
    po.estimator = options.estimator;
    po.ransac_threshold_px = th;
    const RelativePoseReport r =
        EstimateRelativePose(pts0, pts1, ScaleIntrinsics(pair.K0, pm.scale0_x, pm.scale0_y),
                             ScaleIntrinsics(pair.K1, pm.scale1_x, pm.scale1_y), po);
    pic.inlier.assign(pm.matches.size(), false);
    for (size_t k = 0; k < r.inlier_mask.size() && k < pic.inlier.size(); ++k) {
      pic.inlier[k] = r.inlier_mask[k] != 0;
    }
    pic.title = options.method + "  " + pair.name0 + " - " + pair.name1;
    pic.metric = "green: essential-matrix inliers at " + FormatMegaDepthThreshold(th) + " px";
    out.push_back(std::move(pic));
  }
  return out;
}

MegaDepthEvalResult RunMegaDepthEval(const MegaDepthEvalOptions& options) {
  CheckRelativePoseEstimator(options.estimator);
  if (!(options.ransac_th > 0) && options.ransac_th != -1) {
    ThrowError("--ransac-th must be > 0, or -1 for the sweep; got " +
               FormatMegaDepthThreshold(options.ransac_th));
  }
  CalibratedPairsDataset dataset = LoadCalibratedPairs(options.data_dir, options.pairs);
  if (options.max_pairs > 0 && static_cast<int>(dataset.pairs.size()) > options.max_pairs) {
    dataset.pairs.resize(options.max_pairs);
  }
  if (dataset.pairs.empty()) ThrowError(dataset.pairs_file + ": no pairs to evaluate");

  const MethodOptions mo = MegaDepthMethodOptions(options);
  const std::unique_ptr<Method> method = CreateMethod(options.method, mo);
  if (method->needs_ground_truth()) {
    ThrowError("method " + options.method + " needs facade ground truth; not usable on " +
               "calibrated pairs");
  }
  const std::vector<double> thresholds = options.ransac_th == -1
                                             ? RelativePoseSweepThresholds()
                                             : std::vector<double>{options.ransac_th};

  const std::string method_config = MethodConfigString(options.method, mo);
  std::string config =
      "megadepth1500|" + method_config + "|estimator=" + options.estimator + "|th=";
  for (double th : thresholds) config += FormatMegaDepthThreshold(th) + ",";
  config += "|pairs=" + HashHex(FormatCalibratedPairs(dataset.pairs));
  for (const CalibratedPair& p : dataset.pairs) config += "|" + p.name0 + "," + p.name1;

  FeatureCache cache(options.cache_dir,
                     method_config);

  auto evaluate = [&](int i) -> json {
    const CalibratedPair& pair = dataset.pairs[i];
    const std::string path0 = dataset.ImagePath(pair.name0);
    const std::string path1 = dataset.ImagePath(pair.name1);
    const PairMatches pm = MatchImagePair(*method, cache, path0, path1);
    json rec;
    try {
      rec = EvaluateMegaDepthPair(pm, pair.K0, pair.K1, pair.cam1_from_cam0, thresholds,
                                  options.estimator);
    } catch (const Error& e) {
      ThrowInputError(dataset.pairs_file, pair.line, e.what());
    }
    rec["index"] = i;
    rec["line"] = pair.line;
    rec["name0"] = pair.name0;
    rec["name1"] = pair.name1;
    rec["time_extract_s"] = pm.extract_seconds;
    rec["time_match_s"] = pm.match_seconds;
    rec["time_s"] = pm.extract_seconds + pm.match_seconds;
    return rec;
  };

  PairRunnerOptions ro;
  ro.label = "eval megadepth1500 " + options.method;
  ro.out_dir = options.out_dir;
  ro.config = config;
  ro.jobs = options.jobs;
  ro.overwrite = options.overwrite;
  ro.progress = options.progress;
  std::vector<json> records = RunPairs(static_cast<int>(dataset.pairs.size()), evaluate, ro);

  const json summary = SummarizeMegaDepth(records, thresholds);
  json ordered;
  ordered["method"] = options.method;
  AddWeightsProvenance(options.method, mo.settings, &ordered);
  ordered["estimator"] = options.estimator;
  ordered["ransac_th"] = options.ransac_th;
  for (const std::string& key : MegaDepthSummaryKeys()) {
    if (!ordered.contains(key) && summary.contains(key)) ordered[key] = summary[key];
  }
  for (auto it = summary.begin(); it != summary.end(); ++it) {
    if (!ordered.contains(it.key())) ordered[it.key()] = it.value();
  }
  ordered["resize"] = mo.resize;
  ordered["max_keypoints"] = mo.max_keypoints;
  if (!mo.settings.empty()) ordered["settings"] = mo.settings;
  ordered["pairs_file"] = dataset.pairs_file;
  {
    std::vector<double> te, tm;
    for (const json& r : records) {
      te.push_back(ValueOr(r, "time_extract_s", 0.0));
      tm.push_back(ValueOr(r, "time_match_s", 0.0));
    }
    ordered["time_extract_per_pair_s"] = Mean(te);
    ordered["time_match_per_pair_s"] = Mean(tm);
  }

  // pairs.jsonl carries the best threshold's pose values at the top level
  // beside the full per-threshold objects.
  const std::string best_key =
      FormatMegaDepthThreshold(summary.value("best_ransac_th", thresholds.front()));
  for (json& r : records) {
    if (!r.contains("poses") || !r["poses"].contains(best_key)) continue;
    const json& p = r["poses"][best_key];
    for (const char* k : {"ransac_th", "rotation_error", "translation_error", "rel_pose_error",
                          "ransac_inl", "ransac_inl%"}) {
      if (p.contains(k)) r[k] = p[k];
    }
  }

  MegaDepthEvalResult result;
  result.summary = ordered;
  result.pairs = records;
  if (!options.out_dir.empty()) {
    CreateDirectories(options.out_dir);
    std::string lines;
    for (const json& r : records) lines += r.dump() + "\n";
    WriteFileAtomic(JoinPath(options.out_dir, "pairs.jsonl"), lines);
    WriteFileAtomic(JoinPath(options.out_dir, "summary.json"), ordered.dump(2) + "\n");
  }
  return result;
}

std::string FormatMegaDepthTable(const std::vector<json>& summaries) {
  return FormatSummaryTable({{"method", "method"},
                             {"estimator", "estimator"},
                             {"num_pairs", "pairs"},
                             {"rel_pose_error@5deg", "AUC@5"},
                             {"rel_pose_error@10deg", "AUC@10"},
                             {"rel_pose_error@20deg", "AUC@20"},
                             {"rel_pose_error_mAA", "mAA"},
                             {"best_ransac_th", "th", "%g"},
                             {"mepi_prec@1e-4", "P@1e-4"},
                             {"mepi_prec@5e-4", "P@5e-4"},
                             {"mepi_prec@1e-3", "P@1e-3"},
                             {"mnum_keypoints", "kp", "%.1f"},
                             {"mnum_matches", "matches", "%.1f"},
                             {"mransac_inl", "inl", "%.1f"},
                             {"mransac_inl%", "inl%", "%.3f"},
                             {"time_per_pair_s", "s/pair", "%.3f"}},
                            summaries);
}

}  // namespace citymatch
