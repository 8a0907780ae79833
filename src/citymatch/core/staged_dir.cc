#include "citymatch/core/staged_dir.h"

#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <filesystem>
#include <random>

#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"

namespace citymatch {

namespace fs = std::filesystem;

namespace {

std::string UniqueSuffix() {
  std::random_device rd;
  return std::to_string(::getpid()) + "-" + std::to_string(rd());
}

// Moves one staged entry onto `target`: a folder first moves the old folder
// aside, so the new one goes in with one rename and the old is removed after.
void MoveInto(const fs::path& staged, const fs::path& target) {
  std::error_code ec;
  if (fs::is_directory(staged, ec)) {
    fs::path old;
    if (fs::exists(target, ec)) {
      old = target.parent_path() / ("." + target.filename().string() + ".old-" + UniqueSuffix());
      fs::rename(target, old, ec);
      if (ec)
        ThrowError(target.string() + ": cannot move the earlier output aside: " + ec.message());
    }
    fs::rename(staged, target, ec);
    if (ec) {
      if (!old.empty()) fs::rename(old, target, ec);
      ThrowError(target.string() + ": cannot move the new output into place: " + ec.message());
    }
    if (!old.empty()) fs::remove_all(old, ec);
    return;
  }
  if (fs::is_directory(target, ec)) {
    ThrowError(target.string() + ": is a folder; the output file cannot replace it");
  }
  fs::rename(staged, target, ec);
  if (ec) ThrowError(target.string() + ": cannot move the new output into place: " + ec.message());
}

// Staging folders (".staging-<pid>-<n>") and folders moved aside
// (".<name>.old-<pid>-<n>") of runs that were killed: removed when their
// process is gone, so an interrupted run leaves no clutter for long.
void RemoveLeftovers(const std::string& dir) {
  std::error_code ec;
  for (const fs::directory_entry& e : fs::directory_iterator(dir, ec)) {
    const std::string name = e.path().filename().string();
    size_t at = std::string::npos;
    if (name.rfind(".staging-", 0) == 0) {
      at = std::string(".staging-").size();
    } else if (name[0] == '.' && name.find(".old-") != std::string::npos) {
      at = name.find(".old-") + 5;
    }
    if (at == std::string::npos) continue;
    const long pid = std::strtol(name.c_str() + at, nullptr, 10);
    if (pid <= 0 || ::kill(static_cast<pid_t>(pid), 0) == 0 || errno != ESRCH) continue;
    std::error_code remove_ec;
    fs::remove_all(e.path(), remove_ec);
  }
}

}  // namespace

StagedDir::StagedDir(const std::string& dir) : dir_(dir) {
  std::error_code ec;
  if (fs::exists(dir, ec) && !fs::is_directory(dir, ec)) {
    ThrowError(dir + ": exists and is not a folder (expected an output folder)");
  }
  CreateDirectories(dir);
  RemoveLeftovers(dir);
  staging_ = JoinPath(dir, ".staging-" + UniqueSuffix());
  CreateDirectories(staging_);
}

StagedDir::~StagedDir() {
  std::error_code ec;
  fs::remove_all(staging_, ec);  // nothing left when committed; a failed result otherwise
}

void StagedDir::Commit(const std::vector<std::string>& last) {
  if (committed_) ThrowError(dir_ + ": staged output committed twice");
  std::vector<std::string> first;
  std::error_code ec;
  for (const fs::directory_entry& e : fs::directory_iterator(staging_, ec)) {
    const std::string name = e.path().filename().string();
    if (std::find(last.begin(), last.end(), name) == last.end()) first.push_back(name);
  }
  if (ec) ThrowError(staging_ + ": cannot list the staged output: " + ec.message());
  std::sort(first.begin(), first.end());
  for (const std::string& name : first) {
    MoveInto(fs::path(staging_) / name, fs::path(dir_) / name);
  }
  for (const std::string& name : last) {
    const fs::path staged = fs::path(staging_) / name;
    if (fs::exists(staged, ec)) MoveInto(staged, fs::path(dir_) / name);
  }
  committed_ = true;
}

}  // namespace citymatch
