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

nlohmann::json ParseJsonInput(const std::string& file, const std::string& text) {
  using nlohmann::json;
  // The keys of each open object, and how often each key was seen so far
  // (which occurrence in the text a duplicate is).
  std::vector<std::set<std::string>> open;
  std::unordered_map<std::string, int> occurrences;
  auto callback = [&](int /*depth*/, json::parse_event_t event, json& parsed) {
    if (event == json::parse_event_t::object_start) {
      open.emplace_back();
    } else if (event == json::parse_event_t::object_end) {
      if (!open.empty()) open.pop_back();
    } else if (event == json::parse_event_t::key && !open.empty()) {
      const std::string& key = parsed.get_ref<const std::string&>();
      const int n = ++occurrences[key];
      if (!open.back().insert(key).second) {
        ThrowInputError(file, LineOfJsonKey(text, key, n),
                        "duplicate key \"" + key +
                            "\" in one object (which one counts would be "
                            "a guess)");
      }
    }
    return true;
  };
  try {
    return json::parse(text, callback);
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
