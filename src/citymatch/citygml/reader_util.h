#pragma once

// Helpers shared by the CityGML and CityJSON readers (city_model.cc).
#include <string>

#include "citymatch/citygml/city_model.h"

namespace citymatch {

// Texture URIs are relative to the model file's folder; file:// URLs and
// percent escapes (%20) occur in exports, backslashes in Windows ones.
std::string ResolveTexturePath(const std::string& model_file, const std::string& uri);

// Whether `path` (a resolved texture path) lies inside `folder` once both
// are made absolute and their symlinks and ".." resolved (as far as they
// exist): a texture reached through "../", an absolute path or a symlink
// leading out of the folder is outside.
bool PathInsideFolder(const std::string& folder, const std::string& path);

// Whole files are read into memory (and CityJSON into a DOM several times
// larger), so a file above these sizes is refused before reading, with an
// Error naming it, instead of exhausting memory.
constexpr unsigned long long kMaxCityGmlBytes = 4ull << 30;
constexpr unsigned long long kMaxCityJsonBytes = 1ull << 30;
// CityGML 3.0 is read into an element tree (xml_tree.h) of a few times the
// text's size.
constexpr unsigned long long kMaxCityGml3Bytes = 1ull << 30;
void CheckModelFileSize(const std::string& path, unsigned long long max_bytes);

// CityGML 3.0 (citygml3_reader.cc): `text` is the contents of `path`,
// already passed by CheckXmlIsSafe. ReadCityGml dispatches to it on the
// root element's namespace.
CityModel ReadCityGml3(const std::string& path, const std::string& text);

// Appends the warning to model->warnings and logs it.
void AddModelWarning(CityModel* model, const std::string& warning);

// Sets model->crs from model->srs_name, with a warning naming `path` when
// the name is empty (`srs_key` says where it was looked for) or unknown to
// PROJ.
void ResolveModelCrs(const std::string& path, const std::string& srs_key, CityModel* model);

}  // namespace citymatch
