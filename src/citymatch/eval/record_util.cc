#include "citymatch/eval/record_util.h"

#include <cmath>
#include <sstream>

namespace citymatch {

nlohmann::json FiniteOrNull(double v) {
  return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr);
}

double NumberOr(const nlohmann::json& j, const std::string& key, double fallback) {
  const auto it = j.find(key);
  return it != j.end() && it->is_number() ? it->get<double>() : fallback;
}

std::string FormatThreshold(double t) {
  std::ostringstream ss;
  ss << t;
  return ss.str();
}

double ReportedThreshold(const nlohmann::json& summary) {
  const double best = NumberOr(summary, "best_ransac_th", NAN);
  return std::isnan(best) ? NumberOr(summary, "ransac_th", NAN) : best;
}

}  // namespace citymatch
