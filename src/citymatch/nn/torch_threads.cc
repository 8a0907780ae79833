#include "citymatch/nn/torch_threads.h"

#include <ATen/Parallel.h>
#include <torch/torch.h>
#include <torch/version.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdlib>
#include <mutex>
#include <thread>

namespace citymatch {

namespace {
std::atomic<int> g_threads_flag{0};
}  // namespace

void SetTorchThreads(int n) {
  if (n <= 0) return;
  g_threads_flag = n;
  at::set_num_threads(n);
}

int TorchThreads() { return at::get_num_threads(); }

int TorchThreadsFlag() { return g_threads_flag; }

std::string TorchVersion() { return TORCH_VERSION; }

ScopedTorchThreads::ScopedTorchThreads(int n)
    : previous_flag_(g_threads_flag), previous_threads_(at::get_num_threads()) {
  SetTorchThreads(n);
}

ScopedTorchThreads::~ScopedTorchThreads() {
  g_threads_flag = previous_flag_;
  if (previous_threads_ > 0) at::set_num_threads(previous_threads_);
}

void UseHardwareTorchThreads() {
  static std::once_flag once;
  std::call_once(once, [] {
    if (g_threads_flag > 0) return;  // --threads already applied
    int threads = static_cast<int>(std::thread::hardware_concurrency());
    if (const char* env = std::getenv("CITYMATCH_TORCH_THREADS")) {
      const int n = std::atoi(env);
      if (n > 0) threads = n;
    }
    if (threads > 0) at::set_num_threads(threads);
  });
}

double MeasureSgemmGflops(int n, int repeat) {
  UseHardwareTorchThreads();
  torch::NoGradGuard no_grad;
  const torch::Tensor a = torch::rand({n, n});
  const torch::Tensor b = torch::rand({n, n});
  torch::Tensor c = torch::mm(a, b);  // warm-up
  double best = 1e30;
  for (int r = 0; r < repeat; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    c = torch::mm(a, b);
    best = std::min(best,
                    std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  return 2.0 * n * n * static_cast<double>(n) / best / 1e9;
}

}  // namespace citymatch
