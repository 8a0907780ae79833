// citymatch localize
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <memory>

#include "citymatch/apps/commands.h"
#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/eval/text_table.h"
#include "citymatch/eval/tum_benchmark.h"
#include "citymatch/geometry/pose_prior.h"
#include "citymatch/localization/localize.h"
#include "citymatch/localization/trajectory.h"

namespace citymatch {
namespace {

struct LocalizeState {
  LocalizeOptions options;
  std::vector<double> prior;
  std::string prior_pose;
  bool radius_given = false;
  std::vector<std::string> sets;
  std::string cache_dir;  // --cache-dir: a shared texture feature cache (opt-in)
  // Trajectory mode (--priors).
  TrajectoryOptions trajectory;
  std::vector<double> prior_sigma, prior_noise;
  bool seed_given = false;
  // --out and --viz mean a file each for one image, a folder and a switch
  // for a trajectory; what was given is checked once the mode is known.
  std::string out;
  CLI::Option* viz = nullptr;
  CLI::Option* image = nullptr;
  CLI::Option* camera = nullptr;
  CLI::Option* prior_position = nullptr;
  CLI::Option* prior_pose_option = nullptr;
  CLI::Option* prior_radius = nullptr;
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

// One line per image and the counts.
void PrintTrajectoryReport(const TrajectoryReport& report, const std::string& out_dir) {
  std::vector<nlohmann::json> rows;
  for (const nlohmann::json& r : report.records) {
    nlohmann::json row;
    row["image"] = r.value("image", std::string());
    const bool ok = r.value("success", false);
    row["status"] = ok ? "ok" : "failed";
    if (ok) {
      row["inliers"] = r.value("num_inliers", 0);
      row["rmse_px"] = r.value("rmse_px", 0.0);
      const nlohmann::json& p = r.at("prior").at("center");
      const nlohmann::json& c = r.at("center");
      row["from_prior_m"] = std::hypot(c[0].get<double>() - p[0].get<double>(),
                                       c[1].get<double>() - p[1].get<double>(),
                                       c[2].get<double>() - p[2].get<double>());
      const nlohmann::json& sd = r.at("center_std_m");
      row["std_m"] = std::max({sd[0].get<double>(), sd[1].get<double>(), sd[2].get<double>()});
    } else {
      row["reason"] = r.value("reason", std::string());
    }
    rows.push_back(row);
  }
  std::cout << FormatSummaryTable({{"image", "image"},
                                   {"status", "status"},
                                   {"inliers", "inliers"},
                                   {"rmse_px", "rmse px", "%.2f"},
                                   {"from_prior_m", "from prior m", "%.2f"},
                                   {"std_m", "std m", "%.3f"},
                                   {"reason", "reason"}},
                                  rows);
  std::printf("localized %d of %d images (%d failed, %d resumed from an earlier run); wrote %s\n",
              report.localized, report.images, report.failed, report.resumed, out_dir.c_str());
}

int RunTrajectory(const LocalizeOptions& lo, LocalizeState* s) {
  const auto reject = [](const CLI::Option* o, const std::string& name) {
    if (o->count() > 0) ThrowError("localize: " + name + " cannot be used with --priors");
  };
  reject(s->image, "--image");
  reject(s->camera, "--camera (the priors file gives each image's K)");
  reject(s->prior_position, "--prior-position");
  reject(s->prior_pose_option, "--prior-pose");
  reject(s->prior_radius, "--prior-radius (with --priors it is 3 --prior-sigma, at least 5 m)");
  if (s->out.empty()) ThrowError("localize: --priors needs --out DIR (the results folder)");
  if (s->viz->count() > 0 && !lo.viz_file.empty()) {
    ThrowError("localize: with --priors, --viz is a switch (pictures go to OUT/viz/), got '" +
               lo.viz_file + "'");
  }
  if (s->seed_given && s->prior_noise.empty()) {
    ThrowError("localize: --prior-seed needs --prior-noise");
  }
  TrajectoryOptions& t = s->trajectory;
  t.base = lo;
  t.base.viz_file.clear();
  // Texture features: in the results folder unless a shared cache is named.
  t.base.feature_cache_dir = s->cache_dir.empty() ? JoinPath(s->out, "cache") : s->cache_dir;
  t.out_dir = s->out;
  t.viz = s->viz->count() > 0;
  if (!s->prior_sigma.empty()) {
    t.sigma_position_m = s->prior_sigma[0];
    t.sigma_rotation_deg = s->prior_sigma[1];
  }
  if (!s->prior_noise.empty()) {
    t.prior_noise_m = s->prior_noise[0];
    t.prior_noise_deg = s->prior_noise[1];
  }
  const TrajectoryReport report = LocalizeTrajectory(t);
  PrintTrajectoryReport(report, t.out_dir);
  // Images that could not be localized are results, not errors.
  return 0;
}

int RunLocalize(LocalizeOptions lo, LocalizeState* state) {
  const LocalizeState& s = *state;
  lo.method_options.settings = ParseSets(s.sets);
  if (!s.trajectory.priors_file.empty()) return RunTrajectory(lo, state);
  // One image.
  const auto reject = [](bool given, const std::string& name) {
    if (given) ThrowError("localize: " + name + " needs --priors (a trajectory)");
  };
  reject(!s.trajectory.images_list.empty(), "--images");
  reject(!s.prior_sigma.empty(), "--prior-sigma");
  reject(!s.prior_noise.empty() || s.seed_given, "--prior-noise/--prior-seed");
  reject(s.trajectory.overwrite, "--overwrite");
  if (lo.image_path.empty() || lo.camera_file.empty()) {
    ThrowError(
        "localize: give --image and --camera (one image), or --priors FILE --out DIR (a "
        "trajectory)");
  }
  if (s.viz->count() > 0 && lo.viz_file.empty()) {
    ThrowError("localize: --viz needs a PNG path for one image");
  }
  lo.out_file = s.out;
  if (!s.prior.empty() && !s.prior_pose.empty()) {
    ThrowError("localize: give --prior-position or --prior-pose, not both");
  }
  if (!s.prior.empty()) {
    lo.has_prior = true;
    lo.prior_position = Eigen::Vector3d(s.prior[0], s.prior[1], s.prior[2]);
  }
  if (!s.prior_pose.empty()) ApplyPosePrior(ReadPosePrior(s.prior_pose), s.radius_given, &lo);
  lo.feature_cache_dir = s.cache_dir;  // empty: memory only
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
  cmd->add_flag_callback(
      "--exact-resize", [&lo] { lo.method_options.fast_resize = false; },
      "kornia's resize bit for bit (as eval) instead of OpenCV's faster one");
  // --image and --camera are required unless --priors is given; RunLocalize
  // says which form is incomplete.
  s->image = cmd->add_option("--image", lo.image_path, "camera image (one image)");
  s->camera = cmd->add_option("--camera", lo.camera_file,
                              "CAM.json: fx, fy, cx, cy, width, height, optional distortion");
  cmd->add_option("--priors", s->trajectory.priors_file,
                  "a trajectory: cameras file `image K(9) R(9) t(3) width height` with each "
                  "image's prior cam_from_world (paths relative to its folder); --out is then "
                  "a folder");
  cmd->add_option("--images", s->trajectory.images_list,
                  "with --priors: the images to localize, one a line as the priors file names "
                  "them (default: all)");
  cmd->add_option("--prior-sigma", s->prior_sigma,
                  "with --priors: POS_M ROT_DEG, the priors' standard deviations (default 5 5; "
                  "search radius 3 sigma, at least 5 m)")
      ->expected(2)
      ->check(Positive());
  cmd->add_option("--prior-noise", s->prior_noise,
                  "with --priors, for experiments: perturb each prior by exactly POS_M metres "
                  "and ROT_DEG degrees in seeded random directions")
      ->expected(2)
      ->check(AtLeast(0));
  cmd->add_option("--prior-seed", s->trajectory.prior_seed, "seed of --prior-noise")
      ->capture_default_str()
      ->each([s](const std::string&) { s->seed_given = true; });
  cmd->add_flag("--overwrite", s->trajectory.overwrite,
                "with --priors: recompute images already in OUT/results.jsonl");
  s->prior_position =
      cmd->add_option("--prior-position", s->prior, "E N U of a position prior (model CRS)")
          ->expected(3);
  s->prior_pose_option =
      cmd->add_option("--prior-pose", s->prior_pose,
                      "JSON pose prior: {\"cam_from_world\": {\"R\": [9], \"t\": [3]}} or "
                      "{\"center\": [E, N, U], \"yaw_deg\", \"pitch_deg\", \"roll_deg\"}, with "
                      "optional \"sigma_position_m\", \"sigma_rotation_deg\"");
  s->prior_radius =
      cmd->add_option("--prior-radius", lo.prior_radius_m,
                      "metres around the prior (default 20; with --prior-pose 3 sigma, at least 5)")
          ->check(Positive())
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
      ->check(AtLeast(1))
      ->capture_default_str();
  cmd->add_option("--method", lo.method, "matching method")->capture_default_str();
  cmd->add_option("--min-inliers", lo.min_inliers, "acceptance: PnP inliers at least")
      ->check(AtLeast(0))
      ->capture_default_str();
  cmd->add_option("--min-inlier-spread", lo.min_inlier_spread,
                  "acceptance: the inliers' smaller principal std at least this fraction of the "
                  "image diagonal")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  cmd->add_option("--max-center-std", lo.max_center_std_m,
                  "acceptance: largest per-axis std of the camera centre (m)")
      ->check(Positive())
      ->capture_default_str();
  cmd->add_option("--max-rotation-std", lo.max_rotation_std_deg,
                  "acceptance: largest rotation std (deg)")
      ->check(Positive())
      ->capture_default_str();
  cmd->add_option("--estimator", lo.estimator, "PnP estimator: opencv or magsac")
      ->check(CLI::IsMember({"opencv", "magsac"}))
      ->capture_default_str();
  cmd->add_option("--out", s->out,
                  "one image: pose.json (written only for an accepted pose); --priors: the "
                  "results folder (results.jsonl, summary.json, colmap/)");
  s->viz = cmd->add_option("--viz", lo.viz_file,
                           "one image, a PNG: texture reference, the matches of the best facade; "
                           "render reference, the image, the renders at the prior and the "
                           "estimate and the model's edges at both. --priors: a switch, one "
                           "PNG per image in OUT/viz/")
               ->expected(0, 1);
  cmd->add_option("--cache-dir", s->cache_dir,
                  "shared texture feature cache (opt-in; default: OUT/cache with --priors, "
                  "memory only for one image)");
  AddSetOption(cmd, &s->sets);
  commands->push_back({cmd, [s] { return RunLocalize(s->options, s.get()); }});
}

}  // namespace citymatch
