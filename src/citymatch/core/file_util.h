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
// Creates `path` and its parents; Error naming the path (also when it, or a
// parent, exists as a file).
void CreateDirectories(const std::string& path);
// Error naming `option` and `path` when the path exists and is not a folder
// (an output folder given as a file).
void CheckOutputFolder(const std::string& path, const std::string& option);
std::string JoinPath(const std::string& a, const std::string& b);
std::string DirName(const std::string& path);
std::string BaseName(const std::string& path);
bool IsAbsolutePath(const std::string& path);

}  // namespace citymatch
