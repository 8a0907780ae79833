#include "citymatch/matching/lightglue.h"

#include <torch/torch.h>

#include <algorithm>
#include <cctype>
#include <cmath>

#include "citymatch/core/error.h"
#include "citymatch/features/torch_util.h"
#include "citymatch/nn/checkpoint.h"
#include "citymatch/nn/torch_threads.h"

namespace citymatch {

namespace {

const char kModel[] = "LightGlue";

struct Config {
  int64_t input_dim = 256;
  int64_t dim = 256;
  int64_t heads = 4;
  int default_layers = 9;
};

Config ConfigFor(const std::string& features) {
  if (features == "superpoint") return {256, 256, 4, 9};
  if (features == "disk" || features == "aliked") return {128, 256, 4, 9};
  // verlab/accelerated_features modules/lighterglue.py.
  if (features == "xfeat") return {64, 96, 1, 6};
  ThrowError("LightGlue: unsupported features '" + features +
             "' (supported: superpoint, disk, aliked, xfeat)");
}

struct Linear {
  torch::Tensor weight_t;  // (in, out): a transposed view is what addmm wants
  torch::Tensor bias;

  torch::Tensor operator()(const torch::Tensor& x) const { return at::addmm(bias, x, weight_t); }
};

struct Ffn {
  Linear l0, l3;
  torch::Tensor ln_weight, ln_bias;
};

struct Layer {
  Linear qkv;     // rows regrouped to [q | k | v], each head-major
  Linear self_out;
  Ffn self_ffn;
  Linear qk_v;    // to_qk and to_v stacked: [qk | v]
  Linear cross_out;
  Ffn cross_ffn;
};

struct Assignment {
  Linear matchability;
  Linear final_proj;
  bool present = false;
};

// Rotary encoding of one image's points: cos and the signed sin, each (N, head_dim),
// with every frequency repeated for the two members of its pair.
struct Encoding {
  torch::Tensor cos, sin;
};

bool StartsWith(const std::string& s, const std::string& prefix) {
  return s.compare(0, prefix.size(), prefix) == 0;
}

// "self_attn.N.rest" -> "transformers.N.self_attn.rest" (and cross_attn), the
// renaming lightglue.py applies to old checkpoints.
std::string RenameLegacy(const std::string& key) {
  for (const char* block : {"self_attn.", "cross_attn."}) {
    const std::string b = block;
    if (!StartsWith(key, b)) continue;
    size_t end = b.size();
    while (end < key.size() && std::isdigit(static_cast<unsigned char>(key[end]))) ++end;
    if (end == b.size() || end >= key.size() || key[end] != '.') continue;
    const std::string index = key.substr(b.size(), end - b.size());
    return "transformers." + index + "." + b.substr(0, b.size() - 1) + key.substr(end);
  }
  return key;
}

// The matcher's own entries: the prefix in front of "posenc.Wr.weight"
// ("matcher." in glue-factory / verlab bundles, "state_dict.matcher." in a
// Lightning checkpoint) is removed, legacy layer names are mapped.
StateDict MatcherEntries(const StateDict& weights) {
  const std::string anchor = "posenc.Wr.weight";
  std::string prefix;
  bool found = false;
  for (const auto& [key, value] : weights) {
    if (key.size() >= anchor.size() &&
        key.compare(key.size() - anchor.size(), anchor.size(), anchor) == 0) {
      const std::string p = key.substr(0, key.size() - anchor.size());
      if (!p.empty() && p.back() != '.') continue;
      if (!found || p.size() < prefix.size()) prefix = p;
      found = true;
    }
  }
  if (!found) {
    ThrowError("LightGlue weights: no 'posenc.Wr.weight' entry (with or without a "
               "'matcher.' prefix); the state dict has " +
               std::to_string(weights.size()) + " entries, is it a LightGlue checkpoint?");
  }
  StateDict out;
  for (const auto& [key, value] : weights) {
    if (!StartsWith(key, prefix)) continue;
    out[RenameLegacy(key.substr(prefix.size()))] = value;
  }
  return out;
}

int CountLayers(const StateDict& dict) {
  int n = 0;
  while (dict.count("transformers." + std::to_string(n) + ".self_attn.Wqkv.weight")) ++n;
  return n;
}

void AppendLinear(ParameterShapes& s, const std::string& name, int64_t in, int64_t out,
                  bool bias = true) {
  s.push_back({name + ".weight", {out, in}});
  if (bias) s.push_back({name + ".bias", {out}});
}

void AppendFfn(ParameterShapes& s, const std::string& name, int64_t d) {
  AppendLinear(s, name + ".0", 2 * d, 2 * d);
  s.push_back({name + ".1.weight", {2 * d}});
  s.push_back({name + ".1.bias", {2 * d}});
  AppendLinear(s, name + ".3", 2 * d, d);
}

void AppendLayer(ParameterShapes& s, int i, int64_t d) {
  const std::string p = "transformers." + std::to_string(i);
  AppendLinear(s, p + ".self_attn.Wqkv", d, 3 * d);
  AppendLinear(s, p + ".self_attn.out_proj", d, d);
  AppendFfn(s, p + ".self_attn.ffn", d);
  AppendLinear(s, p + ".cross_attn.to_qk", d, d);
  AppendLinear(s, p + ".cross_attn.to_v", d, d);
  AppendLinear(s, p + ".cross_attn.to_out", d, d);
  AppendFfn(s, p + ".cross_attn.ffn", d);
}

void AppendAssignment(ParameterShapes& s, int i, int64_t d) {
  const std::string p = "log_assignment." + std::to_string(i);
  AppendLinear(s, p + ".matchability", d, 1);
  AppendLinear(s, p + ".final_proj", d, d);
}

void AppendToken(ParameterShapes& s, int i, int64_t d) {
  AppendLinear(s, "token_confidence." + std::to_string(i) + ".token.0", d, 1);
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
  std::vector<Linear> token;             // empty unless depth_confidence > 0
  std::vector<float> confidence_threshold;  // per layer, float32 as the reference's buffer
  float self_scale = 1.0f;   // head_dim^-0.5
  float cross_scale = 1.0f;  // (head_dim^-0.5)^0.5, applied to both sides
  float assign_divisor = 1.0f;  // dim^0.25
  float prune_threshold = 0.0f;  // 1 - width_confidence, on the matchability
  float depth_threshold = 0.0f;

  Encoding Encode(const torch::Tensor& kpts) const;
  torch::Tensor RunFfn(const Ffn& f, const torch::Tensor& x, const torch::Tensor& m) const;
  torch::Tensor SelfBlock(const Layer& l, const torch::Tensor& x, const Encoding& e,
                          torch::Tensor& buf_sim, torch::Tensor& buf_attn) const;
  void CrossBlock(const Layer& l, torch::Tensor& x0, torch::Tensor& x1, torch::Tensor& buf_sim,
                  torch::Tensor& buf_a, torch::Tensor& buf_b) const;
};

ParameterShapes LightGlue::OfficialParameters(const std::string& features, int n_layers) {
  const Config c = ConfigFor(features);
  if (n_layers <= 0) n_layers = c.default_layers;
  const int64_t d = c.dim, head = c.dim / c.heads;
  ParameterShapes s;
  if (c.input_dim != c.dim) AppendLinear(s, "input_proj", c.input_dim, d);
  AppendLinear(s, "posenc.Wr", 2, head / 2, /*bias=*/false);
  for (int i = 0; i < n_layers; ++i) AppendLayer(s, i, d);
  for (int i = 0; i < n_layers; ++i) AppendAssignment(s, i, d);
  for (int i = 0; i + 1 < n_layers; ++i) AppendToken(s, i, d);
  return s;
}

namespace {

Linear TakeLinear(const StateDict& dict, const std::string& name, int64_t in, int64_t out) {
  Linear l;
  l.weight_t = internal::TakeParameter(dict, kModel, name + ".weight", {out, in}, false).t();
  l.bias = internal::TakeParameter(dict, kModel, name + ".bias", {out}, false);
  return l;
}

Ffn TakeFfn(const StateDict& dict, const std::string& name, int64_t d) {
  Ffn f;
  f.l0 = TakeLinear(dict, name + ".0", 2 * d, 2 * d);
  f.ln_weight = internal::TakeParameter(dict, kModel, name + ".1.weight", {2 * d}, false);
  f.ln_bias = internal::TakeParameter(dict, kModel, name + ".1.bias", {2 * d}, false);
  f.l3 = TakeLinear(dict, name + ".3", 2 * d, d);
  return f;
}

}  // namespace

LightGlue::LightGlue(const StateDict& weights, const LightGlueOptions& options)
    : options_(options), net_(std::make_unique<Net>()) {
  UseHardwareTorchThreads();
  Net& net = *net_;
  net.config = ConfigFor(options_.features);
  const Config& c = net.config;
  const StateDict dict = MatcherEntries(weights);
  const int present = CountLayers(dict);
  if (options_.n_layers < 0) ThrowError("LightGlue: n_layers must be >= 0");
  net.n_layers = options_.n_layers > 0 ? options_.n_layers : present;
  if (net.n_layers == 0) {
    ThrowError("LightGlue weights: no 'transformers.0.self_attn.Wqkv.weight' entry (no layers)");
  }
  const int n = net.n_layers;
  const bool early_stop = options_.depth_confidence > 0;
  const bool pruning = options_.width_confidence > 0;

  // Everything this configuration uses, checked at once so that the error lists
  // every missing key: all layers, the last assignment head, and for the
  // adaptive modes the per-layer heads they read.
  ParameterShapes needed;
  if (c.input_dim != c.dim) AppendLinear(needed, "input_proj", c.input_dim, c.dim);
  AppendLinear(needed, "posenc.Wr", 2, c.dim / c.heads / 2, false);
  for (int i = 0; i < n; ++i) AppendLayer(needed, i, c.dim);
  for (int i = 0; i < n; ++i) {
    if (i == n - 1 || early_stop || pruning) AppendAssignment(needed, i, c.dim);
  }
  if (early_stop) {
    for (int i = 0; i + 1 < n; ++i) {
      const std::string key = "token_confidence." + std::to_string(i) + ".token.0.weight";
      if (!dict.count(key)) {
        ThrowError("LightGlue weights: depth_confidence > 0 needs the token confidence heads, "
                   "but '" + key + "' is missing (this checkpoint cannot stop early; use "
                   "depth_confidence = -1)");
      }
      AppendToken(needed, i, c.dim);
    }
  }
  internal::CheckParameters(dict, kModel, needed);

  const int64_t d = c.dim, heads = c.heads, head = d / heads;
  net.has_input_proj = c.input_dim != d;
  if (net.has_input_proj) net.input_proj = TakeLinear(dict, "input_proj", c.input_dim, d);
  net.wr_t = internal::TakeParameter(dict, kModel, "posenc.Wr.weight", {head / 2, 2}, false).t();

  // The reference splits Wqkv's output as (heads, head_dim, 3): row
  // h * 3 * head_dim + 3 * j + c is component c of dimension j of head h.
  // Regrouping the rows to c * d + h * head_dim + j makes q, k and v plain
  // column blocks; every output element is the same dot product.
  std::vector<int64_t> perm(3 * d);
  for (int64_t comp = 0; comp < 3; ++comp) {
    for (int64_t h = 0; h < heads; ++h) {
      for (int64_t j = 0; j < head; ++j) perm[comp * d + h * head + j] = h * 3 * head + 3 * j + comp;
    }
  }
  const torch::Tensor perm_t = torch::tensor(perm, torch::kInt64);
  net.layers.resize(n);
  for (int i = 0; i < n; ++i) {
    const std::string p = "transformers." + std::to_string(i);
    Layer& l = net.layers[i];
    const torch::Tensor wqkv =
        internal::TakeParameter(dict, kModel, p + ".self_attn.Wqkv.weight", {3 * d, d}, false);
    const torch::Tensor bqkv =
        internal::TakeParameter(dict, kModel, p + ".self_attn.Wqkv.bias", {3 * d}, false);
    l.qkv.weight_t = wqkv.index_select(0, perm_t).t();
    l.qkv.bias = bqkv.index_select(0, perm_t).contiguous();
    l.self_out = TakeLinear(dict, p + ".self_attn.out_proj", d, d);
    l.self_ffn = TakeFfn(dict, p + ".self_attn.ffn", d);
    const Linear qk = TakeLinear(dict, p + ".cross_attn.to_qk", d, d);
    const Linear v = TakeLinear(dict, p + ".cross_attn.to_v", d, d);
    l.qk_v.weight_t = torch::cat({qk.weight_t, v.weight_t}, 1).t().contiguous().t();
    l.qk_v.bias = torch::cat({qk.bias, v.bias}, 0);
    l.cross_out = TakeLinear(dict, p + ".cross_attn.to_out", d, d);
    l.cross_ffn = TakeFfn(dict, p + ".cross_attn.ffn", d);
  }
  net.assignment.resize(n);
  for (int i = 0; i < n; ++i) {
    const std::string p = "log_assignment." + std::to_string(i);
    if (!dict.count(p + ".final_proj.weight") && i != n - 1 && !early_stop && !pruning) continue;
    Assignment& a = net.assignment[i];
    a.matchability = TakeLinear(dict, p + ".matchability", d, 1);
    a.final_proj = TakeLinear(dict, p + ".final_proj", d, d);
    a.present = true;
  }
  if (early_stop) {
    for (int i = 0; i + 1 < n; ++i) {
      net.token.push_back(
          TakeLinear(dict, "token_confidence." + std::to_string(i) + ".token.0", d, 1));
    }
  }
  for (int i = 0; i < n; ++i) {
    const double t = 0.8 + 0.1 * std::exp(-4.0 * i / n);
    net.confidence_threshold.push_back(static_cast<float>(std::min(1.0, std::max(0.0, t))));
  }
  // The reference multiplies float32 tensors by Python floats: the factors are
  // computed in double and rounded to float once.
  net.self_scale = static_cast<float>(std::pow(static_cast<double>(head), -0.5));
  net.cross_scale = static_cast<float>(std::pow(std::pow(static_cast<double>(head), -0.5), 0.5));
  net.assign_divisor = static_cast<float>(std::pow(static_cast<double>(d), 0.25));
  net.prune_threshold = static_cast<float>(1.0 - options_.width_confidence);
  net.depth_threshold = static_cast<float>(options_.depth_confidence);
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

namespace {

// t (N, G, head_dim) with pairs along the last dimension -> t * cos + rotate_half(t) * sin.
torch::Tensor Rotate(const torch::Tensor& t, const Encoding& e) {
  const int64_t n = t.size(0), g = t.size(1), hd = t.size(2);
  const torch::Tensor swapped = t.view({n, g, hd / 2, 2}).flip(3).view({n, g, hd});
  return t * e.cos.unsqueeze(1) + swapped * e.sin.unsqueeze(1);
}

// An (a, b, c) tensor at the start of a flat buffer that is reused across
// layers (the attention matrices are the big allocations), grown when too small.
torch::Tensor Block(torch::Tensor& buf, int64_t a, int64_t b, int64_t c) {
  const int64_t need = a * b * c;
  if (!buf.defined() || buf.numel() < need) buf = torch::empty({need}, torch::kFloat32);
  return buf.narrow(0, 0, need).view({a, b, c});
}

}  // namespace

torch::Tensor LightGlue::Net::RunFfn(const Ffn& f, const torch::Tensor& x,
                                     const torch::Tensor& m) const {
  torch::Tensor h = f.l0(torch::cat({x, m}, 1));
  h = at::layer_norm(h, {h.size(1)}, f.ln_weight, f.ln_bias, 1e-5);
  h = at::gelu(h);
  return x + f.l3(h);
}

torch::Tensor LightGlue::Net::SelfBlock(const Layer& l, const torch::Tensor& x,
                                        const Encoding& e, torch::Tensor& buf_sim,
                                        torch::Tensor& buf_attn) const {
  const int64_t n = x.size(0), d = config.dim, heads = config.heads, hd = d / heads;
  const torch::Tensor qkv = l.qkv(x);  // (N, 3d): [q | k | v]
  const torch::Tensor qk = Rotate(qkv.narrow(1, 0, 2 * d).view({n, 2 * heads, hd}), e);
  const torch::Tensor q = qk.narrow(1, 0, heads).transpose(0, 1);      // (H, N, hd)
  const torch::Tensor k = qk.narrow(1, heads, heads).transpose(0, 1);  // (H, N, hd)
  const torch::Tensor v = qkv.narrow(1, 2 * d, d).view({n, heads, hd}).transpose(0, 1);
  torch::Tensor sim = Block(buf_sim, heads, n, n);
  at::bmm_out(sim, q, k.transpose(1, 2));
  sim.mul_(self_scale);
  torch::Tensor attn = Block(buf_attn, heads, n, n);
  at::_softmax_out(attn, sim, 2, false);
  const torch::Tensor context = at::bmm(attn, v).transpose(0, 1).reshape({n, d});
  return RunFfn(l.self_ffn, x, l.self_out(context));
}

void LightGlue::Net::CrossBlock(const Layer& l, torch::Tensor& x0, torch::Tensor& x1,
                                torch::Tensor& buf_sim, torch::Tensor& buf_a,
                                torch::Tensor& buf_b) const {
  const int64_t n0 = x0.size(0), n1 = x1.size(0), d = config.dim, heads = config.heads;
  const int64_t hd = d / heads;
  torch::Tensor y0 = l.qk_v(x0), y1 = l.qk_v(x1);  // (N, 2d): [qk | v]
  torch::Tensor qk0 = y0.narrow(1, 0, d), qk1 = y1.narrow(1, 0, d);
  qk0.mul_(cross_scale);
  qk1.mul_(cross_scale);
  auto heads_first = [&](const torch::Tensor& t) {
    return t.view({t.size(0), heads, hd}).transpose(0, 1);
  };
  const torch::Tensor v0 = heads_first(y0.narrow(1, d, d)), v1 = heads_first(y1.narrow(1, d, d));
  torch::Tensor sim = Block(buf_sim, heads, n0, n1);
  at::bmm_out(sim, heads_first(qk0), heads_first(qk1).transpose(1, 2));
  torch::Tensor a01 = Block(buf_a, heads, n0, n1), a10 = Block(buf_b, heads, n0, n1);
  at::_softmax_out(a01, sim, 2, false);
  at::_softmax_out(a10, sim, 1, false);  // column-normalised, read transposed
  const torch::Tensor m0 = at::bmm(a01, v1).transpose(0, 1).reshape({n0, d});
  const torch::Tensor m1 = at::bmm(a10.transpose(1, 2), v0).transpose(0, 1).reshape({n1, d});
  torch::Tensor out0 = RunFfn(l.cross_ffn, x0, l.cross_out(m0));
  torch::Tensor out1 = RunFfn(l.cross_ffn, x1, l.cross_out(m1));
  x0 = std::move(out0);
  x1 = std::move(out1);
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
    ThrowError(std::string("LightGlue: descriptors of image ") + which +
               " must be float (CV_32F)");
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

}  // namespace

Matches LightGlue::Match(const Features& f0, const Features& f1) const {
  const Net& net = *net_;
  CheckFeatures(f0, net.config.input_dim, "0");
  CheckFeatures(f1, net.config.input_dim, "1");
  const int64_t m = static_cast<int64_t>(f0.size()), n = static_cast<int64_t>(f1.size());
  if (m == 0 || n == 0) return {};
  c10::InferenceMode inference;

  torch::Tensor x0 = DescriptorTensor(f0), x1 = DescriptorTensor(f1);
  if (net.has_input_proj) {
    x0 = net.input_proj(x0);
    x1 = net.input_proj(x1);
  } else {
    x0 = x0.clone();  // the blob belongs to the caller
    x1 = x1.clone();
  }
  Encoding e0 = net.Encode(NormalizedKeypoints(f0));
  Encoding e1 = net.Encode(NormalizedKeypoints(f1));

  const bool early_stop = options_.depth_confidence > 0;
  const bool pruning = options_.width_confidence > 0;
  torch::Tensor ind0, ind1;  // original indices of the points still in play
  if (pruning) {
    ind0 = torch::arange(m, torch::kInt64);
    ind1 = torch::arange(n, torch::kInt64);
  }
  torch::Tensor buf_sim, buf_a, buf_b;
  int i = 0;
  for (; i < net.n_layers; ++i) {
    if (x0.size(0) == 0 || x1.size(0) == 0) break;
    const Layer& l = net.layers[i];
    x0 = net.SelfBlock(l, x0, e0, buf_sim, buf_a);
    x1 = net.SelfBlock(l, x1, e1, buf_sim, buf_a);
    net.CrossBlock(l, x0, x1, buf_sim, buf_a, buf_b);
    if (i == net.n_layers - 1) continue;
    const float th = net.confidence_threshold[i];
    torch::Tensor token0, token1;
    if (early_stop) {
      token0 = at::sigmoid(net.token[i](x0)).view({-1});
      token1 = at::sigmoid(net.token[i](x1)).view({-1});
      const int64_t unconfident =
          (token0 < th).sum().item<int64_t>() + (token1 < th).sum().item<int64_t>();
      const float ratio = 1.0f - static_cast<float>(unconfident) / static_cast<float>(m + n);
      if (ratio > net.depth_threshold) break;
    }
    if (pruning) {
      auto prune = [&](torch::Tensor& x, Encoding& e, torch::Tensor& ind,
                       const torch::Tensor& token) {
        const torch::Tensor score = at::sigmoid(net.assignment[i].matchability(x)).view({-1});
        torch::Tensor keep = score > net.prune_threshold;
        // Points the network is not yet sure about are never pruned.
        if (token.defined()) keep.logical_or_(token <= th);
        const torch::Tensor idx = keep.nonzero().view({-1});
        if (idx.size(0) == x.size(0)) return;
        x = x.index_select(0, idx);
        e.cos = e.cos.index_select(0, idx);
        e.sin = e.sin.index_select(0, idx);
        ind = ind.index_select(0, idx);
      };
      prune(x0, e0, ind0, token0);
      prune(x1, e1, ind1, token1);
    }
  }
  if (i == net.n_layers) i = net.n_layers - 1;
  if (x0.size(0) == 0 || x1.size(0) == 0) return {};

  // Log assignment of the last layer run, without the dustbins (the filter
  // ignores them).
  const Assignment& a = net.assignment[i];
  const torch::Tensor md0 = a.final_proj(x0).div_(net.assign_divisor);
  const torch::Tensor md1 = a.final_proj(x1).div_(net.assign_divisor);
  const torch::Tensor sim = at::mm(md0, md1.t());
  const torch::Tensor certainty =
      at::log_sigmoid(a.matchability(x0)) + at::log_sigmoid(a.matchability(x1)).t();
  torch::Tensor scores = at::log_softmax(sim, 1);
  scores.add_(at::log_softmax(sim, 0)).add_(certainty);

  const auto [max0, arg0] = scores.max(1);
  const torch::Tensor arg1 = std::get<1>(scores.max(0));
  const torch::Tensor prob0 = max0.exp().contiguous();
  const int64_t* a0 = arg0.data_ptr<int64_t>();
  const int64_t* a1 = arg1.contiguous().data_ptr<int64_t>();
  const float* p0 = prob0.data_ptr<float>();
  const int64_t* i0 = pruning ? ind0.data_ptr<int64_t>() : nullptr;
  const int64_t* i1 = pruning ? ind1.data_ptr<int64_t>() : nullptr;
  Matches out;
  for (int64_t r = 0; r < x0.size(0); ++r) {
    const int64_t c = a0[r];
    if (a1[c] != r || !(p0[r] > options_.filter_threshold)) continue;
    citymatch::Match mt;
    mt.i0 = static_cast<int>(i0 ? i0[r] : r);
    mt.i1 = static_cast<int>(i1 ? i1[c] : c);
    mt.score = p0[r];
    out.push_back(mt);
  }
  return out;
}

}  // namespace citymatch
