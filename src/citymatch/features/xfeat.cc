#include "citymatch/features/xfeat.h"

#include <torch/torch.h>

#include <cstring>
#include <sstream>
#include <vector>

#include "citymatch/core/error.h"
#include "citymatch/nn/torch_threads.h"

namespace citymatch {
namespace {

namespace F = torch::nn::functional;

std::string Shape(c10::IntArrayRef s) {
  std::ostringstream out;
  out << s;
  return out.str();
}

torch::Tensor Get(const StateDict& dict, const std::string& key, std::vector<int64_t> shape) {
  auto it = dict.find(key);
  if (it == dict.end()) {
    ThrowError("xfeat: weights lack '" + key + "' (expected shape " + Shape(shape) + ")");
  }
  if (it->second.sizes() != c10::IntArrayRef(shape)) {
    ThrowError("xfeat: weight '" + key + "' has shape " + Shape(it->second.sizes()) +
               ", expected " + Shape(shape));
  }
  return it->second.to(torch::kFloat).contiguous();
}

// Conv (no bias) -> BatchNorm (affine=False, running statistics) -> ReLU.
struct BasicLayer {
  torch::Tensor weight, mean, var;
  int stride = 1, padding = 1;
  void Load(const StateDict& d, const std::string& prefix, int64_t in, int64_t out, int k,
            int s) {
    stride = s;
    padding = k == 3 ? 1 : 0;
    weight = Get(d, prefix + ".layer.0.weight", {out, in, k, k});
    mean = Get(d, prefix + ".layer.1.running_mean", {out});
    var = Get(d, prefix + ".layer.1.running_var", {out});
  }
  torch::Tensor operator()(const torch::Tensor& x) const {
    const torch::Tensor y = torch::conv2d(x, weight, {}, stride, padding);
    return torch::relu(
        torch::batch_norm(y, {}, {}, mean, var, /*training=*/false, 0.1, 1e-5, false));
  }
};

struct Sequence {
  std::vector<BasicLayer> layers;
  // (in, out, kernel, stride) per layer.
  void Load(const StateDict& d, const std::string& prefix,
            const std::vector<std::array<int, 4>>& spec) {
    layers.resize(spec.size());
    for (size_t i = 0; i < spec.size(); ++i) {
      layers[i].Load(d, prefix + "." + std::to_string(i), spec[i][0], spec[i][1], spec[i][2],
                     spec[i][3]);
    }
  }
  torch::Tensor operator()(torch::Tensor x) const {
    for (const BasicLayer& l : layers) x = l(x);
    return x;
  }
};

// Sample [1, C, h, w] at integer pixel positions of the W x H input image
// as the reference's InterpolateSparse2d: the positions are normalised with
// (W - 1, H - 1) but sampled with align_corners=False. Returns [N, C].
torch::Tensor SampleSparse(const torch::Tensor& map, const torch::Tensor& pos_long, int64_t h,
                           int64_t w, int64_t mode) {
  const torch::Tensor norm = torch::tensor({static_cast<float>(w - 1), static_cast<float>(h - 1)});
  const torch::Tensor grid = (2. * (pos_long.to(torch::kFloat) / norm) - 1.).view({1, -1, 1, 2});
  return torch::grid_sampler_2d(map, grid, mode, /*padding=*/0, /*align_corners=*/false)
      .view({map.size(1), -1})
      .t();
}

}  // namespace

struct XFeat::Net {
  torch::Tensor skip_w, skip_b;
  Sequence block1, block2, block3, block4, block5, fusion, heat, kpt;
  torch::Tensor fusion_w, fusion_b, heat_w, heat_b, kpt_w, kpt_b;

  void Load(const StateDict& d) {
    skip_w = Get(d, "skip1.1.weight", {24, 1, 1, 1});
    skip_b = Get(d, "skip1.1.bias", {24});
    block1.Load(d, "block1", {{{1, 4, 3, 1}}, {{4, 8, 3, 2}}, {{8, 8, 3, 1}}, {{8, 24, 3, 2}}});
    block2.Load(d, "block2", {{{24, 24, 3, 1}}, {{24, 24, 3, 1}}});
    block3.Load(d, "block3", {{{24, 64, 3, 2}}, {{64, 64, 3, 1}}, {{64, 64, 1, 1}}});
    block4.Load(d, "block4", {{{64, 64, 3, 2}}, {{64, 64, 3, 1}}, {{64, 64, 3, 1}}});
    block5.Load(d, "block5",
                {{{64, 128, 3, 2}}, {{128, 128, 3, 1}}, {{128, 128, 3, 1}}, {{128, 64, 1, 1}}});
    fusion.Load(d, "block_fusion", {{{64, 64, 3, 1}}, {{64, 64, 3, 1}}});
    fusion_w = Get(d, "block_fusion.2.weight", {64, 64, 1, 1});
    fusion_b = Get(d, "block_fusion.2.bias", {64});
    heat.Load(d, "heatmap_head", {{{64, 64, 1, 1}}, {{64, 64, 1, 1}}});
    heat_w = Get(d, "heatmap_head.2.weight", {1, 64, 1, 1});
    heat_b = Get(d, "heatmap_head.2.bias", {1});
    kpt.Load(d, "keypoint_head", {{{64, 64, 1, 1}}, {{64, 64, 1, 1}}, {{64, 64, 1, 1}}});
    kpt_w = Get(d, "keypoint_head.3.weight", {65, 64, 1, 1});
    kpt_b = Get(d, "keypoint_head.3.bias", {65});
  }

  // feats [1, 64, H/8, W/8], keypoint logits [1, 65, H/8, W/8], reliability
  // [1, 1, H/8, W/8] of a [1, C, H, W] image (H, W multiples of 32).
  std::array<torch::Tensor, 3> Forward(const torch::Tensor& image, bool channels_last) const {
    torch::Tensor x = image.mean(1, /*keepdim=*/true);
    x = torch::instance_norm(x, {}, {}, {}, {}, /*use_input_stats=*/true, 0.1, 1e-5, false);
    torch::Tensor xc = channels_last ? x.contiguous(at::MemoryFormat::ChannelsLast) : x;
    const torch::Tensor x1 = block1(xc);
    const torch::Tensor skip =
        torch::conv2d(torch::avg_pool2d(xc, {4, 4}, {4, 4}), skip_w, skip_b);
    const torch::Tensor x2 = block2(x1 + skip);
    const torch::Tensor x3 = block3(x2);
    torch::Tensor x4 = block4(x3);
    torch::Tensor x5 = block5(x4);
    const std::vector<int64_t> size = {x3.size(2), x3.size(3)};
    x4 = torch::upsample_bilinear2d(x4, size, false);
    x5 = torch::upsample_bilinear2d(x5, size, false);
    const torch::Tensor feats = torch::conv2d(fusion(x3 + x4 + x5), fusion_w, fusion_b);
    const torch::Tensor heatmap = torch::sigmoid(torch::conv2d(heat(feats), heat_w, heat_b));
    torch::Tensor cells = torch::pixel_unshuffle(x, 8);  // channel = dy * 8 + dx
    if (channels_last) cells = cells.contiguous(at::MemoryFormat::ChannelsLast);
    const torch::Tensor logits = torch::conv2d(kpt(cells), kpt_w, kpt_b);
    return {feats, logits, heatmap};
  }
};

XFeat::XFeat(const StateDict& state_dict, const XFeatOptions& options)
    : options_(options), net_(std::make_unique<Net>()) {
  UseHardwareTorchThreads();
  torch::NoGradGuard no_grad;
  net_->Load(state_dict);
}

XFeat::~XFeat() = default;

Features XFeat::Extract(const cv::Mat& image_float) const {
  if (image_float.empty() || (image_float.type() != CV_32FC3 && image_float.type() != CV_32FC1)) {
    ThrowError("xfeat: Extract expects a non-empty CV_32FC3 or CV_32FC1 image");
  }
  const int64_t h = image_float.rows, w = image_float.cols;
  const int64_t h32 = (h / 32) * 32, w32 = (w / 32) * 32;
  if (h32 == 0 || w32 == 0) {
    ThrowError("xfeat: the image (" + std::to_string(w) + "x" + std::to_string(h) +
               ") must be at least 32x32");
  }
  torch::InferenceMode guard;
  const cv::Mat img = image_float.isContinuous() ? image_float : image_float.clone();
  const int64_t ch = img.channels();
  torch::Tensor x = torch::from_blob(img.data, {1, h, w, ch}, torch::kFloat).permute({0, 3, 1, 2});
  if (!options_.channels_last) x = x.contiguous();
  x = torch::upsample_bilinear2d(x, {h32, w32}, /*align_corners=*/false);
  const double rh = static_cast<double>(h) / h32, rw = static_cast<double>(w) / w32;

  auto [feats, logits, heatmap] = net_->Forward(x, options_.channels_last);
  feats = F::normalize(feats.contiguous(), F::NormalizeFuncOptions().dim(1));
  using torch::indexing::Slice;
  const torch::Tensor prob = torch::softmax(logits.contiguous(), 1).index({Slice(), Slice(0, 64)});
  const torch::Tensor kpt_heat = torch::pixel_shuffle(prob, 8).contiguous();  // [1, 1, H32, W32]

  // 5x5 NMS above the threshold; positions in raster order as (x, y).
  const torch::Tensor local_max = torch::max_pool2d(kpt_heat, {5, 5}, {1, 1}, {2, 2});
  const torch::Tensor is_kp =
      (kpt_heat == local_max) & (kpt_heat > options_.detection_threshold);
  const torch::Tensor pos = is_kp[0].nonzero().index({Slice(), Slice(1, 3)}).flip(-1);

  torch::Tensor scores = SampleSparse(kpt_heat, pos, h32, w32, /*nearest=*/1).view({-1}) *
                         SampleSparse(heatmap.contiguous(), pos, h32, w32, /*bilinear=*/0).view({-1});
  scores.index_put_({(pos == 0).all(-1)}, -1);
  const torch::Tensor order = torch::argsort(-scores.unsqueeze(0), /*dim=*/static_cast<int64_t>(-1), /*descending=*/false).view({-1});
  const int64_t n_all = order.size(0);
  const int64_t n_top = std::min<int64_t>(options_.top_k, n_all);
  const torch::Tensor top = order.index({Slice(0, n_top)});
  torch::Tensor kp = pos.index({top});
  scores = scores.index({top});
  torch::Tensor desc = SampleSparse(feats, kp, h32, w32, /*bicubic=*/2);
  desc = F::normalize(desc, F::NormalizeFuncOptions().dim(-1));
  const torch::Tensor ratio = torch::tensor({static_cast<float>(rw), static_cast<float>(rh)});
  torch::Tensor kp_scaled = kp * ratio.view({1, 2});
  const torch::Tensor valid = scores > 0;
  kp_scaled = kp_scaled.index({valid}).contiguous();
  scores = scores.index({valid}).contiguous();
  desc = desc.index({valid}).contiguous();

  const int64_t n = scores.size(0);
  Features f;
  f.image_width = static_cast<int>(w);
  f.image_height = static_cast<int>(h);
  f.keypoints.resize(n);
  f.scores.assign(scores.data_ptr<float>(), scores.data_ptr<float>() + n);
  const float* k = kp_scaled.data_ptr<float>();
  for (int64_t i = 0; i < n; ++i) f.keypoints[i] = Eigen::Vector2d(k[2 * i], k[2 * i + 1]);
  f.descriptors = cv::Mat(static_cast<int>(n), 64, CV_32F);
  if (n > 0) std::memcpy(f.descriptors.data, desc.data_ptr<float>(), n * 64 * sizeof(float));
  return f;
}

}  // namespace citymatch
