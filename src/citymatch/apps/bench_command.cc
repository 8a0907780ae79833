// citymatch bench extract | match
#include <iostream>
#include <memory>

#include "citymatch/apps/commands.h"
#include "citymatch/eval/bench.h"

namespace citymatch {
namespace {

// Flags both bench commands share; --method and --set bind to one variable
// for both, as only one command runs.
struct BenchState {
  BenchExtractOptions extract;
  BenchMatchOptions match;
  std::string method;
  std::vector<std::string> sets;
  bool synthetic_weights = false;
};

constexpr const char* kSyntheticHelp =
    "replace missing weight files by synthetic ones with the official shapes (timings only; "
    "the results mean nothing)";

// Both bench commands: the shared flags into their options, then the
// measurement's report.
template <typename Options, typename Result>
int RunBench(const BenchState& s, Options o, Result (*bench)(const Options&),
             std::string (*format)(const Result&)) {
  UseSyntheticWeightsWhenMissing(s.synthetic_weights);
  o.method = s.method;
  o.settings = ParseSets(s.sets);
  std::cout << format(bench(o));
  return 0;
}

}  // namespace

void AddBenchCommands(CLI::App* app, CommandList* commands) {
  auto s = std::make_shared<BenchState>();
  CLI::App* bench = app->add_subcommand("bench", "speed and memory measurements");
  bench->require_subcommand(1);

  CLI::App* extract = bench->add_subcommand("extract", "time per image of an extractor");
  BenchExtractOptions& e = s->extract;
  extract->add_option("--method", s->method, "method name")->required();
  extract->add_option("--size", e.size, "long side in px")->capture_default_str();
  extract->add_option("--repeat", e.repeat, "timed runs")->capture_default_str();
  extract->add_option("--image", e.image, "image to extract (default: a procedural street image)");
  AddSetOption(extract, &s->sets);
  extract->add_flag("--synthetic-weights", s->synthetic_weights, kSyntheticHelp);

  CLI::App* match = bench->add_subcommand(
      "match", "time per pair of a matcher (2048 keypoints per image) and peak memory");
  BenchMatchOptions& m = s->match;
  match->add_option("--method", s->method, "method name")->required();
  match->add_option("--size", m.size,
                    "long side in px (default: the method's reference, 1600; LoFTR 1024)");
  match->add_option("--keypoints", m.keypoints, "keypoints per image (LoFTR: matches)")
      ->capture_default_str();
  match->add_option("--repeat", m.repeat, "timed runs")->capture_default_str();
  match->add_option("--image0", m.image0, "first image (default: a procedural facade)");
  match->add_option("--image1", m.image1, "second image (default: a procedural view)");
  AddSetOption(match, &s->sets);
  match->add_flag("--synthetic-weights", s->synthetic_weights, kSyntheticHelp);

  commands->push_back(
      {extract, [s] { return RunBench(*s, s->extract, BenchExtract, FormatBenchExtract); }});
  commands->push_back(
      {match, [s] { return RunBench(*s, s->match, BenchMatch, FormatBenchMatch); }});
}

}  // namespace citymatch
