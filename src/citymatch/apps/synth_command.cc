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
  int city = 0;
  int cameras = -1;
  int texture_size = 64;
  bool no_textures = false;
};

int RunCity(const SynthState& s) {
  SynthCityOptions o;
  o.out_dir = s.out;
  o.seed = s.seed;
  o.num_buildings = s.city;
  o.num_cameras = s.cameras;
  o.texture_long_side = s.texture_size;
  o.write_textures = !s.no_textures;
  const SynthCityReport r = SynthesizeCity(o);
  std::cout << "wrote a city of " << r.buildings << " buildings (" << r.walls << " textured walls, "
            << r.extent_x_m << " x " << r.extent_y_m << " m) and " << r.cameras << " cameras to "
            << s.out << "\n";
  return 0;
}

int RunSynth(const SynthState& s) {
  if ((s.city > 0 || s.cameras >= 0 || s.no_textures) && !s.procedural) {
    ThrowError("synth: --city, --cameras and --no-textures go with --procedural");
  }
  if ((s.cameras >= 0 || s.no_textures) && s.city == 0) {
    ThrowError("synth: --cameras and --no-textures go with --city N");
  }
  if (s.procedural == !s.from.empty()) {
    ThrowError("synth: give exactly one of --from PAIRS_FILE or --procedural");
  }
  if (s.city > 0) return RunCity(s);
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
  cmd->add_option("--city", s->city,
                  "with --procedural: a city of N box buildings (4 textured walls each) on a "
                  "street grid and a camera list along its streets, for city-scale measurements")
      ->check(CLI::Range(1, 10000000));
  cmd->add_option("--cameras", s->cameras, "with --city: cameras along the streets (default N/2.5)")
      ->check(AtLeast(0));
  cmd->add_option("--texture-size", s->texture_size, "with --city: long side of each wall texture")
      ->check(CLI::Range(8, 4096))
      ->capture_default_str();
  cmd->add_flag("--no-textures", s->no_textures,
                "with --city: write texture_coords.json, facades.json and cameras.txt only");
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
