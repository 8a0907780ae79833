#pragma once

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace citymatch {

// The cumulative curve of every run's primary per-pair error (tum: camera
// centre error in m; hpatches: RANSAC homography corner error in px;
// megadepth1500: relative pose error in deg, at each run's ransac_th), read
// from DIR/summary.json and DIR/pairs.jsonl. Throws Error naming the file
// when one is missing or malformed, or when the runs mix benchmarks.
cv::Mat ComparePlot(const std::vector<std::string>& dirs);
void WriteComparePlot(const std::vector<std::string>& dirs, const std::string& png_path);

// The same plot for one run from its summary and pair records (what an eval
// holds in memory before writing them), so an eval can write it beside
// summary.json. `source` names the run in error messages.
cv::Mat ErrorCurvePlot(const nlohmann::json& summary, const std::vector<nlohmann::json>& pairs,
                       const std::string& source = "pairs.jsonl");
void WriteErrorCurvePng(const nlohmann::json& summary, const std::vector<nlohmann::json>& pairs,
                        const std::string& png_path);

}  // namespace citymatch
