// citymatch compare
#include <filesystem>
#include <iostream>
#include <memory>

#include "citymatch/apps/commands.h"
#include "citymatch/core/file_util.h"
#include "citymatch/eval/compare.h"
#include "citymatch/eval/output_paths.h"
#include "citymatch/viz/error_curves.h"

namespace citymatch {
namespace {

struct CompareState {
  std::vector<std::string> dirs;
  std::string format = "md", out, plot;
};

int RunCompare(const CompareState& s) {
  const std::string table = CompareTable(s.dirs, s.format);
  if (s.out.empty()) {
    std::cout << table;
  } else {
    WriteFileAtomic(s.out, table);
    std::cout << "wrote " << s.out << "\n";
  }
  const std::string png = ComparePlotPath(s.out, s.plot);
  WriteComparePlot(s.dirs, png);
  // The plot's path in full: without --out and --plot it lands in the
  // current folder, which the user did not name.
  const std::string shown = std::filesystem::absolute(png).lexically_normal().string();
  if (s.out.empty() && s.plot.empty()) {
    std::cout << "wrote the error-curve plot to " << shown
              << " (the default without --out or --plot: compare.png in the current folder)\n";
  } else {
    std::cout << "wrote the error-curve plot to " << shown << "\n";
  }
  return 0;
}

}  // namespace

void AddCompareCommand(CLI::App* app, CommandList* commands) {
  auto s = std::make_shared<CompareState>();
  CLI::App* cmd = app->add_subcommand(
      "compare", "one table (and one error-curve plot) across the results of several evals");
  cmd->add_option("dirs", s->dirs, "result folders (each with summary.json, pairs.jsonl)")
      ->required();
  cmd->add_option("--format", s->format, "md or csv")
      ->check(CLI::IsMember({"md", "csv"}))
      ->capture_default_str();
  cmd->add_option("--out", s->out, "write the table to this file instead of stdout");
  cmd->add_option("--plot", s->plot,
                  "PNG of every method's cumulative error curve (default: beside --out, "
                  "or compare.png)");
  commands->push_back({cmd, [s] { return RunCompare(*s); }});
}

}  // namespace citymatch
