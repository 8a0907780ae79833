#pragma once

// Helpers shared by the CityGML and CityJSON readers (city_model.cc).
#include <string>

#include "citymatch/citygml/city_model.h"

namespace citymatch {

// Texture URIs are relative to the model file's folder; file:// URLs and
// percent escapes (%20) occur in exports, backslashes in Windows ones.
std::string ResolveTexturePath(const std::string& model_file, const std::string& uri);

// Appends the warning to model->warnings and logs it.
void AddModelWarning(CityModel* model, const std::string& warning);

// Sets model->crs from model->srs_name, with a warning naming `path` when
// the name is empty (`srs_key` says where it was looked for) or unknown to
// PROJ.
void ResolveModelCrs(const std::string& path, const std::string& srs_key, CityModel* model);

}  // namespace citymatch
