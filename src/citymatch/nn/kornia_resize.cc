#include "citymatch/nn/kornia_resize.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "citymatch/core/error.h"
#include "citymatch/image/image.h"
#include "citymatch/nn/torch_util.h"

namespace citymatch {
namespace {

void CheckFloatImage(const cv::Mat& image, const char* what) {
  if (image.empty() || (image.type() != CV_32FC1 && image.type() != CV_32FC3)) {
    ThrowError(std::string(what) + " expects a non-empty CV_32FC1 or CV_32FC3 image");
  }
}

// HWC cv::Mat -> contiguous (1, C, H, W) float tensor (a copy).
torch::Tensor ToNchw(const cv::Mat& image) {
  const int c = image.channels();
  torch::Tensor t = torch::empty({1, c, image.rows, image.cols}, torch::kFloat32);
  float* dst = t.data_ptr<float>();
  const size_t plane = static_cast<size_t>(image.rows) * image.cols;
  for (int y = 0; y < image.rows; ++y) {
    const float* src = image.ptr<float>(y);
    for (int x = 0; x < image.cols; ++x) {
      for (int k = 0; k < c; ++k)
        dst[k * plane + static_cast<size_t>(y) * image.cols + x] = src[x * c + k];
    }
  }
  return t;
}

cv::Mat FromNchw(const torch::Tensor& tensor) {
  const torch::Tensor t = tensor.contiguous();
  const int c = static_cast<int>(t.size(1));
  const int h = static_cast<int>(t.size(2));
  const int w = static_cast<int>(t.size(3));
  cv::Mat out(h, w, CV_MAKETYPE(CV_32F, c));
  const float* src = t.data_ptr<float>();
  const size_t plane = static_cast<size_t>(h) * w;
  for (int y = 0; y < h; ++y) {
    float* dst = out.ptr<float>(y);
    for (int x = 0; x < w; ++x) {
      for (int k = 0; k < c; ++k) dst[x * c + k] = src[k * plane + static_cast<size_t>(y) * w + x];
    }
  }
  return out;
}

// kornia.filters.kernels.gaussian(ks, sigma) for an odd ks, with the same
// torch ops (the exp of torch's vectorised kernel, not std::exp).
torch::Tensor GaussianKernel1d(int ks, const torch::Tensor& sigma) {
  const torch::Tensor mean = torch::full({1, 1}, static_cast<float>(ks / 2), torch::kFloat32);
  const torch::Tensor x = (torch::arange(ks, torch::kFloat32) - mean).expand({1, -1});
  const torch::Tensor gauss = torch::exp(-x.pow(2.0) / (2 * sigma.pow(2.0)));
  return gauss / gauss.sum(-1, /*keepdim=*/true);
}

std::vector<float> KernelValues(const torch::Tensor& kernel) {
  const torch::Tensor k = kernel.contiguous();
  return std::vector<float>(k.data_ptr<float>(), k.data_ptr<float>() + k.numel());
}

// torch's 'reflect' padding: the edge pixel is not repeated.
inline int Reflect(int i, int n) {
  if (i < 0) return -i;
  if (i >= n) return 2 * (n - 1) - i;
  return i;
}

// The rows of one pass of kornia's filter2d with a 1-D kernel, as oneDNN's
// depthwise convolution computes each output: the taps in kernel order, each
// a fused multiply-add onto an accumulator that starts at zero. Written tap
// by tap over a whole row so that it vectorises; every output still sees
// the same operations in the same order. A fused multiply-add is exactly
// rounded whether it is an instruction or std::fma, so the FMA build below
// gives the same bits, only faster.
#define CITYMATCH_FILTER_ROWS_BODY                                              \
  std::vector<float> acc(static_cast<size_t>(n));                               \
  std::vector<float> gathered(horizontal ? static_cast<size_t>(n) : 0);         \
  for (int y = y0; y < y1; ++y) {                                               \
    std::fill(acc.begin(), acc.end(), 0.f);                                     \
    for (int i = 0; i < ks; ++i) {                                              \
      const float* s;                                                           \
      if (horizontal) {                                                         \
        const float* row = in.ptr<float>(y);                                    \
        const int* sx = &src_x[static_cast<size_t>(i) * cols];                  \
        for (int x = 0; x < cols; ++x) {                                        \
          for (int k = 0; k < c; ++k) gathered[x * c + k] = row[sx[x] * c + k]; \
        }                                                                       \
        s = gathered.data();                                                    \
      } else {                                                                  \
        s = in.ptr<float>(Reflect(y - pad + i, rows));                          \
      }                                                                         \
      const float wi = w[i];                                                    \
      for (int j = 0; j < n; ++j) acc[j] = std::fma(s[j], wi, acc[j]);          \
    }                                                                           \
    std::copy(acc.begin(), acc.end(), out->ptr<float>(y));                      \
  }

void FilterRowsPlain(const cv::Mat& in, const std::vector<float>& w, bool horizontal,
                     const std::vector<int>& src_x, int y0, int y1, cv::Mat* out) {
  const int rows = in.rows, cols = in.cols, c = in.channels(), n = cols * c;
  const int ks = static_cast<int>(w.size()), pad = (ks - 1) / 2;
  CITYMATCH_FILTER_ROWS_BODY
}

#if defined(__GNUC__) && defined(__x86_64__)
__attribute__((target("avx2,fma"))) void FilterRowsFma(const cv::Mat& in,
                                                       const std::vector<float>& w, bool horizontal,
                                                       const std::vector<int>& src_x, int y0,
                                                       int y1, cv::Mat* out) {
  const int rows = in.rows, cols = in.cols, c = in.channels(), n = cols * c;
  const int ks = static_cast<int>(w.size()), pad = (ks - 1) / 2;
  CITYMATCH_FILTER_ROWS_BODY
}
bool HasFma() {
  static const bool has = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  return has;
}
#else
void FilterRowsFma(const cv::Mat& in, const std::vector<float>& w, bool horizontal,
                   const std::vector<int>& src_x, int y0, int y1, cv::Mat* out) {
  FilterRowsPlain(in, w, horizontal, src_x, y0, y1, out);
}
bool HasFma() { return false; }
#endif
#undef CITYMATCH_FILTER_ROWS_BODY

cv::Mat Filter1d(const cv::Mat& in, const std::vector<float>& w, bool horizontal) {
  const int rows = in.rows, cols = in.cols;
  const int ks = static_cast<int>(w.size());
  const int pad = (ks - 1) / 2;
  if ((horizontal ? cols : rows) <= pad) {
    ThrowError("Gaussian blur: the image (" + std::to_string(cols) + "x" + std::to_string(rows) +
               ") is smaller than the reflect padding of a " + std::to_string(ks) + "-tap kernel");
  }
  cv::Mat out(in.size(), in.type());
  // src_x[i * cols + x]: the column tap i of output column x reads.
  std::vector<int> src_x;
  if (horizontal) {
    src_x.resize(static_cast<size_t>(cols) * ks);
    for (int i = 0; i < ks; ++i) {
      for (int x = 0; x < cols; ++x)
        src_x[static_cast<size_t>(i) * cols + x] = Reflect(x - pad + i, cols);
    }
  }
  const bool fma = HasFma();
  cv::parallel_for_(cv::Range(0, rows), [&](const cv::Range& r) {
    if (fma) {
      FilterRowsFma(in, w, horizontal, src_x, r.start, r.end, &out);
    } else {
      FilterRowsPlain(in, w, horizontal, src_x, r.start, r.end, &out);
    }
  });
  return out;
}

// kornia's filter2d(input, kernel[..., None, :] or [..., None]) through
// torch: reflect pad and a depthwise conv2d, shapes as kornia makes them.
torch::Tensor TorchFilter1d(const torch::Tensor& input, const torch::Tensor& kernel,
                            bool horizontal) {
  const int64_t c = input.size(1);
  const int64_t ks = kernel.size(-1);
  torch::Tensor k = horizontal ? kernel.unsqueeze(-2) : kernel.unsqueeze(-1);  // (1, kh, kw)
  k = k.unsqueeze(1).expand({-1, c, -1, -1});
  const int64_t kh = k.size(-2), kw = k.size(-1);
  k = k.reshape({-1, 1, kh, kw});
  const int64_t p = (ks - 1) / 2;
  const std::vector<int64_t> padding = horizontal ? std::vector<int64_t>{p, ks - 1 - p, 0, 0}
                                                  : std::vector<int64_t>{0, 0, p, ks - 1 - p};
  const torch::Tensor padded = torch::nn::functional::pad(
      input, torch::nn::functional::PadFuncOptions(padding).mode(torch::kReflect));
  const std::vector<int64_t> stride = {1, 1}, no_padding = {0, 0}, dilation = {1, 1};
  return at::conv2d(padded, k, c10::optional<at::Tensor>(), at::IntArrayRef(stride),
                    at::IntArrayRef(no_padding), at::IntArrayRef(dilation), c);
}

}  // namespace

cv::Mat KorniaGaussianBlur(const cv::Mat& image, int ky, int kx, double sigma_y, double sigma_x,
                           bool through_torch) {
  CheckFloatImage(image, "KorniaGaussianBlur");
  torch::InferenceMode guard;
  // tensor([sigma]): the two Python floats become float32 once.
  const torch::Tensor sigma =
      torch::tensor({static_cast<float>(sigma_y), static_cast<float>(sigma_x)}, torch::kFloat32)
          .view({1, 2});
  const torch::Tensor kernel_x = GaussianKernel1d(kx, sigma.select(1, 1).view({1, 1}));
  const torch::Tensor kernel_y = GaussianKernel1d(ky, sigma.select(1, 0).view({1, 1}));
  if (through_torch) {
    const torch::Tensor x = TorchFilter1d(ToNchw(image), kernel_x, /*horizontal=*/true);
    return FromNchw(TorchFilter1d(x, kernel_y, /*horizontal=*/false));
  }
  const cv::Mat blurred_x = Filter1d(image, KernelValues(kernel_x), /*horizontal=*/true);
  return Filter1d(blurred_x, KernelValues(kernel_y), /*horizontal=*/false);
}

cv::Mat KorniaResizeBilinear(const cv::Mat& image, cv::Size size, bool antialias) {
  CheckFloatImage(image, "KorniaResizeBilinear");
  if (size.width <= 0 || size.height <= 0) {
    ThrowError("KorniaResizeBilinear: bad output size " + std::to_string(size.width) + "x" +
               std::to_string(size.height));
  }
  if (size == image.size()) return image.clone();
  const double factor_y = static_cast<double>(image.rows) / size.height;
  const double factor_x = static_cast<double>(image.cols) / size.width;
  cv::Mat input = image;
  if (antialias && std::max(factor_y, factor_x) > 1.0) {
    const AntialiasGaussian gy = KorniaAntialiasGaussian(factor_y);
    const AntialiasGaussian gx = KorniaAntialiasGaussian(factor_x);
    input = KorniaGaussianBlur(image, gy.kernel_size, gx.kernel_size, gy.sigma, gx.sigma);
  }
  torch::InferenceMode guard;
  // The memory layout decides torch's interpolation kernel, and the two
  // kernels round differently: glue-factory's image tensor is a view of the
  // HWC array (channels-last strides), the blur's output is contiguous.
  torch::Tensor in;
  cv::Mat hwc;
  if (input.data == image.data) {
    hwc = input.isContinuous() ? input : input.clone();
    const int64_t c = hwc.channels(), h = hwc.rows, w = hwc.cols;
    in = torch::from_blob(hwc.data, {1, c, h, w}, {h * w * c, 1, w * c, c}, torch::kFloat32);
  } else {
    in = ToNchw(input);
  }
  const torch::Tensor out =
      at::upsample_bilinear2d(in, {size.height, size.width},
                              /*align_corners=*/false, c10::nullopt, c10::nullopt);
  return FromNchw(out);
}

cv::Mat KorniaResizeNearest(const cv::Mat& mask_u8, cv::Size size) {
  if (mask_u8.empty() || mask_u8.type() != CV_8UC1) {
    ThrowError("KorniaResizeNearest expects a non-empty CV_8UC1 image");
  }
  if (size == mask_u8.size()) return mask_u8.clone();
  torch::InferenceMode guard;
  cv::Mat as_float;
  mask_u8.convertTo(as_float, CV_32F);
  const torch::Tensor out = at::upsample_nearest2d(ToNchw(as_float), {size.height, size.width},
                                                   c10::nullopt, c10::nullopt);
  cv::Mat resized = FromNchw(out), resized_u8;
  resized.convertTo(resized_u8, CV_8U);
  return resized_u8;
}

}  // namespace citymatch
