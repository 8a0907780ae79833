#include "citymatch/eval/hpatches_benchmark.h"

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <sstream>

#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/timer.h"
#include "citymatch/datasets/hpatches.h"
#include "citymatch/estimation/homography.h"
#include "citymatch/eval/metrics.h"
#include "citymatch/eval/text_table.h"
#include "citymatch/eval/pair_runner.h"
#include "citymatch/nn/weights.h"
#include "citymatch/image/image.h"

namespace citymatch {
namespace {

using nlohmann::json;

constexpr double kInf = std::numeric_limits<double>::infinity();
const std::vector<double> kAucThresholds = {1, 3, 5};

// JSON has no infinity: failures are stored as null and read back as +inf.
json Finite(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }
double NumberOr(const json& j, const std::string& key, double fallback) {
  return j.contains(key) && j[key].is_number() ? j[key].get<double>() : fallback;
}

std::string FormatThreshold(double t) {
  std::ostringstream ss;
  ss << t;
  return ss.str();
}

}  // namespace

const std::vector<double>& HPatchesSweepThresholds() {
  static const std::vector<double> kThresholds = {0.5, 1.0, 1.5, 2.0, 2.5, 3.0};
  return kThresholds;
}

Eigen::Matrix3d ResizeHomography(const Eigen::Matrix3d& image1_from_image0, double scale0_x,
                                 double scale0_y, double scale1_x, double scale1_y) {
  const Eigen::Matrix3d s0 = Eigen::Vector3d(scale0_x, scale0_y, 1.0).asDiagonal();
  const Eigen::Matrix3d s1 = Eigen::Vector3d(scale1_x, scale1_y, 1.0).asDiagonal();
  return s1 * image1_from_image0 * s0.inverse();
}

json EvaluateHPatchesPair(const PairMatches& pm, const Eigen::Matrix3d& query_from_reference,
                          int width0, int height0, const HPatchesPairOptions& options) {
  const Eigen::Matrix3d h_gt =
      ResizeHomography(query_from_reference, pm.scale0_x, pm.scale0_y, pm.scale1_x, pm.scale1_y);
  // glue-factory's image_size is the size of the resized tensor.
  const int resized_w0 = static_cast<int>(std::lround(width0 * pm.scale0_x));
  const int resized_h0 = static_cast<int>(std::lround(height0 * pm.scale0_y));

  // glue-factory holds matches as matches0 (one per keypoint of image 0)
  // and extracts them in keypoint order; RANSAC's sampling depends on the
  // order, so the same order keeps the estimates identical.
  Matches ordered = pm.matches;
  std::stable_sort(ordered.begin(), ordered.end(),
                   [](const Match& a, const Match& b) { return a.i0 < b.i0; });
  std::vector<Eigen::Vector2d> pts0, pts1;
  std::vector<double> weights, errors;
  pts0.reserve(ordered.size());
  pts1.reserve(ordered.size());
  for (const Match& m : ordered) {
    if (m.i0 < 0 || m.i1 < 0 || m.i0 >= static_cast<int>(pm.keypoints0.size()) ||
        m.i1 >= static_cast<int>(pm.keypoints1.size())) {
      ThrowError("a match index is out of range of the keypoints");
    }
    pts0.push_back(ToResizedResolution(pm.keypoints0[m.i0], pm.scale0_x, pm.scale0_y));
    pts1.push_back(ToResizedResolution(pm.keypoints1[m.i1], pm.scale1_x, pm.scale1_y));
    weights.push_back(m.score);
    errors.push_back(SymmetricHomographyError(h_gt, pts0.back(), pts1.back()));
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
  rec["H_error_dlt"] = Finite(
      dlt.success ? HomographyCornerError(dlt.image1_from_image0, h_gt, resized_w0, resized_h0)
                  : kInf);

  json ransac = json::object();
  for (double th : options.thresholds) {
    HomographyOptions ho;
    ho.estimator = options.estimator;
    ho.ransac_threshold = th;
    const HomographyReport r = EstimateHomographyRobust(pts0, pts1, ho);
    json t;
    t["H_error_ransac"] =
        Finite(r.success ? HomographyCornerError(r.image1_from_image0, h_gt, resized_w0, resized_h0)
                         : kInf);
    t["ransac_inl"] = r.num_inliers;
    t["ransac_inl%"] = static_cast<double>(r.num_inliers) / std::max<size_t>(pm.matches.size(), 1);
    t["ransac_success"] = r.success;
    ransac[FormatThreshold(th)] = t;
  }
  rec["ransac"] = ransac;
  rec["time_extract_s"] = pm.extract_seconds;
  rec["time_match_s"] = pm.match_seconds;
  rec["time_s"] = pm.extract_seconds + pm.match_seconds;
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

  std::vector<double> prec1, prec3, kps, matches, dlt, time;
  for (const json& r : records) {
    prec1.push_back(NumberOr(r, "prec@1px", 0));
    prec3.push_back(NumberOr(r, "prec@3px", 0));
    kps.push_back(NumberOr(r, "num_keypoints", 0));
    matches.push_back(NumberOr(r, "num_matches", 0));
    dlt.push_back(NumberOr(r, "H_error_dlt", kInf));
    time.push_back(NumberOr(r, "time_s", 0));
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
  s["mH_error_ransac"] = Finite(Median(ransac_err));
  s["mH_error_dlt"] = Finite(Median(dlt));
  s["time_per_pair_s"] = Mean(time);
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

MethodOptions HPatchesMethodOptions(const HPatchesEvalOptions& options) {
  MethodOptions method_options;
  method_options.resize = options.resize;
  method_options.resize_side = ResizeSide::kShort;
  method_options.max_keypoints = options.max_keypoints;
  method_options.settings = options.method_settings;
  method_options.black_white_mask = false;
  return method_options;
}

}  // namespace

std::vector<PairPicture> HPatchesPairPictures(const HPatchesEvalOptions& options, int n,
                                              double th) {
  const std::vector<HPatchesPair> pairs = ListHPatchesPairs(options.data_dir, options.subset);
  const MethodOptions method_options = HPatchesMethodOptions(options);
  const std::unique_ptr<Method> method = CreateMethod(options.method, method_options);
  FeatureCache cache(options.cache_dir,
                     MethodConfigString(options.method, method_options));
  std::vector<PairPicture> out;
  for (int i = 0; i < std::min<int>(n, pairs.size()); ++i) {
    const HPatchesPair& pair = pairs[i];
    PairPicture pic;
    pic.image0 = pair.image0_path;
    pic.image1 = pair.image1_path;
    pic.matches = MatchImagePair(*method, cache, pair.image0_path, pair.image1_path);
    const PairMatches& pm = pic.matches;
    // The estimate sees the matches in image-0 keypoint order, as in the
    // evaluation, so the inliers are those of the reported estimate.
    std::vector<size_t> order(pm.matches.size());
    for (size_t k = 0; k < order.size(); ++k) order[k] = k;
    std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) {
      return pm.matches[a].i0 < pm.matches[b].i0;
    });
    std::vector<Eigen::Vector2d> pts0, pts1;
    for (size_t k : order) {
      const Match& m = pm.matches[k];
      pts0.push_back(ToResizedResolution(pm.keypoints0[m.i0], pm.scale0_x, pm.scale0_y));
      pts1.push_back(ToResizedResolution(pm.keypoints1[m.i1], pm.scale1_x, pm.scale1_y));
    }
    HomographyOptions ho;
    ho.estimator = options.estimator;
    ho.ransac_threshold = th;
    const HomographyReport r = EstimateHomographyRobust(pts0, pts1, ho);
    pic.inlier.assign(pm.matches.size(), false);
    for (size_t k = 0; k < order.size() && k < r.inlier_mask.size(); ++k) {
      pic.inlier[order[k]] = r.inlier_mask[k] != 0;
    }
    pic.title = options.method + "  " + pair.name();
    pic.metric = "green: RANSAC inliers at " + FormatThreshold(th) + " px";
    out.push_back(std::move(pic));
  }
  return out;
}

HPatchesEvalResult RunHPatchesEval(const HPatchesEvalOptions& options) {
  if (!(options.ransac_th > 0) && options.ransac_th != -1) {
    ThrowError("--ransac-th must be > 0, or -1 for the sweep; got " +
               FormatThreshold(options.ransac_th));
  }
  if (options.estimator != "opencv" && options.estimator != "magsac") {
    ThrowError("--estimator must be 'opencv' or 'magsac', got '" + options.estimator + "'");
  }
  const std::vector<HPatchesPair> pairs = ListHPatchesPairs(options.data_dir, options.subset);

  const MethodOptions method_options = HPatchesMethodOptions(options);
  const std::unique_ptr<Method> method = CreateMethod(options.method, method_options);
  if (method->needs_ground_truth()) {
    ThrowError("method " + options.method + " needs ground truth that HPatches does not provide");
  }

  HPatchesPairOptions pair_options;
  pair_options.estimator = options.estimator;
  pair_options.thresholds =
      options.ransac_th == -1 ? HPatchesSweepThresholds() : std::vector<double>{options.ransac_th};

  // Everything that determines a record; the GT enters through the file
  // list and the homography values.
  const std::string method_config = MethodConfigString(options.method, method_options);
  std::ostringstream config;
  config << "benchmark=hpatches|" << method_config << "|estimator=" << options.estimator
         << "|thresholds=";
  for (double t : pair_options.thresholds) config << FormatThreshold(t) << ",";
  config << "|subset=" << (options.subset.empty() ? "all" : options.subset);
  {
    std::ostringstream list;
    list.precision(17);
    for (const HPatchesPair& p : pairs) {
      list << p.name() << ":";
      for (int i = 0; i < 9; ++i) list << p.query_from_reference(i / 3, i % 3) << " ";
      list << "\n";
    }
    config << "|pairs=" << pairs.size() << ":" << HashHex(list.str());
  }

  FeatureCache cache(options.cache_dir,
                     method_config);
  auto evaluate = [&](int i) -> json {
    const HPatchesPair& pair = pairs[i];
    const PairMatches pm = MatchImagePair(*method, cache, pair.image0_path, pair.image1_path);
    const int width0 = pm.width0, height0 = pm.height0;
    json rec;
    rec["index"] = i;
    rec["name"] = pair.name();
    rec["sequence"] = pair.sequence;
    rec["query"] = pair.query;
    const json metrics =
        EvaluateHPatchesPair(pm, pair.query_from_reference, width0, height0, pair_options);
    rec.update(metrics);
    return rec;
  };

  PairRunnerOptions runner;
  runner.label = "eval hpatches " + options.method;
  runner.out_dir = options.out_dir;
  runner.config = config.str();
  runner.jobs = options.jobs;
  runner.overwrite = options.overwrite;
  runner.progress = options.progress;
  HPatchesEvalResult result;
  result.pairs = RunPairs(static_cast<int>(pairs.size()), evaluate, runner);

  const json summary = SummarizeHPatches(result.pairs, pair_options.thresholds);
  json ordered;
  ordered["method"] = options.method;
  AddWeightsProvenance(options.method, options.method_settings, &ordered);
  ordered["estimator"] = options.estimator;
  for (const std::string& key : HPatchesSummaryKeys()) {
    if (summary.contains(key) && !ordered.contains(key)) ordered[key] = summary[key];
  }
  for (auto it = summary.begin(); it != summary.end(); ++it) {
    if (!ordered.contains(it.key())) ordered[it.key()] = it.value();
  }
  ordered["ransac_thresholds"] = pair_options.thresholds;
  ordered["subset"] = options.subset.empty() ? "all" : options.subset;
  ordered["resize"] = options.resize;
  ordered["max_keypoints"] = options.max_keypoints;
  if (!options.method_settings.empty()) ordered["settings"] = options.method_settings;
  {
    std::vector<double> te, tm;
    for (const json& p : result.pairs) {
      te.push_back(NumberOr(p, "time_extract_s", 0));
      tm.push_back(NumberOr(p, "time_match_s", 0));
    }
    ordered["time_extract_per_pair_s"] = Mean(te);
    ordered["time_match_per_pair_s"] = Mean(tm);
  }
  result.summary = ordered;

  if (!options.out_dir.empty()) {
    CreateDirectories(options.out_dir);
    std::string lines;
    for (const json& p : result.pairs) lines += p.dump() + "\n";
    WriteFileAtomic(JoinPath(options.out_dir, "pairs.jsonl"), lines);
    WriteFileAtomic(JoinPath(options.out_dir, "summary.json"), ordered.dump(2) + "\n");
  }
  return result;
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
