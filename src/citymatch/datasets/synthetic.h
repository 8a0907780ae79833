#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "citymatch/geometry/rigid3d.h"

namespace citymatch {

// Synthetic camera-to-texture datasets in the seed layout (facade/..., car/...
// or uav/..., pairs.txt, texture_coords.json). The camera images are rendered
// from the facade textures with the GT pose, so the GT is exact by
// construction: LoadTumDataset on the output gives poses that project every
// facade ring onto the rendered facade.

// Renders a new camera image for each line of an existing pairs file
// (`citymatch synth --from PAIRS_FILE --out DIR`). Only the facade textures
// and texture_coords.json (in the pairs file's folder) are read; the
// camera images the pairs name need not exist.
struct SynthFromPairsOptions {
  std::string pairs_file;
  std::string out_dir;
  int max_pairs = 0;  // > 0: stop after this many WRITTEN pairs
  uint64_t seed = 0;
  double min_coverage = 0.02;  // fraction of camera pixels covered by the facade
  // Images whose long side exceeds this are rendered at K and size scaled by
  // 1/2^n (the scaled K is written to pairs.txt): the UAV camera (5280x3956)
  // becomes 2640x1978, the car camera (2464x2056) stays native.
  int max_long_side = 2700;
  // Off: no gain/bias/gamma change, blur or noise (the rendered facade equals
  // the bilinearly warped texture), for tests.
  bool photometric = true;
  // Extension of the written camera images (".jpg" quality 95, or ".png"
  // for lossless output); empty keeps the extension of the input path.
  std::string image_extension;
};

struct SynthReport {
  int written = 0;
  int skipped_coverage = 0;
  int skipped_other = 0;
  std::vector<std::string> messages;
};

// Throws Error naming the file for a missing or malformed pairs file,
// texture_coords.json, texture entry or texture image.
// The rotation nearest to pose.rotation (SVD), with the translation
// recomputed so the camera centre is unchanged.
Rigid3d NearestRotationKeepingCenter(const Rigid3d& pose);

SynthReport SynthesizeFromPairs(const SynthFromPairsOptions& options);

// A procedural street scene with procedurally generated facade textures
// (`citymatch synth --procedural --out DIR`); the default demo data.
struct SynthProceduralOptions {
  std::string out_dir;
  uint64_t seed = 0;
  int num_buildings = 6;  // split over both sides of the street
  int num_cameras = 8;
  int image_width = 1280;
  int image_height = 960;
  double focal_px = 1100.0;
  int texture_long_side = 1024;
  double min_coverage = 0.02;  // a (wall, camera) pair needs this visible fraction
  int max_pairs = 25;          // keeps the demo fast to evaluate
  bool photometric = true;
  // UTM-like world frame: large offsets so float round-off shows up.
  double origin_easting = 691000.0;
  double origin_northing = 5336000.0;
  double ground_height = 515.0;
};

SynthReport SynthesizeProcedural(const SynthProceduralOptions& options);

// A procedural city for measuring at city scale (`citymatch synth
// --procedural --city N --out DIR`): a grid of blocks, each with two rows of
// box buildings along its streets, every wall textured (a small procedural
// texture of its own), and a camera list along the streets. Writes the
// facades folder (facade/city/..., texture_coords.json, facades.json) and
// cameras.txt (the camera images are not rendered: a city's worth would
// take hours). Deterministic from the seed.
struct SynthCityOptions {
  std::string out_dir;
  uint64_t seed = 0;
  int num_buildings = 100;  // 4 textured walls each
  int num_cameras = -1;     // -1: num_buildings / 2.5 (10^4 for 10^5 walls)
  int texture_long_side = 64;
  bool write_textures = true;  // off: texture_coords.json etc. only
  int image_width = 1280;
  int image_height = 960;
  double focal_px = 1100.0;
  double origin_easting = 691000.0;
  double origin_northing = 5336000.0;
  double ground_height = 515.0;
};

struct SynthCityReport {
  int buildings = 0, walls = 0, cameras = 0;
  double extent_x_m = 0, extent_y_m = 0;  // of the block grid
};

SynthCityReport SynthesizeCity(const SynthCityOptions& options);

}  // namespace citymatch
