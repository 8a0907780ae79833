#include "citymatch/nn/weights.h"

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <set>
#include <sstream>

#include "citymatch/core/error.h"
#include "citymatch/core/log.h"

namespace citymatch {
namespace {

namespace fs = std::filesystem;

const char kMagicLeapLicence[] =
    "MagicLeap SuperPoint/SuperGlue licence: non-commercial academic research only";

// Release folders: a model's URL is its folder followed by its file name.
const char kMagicLeap[] =
    "https://github.com/magicleap/SuperGluePretrainedNetwork/raw/master/models/weights/";
const char kDisk[] = "https://raw.githubusercontent.com/cvlab-epfl/disk/master/";
const char kAliked[] = "https://github.com/Shiaoming/ALIKED/raw/main/models/";
const char kXfeat[] = "https://github.com/verlab/accelerated_features/raw/main/weights/";
const char kLightGlue[] = "https://github.com/cvg/LightGlue/releases/download/v0.1_arxiv/";
// The official LoFTR release is a Google Drive folder that curl cannot
// fetch; kornia's mirror serves the same Lightning checkpoint.
const char kLoftr[] = "http://cmp.felk.cvut.cz/~mishkdmy/models/";

// A manifest entry as plain data; unused key slots and an absent stand-in
// (file == nullptr) are null.
struct ManifestRow {
  const char* name;
  const char* file;
  const char* folder;
  const char* sha256;
  const char* licence;
  const char* expected_keys[3];
  struct {
    const char* file;
    const char* sha256;
    const char* fidelity;
  } reconstruction;
};

// The two ALIKED files in ../shared/weights are byte-identical official
// copies, so their checksums are the official ones.
constexpr ManifestRow kExtractors[] = {
    {"superpoint",
     "superpoint_v1.pth",
     kMagicLeap,
     "",
     kMagicLeapLicence,
     {"conv1a.weight", "convPb.weight", "convDb.bias"},
     {"superpoint_v1_approx.pth",
      "0d85aa47e4dbaf23e03b0f7b77d33c3b070312490c55cae59e96650ee42ef7f1",
      "approximate: detector head convPa/convPb dequantised from uint8, the rest fp32 "
      "copies; about 2/3 of keypoints identical, descriptors exact"}},
    {"disk", "depth-save.pth", kDisk, "", "Apache-2.0", {}, {}},
    {"aliked-n16",
     "aliked-n16.pth",
     kAliked,
     "5be8704840ed662d9d8c561bf7279c222092674e7eb05fd0feab94899e9d82f2",
     "BSD-3-Clause",
     {"block1.conv1.weight", "desc_head.sf_conv.weight"},
     {}},
    {"aliked-n16rot",
     "aliked-n16rot.pth",
     kAliked,
     "",
     "BSD-3-Clause",
     {"block1.conv1.weight", "desc_head.sf_conv.weight"},
     {}},
    {"aliked-t16",
     "aliked-t16.pth",
     kAliked,
     "56782336919db220144a884e710e2b6af13b3b8f8da15b915a239078ab471085",
     "BSD-3-Clause",
     {"block1.conv1.weight", "desc_head.sf_conv.weight"},
     {}},
    {"aliked-n32",
     "aliked-n32.pth",
     kAliked,
     "",
     "BSD-3-Clause",
     {"block1.conv1.weight", "desc_head.sf_conv.weight"},
     {}},
    {"xfeat",
     "xfeat.pt",
     kXfeat,
     "",
     "Apache-2.0",
     {"skip1.1.weight", "keypoint_head.3.bias"},
     {"xfeat.pt", "771c4ea4172249ff67c41534bf3e777bb849e9043cbe7e58174907f09371f354",
      "reconstructed from a BatchNorm-folded ONNX export: same function up to fp32 "
      "rounding, other tensor values; fine_matcher.* absent (no semi-dense "
      "refinement)"}},
};

constexpr ManifestRow kMatchers[] = {
    {"lighterglue",
     "xfeat-lighterglue.pt",
     kXfeat,
     "",
     "Apache-2.0",
     {"matcher.input_proj.weight"},
     {"lighterglue_L3.pt", "566f4f37d8ca1523186e5763993307506656bbc3217cc9babff2b4f844f53035",
      "partial: 3 of 6 layers (bit-exact from an ONNX export), no token confidence, no "
      "extractor copy; use n_layers=3"}},
    {"superpoint-lightglue",
     "superpoint_lightglue.pth",
     kLightGlue,
     "",
     "Apache-2.0",
     {"posenc.Wr.weight"},
     {}},
    {"disk-lightglue",
     "disk_lightglue.pth",
     kLightGlue,
     "",
     "Apache-2.0",
     {"posenc.Wr.weight"},
     {}},
    {"aliked-lightglue",
     "aliked_lightglue.pth",
     kLightGlue,
     "",
     "Apache-2.0",
     {"posenc.Wr.weight"},
     {}},
    {"superglue-outdoor",
     "superglue_outdoor.pth",
     kMagicLeap,
     "",
     kMagicLeapLicence,
     {"bin_score", "final_proj.weight"},
     {}},
    {"superglue-indoor",
     "superglue_indoor.pth",
     kMagicLeap,
     "",
     kMagicLeapLicence,
     {"bin_score", "final_proj.weight"},
     {}},
    {"loftr-outdoor",
     "loftr_outdoor.ckpt",
     kLoftr,
     "",
     "Apache-2.0",
     {"state_dict.matcher.backbone.conv1.weight"},
     {}},
};

WeightInfo ToWeightInfo(const ManifestRow& row) {
  WeightInfo info;
  info.name = row.name;
  info.file = row.file;
  info.url = std::string(row.folder) + row.file;
  info.sha256 = row.sha256;
  info.licence = row.licence;
  for (const char* key : row.expected_keys) {
    if (key) info.expected_keys.push_back(key);
  }
  const auto& r = row.reconstruction;
  if (r.file) info.reconstructions.push_back({r.file, r.sha256, r.fidelity});
  return info;
}

std::vector<WeightInfo> BuildManifest() {
  std::vector<WeightInfo> m;
  for (const ManifestRow& row : kExtractors) m.push_back(ToWeightInfo(row));
  for (const ManifestRow& row : kMatchers) m.push_back(ToWeightInfo(row));
  return m;
}

std::string& WeightsDirFlag() {
  static std::string dir;
  return dir;
}

// ---------------------------------------------------------------------------
// SHA-256 (FIPS 180-4), kept here so checksums need no extra library.

class Sha256 {
 public:
  void Update(const uint8_t* p, size_t n) {
    total_ += n;
    while (n > 0) {
      const size_t take = std::min(n, size_t{64} - fill_);
      std::copy(p, p + take, block_.begin() + fill_);
      fill_ += take;
      p += take;
      n -= take;
      if (fill_ == 64) {
        Compress();
        fill_ = 0;
      }
    }
  }

  std::string HexDigest() {
    const uint64_t bits = total_ * 8;
    const uint8_t one = 0x80, zero = 0;
    Update(&one, 1);
    while (fill_ != 56) Update(&zero, 1);
    uint8_t len[8];
    for (int k = 0; k < 8; ++k) len[k] = static_cast<uint8_t>(bits >> (56 - 8 * k));
    Update(len, 8);
    static const char* digits = "0123456789abcdef";
    std::string out;
    for (uint32_t w : h_) {
      for (int k = 28; k >= 0; k -= 4) out += digits[(w >> k) & 15];
    }
    return out;
  }

 private:
  static uint32_t Rotr(uint32_t x, int n) { return (x >> n) | (x << (32 - n)); }

  void Compress() {
    static const uint32_t k[64] = {
        0x428a2f98, 0x71374491, 0xb5c0fbcf, 0xe9b5dba5, 0x3956c25b, 0x59f111f1, 0x923f82a4,
        0xab1c5ed5, 0xd807aa98, 0x12835b01, 0x243185be, 0x550c7dc3, 0x72be5d74, 0x80deb1fe,
        0x9bdc06a7, 0xc19bf174, 0xe49b69c1, 0xefbe4786, 0x0fc19dc6, 0x240ca1cc, 0x2de92c6f,
        0x4a7484aa, 0x5cb0a9dc, 0x76f988da, 0x983e5152, 0xa831c66d, 0xb00327c8, 0xbf597fc7,
        0xc6e00bf3, 0xd5a79147, 0x06ca6351, 0x14292967, 0x27b70a85, 0x2e1b2138, 0x4d2c6dfc,
        0x53380d13, 0x650a7354, 0x766a0abb, 0x81c2c92e, 0x92722c85, 0xa2bfe8a1, 0xa81a664b,
        0xc24b8b70, 0xc76c51a3, 0xd192e819, 0xd6990624, 0xf40e3585, 0x106aa070, 0x19a4c116,
        0x1e376c08, 0x2748774c, 0x34b0bcb5, 0x391c0cb3, 0x4ed8aa4a, 0x5b9cca4f, 0x682e6ff3,
        0x748f82ee, 0x78a5636f, 0x84c87814, 0x8cc70208, 0x90befffa, 0xa4506ceb, 0xbef9a3f7,
        0xc67178f2};
    uint32_t w[64];
    for (int t = 0; t < 16; ++t) {
      w[t] = (uint32_t{block_[4 * t]} << 24) | (uint32_t{block_[4 * t + 1]} << 16) |
             (uint32_t{block_[4 * t + 2]} << 8) | uint32_t{block_[4 * t + 3]};
    }
    for (int t = 16; t < 64; ++t) {
      const uint32_t s0 = Rotr(w[t - 15], 7) ^ Rotr(w[t - 15], 18) ^ (w[t - 15] >> 3);
      const uint32_t s1 = Rotr(w[t - 2], 17) ^ Rotr(w[t - 2], 19) ^ (w[t - 2] >> 10);
      w[t] = w[t - 16] + s0 + w[t - 7] + s1;
    }
    uint32_t a = h_[0], b = h_[1], c = h_[2], d = h_[3], e = h_[4], f = h_[5], g = h_[6], h = h_[7];
    for (int t = 0; t < 64; ++t) {
      const uint32_t t1 =
          h + (Rotr(e, 6) ^ Rotr(e, 11) ^ Rotr(e, 25)) + ((e & f) ^ (~e & g)) + k[t] + w[t];
      const uint32_t t2 = (Rotr(a, 2) ^ Rotr(a, 13) ^ Rotr(a, 22)) + ((a & b) ^ (a & c) ^ (b & c));
      h = g;
      g = f;
      f = e;
      e = d + t1;
      d = c;
      c = b;
      b = a;
      a = t1 + t2;
    }
    h_[0] += a;
    h_[1] += b;
    h_[2] += c;
    h_[3] += d;
    h_[4] += e;
    h_[5] += f;
    h_[6] += g;
    h_[7] += h;
  }

  std::array<uint32_t, 8> h_ = {0x6a09e667, 0xbb67ae85, 0x3c6ef372, 0xa54ff53a,
                                0x510e527f, 0x9b05688c, 0x1f83d9ab, 0x5be0cd19};
  std::array<uint8_t, 64> block_{};
  size_t fill_ = 0;
  uint64_t total_ = 0;
};

// Checksums are cached by path, size and modification time: summaries ask
// for them once per run and the files are megabytes.
std::string CachedSha256(const std::string& path) {
  static std::mutex mutex;
  static std::map<std::string, std::pair<std::string, std::string>> cache;
  std::error_code ec;
  const auto stamp = std::to_string(fs::file_size(path, ec)) + ":" +
                     std::to_string(fs::last_write_time(path, ec).time_since_epoch().count());
  {
    std::lock_guard<std::mutex> lock(mutex);
    auto it = cache.find(path);
    if (it != cache.end() && it->second.first == stamp) return it->second.second;
  }
  const std::string sha = Sha256File(path);
  std::lock_guard<std::mutex> lock(mutex);
  cache[path] = {stamp, sha};
  return sha;
}

// Candidate file names of a model, the official one first.
std::vector<std::string> FileNames(const WeightInfo& info) {
  std::vector<std::string> names = {info.file};
  for (const auto& r : info.reconstructions) {
    if (r.file != info.file) names.push_back(r.file);
  }
  return names;
}

std::string FindFile(const WeightInfo& info) {
  for (const std::string& dir : WeightSearchDirs()) {
    for (const std::string& file : FileNames(info)) {
      const fs::path p = fs::path(dir) / file;
      std::error_code ec;
      if (fs::is_regular_file(p, ec)) return p.string();
    }
  }
  return "";
}

// The checksums a file of this name is known to have. None where the name is
// the official one and the official checksum is unknown: a file that matches
// no stand-in may then be the genuine release.
std::vector<std::string> KnownChecksumsOf(const WeightInfo& info, const std::string& file_name) {
  if (file_name == info.file && info.sha256.empty()) return {};
  std::vector<std::string> out;
  if (file_name == info.file) out.push_back(info.sha256);
  for (const auto& r : info.reconstructions) {
    if (r.file == file_name) out.push_back(r.sha256);
  }
  return out;
}

std::atomic<bool> g_allow_unverified{false};

// One warning per file and checksum, however often a run resolves it.
void WarnOnce(const std::string& key, const std::string& message) {
  static std::mutex mutex;
  static std::set<std::string> warned;
  {
    std::lock_guard<std::mutex> lock(mutex);
    if (!warned.insert(key).second) return;
  }
  LogWarning(message);
}

std::string ExpectedList(const std::vector<std::string>& expected) {
  std::string out;
  for (const std::string& e : expected) out += (out.empty() ? "" : " or ") + e;
  return out;
}

std::string ShellQuote(const std::string& s) {
  std::string out = "'";
  for (char c : s) {
    if (c == '\'')
      out += "'\\''";
    else
      out += c;
  }
  return out + "'";
}

}  // namespace

const std::vector<WeightInfo>& WeightManifest() {
  static const std::vector<WeightInfo> manifest = BuildManifest();
  return manifest;
}

const WeightInfo& GetWeightInfo(const std::string& name) {
  for (const WeightInfo& info : WeightManifest()) {
    if (info.name == name) return info;
  }
  std::string known;
  for (const WeightInfo& info : WeightManifest()) known += (known.empty() ? "" : ", ") + info.name;
  ThrowError("unknown weights '" + name + "' (known: " + known + ")");
}

void SetWeightsDir(const std::string& dir) { WeightsDirFlag() = dir; }

std::vector<std::string> WeightSearchDirs() {
  std::vector<std::string> dirs;
  if (!WeightsDirFlag().empty()) dirs.push_back(WeightsDirFlag());
  const char* env = std::getenv("CITYMATCH_WEIGHTS");
  if (env != nullptr && *env != '\0') dirs.push_back(env);
  const char* home = std::getenv("HOME");
  if (home != nullptr && *home != '\0') {
    dirs.push_back((fs::path(home) / ".cache" / "citymatch" / "weights").string());
  }
  return dirs;
}

void SetAllowUnverifiedWeights(bool allow) { g_allow_unverified = allow; }
bool AllowUnverifiedWeights() { return g_allow_unverified; }

std::string ResolveWeights(const std::string& name) {
  const WeightInfo& info = GetWeightInfo(name);
  const std::string found = FindFile(info);
  if (!found.empty()) {
    const WeightStatus st = CheckWeights(name);
    if (st.state == "mismatch") {
      const std::string what = found + ": weights for " + name + " fail their checksum: sha256 " +
                               st.sha256 + ", expected " + ExpectedList(st.expected);
      if (!AllowUnverifiedWeights()) {
        ThrowError(what +
                   " (a damaged or different file; fetch it again with `citymatch weights "
                   "fetch " +
                   name + "`, or pass --allow-unverified-weights to use it anyway)");
      }
      WarnOnce(found + "|" + st.sha256,
               what + "; used anyway (--allow-unverified-weights), summaries say so");
    } else if (st.state == "unverified") {
      WarnOnce(found + "|" + st.sha256, found + ": weights for " + name +
                                            " cannot be verified (not a known stand-in, and no "
                                            "official checksum is recorded for " +
                                            fs::path(found).filename().string() + "; sha256 " +
                                            st.sha256 + ")");
    }
    return found;
  }
  std::string files = info.file;
  for (size_t k = 1; k < FileNames(info).size(); ++k) {
    files += " (or the known reconstruction " + FileNames(info)[k] + ")";
  }
  std::string dirs;
  for (const std::string& d : WeightSearchDirs()) dirs += (dirs.empty() ? "" : ", ") + d;
  ThrowError("weights for " + name + " missing: " + files + " is in none of [" + dirs +
             "] (--weights-dir, $CITYMATCH_WEIGHTS, ~/.cache/citymatch/weights); download " +
             info.url + " (citymatch weights fetch " + name + ")");
}

bool WeightsPresent(const std::string& name) { return !FindFile(GetWeightInfo(name)).empty(); }

std::string Sha256Hex(const std::string& bytes) {
  Sha256 sha;
  sha.Update(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size());
  return sha.HexDigest();
}

std::string Sha256File(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) ThrowInputError(path, 0, "cannot open for its checksum");
  Sha256 sha;
  std::vector<char> buf(1 << 20);
  while (in) {
    in.read(buf.data(), static_cast<std::streamsize>(buf.size()));
    sha.Update(reinterpret_cast<const uint8_t*>(buf.data()), static_cast<size_t>(in.gcount()));
  }
  if (in.bad()) ThrowInputError(path, 0, "read error while computing its checksum");
  return sha.HexDigest();
}

WeightStatus CheckWeights(const std::string& name) {
  const WeightInfo& info = GetWeightInfo(name);
  WeightStatus st;
  st.name = name;
  st.path = FindFile(info);
  if (st.path.empty()) {
    st.state = "missing";
    st.fidelity = "missing";
    return st;
  }
  st.sha256 = CachedSha256(st.path);
  st.expected = KnownChecksumsOf(info, fs::path(st.path).filename().string());
  if (!info.sha256.empty() && st.sha256 == info.sha256) {
    st.state = "ok";
    st.fidelity = "official";
    return st;
  }
  for (const auto& r : info.reconstructions) {
    if (st.sha256 == r.sha256) {
      st.state = "reconstruction";
      st.reconstruction = true;
      st.fidelity = "reconstruction (" + r.file + "): " + r.fidelity;
      return st;
    }
  }
  if (st.expected.empty()) {
    st.state = "unverified";
    st.fidelity = "unverified (no official checksum recorded)";
  } else {
    st.state = "mismatch";
    st.fidelity = "checksum mismatch";
  }
  return st;
}

std::string WeightsListTable() {
  // One row per model: state and file first (scripts read them), then the
  // official checksum, the folder the file was found in, the download
  // address and the licence (free text, last). Columns as wide as their
  // longest cell.
  std::vector<std::vector<std::string>> rows = {
      {"name", "state", "file", "sha256 (official)", "found in", "url", "licence"}};
  for (const WeightInfo& info : WeightManifest()) {
    const WeightStatus st = CheckWeights(info.name);
    const std::string file = st.path.empty() ? info.file : fs::path(st.path).filename().string();
    const std::string where = st.path.empty() ? "-" : fs::path(st.path).parent_path().string();
    rows.push_back({info.name, st.state, file, info.sha256.empty() ? "unknown" : info.sha256, where,
                    info.url, info.licence});
  }
  std::vector<size_t> width(rows.front().size(), 0);
  for (const auto& row : rows) {
    for (size_t c = 0; c < row.size(); ++c) width[c] = std::max(width[c], row[c].size());
  }
  std::ostringstream out;
  for (const auto& row : rows) {
    for (size_t c = 0; c < row.size(); ++c) {
      out << row[c];
      if (c + 1 < row.size()) out << std::string(width[c] - row[c].size() + 2, ' ');
    }
    out << "\n";
  }
  return out.str();
}

int WeightsVerify(std::string* report) {
  int failures = 0;
  std::ostringstream out;
  for (const WeightInfo& info : WeightManifest()) {
    const WeightStatus st = CheckWeights(info.name);
    out << info.name << ": " << st.state;
    if (!st.path.empty()) out << " " << st.path << " sha256 " << st.sha256;
    if (st.state == "mismatch") {
      ++failures;
      out << " (expected " << ExpectedList(st.expected) << ")";
    }
    out << "\n";
  }
  if (report != nullptr) *report = out.str();
  return failures == 0 ? 0 : 1;
}

void WeightsFetch(const std::string& name) {
  const WeightInfo& info = GetWeightInfo(name);
  const std::vector<std::string> dirs = WeightSearchDirs();
  if (dirs.empty()) ThrowError("weights fetch: no weights folder (set --weights-dir or HOME)");
  const fs::path dir = dirs.front();
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) ThrowError("weights fetch: cannot create " + dir.string() + ": " + ec.message());
  const fs::path target = dir / info.file;
  // The partial download lives beside the target so the final rename is
  // atomic (same file system) and readers never see half a file.
  const fs::path tmp = dir / (info.file + ".part." + std::to_string(::getpid()));
  const std::string cmd = "curl -fsSL --retry 2 --connect-timeout 20 -o " +
                          ShellQuote(tmp.string()) + " " + ShellQuote(info.url) + " 2>&1";
  const int status = std::system(cmd.c_str());
  if (status != 0 || !fs::is_regular_file(tmp, ec)) {
    fs::remove(tmp, ec);
    // system() returns a wait status: curl's own exit code is inside it
    // (6: host not found; 127 from the shell: no curl).
    const std::string how = status == -1        ? "could not start a shell"
                            : WIFEXITED(status) ? "curl exit " + std::to_string(WEXITSTATUS(status))
                            : WIFSIGNALED(status)
                                ? "curl killed by signal " + std::to_string(WTERMSIG(status))
                                : "curl failed";
    ThrowError("weights fetch " + name + ": download of " + info.url + " failed (" + how +
               "; no network or curl missing?). Download it by hand into " + dir.string());
  }
  const std::string sha = Sha256File(tmp.string());
  if (!info.sha256.empty() && sha != info.sha256) {
    fs::remove(tmp, ec);
    ThrowError("weights fetch " + name + ": checksum of " + info.url + " is " + sha +
               ", expected " + info.sha256 + "; file discarded");
  }
  fs::rename(tmp, target, ec);
  if (ec) {
    fs::remove(tmp, ec);
    ThrowError("weights fetch " + name + ": cannot move the download to " + target.string());
  }
}

nlohmann::json UnverifiedWeightsSummary(const std::vector<std::string>& names) {
  nlohmann::json list = nlohmann::json::array();
  for (const std::string& name : names) {
    const WeightStatus st = CheckWeights(name);
    if (st.state != "mismatch" && st.state != "unverified") continue;
    list.push_back({{"name", name},
                    {"file", fs::path(st.path).filename().string()},
                    {"sha256", st.sha256},
                    {"state", st.state},
                    {"expected", st.expected}});
  }
  return list;
}

nlohmann::json WeightsSummaryEntry(const std::string& name) {
  const WeightStatus st = CheckWeights(name);
  return {{"name", name},
          {"file", st.path.empty() ? "" : fs::path(st.path).filename().string()},
          {"sha256", st.sha256},
          {"reconstruction", st.reconstruction},
          {"fidelity", st.fidelity}};
}

}  // namespace citymatch
