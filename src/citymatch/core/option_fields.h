#pragma once

#include <functional>
#include <string>
#include <vector>

namespace citymatch {

// Named access to the fields of an options struct: the one place where a
// component's settings are listed, parsed from `--set KEY=VALUE`, printed by
// `citymatch methods` and written into cache keys. The struct keeps its
// defaults in its own member initialisers; OptionFields only points at them,
// so it must not outlive (or be copied away from) the struct it binds.
class OptionFields {
 public:
  // `prefix` is prepended to every key ("matcher." -> "matcher.ratio").
  explicit OptionFields(std::string prefix = "") : prefix_(std::move(prefix)) {}
  OptionFields(const OptionFields&) = delete;
  OptionFields& operator=(const OptionFields&) = delete;

  void Add(const std::string& name, int* field, const std::string& help);
  void Add(const std::string& name, double* field, const std::string& help);
  // Parsed as a double and rounded to float once, as a Python float handed
  // to a float32 tensor would be.
  void Add(const std::string& name, float* field, const std::string& help);
  void Add(const std::string& name, bool* field, const std::string& help);  // 0/1/true/false
  // A text field restricted to `choices` (empty: any text).
  void Add(const std::string& name, std::string* field, const std::string& help,
           std::vector<std::string> choices = {});

  const std::string& prefix() const { return prefix_; }
  bool Has(const std::string& key) const;
  // Parses `value` into the field; Error "--set KEY=VALUE: ..." naming the
  // key and what was expected. Throws for an unknown key too.
  void Set(const std::string& key, const std::string& value);
  // The field's value as text: short (for people) or exact (for cache keys:
  // doubles with 17 significant digits, floats with 9).
  std::string Get(const std::string& key, bool exact = false) const;

  const std::string& Help(const std::string& key) const;
  // "key=value" for every field, in declaration order.
  std::vector<std::string> Listing(bool exact = false) const;

 private:
  struct Field {
    std::string key;
    std::string help;
    std::function<void(const std::string&)> set;  // throws a bare reason
    std::function<std::string(bool)> get;
  };
  const Field& Find(const std::string& key) const;
  void AddField(const std::string& name, const std::string& help,
                std::function<void(const std::string&)> set, std::function<std::string(bool)> get);

  std::string prefix_;
  std::vector<Field> fields_;
};

}  // namespace citymatch
