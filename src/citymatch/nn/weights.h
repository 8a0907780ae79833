#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace citymatch {

// A stand-in file that is accepted in place of the official one (see
// ../shared/weights/README.md): same format and key names, other values.
struct KnownReconstruction {
  std::string file;
  std::string sha256;
  std::string fidelity;  // one line: how it differs from the official file
};

// One pretrained model of the manifest.
struct WeightInfo {
  std::string name;    // e.g. "superpoint", "disk", "aliked-n16", "xfeat"
  std::string file;    // file name looked up in the weights folders
  std::string url;     // official download address
  std::string sha256;  // of the official file ("" when unknown)
  std::string licence;
  std::vector<std::string> expected_keys;            // a few keys a valid file must hold
  std::vector<KnownReconstruction> reconstructions;  // looked up after `file`
};

const std::vector<WeightInfo>& WeightManifest();
const WeightInfo& GetWeightInfo(const std::string& name);  // Error for an unknown name

// Folders searched, in order: --weights-dir (SetWeightsDir), $CITYMATCH_WEIGHTS,
// ~/.cache/citymatch/weights.
void SetWeightsDir(const std::string& dir);
std::vector<std::string> WeightSearchDirs();

// Path of the model's weight file; Error naming the file, every folder
// looked in and the URL when it is absent, and Error naming the file, the
// expected and the actual SHA-256 when it fails a known checksum ("mismatch"),
// unless SetAllowUnverifiedWeights(true) (then a warning). A file whose
// checksum is unknown ("unverified") is used with a warning.
std::string ResolveWeights(const std::string& name);

// --allow-unverified-weights: use files that fail their checksum.
void SetAllowUnverifiedWeights(bool allow);
bool AllowUnverifiedWeights();

// For summary.json's "unverified_weights": one {"name", "file", "sha256",
// "state" ("mismatch" or "unverified"), "expected"} per listed model whose
// file is present but not verified; an empty array when all are verified.
nlohmann::json UnverifiedWeightsSummary(const std::vector<std::string>& names);
bool WeightsPresent(const std::string& name);

// Lower-case hex SHA-256 of a file (Error when unreadable).
std::string Sha256File(const std::string& path);
std::string Sha256Hex(const std::string& bytes);

// What is known about the file ResolveWeights finds.
struct WeightStatus {
  std::string name;
  std::string path;    // "" when missing
  std::string sha256;  // of the file found
  // "missing", "ok" (official checksum matches), "unverified" (no official
  // checksum known), "reconstruction" (a known stand-in, checksum matches),
  // "mismatch" (neither the official nor a known stand-in checksum).
  std::string state;
  bool reconstruction = false;
  std::string fidelity;  // "official", the stand-in's description, ...
  // The checksums a file of this name is known to have (official and/or
  // stand-in); empty where the official file's checksum is unknown.
  std::vector<std::string> expected;
};
WeightStatus CheckWeights(const std::string& name);

// For the CLI: `citymatch weights list` (a table of every model),
// `citymatch weights verify` (returns non-zero when a present file fails its
// checksum and is no known stand-in; `report` gets one line per model) and
// `citymatch weights fetch NAME` (curl into the first search folder,
// checksum, atomic rename; Error without network).
std::string WeightsListTable();
int WeightsVerify(std::string* report);
void WeightsFetch(const std::string& name);

// {"name", "file", "sha256", "reconstruction", "fidelity"} of the weights a
// run used, for summary.json; "file" is "" and fidelity "missing" when absent.
nlohmann::json WeightsSummaryEntry(const std::string& name);

}  // namespace citymatch
