#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace citymatch {

// One column of a console table of summaries: the JSON key, its header and
// the printf format of a floating-point value (integers and strings print
// as they are; a missing or null value prints "-").
struct TableColumn {
  std::string key;
  std::string header;
  std::string format = "%.4f";
};

// Right-aligned columns (the first left-aligned) under a header and a rule.
// Values are rounded here only, never in the JSON.
std::string FormatSummaryTable(const std::vector<TableColumn>& columns,
                               const std::vector<nlohmann::json>& rows);

}  // namespace citymatch
