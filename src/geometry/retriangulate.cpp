// Constrained Delaunay triangulation of each planar region, with CGAL's 2D triangulations.
// A region is projected onto the coordinate plane its normal is closest to (dropping one
// coordinate: exact, and orientation kept by swapping the other two where the normal points
// down that axis), its loops inserted as constraints, and the faces inside found by the
// nesting level of the constraints crossed from the infinite face.
#include "geometry/retriangulate.h"

#include <CGAL/Constrained_Delaunay_triangulation_2.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Triangulation_face_base_with_info_2.h>
#include <CGAL/Triangulation_vertex_base_with_info_2.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <optional>

namespace caustica {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Vb = CGAL::Triangulation_vertex_base_with_info_2<uint32_t, Kernel>;
using Fbb = CGAL::Triangulation_face_base_with_info_2<int, Kernel>;
using Fb = CGAL::Constrained_triangulation_face_base_2<Kernel, Fbb>;
using Tds = CGAL::Triangulation_data_structure_2<Vb, Fb>;
// Constraints never cross in a region's boundary: CGAL must not invent intersection points.
using Cdt = CGAL::Constrained_Delaunay_triangulation_2<
    Kernel, Tds, CGAL::No_constraint_intersection_requiring_constructions_tag>;
using Point2 = Kernel::Point_2;

/// The 2D coordinates of p in the coordinate plane closest to the plane of normal n, ordered
/// so that counter-clockwise about n stays counter-clockwise.
Point2 project(const Vec3& p, const Vec3& n) {
  const double ax = std::abs(n.x), ay = std::abs(n.y), az = std::abs(n.z);
  if (az >= ax && az >= ay) return n.z > 0 ? Point2(p.x, p.y) : Point2(p.y, p.x);
  if (ax >= ay) return n.x > 0 ? Point2(p.y, p.z) : Point2(p.z, p.y);
  return n.y > 0 ? Point2(p.z, p.x) : Point2(p.x, p.z);
}

/// Nesting level of every face: 0 outside, odd inside the region (CGAL's polygon example).
void markDomains(Cdt& cdt) {
  for (auto f = cdt.all_faces_begin(); f != cdt.all_faces_end(); ++f) f->info() = -1;
  std::vector<Cdt::Face_handle> frontier{cdt.infinite_face()}, next;
  for (int level = 0; !frontier.empty(); ++level) {
    next.clear();
    while (!frontier.empty()) {
      Cdt::Face_handle f = frontier.back();
      frontier.pop_back();
      if (f->info() != -1) continue;
      f->info() = level;
      for (int i = 0; i < 3; ++i) {
        Cdt::Face_handle g = f->neighbor(i);
        if (g->info() != -1) continue;
        (cdt.is_constrained({f, i}) ? next : frontier).push_back(g);
      }
    }
    std::swap(frontier, next);
  }
}

double triangleArea(const TriMesh& m, const std::array<uint32_t, 3>& t) {
  return 0.5 *
         length(cross(m.vertices[t[1]] - m.vertices[t[0]], m.vertices[t[2]] - m.vertices[t[0]]));
}

/// A quadrilateral region's Delaunay triangulation without building one: of the two
/// diagonals, one that lies inside the quadrilateral (both its triangles turn the loop's way,
/// by CGAL's exact orientation), and of two such the one whose triangles' circumcircles hold
/// no other corner (CGAL's exact in-circle test). Nothing for a degenerate one (three corners
/// in a line in the projection): the general way decides it.
std::optional<std::vector<std::array<uint32_t, 3>>> quadrilateral(const TriMesh& m,
                                                                  const PlanarRegion& r) {
  const std::vector<uint32_t>& q = r.loops[0];
  Point2 p[4];
  for (int k = 0; k < 4; ++k) p[k] = project(m.vertices[q[k]], r.normal);
  auto ccw = [&](int a, int b, int c) {
    return CGAL::orientation(p[a], p[b], p[c]) == CGAL::LEFT_TURN;
  };
  const bool ac = ccw(0, 1, 2) && ccw(0, 2, 3), bd = ccw(0, 1, 3) && ccw(1, 2, 3);
  if (!ac && !bd) return std::nullopt;
  const bool use_ac = ac && (!bd || CGAL::side_of_oriented_circle(p[0], p[1], p[2], p[3]) !=
                                        CGAL::ON_POSITIVE_SIDE);
  if (use_ac) return std::vector<std::array<uint32_t, 3>>{{q[0], q[1], q[2]}, {q[0], q[2], q[3]}};
  return std::vector<std::array<uint32_t, 3>>{{q[0], q[1], q[3]}, {q[1], q[2], q[3]}};
}

/// The region's new triangles, or nothing when CGAL's triangulation does not reproduce the
/// region (a vertex merged by the projection, or an area that differs). A triangle is its own
/// triangulation; a quadrilateral is cut by its Delaunay diagonal directly (quadrilateral).
std::optional<std::vector<std::array<uint32_t, 3>>> triangulateRegion(const TriMesh& m,
                                                                      const PlanarRegion& r) {
  if (r.loops.size() == 1 && r.loops[0].size() == 3 && r.triangles.size() == 1)
    return std::vector<std::array<uint32_t, 3>>{m.triangles[r.triangles[0]]};
  if (r.loops.size() == 1 && r.loops[0].size() == 4)
    if (auto q = quadrilateral(m, r)) return q;
  Cdt cdt;
  std::vector<std::vector<Cdt::Vertex_handle>> handles;
  std::vector<uint32_t> ids;
  for (const auto& loop : r.loops) {
    handles.emplace_back();
    for (uint32_t v : loop) {
      handles.back().push_back(cdt.insert(project(m.vertices[v], r.normal)));
      handles.back().back()->info() = v;
      ids.push_back(v);
    }
  }
  std::sort(ids.begin(), ids.end());
  ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
  // Fewer points than vertices: two vertices project onto one point.
  if (cdt.number_of_vertices() != ids.size()) return std::nullopt;
  try {
    for (const auto& loop : handles)
      for (size_t k = 0; k < loop.size(); ++k)
        cdt.insert_constraint(loop[k], loop[(k + 1) % loop.size()]);
  } catch (const std::exception&) {
    return std::nullopt;  // crossing constraints: the projection folds the region
  }
  markDomains(cdt);
  std::vector<std::array<uint32_t, 3>> tris;
  double area = 0, old_area = 0;
  for (auto f = cdt.finite_faces_begin(); f != cdt.finite_faces_end(); ++f) {
    if (f->info() % 2 != 1) continue;
    tris.push_back({f->vertex(0)->info(), f->vertex(1)->info(), f->vertex(2)->info()});
    area += triangleArea(m, tris.back());
  }
  for (uint32_t t : r.triangles) old_area += triangleArea(m, m.triangles[t]);
  // The same area to float32's precision (the corners of a float32 facet lie off its plane by
  // ~1e-7 of the object's size); a face marked wrongly would differ by a whole triangle.
  if (std::abs(area - old_area) > 1e-6 * old_area + 1e-12) return std::nullopt;
  return tris;
}

}  // namespace

TriMesh retriangulate(const TriMesh& mesh, const std::vector<PlanarRegion>& regions,
                      RetriangulationStats* stats, std::vector<PlanarRegion>* out_regions) {
  const std::vector<Face> kinds = faceKinds(mesh);
  // The back is one polygon with many points on each of its straight sides: its Delaunay
  // triangles would run across the whole object (the builder's fan from the centre keeps
  // angles of a degree or more). Everything else is re-cut, each region on its own task; the
  // triangles are gathered in region order, whatever the thread count.
  std::vector<std::optional<std::vector<std::array<uint32_t, 3>>>> fresh(regions.size());
  tbb::parallel_for(tbb::blocked_range<size_t>(0, regions.size(), 16), [&](const auto& range) {
    for (size_t i = range.begin(); i != range.end(); ++i)
      if (regions[i].face != Face::Back) fresh[i] = triangulateRegion(mesh, regions[i]);
  });
  TriMesh out;
  std::vector<std::array<uint32_t, 3>> tris;
  std::vector<Face> faces;
  tris.reserve(mesh.triangles.size());
  faces.reserve(mesh.triangles.size());
  size_t kept = 0;
  std::vector<size_t> first(regions.size() + 1, 0);  // region i's triangles: [first[i], first[i+1])
  for (size_t i = 0; i < regions.size(); ++i) {
    const PlanarRegion& r = regions[i];
    first[i] = tris.size();
    if (!fresh[i]) {
      kept += r.face != Face::Back;
      for (uint32_t t : r.triangles) {
        tris.push_back(mesh.triangles[t]);
        faces.push_back(kinds[t]);
      }
      continue;
    }
    for (const auto& t : *fresh[i]) {
      tris.push_back(t);
      faces.push_back(r.face);
    }
  }
  first[regions.size()] = tris.size();
  // Keep the used vertices in their order, so that the output is as deterministic as the input.
  std::vector<uint32_t> remap(mesh.vertices.size(), ~uint32_t(0));
  for (const auto& t : tris)
    for (uint32_t v : t) remap[v] = 0;
  for (uint32_t v = 0; v < mesh.vertices.size(); ++v)
    if (remap[v] == 0) {
      remap[v] = uint32_t(out.vertices.size());
      out.vertices.push_back(mesh.vertices[v]);
    }
  for (auto& t : tris)
    for (uint32_t& v : t) v = remap[v];
  out.triangles = std::move(tris);
  out.faces = std::move(faces);
  if (out_regions) {
    out_regions->assign(regions.size(), {});
    tbb::parallel_for(tbb::blocked_range<size_t>(0, regions.size(), 256), [&](const auto& range) {
      for (size_t i = range.begin(); i != range.end(); ++i) {
        PlanarRegion& o = (*out_regions)[i];
        o.face = regions[i].face;
        o.normal = regions[i].normal;
        o.centroid = regions[i].centroid;
        o.loops = regions[i].loops;
        for (auto& loop : o.loops)
          for (uint32_t& v : loop) v = remap[v];
        o.triangles.resize(first[i + 1] - first[i]);
        for (size_t k = 0; k < o.triangles.size(); ++k) o.triangles[k] = uint32_t(first[i] + k);
      }
    });
  }
  if (stats) {
    stats->regions = regions.size();
    stats->regions_kept = kept;
    stats->before = triangleQuality(mesh);
    stats->after = triangleQuality(out);
  }
  return out;
}

}  // namespace caustica
