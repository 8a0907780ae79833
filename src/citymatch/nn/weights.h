#pragma once

#include <string>
#include <vector>

namespace citymatch {

// One pretrained model of the manifest.
struct WeightInfo {
  std::string name;        // e.g. "superpoint", "disk-depth", "aliked-n16", "xfeat"
  std::string file;        // file name looked up in the weights folders
  std::string url;         // official download address
  std::string sha256;      // of the official file ("" when unknown)
  std::string licence;
  std::vector<std::string> expected_keys;  // a few keys a valid file must hold
};

const std::vector<WeightInfo>& WeightManifest();
const WeightInfo& GetWeightInfo(const std::string& name);  // Error for an unknown name

// Folders searched, in order: --weights-dir (SetWeightsDir), $CITYMATCH_WEIGHTS,
// ~/.cache/citymatch/weights.
void SetWeightsDir(const std::string& dir);
std::vector<std::string> WeightSearchDirs();

// Path of the model's weight file; Error naming the file, every folder
// looked in and the URL when it is absent.
std::string ResolveWeights(const std::string& name);
bool WeightsPresent(const std::string& name);

}  // namespace citymatch
