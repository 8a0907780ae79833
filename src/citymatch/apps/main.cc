#include <cstdio>
#include <exception>

#include "citymatch/apps/cli.h"
#include "citymatch/core/error.h"

int main(int argc, char** argv) {
  try {
    return citymatch::RunCli(argc, argv);
  } catch (const citymatch::Error& e) {
    std::fprintf(stderr, "citymatch: error: %s\n", e.what());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "citymatch: internal error: %s\n", e.what());
    return 2;
  }
}
