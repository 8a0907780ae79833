#include "citymatch/citygml/staging_dir.h"

#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <vector>

#include "citymatch/core/error.h"

namespace citymatch {

namespace fs = std::filesystem;

StagingDir::StagingDir(const std::string& out_dir) : out_dir_(out_dir) {
  std::error_code ec;
  fs::path out = fs::absolute(out_dir, ec).lexically_normal();
  if (out.filename().empty()) out = out.parent_path();
  // Beside the output, on the same file system, so the commit is a rename.
  const fs::path dir = out.parent_path() /
                       ("." + out.filename().string() + ".staging-" + std::to_string(::getpid()));
  fs::remove_all(dir, ec);
  fs::create_directories(dir, ec);
  if (ec) ThrowError(dir.string() + ": cannot create the staging folder: " + ec.message());
  dir_ = dir.string();
}

StagingDir::~StagingDir() {
  std::error_code ec;
  fs::remove_all(dir_, ec);
}

std::string StagingDir::Path(const std::string& name) const {
  return (fs::path(dir_) / name).string();
}

void StagingDir::Commit(const std::vector<std::string>& last) {
  std::error_code ec;
  fs::create_directories(out_dir_, ec);
  if (ec) ThrowError(out_dir_ + ": cannot create the output folder: " + ec.message());
  std::vector<std::string> names;
  for (const auto& entry : fs::directory_iterator(dir_)) {
    const std::string name = entry.path().filename().string();
    if (std::find(last.begin(), last.end(), name) == last.end()) names.push_back(name);
  }
  std::sort(names.begin(), names.end());
  for (const std::string& name : last) {
    if (fs::exists(fs::path(dir_) / name)) names.push_back(name);
  }
  for (const std::string& name : names) {
    const fs::path target = fs::path(out_dir_) / name;
    fs::rename(fs::path(dir_) / name, target, ec);
    if (ec) ThrowError(target.string() + ": cannot move the new file into place: " + ec.message());
  }
}

}  // namespace citymatch
