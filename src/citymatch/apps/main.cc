#include <cstdio>
#include <exception>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <string>

#include "citymatch/apps/cli.h"
#include "citymatch/apps/mpi_eval.h"
#include "citymatch/core/error.h"

namespace {

int Fail(const std::string& message) {
  std::fprintf(stderr, "citymatch: error: %s\n", message.c_str());
  return 1;
}

// "operation: 'path1' ['path2']: reason", from what the library recorded.
std::string FilesystemMessage(const std::filesystem::filesystem_error& e) {
  std::string m = "file operation failed: " + e.code().message();
  if (!e.path1().empty()) m += ": '" + e.path1().string() + "'";
  if (!e.path2().empty()) m += " -> '" + e.path2().string() + "'";
  return m + " (" + e.what() + ")";
}

}  // namespace

// Errors in the input or the environment exit 1 with their message; only
// what no input can explain (a broken invariant of the program) is an
// internal error, exit 2.
int main(int argc, char** argv) {
  const citymatch::MpiSession mpi(&argc, &argv);
  try {
    return citymatch::RunCli(argc, argv);
  } catch (const citymatch::Error& e) {
    return Fail(e.what());
  } catch (const std::filesystem::filesystem_error& e) {
    return Fail(FilesystemMessage(e));
  } catch (const cv::Exception& e) {
    // OpenCV reports unreadable or unsupported image data and sizes it
    // cannot allocate this way.
    return Fail("OpenCV: " + e.err + " (in " + e.func + ")");
  } catch (const std::bad_alloc&) {
    return Fail("out of memory (an input too large for this machine?)");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "citymatch: internal error: %s\n", e.what());
    return 2;
  }
}
