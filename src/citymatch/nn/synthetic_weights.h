#pragma once

#include "citymatch/nn/torch_fwd.h"

namespace citymatch {

// Deterministic stand-in weights with the official names and shapes, used
// for parity tests where the real checkpoint is not available. The formula
// is shared, bit for bit, with scripts/fixtures/make_superpoint_disk_fixtures.py:
// for parameter i (official order), shape s, numel n, k = 0..n-1 in double:
//   x_k = 43758.5453 sin(0.37 k + 0.11 i),  u_k = 2 (x_k - floor(x_k)) - 1
//   "*.bias" -> 0.1 u_k;  ndim >= 2 -> u_k sqrt(6 / (n / s[0]));
//   other 1-D -> 0.25 + 0.1 u_k;  then rounded to float32.
StateDict SyntheticStateDict(const ParameterShapes& shapes);

}  // namespace citymatch
