#include "citymatch/core/option_fields.h"

#include <gtest/gtest.h>

#include "citymatch/core/error.h"

namespace citymatch {
namespace {

struct Sample {
  int count = 3;
  double ratio = 0.7;
  float threshold = 0.1f;
  bool flag = true;
  std::string weights = "outdoor";
};

std::string ErrorOf(OptionFields* f, const std::string& key, const std::string& value) {
  try {
    f->Set(key, value);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(OptionFields, ListsParsesAndChecksEveryKind) {
  Sample s;
  OptionFields f("matcher.");
  f.Add("count", &s.count, "a count");
  f.Add("ratio", &s.ratio, "a ratio");
  f.Add("threshold", &s.threshold, "a threshold");
  f.Add("flag", &s.flag, "a flag");
  f.Add("weights", &s.weights, "which weights", {"outdoor", "indoor"});
  // The defaults are the struct's own.
  EXPECT_EQ(f.Listing(), (std::vector<std::string>{"matcher.count=3", "matcher.ratio=0.7",
                                                   "matcher.threshold=0.1", "matcher.flag=1",
                                                   "matcher.weights=outdoor"}));
  // Exact values for cache keys.
  EXPECT_EQ(f.Get("matcher.ratio", true), "0.69999999999999996");
  EXPECT_EQ(f.Get("matcher.threshold", true), "0.100000001");
  f.Set("matcher.count", "12");
  f.Set("matcher.ratio", "0.8");
  f.Set("matcher.threshold", "0.25");
  f.Set("matcher.flag", "false");
  f.Set("matcher.weights", "indoor");
  EXPECT_EQ(s.count, 12);
  EXPECT_EQ(s.ratio, 0.8);
  EXPECT_EQ(s.threshold, static_cast<float>(0.25));
  EXPECT_FALSE(s.flag);
  EXPECT_EQ(s.weights, "indoor");
  // A float is parsed as a double and rounded once, as a Python float would.
  f.Set("matcher.threshold", "0.1");
  EXPECT_EQ(s.threshold, static_cast<float>(0.1));
  EXPECT_EQ(f.Help("matcher.ratio"), "a ratio");
  EXPECT_TRUE(f.Has("matcher.flag"));
  EXPECT_FALSE(f.Has("flag"));
}

TEST(OptionFields, BadValuesNameKeyValueAndExpectation) {
  Sample s;
  OptionFields f("extractor.");
  f.Add("count", &s.count, "");
  f.Add("ratio", &s.ratio, "");
  f.Add("flag", &s.flag, "");
  f.Add("weights", &s.weights, "", {"outdoor", "indoor"});
  EXPECT_EQ(ErrorOf(&f, "extractor.count", "2.5"), "--set extractor.count=2.5: expects an integer");
  EXPECT_EQ(ErrorOf(&f, "extractor.count", "1e12"),
            "--set extractor.count=1e12: expects an integer");
  EXPECT_EQ(ErrorOf(&f, "extractor.ratio", "nan"),
            "--set extractor.ratio=nan: not a finite number");
  EXPECT_EQ(ErrorOf(&f, "extractor.ratio", "0.5x"),
            "--set extractor.ratio=0.5x: not a finite number");
  EXPECT_EQ(ErrorOf(&f, "extractor.flag", "yes"),
            "--set extractor.flag=yes: expects 0, 1, true or false");
  EXPECT_EQ(ErrorOf(&f, "extractor.weights", "basement"),
            "--set extractor.weights=basement: expected outdoor or indoor");
  EXPECT_NE(ErrorOf(&f, "extractor.missing", "1").find("no option field 'extractor.missing'"),
            std::string::npos);
  // Failed sets leave the fields as they were.
  EXPECT_EQ(s.count, 3);
  EXPECT_EQ(s.ratio, 0.7);
  EXPECT_THROW(f.Add("count", &s.count, ""), Error);
}

}  // namespace
}  // namespace citymatch
