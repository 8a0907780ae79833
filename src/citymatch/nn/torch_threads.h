#pragma once

namespace citymatch {

// Sets LibTorch's intra-op thread count to the hardware cores once per
// process (Debian's OpenMP build otherwise starts with a single thread).
// CITYMATCH_TORCH_THREADS overrides the count. Cheap after the first call.
void UseHardwareTorchThreads();

}  // namespace citymatch
