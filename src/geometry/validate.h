// Mesh validity as CGAL's Polygon Mesh Processing sees it. CGAL types stay in cgal_validate.cpp.
#pragma once

#include <cstddef>
#include <string>

#include "core/mesh.h"

namespace caustica {

struct MeshCheck {
  double seconds = 0;  ///< time the check took (set by callers that time it)
  size_t vertices = 0, triangles = 0;
  bool polygon_mesh = false;  ///< the triangles form a combinatorial 2-manifold (CGAL soup test)
  size_t non_manifold_edges = 0;  ///< edges shared by more than two triangles
  /// The soup was not a polygon mesh: CGAL's orient_polygon_soup made it one (duplicating
  /// non-manifold edges and vertices) before the counts below were taken.
  bool analysed_after_orienting = false;
  Box3 bounds;
  bool closed = false;  ///< no border edges
  size_t border_edges = 0;
  size_t non_manifold_vertices = 0;
  bool manifold = false;          ///< 2-manifold at every edge and vertex
  bool outward = false;           ///< closed and oriented outward
  size_t self_intersections = 0;  ///< intersecting pairs of faces (0 when none; capped)
  bool self_intersection_capped = false;
  size_t degenerate_faces = 0;  ///< zero-area triangles (exact predicates)
  size_t components = 0;
  double volume_mm3 = 0;  ///< signed, when closed
  double area_mm2 = 0;

  /// True when the mesh is one valid solid: closed, manifold, outward, no self-intersection,
  /// no degenerate face, one connected part, volume > 0.
  bool validSolid() const {
    return polygon_mesh && closed && manifold && outward && self_intersections == 0 &&
           degenerate_faces == 0 && components == 1 && volume_mm3 > 0;
  }
  /// The first problem in words, or "" when validSolid().
  std::string problem() const;
};

struct CheckOptions {
  size_t max_self_intersections = 1000;  ///< stop counting intersecting pairs after this many
  /// Self-intersections tile by tile, about this many faces to a tile in plan: the same pairs
  /// as one call of CGAL's test on the whole mesh, in half the time or less (16000 was the
  /// fastest on the 256² single-pattern solid). 0: that one call, CGAL's parallel variant.
  size_t tile_faces = 16000;
  /// A closed polygon mesh's halfedges set straight from its triangles (one sort of its edges,
  /// a walk about every vertex); false: CGAL's is_polygon_soup_a_polygon_mesh and
  /// polygon_soup_to_polygon_mesh, as for every other soup. The same mesh either way (tested).
  bool direct_build = true;
};

/// Checks `mesh` with CGAL (exact predicates, Epick kernel).
MeshCheck checkMesh(const TriMesh& mesh, const CheckOptions& opts = {});

/// Whether the triangles are a consistently oriented polygon mesh (CGAL's precondition for
/// building a Surface_mesh): `fast` is checkMesh's sorted-array test, which may say no where
/// CGAL would say yes but never the other way round (then checkMesh asks CGAL); otherwise
/// CGAL's is_polygon_soup_a_polygon_mesh. For tests and benchmarks.
bool soupIsPolygonMesh(const TriMesh& mesh, bool fast);

/// For tests: what the direct build of a closed polygon mesh (CheckOptions::direct_build) makes
/// of `mesh`, against CGAL's polygon_soup_to_polygon_mesh. Declined: the direct build refused
/// the soup (CGAL's functions judge it then); Agrees: both meshes pass Surface_mesh::is_valid
/// and have the same vertices, the same faces (each one's vertex cycle) and the same halfedge
/// around every vertex's fan; Differs: anything else (or CGAL refused what it accepted).
enum class DirectBuild { Declined, Agrees, Differs };
DirectBuild directBuildAgainstCgal(const TriMesh& mesh);

}  // namespace caustica
