// Checkpoints built byte by byte: the zip container and the pickle of a
// one-tensor state_dict, with every number the reader must distrust (sizes,
// strides, offsets, element counts, CRCs) chosen by the test.
#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "citymatch/core/error.h"
#include "citymatch/core/test_paths.h"
#include "citymatch/nn/checkpoint.h"
#include "citymatch/nn/zip_archive.h"

namespace citymatch {
namespace {

namespace fs = std::filesystem;

void PutLe(std::string* out, uint64_t v, int n) {
  for (int k = 0; k < n; ++k) out->push_back(static_cast<char>((v >> (8 * k)) & 0xff));
}

// Pickle opcodes of protocol 2, as torch.save writes them.
std::string Str(const std::string& s) {
  std::string out = "X";
  PutLe(&out, s.size(), 4);
  return out + s;
}
std::string Int(int64_t v) {  // LONG1 with 8 bytes: any int64
  std::string out = "\x8a\x08";
  PutLe(&out, static_cast<uint64_t>(v), 8);
  return out;
}
std::string IntTuple(const std::vector<int64_t>& v) {
  std::string out = "(";
  for (int64_t x : v) out += Int(x);
  return out + "t";
}

struct TensorSpec {
  int64_t storage_numel = 6;
  int64_t offset = 0;
  std::vector<int64_t> sizes = {2, 3};
  std::vector<int64_t> strides = {3, 1};
};

// {"w": tensor} with one float storage "0".
std::string StateDictPickle(const TensorSpec& t) {
  std::string p = "\x80\x02}";
  p += Str("w");
  p += "ctorch._utils\n_rebuild_tensor_v2\n(";
  p += "(" + Str("storage") + "ctorch\nFloatStorage\n" + Str("0") + Str("cpu") +
       Int(t.storage_numel) + "tQ";
  p += Int(t.offset) + IntTuple(t.sizes) + IntTuple(t.strides);
  p += "\x89"
       "ccollections\nOrderedDict\n)R";
  p += "tRs.";
  return p;
}

// A stored (uncompressed) zip as torch.save writes it; `crc_of` gives the
// CRC recorded for an entry (the true one unless a test changes it).
struct ZipEntry {
  std::string name;
  std::string data;
  bool wrong_crc = false;
  int64_t size_delta = 0;  // added to the recorded compressed size
};

std::string BuildZip(const std::vector<ZipEntry>& entries) {
  std::string out, cd;
  for (const ZipEntry& e : entries) {
    uint32_t crc = zip::Crc32(reinterpret_cast<const uint8_t*>(e.data.data()), e.data.size());
    if (e.wrong_crc) crc ^= 1;
    const uint64_t local = out.size();
    PutLe(&out, 0x04034b50, 4);
    PutLe(&out, 20, 2);  // version
    PutLe(&out, 0, 2);   // flags
    PutLe(&out, 0, 2);   // stored
    PutLe(&out, 0, 4);   // time, date
    PutLe(&out, crc, 4);
    PutLe(&out, e.data.size() + e.size_delta, 4);
    PutLe(&out, e.data.size(), 4);
    PutLe(&out, e.name.size(), 2);
    PutLe(&out, 0, 2);
    out += e.name + e.data;
    PutLe(&cd, 0x02014b50, 4);
    PutLe(&cd, 20, 2);
    PutLe(&cd, 20, 2);
    PutLe(&cd, 0, 2);
    PutLe(&cd, 0, 2);
    PutLe(&cd, 0, 4);
    PutLe(&cd, crc, 4);
    PutLe(&cd, e.data.size() + e.size_delta, 4);
    PutLe(&cd, e.data.size(), 4);
    PutLe(&cd, e.name.size(), 2);
    PutLe(&cd, 0, 2);  // extra
    PutLe(&cd, 0, 2);  // comment
    PutLe(&cd, 0, 2);  // disk
    PutLe(&cd, 0, 2);  // internal attributes
    PutLe(&cd, 0, 4);  // external attributes
    PutLe(&cd, local, 4);
    cd += e.name;
  }
  const uint64_t cd_offset = out.size();
  out += cd;
  PutLe(&out, 0x06054b50, 4);
  PutLe(&out, 0, 4);
  PutLe(&out, entries.size(), 2);
  PutLe(&out, entries.size(), 2);
  PutLe(&out, cd.size(), 4);
  PutLe(&out, cd_offset, 4);
  PutLe(&out, 0, 2);
  return out;
}

std::string FloatBytes(int n) {
  std::string out;
  for (int k = 0; k < n; ++k) {
    const float v = static_cast<float>(k);
    out.append(reinterpret_cast<const char*>(&v), sizeof(v));
  }
  return out;
}

std::vector<ZipEntry> Checkpoint(const TensorSpec& t, int stored_floats = 6) {
  return {{"archive/data.pkl", StateDictPickle(t)},
          {"archive/data/0", FloatBytes(stored_floats)},
          {"archive/version", "3\n"}};
}

class Crafted : public ::testing::Test {
 protected:
  std::string Write(const std::string& bytes) {
    path_ = (fs::temp_directory_path() /
             ("citymatch_crafted_" + std::to_string(::getpid()) + "_" +
              ::testing::UnitTest::GetInstance()->current_test_info()->name() + ".pth"))
                .string();
    std::ofstream(path_, std::ios::binary) << bytes;
    return path_;
  }
  void TearDown() override {
    if (!path_.empty()) fs::remove(path_);
  }
  // The Error message of reading `bytes`; fails the test when it reads.
  std::string ErrorOf(const std::string& bytes) {
    const std::string path = Write(bytes);
    try {
      ReadCheckpoint(path);
    } catch (const Error& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(path), std::string::npos) << what;
      return what;
    }
    ADD_FAILURE() << "read without an error";
    return "";
  }
  std::string path_;
};

constexpr int64_t kMax = std::numeric_limits<int64_t>::max();

TEST_F(Crafted, ValidCheckpointReads) {
  const StateDict sd = ReadCheckpoint(Write(BuildZip(Checkpoint(TensorSpec()))));
  ASSERT_EQ(sd.size(), 1u);
  const torch::Tensor& w = sd.at("w");
  EXPECT_EQ(w.sizes().vec(), (std::vector<int64_t>{2, 3}));
  EXPECT_EQ(w[1][2].item<float>(), 5.f);
  // A transposed view and a stride-0 (expanded) view are legitimate.
  TensorSpec t;
  t.strides = {1, 2};
  EXPECT_EQ(ReadCheckpoint(Write(BuildZip(Checkpoint(t)))).at("w")[1][2].item<float>(), 5.f);
  t.strides = {0, 0};
  t.sizes = {1000, 1000};
  EXPECT_EQ(ReadCheckpoint(Write(BuildZip(Checkpoint(t)))).at("w").numel(), 1000000);
}

TEST_F(Crafted, EntryWithWrongCrcIsNamed) {
  std::vector<ZipEntry> entries = Checkpoint(TensorSpec());
  entries[1].wrong_crc = true;
  const std::string what = ErrorOf(BuildZip(entries));
  EXPECT_NE(what.find("archive/data/0"), std::string::npos) << what;
  EXPECT_NE(what.find("CRC-32"), std::string::npos) << what;
}

TEST_F(Crafted, FlippedTensorByteFailsTheCrc) {
  std::string bytes = BuildZip(Checkpoint(TensorSpec()));
  // The first float's bytes follow data.pkl's local header and name.
  const size_t at = bytes.find("archive/data/0") + std::string("archive/data/0").size() + 1;
  bytes[at] ^= 0x40;
  const std::string what = ErrorOf(bytes);
  EXPECT_NE(what.find("archive/data/0 fails its CRC-32"), std::string::npos) << what;
}

TEST_F(Crafted, StoredEntryWithOtherCompressedSize) {
  std::vector<ZipEntry> entries = Checkpoint(TensorSpec());
  entries[1].size_delta = 8;
  EXPECT_NE(ErrorOf(BuildZip(entries)).find("compressed size"), std::string::npos);
}

TEST_F(Crafted, OverflowingReachIsAnError) {
  // (size - 1) * stride wraps int64 to a negative reach in the unchecked
  // sum, which would then pass a "last < numel" test.
  TensorSpec t;
  t.sizes = {int64_t{1} << 40, int64_t{1} << 40};
  t.strides = {int64_t{1} << 40, int64_t{1} << 40};
  EXPECT_NE(ErrorOf(BuildZip(Checkpoint(t))).find("too large"), std::string::npos);
  t.sizes = {3};
  t.strides = {kMax / 2 + 1};  // 2 * 2^62 = 2^63
  EXPECT_NE(ErrorOf(BuildZip(Checkpoint(t))).find("too large"), std::string::npos);
  t.sizes = {2};
  t.strides = {kMax};
  t.offset = 1;
  EXPECT_NE(ErrorOf(BuildZip(Checkpoint(t))).find("too large"), std::string::npos);
}

TEST_F(Crafted, OffsetNearInt64MaxIsAnError) {
  TensorSpec t;
  t.offset = kMax - 1;
  t.sizes = {3};
  t.strides = {1};
  EXPECT_NE(ErrorOf(BuildZip(Checkpoint(t))).find("too large"), std::string::npos);
  t.offset = kMax;
  t.sizes = {1};
  EXPECT_NE(ErrorOf(BuildZip(Checkpoint(t))).find("reaches past its storage"), std::string::npos);
}

TEST_F(Crafted, ElementCountOverflowIsAnError) {
  // Stride 0 keeps the reach inside the storage, but the view's element
  // count (2^80) does not fit in int64.
  TensorSpec t;
  t.sizes = {int64_t{1} << 40, int64_t{1} << 40};
  t.strides = {0, 0};
  EXPECT_NE(ErrorOf(BuildZip(Checkpoint(t))).find("too large"), std::string::npos);
}

TEST_F(Crafted, NegativeValuesAreErrors) {
  TensorSpec t;
  t.offset = -1;
  EXPECT_NE(ErrorOf(BuildZip(Checkpoint(t))).find("negative storage offset"), std::string::npos);
  t = TensorSpec();
  t.sizes = {-2, 3};
  EXPECT_NE(ErrorOf(BuildZip(Checkpoint(t))).find("negative size or stride"), std::string::npos);
  t = TensorSpec();
  t.strides = {3, -1};
  EXPECT_NE(ErrorOf(BuildZip(Checkpoint(t))).find("negative size or stride"), std::string::npos);
  t = TensorSpec();
  t.storage_numel = -6;
  EXPECT_NE(ErrorOf(BuildZip(Checkpoint(t))).find("bad storage size"), std::string::npos);
}

TEST_F(Crafted, StorageCountsBeyondTheEntry) {
  TensorSpec t;
  t.storage_numel = kMax;  // count * 4 bytes would wrap
  EXPECT_NE(ErrorOf(BuildZip(Checkpoint(t))).find("shorter than"), std::string::npos);
  t.storage_numel = 7;  // one more than stored
  EXPECT_NE(ErrorOf(BuildZip(Checkpoint(t))).find("shorter than"), std::string::npos);
  t = TensorSpec();
  t.sizes = {2, 4};  // reaches element 7 of 6
  EXPECT_NE(ErrorOf(BuildZip(Checkpoint(t))).find("reaches past its storage"), std::string::npos);
}

TEST_F(Crafted, TooManyDimensions) {
  TensorSpec t;
  t.sizes.assign(65, 1);
  t.strides.assign(65, 1);
  EXPECT_NE(ErrorOf(BuildZip(Checkpoint(t))).find("65 dimensions"), std::string::npos);
}

TEST_F(Crafted, DeeplyNestedPickleDoesNotOverflowTheStack) {
  // TUPLE1 200000 times: one byte per level. Destroying the result
  // recursively would exhaust the stack.
  const std::string legacy = "\x80\x02\x88" + std::string(200000, '\x85') + ".";
  EXPECT_NE(ErrorOf(legacy).find("magic number"), std::string::npos);
  std::vector<ZipEntry> entries = {{"archive/data.pkl", legacy}};
  EXPECT_NE(ErrorOf(BuildZip(entries)).find("not a state_dict"), std::string::npos);
}

// The CRC costs one pass over the file: measured on the biggest shared zip
// checkpoint (ReadCheckpoint's whole time is printed by RealWeights).
TEST(Crc32, CostOnTheBiggestSharedCheckpoint) {
  const std::string path = std::string(CITYMATCH_SHARED_DIR) + "/weights/aliked-n16.pth";
  ASSERT_TRUE(fs::exists(path)) << "shared test data missing: absent: " << path;
  std::ifstream in(path, std::ios::binary);
  const std::vector<uint8_t> bytes{std::istreambuf_iterator<char>(in),
                                   std::istreambuf_iterator<char>()};
  EXPECT_EQ(zip::Crc32(reinterpret_cast<const uint8_t*>("123456789"), 9), 0xCBF43926u);
  uint32_t crc = 0;
  const int repeat = 20;
  const auto start = std::chrono::steady_clock::now();
  for (int k = 0; k < repeat; ++k) crc ^= zip::Crc32(bytes.data(), bytes.size());
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count() /
      repeat;
  std::printf("[ timing   ] CRC-32 of %zu bytes: %.2f ms (%.0f MB/s)\n", bytes.size(), ms,
              bytes.size() / ms / 1e3);
  EXPECT_NE(crc, 1u);  // keeps the loop
}

}  // namespace
}  // namespace citymatch
