#pragma once

// The method registry: components (extractors, matchers, dense matchers),
// each with a typed options struct whose fields are named once, and method
// entries that compose them. `citymatch methods`, `--set`, the cache keys,
// the weights of summary.json and the reference sizes all come from here.
// Adding a method is one MethodEntry (plus its component classes and specs
// when they are new); see registry_test.cc.

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "citymatch/core/option_fields.h"
#include "citymatch/matching/method.h"

namespace citymatch {

// The options of one component behind its named fields ("extractor.x",
// "matcher.y"). Not copyable: the fields point into the options object.
class ComponentOptions {
 public:
  explicit ComponentOptions(const std::string& prefix) : fields_(prefix) {}
  virtual ~ComponentOptions() = default;
  ComponentOptions(const ComponentOptions&) = delete;
  ComponentOptions& operator=(const ComponentOptions&) = delete;
  OptionFields& fields() { return fields_; }
  const OptionFields& fields() const { return fields_; }
  // Error naming the bad field ("--set matcher.filter_threshold=2: ...").
  virtual void Check() const = 0;

 private:
  OptionFields fields_;
};

// ComponentOptions over a plain options struct T: `bind` names T's fields
// (its defaults stay in T's member initialisers), `check` validates a value.
template <typename T>
class TypedOptions : public ComponentOptions {
 public:
  using Bind = void (*)(T*, OptionFields*);
  using Validate = void (*)(const T&, const OptionFields&);
  TypedOptions(const std::string& prefix, Bind bind, Validate check)
      : ComponentOptions(prefix), check_(check) {
    bind(&value, &fields());
  }
  void Check() const override {
    if (check_) check_(value, fields());
  }
  T value;

 private:
  Validate check_;
};

template <typename T>
std::function<std::unique_ptr<ComponentOptions>(const std::string&)> OptionsFactory(
    typename TypedOptions<T>::Bind bind, typename TypedOptions<T>::Validate check = nullptr) {
  return [bind, check](const std::string& prefix) {
    return std::make_unique<TypedOptions<T>>(prefix, bind, check);
  };
}

template <typename T>
const T& OptionsAs(const ComponentOptions& options) {
  return static_cast<const TypedOptions<T>&>(options).value;
}

// For the check functions of TypedOptions: Error "--set KEY=VALUE: must be
// WHAT" (KEY with the fields' prefix, VALUE the field's value) unless ok.
void RequireField(const OptionFields& fields, const std::string& name, bool ok,
                  const std::string& what);

struct ExtractorSpec;

// What a component factory is told about the method it is part of.
struct ComponentContext {
  std::string method;                        // for messages
  MethodOptions protocol;                    // resize, side, mask of the run
  const ExtractorSpec* extractor = nullptr;  // the method's extractor (sparse methods)
};

using OptionsMaker = std::function<std::unique_ptr<ComponentOptions>(const std::string& prefix)>;

struct ExtractorSpec {
  std::string name;         // "sift", "superpoint", ...
  std::string description;  // for `citymatch methods`
  // The field (without prefix) that takes the protocol's keypoint budget.
  std::string budget_field = "max_keypoints";
  // What a LightGlue-style matcher needs to know about these features: its
  // weight family ("superpoint", "disk", "aliked", "xfeat"; empty: none) and
  // the pixel-centre convention glue-factory feeds it (SuperPoint +0.5).
  std::string glue_features;
  double glue_keypoint_offset = 0.0;
  OptionsMaker options;
  // Weight-manifest names it loads (null: none).
  std::function<std::vector<std::string>(const ComponentOptions&)> weights;
  std::function<std::unique_ptr<FeatureExtractor>(const ComponentOptions&, const ComponentContext&)>
      create;
};

struct MatcherSpec {
  std::string name;
  std::string description;
  bool dense = false;               // a DenseMatcher (create_dense), else a FeatureMatcher
  bool needs_ground_truth = false;  // dense only (the oracle)
  std::string budget_field;         // dense: the field that takes the keypoint budget
  OptionsMaker options;
  std::function<std::vector<std::string>(const ComponentOptions&, const ComponentContext&)> weights;
  std::function<std::unique_ptr<FeatureMatcher>(const ComponentOptions&, const ComponentContext&)>
      create;
  std::function<std::unique_ptr<DenseMatcher>(const ComponentOptions&, const ComponentContext&)>
      create_dense;
};

// The reference long-side (HPatches: short-side) resize per benchmark.
struct ReferenceSizes {
  int tum = 1600;
  int hpatches = 480;
  int megadepth = 1600;
};

struct MethodEntry {
  std::string name;       // "sift+flann"
  std::string extractor;  // ExtractorSpec name; empty for a dense method
  std::string matcher;    // MatcherSpec name
  // The method's reference configuration over the components' defaults
  // ("extractor.detection_threshold=0"), applied before the user's --set.
  std::vector<std::string> reference;
  ReferenceSizes sizes;
  std::string note;  // appended to the description
};

// Registration (static, before any method is created; not thread-safe).
void RegisterExtractor(ExtractorSpec spec);
void RegisterMatcher(MatcherSpec spec);
void RegisterMethod(MethodEntry entry);
const std::vector<MethodEntry>& RegisteredMethods();

namespace internal {
// The built-in components, registered once on first use of the registry.
void RegisterClassicalComponents();
void RegisterLearnedComponents();
void RegisterOracleComponent();
}  // namespace internal

}  // namespace citymatch
