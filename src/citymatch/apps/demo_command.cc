// citymatch demo
#include <cstdio>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "citymatch/apps/commands.h"
#include "citymatch/eval/demo.h"
#include "citymatch/eval/tum_benchmark.h"

namespace citymatch {
namespace {

// The methods that could not run: those lacking weight files in one line
// with one hint, any other reason one line each.
void PrintNotRun(const std::vector<std::string>& not_run) {
  std::vector<std::string> no_weights;
  for (const std::string& entry : not_run) {
    const size_t colon = entry.find(": ");
    const std::string why = colon == std::string::npos ? "" : entry.substr(colon + 2);
    if (why.find("weights for ") != std::string::npos &&
        why.find(" missing") != std::string::npos) {
      no_weights.push_back(entry.substr(0, colon));
    } else {
      std::cout << "not run: " << entry << "\n";
    }
  }
  if (no_weights.empty()) return;
  std::cout << "not run (weights missing): ";
  for (size_t i = 0; i < no_weights.size(); ++i) std::cout << (i ? ", " : "") << no_weights[i];
  std::cout << "\n  `citymatch weights list` shows each file, its URL and where it is looked "
               "for; run with --weights-dir DIR (before `demo`) to use a folder holding them\n";
}

int RunDemoCommand(DemoOptions o) {
  o.on_generate = [](const std::string& data) {
    std::cout << "demo: generating the procedural street scene in " << data << "\n";
  };
  o.on_generated = PrintSynthReport;
  o.on_evaluate = [](const std::string& method) {
    std::cout << "demo: evaluating " << method << "\n" << std::flush;
  };
  const DemoResult r = RunDemo(o);
  std::cout << "\nCamera-to-texture pairs of the procedural scene ("
            << (r.summaries.empty() ? 0 : r.summaries.front()["num_pairs"].get<int>())
            << " pairs; AUC of rotation error in deg, translation and centre error in m):\n\n"
            << FormatTumTable(r.summaries);
  PrintNotRun(r.not_run);
  std::printf("demo finished in %.1f s\n", r.seconds);
  if (!r.removed) std::cout << "data and results kept in " << r.root << "\n";
  return 0;
}

}  // namespace

void AddDemoCommand(CLI::App* app, CommandList* commands) {
  auto o = std::make_shared<DemoOptions>();
  CLI::App* cmd = app->add_subcommand(
      "demo", "generate the built-in procedural dataset and compare every available method");
  cmd->add_option("--out", o->out_dir, "keep data and results in this folder");
  cmd->add_flag("--keep", o->keep, "keep the temporary folder");
  cmd->add_option("--max-pairs", o->max_pairs, "evaluate only the first N pairs (0: all)")
      ->check(AtLeast(0))
      ->capture_default_str();
  cmd->add_option("--seed", o->seed, "seed of the procedural scene")->capture_default_str();
  commands->push_back({cmd, [o] { return RunDemoCommand(*o); }});
}

}  // namespace citymatch
