#include "citymatch/estimation/ransac.h"

#include "citymatch/core/error.h"

namespace citymatch {

const std::vector<std::string>& RobustEstimatorNames() {
  static const std::vector<std::string> kNames = {"opencv", "magsac"};
  return kNames;
}

RobustEstimator ParseRobustEstimator(const std::string& name) {
  if (name == "opencv") return RobustEstimator::kRansac;
  if (name == "magsac") return RobustEstimator::kMagsac;
  ThrowError("unknown estimator '" + name + "' (known: opencv, magsac)");
}

std::string RobustEstimatorName(RobustEstimator estimator) {
  return estimator == RobustEstimator::kMagsac ? "magsac" : "opencv";
}

void CheckRansacOptions(const RansacOptions& options, const std::string& what) {
  if (!(options.max_error > 0)) {
    ThrowError(what + ": the RANSAC threshold must be > 0, got " +
               std::to_string(options.max_error));
  }
  if (options.max_iterations < 1) {
    ThrowError(what + ": RANSAC iterations must be >= 1, got " +
               std::to_string(options.max_iterations));
  }
  if (!(options.confidence > 0 && options.confidence < 1)) {
    ThrowError(what + ": RANSAC confidence must be in (0, 1), got " +
               std::to_string(options.confidence));
  }
}

}  // namespace citymatch
