// CGAL's 2D polygon and 3D corefinement, kept out of the hot code like cgal_validate.cpp.
#include "geometry/outline_clip.h"

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_2.h>
#include <CGAL/Polygon_mesh_processing/corefinement.h>
#include <CGAL/Polygon_mesh_processing/triangulate_faces.h>
#include <CGAL/Surface_mesh.h>

#include <algorithm>
#include <cmath>
#include <map>

#include "core/error.h"

namespace PMP = CGAL::Polygon_mesh_processing;
using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_3;
using SurfaceMesh = CGAL::Surface_mesh<Point>;

namespace caustica {
namespace {

SurfaceMesh toSurfaceMesh(const TriMesh& m) {
  SurfaceMesh sm;
  std::vector<SurfaceMesh::Vertex_index> v;
  v.reserve(m.vertices.size());
  for (const Vec3& p : m.vertices) v.push_back(sm.add_vertex(Point(p.x, p.y, p.z)));
  for (const auto& t : m.triangles)
    if (sm.add_face(v[t[0]], v[t[1]], v[t[2]]) == SurfaceMesh::null_face())
      throw InternalError("outline: the solid is not a polygon mesh CGAL can cut");
  return sm;
}

/// The closed prism over `b` (counter-clockwise) from z0 to z1, outward; caps triangulated by
/// CGAL (triangulate_faces: a constrained Delaunay triangulation of each cap).
SurfaceMesh prism(const std::vector<Vec2>& b, double z0, double z1) {
  SurfaceMesh sm;
  const size_t n = b.size();
  std::vector<SurfaceMesh::Vertex_index> lo(n), hi(n);
  for (size_t i = 0; i < n; ++i) {
    lo[i] = sm.add_vertex(Point(b[i].x, b[i].y, z0));
    hi[i] = sm.add_vertex(Point(b[i].x, b[i].y, z1));
  }
  std::vector<SurfaceMesh::Vertex_index> top(hi), bottom(lo.rbegin(), lo.rend());
  sm.add_face(top);
  sm.add_face(bottom);
  for (size_t i = 0; i < n; ++i) {
    const size_t j = (i + 1) % n;
    sm.add_face(lo[i], lo[j], hi[j]);
    sm.add_face(lo[i], hi[j], hi[i]);
  }
  PMP::triangulate_faces(sm);
  return sm;
}

/// Distance from p to the polygon's boundary.
double distanceToBoundary(const std::vector<Vec2>& b, double x, double y) {
  double best = 1e300;
  for (size_t i = 0; i < b.size(); ++i) {
    const Vec2 &p = b[i], &q = b[(i + 1) % b.size()];
    const double dx = q.x - p.x, dy = q.y - p.y, len2 = dx * dx + dy * dy;
    const double t = len2 > 0 ? std::clamp(((x - p.x) * dx + (y - p.y) * dy) / len2, 0.0, 1.0) : 0;
    best = std::min(best, std::hypot(x - p.x - t * dx, y - p.y - t * dy));
  }
  return best;
}

}  // namespace

bool polygonIsSimple(const std::vector<Vec2>& points, std::string* why) {
  CGAL::Polygon_2<Kernel> poly;
  for (const Vec2& p : points) poly.push_back(Kernel::Point_2(p.x, p.y));
  if (poly.is_simple()) return true;
  if (why) *why = "its edges cross or touch each other (not a simple polygon)";
  return false;
}

TriMesh clipToOutline(const TriMesh& solid, const std::vector<std::vector<Vec2>>& rings) {
  CAUSTICA_CHECK(!rings.empty(), "an outline has a boundary");
  for (const std::vector<Vec2>& r : rings)
    CAUSTICA_CHECK(r.size() >= 3, "an outline's rings have at least three points");
  const Box3 box = boundingBox(solid);
  const double margin = 1.0 + 0.01 * box.magnitude();
  SurfaceMesh a = toSurfaceMesh(solid);
  SurfaceMesh b = prism(rings[0], box.lo.z - margin, box.hi.z + margin);
  SurfaceMesh out;
  if (!PMP::corefine_and_compute_intersection(a, b, out))
    throw InternalError("outline: CGAL's corefinement could not cut the solid to the outline");
  for (size_t k = 1; k < rings.size(); ++k) {  // the holes
    SurfaceMesh hole = prism(rings[k], box.lo.z - margin, box.hi.z + margin);
    SurfaceMesh cut;
    if (!PMP::corefine_and_compute_difference(out, hole, cut))
      throw InternalError("outline: CGAL's corefinement could not cut a hole of the outline");
    out = std::move(cut);
  }
  TriMesh m;
  std::map<SurfaceMesh::Vertex_index, uint32_t> index;
  for (SurfaceMesh::Vertex_index v : out.vertices()) {
    index[v] = uint32_t(m.vertices.size());
    const Point& p = out.point(v);
    m.vertices.push_back({p.x(), p.y(), p.z()});
  }
  const double tol = 1e-6 * std::max(1.0, box.magnitude());
  for (SurfaceMesh::Face_index f : out.faces()) {
    std::array<uint32_t, 3> t{};
    int k = 0;
    for (SurfaceMesh::Vertex_index v : CGAL::vertices_around_face(out.halfedge(f), out))
      if (k < 3) t[k++] = index[v];
    CAUSTICA_CHECK(k == 3, "corefinement returns triangles");
    m.triangles.push_back(t);
    const Vec3 &p0 = m.vertices[t[0]], &p1 = m.vertices[t[1]], &p2 = m.vertices[t[2]];
    const Vec3 n = cross(p1 - p0, p2 - p0);
    const double len = length(n), nz = len > 0 ? n.z / len : 0;
    const Vec3 c = (p0 + p1 + p2) / 3.0;
    double to_outline = 1e300;
    for (const std::vector<Vec2>& r : rings)
      to_outline = std::min(to_outline, distanceToBoundary(r, c.x, c.y));
    const bool on_side = to_outline < tol ||
                         std::abs(std::abs(c.x) - 0.5 * (box.hi.x - box.lo.x)) < tol ||
                         std::abs(std::abs(c.y) - 0.5 * (box.hi.y - box.lo.y)) < tol;
    Face kind = Face::Front;
    if (nz < -1e-6)
      kind = Face::Back;
    else if (std::abs(nz) <= 1e-6)
      kind = on_side ? Face::Side : Face::Wall;
    m.faces.push_back(kind);
  }
  return m;
}

}  // namespace caustica
