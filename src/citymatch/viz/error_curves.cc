#include "citymatch/viz/error_curves.h"

#include "citymatch/core/file_util.h"
#include "citymatch/eval/compare.h"
#include "citymatch/viz/plot.h"

namespace citymatch {
namespace {

PlotOptions OptionsFor(Benchmark benchmark, size_t num_pairs, bool same_count) {
  const BenchmarkSpec& spec = GetBenchmarkSpec(benchmark);
  PlotOptions o;
  o.title = spec.title;
  if (same_count) o.title += " (" + std::to_string(num_pairs) + " pairs)";
  o.x_label = spec.error_label;
  o.y_label = "fraction of pairs below the error";
  o.x_max = spec.x_max;
  o.thresholds = spec.auc_thresholds;
  o.threshold_unit = spec.unit;
  return o;
}

}  // namespace

cv::Mat ComparePlot(const std::vector<std::string>& dirs) {
  const std::vector<RunSummary> runs = ReadRunSummaries(dirs);
  std::vector<ErrorCurve> curves;
  for (const RunSummary& run : runs) {
    const std::vector<nlohmann::json> pairs = ReadPairRecords(run.dir);
    curves.push_back({run.label, PrimaryErrors(run.summary, pairs, run.benchmark,
                                               JoinPath(run.dir, "pairs.jsonl"))});
  }
  bool same_count = true;
  for (const ErrorCurve& c : curves) same_count &= c.errors.size() == curves[0].errors.size();
  return PlotCumulativeErrors(curves,
                              OptionsFor(runs[0].benchmark, curves[0].errors.size(), same_count));
}

void WriteComparePlot(const std::vector<std::string>& dirs, const std::string& png_path) {
  WritePngRGB(png_path, ComparePlot(dirs));
}

cv::Mat ErrorCurvePlot(const nlohmann::json& summary, const std::vector<nlohmann::json>& pairs,
                       const std::string& source) {
  const Benchmark benchmark = DetectBenchmark(summary, source);
  std::string label = summary.contains("method") && summary["method"].is_string()
                          ? summary["method"].get<std::string>()
                          : "method";
  const std::vector<ErrorCurve> curves = {
      {label, PrimaryErrors(summary, pairs, benchmark, source)}};
  return PlotCumulativeErrors(curves, OptionsFor(benchmark, pairs.size(), true));
}

void WriteErrorCurvePng(const nlohmann::json& summary, const std::vector<nlohmann::json>& pairs,
                        const std::string& png_path) {
  WritePngRGB(png_path, ErrorCurvePlot(summary, pairs, png_path));
}

}  // namespace citymatch
