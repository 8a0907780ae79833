#pragma once

#include <nlohmann/json.hpp>
#include <string>

namespace citymatch {

// JSON has no infinity: failed estimates are stored as null and read back
// as +inf (see NumberOr).
nlohmann::json FiniteOrNull(double v);

// The number under `key`, or `fallback` when it is absent or not a number
// (null included).
double NumberOr(const nlohmann::json& j, const std::string& key, double fallback);

// A threshold as the summaries' keys spell it: "0.5", "1", "1e-04"... (the
// shortest stream form, as Python's str() for these values).
std::string FormatThreshold(double t);

// The RANSAC threshold a summary's numbers belong to: best_ransac_th after
// a sweep, else ransac_th.
double ReportedThreshold(const nlohmann::json& summary);

}  // namespace citymatch
