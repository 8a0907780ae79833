#include "citymatch/nn/checkpoint.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

#include "citymatch/core/error.h"
#include "citymatch/core/test_paths.h"
#include "citymatch/nn/pickle_vm.h"

namespace citymatch {
namespace {

namespace fs = std::filesystem;

std::string TestDataDir() { return (fs::path(__FILE__).parent_path() / "testdata").string(); }
std::string SharedWeights() { return std::string(CITYMATCH_SHARED_DIR) + "/weights"; }

const nlohmann::json& Expected() {
  static const nlohmann::json json = [] {
    std::ifstream in(TestDataDir() + "/expected.json");
    return nlohmann::json::parse(in);
  }();
  return json;
}

std::string DtypeName(torch::ScalarType t) {
  switch (t) {
    case torch::kFloat:
      return "float32";
    case torch::kDouble:
      return "float64";
    case torch::kHalf:
      return "float16";
    case torch::kBFloat16:
      return "bfloat16";
    case torch::kLong:
      return "int64";
    case torch::kInt:
      return "int32";
    case torch::kByte:
      return "uint8";
    case torch::kBool:
      return "bool";
    default:
      return "other";
  }
}

std::vector<char> ReadBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void WriteBytes(const std::string& path, const std::vector<char>& bytes) {
  std::ofstream out(path, std::ios::binary);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

void ExpectMatches(const std::string& file) {
  SCOPED_TRACE(file);
  const nlohmann::json& want = Expected()["fixtures"][file];
  ASSERT_FALSE(want.is_null());
  const StateDict sd = ReadCheckpoint(TestDataDir() + "/" + file);
  ASSERT_EQ(sd.size(), want.size());
  for (const auto& [key, w] : want.items()) {
    SCOPED_TRACE(key);
    auto it = sd.find(key);
    ASSERT_NE(it, sd.end());
    const torch::Tensor& t = it->second;
    EXPECT_EQ(t.sizes().vec(), w["shape"].get<std::vector<int64_t>>());
    EXPECT_EQ(DtypeName(t.scalar_type()), w["dtype"].get<std::string>());
    if (t.numel() > 1) EXPECT_EQ(t.strides().vec(), w["stride"].get<std::vector<int64_t>>());
    const double sum = t.to(torch::kDouble).sum().item<double>();
    EXPECT_NEAR(sum, w["sum"].get<double>(), 1e-9 * (1.0 + std::abs(sum)));
    const torch::Tensor flat = t.reshape({-1}).to(torch::kDouble);
    const auto first = w["first"].get<std::vector<double>>();
    ASSERT_EQ(static_cast<size_t>(std::min<int64_t>(flat.numel(), 4)), first.size());
    for (size_t k = 0; k < first.size(); ++k) {
      EXPECT_EQ(flat[static_cast<int64_t>(k)].item<double>(), first[k]) << "element " << k;
    }
  }
}

TEST(Checkpoint, ReadsStateDictZip) { ExpectMatches("state_dict_zip.pth"); }
TEST(Checkpoint, ReadsStateDictLegacy) { ExpectMatches("state_dict_legacy.pth"); }
TEST(Checkpoint, ReadsNestedZip) { ExpectMatches("nested_zip.pth"); }
TEST(Checkpoint, ReadsNestedLegacy) { ExpectMatches("nested_legacy.pth"); }
TEST(Checkpoint, ReadsLightningZip) { ExpectMatches("lightning_zip.pth"); }
TEST(Checkpoint, ReadsLightningLegacy) { ExpectMatches("lightning_legacy.pth"); }
TEST(Checkpoint, ReadsCudaTaggedZip) { ExpectMatches("cuda_zip.pth"); }
TEST(Checkpoint, ReadsCudaTaggedLegacy) { ExpectMatches("cuda_legacy.pth"); }

TEST(Checkpoint, ViewsShareOneStorage) {
  for (const char* file : {"state_dict_zip.pth", "state_dict_legacy.pth"}) {
    const StateDict sd = ReadCheckpoint(TestDataDir() + "/" + file);
    const torch::Tensor& head = sd.at("shared.head");
    const torch::Tensor& tail = sd.at("shared.tail");
    EXPECT_EQ(head.storage().data(), tail.storage().data()) << file;
    EXPECT_EQ(tail.storage_offset(), 5) << file;
    EXPECT_FALSE(sd.at("view.transposed").is_contiguous()) << file;
    EXPECT_EQ(sd.at("bn.num_batches_tracked").item<int64_t>(), 12345678901LL) << file;
  }
}

TEST(Checkpoint, SubDictStripsPrefix) {
  const StateDict sd = ReadCheckpoint(TestDataDir() + "/lightning_zip.pth");
  const StateDict matcher = SubDict(sd, "state_dict.matcher.");
  ASSERT_EQ(matcher.size(), 2u);
  EXPECT_TRUE(matcher.count("proj.weight"));
  EXPECT_TRUE(SubDict(sd, "nothing.").empty());
  const StateDict nested =
      SubDict(ReadCheckpoint(TestDataDir() + "/nested_legacy.pth"), "extractor.");
  EXPECT_TRUE(nested.count("conv.weight"));
}

TEST(Checkpoint, ClearErrors) {
  for (const auto& [file, message] : Expected()["errors"].items()) {
    const std::string path = TestDataDir() + "/" + file;
    try {
      ReadCheckpoint(path);
      ADD_FAILURE() << file << " was read";
    } catch (const Error& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(path), std::string::npos) << what;
      EXPECT_NE(what.find(message.get<std::string>()), std::string::npos) << what;
    }
  }
  try {
    ReadCheckpoint(TestDataDir() + "/no_such_file.pth");
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("no_such_file.pth"), std::string::npos);
  }
}

std::string TempPath(const std::string& name) {
  return (fs::temp_directory_path() / ("citymatch_ckpt_" + std::to_string(::getpid()) + "_" + name))
      .string();
}

// Reading damaged bytes must end in a value or an Error, nothing else.
void ReadDamaged(const std::string& path, int* errors) {
  try {
    ReadCheckpoint(path);
  } catch (const Error&) {
    ++*errors;
  }
}

TEST(Checkpoint, TruncatedFilesGiveErrors) {
  for (const char* file : {"state_dict_zip.pth", "state_dict_legacy.pth", "lightning_legacy.pth"}) {
    const std::vector<char> bytes = ReadBytes(TestDataDir() + "/" + file);
    const std::string tmp = TempPath(file);
    int errors = 0, tries = 0;
    for (size_t n = 0; n < bytes.size(); n += (n < 64 ? 1 : 23)) {
      WriteBytes(tmp, std::vector<char>(bytes.begin(), bytes.begin() + n));
      ReadDamaged(tmp, &errors);
      ++tries;
    }
    EXPECT_EQ(errors, tries) << file;  // every strict prefix is incomplete
    WriteBytes(tmp, std::vector<char>(bytes.begin(), bytes.end() - 1));
    EXPECT_THROW(ReadCheckpoint(tmp), Error) << file;
    fs::remove(tmp);
  }
  // The real zip without its central directory.
  const std::string real = SharedWeights() + "/aliked-t16.pth";
  if (fs::exists(real)) {
    const std::vector<char> bytes = ReadBytes(real);
    const std::string tmp = TempPath("aliked.pth");
    WriteBytes(tmp, std::vector<char>(bytes.begin(), bytes.begin() + bytes.size() / 2));
    try {
      ReadCheckpoint(tmp);
      ADD_FAILURE();
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("central directory missing"), std::string::npos);
    }
    fs::remove(tmp);
  }
}

TEST(Checkpoint, FuzzedFilesNeverCrash) {
  std::mt19937 rng(1234);
  for (const char* file : {"state_dict_zip.pth", "state_dict_legacy.pth", "lightning_zip.pth",
                           "lightning_legacy.pth"}) {
    const std::vector<char> bytes = ReadBytes(TestDataDir() + "/" + file);
    const std::string tmp = TempPath(std::string("fuzz_") + file);
    int errors = 0;
    for (int iter = 0; iter < 150; ++iter) {
      std::vector<char> damaged = bytes;
      const int flips = 1 + static_cast<int>(rng() % 4);
      for (int k = 0; k < flips; ++k) {
        damaged[rng() % damaged.size()] ^= static_cast<char>(1 + rng() % 255);
      }
      if (rng() % 3 == 0) damaged.resize(rng() % damaged.size());
      WriteBytes(tmp, damaged);
      ReadDamaged(tmp, &errors);
    }
    EXPECT_GT(errors, 0) << file;
    fs::remove(tmp);
  }
}

class RealWeights : public ::testing::TestWithParam<std::string> {};

TEST_P(RealWeights, KeyCountsAndSums) {
  const std::string name = GetParam();
  const std::string path = SharedWeights() + "/" + name;
  if (!fs::exists(path)) FAIL() << "shared test data missing: " << path << " absent";
  const nlohmann::json& want = Expected()["real"][name];
  ASSERT_FALSE(want.is_null());
  const auto start = std::chrono::steady_clock::now();
  const StateDict sd = ReadCheckpoint(path);
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  std::printf("[ timing   ] ReadCheckpoint(%s): %.1f ms\n", name.c_str(), ms);
  EXPECT_EQ(sd.size(), want["count"].get<size_t>());
  for (const auto& [key, sum] : want["sums"].items()) {
    ASSERT_TRUE(sd.count(key)) << key;
    const double got = sd.at(key).to(torch::kDouble).sum().item<double>();
    EXPECT_NEAR(got, sum.get<double>(), 1e-9 * (1.0 + std::abs(got))) << key;
  }
  if (want.contains("shapes")) {
    for (const auto& [key, shape] : want["shapes"].items()) {
      ASSERT_TRUE(sd.count(key)) << key;
      EXPECT_EQ(sd.at(key).sizes().vec(), shape.get<std::vector<int64_t>>()) << key;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Shared, RealWeights,
                         ::testing::Values("superpoint_v1_approx.pth", "aliked-n16.pth",
                                           "aliked-t16.pth", "xfeat.pt", "lighterglue_L3.pt"),
                         [](const auto& info) {
                           std::string s = info.param;
                           for (char& c : s) {
                             if (!isalnum(static_cast<unsigned char>(c))) c = '_';
                           }
                           return s;
                         });

TEST(Checkpoint, SuperPointHasTheMagicLeapLayout) {
  const std::string path = SharedWeights() + "/superpoint_v1_approx.pth";
  if (!fs::exists(path))
    FAIL() << "shared test data missing: "
           << "absent: " << path;
  const StateDict sd = ReadCheckpoint(path);
  ASSERT_EQ(sd.size(), 24u);
  EXPECT_EQ(sd.at("conv1a.weight").sizes().vec(), (std::vector<int64_t>{64, 1, 3, 3}));
  EXPECT_EQ(sd.at("convDb.bias").sizes().vec(), (std::vector<int64_t>{256}));
  EXPECT_EQ(sd.at("convPb.weight").sizes().vec(), (std::vector<int64_t>{65, 256, 1, 1}));
}

// Found by fuzz/checkpoint_fuzzer (LeakSanitizer): a list appended to itself
// through the memo formed a shared_ptr cycle that was never freed.
TEST(FuzzRegressionCheckpoint, SelfContainingListIsFreed) {
  // PROTO 2, EMPTY_LIST, BINPUT 0, BINGET 0, APPEND, STOP.
  const char kCycle[] =
      "\x80\x02]q\x00h\x00"
      "a.";
  const std::string bytes(kCycle, sizeof(kCycle) - 1);
  std::weak_ptr<pickle::Value> list;
  {
    pickle::Unpickler vm("cycle.pkl", reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size(),
                         nullptr);
    const pickle::ValuePtr v = vm.Load();
    ASSERT_EQ(v->kind, pickle::Kind::kList);
    ASSERT_EQ(v->items.size(), 1u);
    EXPECT_EQ(v->items[0], v);
    list = v;
  }
  EXPECT_TRUE(list.expired());
}

}  // namespace
}  // namespace citymatch
