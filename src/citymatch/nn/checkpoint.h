#pragma once

#include <torch/torch.h>

#include <string>

#include "citymatch/nn/torch_fwd.h"

namespace citymatch {

// Reads a PyTorch checkpoint file directly, without Python: the zip format
// (torch >= 1.6) and the legacy pickle format; OrderedDict state_dicts;
// nested containers, whose keys are joined with '.' (DISK's {"extractor":
// {...}} gives "extractor.<name>", a Lightning checkpoint gives
// "state_dict.matcher.<name>"); float32 / float16 / float64 / int64 / ...
// storages (CUDA storages are mapped to CPU); views and offsets into shared
// storages. Non-tensor entries (optimizer state, numbers, unknown Python
// classes) are skipped. Anything unreadable raises Error naming the file and
// what was found.
StateDict ReadCheckpoint(const std::string& path);

// The entries under `prefix` (e.g. "state_dict.matcher."), with the prefix
// removed. Returns an empty map when none match.
StateDict SubDict(const StateDict& dict, const std::string& prefix);

}  // namespace citymatch
