#pragma once

// JSON read from files the user gives (CityJSON, texture_coords.json,
// facades.json): every problem is an Error naming the file and the line.
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <unordered_map>
#include <vector>

namespace citymatch {

// Parses `text`, the contents of `file`. Errors (with the line where it can
// be found): malformed JSON, a number too large for a double ("1e999"),
// and a key that occurs twice in one object (nlohmann would silently keep
// the last one, so an edited file could change meaning unnoticed).
nlohmann::json ParseJsonInput(const std::string& file, const std::string& text);

// A SAX handler (nlohmann::json::sax_parse) that throws the error of
// ParseJsonInput for a duplicate key and stops quietly (returns false) at a
// syntax error, which ParseJsonInput(file, text) then reports. Subclasses
// that read values as they stream past call these from their overrides of
// key, start_object and end_object.
class JsonDuplicateKeyCheck : public nlohmann::json_sax<nlohmann::json> {
 public:
  JsonDuplicateKeyCheck(const std::string& file, const std::string& text)
      : file_(file), text_(text) {}
  bool null() override { return true; }
  bool boolean(bool) override { return true; }
  bool number_integer(number_integer_t) override { return true; }
  bool number_unsigned(number_unsigned_t) override { return true; }
  bool number_float(number_float_t, const string_t&) override { return true; }
  bool string(string_t&) override { return true; }
  bool binary(binary_t&) override { return true; }
  bool start_object(std::size_t) override {
    open_.emplace_back();
    return true;
  }
  bool key(string_t& key) override;
  bool end_object() override {
    if (!open_.empty()) open_.pop_back();
    return true;
  }
  bool start_array(std::size_t) override { return true; }
  bool end_array() override { return true; }
  bool parse_error(std::size_t, const std::string&, const nlohmann::detail::exception&) override {
    return false;
  }

 private:
  const std::string& file_;
  const std::string& text_;
  std::vector<std::set<std::string>> open_;  // the keys of each open object
  long long keys_seen_ = 0;
};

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
