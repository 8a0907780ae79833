#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "citymatch/localization/localize.h"

namespace citymatch {

// A trajectory: many images, each with a GNSS/INS pose prior, localized in
// one run (`citymatch localize --priors FILE --out DIR`).
struct TrajectoryOptions {
  // Facades, method, thresholds, reference... Per image the camera, the
  // image, the prior (position, radius, orientation) and the viz file are
  // set from the priors file; out_file and ground_truth are not used.
  LocalizeOptions base;
  // Cameras-file layout (datasets/facade_set.h): `image K(9) R(9) t(3) width
  // height`, (R, t) = the prior cam_from_world. Image paths are relative to
  // the file's folder unless absolute.
  std::string priors_file;
  // Optional: one image path per line, spelled as in the priors file ('#'
  // lines and empty lines skipped); empty: every image of the priors file,
  // in file order.
  std::string images_list;
  // Of the priors; the search radius is max(5, 3 sigma_position_m). The
  // rotation sigma is recorded (and keys the records) but Localize has no
  // rotation gate to give it to.
  double sigma_position_m = 5.0, sigma_rotation_deg = 5.0;
  // Experiments: each prior is perturbed by PerturbPose(prior, noise_m,
  // noise_deg, seed, stream = its 1-based line in the priors file) before
  // use, so an image's perturbation does not depend on the images list.
  // Recorded per image.
  double prior_noise_m = 0.0, prior_noise_deg = 0.0;
  uint64_t prior_seed = 0;
  std::string out_dir;     // required
  bool overwrite = false;  // recompute images already in results.jsonl
  bool progress = true;    // core/progress.h on stderr
  bool viz = false;        // OUT/viz/<index>_<basename>.png per image
};

struct TrajectoryReport {
  int images = 0, localized = 0, failed = 0, resumed = 0;
  std::vector<nlohmann::json> records;  // as in results.jsonl, list order
};

// Writes, each atomically:
//   OUT/results.jsonl  one record per image in list order: "image" (as in the
//                      priors file), "index" (0-based, list order), "line"
//                      (in the priors file), "prior" {"R", "t", "center",
//                      "noise"} (the prior as used, after any noise), "key"
//                      (the record key) and every field of
//                      LocalizeResult::ToJson(); rewritten after every image
//                      so that an interrupted run resumes.
//   OUT/summary.json   counts, the config, the fraction localized, times.
//   OUT/colmap/        cameras.txt, images.txt, points3D.txt of the accepted
//                      poses (one camera per distinct K and size, image ids
//                      index + 1, names as in the priors file).
//   OUT/viz/           with `viz`.
// A record in results.jsonl is kept (resumed, not recomputed) when its key
// matches: the program version, the facades folder and its
// texture_coords.json, the method and its resolved settings, every localize
// option, the sigmas, the noise and seed, and per image its path, size,
// content, K and prior. Anything else recomputes it; `overwrite`
// recomputes all. Records of images that are not in this run's list are
// not carried over (results.jsonl always holds exactly the listed images).
// Errors (before any image is localized): a priors-file error (file:line),
// an image listed twice, an images-list entry that is not in the priors file
// (list:line), a missing image, K with skew (COLMAP cannot hold it), a bad
// facades folder, a missing out_dir. An image that cannot be localized is
// a record with success = false and the reason.
TrajectoryReport LocalizeTrajectory(const TrajectoryOptions& options);

}  // namespace citymatch
