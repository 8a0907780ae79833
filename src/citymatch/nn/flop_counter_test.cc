#include "citymatch/nn/flop_counter.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

namespace citymatch {
namespace {

// Exact counts of closed-form cases: a product of (M x K)(K x N) is 2MKN,
// a convolution 2 * outputs * Cin/groups * kernel area per output channel.
TEST(FlopCounter, CountsMatrixProductsAndConvolutionsExactly) {
  torch::NoGradGuard no_grad;
  const torch::Tensor a = torch::rand({30, 40}), b = torch::rand({40, 50});
  const torch::Tensor x = torch::rand({1, 8, 20, 24});
  const torch::Tensor w = torch::rand({16, 8, 3, 3});
  const torch::Tensor wg = torch::rand({16, 2, 3, 3});  // groups = 4
  double mm, conv, strided, grouped, bmm;
  {
    FlopCounter c;
    torch::mm(a, b);
    mm = c.flops();
  }
  {
    FlopCounter c;
    torch::conv2d(x, w, {}, 1, 1);
    conv = c.flops();
  }
  {
    FlopCounter c;
    torch::conv2d(x, w, {}, 2, 1);
    strided = c.flops();
  }
  {
    FlopCounter c;
    torch::conv2d(x, wg, {}, 1, 1, 1, 4);
    grouped = c.flops();
  }
  {
    FlopCounter c;
    torch::bmm(torch::rand({3, 5, 6}), torch::rand({3, 6, 7}));
    torch::relu(x);  // element-wise: not counted
    bmm = c.flops();
  }
  EXPECT_DOUBLE_EQ(mm, 2.0 * 30 * 40 * 50);
  EXPECT_DOUBLE_EQ(conv, 2.0 * 20 * 24 * 16 * 8 * 9);
  EXPECT_DOUBLE_EQ(strided, 2.0 * 10 * 12 * 16 * 8 * 9);
  EXPECT_DOUBLE_EQ(grouped, 2.0 * 20 * 24 * 16 * 2 * 9);
  EXPECT_DOUBLE_EQ(bmm, 2.0 * 3 * 5 * 6 * 7);
}

TEST(FlopCounter, LinearLayerCountedOnce) {
  torch::NoGradGuard no_grad;
  const torch::Tensor x = torch::rand({64, 32}), w = torch::rand({48, 32}), bias = torch::rand({48});
  FlopCounter c;
  torch::linear(x, w, bias);
  EXPECT_DOUBLE_EQ(c.flops(), 2.0 * 64 * 32 * 48);
  EXPECT_EQ(c.ops(), 1);
}

TEST(FlopCounter, NothingCountedAfterDestruction) {
  torch::NoGradGuard no_grad;
  { FlopCounter c; }
  FlopCounter c;
  EXPECT_EQ(c.flops(), 0.0);
}

}  // namespace
}  // namespace citymatch
