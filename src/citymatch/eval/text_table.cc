#include "citymatch/eval/text_table.h"

#include <algorithm>
#include <cstdio>

namespace citymatch {

std::string FormatSummaryTable(const std::vector<TableColumn>& columns,
                               const std::vector<nlohmann::json>& rows) {
  std::vector<std::vector<std::string>> cells;
  std::vector<std::string> header;
  for (const TableColumn& c : columns) header.push_back(c.header);
  cells.push_back(header);
  for (const nlohmann::json& s : rows) {
    std::vector<std::string> row;
    for (const TableColumn& c : columns) {
      if (!s.contains(c.key) || s[c.key].is_null()) {
        row.push_back("-");
      } else if (s[c.key].is_string()) {
        row.push_back(s[c.key].get<std::string>());
      } else if (s[c.key].is_number_integer()) {
        row.push_back(std::to_string(s[c.key].get<long long>()));
      } else if (s[c.key].is_number()) {
        char buf[64];
        std::snprintf(buf, sizeof(buf), c.format.c_str(), s[c.key].get<double>());
        row.push_back(buf);
      } else {
        row.push_back(s[c.key].dump());
      }
    }
    cells.push_back(row);
  }
  std::vector<size_t> width(columns.size(), 0);
  for (const auto& row : cells) {
    for (size_t i = 0; i < row.size(); ++i) width[i] = std::max(width[i], row[i].size());
  }
  std::string out;
  for (size_t r = 0; r < cells.size(); ++r) {
    for (size_t i = 0; i < cells[r].size(); ++i) {
      const std::string& cell = cells[r][i];
      const std::string pad(width[i] - cell.size(), ' ');
      out += i == 0 ? cell + pad : "  " + pad + cell;
    }
    out += "\n";
    if (r == 0) {
      size_t total = 0;
      for (size_t i = 0; i < width.size(); ++i) total += width[i] + (i ? 2 : 0);
      out += std::string(total, '-') + "\n";
    }
  }
  return out;
}

}  // namespace citymatch
