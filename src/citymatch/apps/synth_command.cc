// citymatch synth
#include <iostream>
#include <memory>

#include "citymatch/apps/commands.h"
#include "citymatch/core/error.h"
#include "citymatch/datasets/synthetic.h"

namespace citymatch {
namespace {

struct SynthState {
  std::string from, out;
  int max_pairs = 0;
  uint64_t seed = 0;
  double min_coverage = 0.02;
  bool procedural = false;
};

int RunSynth(const SynthState& s) {
  if (s.procedural == !s.from.empty()) {
    ThrowError("synth: give exactly one of --from PAIRS_FILE or --procedural");
  }
  if (s.procedural) {
    SynthProceduralOptions o;
    o.out_dir = s.out;
    o.seed = s.seed;
    PrintSynthReport(SynthesizeProcedural(o));
  } else {
    SynthFromPairsOptions o;
    o.pairs_file = s.from;
    o.out_dir = s.out;
    o.max_pairs = s.max_pairs;
    o.seed = s.seed;
    o.min_coverage = s.min_coverage;
    PrintSynthReport(SynthesizeFromPairs(o));
  }
  return 0;
}

}  // namespace

void PrintSynthReport(const SynthReport& r) {
  for (const std::string& m : r.messages) std::cerr << m << "\n";
  std::cout << "wrote " << r.written << " pairs; skipped " << r.skipped_coverage
            << " below the coverage threshold and " << r.skipped_other << " for other reasons\n";
}

void AddSynthCommand(CLI::App* app, CommandList* commands) {
  auto s = std::make_shared<SynthState>();
  CLI::App* cmd = app->add_subcommand(
      "synth", "render a synthetic camera-to-texture dataset with exact ground truth");
  cmd->add_option("--from", s->from, "seed-layout pairs file whose poses and textures to render");
  cmd->add_flag("--procedural", s->procedural,
                "generate textures, a street scene and a trajectory (needs no input)");
  cmd->add_option("--out", s->out, "output dataset folder")->required();
  cmd->add_option("--max-pairs", s->max_pairs, "stop after writing N pairs (0: all)")
      ->check(AtLeast(0))
      ->capture_default_str();
  cmd->add_option("--seed", s->seed, "random seed")->capture_default_str();
  cmd->add_option("--min-coverage", s->min_coverage,
                  "skip pairs whose facade covers less than this fraction of the image")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  commands->push_back({cmd, [s] { return RunSynth(*s); }});
}

}  // namespace citymatch
