#include "fuzz_input.h"

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <system_error>

#include "citymatch/core/log.h"

namespace citymatch {
namespace fuzz {
namespace {

namespace fs = std::filesystem;

struct TempDir {
  std::string path;
  std::map<std::string, std::string> files;  // file name -> full path

  TempDir() {
    std::string pattern = (fs::temp_directory_path() / "citymatch_fuzz_XXXXXX").string();
    if (mkdtemp(pattern.data()) == nullptr) {
      std::perror("fuzz: mkdtemp");
      std::abort();
    }
    path = pattern;
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
};

TempDir& Dir() {
  static TempDir dir;  // destroyed at exit, which removes the folder
  return dir;
}

}  // namespace

const std::string& WriteInput(const uint8_t* data, size_t size, const std::string& file_name) {
  TempDir& dir = Dir();
  auto it = dir.files.find(file_name);
  if (it == dir.files.end()) {
    it = dir.files.emplace(file_name, dir.path + "/" + file_name).first;
  }
  FILE* f = std::fopen(it->second.c_str(), "wb");
  if (f == nullptr || (size > 0 && std::fwrite(data, 1, size, f) != size) || std::fclose(f) != 0) {
    std::perror("fuzz: cannot write the input file");
    std::abort();
  }
  return it->second;
}

void QuietLogging() {
  static const bool done = [] {
    SetLogLevel(LogLevel::kQuiet);
    return true;
  }();
  (void)done;
}

void RoundTripFailed(const std::string& what) {
  std::fprintf(stderr, "fuzz: round trip through the writer failed: %s\n", what.c_str());
  std::abort();
}

}  // namespace fuzz
}  // namespace citymatch
