#pragma once

// JSON read from files the user gives (CityJSON, texture_coords.json,
// facades.json): every problem is an Error naming the file and the line.
#include <nlohmann/json.hpp>
#include <string>
#include <unordered_map>

namespace citymatch {

// Parses `text`, the contents of `file`. Errors (with the line where it can
// be found): malformed JSON, a number too large for a double ("1e999"),
// and a key that occurs twice in one object (nlohmann would silently keep
// the last one, so an edited file could change meaning unnoticed).
nlohmann::json ParseJsonInput(const std::string& file, const std::string& text);

// 1-based line of the `occurrence`-th (1-based) `"key"` followed by a colon
// in the text; 0 when not found.
int LineOfJsonKey(const std::string& text, const std::string& key, int occurrence = 1);

// The line of the first occurrence of every key of a JSON text, from one
// pass over it: LineOfJsonKey(text, key) for all keys costs a scan each
// (quadratic in the number of entries of a texture_coords.json). A key is
// looked up as written in the text (between its quotes, escapes not
// decoded); for keys without escapes Line(key) == LineOfJsonKey(text, key).
class JsonKeyLines {
 public:
  explicit JsonKeyLines(const std::string& text);
  int Line(const std::string& key) const;  // 0 when not found

 private:
  std::unordered_map<std::string, int> lines_;
};

}  // namespace citymatch
