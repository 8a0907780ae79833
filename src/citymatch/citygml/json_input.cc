#include "citymatch/citygml/json_input.h"

#include <algorithm>
#include <cctype>
#include <set>
#include <unordered_map>
#include <vector>

#include "citymatch/core/error.h"

namespace citymatch {
namespace {

int LineOfByte(const std::string& text, size_t byte) {
  byte = std::min(byte, text.size());
  return 1 + static_cast<int>(std::count(text.begin(), text.begin() + byte, '\n'));
}

// The line of the first number token `token` in the text (not part of a
// longer token or of a string); 0 when not found.
int LineOfNumber(const std::string& text, const std::string& token) {
  if (token.empty()) return 0;
  auto part_of_number = [](char c) {
    return std::isdigit(static_cast<unsigned char>(c)) || c == '.' || c == 'e' || c == 'E' ||
           c == '+' || c == '-';
  };
  for (size_t pos = text.find(token); pos != std::string::npos; pos = text.find(token, pos + 1)) {
    const size_t end = pos + token.size();
    if ((pos == 0 || !part_of_number(text[pos - 1])) &&
        (end == text.size() || !part_of_number(text[end])) && (pos == 0 || text[pos - 1] != '"')) {
      return LineOfByte(text, pos);
    }
  }
  return 0;
}

}  // namespace

int LineOfJsonKey(const std::string& text, const std::string& key, int occurrence) {
  const std::string quoted = "\"" + key + "\"";
  int seen = 0;
  for (size_t pos = text.find(quoted); pos != std::string::npos;
       pos = text.find(quoted, pos + quoted.size())) {
    if (pos > 0 && text[pos - 1] == '\\') continue;  // inside a string
    size_t after = pos + quoted.size();
    while (after < text.size() && std::isspace(static_cast<unsigned char>(text[after]))) ++after;
    if (after < text.size() && text[after] == ':' && ++seen == occurrence) {
      return LineOfByte(text, pos);
    }
  }
  return 0;
}

JsonKeyLines::JsonKeyLines(const std::string& text) {
  int line = 1;
  size_t i = 0;
  const size_t n = text.size();
  while (i < n) {
    const char c = text[i];
    if (c == '\n') {
      ++line;
      ++i;
      continue;
    }
    if (c != '"') {
      ++i;
      continue;
    }
    // A string token: its raw content up to the closing quote.
    const size_t start = i + 1;
    const int start_line = line;
    size_t j = start;
    while (j < n && text[j] != '"') {
      if (text[j] == '\\') ++j;  // the escaped character
      if (j < n && text[j] == '\n') ++line;
      ++j;
    }
    const size_t end = std::min(j, n);
    size_t after = end + 1;
    while (after < n && std::isspace(static_cast<unsigned char>(text[after]))) {
      if (text[after] == '\n') ++line;
      ++after;
    }
    if (after < n && text[after] == ':') {
      std::string key = text.substr(start, end - start);
      if (lines_.find(key) == lines_.end()) lines_.emplace(std::move(key), start_line);
    }
    i = after;
  }
}

int JsonKeyLines::Line(const std::string& key) const {
  const auto it = lines_.find(key);
  return it == lines_.end() ? 0 : it->second;
}

namespace {

// A SAX pass that only checks keys: the DOM parser's callback variant
// cannot do it at scale, as nlohmann's callback parser scans the parent
// object at every object end (quadratic in a texture_coords.json's entries).
// Stops quietly at a syntax error, which the DOM parse then reports.
// How often `key` occurs among the first `limit` keys of the text.
struct KeyCount : nlohmann::json_sax<nlohmann::json> {
  KeyCount(const std::string& k, long long n) : key_(k), limit(n) {}
  bool null() override { return true; }
  bool boolean(bool) override { return true; }
  bool number_integer(number_integer_t) override { return true; }
  bool number_unsigned(number_unsigned_t) override { return true; }
  bool number_float(number_float_t, const string_t&) override { return true; }
  bool string(string_t&) override { return true; }
  bool binary(binary_t&) override { return true; }
  bool start_object(std::size_t) override { return true; }
  bool key(string_t& k) override {
    occurrences += k == key_;
    return ++seen < limit;
  }
  bool end_object() override { return true; }
  bool start_array(std::size_t) override { return true; }
  bool end_array() override { return true; }
  bool parse_error(std::size_t, const std::string&, const nlohmann::detail::exception&) override {
    return false;
  }
  const std::string& key_;
  long long limit, seen = 0;
  int occurrences = 0;
};

}  // namespace

bool JsonDuplicateKeyCheck::key(string_t& key) {
  ++keys_seen_;
  if (!open_.empty() && !open_.back().insert(key).second) {
    // Which occurrence of the key in the text this is (to find its line):
    // counted again up to here, only for the error.
    KeyCount count(key, keys_seen_);
    nlohmann::json::sax_parse(text_, &count);
    ThrowInputError(file_, LineOfJsonKey(text_, key, count.occurrences),
                    "duplicate key \"" + key +
                        "\" in one object (which one counts would be "
                        "a guess)");
  }
  return true;
}

nlohmann::json ParseJsonInput(const std::string& file, const std::string& text) {
  using nlohmann::json;
  JsonDuplicateKeyCheck check(file, text);
  json::sax_parse(text, &check);
  try {
    return json::parse(text);
  } catch (const json::parse_error& e) {
    ThrowInputError(file, LineOfByte(text, e.byte > 0 ? e.byte - 1 : 0),
                    "malformed JSON (byte " + std::to_string(e.byte) + "): " + e.what());
  } catch (const json::out_of_range& e) {
    // 406: a number beyond the range of a double; nlohmann gives no
    // position, so the token is looked up.
    const std::string what = e.what();
    const size_t open_quote = what.find('\'');
    const size_t close_quote = what.rfind('\'');
    const std::string token = open_quote != std::string::npos && close_quote > open_quote
                                  ? what.substr(open_quote + 1, close_quote - open_quote - 1)
                                  : "";
    ThrowInputError(file, LineOfNumber(text, token),
                    token.empty() ? "invalid JSON: " + what
                                  : "number " + token + " is out of the range of a double");
  } catch (const json::exception& e) {
    ThrowInputError(file, 0, std::string("invalid JSON: ") + e.what());
  }
}

}  // namespace citymatch
