// The planar regions of a solid: edge-connected triangles of one class (facet, wall, side, back)
// that lie in one plane. A faceted caustic object is a polyhedron; its triangles are only one
// way to cut its planar faces. The regions are what a B-rep (STEP) writes as faces, and what a
// better triangulation (geometry/retriangulate.h) re-cuts without changing the shape.
#pragma once

#include <cstdint>
#include <vector>

#include "core/mesh.h"

namespace caustica {

struct PlanarRegion {
  Face face = Face::Front;
  Vec3 normal;    ///< unit, outward (area-weighted over the region's triangles)
  Vec3 centroid;  ///< mean of the boundary vertices, on the plane to the region's tolerance
  /// Boundary loops of vertex indices, in the triangles' orientation (counter-clockwise seen
  /// from outside): loops[0] is the outer loop, the others are holes.
  std::vector<std::vector<uint32_t>> loops;
  std::vector<uint32_t> triangles;  ///< indices into the mesh's triangles
};

struct RegionOptions {
  /// Largest distance (mm) of a vertex from its region's plane: a triangle joins its
  /// neighbour's region only when all its vertices are this close to the region's first
  /// triangle's plane (float32 rounding of a planar facet stays two orders of magnitude below).
  double plane_tolerance_mm = 1e-5;
};

/// Splits a closed, 2-manifold, consistently oriented mesh (every edge shared by two
/// triangles) into planar regions; throws InternalError for a mesh that is not one.
std::vector<PlanarRegion> planarRegions(const TriMesh& mesh, const RegionOptions& opts = {});

/// Triangle quality of a mesh: count, smallest angle and largest aspect ratio (longest edge
/// squared over twice the area), degenerate triangles left out of both.
struct TriangleQuality {
  size_t triangles = 0;
  double min_angle_deg = 180;
  double max_aspect_ratio = 0;
  size_t degenerate = 0;
};
TriangleQuality triangleQuality(const TriMesh& mesh);

}  // namespace caustica
