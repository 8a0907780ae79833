#include <torch/torch.h>

#include <mutex>
#include <thread>

#include "citymatch/features/torch_fwd.h"

namespace citymatch {

void ConfigureTorchThreads() {
  static std::once_flag once;
  std::call_once(once, [] {
    const unsigned int n = std::thread::hardware_concurrency();
    if (n > 0) at::set_num_threads(static_cast<int>(n));
  });
}

}  // namespace citymatch
