// citymatch localize
#include <cstdio>
#include <iostream>
#include <memory>

#include "citymatch/apps/commands.h"
#include "citymatch/eval/tum_benchmark.h"
#include "citymatch/localization/localize.h"

namespace citymatch {
namespace {

struct LocalizeState {
  LocalizeOptions options;
  std::vector<double> prior;
  std::vector<std::string> sets;
};

int RunLocalize(LocalizeOptions lo, const std::vector<double>& prior,
                const std::vector<std::string>& sets) {
  lo.method_options.settings = ParseSets(sets);
  if (!prior.empty()) {
    lo.has_prior = true;
    lo.prior_position = Eigen::Vector3d(prior[0], prior[1], prior[2]);
  }
  lo.feature_cache_dir = DefaultFeatureCacheDir();
  const LocalizeResult r = Localize(lo);
  std::cout << r.ToJson().dump(2) << "\n";
  if (!r.success) {
    std::fprintf(stderr, "citymatch: cannot localize %s: %s\n", lo.image_path.c_str(),
                 r.reason.c_str());
    return 3;
  }
  if (!lo.out_file.empty()) std::cout << "wrote " << lo.out_file << "\n";
  return 0;
}

}  // namespace

void AddLocalizeCommand(CLI::App* app, CommandList* commands) {
  auto s = std::make_shared<LocalizeState>();
  LocalizeOptions& lo = s->options;
  CLI::App* cmd = app->add_subcommand(
      "localize", "absolute pose of an image from its matches to the model's facades");
  cmd->add_option("--facades", lo.facades_dir, "facades folder (texture_coords.json, images)")
      ->required();
  cmd->add_option("--image", lo.image_path, "camera image")->required();
  cmd->add_option("--camera", lo.camera_file,
                  "CAM.json: fx, fy, cx, cy, width, height, optional distortion")
      ->required();
  cmd->add_option("--prior-position", s->prior, "E N U of a position prior (model CRS)")
      ->expected(3);
  cmd->add_option("--prior-radius", lo.prior_radius_m, "metres around the prior")
      ->capture_default_str();
  cmd->add_option("--method", lo.method, "matching method")->capture_default_str();
  cmd->add_option("--estimator", lo.estimator, "PnP estimator: opencv or magsac")
      ->check(CLI::IsMember({"opencv", "magsac"}))
      ->capture_default_str();
  cmd->add_option("--out", lo.out_file, "pose.json (written only for an accepted pose)");
  cmd->add_option("--viz", lo.viz_file, "PNG of the matches of the best facade");
  AddSetOption(cmd, &s->sets);
  commands->push_back({cmd, [s] { return RunLocalize(s->options, s->prior, s->sets); }});
}

}  // namespace citymatch
