#include "citymatch/nn/flop_counter.h"

#include <ATen/record_function.h>
#include <torch/torch.h>

#include <atomic>
#include <cstring>

#include "citymatch/core/error.h"

namespace citymatch {
namespace {

std::atomic<int> g_active{0};
std::atomic<double> g_flops{0.0};
std::atomic<int64_t> g_ops{0};

void Add(double f) {
  double cur = g_flops.load();
  while (!g_flops.compare_exchange_weak(cur, cur + f)) {
  }
  ++g_ops;
}

std::vector<int64_t> Sizes(const c10::IValue& v) {
  if (!v.isTensor()) return {};
  return v.toTensor().sizes().vec();
}

std::vector<int64_t> Ints(const c10::IValue& v) {
  if (v.isIntList()) return v.toIntVector();
  return {};
}

int64_t Prod(const std::vector<int64_t>& s, size_t from, size_t to) {
  int64_t p = 1;
  for (size_t i = from; i < to && i < s.size(); ++i) p *= s[i];
  return p;
}

// aten::convolution(input, weight, bias, stride, padding, dilation,
// transposed, output_padding, groups)
void CountConvolution(c10::ArrayRef<const c10::IValue> in) {
  if (in.size() < 9) return;
  const std::vector<int64_t> x = Sizes(in[0]);
  const std::vector<int64_t> w = Sizes(in[1]);
  if (x.size() < 3 || w.size() != x.size()) return;
  const size_t spatial = x.size() - 2;
  const std::vector<int64_t> stride = Ints(in[3]), pad = Ints(in[4]), dil = Ints(in[5]);
  const bool transposed = in[6].isBool() && in[6].toBool();
  auto at = [](const std::vector<int64_t>& v, size_t i, int64_t d) {
    return v.empty() ? d : v[std::min(i, v.size() - 1)];
  };
  // Output positions times the kernel volume per output channel group.
  double positions = static_cast<double>(x[0]);
  for (size_t i = 0; i < spatial; ++i) {
    const int64_t n = x[2 + i], k = w[2 + i];
    const int64_t s = at(stride, i, 1), p = at(pad, i, 0), d = at(dil, i, 1);
    const int64_t out = transposed ? (n - 1) * s - 2 * p + d * (k - 1) + 1
                                   : (n + 2 * p - d * (k - 1) - 1) / s + 1;
    positions *= static_cast<double>(transposed ? n : std::max<int64_t>(out, 0));
  }
  // weight: (Cout, Cin/groups, k...) for convolution; (Cin, Cout/groups, k...)
  // transposed: either way numel(weight) is the per-position MAC count
  // summed over output channels (times groups folded in already).
  const double macs = positions * static_cast<double>(Prod(w, 0, w.size()));
  Add(2.0 * macs);
}

std::unique_ptr<at::ObserverContext> OnStart(const at::RecordFunction& fn) {
  if (g_active.load() == 0) return nullptr;
  const char* name = fn.name();
  if (name == nullptr) return nullptr;
  const c10::ArrayRef<const c10::IValue> in = fn.inputs();
  if (std::strcmp(name, "aten::convolution") == 0) {
    CountConvolution(in);
  } else if (std::strcmp(name, "aten::mm") == 0 && in.size() >= 2) {
    const auto a = Sizes(in[0]), b = Sizes(in[1]);
    if (a.size() == 2 && b.size() == 2) Add(2.0 * a[0] * a[1] * b[1]);
  } else if (std::strcmp(name, "aten::addmm") == 0 && in.size() >= 3) {
    const auto a = Sizes(in[1]), b = Sizes(in[2]);
    if (a.size() == 2 && b.size() == 2) Add(2.0 * a[0] * a[1] * b[1]);
  } else if (std::strcmp(name, "aten::bmm") == 0 && in.size() >= 2) {
    const auto a = Sizes(in[0]), b = Sizes(in[1]);
    if (a.size() == 3 && b.size() == 3) Add(2.0 * a[0] * a[1] * a[2] * b[2]);
  } else if (std::strcmp(name, "aten::baddbmm") == 0 && in.size() >= 3) {
    const auto a = Sizes(in[1]), b = Sizes(in[2]);
    if (a.size() == 3 && b.size() == 3) Add(2.0 * a[0] * a[1] * a[2] * b[2]);
  }
  return nullptr;
}

at::CallbackHandle& Handle() {
  static at::CallbackHandle handle = 0;
  return handle;
}

}  // namespace

FlopCounter::FlopCounter() {
  if (g_active.fetch_add(1) != 0) ThrowError("FlopCounter: only one counter at a time");
  g_flops = 0.0;
  g_ops = 0;
  Handle() = at::addGlobalCallback(at::RecordFunctionCallback(&OnStart)
                                       .needsInputs(true)
                                       .scopes({at::RecordScope::FUNCTION}));
}

FlopCounter::~FlopCounter() {
  at::removeCallback(Handle());
  g_active = 0;
}

double FlopCounter::flops() const { return g_flops.load(); }
int64_t FlopCounter::ops() const { return g_ops.load(); }

}  // namespace citymatch
