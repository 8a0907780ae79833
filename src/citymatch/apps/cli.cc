#include "citymatch/apps/cli.h"

#include <string>

#include "citymatch/apps/commands.h"
#include "citymatch/core/error.h"
#include "citymatch/core/log.h"
#include "citymatch/core/version.h"
#include "citymatch/nn/torch_threads.h"
#include "citymatch/nn/weights.h"

namespace citymatch {

void AddSetOption(CLI::App* cmd, std::vector<std::string>* sets) {
  cmd->add_option("--set", *sets,
                  "KEY=VALUE override of a method setting (repeatable; `citymatch methods` lists "
                  "them), e.g. matcher.depth_confidence=0.95");
}

MethodSettings ParseSets(const std::vector<std::string>& sets) {
  MethodOptions mo;
  for (const std::string& kv : sets) AddMethodSetting(kv, &mo);
  return mo.settings;
}

namespace {
std::vector<std::string> g_arguments;
}  // namespace

const std::vector<std::string>& CliArguments() { return g_arguments; }

int RunCli(int argc, char** argv) {
  g_arguments.assign(argv + std::min(argc, 1), argv + argc);
  CLI::App app{"citymatch: localize cameras against textured city models and benchmark matchers"};
  app.set_version_flag("--version", std::string("citymatch ") + CITYMATCH_VERSION);
  app.require_subcommand(1);
  bool quiet = false;
  app.add_flag("-q,--quiet", quiet, "only warnings and errors on stderr");
  std::string weights_dir;
  app.add_option("--weights-dir", weights_dir,
                 "folder searched first for weight files (then $CITYMATCH_WEIGHTS, "
                 "~/.cache/citymatch/weights)");
  bool allow_unverified = false;
  app.add_flag("--allow-unverified-weights", allow_unverified,
               "use weight files that fail their known SHA-256 (summaries list them)");
  int threads = 0;
  app.add_option("--threads", threads,
                 "LibTorch intra-op threads (default: all cores, or $CITYMATCH_TORCH_THREADS)")
      ->check(AtLeast(0));

  // `citymatch --help` lists the subcommands in this order.
  CommandList commands;
  AddEvalCommands(&app, &commands);
  AddMethodsCommand(&app, &commands);
  AddSynthCommand(&app, &commands);
  AddWeightsCommands(&app, &commands);
  AddCitygmlCommands(&app, &commands);
  AddPairsCommand(&app, &commands);
  AddLocalizeCommand(&app, &commands);
  AddBenchCommands(&app, &commands);
  AddCompareCommand(&app, &commands);
  AddDemoCommand(&app, &commands);
  AddMergeCommand(&app, &commands);
  AddHelpExamples(&app);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // --help and --version exit 0; a bad option or value is a user error: 1.
    return app.exit(e) == 0 ? 0 : 1;
  }
  if (quiet) SetLogLevel(LogLevel::kWarning);
  if (!weights_dir.empty()) SetWeightsDir(weights_dir);
  SetAllowUnverifiedWeights(allow_unverified);
  if (threads < 0) ThrowError("--threads: expected a positive count");
  SetTorchThreads(threads);
  for (const Command& c : commands) {
    if (c.app->parsed()) return c.run();
  }
  return 0;
}

}  // namespace citymatch
