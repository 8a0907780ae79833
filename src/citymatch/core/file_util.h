#pragma once

#include <string>
#include <vector>

namespace citymatch {

// Writes `contents` to `path` through a temporary file in the same folder
// and a rename, so a reader never sees a half-written file.
void WriteFileAtomic(const std::string& path, const std::string& contents);

std::string ReadFile(const std::string& path);

// Splits text into lines, dropping a trailing '\r' (the seed files are CRLF).
std::vector<std::string> SplitLines(const std::string& text);

// Splits on runs of spaces/tabs.
std::vector<std::string> SplitWhitespace(const std::string& line);

// Parses a finite double; returns false on garbage, trailing characters,
// inf or nan.
bool ParseFiniteDouble(const std::string& token, double* value);

bool FileExists(const std::string& path);
void CreateDirectories(const std::string& path);
std::string JoinPath(const std::string& a, const std::string& b);
std::string DirName(const std::string& path);
std::string BaseName(const std::string& path);
bool IsAbsolutePath(const std::string& path);

}  // namespace citymatch
