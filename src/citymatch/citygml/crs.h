#pragma once

#include <Eigen/Core>
#include <memory>
#include <string>

#include "citymatch/citygml/city_model.h"

namespace citymatch {

// Turns the srsName / referenceSystem spellings found in CityGML and CityJSON
// into a PROJ-readable name: "EPSG:25832", "urn:ogc:def:crs:EPSG::25832",
// "http(s)://www.opengis.net/def/crs/EPSG/0/25832" -> "EPSG:25832";
// compound URNs ("urn:ogc:def:crs,crs:EPSG::25832,crs:EPSG::7837") ->
// "EPSG:25832+7837". Anything else is returned unchanged (PROJ may still
// know it); empty stays empty.
std::string NormalizeCrsName(const std::string& srs_name);

// True when PROJ can build a CRS from the name.
bool IsKnownCrs(const std::string& crs);

// Transforms coordinates between two CRSs with PROJ, in double precision.
// Input follows the source CRS's authority axis order, because that is the
// order GML stores (EPSG:6697: latitude, longitude, height). Output is always
// easting/longitude first, northing/latitude second, height third (the
// world convention of citymatch), whatever the target's authority order
// (EPSG:6677 is northing, easting). `height_offset` (m) is added to the
// output height, for height-system differences PROJ does not model.
class CrsTransform {
 public:
  // Throws Error naming both CRSs when either is unknown or no
  // transformation exists.
  CrsTransform(const std::string& source_crs, const std::string& target_crs,
               double height_offset = 0.0);
  ~CrsTransform();
  CrsTransform(const CrsTransform&) = delete;
  CrsTransform& operator=(const CrsTransform&) = delete;

  // Throws Error when PROJ fails on the point (outside the CRS's domain).
  Eigen::Vector3d Apply(const Eigen::Vector3d& source) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Transforms every ring vertex of the model in place and sets model->crs to
// the target. A model without a CRS is left in its own coordinates with a
// warning (appended to model->warnings and logged).
void TransformModel(CityModel* model, const std::string& target_crs, double height_offset);

}  // namespace citymatch
