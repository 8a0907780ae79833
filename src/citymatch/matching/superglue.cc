#include "citymatch/matching/superglue.h"

#include <ATen/Parallel.h>
#include <torch/torch.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "citymatch/core/error.h"
#include "citymatch/nn/checkpoint.h"
#include "citymatch/nn/torch_threads.h"
#include "citymatch/nn/torch_util.h"

namespace citymatch {

namespace {

constexpr int kHeads = 4;  // hard-wired in the reference's AttentionalGNN
constexpr double kBatchNormEps = 1e-5;

struct Linear {  // a Conv1d with kernel size 1, as (out, in) and (out)
  torch::Tensor weight, bias;
};

struct BatchNorm {
  torch::Tensor weight, bias, mean, var;
};

struct GnnLayer {
  bool cross = false;
  Linear qkv;    // q, k, v projections stacked, rows head-major, q pre-scaled
  Linear merge;  // input columns head-major
  Linear mlp0, mlp1;
  BatchNorm bn;
};

struct Architecture {
  int64_t dim = 256;
  std::vector<int64_t> encoder = {32, 64, 128, 256};
  int64_t layers = 18;
};

// State_dict order of the reference module: a module's own parameters
// (bin_score) first, then its children in definition order.
ParameterShapes ParametersOf(const Architecture& a) {
  ParameterShapes s;
  s.push_back({"bin_score", {}});
  auto conv = [&](const std::string& n, int64_t in, int64_t out) {
    s.push_back({n + ".weight", {out, in, 1}});
    s.push_back({n + ".bias", {out}});
  };
  auto bn = [&](const std::string& n, int64_t c) {
    for (const char* p : {".weight", ".bias", ".running_mean", ".running_var"}) {
      s.push_back({n + p, {c}});
    }
  };
  std::vector<int64_t> ch = {3};
  ch.insert(ch.end(), a.encoder.begin(), a.encoder.end());
  ch.push_back(a.dim);
  for (size_t i = 1; i < ch.size(); ++i) {
    conv("kenc.encoder." + std::to_string(3 * (i - 1)), ch[i - 1], ch[i]);
    if (i + 1 < ch.size()) bn("kenc.encoder." + std::to_string(3 * (i - 1) + 1), ch[i]);
  }
  for (int64_t l = 0; l < a.layers; ++l) {
    const std::string p = "gnn.layers." + std::to_string(l) + ".";
    conv(p + "attn.merge", a.dim, a.dim);
    for (int k = 0; k < 3; ++k) conv(p + "attn.proj." + std::to_string(k), a.dim, a.dim);
    conv(p + "mlp.0", 2 * a.dim, 2 * a.dim);
    bn(p + "mlp.1", 2 * a.dim);
    conv(p + "mlp.3", 2 * a.dim, a.dim);
  }
  conv("final_proj", a.dim, a.dim);
  return s;
}

// Reads the widths and depth from the weights; falls back to the official
// values where keys are missing, so that the later check names them.
Architecture InferArchitecture(const StateDict& w) {
  Architecture a;
  auto it = w.find("final_proj.weight");
  if (it != w.end() && it->second.dim() == 3) a.dim = it->second.size(0);
  std::vector<int64_t> enc;
  for (int i = 0;; ++i) {
    auto e = w.find("kenc.encoder." + std::to_string(3 * i) + ".weight");
    if (e == w.end() || e->second.dim() != 3) break;
    enc.push_back(e->second.size(0));
  }
  if (enc.size() >= 2) a.encoder.assign(enc.begin(), enc.end() - 1);
  int64_t layers = 0;
  while (w.count("gnn.layers." + std::to_string(layers) + ".attn.merge.weight")) ++layers;
  if (layers > 0) a.layers = layers;
  return a;
}

torch::Tensor Take(const StateDict& w, const std::string& name, const ParameterShapes& shapes) {
  for (const auto& [n, shape] : shapes) {
    if (n == name) return internal::TakeParameter(w, "SuperGlue", name, shape, false);
  }
  ThrowError("SuperGlue: internal error, no parameter " + name);
}

Linear TakeLinear(const StateDict& w, const std::string& n, const ParameterShapes& shapes) {
  Linear l;
  l.weight = Take(w, n + ".weight", shapes).squeeze(2).contiguous();
  l.bias = Take(w, n + ".bias", shapes);
  return l;
}

BatchNorm TakeBatchNorm(const StateDict& w, const std::string& n, const ParameterShapes& shapes) {
  return {Take(w, n + ".weight", shapes), Take(w, n + ".bias", shapes),
          Take(w, n + ".running_mean", shapes), Take(w, n + ".running_var", shapes)};
}

// x: (C, N) channels-first, as the reference's Conv1d sees one batch item.
torch::Tensor Apply(const Linear& l, const torch::Tensor& x) {
  return torch::addmm(l.bias.unsqueeze(1), l.weight, x);
}

torch::Tensor ApplyBatchNormRelu(const BatchNorm& bn, const torch::Tensor& x) {
  torch::Tensor y = torch::batch_norm(x.unsqueeze(0), bn.weight, bn.bias, bn.mean, bn.var,
                                      /*training=*/false, 0.1, kBatchNormEps,
                                      /*cudnn_enabled=*/false);
  return y.squeeze(0).relu_();
}

// exp for the Sinkhorn loops, written so the compiler vectorises it (the
// C library's expf is a call per element): Cephes' range reduction and
// polynomial, within ~2 ulp of expf for the arguments here (<= 0).
inline float VecExp(float x) {
  x = std::max(x, -87.0f);
  x = std::min(x, 88.0f);
  const float t = x * 1.44269504088896341f;
  const float fx = static_cast<float>(static_cast<int>(t + (t >= 0.0f ? 0.5f : -0.5f)));
  float r = x - fx * 0.693359375f;
  r = r + fx * 2.12194440e-4f;
  float p = 1.9875691500e-4f;
  p = p * r + 1.3981999507e-3f;
  p = p * r + 8.3334519073e-3f;
  p = p * r + 4.1665795894e-2f;
  p = p * r + 1.6666665459e-1f;
  p = p * r + 5.0000001201e-1f;
  p = p * (r * r) + r + 1.0f;
  const int32_t bits = (static_cast<int32_t>(fx) + 127) << 23;
  float scale;
  std::memcpy(&scale, &bits, sizeof(scale));
  return p * scale;
}

// u_i = log_mu_i - logsumexp_j(Z_ij + v_j), rows [r0, r1).
__attribute__((target_clones("avx2", "default"))) void SinkhornRows(const float* z, int64_t cols,
                                                                    const float* v,
                                                                    const float* log_mu, float* u,
                                                                    int64_t r0, int64_t r1) {
  for (int64_t i = r0; i < r1; ++i) {
    const float* row = z + i * cols;
    float mx = -std::numeric_limits<float>::infinity();
    for (int64_t j = 0; j < cols; ++j) {
      const float t = row[j] + v[j];
      mx = t > mx ? t : mx;
    }
    if (std::isinf(mx)) mx = 0.0f;
    float sum = 0.0f;
    for (int64_t j = 0; j < cols; ++j) sum += VecExp((row[j] + v[j]) - mx);
    u[i] = log_mu[i] - (std::log(sum) + mx);
  }
}

// v_j = log_nu_j - logsumexp_i(Z_ij + u_i), columns [c0, c1); mx and sum
// are scratch of c1 - c0 floats.
__attribute__((target_clones("avx2", "default"))) void SinkhornCols(const float* z, int64_t rows,
                                                                    int64_t cols, const float* u,
                                                                    const float* log_nu, float* v,
                                                                    int64_t c0, int64_t c1,
                                                                    float* mx, float* sum) {
  const int64_t w = c1 - c0;
  for (int64_t j = 0; j < w; ++j) {
    mx[j] = -std::numeric_limits<float>::infinity();
    sum[j] = 0.0f;
  }
  for (int64_t i = 0; i < rows; ++i) {
    const float* row = z + i * cols + c0;
    const float ui = u[i];
    for (int64_t j = 0; j < w; ++j) {
      const float t = row[j] + ui;
      mx[j] = t > mx[j] ? t : mx[j];
    }
  }
  for (int64_t j = 0; j < w; ++j) {
    if (std::isinf(mx[j])) mx[j] = 0.0f;
  }
  for (int64_t i = 0; i < rows; ++i) {
    const float* row = z + i * cols + c0;
    const float ui = u[i];
    for (int64_t j = 0; j < w; ++j) sum[j] += VecExp((row[j] + ui) - mx[j]);
  }
  for (int64_t j = 0; j < w; ++j) v[c0 + j] = log_nu[c0 + j] - (std::log(sum[j]) + mx[j]);
}

}  // namespace

struct SuperGlue::Net {
  Architecture arch;
  std::vector<Linear> encoder;
  std::vector<BatchNorm> encoder_bn;
  std::vector<GnnLayer> layers;
  Linear final_proj;
  float bin_score = 1.0f;

  // (2d, n0 + n1): rows [0, d) the descriptors plus their keypoint encoding,
  // rows [d, 2d) room for the merged message.
  torch::Tensor InitialState(const Features& f0, const Features& f1, float keypoint_offset) const;
  void RunGnn(const torch::Tensor& stacked, int64_t n0, int64_t n1) const;
  // The (n0, n1) scores of the final projections.
  torch::Tensor Scores(const torch::Tensor& desc, int64_t n0, int64_t n1) const;
};

ParameterShapes SuperGlue::OfficialParameters() { return ParametersOf(Architecture()); }

SuperGlue::SuperGlue(const StateDict& weights_in, const SuperGlueOptions& options)
    : options_(options), net_(std::make_unique<Net>()) {
  UseHardwareTorchThreads();
  if (options_.sinkhorn_iterations < 0) ThrowError("SuperGlue: sinkhorn_iterations must be >= 0");
  StateDict weights = SubDict(weights_in, "matcher.");
  if (weights.empty()) weights = weights_in;
  Net& net = *net_;
  net.arch = InferArchitecture(weights);
  const Architecture& a = net.arch;
  if (a.dim % kHeads != 0) {
    ThrowError("SuperGlue weights: descriptor width " + std::to_string(a.dim) +
               " (final_proj.weight) is not a multiple of " + std::to_string(kHeads) + " heads");
  }
  const ParameterShapes shapes = ParametersOf(a);
  internal::CheckParameters(weights, "SuperGlue", shapes);

  net.bin_score = Take(weights, "bin_score", shapes).item<float>();
  for (size_t i = 0; i <= a.encoder.size(); ++i) {
    const std::string n = "kenc.encoder." + std::to_string(3 * i);
    net.encoder.push_back(TakeLinear(weights, n, shapes));
    if (i < a.encoder.size()) {
      net.encoder_bn.push_back(
          TakeBatchNorm(weights, "kenc.encoder." + std::to_string(3 * i + 1), shapes));
    }
  }
  // Head h of the reference owns channels d * heads + h (view(b, dim, h, n));
  // reordering to h * dim_head + d makes each head a contiguous block.
  const int64_t dh = a.dim / kHeads;
  torch::Tensor perm = torch::empty({a.dim}, torch::kLong);
  for (int64_t r = 0; r < a.dim; ++r) perm[r] = (r % dh) * kHeads + r / dh;
  // 1/sqrt(dim_head) folded into the query projection; exact when it is a
  // power of two (dim_head 64 -> 1/8), as for the official files.
  const float q_scale = static_cast<float>(1.0 / std::sqrt(static_cast<double>(dh)));
  for (int64_t l = 0; l < a.layers; ++l) {
    const std::string p = "gnn.layers." + std::to_string(l) + ".";
    GnnLayer g;
    g.cross = (l % 2) == 1;  // ["self", "cross"] * 9
    Linear proj[3];
    for (int k = 0; k < 3; ++k) {
      proj[k] = TakeLinear(weights, p + "attn.proj." + std::to_string(k), shapes);
      proj[k].weight = proj[k].weight.index_select(0, perm);
      proj[k].bias = proj[k].bias.index_select(0, perm);
    }
    proj[0].weight.mul_(q_scale);
    proj[0].bias.mul_(q_scale);
    g.qkv.weight = torch::cat({proj[0].weight, proj[1].weight, proj[2].weight}, 0).contiguous();
    g.qkv.bias = torch::cat({proj[0].bias, proj[1].bias, proj[2].bias}, 0).contiguous();
    g.merge = TakeLinear(weights, p + "attn.merge", shapes);
    g.merge.weight = g.merge.weight.index_select(1, perm).contiguous();
    g.mlp0 = TakeLinear(weights, p + "mlp.0", shapes);
    g.bn = TakeBatchNorm(weights, p + "mlp.1", shapes);
    g.mlp1 = TakeLinear(weights, p + "mlp.3", shapes);
    net.layers.push_back(std::move(g));
  }
  net.final_proj = TakeLinear(weights, "final_proj", shapes);
}

SuperGlue::~SuperGlue() = default;

int SuperGlue::descriptor_dim() const { return static_cast<int>(net_->arch.dim); }

namespace {

void CheckFeatures(const Features& f, int64_t dim, const char* which) {
  const std::string w = std::string("SuperGlue: features ") + which + ": ";
  const int64_t n = static_cast<int64_t>(f.size());
  if (static_cast<int64_t>(f.scores.size()) != n) {
    ThrowError(w + std::to_string(f.scores.size()) + " scores for " + std::to_string(n) +
               " keypoints (SuperGlue needs one detection score per keypoint)");
  }
  if (n == 0) return;
  if (f.binary || f.descriptors.type() != CV_32F || f.descriptors.cols != dim ||
      f.descriptors.rows != n) {
    ThrowError(w + "descriptors must be " + std::to_string(n) + " x " + std::to_string(dim) +
               " CV_32F rows, got " + std::to_string(f.descriptors.rows) + " x " +
               std::to_string(f.descriptors.cols) + (f.binary ? " binary" : "") + " of type " +
               std::to_string(f.descriptors.type()));
  }
  if (f.image_width <= 0 || f.image_height <= 0) {
    ThrowError(w + "image size " + std::to_string(f.image_width) + " x " +
               std::to_string(f.image_height) + " is not positive");
  }
}

// (3, N) rows x, y normalised as the reference, and the scores.
void EncoderInput(const Features& f, float offset, float* x, float* y, float* s) {
  const float w = static_cast<float>(f.image_width), h = static_cast<float>(f.image_height);
  const float cx = w / 2, cy = h / 2;
  const float scaling = std::max(w, h) * 0.7f;
  for (size_t i = 0; i < f.size(); ++i) {
    x[i] = (static_cast<float>(f.keypoints[i].x()) + offset - cx) / scaling;
    y[i] = (static_cast<float>(f.keypoints[i].y()) + offset - cy) / scaling;
    s[i] = f.scores[i];
  }
}

}  // namespace

torch::Tensor SuperGlue::Net::InitialState(const Features& f0, const Features& f1,
                                           float keypoint_offset) const {
  const int64_t d = arch.dim;
  const int64_t n0 = static_cast<int64_t>(f0.size()), n1 = static_cast<int64_t>(f1.size());
  const int64_t nt = n0 + n1;
  // Both images side by side as columns: every weight is shared, so each
  // projection is one GEMM over n0 + n1 points.
  torch::Tensor enc_in = torch::empty({3, nt}, torch::kFloat32);
  {
    float* p = enc_in.data_ptr<float>();
    EncoderInput(f0, keypoint_offset, p, p + nt, p + 2 * nt);
    EncoderInput(f1, keypoint_offset, p + n0, p + nt + n0, p + 2 * nt + n0);
  }
  torch::Tensor x = enc_in;
  for (size_t i = 0; i < encoder.size(); ++i) {
    x = Apply(encoder[i], x);
    if (i < encoder_bn.size()) x = ApplyBatchNormRelu(encoder_bn[i], x);
  }
  // desc and the merged message share one (2d, nt) buffer, the input of the
  // layer MLP, so the reference's cat([x, message]) costs no copy.
  torch::Tensor stacked = torch::empty({2 * d, nt}, torch::kFloat32);
  torch::Tensor desc = stacked.narrow(0, 0, d);
  auto put = [&](const Features& f, int64_t off, int64_t n) {
    const cv::Mat m = f.descriptors.isContinuous() ? f.descriptors : f.descriptors.clone();
    torch::Tensor t = torch::from_blob(const_cast<uchar*>(m.data), {n, d}, torch::kFloat32);
    desc.narrow(1, off, n).copy_(t.t());
  };
  put(f0, 0, n0);
  put(f1, n0, n1);
  desc.add_(x);
  return stacked;
}

void SuperGlue::Net::RunGnn(const torch::Tensor& stacked, int64_t n0, int64_t n1) const {
  const int64_t d = arch.dim, dh = d / kHeads, nt = n0 + n1;
  torch::Tensor desc = stacked.narrow(0, 0, d);
  torch::Tensor merged = stacked.narrow(0, d, d);
  const int64_t off[2] = {0, n0}, cnt[2] = {n0, n1};
  const int64_t nmax = std::max(n0, n1);
  // All large buffers are allocated once per call (at 2048 points the
  // attention matrices are 64 MB; fresh ones per layer cost more in page
  // faults than the softmax itself).
  torch::Tensor message = torch::empty({d, nt}, torch::kFloat32);
  torch::Tensor qkv = torch::empty({3 * d, nt}, torch::kFloat32);
  torch::Tensor sim_buf = torch::empty({kHeads * nmax * nmax}, torch::kFloat32);
  torch::Tensor prob_buf = torch::empty({kHeads * nmax * nmax}, torch::kFloat32);
  for (const GnnLayer& g : layers) {
    torch::addmm_out(qkv, g.qkv.bias.unsqueeze(1), g.qkv.weight, desc);
    for (int i = 0; i < 2; ++i) {
      const int src = g.cross ? 1 - i : i;
      const int64_t n = cnt[i], m = cnt[src];
      const torch::Tensor q = qkv.narrow(0, 0, d).narrow(1, off[i], n).view({kHeads, dh, n});
      const torch::Tensor k = qkv.narrow(0, d, d).narrow(1, off[src], m).view({kHeads, dh, m});
      const torch::Tensor v = qkv.narrow(0, 2 * d, d).narrow(1, off[src], m).view({kHeads, dh, m});
      torch::Tensor sim = sim_buf.narrow(0, 0, kHeads * n * m).view({kHeads, n, m});
      torch::Tensor prob = prob_buf.narrow(0, 0, kHeads * n * m).view({kHeads, n, m});
      torch::bmm_out(sim, q.transpose(1, 2), k);
      at::_softmax_out(prob, sim, -1, false);
      message.narrow(1, off[i], n).view({kHeads, dh, n}).copy_(torch::bmm(v, prob.transpose(1, 2)));
    }
    torch::addmm_out(merged, g.merge.bias.unsqueeze(1), g.merge.weight, message);
    torch::Tensor hidden = ApplyBatchNormRelu(g.bn, Apply(g.mlp0, stacked));
    desc.add_(Apply(g.mlp1, hidden));
  }
}

torch::Tensor SuperGlue::Net::Scores(const torch::Tensor& desc, int64_t n0, int64_t n1) const {
  const int64_t d = arch.dim;
  const torch::Tensor mdesc = Apply(final_proj, desc);
  return torch::mm(mdesc.narrow(1, 0, n0).t(), mdesc.narrow(1, n0, n1)).div_(std::sqrt(double(d)));
}

namespace {

// The log-space Sinkhorn solution: couplings z with a dustbin row and
// column, potentials u (rows) and v (columns), and the normalisation.
struct Transport {
  torch::Tensor z;
  std::vector<float> u, v;
  float norm = 0.0f;
};

Transport Sinkhorn(const torch::Tensor& scores, float bin_score, int iterations) {
  const int64_t n0 = scores.size(0), n1 = scores.size(1);
  const int64_t rows = n0 + 1, cols = n1 + 1;
  Transport t;
  t.z = torch::empty({rows, cols}, torch::kFloat32);
  t.z.narrow(0, 0, n0).narrow(1, 0, n1).copy_(scores);
  t.z.narrow(0, 0, n0).narrow(1, n1, 1).fill_(bin_score);
  t.z.narrow(0, n0, 1).fill_(bin_score);
  const float* z = t.z.data_ptr<float>();
  const float fm = static_cast<float>(n0), fn = static_cast<float>(n1);
  t.norm = -std::log(fm + fn);
  std::vector<float> log_mu(rows, t.norm), log_nu(cols, t.norm);
  log_mu[n0] = std::log(fn) + t.norm;
  log_nu[n1] = std::log(fm) + t.norm;
  t.u.assign(rows, 0.0f);
  t.v.assign(cols, 0.0f);
  float* u = t.u.data();
  float* v = t.v.data();
  constexpr int64_t kColBlock = 256;
  const int64_t col_blocks = (cols + kColBlock - 1) / kColBlock;
  for (int it = 0; it < iterations; ++it) {
    at::parallel_for(0, rows, 16, [&](int64_t r0, int64_t r1) {
      SinkhornRows(z, cols, v, log_mu.data(), u, r0, r1);
    });
    at::parallel_for(0, col_blocks, 1, [&](int64_t b0, int64_t b1) {
      float mx[kColBlock], sum[kColBlock];
      for (int64_t b = b0; b < b1; ++b) {
        const int64_t c0 = b * kColBlock, c1 = std::min(cols, c0 + kColBlock);
        SinkhornCols(z, rows, cols, u, log_nu.data(), v, c0, c1, mx, sum);
      }
    });
  }
  return t;
}

// Z + u + v - norm over the real rows/columns: row and column maxima
// (first index on ties, as torch.max), then the mutual check and threshold.
void MutualMatches(const Transport& t, float match_threshold, SuperGlueOutput* out) {
  const int64_t n0 = t.z.size(0) - 1, n1 = t.z.size(1) - 1, cols = n1 + 1;
  const float* z = t.z.data_ptr<float>();
  const std::vector<float>& u = t.u;
  const std::vector<float>& v = t.v;
  const float norm = t.norm;
  std::vector<float> max0(n0, -std::numeric_limits<float>::infinity());
  std::vector<int> idx0(n0, 0), idx1(n1, 0);
  std::vector<float> max1(n1, -std::numeric_limits<float>::infinity());
  for (int64_t i = 0; i < n0; ++i) {
    const float* row = z + i * cols;
    float best = -std::numeric_limits<float>::infinity();
    int arg = 0;
    for (int64_t j = 0; j < n1; ++j) {
      const float val = ((row[j] + u[i]) + v[j]) - norm;
      if (val > best) {
        best = val;
        arg = static_cast<int>(j);
      }
      if (val > max1[j]) {
        max1[j] = val;
        idx1[j] = static_cast<int>(i);
      }
    }
    max0[i] = best;
    idx0[i] = arg;
  }
  std::vector<char> valid0(n0, 0);
  for (int64_t i = 0; i < n0; ++i) {
    if (idx1[idx0[i]] != i) continue;  // not mutual
    out->scores0[i] = std::exp(max0[i]);
    valid0[i] = out->scores0[i] > match_threshold;
    if (valid0[i]) out->matches0[i] = idx0[i];
  }
  for (int64_t j = 0; j < n1; ++j) {
    if (idx0[idx1[j]] != j) continue;
    out->scores1[j] = out->scores0[idx1[j]];
    if (valid0[idx1[j]]) out->matches1[j] = idx1[j];
  }
}

}  // namespace

SuperGlueOutput SuperGlue::Forward(const Features& f0, const Features& f1) const {
  const Net& net = *net_;
  const int64_t d = net.arch.dim;
  CheckFeatures(f0, d, "0");
  CheckFeatures(f1, d, "1");
  const int64_t n0 = static_cast<int64_t>(f0.size()), n1 = static_cast<int64_t>(f1.size());
  SuperGlueOutput out;
  out.matches0.assign(n0, -1);
  out.matches1.assign(n1, -1);
  out.scores0.assign(n0, 0.0f);
  out.scores1.assign(n1, 0.0f);
  if (n0 == 0 || n1 == 0) return out;

  torch::NoGradGuard no_grad;
  const torch::Tensor stacked = net.InitialState(f0, f1, options_.keypoint_offset);
  net.RunGnn(stacked, n0, n1);
  const torch::Tensor scores = net.Scores(stacked.narrow(0, 0, d), n0, n1);
  const Transport t = Sinkhorn(scores, net.bin_score, options_.sinkhorn_iterations);
  MutualMatches(t, options_.match_threshold, &out);
  return out;
}

Matches SuperGlue::Match(const Features& f0, const Features& f1) const {
  const SuperGlueOutput o = Forward(f0, f1);
  Matches m;
  for (size_t i = 0; i < o.matches0.size(); ++i) {
    if (o.matches0[i] >= 0) m.push_back({static_cast<int>(i), o.matches0[i], o.scores0[i]});
  }
  return m;
}

}  // namespace citymatch
