#include "citymatch/nn/torch_threads.h"

#include <ATen/Parallel.h>

#include <cstdlib>
#include <mutex>
#include <thread>

namespace citymatch {

void UseHardwareTorchThreads() {
  static std::once_flag once;
  std::call_once(once, [] {
    int threads = static_cast<int>(std::thread::hardware_concurrency());
    if (const char* env = std::getenv("CITYMATCH_TORCH_THREADS")) {
      const int n = std::atoi(env);
      if (n > 0) threads = n;
    }
    if (threads > 0) at::set_num_threads(threads);
  });
}

}  // namespace citymatch
