#include "citymatch/matching/registry.h"

#include <algorithm>
#include <opencv2/imgproc.hpp>

#include "citymatch/core/error.h"
#include "citymatch/core/timer.h"
#include "citymatch/nn/kornia_resize.h"
#include "citymatch/nn/weights.h"

namespace citymatch {
namespace {

struct Registry {
  std::vector<ExtractorSpec> extractors;
  std::vector<MatcherSpec> matchers;
  std::vector<MethodEntry> methods;
};

Registry& RawRegistry() {
  static Registry registry;
  return registry;
}

bool g_registering_builtins = false;

// The registry with the built-in components and methods in it.
Registry& BuiltRegistry() {
  static const bool built = [] {
    g_registering_builtins = true;
    internal::RegisterClassicalComponents();
    internal::RegisterOracleComponent();
    internal::RegisterLearnedComponents();
    g_registering_builtins = false;
    return true;
  }();
  (void)built;
  return RawRegistry();
}

Registry& RegistryForAdding() { return g_registering_builtins ? RawRegistry() : BuiltRegistry(); }

const MethodEntry& FindMethod(const std::string& name) {
  const std::vector<MethodEntry>& methods = BuiltRegistry().methods;
  for (const MethodEntry& m : methods) {
    if (m.name == name) return m;
  }
  std::string known;
  for (const MethodEntry& m : methods) known += (known.empty() ? "" : ", ") + m.name;
  ThrowError("unknown method '" + name + "' (known: " + known + ")");
}

template <typename Spec>
const Spec& FindSpec(const std::vector<Spec>& specs, const std::string& name,
                     const std::string& method) {
  for (const Spec& s : specs) {
    if (s.name == name) return s;
  }
  ThrowError("method " + method + ": no component '" + name + "' is registered");
}

// A method entry with the options of its components resolved: defaults,
// then the protocol's keypoint budget, the entry's reference settings and
// the user's settings; checked.
struct ResolvedMethod {
  const MethodEntry* entry = nullptr;
  const MatcherSpec* matcher = nullptr;
  std::unique_ptr<ComponentOptions> extractor_options;  // null for dense methods
  std::unique_ptr<ComponentOptions> matcher_options;
  ComponentContext context;

  std::vector<ComponentOptions*> parts() const {
    std::vector<ComponentOptions*> p;
    if (extractor_options) p.push_back(extractor_options.get());
    p.push_back(matcher_options.get());
    return p;
  }
  std::vector<std::string> Listing(bool exact) const {
    std::vector<std::string> out;
    for (const ComponentOptions* c : parts()) {
      for (const std::string& kv : c->fields().Listing(exact)) out.push_back(kv);
    }
    return out;
  }
  // The component holding `key`, or null.
  ComponentOptions* Holder(const std::string& key) const {
    for (ComponentOptions* c : parts()) {
      if (c->fields().Has(key)) return c;
    }
    return nullptr;
  }
  std::string BudgetKey() const {
    if (context.extractor && !context.extractor->budget_field.empty()) {
      return extractor_options->fields().prefix() + context.extractor->budget_field;
    }
    if (matcher->dense && !matcher->budget_field.empty()) {
      return matcher_options->fields().prefix() + matcher->budget_field;
    }
    return "";
  }
  std::vector<std::string> Weights() const {
    std::vector<std::string> w;
    if (context.extractor && context.extractor->weights) {
      w = context.extractor->weights(*extractor_options);
    }
    if (matcher->weights) {
      for (const std::string& m : matcher->weights(*matcher_options, context)) w.push_back(m);
    }
    return w;
  }
};

void ApplySetting(const ResolvedMethod& r, const std::string& key, const std::string& value) {
  ComponentOptions* holder = r.Holder(key);
  if (holder == nullptr) {
    std::string keys;
    for (const std::string& kv : r.Listing(false)) keys += (keys.empty() ? "" : ", ") + kv;
    ThrowError("--set " + key + "=" + value + ": " + r.entry->name + " has no setting '" + key +
               "'" + (keys.empty() ? " (it has none)" : " (it has: " + keys + ")"));
  }
  holder->fields().Set(key, value);
}

ResolvedMethod Resolve(const std::string& name, const MethodOptions& options) {
  const Registry& registry = BuiltRegistry();
  ResolvedMethod r;
  r.entry = &FindMethod(name);
  r.context.method = name;
  r.context.protocol = options;
  r.matcher = &FindSpec(registry.matchers, r.entry->matcher, name);
  if (!r.entry->extractor.empty()) {
    if (r.matcher->dense) ThrowError("method " + name + ": a dense matcher takes no extractor");
    r.context.extractor = &FindSpec(registry.extractors, r.entry->extractor, name);
    r.extractor_options = r.context.extractor->options("extractor.");
  } else if (!r.matcher->dense) {
    ThrowError("method " + name + ": a feature matcher needs an extractor");
  }
  r.matcher_options = r.matcher->options("matcher.");
  const std::string budget = r.BudgetKey();
  if (!budget.empty())
    r.Holder(budget)->fields().Set(budget, std::to_string(options.max_keypoints));
  for (const std::string& kv : r.entry->reference) {
    const size_t eq = kv.find('=');
    ApplySetting(r, kv.substr(0, eq), kv.substr(eq + 1));
  }
  for (const auto& [key, value] : options.settings) ApplySetting(r, key, value);
  for (const ComponentOptions* c : r.parts()) c->Check();
  return r;
}

std::string DescribeSizes(const std::string& method) {
  std::string out;
  for (Benchmark b : {Benchmark::kTum, Benchmark::kHpatches, Benchmark::kMegadepth1500}) {
    const MethodOptions o = ProtocolMethodOptions(method, b);
    out += (out.empty() ? "" : "; ") + BenchmarkName(b) + " " +
           (o.resize_side == ResizeSide::kLong ? "long" : "short") + " side " +
           std::to_string(o.resize) + " px, budget " + std::to_string(o.max_keypoints);
  }
  return out;
}

}  // namespace

void RequireField(const OptionFields& fields, const std::string& name, bool ok,
                  const std::string& what) {
  if (ok) return;
  const std::string key = fields.prefix() + name;
  ThrowError("--set " + key + "=" + fields.Get(key) + ": must be " + what);
}

template <typename Spec>
void AddSpec(std::vector<Spec>* specs, Spec spec, const char* what) {
  for (const Spec& s : *specs) {
    if (s.name == spec.name)
      ThrowError(std::string(what) + " '" + spec.name + "' is registered twice");
  }
  specs->push_back(std::move(spec));
}

void RegisterExtractor(ExtractorSpec spec) {
  AddSpec(&RegistryForAdding().extractors, std::move(spec), "extractor");
}
void RegisterMatcher(MatcherSpec spec) {
  AddSpec(&RegistryForAdding().matchers, std::move(spec), "matcher");
}
void RegisterMethod(MethodEntry entry) {
  Registry& registry = RegistryForAdding();
  for (const MethodEntry& m : registry.methods) {
    if (m.name == entry.name) ThrowError("method '" + entry.name + "' is registered twice");
  }
  registry.methods.push_back(std::move(entry));
}
const std::vector<MethodEntry>& RegisteredMethods() { return BuiltRegistry().methods; }

void AddMethodSetting(const std::string& key_value, MethodOptions* options) {
  const size_t eq = key_value.find('=');
  if (eq == std::string::npos || eq == 0 || eq + 1 == key_value.size()) {
    ThrowError("--set '" + key_value + "': expected KEY=VALUE, e.g. matcher.depth_confidence=0.95");
  }
  options->settings[key_value.substr(0, eq)] = key_value.substr(eq + 1);
}

int ReferenceResize(const std::string& method, Benchmark benchmark) {
  const ReferenceSizes& s = FindMethod(method).sizes;
  switch (benchmark) {
    case Benchmark::kTum:
      return s.tum;
    case Benchmark::kHpatches:
      return s.hpatches;
    case Benchmark::kMegadepth1500:
      return s.megadepth;
  }
  return s.tum;
}

MethodOptions ProtocolMethodOptions(const std::string& method, Benchmark benchmark) {
  MethodOptions o;
  o.resize = ReferenceResize(method, benchmark);
  o.resize_side = benchmark == Benchmark::kHpatches ? ResizeSide::kShort : ResizeSide::kLong;
  o.max_keypoints = benchmark == Benchmark::kHpatches ? 1024 : 2048;
  // The seed pipeline masks pure black/white texture areas for the classical
  // extractors on its own pairs; glue-factory's protocols do not.
  o.black_white_mask = benchmark == Benchmark::kTum;
  return o;
}

std::vector<std::string> MethodWeights(const std::string& method, const MethodSettings& settings) {
  MethodOptions o;
  o.settings = settings;
  return Resolve(method, o).Weights();
}

nlohmann::json MethodWeightsSummary(const std::string& method, const MethodSettings& settings) {
  nlohmann::json list = nlohmann::json::array();
  for (const std::string& w : MethodWeights(method, settings))
    list.push_back(WeightsSummaryEntry(w));
  return list;
}

bool MethodUsesReconstructedWeights(const std::string& method, const MethodSettings& settings) {
  for (const std::string& w : MethodWeights(method, settings)) {
    if (CheckWeights(w).reconstruction) return true;
  }
  return false;
}

void AddWeightsProvenance(const std::string& method, const MethodSettings& settings,
                          nlohmann::json* summary) {
  if (MethodWeights(method, settings).empty()) return;
  // Which files the numbers come from, and whether any is a known stand-in.
  (*summary)["weights"] = MethodWeightsSummary(method, settings);
  (*summary)["reconstructed_weights"] = MethodUsesReconstructedWeights(method, settings);
}

std::vector<std::string> ResolvedMethodSettings(const std::string& method,
                                                const MethodOptions& options) {
  return Resolve(method, options).Listing(/*exact=*/true);
}

std::string MethodConfigString(const std::string& method, const MethodOptions& options) {
  const ResolvedMethod r = Resolve(method, options);
  // Features and records depend on the weight file too: a different file
  // must never reuse them.
  std::string key = method;
  for (const std::string& w : r.Weights()) {
    key += "|weights=" + WeightsSummaryEntry(w).value("sha256", std::string("none"));
  }
  key += "|resize=" + std::to_string(options.resize) +
         "|side=" + (options.resize_side == ResizeSide::kLong ? "long" : "short") +
         "|bwmask=" + (options.black_white_mask ? "2" : "0") +
         "|resize_impl=" + (options.fast_resize ? "opencv" : "kornia-0.7.4");
  for (const std::string& kv : r.Listing(/*exact=*/true)) key += "|" + kv;
  return key;
}

std::vector<MethodInfo> ListMethods() {
  std::vector<MethodInfo> out;
  for (const MethodEntry& entry : BuiltRegistry().methods) {
    const ResolvedMethod r = Resolve(entry.name, MethodOptions());
    MethodInfo info;
    info.name = entry.name;
    info.description = r.context.extractor
                           ? r.context.extractor->description + " + " + r.matcher->description
                           : r.matcher->description;
    if (!entry.note.empty()) info.description += "; " + entry.note;
    info.weights = r.Weights();
    const std::string budget = r.BudgetKey();
    for (const std::string& kv : r.Listing(false)) {
      const std::string key = kv.substr(0, kv.find('='));
      info.settings.push_back(key == budget ? key + "=<budget>" : kv);
    }
    info.reference = DescribeSizes(entry.name);
    for (const std::string& w : info.weights) {
      try {
        ResolveWeights(w);
      } catch (const Error& e) {
        info.available = false;
        info.missing_reason += (info.missing_reason.empty() ? "" : "; ") + std::string(e.what());
      }
    }
    out.push_back(std::move(info));
  }
  return out;
}

std::unique_ptr<Method> CreateMethod(const std::string& name, const MethodOptions& options) {
  const ResolvedMethod r = Resolve(name, options);
  if (r.matcher->dense) {
    return std::make_unique<Method>(name, r.matcher->create_dense(*r.matcher_options, r.context),
                                    r.matcher->needs_ground_truth);
  }
  // The extractor first: its weights are the first reported missing.
  std::unique_ptr<FeatureExtractor> extractor =
      r.context.extractor->create(*r.extractor_options, r.context);
  return std::make_unique<Method>(name, std::move(extractor),
                                  r.matcher->create(*r.matcher_options, r.context));
}

Method::Method(std::string name, std::unique_ptr<FeatureExtractor> extractor,
               std::unique_ptr<FeatureMatcher> matcher)
    : name_(std::move(name)), extractor_(std::move(extractor)), matcher_(std::move(matcher)) {}

Method::Method(std::string name, std::unique_ptr<DenseMatcher> dense, bool needs_ground_truth)
    : name_(std::move(name)), dense_(std::move(dense)), needs_ground_truth_(needs_ground_truth) {}

Features Method::Extract(const cv::Mat& rgb_u8) const {
  if (!extractor_) ThrowError("method " + name_ + " does not extract per image");
  return extractor_->Extract(rgb_u8);
}

Matches Method::MatchFeatures(const Features& f0, const Features& f1) const {
  if (!matcher_) ThrowError("method " + name_ + " does not match features");
  return matcher_->Match(f0, f1);
}

Matches Method::MatchFeatures(const Features& f0, const Features& f1, uint64_t rng_state) const {
  if (!matcher_) ThrowError("method " + name_ + " does not match features");
  return matcher_->MatchFromRngState(f0, f1, rng_state);
}

uint64_t Method::RngDraws(size_t n0, size_t n1) const {
  return matcher_ ? matcher_->RngDraws(n0, n1) : 0;
}

PairMatches Method::MatchPair(const cv::Mat& rgb0, const cv::Mat& rgb1,
                              const PairGroundTruth* gt) const {
  if (dense_) return dense_->Match(rgb0, rgb1, gt);
  PairMatches out;
  Timer timer;
  const Features f0 = Extract(rgb0);
  const Features f1 = Extract(rgb1);
  out.extract_seconds = timer.ElapsedSeconds();
  timer.Restart();
  out.matches = MatchFeatures(f0, f1);
  out.match_seconds = timer.ElapsedSeconds();
  out.keypoints0 = f0.keypoints;
  out.keypoints1 = f1.keypoints;
  out.scale0_x = f0.scale_x;
  out.scale0_y = f0.scale_y;
  out.scale1_x = f1.scale_x;
  out.scale1_y = f1.scale_y;
  return out;
}

ResizedImage PrepareForExtraction(const std::string& method, const cv::Mat& rgb_u8,
                                  const MethodOptions& options) {
  if (rgb_u8.empty() || rgb_u8.depth() != CV_8U ||
      (rgb_u8.channels() != 3 && rgb_u8.channels() != 1)) {
    ThrowError(method + ": Extract expects a non-empty 8-bit RGB image");
  }
  cv::Mat rgb = rgb_u8;
  if (rgb.channels() == 1) cv::cvtColor(rgb_u8, rgb, cv::COLOR_GRAY2RGB);
  if (options.fast_resize || options.resize <= 0) {
    return ResizeGlueFactory(ToFloat(rgb), options.resize, options.resize_side, /*antialias=*/true);
  }
  const cv::Size size = GlueFactoryNewSize(rgb.cols, rgb.rows, options.resize, options.resize_side);
  if (size.width <= 0 || size.height <= 0) {
    ThrowError(method + ": an image of " + std::to_string(rgb.cols) + "x" +
               std::to_string(rgb.rows) + " cannot be resized to side " +
               std::to_string(options.resize));
  }
  ResizedImage out;
  out.image = KorniaResizeBilinear(ToFloat(rgb), size);
  out.scale_x = static_cast<double>(size.width) / rgb.cols;
  out.scale_y = static_cast<double>(size.height) / rgb.rows;
  return out;
}

void ToOriginalImage(const ResizedImage& resized, const cv::Mat& original, Features* f) {
  for (Eigen::Vector2d& kp : f->keypoints) {
    kp = ToOriginalResolution(kp, resized.scale_x, resized.scale_y);
  }
  f->image_width = original.cols;
  f->image_height = original.rows;
  f->scale_x = resized.scale_x;
  f->scale_y = resized.scale_y;
}

}  // namespace citymatch
