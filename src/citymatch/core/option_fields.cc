#include "citymatch/core/option_fields.h"

#include <cmath>
#include <cstdio>
#include <limits>
#include <sstream>

#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"

namespace citymatch {
namespace {

// Thrown inside a setter; Set() adds the key and value.
struct BadValue {
  std::string reason;
};

double ParseNumber(const std::string& text) {
  double v = 0.0;
  if (!ParseFiniteDouble(text, &v)) throw BadValue{"not a finite number"};
  return v;
}

std::string Short(double v) {
  std::ostringstream ss;
  ss << v;
  return ss.str();
}

std::string Exact(double v, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*g", digits, v);
  return buf;
}

}  // namespace

void OptionFields::AddField(const std::string& name, const std::string& help,
                            std::function<void(const std::string&)> set,
                            std::function<std::string(bool)> get) {
  const std::string key = prefix_ + name;
  if (Has(key)) ThrowError("option field '" + key + "' declared twice");
  fields_.push_back({key, help, std::move(set), std::move(get)});
}

void OptionFields::Add(const std::string& name, int* field, const std::string& help) {
  AddField(
      name, help,
      [field](const std::string& text) {
        const double v = ParseNumber(text);
        if (v != std::floor(v) || std::fabs(v) > std::numeric_limits<int>::max()) {
          throw BadValue{"expects an integer"};
        }
        *field = static_cast<int>(v);
      },
      [field](bool) { return std::to_string(*field); });
}

void OptionFields::Add(const std::string& name, double* field, const std::string& help) {
  AddField(
      name, help, [field](const std::string& text) { *field = ParseNumber(text); },
      [field](bool exact) { return exact ? Exact(*field, 17) : Short(*field); });
}

void OptionFields::Add(const std::string& name, float* field, const std::string& help) {
  AddField(
      name, help,
      [field](const std::string& text) { *field = static_cast<float>(ParseNumber(text)); },
      [field](bool exact) { return exact ? Exact(*field, 9) : Short(*field); });
}

void OptionFields::Add(const std::string& name, bool* field, const std::string& help) {
  AddField(
      name, help,
      [field](const std::string& text) {
        if (text == "1" || text == "true") {
          *field = true;
        } else if (text == "0" || text == "false") {
          *field = false;
        } else {
          throw BadValue{"expects 0, 1, true or false"};
        }
      },
      [field](bool) { return std::string(*field ? "1" : "0"); });
}

void OptionFields::Add(const std::string& name, std::string* field, const std::string& help,
                       std::vector<std::string> choices) {
  AddField(
      name, help,
      [field, choices](const std::string& text) {
        if (!choices.empty()) {
          bool ok = false;
          std::string list;
          for (const std::string& c : choices) {
            ok = ok || c == text;
            list += (list.empty() ? "" : " or ") + c;
          }
          if (!ok) throw BadValue{"expected " + list};
        }
        *field = text;
      },
      [field](bool) { return *field; });
}

bool OptionFields::Has(const std::string& key) const {
  for (const Field& f : fields_) {
    if (f.key == key) return true;
  }
  return false;
}

const OptionFields::Field& OptionFields::Find(const std::string& key) const {
  for (const Field& f : fields_) {
    if (f.key == key) return f;
  }
  ThrowError("no option field '" + key + "'");
}

void OptionFields::Set(const std::string& key, const std::string& value) {
  const Field& f = Find(key);
  try {
    f.set(value);
  } catch (const BadValue& bad) {
    ThrowError("--set " + key + "=" + value + ": " + bad.reason);
  }
}

std::string OptionFields::Get(const std::string& key, bool exact) const {
  return Find(key).get(exact);
}

const std::string& OptionFields::Help(const std::string& key) const { return Find(key).help; }

std::vector<std::string> OptionFields::Listing(bool exact) const {
  std::vector<std::string> out;
  for (const Field& f : fields_) out.push_back(f.key + "=" + f.get(exact));
  return out;
}

}  // namespace citymatch
