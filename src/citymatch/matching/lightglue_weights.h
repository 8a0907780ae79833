#pragma once

// LightGlue's configurations, parameter tables and layers as read from a
// state dict; internal to lightglue.cc. Include only from .cc files: it pulls
// in <torch/torch.h>.

#include <torch/torch.h>

#include <cstdint>
#include <string>
#include <vector>

#include "citymatch/nn/torch_fwd.h"

namespace citymatch {
namespace lightglue {

struct Config {
  int64_t input_dim = 256;
  int64_t dim = 256;
  int64_t heads = 4;
  int default_layers = 9;
};

// Error for an unsupported feature type.
Config ConfigFor(const std::string& features);

struct Linear {
  torch::Tensor weight_t;  // (in, out): a transposed view is what addmm wants
  torch::Tensor bias;

  torch::Tensor operator()(const torch::Tensor& x) const { return at::addmm(bias, x, weight_t); }
  torch::Tensor Out(torch::Tensor out, const torch::Tensor& x) const {
    return at::addmm_out(out, bias, x, weight_t);
  }
};

struct Ffn {
  Linear l0, l3;
  torch::Tensor ln_weight, ln_bias;
};

struct Layer {
  Linear qkv;  // rows regrouped to [q | k | v], each head-major
  Linear self_out;
  Ffn self_ffn;
  Linear qk_v;  // to_qk and to_v stacked: [qk | v]
  Linear cross_out;
  Ffn cross_ffn;
};

struct Assignment {
  Linear matchability;
  Linear final_proj;
  bool present = false;
};

// The matcher's own entries: the prefix in front of "posenc.Wr.weight"
// ("matcher." in glue-factory / verlab bundles, "state_dict.matcher." in a
// Lightning checkpoint) is removed, legacy layer names are mapped.
StateDict MatcherEntries(const StateDict& weights);

// How many transformers.N layers `dict` holds.
int CountLayers(const StateDict& dict);

// The parameters of n layers in the official module order: the input
// projection (when input_dim != dim), the positional encoding and the layers,
// then every assignment head (all_assignments) or only the last one, then
// with `tokens` the n - 1 token confidence heads.
ParameterShapes Parameters(const Config& c, int n, bool all_assignments, bool tokens);

Linear TakeLinear(const StateDict& dict, const std::string& name, int64_t in, int64_t out);
std::vector<Layer> TakeLayers(const StateDict& dict, int n, int64_t dim, int64_t heads);
// Assignment heads 0..n-1: the last one, and with `all` every one; the others
// when the checkpoint holds them.
std::vector<Assignment> TakeAssignments(const StateDict& dict, int n, int64_t dim, bool all);
std::vector<Linear> TakeTokens(const StateDict& dict, int n, int64_t dim);

}  // namespace lightglue
}  // namespace citymatch
