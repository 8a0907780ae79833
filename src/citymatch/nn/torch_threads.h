#pragma once

namespace citymatch {

// Sets LibTorch's intra-op thread count to the hardware cores once per
// process (Debian's OpenMP build otherwise starts with a single thread).
// CITYMATCH_TORCH_THREADS overrides the count. Cheap after the first call.
void UseHardwareTorchThreads();

// The CLI's --threads: fixes the intra-op thread count (n > 0) before or
// after UseHardwareTorchThreads, overriding CITYMATCH_TORCH_THREADS.
void SetTorchThreads(int n);
// The intra-op thread count LibTorch uses now.
int TorchThreads();

// Single-precision matrix-product throughput of LibTorch on this machine
// (GFLOP/s, n x n times n x n, best of `repeat`): the baseline network
// throughput is compared against.
double MeasureSgemmGflops(int n = 1024, int repeat = 5);

}  // namespace citymatch
