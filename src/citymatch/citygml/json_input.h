#pragma once

// JSON read from files the user gives (CityJSON, texture_coords.json,
// facades.json): every problem is an Error naming the file and the line.
#include <nlohmann/json.hpp>
#include <string>

namespace citymatch {

// Parses `text`, the contents of `file`. Errors (with the line where it can
// be found): malformed JSON, a number too large for a double ("1e999"),
// and a key that occurs twice in one object (nlohmann would silently keep
// the last one, so an edited file could change meaning unnoticed).
nlohmann::json ParseJsonInput(const std::string& file, const std::string& text);

// 1-based line of the `occurrence`-th (1-based) `"key"` followed by a colon
// in the text; 0 when not found.
int LineOfJsonKey(const std::string& text, const std::string& key, int occurrence = 1);

}  // namespace citymatch
