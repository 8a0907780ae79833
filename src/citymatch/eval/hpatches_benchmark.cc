#include "citymatch/eval/hpatches_benchmark.h"

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <sstream>

#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/hash.h"
#include "citymatch/core/timer.h"
#include "citymatch/datasets/hpatches.h"
#include "citymatch/estimation/homography.h"
#include "citymatch/eval/metrics.h"
#include "citymatch/eval/record_util.h"
#include "citymatch/eval/text_table.h"
#include "citymatch/image/image.h"

namespace citymatch {
namespace {

using nlohmann::json;

constexpr double kInf = std::numeric_limits<double>::infinity();
const std::vector<double> kAucThresholds = {1, 3, 5};

}  // namespace

const std::vector<double>& HPatchesSweepThresholds() {
  static const std::vector<double> kThresholds = {0.5, 1.0, 1.5, 2.0, 2.5, 3.0};
  return kThresholds;
}

namespace {

// The matches of a pair in image-0 keypoint order (glue-factory holds them
// as matches0 and extracts them in that order; RANSAC's sampling depends on
// it), in the resized images' pixels.
void OrderedPoints(const PairMatches& pm, std::vector<size_t>* order,
                   std::vector<Eigen::Vector2d>* pts0, std::vector<Eigen::Vector2d>* pts1) {
  order->resize(pm.matches.size());
  for (size_t k = 0; k < order->size(); ++k) (*order)[k] = k;
  std::stable_sort(order->begin(), order->end(),
                   [&](size_t a, size_t b) { return pm.matches[a].i0 < pm.matches[b].i0; });
  ResizedMatchPoints(pm, order, pts0, pts1);
}

}  // namespace

json EvaluateHPatchesPair(const PairMatches& pm, const Eigen::Matrix3d& query_from_reference,
                          int width0, int height0, const HPatchesPairOptions& options) {
  const Eigen::Matrix3d h_gt =
      ResizeHomography(query_from_reference, pm.scale0_x, pm.scale0_y, pm.scale1_x, pm.scale1_y);
  // glue-factory's image_size is the size of the resized tensor.
  const int resized_w0 = static_cast<int>(std::lround(width0 * pm.scale0_x));
  const int resized_h0 = static_cast<int>(std::lround(height0 * pm.scale0_y));

  std::vector<size_t> order;
  std::vector<Eigen::Vector2d> pts0, pts1;
  OrderedPoints(pm, &order, &pts0, &pts1);
  std::vector<double> weights, errors;
  for (size_t k = 0; k < order.size(); ++k) {
    weights.push_back(pm.matches[order[k]].score);
    errors.push_back(SymmetricHomographyError(h_gt, pts0[k], pts1[k]));
  }

  json rec;
  rec["num_keypoints0"] = pm.keypoints0.size();
  rec["num_keypoints1"] = pm.keypoints1.size();
  rec["num_keypoints"] = (pm.keypoints0.size() + pm.keypoints1.size()) / 2.0;
  rec["num_matches"] = pm.matches.size();
  rec["prec@1px"] = FractionBelow(errors, 1.0);
  rec["prec@3px"] = FractionBelow(errors, 3.0);
  rec["image0_size"] = {resized_w0, resized_h0};

  const HomographyReport dlt = EstimateHomographyDlt(pts0, pts1, weights);
  rec["H_error_dlt"] = FiniteOrNull(
      dlt.success ? HomographyCornerError(dlt.image1_from_image0, h_gt, resized_w0, resized_h0)
                  : kInf);

  json ransac = json::object();
  for (double th : options.thresholds) {
    HomographyOptions ho;
    ho.ransac.estimator = options.estimator;
    ho.ransac.max_error = th;
    const HomographyReport r = EstimateHomographyRobust(pts0, pts1, ho);
    json t;
    t["H_error_ransac"] = FiniteOrNull(
        r.success ? HomographyCornerError(r.image1_from_image0, h_gt, resized_w0, resized_h0)
                  : kInf);
    t["ransac_inl"] = r.num_inliers;
    t["ransac_inl%"] = static_cast<double>(r.num_inliers) / std::max<size_t>(pm.matches.size(), 1);
    t["ransac_success"] = r.success;
    ransac[FormatThreshold(th)] = t;
  }
  rec["ransac"] = ransac;
  return rec;
}

const std::vector<std::string>& HPatchesSummaryKeys() {
  static const std::vector<std::string> kKeys = {"method",
                                                 "estimator",
                                                 "ransac_th",
                                                 "best_ransac_th",
                                                 "num_pairs",
                                                 "H_error_ransac@1px",
                                                 "H_error_ransac@3px",
                                                 "H_error_ransac@5px",
                                                 "H_error_ransac_mAA",
                                                 "H_error_dlt@1px",
                                                 "H_error_dlt@3px",
                                                 "H_error_dlt@5px",
                                                 "H_error_dlt_mAA",
                                                 "mprec@1px",
                                                 "mprec@3px",
                                                 "mnum_keypoints",
                                                 "mnum_matches",
                                                 "mransac_inl",
                                                 "mransac_inl%",
                                                 "mH_error_ransac",
                                                 "mH_error_dlt",
                                                 "time_per_pair_s"};
  return kKeys;
}

json SummarizeHPatches(const std::vector<json>& records, const std::vector<double>& thresholds) {
  if (thresholds.empty()) ThrowError("SummarizeHPatches needs at least one threshold");
  json s = json::object();
  s["num_pairs"] = records.size();

  std::vector<double> prec1, prec3, kps, matches, dlt;
  for (const json& r : records) {
    prec1.push_back(NumberOr(r, "prec@1px", 0));
    prec3.push_back(NumberOr(r, "prec@3px", 0));
    kps.push_back(NumberOr(r, "num_keypoints", 0));
    matches.push_back(NumberOr(r, "num_matches", 0));
    dlt.push_back(NumberOr(r, "H_error_dlt", kInf));
  }

  // Per threshold: AUCs of the RANSAC corner error and their mean (mAA).
  size_t best = 0;
  double best_maa = -1.0;
  std::vector<std::vector<double>> aucs(thresholds.size());
  std::vector<double> maas(thresholds.size());
  for (size_t ti = 0; ti < thresholds.size(); ++ti) {
    const std::string key = FormatThreshold(thresholds[ti]);
    std::vector<double> err;
    for (const json& r : records) {
      const json empty = json::object();
      const json& t = r.contains("ransac") && r["ransac"].contains(key) ? r["ransac"][key] : empty;
      err.push_back(NumberOr(t, "H_error_ransac", kInf));
    }
    aucs[ti] = ErrorAuc(err, kAucThresholds);
    maas[ti] = Mean(aucs[ti]);
    // Strictly greater: ties keep the first threshold, as Python's max().
    if (maas[ti] > best_maa) {
      best_maa = maas[ti];
      best = ti;
    }
  }
  const std::string best_key = FormatThreshold(thresholds[best]);
  std::vector<double> ransac_err, inl, inl_ratio;
  for (const json& r : records) {
    const json empty = json::object();
    const json& t =
        r.contains("ransac") && r["ransac"].contains(best_key) ? r["ransac"][best_key] : empty;
    ransac_err.push_back(NumberOr(t, "H_error_ransac", kInf));
    inl.push_back(NumberOr(t, "ransac_inl", 0));
    inl_ratio.push_back(NumberOr(t, "ransac_inl%", 0));
  }

  s["ransac_th"] = thresholds[best];
  if (thresholds.size() > 1) s["best_ransac_th"] = thresholds[best];
  for (size_t i = 0; i < kAucThresholds.size(); ++i) {
    s["H_error_ransac@" + FormatThreshold(kAucThresholds[i]) + "px"] = aucs[best][i];
  }
  s["H_error_ransac_mAA"] = maas[best];
  const std::vector<double> dlt_aucs = ErrorAuc(dlt, kAucThresholds);
  for (size_t i = 0; i < kAucThresholds.size(); ++i) {
    s["H_error_dlt@" + FormatThreshold(kAucThresholds[i]) + "px"] = dlt_aucs[i];
  }
  s["H_error_dlt_mAA"] = Mean(dlt_aucs);
  s["mprec@1px"] = Median(prec1);
  s["mprec@3px"] = Median(prec3);
  s["mnum_keypoints"] = Median(kps);
  s["mnum_matches"] = Median(matches);
  s["mransac_inl"] = Median(inl);
  s["mransac_inl%"] = Median(inl_ratio);
  s["mH_error_ransac"] = FiniteOrNull(Median(ransac_err));
  // A failed DLT (fewer than 4 matches) is glue-factory's corner error of an
  // all-inf homography, NaN, and np.median of anything with a NaN is NaN.
  const bool dlt_failed =
      std::any_of(dlt.begin(), dlt.end(), [](double e) { return !std::isfinite(e); });
  s["mH_error_dlt"] = dlt_failed ? json() : FiniteOrNull(Median(dlt));
  if (thresholds.size() > 1) {
    json sweep = json::object();
    for (size_t ti = 0; ti < thresholds.size(); ++ti) {
      sweep[FormatThreshold(thresholds[ti])] = maas[ti];
    }
    s["sweep_H_error_ransac_mAA"] = sweep;
  }
  return s;
}

namespace {

class HPatchesProtocol : public Protocol {
 public:
  explicit HPatchesProtocol(const HPatchesEvalOptions& options) : options_(options) {
    if (!(options.ransac_th > 0) && options.ransac_th != -1) {
      ThrowError("--ransac-th must be > 0, or -1 for the sweep; got " +
                 FormatThreshold(options.ransac_th));
    }
    pair_options_.estimator = ParseRobustEstimator(options.estimator);
    pair_options_.thresholds = options.ransac_th == -1 ? HPatchesSweepThresholds()
                                                       : std::vector<double>{options.ransac_th};
    pairs_ = ListHPatchesPairs(options.data_dir, options.subset);
    if (options.max_pairs > 0 && static_cast<int>(pairs_.size()) > options.max_pairs) {
      pairs_.resize(options.max_pairs);
    }
  }
  Benchmark benchmark() const override { return Benchmark::kHpatches; }
  int NumPairs() const override { return static_cast<int>(pairs_.size()); }

  // The GT enters through the file list and the homography values.
  std::string RecordConfig() const override {
    std::ostringstream config;
    config << "estimator=" << options_.estimator << "|thresholds=";
    for (double t : pair_options_.thresholds) config << FormatThreshold(t) << ",";
    config << "|subset=" << (options_.subset.empty() ? "all" : options_.subset);
    return config.str();
  }
  // The GT enters as the homography values and its file's content.
  std::string PairKey(int i) const override {
    const HPatchesPair& p = pairs_[i];
    std::ostringstream key;
    key.precision(17);
    key << p.name() << ":";
    for (int k = 0; k < 9; ++k) key << p.query_from_reference(k / 3, k % 3) << " ";
    return key.str();
  }
  std::vector<std::string> PairInputFiles(int i) const override {
    const HPatchesPair& p = pairs_[i];
    std::vector<std::string> files = {p.image0_path, p.image1_path};
    if (!p.homography_path.empty()) files.push_back(p.homography_path);
    return files;
  }

  bool PairImages(int i, std::string* path0, std::string* path1) const override {
    *path0 = pairs_[i].image0_path;
    *path1 = pairs_[i].image1_path;
    return true;
  }

  json EvaluatePair(int i, const MatchContext& matcher) const override {
    const HPatchesPair& pair = pairs_[i];
    const PairMatches pm = matcher.Match(i, pair.image0_path, pair.image1_path);
    json rec;
    rec["index"] = i;
    rec["name"] = pair.name();
    rec["sequence"] = pair.sequence;
    rec["query"] = pair.query;
    rec.update(
        EvaluateHPatchesPair(pm, pair.query_from_reference, pm.width0, pm.height0, pair_options_));
    return rec;
  }

  ProtocolSummary Summarize(const std::vector<json>& records) const override {
    ProtocolSummary out;
    out.summary = SummarizeHPatches(records, pair_options_.thresholds);
    out.summary["estimator"] = options_.estimator;
    out.summary["ransac_thresholds"] = pair_options_.thresholds;
    out.summary["subset"] = options_.subset.empty() ? "all" : options_.subset;
    out.pairs = records;
    return out;
  }

  // The estimate sees the matches in image-0 keypoint order, as in the
  // evaluation, so the inliers are those of the reported estimate.
  PairPicture Picture(int i, const json& /*record*/, const json& summary,
                      const MatchContext& matcher) const override {
    const HPatchesPair& pair = pairs_[i];
    const double th = ReportedThreshold(summary);
    PairPicture pic;
    pic.image0 = pair.image0_path;
    pic.image1 = pair.image1_path;
    pic.matches = matcher.Match(i, pair.image0_path, pair.image1_path);
    std::vector<size_t> order;
    std::vector<Eigen::Vector2d> pts0, pts1;
    OrderedPoints(pic.matches, &order, &pts0, &pts1);
    HomographyOptions ho;
    ho.ransac.estimator = pair_options_.estimator;
    ho.ransac.max_error = th;
    const HomographyReport r = EstimateHomographyRobust(pts0, pts1, ho);
    pic.inlier.assign(pic.matches.matches.size(), false);
    for (size_t k = 0; k < order.size() && k < r.inlier_mask.size(); ++k) {
      pic.inlier[order[k]] = r.inlier_mask[k] != 0;
    }
    pic.title = options_.method + "  " + pair.name();
    pic.metric = "green: RANSAC inliers at " + FormatThreshold(th) + " px";
    return pic;
  }

 private:
  HPatchesEvalOptions options_;
  HPatchesPairOptions pair_options_;
  std::vector<HPatchesPair> pairs_;
};

}  // namespace

EvalResult RunHPatchesEval(const HPatchesEvalOptions& options) {
  const HPatchesProtocol protocol(options);
  return RunEval(protocol, options);
}

std::string FormatHPatchesTable(const std::vector<json>& summaries) {
  return FormatSummaryTable({{"method", "method"},
                             {"num_pairs", "pairs"},
                             {"ransac_th", "th", "%.1f"},
                             {"H_error_ransac@1px", "RANSAC@1"},
                             {"H_error_ransac@3px", "RANSAC@3"},
                             {"H_error_ransac@5px", "RANSAC@5"},
                             {"H_error_ransac_mAA", "mAA"},
                             {"H_error_dlt@1px", "DLT@1"},
                             {"H_error_dlt@3px", "DLT@3"},
                             {"H_error_dlt@5px", "DLT@5"},
                             {"mprec@1px", "P@1px"},
                             {"mprec@3px", "P@3px"},
                             {"mransac_inl", "inl", "%.1f"},
                             {"mransac_inl%", "inl%"},
                             {"mnum_keypoints", "kp", "%.1f"},
                             {"mnum_matches", "matches", "%.1f"},
                             {"time_per_pair_s", "s/pair"}},
                            summaries);
}

}  // namespace citymatch
