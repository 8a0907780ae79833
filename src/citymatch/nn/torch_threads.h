#pragma once

#include <string>

namespace citymatch {

// Sets LibTorch's intra-op thread count to the hardware cores once per
// process (Debian's OpenMP build otherwise starts with a single thread).
// CITYMATCH_TORCH_THREADS overrides the count. Cheap after the first call.
void UseHardwareTorchThreads();

// The CLI's --threads: fixes the intra-op thread count (n > 0) before or
// after UseHardwareTorchThreads, overriding CITYMATCH_TORCH_THREADS.
void SetTorchThreads(int n);
// The intra-op thread count LibTorch uses now, on the calling thread.
int TorchThreads();
// The thread count set by SetTorchThreads (0: none set).
int TorchThreadsFlag();

// Fixes the intra-op thread count to `n` (> 0) for its lifetime, also
// against a later UseHardwareTorchThreads, then restores the earlier count.
class ScopedTorchThreads {
 public:
  explicit ScopedTorchThreads(int n);
  ~ScopedTorchThreads();
  ScopedTorchThreads(const ScopedTorchThreads&) = delete;
  ScopedTorchThreads& operator=(const ScopedTorchThreads&) = delete;

 private:
  int previous_flag_;
  int previous_threads_;
};

// The LibTorch version compiled against (TORCH_VERSION).
std::string TorchVersion();

// Single-precision matrix-product throughput of LibTorch on this machine
// (GFLOP/s, n x n times n x n, best of `repeat`): the baseline network
// throughput is compared against.
double MeasureSgemmGflops(int n = 1024, int repeat = 5);

}  // namespace citymatch
