#include "citymatch/nn/weights.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <set>
#include <string>

#include "citymatch/core/error.h"
#include "citymatch/core/test_paths.h"
#include "citymatch/core/test_util.h"

namespace citymatch {
namespace {

namespace fs = std::filesystem;

std::string SharedWeights() { return std::string(CITYMATCH_SHARED_DIR) + "/weights"; }

// Points every search folder at a fresh temporary tree and restores the
// environment afterwards, so tests never see a developer's real cache.
class WeightsEnv : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = fs::temp_directory_path() /
            ("citymatch_weights_" + std::to_string(::getpid()) + "_" +
             ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(root_);
    for (const char* d : {"flag", "env", "home/.cache/citymatch/weights"}) {
      fs::create_directories(root_ / d);
    }
    Save("HOME", &home_);
    Save("CITYMATCH_WEIGHTS", &env_);
    setenv("HOME", (root_ / "home").c_str(), 1);
    setenv("CITYMATCH_WEIGHTS", (root_ / "env").c_str(), 1);
    SetWeightsDir((root_ / "flag").string());
  }

  void TearDown() override {
    SetWeightsDir("");
    Restore("HOME", home_);
    Restore("CITYMATCH_WEIGHTS", env_);
    fs::remove_all(root_);
  }

  static void Save(const char* name, std::pair<bool, std::string>* out) {
    const char* v = std::getenv(name);
    *out = {v != nullptr, v != nullptr ? v : ""};
  }
  static void Restore(const char* name, const std::pair<bool, std::string>& v) {
    if (v.first)
      setenv(name, v.second.c_str(), 1);
    else
      unsetenv(name);
  }

  fs::path Cache() const { return root_ / "home/.cache/citymatch/weights"; }

  static void Touch(const fs::path& p, const std::string& text = "x") {
    std::ofstream(p, std::ios::binary) << text;
  }

  fs::path root_;
  std::pair<bool, std::string> home_, env_;
};

TEST(WeightManifest, IsComplete) {
  std::set<std::string> names;
  for (const WeightInfo& info : WeightManifest()) {
    SCOPED_TRACE(info.name);
    EXPECT_TRUE(names.insert(info.name).second) << "duplicate";
    EXPECT_FALSE(info.file.empty());
    EXPECT_TRUE(info.url.rfind("http", 0) == 0) << info.url;
    EXPECT_FALSE(info.licence.empty());
    EXPECT_TRUE(info.sha256.empty() || info.sha256.size() == 64);
    for (const auto& r : info.reconstructions) {
      EXPECT_EQ(r.sha256.size(), 64u);
      EXPECT_FALSE(r.fidelity.empty());
    }
  }
  for (const char* n :
       {"superpoint", "disk", "aliked-n16", "aliked-n16rot", "aliked-t16", "aliked-n32", "xfeat",
        "lighterglue", "superpoint-lightglue", "disk-lightglue", "aliked-lightglue",
        "superglue-outdoor", "superglue-indoor", "loftr-outdoor"}) {
    EXPECT_TRUE(names.count(n)) << n;
  }
  EXPECT_EQ(GetWeightInfo("superpoint").reconstructions.at(0).file, "superpoint_v1_approx.pth");
  EXPECT_THROW(GetWeightInfo("no-such-model"), Error);
}

TEST(Sha256, KnownVectors) {
  EXPECT_EQ(Sha256Hex(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(Sha256Hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(Sha256Hex("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  EXPECT_EQ(Sha256Hex(std::string(1000000, 'a')),
            "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
}

TEST_F(WeightsEnv, LookupOrder) {
  const auto dirs = WeightSearchDirs();
  ASSERT_EQ(dirs.size(), 3u);
  EXPECT_EQ(dirs[0], (root_ / "flag").string());
  EXPECT_EQ(dirs[1], (root_ / "env").string());
  EXPECT_EQ(dirs[2], Cache().string());

  EXPECT_FALSE(WeightsPresent("xfeat"));
  // The touched files are no real weights: a stand-in's name with other
  // bytes fails its checksum.
  SetAllowUnverifiedWeights(true);
  Touch(Cache() / "xfeat.pt");
  EXPECT_EQ(ResolveWeights("xfeat"), (Cache() / "xfeat.pt").string());
  Touch(root_ / "env" / "xfeat.pt");
  EXPECT_EQ(ResolveWeights("xfeat"), (root_ / "env" / "xfeat.pt").string());
  Touch(root_ / "flag" / "xfeat.pt");
  EXPECT_EQ(ResolveWeights("xfeat"), (root_ / "flag" / "xfeat.pt").string());
  EXPECT_TRUE(WeightsPresent("xfeat"));

  // In one folder the official name wins over a known reconstruction.
  Touch(root_ / "env" / "superpoint_v1_approx.pth");
  EXPECT_EQ(ResolveWeights("superpoint"), (root_ / "env" / "superpoint_v1_approx.pth").string());
  Touch(root_ / "env" / "superpoint_v1.pth");
  EXPECT_EQ(ResolveWeights("superpoint"), (root_ / "env" / "superpoint_v1.pth").string());
  SetAllowUnverifiedWeights(false);
}

TEST_F(WeightsEnv, MissingFileMessage) {
  try {
    ResolveWeights("superglue-outdoor");
    FAIL();
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("superglue_outdoor.pth"), std::string::npos) << what;
    for (const auto& d : WeightSearchDirs()) EXPECT_NE(what.find(d), std::string::npos) << what;
    EXPECT_NE(what.find(GetWeightInfo("superglue-outdoor").url), std::string::npos) << what;
  }
  const nlohmann::json entry = WeightsSummaryEntry("superglue-outdoor");
  EXPECT_EQ(entry["file"], "");
  EXPECT_EQ(entry["fidelity"], "missing");
}

TEST_F(WeightsEnv, SharedFilesMatchTheReadme) {
  if (!fs::exists(SharedWeights() + "/xfeat.pt"))
    FAIL() << "shared test data missing: "
           << "absent: " << SharedWeights() << "/xfeat.pt";
  EXPECT_EQ(Sha256File(SharedWeights() + "/aliked-n16.pth"),
            "5be8704840ed662d9d8c561bf7279c222092674e7eb05fd0feab94899e9d82f2");
  EXPECT_EQ(Sha256File(SharedWeights() + "/aliked-t16.pth"),
            "56782336919db220144a884e710e2b6af13b3b8f8da15b915a239078ab471085");
  EXPECT_EQ(Sha256File(SharedWeights() + "/superpoint_v1_approx.pth"),
            "0d85aa47e4dbaf23e03b0f7b77d33c3b070312490c55cae59e96650ee42ef7f1");
  EXPECT_EQ(Sha256File(SharedWeights() + "/xfeat.pt"),
            "771c4ea4172249ff67c41534bf3e777bb849e9043cbe7e58174907f09371f354");
  EXPECT_EQ(Sha256File(SharedWeights() + "/lighterglue_L3.pt"),
            "566f4f37d8ca1523186e5763993307506656bbc3217cc9babff2b4f844f53035");

  SetWeightsDir(SharedWeights());
  EXPECT_EQ(CheckWeights("aliked-n16").state, "ok");
  EXPECT_EQ(CheckWeights("superpoint").state, "reconstruction");
  EXPECT_EQ(CheckWeights("xfeat").state, "reconstruction");
  EXPECT_EQ(CheckWeights("lighterglue").state, "reconstruction");
  const nlohmann::json entry = WeightsSummaryEntry("superpoint");
  EXPECT_EQ(entry["file"], "superpoint_v1_approx.pth");
  EXPECT_EQ(entry["sha256"], "0d85aa47e4dbaf23e03b0f7b77d33c3b070312490c55cae59e96650ee42ef7f1");
  EXPECT_TRUE(entry["reconstruction"].get<bool>());
  EXPECT_NE(entry["fidelity"].get<std::string>().find("approximate"), std::string::npos);
  std::string report;
  EXPECT_EQ(WeightsVerify(&report), 0) << report;
  const std::string table = WeightsListTable();
  EXPECT_NE(table.find("reconstruction"), std::string::npos) << table;
  EXPECT_NE(table.find("missing"), std::string::npos) << table;
}

TEST_F(WeightsEnv, CorruptedCopyFailsVerify) {
  const std::string src = SharedWeights() + "/aliked-t16.pth";
  if (!fs::exists(src))
    FAIL() << "shared test data missing: "
           << "absent: " << src;
  const fs::path copy = root_ / "flag" / "aliked-t16.pth";
  fs::copy_file(src, copy);
  fs::permissions(copy, fs::perms::owner_write, fs::perm_options::add);
  std::string report;
  EXPECT_EQ(WeightsVerify(&report), 0) << report;
  {
    std::fstream f(copy, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(1000);
    f.put('\x5a');
  }
  EXPECT_EQ(CheckWeights("aliked-t16").state, "mismatch");
  EXPECT_NE(WeightsVerify(&report), 0);
  EXPECT_NE(report.find("aliked-t16: mismatch"), std::string::npos) << report;
  // A file without an official checksum is unverified, not a failure.
  Touch(root_ / "flag" / "superglue_indoor.pth");
  EXPECT_EQ(CheckWeights("superglue-indoor").state, "unverified");
}

// A writable copy of a shared weight file in the --weights-dir folder, with
// one byte changed when `flip`.
void CopyShared(const std::string& file, const fs::path& to, bool flip) {
  const std::string src = SharedWeights() + "/" + file;
  ASSERT_TRUE(fs::exists(src)) << "shared test data missing: absent: " << src;
  fs::copy_file(src, to, fs::copy_options::overwrite_existing);
  fs::permissions(to, fs::perms::owner_write, fs::perm_options::add);
  if (flip) {
    std::fstream f(to, std::ios::in | std::ios::out | std::ios::binary);
    f.seekg(5000);
    const char c = static_cast<char>(f.get());
    f.seekp(5000);
    f.put(static_cast<char>(c ^ 0x20));
  }
}

TEST_F(WeightsEnv, ChecksumMismatchIsRefusedUnlessAllowed) {
  const fs::path copy = root_ / "flag" / "aliked-t16.pth";
  CopyShared("aliked-t16.pth", copy, /*flip=*/true);
  const std::string actual = Sha256File(copy.string());
  const std::string expected = GetWeightInfo("aliked-t16").sha256;
  ASSERT_NE(actual, expected);
  const std::string what = ErrorOf([] { ResolveWeights("aliked-t16"); });
  EXPECT_NE(what.find(copy.string()), std::string::npos) << what;
  EXPECT_NE(what.find("expected " + expected), std::string::npos) << what;
  EXPECT_NE(what.find("sha256 " + actual), std::string::npos) << what;
  EXPECT_NE(what.find("--allow-unverified-weights"), std::string::npos) << what;

  SetAllowUnverifiedWeights(true);
  EXPECT_EQ(ResolveWeights("aliked-t16"), copy.string());
  SetAllowUnverifiedWeights(false);
  const nlohmann::json list = UnverifiedWeightsSummary({"aliked-n16", "aliked-t16"});
  ASSERT_EQ(list.size(), 1u) << list.dump();
  EXPECT_EQ(list[0]["name"], "aliked-t16");
  EXPECT_EQ(list[0]["file"], "aliked-t16.pth");
  EXPECT_EQ(list[0]["sha256"], actual);
  EXPECT_EQ(list[0]["state"], "mismatch");
  EXPECT_EQ(list[0]["expected"], nlohmann::json::array({expected}));

  // The intact file is accepted again (the checksum cache sees the change).
  CopyShared("aliked-t16.pth", copy, /*flip=*/false);
  EXPECT_EQ(ResolveWeights("aliked-t16"), copy.string());
  EXPECT_TRUE(UnverifiedWeightsSummary({"aliked-t16"}).empty());
}

TEST_F(WeightsEnv, DamagedStandInIsAMismatch) {
  // superpoint_v1_approx.pth is only ever the known stand-in, so its
  // checksum is known even though the official file's is not.
  const fs::path copy = root_ / "flag" / "superpoint_v1_approx.pth";
  CopyShared("superpoint_v1_approx.pth", copy, /*flip=*/true);
  EXPECT_EQ(CheckWeights("superpoint").state, "mismatch");
  const std::string what = ErrorOf([] { ResolveWeights("superpoint"); });
  EXPECT_NE(what.find(GetWeightInfo("superpoint").reconstructions[0].sha256), std::string::npos)
      << what;
  std::string report;
  EXPECT_NE(WeightsVerify(&report), 0);
  EXPECT_NE(report.find("superpoint: mismatch"), std::string::npos) << report;
}

TEST_F(WeightsEnv, UnknownChecksumIsUsedButListed) {
  // No checksum is known for the official SuperGlue file: it cannot be
  // refused, but the summary says it was not verified.
  Touch(root_ / "flag" / "superglue_indoor.pth", "not verified");
  EXPECT_EQ(ResolveWeights("superglue-indoor"), (root_ / "flag" / "superglue_indoor.pth").string());
  const nlohmann::json list = UnverifiedWeightsSummary({"superglue-indoor", "superglue-outdoor"});
  ASSERT_EQ(list.size(), 1u) << list.dump();
  EXPECT_EQ(list[0]["state"], "unverified");
  EXPECT_TRUE(list[0]["expected"].empty());
  // xfeat.pt is both the official name (checksum unknown) and the stand-in's:
  // a changed copy may be the official release, so it is unverified too.
  CopyShared("xfeat.pt", root_ / "flag" / "xfeat.pt", /*flip=*/true);
  EXPECT_EQ(CheckWeights("xfeat").state, "unverified");
  EXPECT_NO_THROW(ResolveWeights("xfeat"));
}

TEST_F(WeightsEnv, SharedFilesAreVerified) {
  SetWeightsDir(SharedWeights());
  for (const char* name : {"aliked-n16", "aliked-t16", "superpoint", "xfeat", "lighterglue"}) {
    EXPECT_NO_THROW(ResolveWeights(name)) << name;
  }
  EXPECT_TRUE(
      UnverifiedWeightsSummary({"aliked-n16", "aliked-t16", "superpoint", "xfeat", "lighterglue"})
          .empty());
  // Missing files are not "used unverified".
  EXPECT_TRUE(UnverifiedWeightsSummary({"disk", "loftr-outdoor"}).empty());
}

TEST_F(WeightsEnv, FetchWithoutNetworkFailsCleanly) {
  // The download goes to the first search folder; with no network (tests
  // must not need one) curl fails and nothing is left behind.
  const std::string path = std::getenv("PATH") != nullptr ? std::getenv("PATH") : "";
  setenv("PATH", "/nonexistent", 1);  // no curl at all: the same clean error
  EXPECT_THROW(WeightsFetch("superglue-indoor"), Error);
  setenv("PATH", path.c_str(), 1);
  EXPECT_TRUE(fs::is_empty(root_ / "flag"));
}

}  // namespace
}  // namespace citymatch
