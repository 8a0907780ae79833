#include "citymatch/features/aliked.h"

#include <torch/torch.h>

#include <algorithm>
#include <sstream>

#include "citymatch/core/error.h"
#include "citymatch/features/torch_features.h"
#include "citymatch/nn/deform_conv.h"
#include "citymatch/nn/torch_threads.h"

namespace citymatch {
namespace {

namespace F = torch::nn::functional;

struct Config {
  int c1, c2, c3, c4, dim, patch, positions;
};

Config ConfigFor(const std::string& name) {
  if (name == "aliked-t16") return {8, 16, 32, 64, 64, 3, 16};
  if (name == "aliked-n16" || name == "aliked-n16rot") return {16, 32, 64, 128, 128, 3, 16};
  if (name == "aliked-n32") return {16, 32, 64, 128, 128, 3, 32};
  ThrowError("ALIKED: unknown model '" + name +
             "' (known: aliked-n16, aliked-n16rot, aliked-t16, aliked-n32)");
}

std::string Shape(c10::IntArrayRef s) {
  std::ostringstream out;
  out << s;
  return out.str();
}

class Params {
 public:
  Params(const StateDict& dict, std::string model) : dict_(dict), model_(std::move(model)) {}
  // Records the expected keys and shapes instead of reading them.
  Params(const StateDict& empty, std::vector<std::pair<std::string, std::vector<int64_t>>>* record)
      : dict_(empty), record_(record) {}

  torch::Tensor Get(const std::string& key, std::vector<int64_t> shape) const {
    if (record_ != nullptr) {
      record_->emplace_back(key, shape);
      return torch::zeros(shape);
    }
    auto it = dict_.find(key);
    if (it == dict_.end()) {
      ThrowError(model_ + ": weights lack '" + key + "' (expected shape " + Shape(shape) + ")");
    }
    if (it->second.sizes() != c10::IntArrayRef(shape)) {
      ThrowError(model_ + ": weight '" + key + "' has shape " + Shape(it->second.sizes()) +
                 ", expected " + Shape(shape));
    }
    return it->second.to(torch::kFloat).contiguous();
  }

 private:
  const StateDict& dict_;
  std::string model_;
  std::vector<std::pair<std::string, std::vector<int64_t>>>* record_ = nullptr;
};

torch::Tensor Selu(const torch::Tensor& x) { return torch::selu(x); }

struct BatchNorm {
  torch::Tensor weight, bias, mean, var;
  void Load(const Params& p, const std::string& prefix, int64_t n) {
    weight = p.Get(prefix + ".weight", {n});
    bias = p.Get(prefix + ".bias", {n});
    mean = p.Get(prefix + ".running_mean", {n});
    var = p.Get(prefix + ".running_var", {n});
  }
  torch::Tensor operator()(const torch::Tensor& x) const {
    return torch::batch_norm(x, weight, bias, mean, var, /*training=*/false, 0.1, 1e-5,
                             /*cudnn_enabled=*/false);
  }
};

// A 3x3 convolution, plain or deformable (offsets from a 3x3 convolution,
// clamped to a quarter of the larger feature-map side, no modulation).
struct Conv3x3 {
  bool deformable = false;
  torch::Tensor weight, offset_weight, offset_bias;
  void Load(const Params& p, const std::string& prefix, int64_t in, int64_t out, bool dcn) {
    deformable = dcn;
    if (dcn) {
      offset_weight = p.Get(prefix + ".offset_conv.weight", {18, in, 3, 3});
      offset_bias = p.Get(prefix + ".offset_conv.bias", {18});
      weight = p.Get(prefix + ".regular_conv.weight", {out, in, 3, 3});
    } else {
      weight = p.Get(prefix + ".weight", {out, in, 3, 3});
    }
  }
  torch::Tensor operator()(const torch::Tensor& x) const {
    if (!deformable) return torch::conv2d(x, weight, {}, 1, 1);
    const double max_offset = std::max(x.size(2), x.size(3)) / 4.0;
    const torch::Tensor offset =
        torch::conv2d(x, offset_weight, offset_bias, 1, 1).clamp(-max_offset, max_offset);
    return DeformConv2d(x, offset, weight, {}, {}, DeformConvParams{1, 1, 1});
  }
};

struct Block {
  Conv3x3 conv1, conv2;
  BatchNorm bn1, bn2;
  bool residual = false;
  torch::Tensor down_weight, down_bias;
  void Load(const Params& p, const std::string& prefix, int64_t in, int64_t out, bool dcn,
            bool res) {
    residual = res;
    conv1.Load(p, prefix + ".conv1", in, out, dcn);
    bn1.Load(p, prefix + ".bn1", out);
    conv2.Load(p, prefix + ".conv2", out, out, dcn);
    bn2.Load(p, prefix + ".bn2", out);
    if (res) {
      down_weight = p.Get(prefix + ".downsample.weight", {out, in, 1, 1});
      down_bias = p.Get(prefix + ".downsample.bias", {out});
    }
  }
  torch::Tensor operator()(const torch::Tensor& x) const {
    torch::Tensor y = Selu(bn1(conv1(x)));
    y = bn2(conv2(y));
    if (!residual) return Selu(y);
    return Selu(y + torch::conv2d(x, down_weight, down_bias));
  }
};

// Replicate padding to multiples of 32, split as evenly as LightGlue's
// InputPadder does (the extra pixel goes to the bottom / right).
struct Padding {
  int64_t left = 0, right = 0, top = 0, bottom = 0;
  explicit Padding(int64_t h, int64_t w) {
    const int64_t ph = (((h / 32) + 1) * 32 - h) % 32;
    const int64_t pw = (((w / 32) + 1) * 32 - w) % 32;
    left = pw / 2;
    right = pw - pw / 2;
    top = ph / 2;
    bottom = ph - ph / 2;
  }
};

// LightGlue's simple_nms: local maxima, then twice more maxima among the
// scores outside the suppressed neighbourhoods.
torch::Tensor SimpleNms(const torch::Tensor& scores, int radius) {
  const int64_t k = 2 * radius + 1;
  auto pool = [&](const torch::Tensor& t) {
    return torch::max_pool2d(t, {k, k}, {1, 1}, {radius, radius});
  };
  const torch::Tensor zeros = torch::zeros_like(scores);
  torch::Tensor max_mask = scores == pool(scores);
  for (int i = 0; i < 2; ++i) {
    const torch::Tensor supp_mask = pool(max_mask.to(torch::kFloat)) > 0;
    const torch::Tensor supp_scores = torch::where(supp_mask, zeros, scores);
    const torch::Tensor new_max_mask = supp_scores == pool(supp_scores);
    max_mask = max_mask | (new_max_mask & supp_mask.logical_not());
  }
  return torch::where(max_mask, scores, zeros);
}

// DKD: flat indices of the keypoints in the [1, 1, H, W] score map, NMS'd
// with the border cleared, by threshold or top-k.
torch::Tensor DetectKeypoints(const torch::Tensor& score_map, const AlikedOptions& options) {
  const int64_t h = score_map.size(2), w = score_map.size(3);
  const int r = options.nms_radius;
  using torch::indexing::Slice;
  torch::Tensor nms = SimpleNms(score_map, r);
  nms.index_put_({Slice(), Slice(), Slice(0, r), Slice()}, 0);
  nms.index_put_({Slice(), Slice(), Slice(), Slice(0, r)}, 0);
  nms.index_put_({Slice(), Slice(), Slice(-r, torch::indexing::None), Slice()}, 0);
  nms.index_put_({Slice(), Slice(), Slice(), Slice(-r, torch::indexing::None)}, 0);
  const torch::Tensor scores_flat = score_map.reshape({-1});
  const torch::Tensor nms_flat = nms.reshape({-1});
  torch::Tensor indices;
  if (options.detection_threshold <= 0 && options.max_keypoints > 0) {
    indices = std::get<1>(torch::topk(nms_flat, std::min<int64_t>(options.max_keypoints, h * w)));
  } else {
    torch::Tensor mask;
    if (options.detection_threshold > 0) {
      mask = nms_flat > options.detection_threshold;
      if (mask.sum().item<int64_t>() == 0) mask = nms_flat > scores_flat.mean();
    } else {
      mask = nms_flat > scores_flat.mean();
    }
    indices = mask.nonzero().select(1, 0);
    const int64_t limit = options.max_keypoints > 0 ? options.max_keypoints : 20000;
    if (indices.size(0) > limit) {
      const torch::Tensor order =
          std::get<1>(torch::sort(scores_flat.index({indices}), /*dim=*/-1, /*descending=*/true));
      indices = indices.index({order.index({Slice(0, limit)})});
    }
  }
  return indices;
}

// DKD's soft-argmax refinement of the keypoints at `indices` in their
// (2r+1)^2 score windows: [N, 2] positions in [-1, 1] (wh: W - 1, H - 1).
torch::Tensor RefineKeypoints(const torch::Tensor& score_map, const torch::Tensor& indices, int r,
                              const torch::Tensor& wh) {
  const int64_t w = score_map.size(3);
  const int64_t n = indices.size(0);
  const int64_t k = 2 * r + 1;
  // The (2r+1)^2 neighbourhood of each keypoint (zero outside), in unfold's
  // order: row offset major.
  const torch::Tensor padded = F::pad(score_map, F::PadFuncOptions({r, r, r, r})).reshape({-1});
  const torch::Tensor iy = torch::div(indices, w, "trunc");
  const torch::Tensor ix = torch::remainder(indices, w);
  const torch::Tensor grid1d = torch::arange(k, torch::kLong);
  const torch::Tensor win = (grid1d.view({k, 1}) * (w + 2 * r) + grid1d.view({1, k})).reshape({-1});
  const torch::Tensor patch =
      padded.index({((iy * (w + 2 * r) + ix).view({n, 1}) + win.view({1, k * k}))});  // [N, k*k]
  const torch::Tensor lin = torch::linspace(-r, r, k, torch::kFloat);
  // (dx, dy) of each window entry.
  const torch::Tensor hw_grid = torch::stack({lin.view({1, k}).expand({k, k}).reshape({-1}),
                                              lin.view({k, 1}).expand({k, k}).reshape({-1})},
                                             1);
  const torch::Tensor max_v = std::get<0>(patch.max(1)).unsqueeze(1);
  const torch::Tensor x_exp = ((patch - max_v) / 0.1).exp();
  const torch::Tensor residual = torch::matmul(x_exp, hw_grid) / x_exp.sum(1).unsqueeze(1);
  const torch::Tensor xy_nms = torch::stack({ix, iy}, 1);
  return (xy_nms + residual) / wh * 2 - 1;  // [-1, 1]
}

}  // namespace

const std::vector<std::string>& AlikedModelNames() {
  static const std::vector<std::string> names = {"aliked-n16", "aliked-n16rot", "aliked-t16",
                                                 "aliked-n32"};
  return names;
}

struct Aliked::Net {
  Config cfg;
  Block block1, block2, block3, block4;
  torch::Tensor conv1, conv2, conv3, conv4;
  torch::Tensor score0, score1, score2, score3;
  torch::Tensor offset0_w, offset0_b, offset1_w, offset1_b, sf_conv, agg;  // SDDH

  void Load(const Params& p) {
    const Config& c = cfg;
    block1.Load(p, "block1", 3, c.c1, false, false);
    block2.Load(p, "block2", c.c1, c.c2, false, true);
    block3.Load(p, "block3", c.c2, c.c3, true, true);
    block4.Load(p, "block4", c.c3, c.c4, true, true);
    const int64_t q = c.dim / 4;
    conv1 = p.Get("conv1.weight", {q, c.c1, 1, 1});
    conv2 = p.Get("conv2.weight", {q, c.c2, 1, 1});
    conv3 = p.Get("conv3.weight", {q, c.c3, 1, 1});
    conv4 = p.Get("conv4.weight", {q, c.dim, 1, 1});
    score0 = p.Get("score_head.0.weight", {8, c.dim, 1, 1});
    score1 = p.Get("score_head.2.weight", {4, 8, 3, 3});
    score2 = p.Get("score_head.4.weight", {4, 4, 3, 3});
    score3 = p.Get("score_head.6.weight", {1, 4, 3, 3});
    const int64_t n = 2 * c.positions;
    offset0_w = p.Get("desc_head.offset_conv.0.weight", {n, c.dim, c.patch, c.patch});
    offset0_b = p.Get("desc_head.offset_conv.0.bias", {n});
    offset1_w = p.Get("desc_head.offset_conv.2.weight", {n, n, 1, 1});
    offset1_b = p.Get("desc_head.offset_conv.2.bias", {n});
    sf_conv = p.Get("desc_head.sf_conv.weight", {c.dim, c.dim, 1, 1}).view({c.dim, c.dim});
    // [positions, C, D] -> [positions * C, D] for one matrix product.
    agg = p.Get("desc_head.agg_weights", {c.positions, c.dim, c.dim})
              .reshape({c.positions * c.dim, c.dim});
  }

  // Dense maps of the unpadded image: normalised features [1, dim, H, W] and
  // scores [1, 1, H, W].
  std::pair<torch::Tensor, torch::Tensor> DenseMaps(torch::Tensor image, bool channels_last) const {
    const int64_t h = image.size(2), w = image.size(3);
    const Padding pad(h, w);
    image = F::pad(
        image,
        F::PadFuncOptions({pad.left, pad.right, pad.top, pad.bottom}).mode(torch::kReplicate));
    if (channels_last) image = image.contiguous(at::MemoryFormat::ChannelsLast);
    torch::Tensor x1 = block1(image);
    torch::Tensor x2 = block2(torch::avg_pool2d(x1, {2, 2}, {2, 2}));
    torch::Tensor x3 = block3(torch::avg_pool2d(x2, {4, 4}, {4, 4}));
    torch::Tensor x4 = block4(torch::avg_pool2d(x3, {4, 4}, {4, 4}));
    x1 = Selu(torch::conv2d(x1, conv1));
    x2 = Selu(torch::conv2d(x2, conv2));
    x3 = Selu(torch::conv2d(x3, conv3));
    x4 = Selu(torch::conv2d(x4, conv4));
    // nn.Upsample(scale_factor=s, align_corners=True): the output size is
    // s * input, the sampling depends on the sizes only.
    auto up = [](const torch::Tensor& t, int64_t s) {
      return torch::upsample_bilinear2d(t, {t.size(2) * s, t.size(3) * s}, true);
    };
    const torch::Tensor x1234 = torch::cat({x1, up(x2, 2), up(x3, 8), up(x4, 32)}, 1);
    torch::Tensor s = Selu(torch::conv2d(x1234, score0));
    s = Selu(torch::conv2d(s, score1, {}, 1, 1));
    s = Selu(torch::conv2d(s, score2, {}, 1, 1));
    s = torch::sigmoid(torch::conv2d(s, score3, {}, 1, 1));
    const torch::Tensor feats = F::normalize(x1234, F::NormalizeFuncOptions().p(2).dim(1));
    using torch::indexing::Slice;
    auto unpad = [&](const torch::Tensor& t) {
      return t.index({Slice(), Slice(), Slice(pad.top, pad.top + h), Slice(pad.left, pad.left + w)})
          .contiguous();
    };
    return {unpad(feats), unpad(s)};
  }

  // SDDH: [N, dim] descriptors of the keypoints kpts_norm ([N, 2] in [-1, 1])
  // in the feature map [1, dim, H, W] (wh: W - 1, H - 1).
  torch::Tensor Descriptors(const torch::Tensor& feats, const torch::Tensor& kpts_norm,
                            const torch::Tensor& wh) const {
    const int64_t c = feats.size(1), h = feats.size(2), w = feats.size(3);
    const int64_t n = kpts_norm.size(0);
    const double max_offset = std::max(h, w) / 4.0;
    const torch::Tensor kpts_wh = (kpts_norm / 2 + 0.5) * wh;
    if (n == 0) return torch::zeros({0, c});
    const torch::Tensor corner_req = kpts_wh.to(torch::kLong);
    const int64_t ps = cfg.patch;
    // Top-left corner (trunc(x - ps/2 + 1)), clamped so the patch fits.
    const torch::Tensor corner = (corner_req - ps / 2.0 + 1).to(torch::kLong);
    const torch::Tensor cx = corner.select(1, 0).clamp(0, w - 1 - ps);
    const torch::Tensor cy = corner.select(1, 1).clamp(0, h - 1 - ps);
    const torch::Tensor off = torch::arange(ps, torch::kLong);
    const torch::Tensor pix = ((cy.view({n, 1, 1}) + off.view({1, ps, 1})) * w +
                               (cx.view({n, 1, 1}) + off.view({1, 1, ps})))
                                  .reshape({-1});
    const torch::Tensor fmap = feats[0].reshape({c, h * w});
    const torch::Tensor patches =
        fmap.index_select(1, pix).view({c, n, ps, ps}).permute({1, 0, 2, 3}).contiguous();
    torch::Tensor o = Selu(torch::conv2d(patches, offset0_w, offset0_b));
    o = torch::conv2d(o, offset1_w, offset1_b).clamp(-max_offset, max_offset);
    const int64_t m = cfg.positions;
    o = o.view({n, 2, m}).permute({0, 2, 1});  // [N, M, (x, y)]
    torch::Tensor pos = kpts_wh.unsqueeze(1) + o;
    pos = 2.0 * pos / wh.view({1, 1, 2}) - 1;
    const torch::Tensor sampled =
        torch::grid_sampler_2d(feats, pos.reshape({1, n * m, 1, 2}), 0, 0, true)
            .view({c, n, m});  // [C, N, M]
    // sf_conv (1x1) then SELU, then the per-position aggregation matrices.
    const torch::Tensor sf = Selu(torch::matmul(sf_conv, sampled.reshape({c, n * m})))
                                 .view({c, n, m})
                                 .permute({1, 2, 0})
                                 .reshape({n, m * c});  // [N, (M, C)]
    return F::normalize(torch::matmul(sf, agg), F::NormalizeFuncOptions().p(2).dim(1));
  }
};

Aliked::Aliked(const StateDict& state_dict, const AlikedOptions& options)
    : options_(options), net_(std::make_unique<Net>()) {
  UseHardwareTorchThreads();
  net_->cfg = ConfigFor(options.model_name);
  torch::NoGradGuard no_grad;
  net_->Load(Params(state_dict, options.model_name));
}

Aliked::~Aliked() = default;

std::vector<std::pair<std::string, std::vector<int64_t>>> Aliked::ParameterShapes(
    const std::string& model_name) {
  std::vector<std::pair<std::string, std::vector<int64_t>>> shapes;
  const StateDict empty;
  Net net;
  net.cfg = ConfigFor(model_name);
  torch::NoGradGuard no_grad;
  net.Load(Params(empty, &shapes));
  return shapes;
}

int Aliked::descriptor_dim() const { return net_->cfg.dim; }

Features Aliked::Extract(const cv::Mat& rgb_float) const {
  if (rgb_float.empty() || rgb_float.type() != CV_32FC3) {
    ThrowError(options_.model_name + ": Extract expects a non-empty CV_32FC3 RGB image");
  }
  torch::InferenceMode guard;
  const cv::Mat img = rgb_float.isContinuous() ? rgb_float : rgb_float.clone();
  const int64_t h = img.rows, w = img.cols;
  // HWC memory seen as NCHW: already channels-last.
  torch::Tensor image =
      torch::from_blob(img.data, {1, h, w, 3}, torch::kFloat).permute({0, 3, 1, 2});
  if (!options_.channels_last) image = image.contiguous();
  auto [feats, score_map] = net_->DenseMaps(image, options_.channels_last);

  const torch::Tensor wh = torch::tensor({w - 1, h - 1}, torch::kLong);
  const torch::Tensor kpts_norm =
      RefineKeypoints(score_map, DetectKeypoints(score_map, options_), options_.nms_radius, wh);
  const torch::Tensor kpt_scores =
      torch::grid_sampler_2d(score_map, kpts_norm.view({1, 1, -1, 2}), 0, 0, true).view({-1});
  const torch::Tensor desc = net_->Descriptors(feats, kpts_norm, wh);
  const torch::Tensor kpts = (wh * (kpts_norm + 1) / 2.0).contiguous();
  return internal::ToFeatures(kpts, kpt_scores, desc, static_cast<int>(w), static_cast<int>(h));
}

}  // namespace citymatch
