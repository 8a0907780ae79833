// Candidate facades of localize: near the prior, looked up in the facade
// index, so a city model costs only the facades around the camera.
#include <Eigen/Dense>

#include "citymatch/citygml/texture_mapping.h"
#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/log.h"
#include "citymatch/geometry/polygon.h"
#include "citymatch/localization/localize_internal.h"

namespace citymatch {
namespace localize_internal {
namespace {

// Adds the facade when it is a candidate.
void Consider(const FacadeSet& facades, const LocalizeOptions& options, const std::string& name,
              const TexturedFace& face, Candidates* c) {
  ++c->facades_tested;
  if (!facades.image_paths.count(name)) return;
  const std::vector<Eigen::Vector3d> ring = OpenRing(face.xyz);
  if (options.has_prior && DistanceToPolygon(ring, options.prior_position) >
                               options.prior_radius_m + options.candidate_range_m) {
    return;
  }
  try {
    TextureMapping::Seed(face);
  } catch (const Error& e) {
    LogWarning(JoinPath(facades.root, "texture_coords.json") + ": facade '" + name +
               "' skipped (no texture mapping): " + e.what());
    return;
  }
  const Eigen::Vector3d normal = RingNormal(ring);
  // Facing: some point of the prior ball is on the facade's front side.
  if (options.has_prior && normal.dot(options.prior_position - ring[0]) < -options.prior_radius_m) {
    return;
  }
  c->names.push_back(name);
  c->normals.push_back(normal);
  c->points.push_back(ring[0]);
}

}  // namespace

Candidates SelectCandidates(const FacadeSet& facades, const LocalizeOptions& options,
                            CandidateSearch search) {
  Candidates c;
  if (!options.has_prior || search == CandidateSearch::kBruteForce) {
    for (const auto& [name, face] : facades.faces) Consider(facades, options, name, face, &c);
    return c;
  }
  const std::shared_ptr<const FacadeIndex> index = FacadeIndexOf(facades);
  // A polygon within the range has its box within it too; ascending
  // indices are name order, as the loop above.
  const std::vector<int> near =
      index->NearPoint(options.prior_position, options.prior_radius_m + options.candidate_range_m);
  for (int i : near) {
    const std::string& name = index->name(i);
    Consider(facades, options, name, facades.faces.at(name), &c);
  }
  return c;
}

}  // namespace localize_internal
}  // namespace citymatch
