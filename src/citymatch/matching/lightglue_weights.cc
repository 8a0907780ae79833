#include "citymatch/matching/lightglue_weights.h"

#include <cctype>

#include "citymatch/core/error.h"
#include "citymatch/nn/torch_util.h"

namespace citymatch {
namespace lightglue {
namespace {

const char kModel[] = "LightGlue";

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

Ffn TakeFfn(const StateDict& dict, const std::string& name, int64_t d) {
  Ffn f;
  f.l0 = TakeLinear(dict, name + ".0", 2 * d, 2 * d);
  f.ln_weight = internal::TakeParameter(dict, kModel, name + ".1.weight", {2 * d}, false);
  f.ln_bias = internal::TakeParameter(dict, kModel, name + ".1.bias", {2 * d}, false);
  f.l3 = TakeLinear(dict, name + ".3", 2 * d, d);
  return f;
}

}  // namespace

Config ConfigFor(const std::string& features) {
  if (features == "superpoint") return {256, 256, 4, 9};
  if (features == "disk" || features == "aliked") return {128, 256, 4, 9};
  // verlab/accelerated_features modules/lighterglue.py.
  if (features == "xfeat") return {64, 96, 1, 6};
  ThrowError("LightGlue: unsupported features '" + features +
             "' (supported: superpoint, disk, aliked, xfeat)");
}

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
    ThrowError(
        "LightGlue weights: no 'posenc.Wr.weight' entry (with or without a "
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

ParameterShapes Parameters(const Config& c, int n, bool all_assignments, bool tokens) {
  const int64_t d = c.dim, head = c.dim / c.heads;
  ParameterShapes s;
  if (c.input_dim != c.dim) AppendLinear(s, "input_proj", c.input_dim, d);
  AppendLinear(s, "posenc.Wr", 2, head / 2, /*bias=*/false);
  for (int i = 0; i < n; ++i) AppendLayer(s, i, d);
  for (int i = 0; i < n; ++i) {
    if (i == n - 1 || all_assignments) AppendAssignment(s, i, d);
  }
  if (tokens) {
    for (int i = 0; i + 1 < n; ++i) AppendToken(s, i, d);
  }
  return s;
}

Linear TakeLinear(const StateDict& dict, const std::string& name, int64_t in, int64_t out) {
  Linear l;
  l.weight_t = internal::TakeParameter(dict, kModel, name + ".weight", {out, in}, false).t();
  l.bias = internal::TakeParameter(dict, kModel, name + ".bias", {out}, false);
  return l;
}

std::vector<Layer> TakeLayers(const StateDict& dict, int n, int64_t d, int64_t heads) {
  const int64_t head = d / heads;
  // The reference splits Wqkv's output as (heads, head_dim, 3): row
  // h * 3 * head_dim + 3 * j + c is component c of dimension j of head h.
  // Regrouping the rows to c * d + h * head_dim + j makes q, k and v plain
  // column blocks; every output element is the same dot product.
  std::vector<int64_t> perm(3 * d);
  for (int64_t comp = 0; comp < 3; ++comp) {
    for (int64_t h = 0; h < heads; ++h) {
      for (int64_t j = 0; j < head; ++j)
        perm[comp * d + h * head + j] = h * 3 * head + 3 * j + comp;
    }
  }
  const torch::Tensor perm_t = torch::tensor(perm, torch::kInt64);
  std::vector<Layer> layers(n);
  for (int i = 0; i < n; ++i) {
    const std::string p = "transformers." + std::to_string(i);
    Layer& l = layers[i];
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
  return layers;
}

std::vector<Assignment> TakeAssignments(const StateDict& dict, int n, int64_t d, bool all) {
  std::vector<Assignment> assignment(n);
  for (int i = 0; i < n; ++i) {
    const std::string p = "log_assignment." + std::to_string(i);
    if (!dict.count(p + ".final_proj.weight") && i != n - 1 && !all) continue;
    Assignment& a = assignment[i];
    a.matchability = TakeLinear(dict, p + ".matchability", d, 1);
    a.final_proj = TakeLinear(dict, p + ".final_proj", d, d);
    a.present = true;
  }
  return assignment;
}

std::vector<Linear> TakeTokens(const StateDict& dict, int n, int64_t d) {
  std::vector<Linear> token;
  for (int i = 0; i + 1 < n; ++i) {
    token.push_back(TakeLinear(dict, "token_confidence." + std::to_string(i) + ".token.0", d, 1));
  }
  return token;
}

}  // namespace lightglue
}  // namespace citymatch
