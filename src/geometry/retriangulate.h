// A better triangulation of the same solid: each planar region (geometry/planar_regions.h)
// re-cut by CGAL's constrained Delaunay triangulation of its boundary loops. No vertex is
// added or moved, so the shape, the boundary between regions and every exported coordinate
// stay the same; vertices inside a region (fan centres) go, and the thin fan triangles with
// them. CGAL types stay in retriangulate.cpp.
#pragma once

#include <vector>

#include "core/mesh.h"
#include "geometry/planar_regions.h"

namespace caustica {

struct RetriangulationStats {
  size_t regions = 0;
  size_t regions_kept = 0;  ///< regions to re-cut left as they were (CGAL's disagreed)
  TriangleQuality before, after;
  bool used = true;  ///< false: the re-cut mesh failed a check and the original was kept
};

/// The mesh with every region's triangles but the back's replaced by the constrained Delaunay
/// triangulation of its loops (tags kept; unused vertices dropped, the others in their order;
/// the back keeps the builder's fan from its centre). A region whose
/// triangulation would not cover exactly its area (a loop that projects onto itself) keeps
/// its triangles.
/// `out_regions`, when given, receives the returned mesh's planar regions: `regions` in their
/// order, each with its new triangles and its loops in the new vertex indices (what
/// planarRegions would find again on the returned mesh, without the search).
TriMesh retriangulate(const TriMesh& mesh, const std::vector<PlanarRegion>& regions,
                      RetriangulationStats* stats = nullptr,
                      std::vector<PlanarRegion>* out_regions = nullptr);

}  // namespace caustica
