#pragma once

#include <string>

namespace citymatch {

// Whether `text` is well-formed UTF-8 (no overlong forms, surrogates or
// code points above U+10FFFF). JSON output can only hold UTF-8, so text
// read from input files (paths in pairs and cameras files) is checked.
bool IsValidUtf8(const std::string& text);

// Error "file:line: not valid UTF-8 ..." unless `text` is UTF-8.
void CheckUtf8Line(const std::string& file, int line, const std::string& text);

}  // namespace citymatch
