// citymatch pairs
#include <iostream>
#include <memory>

#include "citymatch/apps/commands.h"
#include "citymatch/localization/pair_selection.h"

namespace citymatch {
namespace {

struct PairsState {
  PairSelectionOptions options;
  std::string measure = "facade";
  std::string candidates = "index";
};

int RunPairs(PairSelectionOptions o, const std::string& measure, const std::string& candidates) {
  o.visible_measure = ParseVisibleMeasure(measure);
  o.candidate_search = ParseCandidateSearch(candidates);
  const PairSelectionReport r = RunPairsSelection(o);
  std::cout << "pairs: " << r.pairs.size() << " of " << r.num_facades << " facades x "
            << r.num_cameras << " cameras; rejected: " << r.rejected_behind << " behind, "
            << r.rejected_distance << " too far, " << r.rejected_angle << " too oblique, "
            << r.rejected_visible << " too little visible, " << r.rejected_occluded << " occluded, "
            << r.rejected_outside_view << " outside the view (index)\n"
            << "visibility tests: " << r.visibility_tests
            << ", faces in z-buffers: " << r.occluders_rasterised << "\nwrote " << o.out_file
            << "\n";
  return 0;
}

}  // namespace

void AddPairsCommand(CLI::App* app, CommandList* commands) {
  auto s = std::make_shared<PairsState>();
  PairSelectionOptions& ps = s->options;
  CLI::App* cmd = app->add_subcommand(
      "pairs", "facade/camera pairs where the facade is visible (seed pairs format)");
  cmd->add_option("--facades", ps.facades_dir, "facades folder (texture_coords.json, images)")
      ->required();
  cmd->add_option("--cameras", ps.cameras_file,
                  "one line per image: image_path K(9) R(9) t(3) width height")
      ->required();
  cmd->add_option("--out", ps.out_file, "pairs file to write")->required();
  cmd->add_option("--max-distance", ps.max_distance_m, "metres (0: no limit)")
      ->check(AtLeast(0))
      ->capture_default_str();
  cmd->add_option("--min-visible", ps.min_visible, "least visible fraction (see --visible-measure)")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  cmd->add_option("--max-angle", ps.max_angle_deg,
                  "largest angle between the view and the facade normal (deg)")
      ->check(CLI::Range(0.0, 180.0))
      ->capture_default_str();
  cmd->add_flag("--occlusion", ps.occlusion, "drop pairs hidden by other faces (depth test)");
  cmd->add_option("--visible-measure", s->measure,
                  "facade: visible part of the facade's projection; image: share of the "
                  "image the facade covers")
      ->check(CLI::IsMember({"facade", "image"}))
      ->capture_default_str();
  cmd->add_option("--candidates", s->candidates,
                  "index: facades and occluders from the R-tree of facade boxes (the camera's "
                  "view region); brute-force: every facade with every camera (same pairs)")
      ->check(CLI::IsMember({"index", "brute-force"}))
      ->capture_default_str();
  commands->push_back({cmd, [s] { return RunPairs(s->options, s->measure, s->candidates); }});
}

}  // namespace citymatch
