#include "citymatch/apps/commands.h"

#include <CLI/CLI.hpp>
#include <cstdio>

#include "citymatch/core/version.h"

namespace citymatch {

int RunCli(int argc, char** argv) {
  CLI::App app{"citymatch: match camera images to textured city models and benchmark matchers"};
  app.set_version_flag("--version", std::string("citymatch ") + CITYMATCH_VERSION);
  app.require_subcommand(1);
  CLI11_PARSE(app, argc, argv);
  return 0;
}

}  // namespace citymatch
