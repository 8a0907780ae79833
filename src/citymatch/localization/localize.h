#pragma once

#include <Eigen/Core>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "citymatch/datasets/facade_set.h"
#include "citymatch/geometry/camera.h"
#include "citymatch/geometry/rigid3d.h"
#include "citymatch/matching/method.h"

namespace citymatch {

struct LocalizeOptions {
  std::string facades_dir;
  std::string image_path;
  std::string camera_file;  // CAM.json; empty: `camera` is used as given
  Camera camera;
  bool has_prior = false;
  Eigen::Vector3d prior_position = Eigen::Vector3d::Zero();  // E N U, model CRS
  double prior_radius_m = 20.0;
  // Facades are candidates when their closest point is within
  // prior_radius + candidate_range_m of the prior: the camera is somewhere
  // in the prior ball and sees walls tens of metres away.
  double candidate_range_m = 60.0;
  // An orientation prior too (GNSS/INS): cam_from_world at the prior.
  bool has_prior_orientation = false;
  Rigid3d prior_cam_from_world;
  // What the image is matched against: "texture" (the raw facade textures,
  // the paper's method), "render" (the model rendered at the prior, then at
  // each estimate) or "auto": render when the prior has an orientation.
  std::string reference = "auto";
  // Render rounds: at most this many renders; stop when the pose moves by
  // less than both of these between rounds.
  int max_render_rounds = 3;
  // When the render at the prior gives no pose (the prior's view differs
  // too much from the image), the textures are matched instead and the
  // renders start from that estimate.
  bool render_fallback_to_texture = true;
  // Before that: renders from the prior moved by this much (metres) back,
  // forth, left, right, down and up along the camera axes, the first that
  // gives a pose is refined. -1: a third of the prior radius (one sigma of
  // a prior whose radius is 3 sigma); 0: off.
  double prior_search_m = -1.0;
  double converged_m = 0.01;
  double converged_deg = 0.01;
  // Texture reference: try the image turned by 0/90/180/270 degrees (4) or
  // as it is (1), for methods that are not rotation invariant; the best
  // verified result is kept.
  int rotations = 1;
  std::string method = "sift+flann";
  // The method's camera-to-texture reference size (resize -1; 1600 px for
  // most) and 4096 keypoints: at native resolution the procedural street
  // gave too few matches (5/9 images under 0.5 deg instead of 8/9).
  MethodOptions method_options = [] {
    MethodOptions m;
    m.resize = -1;
    m.max_keypoints = 4096;
    // Not a benchmark: OpenCV's resize, 2-6x faster here than the exact
    // kornia one and equal to it up to float rounding (--exact-resize).
    m.fast_resize = true;
    return m;
  }();
  std::string out_file;  // pose.json, written only for an accepted pose
  // Texture reference: the matches of the facade with most inliers. Render
  // reference: the image, the render at the prior and at the estimate, the
  // model's edges over the image at the prior (red) and the estimate
  // (green). Written also on failure.
  std::string viz_file;

  // Per-facade verification before pooling: a facade is a plane, so its
  // true matches obey one texture->image homography (4-point RANSAC, cheap
  // and robust at low inlier ratios where a pooled 6-point PnP RANSAC would
  // need ~1e5 samples). Facades with fewer homography inliers contribute
  // nothing. 0 disables the filter.
  double homography_threshold_px = 8.0;
  int min_facade_inliers = 8;

  // Pooled PnP + RANSAC.
  double ransac_threshold_px = 8.0;
  int ransac_iterations = 2000;
  double ransac_confidence = 0.9999;
  std::string estimator = "opencv";  // or "magsac" (RobustEstimator names)

  // Acceptance (a pose failing any of these is not reported).
  int min_inliers = 12;
  // Smaller principal standard deviation of the inlier pixels, as a fraction
  // of the image diagonal: rejects inliers in a tiny region or on one line.
  double min_inlier_spread = 0.01;
  double max_center_std_m = 5.0;  // largest per-axis std of the centre
  double max_rotation_std_deg = 3.0;
  double max_condition = 1e12;  // of the scaled J^T J

  // Render reference, with a prior: the render model holds the faces whose
  // box comes within prior_radius + this of the prior (found in the facade
  // index), so a city model costs only its textures around the camera;
  // beyond that, a facade is a few pixels wide or hidden. 0: every face.
  double render_range_m = 500.0;

  // Loaded once by a caller that localizes many images (a trajectory):
  // used instead of reading facades_dir again. Null: read here.
  std::shared_ptr<const FacadeSet> facade_set;
  std::shared_ptr<const RenderModel> render_model;

  // Texture features may be cached on disk (empty: memory only).
  std::string feature_cache_dir;
  // Only for methods that need ground truth (the oracle, a sanity check).
  const Rigid3d* ground_truth = nullptr;
};

struct FacadeLocalizeStats {
  std::string name;
  int matches = 0;   // correspondences inside the facade polygon
  int verified = 0;  // of these, homography inliers (pooled into PnP)
  int inliers = 0;   // under the final pose
};

struct LocalizeResult {
  bool success = false;
  std::string reason;  // why not, when !success
  Rigid3d cam_from_world;
  Eigen::Vector3d center = Eigen::Vector3d::Zero();  // camera centre, model CRS
  std::vector<FacadeLocalizeStats> facades;          // the candidates, in name order
  int num_candidates = 0;
  // Texture reference: facades whose ring candidate selection looked at
  // (with a prior, only those near it, found in the facade index).
  int num_facades_tested = 0;
  int num_correspondences = 0;
  int num_inliers = 0;
  double rmse_px = 0.0;  // inliers, final pose
  // 6x6, parameters (rotation w in radians about the camera axes, left
  // perturbation R = exp([w]x) R0; camera centre in metres, world axes);
  // see estimation/absolute_pose_covariance.h.
  Eigen::Matrix<double, 6, 6> covariance = Eigen::Matrix<double, 6, 6>::Zero();
  Eigen::Vector3d center_std_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d rotation_std_deg = Eigen::Vector3d::Zero();
  double condition = 0.0;
  double seconds_extract = 0.0, seconds_match = 0.0, seconds_pose = 0.0, seconds_total = 0.0;
  double seconds_render = 0.0;
  // What was matched: "texture", "render", or "texture+render" (the render
  // at the prior failed; renders refined the texture estimate).
  std::string reference = "texture";
  int render_rounds = 0;  // renders made (render reference)
  // Where the successful renders started, relative to the prior's centre
  // (camera axes, metres; zero when at the prior).
  Eigen::Vector3d render_start_offset = Eigen::Vector3d::Zero();
  bool converged = false;  // the last round moved the pose by less than the limits
  int rotation_deg = 0;    // texture reference: the image turn that was kept

  // {"success", "reason"} on failure (no pose fields at all); on success
  // also cam_from_world {R (row-major 9), t}, center, inliers per facade,
  // rmse_px, covariance (6x6 rows) with its parameter order, std devs.
  nlohmann::json ToJson() const;
};

// The correspondences of one localization, pooled over facades.
struct PooledCorrespondences {
  std::vector<Eigen::Vector2d> points2d;  // camera image pixels
  std::vector<Eigen::Vector3d> points3d;  // world, model CRS
  std::vector<int> facade;                // index into the facade list
};

// The MethodOptions localize runs its method with (resize -1 resolved).
MethodOptions LocalizeMethodOptions(const LocalizeOptions& options);

// Runs the pipeline. Bad inputs (missing files, malformed CAM.json, an
// image whose size differs from the camera's) throw Error; an image that
// cannot be localized returns success = false with the reason and no pose.
LocalizeResult Localize(const LocalizeOptions& options);

// The pose part alone: pooled PnP + RANSAC, refinement, covariance and the
// acceptance tests. `facade_names[i]` names facade index i; `normals` and
// `facade_points` (one ring point each) feed the in-front test, may be
// empty to skip it.
LocalizeResult LocalizeFromCorrespondences(const PooledCorrespondences& corr,
                                           const std::vector<std::string>& facade_names,
                                           const std::vector<Eigen::Vector3d>& normals,
                                           const std::vector<Eigen::Vector3d>& facade_points,
                                           const Camera& camera, const LocalizeOptions& options);

}  // namespace citymatch
