// The only translation unit that includes CGAL's Polygon Mesh Processing (slow to compile).
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/connected_components.h>
#include <CGAL/Polygon_mesh_processing/manifoldness.h>
#include <CGAL/Polygon_mesh_processing/measure.h>
#include <CGAL/Polygon_mesh_processing/orient_polygon_soup.h>
#include <CGAL/Polygon_mesh_processing/orientation.h>
#include <CGAL/Polygon_mesh_processing/polygon_soup_to_polygon_mesh.h>
#include <CGAL/Polygon_mesh_processing/repair_polygon_soup.h>
#include <CGAL/Polygon_mesh_processing/self_intersections.h>
#include <CGAL/Polygon_mesh_processing/shape_predicates.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/boost/graph/helpers.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <array>
#include <iterator>
#include <map>
#include <sstream>
#include <vector>

#include "geometry/validate.h"

namespace PMP = CGAL::Polygon_mesh_processing;
using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_3;
using SurfaceMesh = CGAL::Surface_mesh<Point>;

namespace caustica {
namespace {

/// Stops the self-intersection report after a cap, so a badly broken mesh stays cheap.
struct CappedCounter {
  size_t* count;
  size_t cap;
  struct Stop {};
  CappedCounter& operator=(const std::pair<SurfaceMesh::Face_index, SurfaceMesh::Face_index>&) {
    if (++*count >= cap) throw Stop{};
    return *this;
  }
  CappedCounter& operator*() { return *this; }
  CappedCounter& operator++() { return *this; }
  CappedCounter operator++(int) { return *this; }
};

/// True when the triangles certainly form a consistently oriented polygon mesh, the
/// precondition of CGAL's polygon_soup_to_polygon_mesh: three distinct vertices per triangle,
/// every directed edge used once, and every vertex's triangles one fan (the link of a vertex,
/// the edges opposite it, is a single path or cycle). The same test as CGAL's
/// is_polygon_soup_a_polygon_mesh, on sorted flat arrays instead of sets (ten times faster on
/// the solids caustica builds); a false answer is handed to CGAL's own test.
bool certainlyPolygonMesh(const std::vector<std::array<size_t, 3>>& polygons, size_t n_vertices) {
  std::vector<std::pair<size_t, size_t>> directed;
  directed.reserve(3 * polygons.size());
  for (const auto& t : polygons) {
    if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) return false;
    for (int e = 0; e < 3; ++e) directed.push_back({t[e], t[(e + 1) % 3]});
  }
  tbb::parallel_sort(directed.begin(), directed.end());
  if (std::adjacent_find(directed.begin(), directed.end()) != directed.end()) return false;
  // Corners grouped by vertex (counting sort); each corner's link edge runs from the next
  // vertex of its triangle to the previous one.
  std::vector<size_t> start(n_vertices + 1, 0);
  for (const auto& t : polygons)
    for (size_t v : t) ++start[v + 1];
  for (size_t v = 0; v < n_vertices; ++v) start[v + 1] += start[v];
  std::vector<std::pair<size_t, size_t>> link(start.back());
  std::vector<size_t> fill(start.begin(), start.end() - 1);
  for (const auto& t : polygons)
    for (int c = 0; c < 3; ++c) link[fill[t[c]]++] = {t[(c + 1) % 3], t[(c + 2) % 3]};
  // Unique directed edges make every link a union of disjoint paths and cycles; a vertex is a
  // fan when its link is one of them: walk from a path's start (or anywhere on a cycle) and
  // count the edges reached.
  std::vector<size_t> ends;
  for (size_t v = 0; v < n_vertices; ++v) {
    auto* first = link.data() + start[v];
    auto* last = link.data() + start[v + 1];
    const size_t k = size_t(last - first);
    if (k <= 1) continue;
    std::sort(first, last);  // by the link edge's start
    auto from = [&](size_t a) {
      auto it = std::lower_bound(first, last, std::pair<size_t, size_t>{a, 0});
      return it != last && it->first == a ? it : last;
    };
    // A path starts at a link edge whose start no link edge ends at.
    ends.clear();
    for (auto e = first; e != last; ++e) ends.push_back(e->second);
    std::sort(ends.begin(), ends.end());
    auto begin = first;
    for (auto e = first; e != last; ++e)
      if (!std::binary_search(ends.begin(), ends.end(), e->first)) {
        begin = e;
        break;
      }
    size_t reached = 1;
    for (auto e = from(begin->second); e != last && e != begin && reached <= k; e = from(e->second))
      ++reached;
    if (reached != k) return false;
  }
  return true;
}

std::vector<std::array<size_t, 3>> polygonsOf(const TriMesh& mesh) {
  std::vector<std::array<size_t, 3>> polygons;
  polygons.reserve(mesh.triangles.size());
  for (const auto& t : mesh.triangles) polygons.push_back({t[0], t[1], t[2]});
  return polygons;
}

}  // namespace

bool soupIsPolygonMesh(const TriMesh& mesh, bool fast) {
  const auto polygons = polygonsOf(mesh);
  return fast ? certainlyPolygonMesh(polygons, mesh.vertices.size())
              : PMP::is_polygon_soup_a_polygon_mesh(polygons);
}

std::string MeshCheck::problem() const {
  std::ostringstream os;
  if (!polygon_mesh)
    os << "not a 2-manifold polygon mesh (" << non_manifold_edges
       << " edges shared by more than two triangles, or inconsistent orientation)";
  else if (!closed)
    os << "not closed (" << border_edges << " border edges)";
  else if (non_manifold_vertices)
    os << non_manifold_vertices << " non-manifold vertices";
  else if (!outward)
    os << "not oriented outward";
  else if (self_intersections)
    os << self_intersections << (self_intersection_capped ? "+" : "")
       << " pairs of self-intersecting triangles";
  else if (degenerate_faces)
    os << degenerate_faces << " zero-area triangles";
  else if (components != 1)
    os << components << " separate parts";
  else if (!(volume_mm3 > 0))
    os << "volume " << volume_mm3 << " mm^3 is not positive";
  return os.str();
}

MeshCheck checkMesh(const TriMesh& mesh, const CheckOptions& opts) {
  MeshCheck r;
  r.vertices = mesh.vertices.size();
  r.triangles = mesh.triangles.size();
  std::vector<Point> points;
  points.reserve(mesh.vertices.size());
  for (const Vec3& v : mesh.vertices) points.emplace_back(v.x, v.y, v.z);
  std::vector<std::array<size_t, 3>> polygons = polygonsOf(mesh);

  // Zero-area triangles, decided with exact predicates on the input coordinates.
  for (const auto& t : polygons)
    if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2] ||
        CGAL::collinear(points[t[0]], points[t[1]], points[t[2]]))
      ++r.degenerate_faces;

  for (const Vec3& v : mesh.vertices) r.bounds.extend(v);
  // Edges used by more than two triangles: sort the undirected edges, count the runs.
  std::vector<std::pair<size_t, size_t>> edges;
  edges.reserve(3 * polygons.size());
  for (const auto& t : polygons)
    for (int e = 0; e < 3; ++e) edges.push_back(std::minmax(t[e], t[(e + 1) % 3]));
  tbb::parallel_sort(edges.begin(), edges.end());
  for (size_t i = 0; i < edges.size();) {
    size_t j = i + 1;
    while (j < edges.size() && edges[j] == edges[i]) ++j;
    r.non_manifold_edges += j - i > 2;
    i = j;
  }

  r.polygon_mesh = certainlyPolygonMesh(polygons, points.size()) ||
                   PMP::is_polygon_soup_a_polygon_mesh(polygons);
  if (!r.polygon_mesh) {
    // Let CGAL make it a polygon mesh (it duplicates what is non-manifold), then measure that.
    std::vector<std::array<size_t, 3>> kept;
    for (const auto& t : polygons)
      if (t[0] != t[1] && t[1] != t[2] && t[0] != t[2]) kept.push_back(t);
    polygons = kept;
    PMP::orient_polygon_soup(points, polygons);
    if (!PMP::is_polygon_soup_a_polygon_mesh(polygons)) return r;
    r.analysed_after_orienting = true;
  }

  SurfaceMesh sm;
  PMP::polygon_soup_to_polygon_mesh(points, polygons, sm);
  for (auto h : sm.halfedges())
    if (sm.is_border(h)) ++r.border_edges;
  r.closed = r.border_edges == 0;
  std::vector<SurfaceMesh::Halfedge_index> nm;
  PMP::non_manifold_vertices(sm, std::back_inserter(nm));
  r.non_manifold_vertices = nm.size();
  r.manifold =
      r.non_manifold_vertices == 0 && r.non_manifold_edges == 0 && !r.analysed_after_orienting;

  auto fcc = sm.add_property_map<SurfaceMesh::Face_index, std::size_t>("f:cc", 0).first;
  r.components = PMP::connected_components(sm, fcc);
  r.area_mm2 = PMP::area(sm);
  if (r.closed) {
    r.volume_mm3 = PMP::volume(sm);
    r.outward = PMP::is_outward_oriented(sm);
  }
  if (r.degenerate_faces == 0) {
    // CGAL's self-intersection test needs non-degenerate faces.
    size_t count = 0;
    try {
      PMP::self_intersections<CGAL::Parallel_if_available_tag>(
          sm, CappedCounter{&count, opts.max_self_intersections});
    } catch (const CappedCounter::Stop&) {
      r.self_intersection_capped = true;
    }
    r.self_intersections = count;
  }
  return r;
}

}  // namespace caustica
