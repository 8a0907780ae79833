// citymatch demo
#include <cstdio>
#include <iostream>
#include <memory>

#include "citymatch/apps/commands.h"
#include "citymatch/eval/demo.h"
#include "citymatch/eval/tum_benchmark.h"

namespace citymatch {
namespace {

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
  for (const std::string& m : r.not_run) std::cout << "not run: " << m << "\n";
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
