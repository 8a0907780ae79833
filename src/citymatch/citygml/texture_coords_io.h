#pragma once

#include <map>
#include <nlohmann/json.hpp>
#include <string>

#include "citymatch/citygml/texture_mapping.h"

namespace citymatch {

// texture_coords.json, the seed's per-texture ring file, keyed by texture
// basename: { basename: {"st": "s t s t ...", "xyz": "X Y Z X Y Z ..."} },
// numbers as space-separated strings so no JSON library rounds them.

// Errors name the file and the entry (with its line): malformed JSON, a
// key twice (two entries of one texture, or "st" twice in one), missing
// keys, non-numeric or non-finite values, count mismatch (st vs xyz), fewer
// than three distinct vertices, zero-area (degenerate) ring, collinear
// texture coordinates. st outside [0, 1] is a warning, as in `citygml
// extract` (the rule is in texture_mapping.h).
std::map<std::string, TexturedFace> ReadTextureCoords(const std::string& json_file);
// Full precision, entries in key order, 4-space indent.
std::string FormatTextureCoords(const std::map<std::string, TexturedFace>& faces);

// The file as parsed JSON, unvalidated: entries copied from it keep the
// input's number strings exactly. Error naming the file for malformed JSON
// or a duplicate key.
nlohmann::json ReadRawTextureCoords(const std::string& json_file);

}  // namespace citymatch
