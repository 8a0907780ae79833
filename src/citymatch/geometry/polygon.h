#pragma once

#include <Eigen/Core>
#include <vector>

namespace citymatch {

// Rings are the vertex lists of planar polygons in world coordinates (CRS
// metres, ~1e6). A closed ring repeats vertex 0 at the end (CityGML), an
// open one does not (CityJSON, texture_coords.json may hold either). Every
// helper that sums or differences vertices works relative to vertex 0, so the
// large magnitudes cancel once and exactly.

// Closed: at least two vertices and the last equals the first exactly.
bool IsClosedRing(const std::vector<Eigen::Vector3d>& ring);
// The ring with its closing duplicate (first vertex repeated) when it has
// none, or unchanged.
std::vector<Eigen::Vector3d> ClosedRing(const std::vector<Eigen::Vector3d>& ring);
// The ring without its closing duplicate (exact equality), or unchanged.
std::vector<Eigen::Vector3d> OpenRing(const std::vector<Eigen::Vector3d>& ring);
// As OpenRing, but the last vertex counts as the closing duplicate when it
// lies closer than `tolerance` (m) to the first.
std::vector<Eigen::Vector3d> OpenRingWithin(const std::vector<Eigen::Vector3d>& ring,
                                            double tolerance);

// Mean of the points, accumulated relative to the first point so that 1e6
// magnitudes lose no digits; zero for no points.
Eigen::Vector3d CentroidOf(const std::vector<Eigen::Vector3d>& points);
// CentroidOf the open ring (every vertex counted once).
Eigen::Vector3d RingCentroid(const std::vector<Eigen::Vector3d>& ring);

// Unit normal of the ring by Newell's method; zero vector if degenerate
// (collinear or coincident vertices, allowing for the rounding of the stored
// absolute coordinates).
Eigen::Vector3d RingNormal(const std::vector<Eigen::Vector3d>& ring);
// Area (m^2) of the ring (Newell), open or closed.
double RingArea(const std::vector<Eigen::Vector3d>& ring);

// Largest distance (m) of a ring vertex from the plane through
// CentroidOf(ring) with the given normal; 0 for an empty ring or a zero
// normal. The ring is used as given (a closed ring counts vertex 0 twice).
double MaxPlaneDeviation(const std::vector<Eigen::Vector3d>& ring, const Eigen::Vector3d& normal);

// Proper crossings of non-adjacent edges, tested in the coordinate plane
// that the normal is most perpendicular to. Touching edges do not count.
bool RingSelfIntersects(const std::vector<Eigen::Vector3d>& ring, const Eigen::Vector3d& normal);

// Distance from p to the closest point of the planar polygon (its edges, or
// its inside when p projects into it); +inf for an empty ring.
double DistanceToPolygon(const std::vector<Eigen::Vector3d>& ring, const Eigen::Vector3d& p);

// Even-odd point-in-polygon test (crossing number); points on an edge may
// fall either way.
bool InsidePolygon2d(const std::vector<Eigen::Vector2d>& poly, const Eigen::Vector2d& p);

// Signed area (positive counter-clockwise in x right, y up) by the shoelace
// sum relative to vertex 0; 0 for fewer than three vertices.
double SignedArea2d(const std::vector<Eigen::Vector2d>& poly);
// The same sum about the coordinate origin. Rounds differently from
// SignedArea2d; kept for the callers whose outputs were computed this way
// (texture coordinates in [0, 1], image pixels), where no large offset occurs.
double SignedArea2dAboutOrigin(const std::vector<Eigen::Vector2d>& poly);

// Sutherland-Hodgman clip of a polygon in camera coordinates to z > near_z.
std::vector<Eigen::Vector3d> ClipPolygonNearPlane(const std::vector<Eigen::Vector3d>& poly,
                                                  double near_z);
// Sutherland-Hodgman clip of a 2D polygon to the box [x0, x1] x [y0, y1].
// Exact for a pinhole projection: the projection of a near-clipped planar
// polygon has straight edges, so clipping after projection equals projecting
// the frustum clip.
std::vector<Eigen::Vector2d> ClipPolygonToBox(std::vector<Eigen::Vector2d> poly, double x0,
                                              double y0, double x1, double y1);

}  // namespace citymatch
