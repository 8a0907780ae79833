#include "citymatch/matching/loftr.h"

#include <torch/torch.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <string>
#include <vector>

#include "citymatch/core/error.h"
#include "citymatch/nn/torch_threads.h"
#include "citymatch/nn/torch_util.h"

namespace citymatch {

namespace {

// Outdoor configuration (kornia default_cfg = zju3dv buggy_pos_enc/loftr_ds).
constexpr int64_t kInitialDim = 128;
constexpr int64_t kBlockDims[3] = {128, 196, 256};
constexpr int64_t kCoarseDim = 256;
constexpr int64_t kFineDim = 128;
constexpr int64_t kHeads = 8;
constexpr int kCoarseLayers = 8;  // self, cross, ... (4 pairs)
constexpr int kFineLayers = 2;    // self, cross
constexpr int64_t kWindow = 5;
constexpr int64_t kBorder = 2;
constexpr double kTemperature = 0.1;
constexpr double kBnEps = 1e-5;
constexpr double kLnEps = 1e-5;
constexpr double kAttentionEps = 1e-6;
const char* const kModel = "LoFTR";

void AddBn(ParameterShapes& s, const std::string& p, int64_t c) {
  for (const char* n : {"weight", "bias", "running_mean", "running_var"}) {
    s.push_back({p + "." + n, {c}});
  }
}

void AddTransformer(ParameterShapes& s, const std::string& p, int layers, int64_t d) {
  for (int i = 0; i < layers; ++i) {
    const std::string l = p + ".layers." + std::to_string(i) + ".";
    for (const char* n : {"q_proj", "k_proj", "v_proj", "merge"}) {
      s.push_back({l + n + ".weight", {d, d}});
    }
    s.push_back({l + "mlp.0.weight", {2 * d, 2 * d}});
    s.push_back({l + "mlp.2.weight", {d, 2 * d}});
    for (const char* n : {"norm1", "norm2"}) {
      s.push_back({l + n + ".weight", {d}});
      s.push_back({l + n + ".bias", {d}});
    }
  }
}

struct Bn {
  torch::Tensor weight, bias, mean, var;
};

struct Block {
  torch::Tensor conv1, conv2, down;  // down undefined for stride 1
  Bn bn1, bn2, down_bn;
  int64_t stride = 1;
};

struct EncoderLayer {
  torch::Tensor q, k, v, merge, mlp0, mlp2;
  torch::Tensor n1w, n1b, n2w, n2b;
};

struct BackboneWeights {
  torch::Tensor conv1;
  Bn bn1;
  Block blocks[3][2];
  torch::Tensor l3_out, l2_out, l2_out2a, l2_out2b, l1_out, l1_out2a, l1_out2b;
  Bn l2_bn, l1_bn;
};

}  // namespace

ParameterShapes Loftr::OfficialParameters() {
  ParameterShapes s;
  const std::string b = "backbone.";
  s.push_back({b + "conv1.weight", {kInitialDim, 1, 7, 7}});
  AddBn(s, b + "bn1", kInitialDim);
  int64_t in = kInitialDim;
  for (int l = 0; l < 3; ++l) {
    const int64_t d = kBlockDims[l];
    for (int k = 0; k < 2; ++k) {
      const std::string p = b + "layer" + std::to_string(l + 1) + "." + std::to_string(k) + ".";
      const int64_t cin = k == 0 ? in : d;
      s.push_back({p + "conv1.weight", {d, cin, 3, 3}});
      s.push_back({p + "conv2.weight", {d, d, 3, 3}});
      AddBn(s, p + "bn1", d);
      AddBn(s, p + "bn2", d);
      if (k == 0 && l > 0) {  // stride 2
        s.push_back({p + "downsample.0.weight", {d, cin, 1, 1}});
        AddBn(s, p + "downsample.1", d);
      }
    }
    in = d;
  }
  const int64_t d0 = kBlockDims[0], d1 = kBlockDims[1], d2 = kBlockDims[2];
  s.push_back({b + "layer3_outconv.weight", {d2, d2, 1, 1}});
  s.push_back({b + "layer2_outconv.weight", {d2, d1, 1, 1}});
  s.push_back({b + "layer2_outconv2.0.weight", {d2, d2, 3, 3}});
  AddBn(s, b + "layer2_outconv2.1", d2);
  s.push_back({b + "layer2_outconv2.3.weight", {d1, d2, 3, 3}});
  s.push_back({b + "layer1_outconv.weight", {d1, d0, 1, 1}});
  s.push_back({b + "layer1_outconv2.0.weight", {d1, d1, 3, 3}});
  AddBn(s, b + "layer1_outconv2.1", d1);
  s.push_back({b + "layer1_outconv2.3.weight", {d0, d1, 3, 3}});
  AddTransformer(s, "loftr_coarse", kCoarseLayers, kCoarseDim);
  s.push_back({"fine_preprocess.down_proj.weight", {kFineDim, kCoarseDim}});
  s.push_back({"fine_preprocess.down_proj.bias", {kFineDim}});
  s.push_back({"fine_preprocess.merge_feat.weight", {kFineDim, 2 * kFineDim}});
  s.push_back({"fine_preprocess.merge_feat.bias", {kFineDim}});
  AddTransformer(s, "loftr_fine", kFineLayers, kFineDim);
  return s;
}

struct Loftr::Net {
  BackboneWeights bb;
  EncoderLayer coarse[kCoarseLayers];
  torch::Tensor down_w, down_b, merge_w, merge_b;
  EncoderLayer fine[kFineLayers];

  // The fine windows [2M, 25, C] merged with their cells' coarse features
  // [2M, coarse C], down-projected.
  torch::Tensor FineInput(const torch::Tensor& windows, const torch::Tensor& coarse) const;
};

namespace {

class Loader {
 public:
  Loader(const StateDict& dict, bool channels_last)
      : dict_(dict), channels_last_(channels_last), shapes_(Loftr::OfficialParameters()) {
    for (const auto& [name, shape] : shapes_) shape_of_[name] = shape;
  }
  torch::Tensor operator()(const std::string& name) const {
    return internal::TakeParameter(dict_, kModel, name, shape_of_.at(name), channels_last_);
  }
  Bn TakeBn(const std::string& p) const {
    return {(*this)(p + ".weight"), (*this)(p + ".bias"), (*this)(p + ".running_mean"),
            (*this)(p + ".running_var")};
  }
  EncoderLayer TakeLayer(const std::string& p) const {
    EncoderLayer l;
    l.q = (*this)(p + "q_proj.weight");
    l.k = (*this)(p + "k_proj.weight");
    l.v = (*this)(p + "v_proj.weight");
    l.merge = (*this)(p + "merge.weight");
    l.mlp0 = (*this)(p + "mlp.0.weight");
    l.mlp2 = (*this)(p + "mlp.2.weight");
    l.n1w = (*this)(p + "norm1.weight");
    l.n1b = (*this)(p + "norm1.bias");
    l.n2w = (*this)(p + "norm2.weight");
    l.n2b = (*this)(p + "norm2.bias");
    return l;
  }
  const ParameterShapes& shapes() const { return shapes_; }

 private:
  const StateDict& dict_;
  bool channels_last_;
  ParameterShapes shapes_;
  std::map<std::string, std::vector<int64_t>> shape_of_;
};

// The Lightning checkpoint's "matcher." prefix (and a leading "state_dict."
// when the caller passed ReadCheckpoint's output unchanged) is stripped.
StateDict StripPrefixes(const StateDict& weights) {
  StateDict out;
  for (const auto& [key, value] : weights) {
    std::string k = key;
    for (const std::string p : {"state_dict.", "matcher."}) {
      if (k.compare(0, p.size(), p) == 0) k = k.substr(p.size());
    }
    out[k] = value;
  }
  return out;
}

}  // namespace

Loftr::Loftr(const StateDict& weights, const LoftrOptions& options)
    : options_(options), net_(std::make_unique<Net>()) {
  UseHardwareTorchThreads();
  if (!(options_.coarse_threshold >= 0.0f)) ThrowError("LoFTR: coarse_threshold must be >= 0");
  const StateDict dict = StripPrefixes(weights);
  const Loader take(dict, options_.channels_last);
  internal::CheckParameters(dict, kModel, take.shapes());
  Net& net = *net_;
  BackboneWeights& n = net.bb;
  const std::string b = "backbone.";
  n.conv1 = take(b + "conv1.weight");
  n.bn1 = take.TakeBn(b + "bn1");
  for (int l = 0; l < 3; ++l) {
    for (int k = 0; k < 2; ++k) {
      const std::string p = b + "layer" + std::to_string(l + 1) + "." + std::to_string(k) + ".";
      Block& blk = n.blocks[l][k];
      blk.stride = (k == 0 && l > 0) ? 2 : 1;
      blk.conv1 = take(p + "conv1.weight");
      blk.conv2 = take(p + "conv2.weight");
      blk.bn1 = take.TakeBn(p + "bn1");
      blk.bn2 = take.TakeBn(p + "bn2");
      if (blk.stride == 2) {
        blk.down = take(p + "downsample.0.weight");
        blk.down_bn = take.TakeBn(p + "downsample.1");
      }
    }
  }
  n.l3_out = take(b + "layer3_outconv.weight");
  n.l2_out = take(b + "layer2_outconv.weight");
  n.l2_out2a = take(b + "layer2_outconv2.0.weight");
  n.l2_bn = take.TakeBn(b + "layer2_outconv2.1");
  n.l2_out2b = take(b + "layer2_outconv2.3.weight");
  n.l1_out = take(b + "layer1_outconv.weight");
  n.l1_out2a = take(b + "layer1_outconv2.0.weight");
  n.l1_bn = take.TakeBn(b + "layer1_outconv2.1");
  n.l1_out2b = take(b + "layer1_outconv2.3.weight");
  for (int i = 0; i < kCoarseLayers; ++i) {
    net.coarse[i] = take.TakeLayer("loftr_coarse.layers." + std::to_string(i) + ".");
  }
  net.down_w = take("fine_preprocess.down_proj.weight");
  net.down_b = take("fine_preprocess.down_proj.bias");
  net.merge_w = take("fine_preprocess.merge_feat.weight");
  net.merge_b = take("fine_preprocess.merge_feat.bias");
  for (int i = 0; i < kFineLayers; ++i) {
    net.fine[i] = take.TakeLayer("loftr_fine.layers." + std::to_string(i) + ".");
  }
}

Loftr::~Loftr() = default;

namespace {

torch::Tensor BatchNorm(const torch::Tensor& x, const Bn& bn) {
  return torch::batch_norm(x, bn.weight, bn.bias, bn.mean, bn.var, /*training=*/false,
                           /*momentum=*/0.1, kBnEps, /*cudnn_enabled=*/false);
}

torch::Tensor Conv(const torch::Tensor& x, const torch::Tensor& w, int64_t stride = 1) {
  const int64_t pad = w.size(2) / 2;
  return torch::conv2d(x, w, {}, stride, pad);
}

torch::Tensor BasicBlock(const torch::Tensor& x, const Block& b) {
  torch::Tensor y = BatchNorm(Conv(x, b.conv1, b.stride), b.bn1).relu_();
  y = BatchNorm(Conv(y, b.conv2), b.bn2);
  const torch::Tensor skip = b.down.defined() ? BatchNorm(Conv(x, b.down, b.stride), b.down_bn) : x;
  return y.add_(skip).relu_();
}

// FPN merge: 1x1 lateral + bilinear (align_corners) upsampled coarser level,
// then conv3x3 - BN - LeakyReLU(0.01) - conv3x3.
torch::Tensor FpnLevel(const torch::Tensor& lateral_in, const torch::Tensor& coarser,
                       const torch::Tensor& lateral, const torch::Tensor& conv_a, const Bn& bn,
                       const torch::Tensor& conv_b) {
  torch::Tensor x = Conv(lateral_in, lateral);
  const torch::Tensor up =
      torch::upsample_bilinear2d(coarser, {x.size(2), x.size(3)}, /*align_corners=*/true);
  x.add_(up);
  x = BatchNorm(Conv(x, conv_a), bn);
  torch::leaky_relu_(x, 0.01);
  return Conv(x, conv_b);
}

// ResNet-FPN 8/2: (coarse 1/8 with 256 channels, fine 1/2 with 128).
std::pair<torch::Tensor, torch::Tensor> Backbone(const BackboneWeights& n,
                                                 const torch::Tensor& image) {
  torch::Tensor x0 = BatchNorm(Conv(image, n.conv1, 2), n.bn1).relu_();
  torch::Tensor x1 = BasicBlock(BasicBlock(x0, n.blocks[0][0]), n.blocks[0][1]);
  x0 = torch::Tensor();
  torch::Tensor x2 = BasicBlock(BasicBlock(x1, n.blocks[1][0]), n.blocks[1][1]);
  const torch::Tensor x3 = BasicBlock(BasicBlock(x2, n.blocks[2][0]), n.blocks[2][1]);
  torch::Tensor x3_out = Conv(x3, n.l3_out);
  torch::Tensor x2_out = FpnLevel(x2, x3_out, n.l2_out, n.l2_out2a, n.l2_bn, n.l2_out2b);
  x2 = torch::Tensor();
  torch::Tensor x1_out = FpnLevel(x1, x2_out, n.l1_out, n.l1_out2a, n.l1_bn, n.l1_out2b);
  return {x3_out, x1_out};
}

// The sine encoding with kornia's (and the outdoor checkpoint's) temp_bug_fix
// = False: div_term = exp(2k * (-log(10000) / 256 // 2)) = exp(-2k), since the
// floor division makes the factor -1. Positions count from 1.
torch::Tensor PositionEncoding(int64_t h, int64_t w) {
  const auto f = torch::TensorOptions().dtype(torch::kFloat32);
  const double factor = std::floor(-std::log(10000.0) / static_cast<double>(kCoarseDim) / 2.0);
  torch::Tensor div = (torch::arange(0, kCoarseDim / 2, 2, f) * factor).exp_().view({-1, 1, 1});
  const torch::Tensor xs = torch::arange(1, w + 1, f).view({1, 1, w}).expand({1, h, w});
  const torch::Tensor ys = torch::arange(1, h + 1, f).view({1, h, 1}).expand({1, h, w});
  const torch::Tensor px = xs * div, py = ys * div;  // [C/4, h, w]
  // Channel 4k + {0, 1, 2, 3} = sin x, cos x, sin y, cos y of frequency k.
  return torch::stack({px.sin(), px.cos(), py.sin(), py.cos()}, 1).view({1, kCoarseDim, h, w});
}

// kornia LoFTREncoderLayer with linear attention (elu + 1 feature map).
torch::Tensor Encoder(const torch::Tensor& x, const torch::Tensor& source, const EncoderLayer& l) {
  const int64_t bs = x.size(0), d = x.size(2), dim = d / kHeads;
  const torch::Tensor q = torch::linear(x, l.q).view({bs, -1, kHeads, dim});
  const torch::Tensor k = torch::linear(source, l.k).view({bs, -1, kHeads, dim});
  const torch::Tensor v = torch::linear(source, l.v).view({bs, -1, kHeads, dim});
  const torch::Tensor qf = torch::elu(q).add_(1);
  const torch::Tensor kf = torch::elu(k).add_(1);
  const int64_t s = v.size(1);
  const torch::Tensor values = v / static_cast<double>(s);
  const torch::Tensor kv = torch::einsum("nshd,nshv->nhdv", {kf, values});
  // Python's 1 / t is t.reciprocal() * 1.
  const torch::Tensor z =
      (torch::einsum("nlhd,nhd->nlh", {qf, kf.sum(1)}) + kAttentionEps).reciprocal_();
  torch::Tensor message =
      torch::einsum("nlhd,nhdv,nlh->nlhv", {qf, kv, z}) * static_cast<double>(s);
  message = torch::linear(message.contiguous().view({bs, -1, d}), l.merge);
  message = torch::layer_norm(message, {d}, l.n1w, l.n1b, kLnEps);
  message = torch::linear(torch::cat({x, message}, 2), l.mlp0).relu_();
  message = torch::layer_norm(torch::linear(message, l.mlp2), {d}, l.n2w, l.n2b, kLnEps);
  return message.add_(x);
}

void Transformer(const EncoderLayer* layers, int n, torch::Tensor& f0, torch::Tensor& f1) {
  for (int i = 0; i < n; ++i) {
    if (i % 2 == 0) {  // self
      f0 = Encoder(f0, f0, layers[i]);
      f1 = Encoder(f1, f1, layers[i]);
    } else {  // cross; image 1 attends to the updated image 0
      f0 = Encoder(f0, f1, layers[i]);
      f1 = Encoder(f1, f0, layers[i]);
    }
  }
}

// [1, C, h, w] + encoding -> [1, h*w, C].
torch::Tensor ToTokens(const torch::Tensor& feat) {
  const int64_t c = feat.size(1), h = feat.size(2), w = feat.size(3);
  torch::Tensor x = feat + PositionEncoding(h, w);
  return x.permute({0, 2, 3, 1}).reshape({1, h * w, c});
}

struct CoarseMatches {
  std::vector<int64_t> i, j;
  std::vector<float> conf;
};

// Dual softmax with mutual nearest neighbours, threshold and border removal.
// The N0 x N1 matrix is held twice at most: the similarity and the column
// softmax, multiplied in place by the row softmax chunk by chunk.
CoarseMatches CoarseMatching(const torch::Tensor& f0, const torch::Tensor& f1, int64_t h0,
                             int64_t w0, int64_t h1, int64_t w1, float threshold) {
  const double norm = std::sqrt(static_cast<double>(f0.size(2)));
  torch::Tensor conf;
  {
    torch::Tensor sim = torch::einsum("nlc,nsc->nls", {f0 / norm, f1 / norm});
    sim.div_(kTemperature);
    conf = torch::softmax(sim, 1);
    const int64_t rows = sim.size(1), chunk = 256;
    for (int64_t r = 0; r < rows; r += chunk) {
      const int64_t e = std::min(rows, r + chunk);
      conf.slice(1, r, e).mul_(torch::softmax(sim.slice(1, r, e), 2));
    }
  }
  auto [row_max, row_arg] = conf.max(2);
  const torch::Tensor col_max = std::get<0>(conf.max(1)).contiguous();
  row_max = row_max.contiguous();
  row_arg = row_arg.contiguous();
  const float* rm = row_max.data_ptr<float>();
  const int64_t* ra = row_arg.data_ptr<int64_t>();
  const float* cm = col_max.data_ptr<float>();
  auto inside = [](int64_t idx, int64_t h, int64_t w) {
    const int64_t y = idx / w, x = idx % w;
    return y >= kBorder && y < h - kBorder && x >= kBorder && x < w - kBorder;
  };
  CoarseMatches m;
  for (int64_t i = 0; i < h0 * w0; ++i) {
    const int64_t j = ra[i];
    const float c = rm[i];
    if (c > threshold && c == cm[j] && inside(i, h0, w0) && inside(j, h1, w1)) {
      m.i.push_back(i);
      m.j.push_back(j);
      m.conf.push_back(c);
    }
  }
  return m;
}

// The 5x5 windows (stride 4, zero padding 2) of the fine map [C, hf, wf]
// around the given coarse cells (row-major in a w_c wide grid): [M, 25, C],
// the rows F.unfold would give, without unfolding the whole map.
torch::Tensor FineWindows(const torch::Tensor& fine, const std::vector<int64_t>& cells,
                          int64_t wc) {
  const int64_t c = fine.size(0), pad = kWindow / 2;
  const int64_t stride = 4;  // hw_f / hw_c
  const torch::Tensor hwc =
      torch::constant_pad_nd(fine.permute({1, 2, 0}), {0, 0, pad, pad, pad, pad})
          .contiguous()
          .view({-1, c});
  const int64_t wp = fine.size(2) + 2 * pad;
  const int64_t m = static_cast<int64_t>(cells.size());
  torch::Tensor index = torch::empty({m * kWindow * kWindow}, torch::kInt64);
  int64_t* idx = index.data_ptr<int64_t>();
  for (int64_t k = 0; k < m; ++k) {
    const int64_t y0 = (cells[k] / wc) * stride, x0 = (cells[k] % wc) * stride;
    for (int64_t dy = 0; dy < kWindow; ++dy) {
      for (int64_t dx = 0; dx < kWindow; ++dx) *idx++ = (y0 + dy) * wp + x0 + dx;
    }
  }
  return hwc.index_select(0, index).view({m, kWindow * kWindow, c});
}

torch::Tensor IndexRows(const torch::Tensor& tokens, const std::vector<int64_t>& ids) {
  const torch::Tensor idx = torch::from_blob(const_cast<int64_t*>(ids.data()),
                                             {static_cast<int64_t>(ids.size())}, torch::kInt64);
  return tokens[0].index_select(0, idx);
}

void CheckImage(const cv::Mat& g) {
  if (g.empty() || g.type() != CV_32F) {
    ThrowError("LoFTR: Match expects non-empty CV_32F grayscale images");
  }
  if (g.rows % 8 != 0 || g.cols % 8 != 0) {
    ThrowError("LoFTR: image sides must be multiples of 8, got " + std::to_string(g.cols) + "x" +
               std::to_string(g.rows));
  }
}

torch::Tensor ImageTensor(const cv::Mat& g, bool channels_last) {
  cv::Mat c = g.isContinuous() ? g : g.clone();
  torch::Tensor t = torch::from_blob(c.data, {1, 1, g.rows, g.cols}, torch::kFloat32).clone();
  // One channel: NCHW and NHWC are the same bytes; the tag selects the
  // channels-last convolution kernels.
  if (channels_last) t = t.contiguous(at::MemoryFormat::ChannelsLast);
  return t;
}

// Coarse maps [1, C, h, w] and fine maps [C, hf, wf] of both images.
struct FeatureMaps {
  torch::Tensor c0, c1, f0, f1;
};

FeatureMaps RunBackbone(const BackboneWeights& bb, const cv::Mat& gray0, const cv::Mat& gray1,
                        bool channels_last) {
  FeatureMaps maps;
  if (gray0.size() == gray1.size()) {  // one batch, as the reference
    auto [c, f] = Backbone(
        bb, torch::cat({ImageTensor(gray0, channels_last), ImageTensor(gray1, channels_last)}, 0));
    maps.c0 = c.slice(0, 0, 1);
    maps.c1 = c.slice(0, 1, 2);
    maps.f0 = f[0];
    maps.f1 = f[1];
  } else {
    auto [ca, fa] = Backbone(bb, ImageTensor(gray0, channels_last));
    auto [cb, fb] = Backbone(bb, ImageTensor(gray1, channels_last));
    maps.c0 = ca;
    maps.c1 = cb;
    maps.f0 = fa[0];
    maps.f1 = fb[0];
  }
  return maps;
}

// Fine matching: softmax heatmap of the centre feature of window 0 over
// window 1, its spatial expectation in [-1, 1]: x and y, [1, M] each.
std::pair<torch::Tensor, torch::Tensor> FineExpectation(const torch::Tensor& w0f,
                                                        const torch::Tensor& w1f) {
  const int64_t m = w0f.size(0), ww = kWindow * kWindow;
  const torch::Tensor centre = w0f.select(1, ww / 2);
  const torch::Tensor sim = torch::einsum("mc,mrc->mr", {centre, w1f});
  const double temp = 1.0 / std::sqrt(static_cast<double>(kFineDim));
  const torch::Tensor heat = torch::softmax(sim * temp, 1).view({1, m, ww});
  const float g[5] = {-1.0f, -0.5f, 0.0f, 0.5f, 1.0f};
  torch::Tensor pos_x = torch::empty({ww}), pos_y = torch::empty({ww});
  for (int64_t r = 0; r < kWindow; ++r) {
    for (int64_t c = 0; c < kWindow; ++c) {
      pos_x.data_ptr<float>()[r * kWindow + c] = g[c];
      pos_y.data_ptr<float>()[r * kWindow + c] = g[r];
    }
  }
  return {torch::sum(pos_x * heat, -1).contiguous(), torch::sum(pos_y * heat, -1).contiguous()};
}

// Pixel positions of the coarse matches refined by the fine expectation
// (ex, ey), the top max_matches by confidence when there are more.
LoftrMatches ToPixels(const CoarseMatches& cm, const torch::Tensor& ex, const torch::Tensor& ey,
                      int rows0, int64_t h0, int64_t w0, int64_t w1, int max_matches) {
  const int64_t m = static_cast<int64_t>(cm.i.size());
  const float* px = ex.data_ptr<float>();
  const float* py = ey.data_ptr<float>();
  // Coarse cell centres scaled by image0's coarse stride (as the reference),
  // image 1 refined by (W // 2) * fine stride = 4 px per unit.
  const float scale = static_cast<float>(rows0 / h0);
  const float fine_scale = static_cast<float>(kWindow / 2) * static_cast<float>(rows0 / (h0 * 4));
  std::vector<int64_t> order(m);
  for (int64_t k = 0; k < m; ++k) order[k] = k;
  if (max_matches > 0 && m > max_matches) {
    const torch::Tensor conf = torch::from_blob(const_cast<float*>(cm.conf.data()), {m});
    const torch::Tensor top = std::get<1>(torch::topk(conf, max_matches, -1)).contiguous();
    order.assign(top.data_ptr<int64_t>(), top.data_ptr<int64_t>() + max_matches);
  }
  LoftrMatches out;
  for (int64_t k : order) {
    const float x0 = static_cast<float>(cm.i[k] % w0) * scale;
    const float y0 = static_cast<float>(cm.i[k] / w0) * scale;
    const float x1 = static_cast<float>(cm.j[k] % w1) * scale + px[k] * fine_scale;
    const float y1 = static_cast<float>(cm.j[k] / w1) * scale + py[k] * fine_scale;
    out.keypoints0.emplace_back(x0, y0);
    out.keypoints1.emplace_back(x1, y1);
    out.confidence.push_back(cm.conf[k]);
    out.cells0.push_back(cm.i[k]);
    out.cells1.push_back(cm.j[k]);
  }
  return out;
}

}  // namespace

torch::Tensor Loftr::Net::FineInput(const torch::Tensor& windows,
                                    const torch::Tensor& coarse) const {
  const torch::Tensor ctx = torch::linear(coarse, down_w, down_b);
  const int64_t ww = kWindow * kWindow;
  return torch::linear(torch::cat({windows, ctx.unsqueeze(1).repeat({1, ww, 1})}, -1), merge_w,
                       merge_b);
}

LoftrMatches Loftr::Match(const cv::Mat& gray0, const cv::Mat& gray1) const {
  CheckImage(gray0);
  CheckImage(gray1);
  c10::InferenceMode inference;
  const Net& n = *net_;
  FeatureMaps maps = RunBackbone(n.bb, gray0, gray1, options_.channels_last);
  const int64_t h0 = maps.c0.size(2), w0 = maps.c0.size(3);
  const int64_t h1 = maps.c1.size(2), w1 = maps.c1.size(3);
  torch::Tensor t0 = ToTokens(maps.c0), t1 = ToTokens(maps.c1);
  maps.c0 = maps.c1 = torch::Tensor();
  Transformer(n.coarse, kCoarseLayers, t0, t1);

  const CoarseMatches cm = CoarseMatching(t0, t1, h0, w0, h1, w1, options_.coarse_threshold);
  const int64_t m = static_cast<int64_t>(cm.i.size());
  if (m == 0) return LoftrMatches();

  // Fine preprocessing: windows + projected coarse features, merged.
  torch::Tensor win =
      torch::cat({FineWindows(maps.f0, cm.i, w0), FineWindows(maps.f1, cm.j, w1)}, 0);
  maps.f0 = maps.f1 = torch::Tensor();
  win = n.FineInput(win, torch::cat({IndexRows(t0, cm.i), IndexRows(t1, cm.j)}, 0));
  torch::Tensor w0f = win.slice(0, 0, m), w1f = win.slice(0, m, 2 * m);
  Transformer(n.fine, kFineLayers, w0f, w1f);
  const auto [ex, ey] = FineExpectation(w0f, w1f);
  return ToPixels(cm, ex, ey, gray0.rows, h0, w0, w1, options_.max_matches);
}

}  // namespace citymatch
