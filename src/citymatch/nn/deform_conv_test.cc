#include "citymatch/nn/deform_conv.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/nn/torch_fixture_test_util.h"

namespace citymatch {
namespace {

const std::string kFixture = JoinPath(DirName(__FILE__), "../features/testdata/deform_conv_reference.pt");

double MaxAbs(const torch::Tensor& a, const torch::Tensor& b) {
  return (a - b).abs().max().item<double>();
}

TEST(DeformConv2d, ZeroOffsetsEqualRegularConvolution) {
  torch::manual_seed(3);
  for (const auto& [stride, padding, dilation] :
       std::vector<std::array<int, 3>>{{1, 1, 1}, {2, 1, 1}, {1, 2, 2}, {1, 0, 1}}) {
    const torch::Tensor x = torch::randn({2, 5, 13, 11});
    const torch::Tensor w = torch::randn({7, 5, 3, 3});
    const torch::Tensor b = torch::randn({7});
    const torch::Tensor expected = torch::conv2d(x, w, b, stride, padding, dilation);
    const torch::Tensor offset =
        torch::zeros({2, 18, expected.size(2), expected.size(3)});
    const torch::Tensor y =
        DeformConv2d(x, offset, w, b, {}, DeformConvParams{stride, padding, dilation});
    ASSERT_EQ(y.sizes(), expected.sizes());
    EXPECT_LT(MaxAbs(y, expected), 1e-4) << stride << " " << padding << " " << dilation;
    // A mask of ones changes nothing; a mask of 0.5 halves the response.
    const torch::Tensor ones = torch::ones({2, 9, expected.size(2), expected.size(3)});
    EXPECT_LT(MaxAbs(DeformConv2d(x, offset, w, {}, ones * 0.5,
                                  DeformConvParams{stride, padding, dilation}),
                     0.5 * (expected - b.view({1, 7, 1, 1}))),
              1e-4);
  }
}

TEST(DeformConv2d, IntegerOffsetsShiftTheInput) {
  // An offset of (+1, -2) on every tap equals convolving the shifted input.
  torch::manual_seed(4);
  const torch::Tensor x = torch::randn({1, 3, 10, 12});
  const torch::Tensor w = torch::randn({4, 3, 3, 3});
  torch::Tensor offset = torch::zeros({1, 9, 2, 10, 12});
  offset.select(2, 0).fill_(1.0);
  offset.select(2, 1).fill_(-2.0);
  const torch::Tensor y = DeformConv2d(x, offset.view({1, 18, 10, 12}), w, {}, {});
  // Tap (i, j) of output (ho, wo) reads input(ho + i, wo + j - 3), zero
  // outside: a valid convolution of P(a, b) = input(a, b - 3).
  torch::Tensor p = torch::zeros({1, 3, 12, 14});
  using torch::indexing::Slice;
  p.index_put_({Slice(), Slice(), Slice(0, 10), Slice(3, 14)},
               x.index({Slice(), Slice(), Slice(0, 10), Slice(0, 11)}));
  EXPECT_LT(MaxAbs(y, torch::conv2d(p, w)), 1e-4);
}

TEST(DeformConv2d, MatchesTorchvisionWithRandomOffsets) {
  const auto fx = testing_util::LoadTorchFixture(kFixture);
  for (const std::string name : {"a", "b", "c"}) {
    const auto p = fx.at(name + ".params");
    const DeformConvParams params{static_cast<int>(p[0].item<int64_t>()),
                                  static_cast<int>(p[1].item<int64_t>()),
                                  static_cast<int>(p[2].item<int64_t>())};
    const torch::Tensor mask = fx.at(name + ".mask");
    const torch::Tensor y =
        DeformConv2d(fx.at(name + ".input"), fx.at(name + ".offset"), fx.at(name + ".weight"),
                     fx.at(name + ".bias"), mask.numel() > 0 ? mask : torch::Tensor(), params);
    const torch::Tensor expected = fx.at(name + ".output");
    ASSERT_EQ(y.sizes(), expected.sizes()) << name;
    EXPECT_LT(MaxAbs(y, expected), 1e-4) << name;
  }
}

TEST(DeformConv2d, RejectsMismatchedOffsets) {
  const torch::Tensor x = torch::zeros({1, 2, 8, 8});
  const torch::Tensor w = torch::zeros({3, 2, 3, 3});
  EXPECT_THROW(DeformConv2d(x, torch::zeros({1, 18, 7, 8}), w, {}, {}), Error);
  EXPECT_THROW(DeformConv2d(x, torch::zeros({1, 18, 8, 8}), w, {}, torch::zeros({1, 9, 4, 4})),
               Error);
}

}  // namespace
}  // namespace citymatch
