// Cutting a solid to the object's outline, with CGAL: the polygon is checked simple, and the
// solid intersected with the vertical prism over it (Polygon Mesh Processing's corefinement),
// so that the side follows the outline exactly, cut cells clipped, not stair-stepped.
#pragma once

#include <string>
#include <vector>

#include "core/mesh.h"
#include "core/vec.h"

namespace caustica {

/// Whether the polygon is simple (no two edges meet except neighbours at their shared point),
/// by CGAL's Polygon_2::is_simple; `why` says what is wrong when it is not.
bool polygonIsSimple(const std::vector<Vec2>& points, std::string* why = nullptr);

/// `solid` (closed, outward) intersected with the vertical prism over the counter-clockwise
/// simple polygon `rings[0]`, less the prisms over the holes `rings[1...]` (inside it, apart):
/// a closed, outward mesh whose triangles are tagged again (Side on the prisms' walls and the
/// solid's old sides, Back facing down, Wall for the other vertical ones, Front the rest).
/// Throws InternalError when CGAL cannot cut it.
TriMesh clipToOutline(const TriMesh& solid, const std::vector<std::vector<Vec2>>& rings);

}  // namespace caustica
