#include "citymatch/core/file_util.h"

#include <unistd.h>

#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include "citymatch/core/error.h"

namespace citymatch {

namespace fs = std::filesystem;

void WriteFileAtomic(const std::string& path, const std::string& contents) {
  const fs::path target(path);
  if (target.has_parent_path()) CreateDirectories(target.parent_path().string());
  std::random_device rd;
  const std::string tmp = path + ".tmp." + std::to_string(::getpid()) + "." + std::to_string(rd());
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) ThrowError(path + ": cannot open for writing: " + std::strerror(errno));
    out.write(contents.data(), static_cast<std::streamsize>(contents.size()));
    out.flush();
    if (!out) {
      std::remove(tmp.c_str());
      ThrowError(path + ": write failed: " + std::strerror(errno));
    }
  }
  std::error_code ec;
  fs::rename(tmp, target, ec);
  if (ec) {
    std::remove(tmp.c_str());
    ThrowError(path + ": cannot rename temporary file into place: " + ec.message());
  }
}

std::string ReadFile(const std::string& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) ThrowError(path + ": file not found");
  if (fs::is_directory(path, ec)) ThrowError(path + ": is a directory, expected a file");
  std::ifstream in(path, std::ios::binary);
  if (!in) ThrowError(path + ": cannot open: " + std::strerror(errno));
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::vector<std::string> SplitLines(const std::string& text) {
  std::vector<std::string> lines;
  std::string current;
  for (char c : text) {
    if (c == '\n') {
      if (!current.empty() && current.back() == '\r') current.pop_back();
      lines.push_back(current);
      current.clear();
    } else {
      current.push_back(c);
    }
  }
  if (!current.empty()) {
    if (current.back() == '\r') current.pop_back();
    lines.push_back(current);
  }
  return lines;
}

std::vector<std::string> SplitWhitespace(const std::string& line) {
  std::vector<std::string> tokens;
  std::string current;
  for (char c : line) {
    if (c == ' ' || c == '\t' || c == '\r' || c == '\n') {
      if (!current.empty()) tokens.push_back(current);
      current.clear();
    } else {
      current.push_back(c);
    }
  }
  if (!current.empty()) tokens.push_back(current);
  return tokens;
}

bool ParseFiniteDouble(const std::string& token, double* value) {
  // Decimal only: strtod would also skip leading spaces and read hex
  // ("0x10") and "infinity".
  if (token.empty()) return false;
  const char c0 = token[0];
  if (!(std::isdigit(static_cast<unsigned char>(c0)) || c0 == '+' || c0 == '-' || c0 == '.')) {
    return false;
  }
  if (token.find_first_of("xXpP") != std::string::npos) return false;
  errno = 0;
  char* end = nullptr;
  const double v = std::strtod(token.c_str(), &end);
  if (end != token.c_str() + token.size() || errno == ERANGE || !std::isfinite(v)) return false;
  *value = v;
  return true;
}

bool FileExists(const std::string& path) {
  std::error_code ec;
  return fs::is_regular_file(path, ec);
}

void CreateDirectories(const std::string& path) {
  std::error_code ec;
  if (fs::is_directory(path, ec)) return;
  if (fs::exists(path, ec)) ThrowError(path + ": exists and is not a folder");
  fs::create_directories(path, ec);
  if (ec) ThrowError(path + ": cannot create directory: " + ec.message());
}

void CheckOutputFolder(const std::string& path, const std::string& option) {
  std::error_code ec;
  if (fs::exists(path, ec) && !fs::is_directory(path, ec)) {
    ThrowError(option + " " + path + ": exists and is not a folder (expected an output folder)");
  }
}

std::string JoinPath(const std::string& a, const std::string& b) {
  if (a.empty() || IsAbsolutePath(b)) return b;
  return (fs::path(a) / b).string();
}

std::string DirName(const std::string& path) { return fs::path(path).parent_path().string(); }

std::string BaseName(const std::string& path) { return fs::path(path).filename().string(); }

bool IsAbsolutePath(const std::string& path) { return !path.empty() && path[0] == '/'; }

}  // namespace citymatch
