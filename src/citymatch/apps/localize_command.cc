// citymatch localize
#include <algorithm>
#include <cstdio>
#include <iostream>
#include <memory>

#include "citymatch/apps/commands.h"
#include "citymatch/core/error.h"
#include "citymatch/eval/tum_benchmark.h"
#include "citymatch/geometry/pose_prior.h"
#include "citymatch/localization/localize.h"

namespace citymatch {
namespace {

struct LocalizeState {
  LocalizeOptions options;
  std::vector<double> prior;
  std::string prior_pose;
  bool radius_given = false;
  std::vector<std::string> sets;
};

// A pose prior's centre, orientation and search radius into `lo`: the
// radius is 3 sigma (at least 5 m) unless --prior-radius says otherwise.
void ApplyPosePrior(const PosePrior& p, bool radius_given, LocalizeOptions* lo) {
  lo->has_prior = true;
  lo->prior_position = p.center;
  if (!radius_given) lo->prior_radius_m = std::max(5.0, 3.0 * p.sigma_position_m);
  lo->has_prior_orientation = p.has_orientation;
  if (p.has_orientation) lo->prior_cam_from_world = p.CamFromWorld();
}

int RunLocalize(LocalizeOptions lo, const LocalizeState& s) {
  lo.method_options.settings = ParseSets(s.sets);
  if (!s.prior.empty() && !s.prior_pose.empty()) {
    ThrowError("localize: give --prior-position or --prior-pose, not both");
  }
  if (!s.prior.empty()) {
    lo.has_prior = true;
    lo.prior_position = Eigen::Vector3d(s.prior[0], s.prior[1], s.prior[2]);
  }
  if (!s.prior_pose.empty()) ApplyPosePrior(ReadPosePrior(s.prior_pose), s.radius_given, &lo);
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
  cmd->add_option("--prior-pose", s->prior_pose,
                  "JSON pose prior: {\"cam_from_world\": {\"R\": [9], \"t\": [3]}} or "
                  "{\"center\": [E, N, U], \"yaw_deg\", \"pitch_deg\", \"roll_deg\"}, with "
                  "optional \"sigma_position_m\", \"sigma_rotation_deg\"");
  cmd->add_option("--prior-radius", lo.prior_radius_m,
                  "metres around the prior (default 20; with --prior-pose 3 sigma, at least 5)")
      ->capture_default_str()
      ->each([s](const std::string&) { s->radius_given = true; });
  cmd->add_option("--reference", lo.reference,
                  "match against the facade 'texture's or a 'render' of the model at the prior "
                  "(auto: render when the prior has an orientation)")
      ->check(CLI::IsMember({"auto", "texture", "render"}))
      ->capture_default_str();
  cmd->add_option("--rotations", lo.rotations,
                  "texture reference: 4 tries the image turned by 0/90/180/270 degrees and keeps "
                  "the best verified pose (for methods that are not rotation invariant)")
      ->check(CLI::IsMember({1, 4}))
      ->capture_default_str();
  cmd->add_option("--render-rounds", lo.max_render_rounds,
                  "render reference: at most this many renders (stops when the pose moves < 1 cm "
                  "and 0.01 deg)")
      ->capture_default_str();
  cmd->add_option("--method", lo.method, "matching method")->capture_default_str();
  cmd->add_option("--estimator", lo.estimator, "PnP estimator: opencv or magsac")
      ->check(CLI::IsMember({"opencv", "magsac"}))
      ->capture_default_str();
  cmd->add_option("--out", lo.out_file, "pose.json (written only for an accepted pose)");
  cmd->add_option("--viz", lo.viz_file,
                  "PNG: texture reference, the matches of the best facade; render reference, the "
                  "image, the renders at the prior and the estimate and the model's edges at both");
  AddSetOption(cmd, &s->sets);
  commands->push_back({cmd, [s] { return RunLocalize(s->options, *s); }});
}

}  // namespace citymatch
