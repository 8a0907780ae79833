#include "citymatch/matching/lightglue.h"

#include <torch/torch.h>

#include <algorithm>
#include <cmath>

#include "citymatch/core/error.h"
#include "citymatch/matching/lightglue_weights.h"
#include "citymatch/nn/checkpoint.h"
#include "citymatch/nn/torch_threads.h"
#include "citymatch/nn/torch_util.h"

namespace citymatch {

namespace {

using lightglue::Assignment;
using lightglue::Config;
using lightglue::Ffn;
using lightglue::Layer;
using lightglue::Linear;

const char kModel[] = "LightGlue";

// Rotary encoding of one image's points: cos and the signed sin, each (N, head_dim),
// with every frequency repeated for the two members of its pair.
struct Encoding {
  torch::Tensor cos, sin;
};

// Scratch memory of Match. Every intermediate of the layers is written into
// these buffers (out= variants, in-place updates) instead of fresh tensors:
// fresh multi-megabyte allocations are first touched page by page, and on the
// machines this runs on that costs more than the arithmetic (a fresh 64 MB
// softmax output took 12x as long as one into a reused buffer). The buffers are
// kept per thread between calls, so Match stays thread-safe.
enum Slot {
  kQkv,
  kSwap,
  kRot,
  kCtx0,
  kCtx1,
  kCtxT0,
  kCtxT1,
  kMsg0,
  kMsg1,
  kCat,
  kHidden,
  kFfnOut,
  kY0,
  kY1,
  kNumSlots
};

struct Workspace {
  torch::Tensor big[2];  // attention matrices (heads x N0 x N1)
  torch::Tensor slot[kNumSlots];

  static torch::Tensor Take(torch::Tensor& buf, at::IntArrayRef shape) {
    int64_t need = 1;
    for (int64_t s : shape) need *= s;
    if (!buf.defined() || buf.numel() < need) {
      buf = torch::Tensor();  // release before growing
      buf = torch::empty({std::max<int64_t>(need, 1)}, torch::kFloat32);
    }
    return buf.narrow(0, 0, need).view(shape);
  }
  torch::Tensor Big(int i, at::IntArrayRef shape) { return Take(big[i], shape); }
  torch::Tensor Small(Slot i, at::IntArrayRef shape) { return Take(slot[i], shape); }
  int64_t bytes() const {
    int64_t n = 0;
    for (const auto& t : big) n += t.defined() ? t.numel() : 0;
    for (const auto& t : slot) n += t.defined() ? t.numel() : 0;
    return 4 * n;
  }
};

// Beyond this the buffers are released after the call (very large inputs).
constexpr int64_t kRetainBytes = int64_t(1) << 30;

Workspace& ThreadWorkspace() {
  thread_local Workspace ws;
  return ws;
}

}  // namespace

struct LightGlue::Net {
  Config config;
  int n_layers = 0;
  bool has_input_proj = false;
  Linear input_proj;
  torch::Tensor wr_t;  // posenc.Wr transposed: (2, head_dim / 2)
  std::vector<Layer> layers;
  std::vector<Assignment> assignment;
  std::vector<Linear> token;                // empty unless depth_confidence > 0
  std::vector<float> confidence_threshold;  // per layer, float32 as the reference's buffer
  float self_scale = 1.0f;                  // head_dim^-0.5
  float cross_scale = 1.0f;                 // (head_dim^-0.5)^0.5, applied to both sides
  float assign_divisor = 1.0f;              // dim^0.25
  float prune_threshold = 0.0f;             // 1 - width_confidence, on the matchability
  float depth_threshold = 0.0f;
  bool early_stop = false;  // depth_confidence > 0
  bool pruning = false;     // width_confidence > 0

  void Load(const StateDict& dict, const LightGlueOptions& options);
  torch::Tensor Project(const Features& f) const;
  Encoding Encode(const torch::Tensor& kpts) const;
  void RunFfn(const Ffn& f, torch::Tensor& x, const torch::Tensor& m, Workspace& ws) const;
  void SelfBlock(const Layer& l, torch::Tensor& x, const Encoding& e, Workspace& ws) const;
  void CrossBlock(const Layer& l, torch::Tensor& x0, torch::Tensor& x1, Workspace& ws) const;
  // The point states of both images after the layers, with their encodings
  // and (when pruning) original indices; returns the index of the last layer
  // run, whose assignment head scores the matches.
  int RunLayers(torch::Tensor& x0, torch::Tensor& x1, Encoding& e0, Encoding& e1,
                torch::Tensor& ind0, torch::Tensor& ind1, Workspace& ws) const;
  void Prune(int layer, float threshold, const torch::Tensor& token, torch::Tensor& x, Encoding& e,
             torch::Tensor& ind) const;
  // (r0, r1) log assignment of layer i, in a buffer of ws.
  torch::Tensor LogAssignment(int i, const torch::Tensor& x0, const torch::Tensor& x1,
                              Workspace& ws) const;
};

ParameterShapes LightGlue::OfficialParameters(const std::string& features, int n_layers) {
  const Config c = lightglue::ConfigFor(features);
  if (n_layers <= 0) n_layers = c.default_layers;
  return lightglue::Parameters(c, n_layers, /*all_assignments=*/true, /*tokens=*/true);
}

LightGlue::LightGlue(const StateDict& weights, const LightGlueOptions& options)
    : options_(options), net_(std::make_unique<Net>()) {
  UseHardwareTorchThreads();
  Net& net = *net_;
  net.config = lightglue::ConfigFor(options_.features);
  const StateDict dict = lightglue::MatcherEntries(weights);
  const int present = lightglue::CountLayers(dict);
  if (options_.n_layers < 0) ThrowError("LightGlue: n_layers must be >= 0");
  net.n_layers = options_.n_layers > 0 ? options_.n_layers : present;
  if (net.n_layers == 0) {
    ThrowError("LightGlue weights: no 'transformers.0.self_attn.Wqkv.weight' entry (no layers)");
  }
  net.early_stop = options_.depth_confidence > 0;
  net.pruning = options_.width_confidence > 0;
  if (net.early_stop) {
    for (int i = 0; i + 1 < net.n_layers; ++i) {
      const std::string key = "token_confidence." + std::to_string(i) + ".token.0.weight";
      if (!dict.count(key)) {
        ThrowError(
            "LightGlue weights: depth_confidence > 0 needs the token confidence heads, but '" +
            key + "' is missing (this checkpoint cannot stop early; use depth_confidence = -1)");
      }
    }
  }
  // Everything this configuration uses, checked at once so that the error lists
  // every missing key: all layers, the last assignment head, and for the
  // adaptive modes the per-layer heads they read.
  internal::CheckParameters(dict, kModel,
                            lightglue::Parameters(net.config, net.n_layers,
                                                  net.early_stop || net.pruning, net.early_stop));
  net.Load(dict, options_);
}

void LightGlue::Net::Load(const StateDict& dict, const LightGlueOptions& options) {
  const Config& c = config;
  const int n = n_layers;
  const int64_t d = c.dim, heads = c.heads, head = d / heads;
  has_input_proj = c.input_dim != d;
  if (has_input_proj) input_proj = lightglue::TakeLinear(dict, "input_proj", c.input_dim, d);
  wr_t = internal::TakeParameter(dict, kModel, "posenc.Wr.weight", {head / 2, 2}, false).t();
  layers = lightglue::TakeLayers(dict, n, d, heads);
  assignment = lightglue::TakeAssignments(dict, n, d, early_stop || pruning);
  if (early_stop) token = lightglue::TakeTokens(dict, n, d);
  for (int i = 0; i < n; ++i) {
    const double t = 0.8 + 0.1 * std::exp(-4.0 * i / n);
    confidence_threshold.push_back(static_cast<float>(std::min(1.0, std::max(0.0, t))));
  }
  // The reference multiplies float32 tensors by Python floats: the factors are
  // computed in double and rounded to float once.
  self_scale = static_cast<float>(std::pow(static_cast<double>(head), -0.5));
  cross_scale = static_cast<float>(std::pow(std::pow(static_cast<double>(head), -0.5), 0.5));
  assign_divisor = static_cast<float>(std::pow(static_cast<double>(d), 0.25));
  prune_threshold = static_cast<float>(1.0 - options.width_confidence);
  depth_threshold = static_cast<float>(options.depth_confidence);
}

LightGlue::~LightGlue() = default;

int LightGlue::num_layers() const { return net_->n_layers; }

Encoding LightGlue::Net::Encode(const torch::Tensor& kpts) const {
  const torch::Tensor projected = at::mm(kpts, wr_t);  // (N, head_dim / 2)
  Encoding e;
  e.cos = projected.cos().repeat_interleave(2, 1);
  // rotate_half(t) * sin: pair (a, b) becomes (-b, a); the sign is carried by
  // the sin factor and the swap by a flip, both exact.
  const torch::Tensor s = projected.sin();
  e.sin = torch::stack({-s, s}, 2).view({kpts.size(0), -1});
  return e;
}

void LightGlue::Net::RunFfn(const Ffn& f, torch::Tensor& x, const torch::Tensor& m,
                            Workspace& ws) const {
  const int64_t n = x.size(0), d = x.size(1);
  torch::Tensor cat = ws.Small(kCat, {n, 2 * d});
  at::cat_out(cat, {x, m}, 1);
  torch::Tensor h = f.l0.Out(ws.Small(kHidden, {n, 2 * d}), cat);
  // LayerNorm (eps 1e-5) as its CPU kernel evaluates it, (x * rstd - mean *
  // rstd) * w + b, written into the free buffer: the ATen out= variant
  // allocates a fresh output and copies.
  const auto [var, mean] = at::var_mean(h, {1}, /*unbiased=*/false, /*keepdim=*/true);
  const torch::Tensor rstd = var.clamp_min(0).add_(1e-5).rsqrt_();
  const torch::Tensor shift = (mean * rstd).neg_();
  at::mul_out(cat, h, rstd).add_(shift).mul_(f.ln_weight).add_(f.ln_bias);
  at::gelu_(cat);
  x.add_(f.l3.Out(ws.Small(kFfnOut, {n, d}), cat));
}

void LightGlue::Net::SelfBlock(const Layer& l, torch::Tensor& x, const Encoding& e,
                               Workspace& ws) const {
  const int64_t n = x.size(0), d = config.dim, heads = config.heads, hd = d / heads;
  const torch::Tensor qkv = l.qkv.Out(ws.Small(kQkv, {n, 3 * d}), x);  // [q | k | v]
  // Rotary encoding of q and k: t * cos + rotate_half(t) * sin, with the pair
  // swap as two strided copies and the sign in the sin factor (both exact).
  const torch::Tensor qk = qkv.narrow(1, 0, 2 * d).view({n, 2 * heads, hd / 2, 2});
  torch::Tensor sw = ws.Small(kSwap, {n, 2 * heads, hd / 2, 2});
  sw.select(3, 0).copy_(qk.select(3, 1));
  sw.select(3, 1).copy_(qk.select(3, 0));
  torch::Tensor rot = ws.Small(kRot, {n, 2 * heads, hd});
  at::mul_out(rot, qk.view({n, 2 * heads, hd}), e.cos.unsqueeze(1));
  sw = sw.view({n, 2 * heads, hd});
  sw.mul_(e.sin.unsqueeze(1));
  rot.add_(sw);
  const torch::Tensor q = rot.narrow(1, 0, heads).transpose(0, 1);      // (H, N, hd)
  const torch::Tensor k = rot.narrow(1, heads, heads).transpose(0, 1);  // (H, N, hd)
  const torch::Tensor v = qkv.narrow(1, 2 * d, d).view({n, heads, hd}).transpose(0, 1);
  torch::Tensor sim = ws.Big(0, {heads, n, n});
  at::bmm_out(sim, q, k.transpose(1, 2));
  sim.mul_(self_scale);
  torch::Tensor attn = ws.Big(1, {heads, n, n});
  at::_softmax_out(attn, sim, 2, false);
  torch::Tensor ctx = ws.Small(kCtx0, {heads, n, hd});
  at::bmm_out(ctx, attn, v);
  torch::Tensor ctx_t = ws.Small(kCtxT0, {n, heads, hd});
  ctx_t.copy_(ctx.transpose(0, 1));
  const torch::Tensor msg = l.self_out.Out(ws.Small(kMsg0, {n, d}), ctx_t.view({n, d}));
  RunFfn(l.self_ffn, x, msg, ws);
}

void LightGlue::Net::CrossBlock(const Layer& l, torch::Tensor& x0, torch::Tensor& x1,
                                Workspace& ws) const {
  const int64_t n0 = x0.size(0), n1 = x1.size(0), d = config.dim, heads = config.heads;
  const int64_t hd = d / heads;
  const torch::Tensor y0 = l.qk_v.Out(ws.Small(kY0, {n0, 2 * d}), x0);  // [qk | v]
  const torch::Tensor y1 = l.qk_v.Out(ws.Small(kY1, {n1, 2 * d}), x1);
  auto heads_first = [&](const torch::Tensor& t) {
    return t.view({t.size(0), heads, hd}).transpose(0, 1);
  };
  torch::Tensor qk0 = y0.narrow(1, 0, d), qk1 = y1.narrow(1, 0, d);
  qk0.mul_(cross_scale);
  qk1.mul_(cross_scale);
  const torch::Tensor q0 = heads_first(qk0), q1 = heads_first(qk1);
  const torch::Tensor v0 = heads_first(y0.narrow(1, d, d)), v1 = heads_first(y1.narrow(1, d, d));
  // Image 0 -> 1: softmax over the rows of the similarity.
  torch::Tensor sim = ws.Big(0, {heads, n0, n1});
  at::bmm_out(sim, q0, q1.transpose(1, 2));
  torch::Tensor attn = ws.Big(1, {heads, n0, n1});
  at::_softmax_out(attn, sim, 2, false);
  torch::Tensor ctx0 = ws.Small(kCtx0, {heads, n0, hd});
  at::bmm_out(ctx0, attn, v1);
  // Image 1 -> 0: the transposed similarity is recomputed (a product is faster
  // than a transposing copy or a softmax over the strided dimension).
  torch::Tensor sim_t = ws.Big(0, {heads, n1, n0});
  at::bmm_out(sim_t, q1, q0.transpose(1, 2));
  torch::Tensor attn_t = ws.Big(1, {heads, n1, n0});
  at::_softmax_out(attn_t, sim_t, 2, false);
  torch::Tensor ctx1 = ws.Small(kCtx1, {heads, n1, hd});
  at::bmm_out(ctx1, attn_t, v0);
  torch::Tensor ct0 = ws.Small(kCtxT0, {n0, heads, hd}), ct1 = ws.Small(kCtxT1, {n1, heads, hd});
  ct0.copy_(ctx0.transpose(0, 1));
  ct1.copy_(ctx1.transpose(0, 1));
  const torch::Tensor m0 = l.cross_out.Out(ws.Small(kMsg0, {n0, d}), ct0.view({n0, d}));
  const torch::Tensor m1 = l.cross_out.Out(ws.Small(kMsg1, {n1, d}), ct1.view({n1, d}));
  RunFfn(l.cross_ffn, x0, m0, ws);
  RunFfn(l.cross_ffn, x1, m1, ws);
}

namespace {

// normalize_keypoints: centred on the image centre, scaled by half the longer
// side. Without a size the reference uses the keypoints' extent + 1.
torch::Tensor NormalizedKeypoints(const Features& f) {
  const int64_t n = static_cast<int64_t>(f.size());
  torch::Tensor k = torch::empty({n, 2}, torch::kFloat32);
  float* p = k.data_ptr<float>();
  for (int64_t i = 0; i < n; ++i) {
    p[2 * i] = static_cast<float>(f.keypoints[i].x());
    p[2 * i + 1] = static_cast<float>(f.keypoints[i].y());
  }
  float w, h;
  if (f.image_width > 0 && f.image_height > 0) {
    w = static_cast<float>(f.image_width);
    h = static_cast<float>(f.image_height);
  } else {
    const torch::Tensor extent = 1 + std::get<0>(k.max(0)) - std::get<0>(k.min(0));
    w = extent[0].item<float>();
    h = extent[1].item<float>();
  }
  const float sx = w / 2, sy = h / 2, scale = std::max(w, h) / 2;
  for (int64_t i = 0; i < n; ++i) {
    p[2 * i] = (p[2 * i] - sx) / scale;
    p[2 * i + 1] = (p[2 * i + 1] - sy) / scale;
  }
  return k;
}

void CheckFeatures(const Features& f, int64_t dim, const char* which) {
  const int n = static_cast<int>(f.size());
  if (n == 0) return;
  if (f.binary || f.descriptors.type() != CV_32F) {
    ThrowError(std::string("LightGlue: descriptors of image ") + which + " must be float (CV_32F)");
  }
  if (f.descriptors.rows != n) {
    ThrowError(std::string("LightGlue: image ") + which + " has " + std::to_string(n) +
               " keypoints but " + std::to_string(f.descriptors.rows) + " descriptor rows");
  }
  if (f.descriptors.cols != dim) {
    ThrowError(std::string("LightGlue: descriptors of image ") + which + " have " +
               std::to_string(f.descriptors.cols) + " dimensions, the weights expect " +
               std::to_string(dim));
  }
}

torch::Tensor DescriptorTensor(const Features& f) {
  const cv::Mat& m = f.descriptors;
  if (m.isContinuous()) {
    // Read only: the first op (input projection or layer 0) makes new tensors.
    return torch::from_blob(const_cast<uchar*>(m.data), {m.rows, m.cols}, torch::kFloat32);
  }
  return torch::from_blob(m.clone().data, {m.rows, m.cols}, torch::kFloat32).clone();
}

// Mutual best matches of the log assignment above the probability threshold,
// with the original point indices (ind0/ind1 when points were pruned).
Matches MutualMatches(const torch::Tensor& scores, const torch::Tensor& ind0,
                      const torch::Tensor& ind1, float filter_threshold) {
  const auto [max0, arg0] = scores.max(1);
  const torch::Tensor arg1 = std::get<1>(scores.max(0));
  const torch::Tensor prob0 = max0.exp().contiguous();
  const int64_t* a0 = arg0.data_ptr<int64_t>();
  const int64_t* a1 = arg1.contiguous().data_ptr<int64_t>();
  const float* p0 = prob0.data_ptr<float>();
  const int64_t* i0 = ind0.defined() ? ind0.data_ptr<int64_t>() : nullptr;
  const int64_t* i1 = ind1.defined() ? ind1.data_ptr<int64_t>() : nullptr;
  Matches out;
  for (int64_t r = 0; r < scores.size(0); ++r) {
    const int64_t c = a0[r];
    if (a1[c] != r || !(p0[r] > filter_threshold)) continue;
    citymatch::Match mt;
    mt.i0 = static_cast<int>(i0 ? i0[r] : r);
    mt.i1 = static_cast<int>(i1 ? i1[c] : c);
    mt.score = p0[r];
    out.push_back(mt);
  }
  return out;
}

}  // namespace

torch::Tensor LightGlue::Net::Project(const Features& f) const {
  const torch::Tensor x = DescriptorTensor(f);
  if (has_input_proj) return input_proj(x);
  return x.clone();  // the blob belongs to the caller
}

int LightGlue::Net::RunLayers(torch::Tensor& x0, torch::Tensor& x1, Encoding& e0, Encoding& e1,
                              torch::Tensor& ind0, torch::Tensor& ind1, Workspace& ws) const {
  const int64_t m = x0.size(0), n = x1.size(0);
  int i = 0;
  for (; i < n_layers; ++i) {
    if (x0.size(0) == 0 || x1.size(0) == 0) break;
    const Layer& l = layers[i];
    SelfBlock(l, x0, e0, ws);
    SelfBlock(l, x1, e1, ws);
    CrossBlock(l, x0, x1, ws);
    if (i == n_layers - 1) continue;
    const float th = confidence_threshold[i];
    torch::Tensor token0, token1;
    if (early_stop) {
      token0 = at::sigmoid(token[i](x0)).view({-1});
      token1 = at::sigmoid(token[i](x1)).view({-1});
      const int64_t unconfident =
          (token0 < th).sum().item<int64_t>() + (token1 < th).sum().item<int64_t>();
      const float ratio = 1.0f - static_cast<float>(unconfident) / static_cast<float>(m + n);
      if (ratio > depth_threshold) break;
    }
    if (pruning) {
      Prune(i, th, token0, x0, e0, ind0);
      Prune(i, th, token1, x1, e1, ind1);
    }
  }
  return i == n_layers ? n_layers - 1 : i;
}

void LightGlue::Net::Prune(int layer, float threshold, const torch::Tensor& token, torch::Tensor& x,
                           Encoding& e, torch::Tensor& ind) const {
  const torch::Tensor score = at::sigmoid(assignment[layer].matchability(x)).view({-1});
  torch::Tensor keep = score > prune_threshold;
  // Points the network is not yet sure about are never pruned.
  if (token.defined()) keep.logical_or_(token <= threshold);
  const torch::Tensor idx = keep.nonzero().view({-1});
  if (idx.size(0) == x.size(0)) return;
  x = x.index_select(0, idx);
  e.cos = e.cos.index_select(0, idx);
  e.sin = e.sin.index_select(0, idx);
  ind = ind.index_select(0, idx);
}

// Without the dustbins (the filter ignores them): log_softmax both ways +
// log-sigmoid matchabilities, summed in the reference's order.
torch::Tensor LightGlue::Net::LogAssignment(int i, const torch::Tensor& x0, const torch::Tensor& x1,
                                            Workspace& ws) const {
  const int64_t r0 = x0.size(0), r1 = x1.size(0);
  const Assignment& a = assignment[i];
  const torch::Tensor md0 = a.final_proj(x0).div_(assign_divisor);
  const torch::Tensor md1 = a.final_proj(x1).div_(assign_divisor);
  torch::Tensor sim = ws.Big(0, {r0, r1});
  at::mm_out(sim, md0, md1.t());
  torch::Tensor scores = ws.Big(1, {r0, r1});
  at::_log_softmax_out(scores, sim, 1, false);
  torch::Tensor cols = ws.Small(kCat, {r0, r1});
  at::_log_softmax_out(cols, sim, 0, false);
  scores.add_(cols);
  at::add_out(sim, at::log_sigmoid(a.matchability(x0)), at::log_sigmoid(a.matchability(x1)).t());
  scores.add_(sim);
  return scores;
}

Matches LightGlue::Match(const Features& f0, const Features& f1) const {
  const Net& net = *net_;
  CheckFeatures(f0, net.config.input_dim, "0");
  CheckFeatures(f1, net.config.input_dim, "1");
  const int64_t m = static_cast<int64_t>(f0.size()), n = static_cast<int64_t>(f1.size());
  if (m == 0 || n == 0) return {};
  c10::InferenceMode inference;

  torch::Tensor x0 = net.Project(f0), x1 = net.Project(f1);
  Encoding e0 = net.Encode(NormalizedKeypoints(f0));
  Encoding e1 = net.Encode(NormalizedKeypoints(f1));
  torch::Tensor ind0, ind1;  // original indices of the points still in play
  if (net.pruning) {
    ind0 = torch::arange(m, torch::kInt64);
    ind1 = torch::arange(n, torch::kInt64);
  }
  Workspace& ws = ThreadWorkspace();
  struct Release {
    Workspace& ws;
    ~Release() {
      if (ws.bytes() > kRetainBytes) ws = Workspace();
    }
  } release{ws};
  const int last = net.RunLayers(x0, x1, e0, e1, ind0, ind1, ws);
  if (x0.size(0) == 0 || x1.size(0) == 0) return {};
  return MutualMatches(net.LogAssignment(last, x0, x1, ws), ind0, ind1, options_.filter_threshold);
}

}  // namespace citymatch
