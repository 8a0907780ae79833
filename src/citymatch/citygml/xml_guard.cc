#include "citymatch/citygml/xml_guard.h"

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <regex>
#include <utility>
#include <vector>

#include "citymatch/core/error.h"

namespace citymatch {
namespace {

bool StartsWith(const std::string& text, size_t pos, const char* prefix) {
  return text.compare(pos, std::char_traits<char>::length(prefix), prefix) == 0;
}

bool IsSpace(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n'; }

// 1-based line of byte positions asked in increasing order (one pass over
// the text, however many positions).
class LineCounter {
 public:
  explicit LineCounter(const std::string& text) : text_(text) {}
  int At(size_t pos) {
    pos = std::min(pos, text_.size());
    if (pos < pos_) {
      pos_ = 0;
      line_ = 1;
    }
    line_ += static_cast<int>(std::count(text_.begin() + pos_, text_.begin() + pos, '\n'));
    pos_ = pos;
    return line_;
  }

 private:
  const std::string& text_;
  size_t pos_ = 0;
  int line_ = 1;
};

// The '>' closing the markup declaration (<!DOCTYPE ...>) that starts at
// `pos`, past quoted strings, comments and the internal subset [...];
// npos when the text ends first.
size_t EndOfDeclaration(const std::string& text, size_t pos) {
  int depth = 0;
  for (size_t i = pos + 2; i < text.size(); ++i) {
    const char c = text[i];
    if (c == '"' || c == '\'') {
      i = text.find(c, i + 1);
      if (i == std::string::npos) return i;
    } else if (StartsWith(text, i, "<!--")) {
      i = text.find("-->", i + 4);
      if (i == std::string::npos) return i;
      i += 2;
    } else if (c == '[') {
      ++depth;
    } else if (c == ']') {
      --depth;
    } else if (c == '>' && depth <= 0) {
      return i;
    }
  }
  return std::string::npos;
}

bool AsciiCompatibleEncoding(std::string name) {
  std::transform(name.begin(), name.end(), name.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  static const std::regex kAllowed(
      R"((utf-?8|us-ascii|ascii|latin-?1|iso-8859-\d{1,2}|iso8859-\d{1,2}|(windows|cp)-?125\d))");
  return std::regex_match(name, kAllowed);
}

void CheckDoctype(const std::string& path, const std::string& text, size_t pos,
                  LineCounter* lines) {
  const size_t end = EndOfDeclaration(text, pos);
  const std::string decl =
      text.substr(pos, end == std::string::npos ? std::string::npos : end - pos + 1);
  const size_t entity = decl.find("<!ENTITY");
  if (entity != std::string::npos) {
    ThrowInputError(path, lines->At(pos + entity),
                    "the DOCTYPE declares entities; entity declarations are refused (entity "
                    "expansion can exhaust memory and external entities read other files), and "
                    "CityGML needs none");
  }
  for (const char* keyword : {"SYSTEM", "PUBLIC"}) {
    const size_t k = decl.find(keyword);
    if (k != std::string::npos) {
      ThrowInputError(path, lines->At(pos + k),
                      std::string("the DOCTYPE names an external DTD (") + keyword +
                          "); external DTDs are not read, and CityGML needs none");
    }
  }
}

}  // namespace

void CheckXmlIsSafe(const std::string& path, const std::string& text) {
  LineCounter lines(text);
  const size_t nul = text.find('\0');
  if (nul != std::string::npos) {
    ThrowInputError(path, lines.At(nul),
                    "NUL byte in the text: UTF-16 and UTF-32 files are not read (convert the "
                    "file to UTF-8)");
  }
  size_t i = StartsWith(text, 0, "\xEF\xBB\xBF") ? 3 : 0;
  if (StartsWith(text, i, "<?xml") && i + 5 < text.size() && IsSpace(text[i + 5])) {
    const size_t end = text.find("?>", i);
    const std::string decl = text.substr(i, end == std::string::npos ? 200 : end - i);
    static const std::regex kEncoding(R"(encoding\s*=\s*["']([^"']*)["'])");
    std::smatch m;
    if (std::regex_search(decl, m, kEncoding) && !AsciiCompatibleEncoding(m[1].str())) {
      ThrowInputError(path, lines.At(i),
                      "encoding '" + m[1].str() +
                          "' is not read (UTF-8, ASCII, ISO-8859-x and windows-125x are)");
    }
    if (end == std::string::npos) return;  // Xerces reports it
    i = end + 2;
  }
  // The prolog: comments, processing instructions and at most one DOCTYPE
  // before the root element.
  while (i < text.size()) {
    if (IsSpace(text[i])) {
      ++i;
    } else if (StartsWith(text, i, "<!--")) {
      const size_t end = text.find("-->", i + 4);
      if (end == std::string::npos) return;
      i = end + 3;
    } else if (StartsWith(text, i, "<?")) {
      const size_t end = text.find("?>", i + 2);
      if (end == std::string::npos) return;
      i = end + 2;
    } else if (StartsWith(text, i, "<!DOCTYPE")) {
      CheckDoctype(path, text, i, &lines);
      const size_t end = EndOfDeclaration(text, i);
      if (end == std::string::npos) return;
      i = end + 1;
    } else {
      return;
    }
  }
}

namespace {

// The scanner of FindXmlSyntaxError; Fail records the first problem.
class XmlScanner {
 public:
  explicit XmlScanner(const std::string& text) : text_(text), lines_(text) {}

  int Run(std::string* what) {
    if (StartsWith(text_, 0, "\xEF\xBB\xBF")) i_ = 3;
    while (i_ < text_.size() && line_ == 0) Step();
    if (line_ == 0 && !stack_.empty()) {
      Fail(text_.size(), "element <" + stack_.back().first + "> (opened at line " +
                             std::to_string(stack_.back().second) + ") is never closed");
    }
    if (line_ == 0 && !root_seen_) Fail(text_.size(), "no root element");
    if (line_ != 0) *what = what_;
    return line_;
  }

 private:
  void Fail(size_t pos, const std::string& what) {
    if (line_ != 0) return;
    line_ = lines_.At(pos);
    what_ = what;
  }

  // Skips to just past `terminator`, or fails with `what` at the start.
  void SkipPast(const char* terminator, const std::string& what) {
    const size_t end = text_.find(terminator, i_);
    if (end == std::string::npos) return Fail(i_, what);
    i_ = end + std::char_traits<char>::length(terminator);
  }

  std::string Name() {
    const size_t start = i_;
    while (i_ < text_.size() && !IsSpace(text_[i_]) && text_[i_] != '>' && text_[i_] != '/' &&
           text_[i_] != '<' && text_[i_] != '=') {
      ++i_;
    }
    return text_.substr(start, i_ - start);
  }

  // An entity or character reference at i_ ('&').
  void Reference() {
    const size_t semi = text_.find(';', i_);
    if (semi == std::string::npos || semi - i_ > 64) return Fail(i_, "'&' without a reference");
    const std::string name = text_.substr(i_ + 1, semi - i_ - 1);
    static const std::regex kChar(R"(#([0-9]+|x[0-9A-Fa-f]+))");
    const bool known = name == "amp" || name == "lt" || name == "gt" || name == "quot" ||
                       name == "apos" || std::regex_match(name, kChar);
    if (!known) return Fail(i_, "undefined entity &" + name + ";");
    i_ = semi + 1;
  }

  void StartTag() {
    const size_t start = i_;
    ++i_;
    const std::string name = Name();
    if (name.empty()) return Fail(start, "'<' not followed by a tag name");
    if (root_closed_) return Fail(start, "element <" + name + "> after the root element");
    while (i_ < text_.size() && line_ == 0) {
      const char c = text_[i_];
      if (c == '>' || StartsWith(text_, i_, "/>")) {
        i_ += c == '>' ? 1 : 2;
        root_seen_ = true;
        if (c == '>') {
          stack_.emplace_back(name, lines_.At(start));
        } else if (stack_.empty()) {
          root_closed_ = true;
        }
        return;
      }
      if (c == '"' || c == '\'') {
        const size_t end = text_.find(c, i_ + 1);
        if (end == std::string::npos) return Fail(i_, "unterminated attribute value in <" + name);
        for (++i_; i_ < end && line_ == 0;) {
          if (text_[i_] == '<') return Fail(i_, "'<' in an attribute value of <" + name + ">");
          if (text_[i_] == '&') {
            Reference();
          } else {
            ++i_;
          }
        }
        i_ = end + 1;
      } else if (c == '<') {
        return Fail(i_, "unterminated start tag <" + name + ">");
      } else if (c == '=') {
        size_t v = i_ + 1;
        while (v < text_.size() && IsSpace(text_[v])) ++v;
        if (v >= text_.size() || (text_[v] != '"' && text_[v] != '\'')) {
          return Fail(i_, "attribute value in <" + name + "> is not quoted");
        }
        i_ = v;
      } else {
        ++i_;
      }
    }
    Fail(start, "unterminated start tag <" + name + ">");
  }

  void EndTag() {
    const size_t start = i_;
    i_ += 2;
    const std::string name = Name();
    while (i_ < text_.size() && IsSpace(text_[i_])) ++i_;
    if (i_ >= text_.size() || text_[i_] != '>') return Fail(start, "malformed end tag </" + name);
    ++i_;
    if (stack_.empty()) return Fail(start, "end tag </" + name + "> without an open element");
    if (stack_.back().first != name) {
      return Fail(start, "end tag </" + name + "> does not match <" + stack_.back().first +
                             "> (opened at line " + std::to_string(stack_.back().second) + ")");
    }
    stack_.pop_back();
    if (stack_.empty()) root_closed_ = true;
  }

  void Step() {
    const char c = text_[i_];
    if (static_cast<unsigned char>(c) < 0x20 && !IsSpace(c)) {
      char code[8];
      std::snprintf(code, sizeof(code), "U+%04X", static_cast<unsigned>(c));
      return Fail(i_, std::string("invalid character ") + code +
                          " (control characters are not "
                          "allowed in XML)");
    }
    if (c == '<') {
      if (StartsWith(text_, i_, "<!--")) return SkipPast("-->", "unterminated comment");
      if (StartsWith(text_, i_, "<![CDATA[")) {
        if (stack_.empty()) return Fail(i_, "CDATA section outside the root element");
        return SkipPast("]]>", "unterminated CDATA section");
      }
      if (StartsWith(text_, i_, "<?")) return SkipPast("?>", "unterminated processing instruction");
      if (StartsWith(text_, i_, "<!")) {
        const size_t end = EndOfDeclaration(text_, i_);
        if (end == std::string::npos) return Fail(i_, "unterminated declaration");
        i_ = end + 1;
        return;
      }
      if (StartsWith(text_, i_, "</")) return EndTag();
      return StartTag();
    }
    if (c == '&') {
      if (stack_.empty()) return Fail(i_, "reference outside the root element");
      return Reference();
    }
    if (stack_.empty() && !IsSpace(c)) {
      return Fail(i_,
                  root_closed_ ? "text after the root element" : "text before the root element");
    }
    ++i_;
  }

  const std::string& text_;
  LineCounter lines_;
  size_t i_ = 0;
  std::vector<std::pair<std::string, int>> stack_;  // open elements: name, line
  bool root_seen_ = false, root_closed_ = false;
  int line_ = 0;
  std::string what_;
};

}  // namespace

int FindXmlSyntaxError(const std::string& text, std::string* what) {
  return XmlScanner(text).Run(what);
}

}  // namespace citymatch
