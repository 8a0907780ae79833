#pragma once

#include <cstdint>

namespace citymatch {

// Counts the floating-point operations of the LibTorch convolutions and
// matrix products (aten::convolution, mm, addmm, bmm, baddbmm; a multiply-
// add counts 2) run while an instance is alive, on any thread. It observes
// the ops through at::RecordFunction, which slows them down: time a network
// in separate runs. Element-wise ops are not counted, so the figure is the
// network's useful arithmetic, the one compared with sgemm throughput.
class FlopCounter {
 public:
  FlopCounter();
  ~FlopCounter();
  FlopCounter(const FlopCounter&) = delete;
  FlopCounter& operator=(const FlopCounter&) = delete;

  double flops() const;
  int64_t ops() const;  // observed convolutions and products
};

}  // namespace citymatch
