#include "citymatch/eval/megadepth_benchmark.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <sstream>

#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/hash.h"
#include "citymatch/core/timer.h"
#include "citymatch/datasets/calibrated_pairs.h"
#include "citymatch/estimation/relative_pose.h"
#include "citymatch/eval/metrics.h"
#include "citymatch/eval/record_util.h"
#include "citymatch/eval/text_table.h"
#include "citymatch/geometry/epipolar.h"
#include "citymatch/image/image.h"

namespace citymatch {
namespace {

using nlohmann::json;

constexpr double kInf = std::numeric_limits<double>::infinity();
const std::vector<double> kEpiThresholds = {1e-4, 5e-4, 1e-3};
const std::vector<std::string> kEpiKeys = {"epi_prec@1e-4", "epi_prec@5e-4", "epi_prec@1e-3"};
const std::vector<double> kAucThresholds = {5, 10, 20};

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

json EvaluateMegaDepthPair(const PairMatches& pm, const Eigen::Matrix3d& K0,
                           const Eigen::Matrix3d& K1, const Rigid3d& cam1_from_cam0,
                           const std::vector<double>& thresholds, RobustEstimator estimator) {
  const Eigen::Matrix3d k0 = ScaleIntrinsics(K0, pm.scale0_x, pm.scale0_y);
  const Eigen::Matrix3d k1 = ScaleIntrinsics(K1, pm.scale1_x, pm.scale1_y);
  std::vector<Eigen::Vector2d> pts0, pts1;
  ResizedMatchPoints(pm, nullptr, &pts0, &pts1);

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
    po.ransac.estimator = estimator;
    po.ransac.max_error = th;
    Timer timer;
    const RelativePoseReport report = EstimateRelativePose(pts0, pts1, k0, k1, po);
    json p;
    p["ransac_th"] = th;
    p["success"] = report.success;
    if (report.success) {
      const double e_r = RotationErrorDeg(report.cam1_from_cam0.rotation, cam1_from_cam0.rotation);
      const double e_t = TranslationAngleErrorFolded(report.cam1_from_cam0.translation,
                                                     cam1_from_cam0.translation);
      p["rotation_error"] = FiniteOrNull(e_r);
      p["translation_error"] = FiniteOrNull(e_t);
      p["rel_pose_error"] = FiniteOrNull(std::max(e_r, e_t));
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
    poses[FormatThreshold(th)] = p;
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
    for (const json& r : records) v.push_back(NumberOr(r, kEpiKeys[i].c_str(), 0.0));
    s["m" + kEpiKeys[i]] = Mean(v);
  }
  {
    std::vector<double> kp, matches;
    for (const json& r : records) {
      kp.push_back(NumberOr(r, "num_keypoints", 0.0));
      matches.push_back(NumberOr(r, "num_matches", 0.0));
    }
    s["mnum_keypoints"] = Mean(kp);
    s["mnum_matches"] = Mean(matches);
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
    const std::string key = FormatThreshold(thresholds[ti]);
    for (const json& r : records) {
      const json* p = nullptr;
      if (r.contains("poses") && r["poses"].contains(key)) p = &r["poses"][key];
      pt.errors.push_back(p ? NumberOr(*p, "rel_pose_error", kInf) : kInf);
      pt.inl.push_back(p ? NumberOr(*p, "ransac_inl", 0.0) : 0.0);
      pt.inl_ratio.push_back(p ? NumberOr(*p, "ransac_inl%", 0.0) : 0.0);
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
    s["rel_pose_error@" + FormatThreshold(kAucThresholds[i]) + "deg"] = b.aucs[i];
  }
  s["rel_pose_error_mAA"] = b.maa;
  s["mransac_inl"] = Median(b.inl);
  s["mransac_inl%"] = Median(b.inl_ratio);
  // Median of errors with +inf failures: Median sorts, so inf stays on top.
  s["mrel_pose_error"] = FiniteOrNull(Median(b.errors));
  s["best_ransac_th"] = thresholds[best];
  if (thresholds.size() > 1) {
    json sweep = json::object();
    for (size_t ti = 0; ti < thresholds.size(); ++ti) {
      sweep[FormatThreshold(thresholds[ti])] = per[ti].maa;
    }
    s["sweep_rel_pose_error_mAA"] = sweep;
  }
  return s;
}

namespace {

class MegaDepthProtocol : public Protocol {
 public:
  explicit MegaDepthProtocol(const MegaDepthEvalOptions& options) : options_(options) {
    estimator_ = ParseRobustEstimator(options.estimator);
    if (!(options.ransac_th > 0) && options.ransac_th != -1) {
      ThrowError("--ransac-th must be > 0, or -1 for the sweep; got " +
                 FormatThreshold(options.ransac_th));
    }
    dataset_ = LoadCalibratedPairs(options.data_dir, options.pairs);
    if (options.max_pairs > 0 && static_cast<int>(dataset_.pairs.size()) > options.max_pairs) {
      dataset_.pairs.resize(options.max_pairs);
    }
    if (dataset_.pairs.empty()) ThrowError(dataset_.pairs_file + ": no pairs to evaluate");
    thresholds_ = options.ransac_th == -1 ? RelativePoseSweepThresholds()
                                          : std::vector<double>{options.ransac_th};
  }
  Benchmark benchmark() const override { return Benchmark::kMegadepth1500; }
  int NumPairs() const override { return static_cast<int>(dataset_.pairs.size()); }

  std::string RecordConfig() const override {
    std::string config = "estimator=" + options_.estimator + "|th=";
    for (double th : thresholds_) config += FormatThreshold(th) + ",";
    // Each pair's line and images key its record (PairKey, PairInputFiles).
    return config + "|pairs=" + dataset_.pairs_file;
  }
  std::string PairKey(int i) const override { return FormatCalibratedPairs({dataset_.pairs[i]}); }
  std::vector<std::string> PairInputFiles(int i) const override {
    const CalibratedPair& pair = dataset_.pairs[i];
    return {dataset_.ImagePath(pair.name0), dataset_.ImagePath(pair.name1)};
  }

  bool PairImages(int i, std::string* path0, std::string* path1) const override {
    *path0 = dataset_.ImagePath(dataset_.pairs[i].name0);
    *path1 = dataset_.ImagePath(dataset_.pairs[i].name1);
    return true;
  }

  json EvaluatePair(int i, const MatchContext& matcher) const override {
    const CalibratedPair& pair = dataset_.pairs[i];
    const PairMatches pm =
        matcher.Match(i, dataset_.ImagePath(pair.name0), dataset_.ImagePath(pair.name1));
    json rec;
    try {
      rec =
          EvaluateMegaDepthPair(pm, pair.K0, pair.K1, pair.cam1_from_cam0, thresholds_, estimator_);
    } catch (const Error& e) {
      ThrowInputError(dataset_.pairs_file, pair.line, e.what());
    }
    rec["index"] = i;
    rec["line"] = pair.line;
    rec["name0"] = pair.name0;
    rec["name1"] = pair.name1;
    return rec;
  }

  // pairs.jsonl carries the best threshold's pose values at the top level
  // beside the full per-threshold objects.
  ProtocolSummary Summarize(const std::vector<json>& records) const override {
    ProtocolSummary out;
    out.summary = SummarizeMegaDepth(records, thresholds_);
    const std::string best_key =
        FormatThreshold(out.summary.value("best_ransac_th", thresholds_.front()));
    out.summary["estimator"] = options_.estimator;
    out.summary["ransac_th"] = options_.ransac_th;  // as given: -1 for the sweep
    out.summary["pairs_file"] = dataset_.pairs_file;
    out.pairs = records;
    for (json& r : out.pairs) {
      if (!r.contains("poses") || !r["poses"].contains(best_key)) continue;
      const json& p = r["poses"][best_key];
      for (const char* k : {"ransac_th", "rotation_error", "translation_error", "rel_pose_error",
                            "ransac_inl", "ransac_inl%"}) {
        if (p.contains(k)) r[k] = p[k];
      }
    }
    return out;
  }

  PairPicture Picture(int i, const json& /*record*/, const json& summary,
                      const MatchContext& matcher) const override {
    const CalibratedPair& pair = dataset_.pairs[i];
    const double th = ReportedThreshold(summary);
    PairPicture pic;
    pic.image0 = dataset_.ImagePath(pair.name0);
    pic.image1 = dataset_.ImagePath(pair.name1);
    pic.matches = matcher.Match(i, pic.image0, pic.image1);
    const PairMatches& pm = pic.matches;
    std::vector<Eigen::Vector2d> pts0, pts1;
    ResizedMatchPoints(pm, nullptr, &pts0, &pts1);
    RelativePoseOptions po;
    po.ransac.estimator = estimator_;
    po.ransac.max_error = th;
    const RelativePoseReport r =
        EstimateRelativePose(pts0, pts1, ScaleIntrinsics(pair.K0, pm.scale0_x, pm.scale0_y),
                             ScaleIntrinsics(pair.K1, pm.scale1_x, pm.scale1_y), po);
    pic.inlier.assign(pm.matches.size(), false);
    for (size_t k = 0; k < r.inlier_mask.size() && k < pic.inlier.size(); ++k) {
      pic.inlier[k] = r.inlier_mask[k] != 0;
    }
    pic.title = options_.method + "  " + pair.name0 + " - " + pair.name1;
    pic.metric = "green: essential-matrix inliers at " + FormatThreshold(th) + " px";
    return pic;
  }

 private:
  MegaDepthEvalOptions options_;
  RobustEstimator estimator_;
  CalibratedPairsDataset dataset_;
  std::vector<double> thresholds_;
};

}  // namespace

EvalResult RunMegaDepthEval(const MegaDepthEvalOptions& options) {
  const MegaDepthProtocol protocol(options);
  return RunEval(protocol, options);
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
