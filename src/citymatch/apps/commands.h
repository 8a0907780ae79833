#pragma once

// The subcommands of the citymatch CLI. Each Add*Command binds its flags to
// the options of one library call and appends how to run it; RunCli runs
// the one that was parsed once the global options are applied.
#include <CLI/CLI.hpp>
#include <functional>
#include <string>
#include <vector>

#include "citymatch/datasets/synthetic.h"
#include "citymatch/matching/method.h"

namespace citymatch {

struct Command {
  CLI::App* app = nullptr;   // the subcommand whose parsed() selects it
  std::function<int()> run;  // the exit status
};
using CommandList = std::vector<Command>;

void AddEvalCommands(CLI::App* app, CommandList* commands);  // eval tum|hpatches|megadepth1500
void AddLocalizeCommand(CLI::App* app, CommandList* commands);
void AddPairsCommand(CLI::App* app, CommandList* commands);
void AddCitygmlCommands(CLI::App* app, CommandList* commands);  // citygml extract
void AddSynthCommand(CLI::App* app, CommandList* commands);
void AddWeightsCommands(CLI::App* app, CommandList* commands);  // weights list|verify|fetch
void AddBenchCommands(CLI::App* app, CommandList* commands);    // bench extract|match
void AddCompareCommand(CLI::App* app, CommandList* commands);
void AddMethodsCommand(CLI::App* app, CommandList* commands);
void AddDemoCommand(CLI::App* app, CommandList* commands);
void AddMergeCommand(CLI::App* app, CommandList* commands);  // merge OUT SHARD...

// The arguments of this invocation (without the program name), as RunCli
// received them.
const std::vector<std::string>& CliArguments();
// Sets the "Example:" footer of the program and of every subcommand
// (help_examples.cc); call once all commands are added.
void AddHelpExamples(CLI::App* app);

// --set KEY=VALUE (repeatable) and its parse into method settings.
void AddSetOption(CLI::App* cmd, std::vector<std::string>* sets);
MethodSettings ParseSets(const std::vector<std::string>& sets);

// Checks of numeric options whose messages read "--jobs: must be >= 1, got
// 0" (CLI11's own ranges print the limits of a double).
CLI::Validator AtLeast(double min);  // value >= min
CLI::Validator Positive();           // value > 0

// The synth report as `synth` and `demo` show it: messages on stderr, the
// counts on stdout.
void PrintSynthReport(const SynthReport& report);

}  // namespace citymatch
