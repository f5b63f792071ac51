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
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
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

/// The closed polygon mesh of `polygons` built straight into `sm`, when the soup certainly is
/// one: every vertex used, three distinct vertices per triangle, every directed edge used once
/// and its reverse once (so no border), and every vertex's triangles one fan (one cycle of
/// corners about it). Returns false, with `sm` untouched, where any of that fails: then CGAL's
/// own test and builder decide (the soup may still be an open polygon mesh, or none). The
/// connectivity is what polygon_soup_to_polygon_mesh builds (faces in polygon order, each
/// face's halfedges in its corners' order and its own halfedge the one into its first corner,
/// every halfedge's opposite its reverse edge), set
/// through Surface_mesh's low-level interface in a few linear passes instead of a search per
/// face: on the single star's 566k-triangle solid at 256², 0.40 s for CGAL's test and builder.
bool buildClosedMesh(const std::vector<Point>& points,
                     const std::vector<std::array<size_t, 3>>& polygons, SurfaceMesh& sm) {
  const size_t nv = points.size(), nt = polygons.size(), ne = 3 * nt;
  if (nt == 0 || nv >= (size_t(1) << 31) || ne >= (size_t(1) << 31)) return false;
  // Directed edge 3t+e runs from corner e of triangle t to corner e+1. Grouped by their lower
  // vertex (a counting sort in edge order), each group sorted by (upper vertex, edge).
  std::vector<uint32_t> first(nv + 1, 0);
  for (const auto& t : polygons) {
    if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) return false;
    for (int e = 0; e < 3; ++e) {
      if (t[e] >= nv) return false;
      ++first[std::min(t[e], t[(e + 1) % 3]) + 1];
    }
  }
  for (size_t v = 0; v < nv; ++v) first[v + 1] += first[v];
  std::vector<uint64_t> key(ne);
  {
    std::vector<uint32_t> fill(first.begin(), first.end() - 1);
    for (size_t t = 0; t < nt; ++t)
      for (int e = 0; e < 3; ++e) {
        const size_t a = polygons[t][e], b = polygons[t][(e + 1) % 3];
        key[fill[std::min(a, b)]++] = uint64_t(std::max(a, b)) << 32 | (3 * t + e);
      }
  }
  // Every undirected edge exactly twice, once each way: opp pairs them.
  std::vector<uint32_t> opp(ne);
  std::atomic<bool> ok{true};
  tbb::parallel_for(tbb::blocked_range<size_t>(0, nv, 4096), [&](const auto& range) {
    for (size_t v = range.begin(); v != range.end() && ok; ++v) {
      const auto b = key.begin() + first[v], end = key.begin() + first[v + 1];
      std::sort(b, end);
      for (auto k = b; k != end; k += 2) {
        if (k + 1 == end || (*k >> 32) != (*(k + 1) >> 32) ||
            (k + 2 != end && (*(k + 2) >> 32) == (*k >> 32))) {
          ok = false;  // a border edge, or one of three or more triangles
          break;
        }
        const auto e0 = uint32_t(*k), e1 = uint32_t(*(k + 1));
        // Reverse directions: e0's start is e1's end.
        if (polygons[e0 / 3][e0 % 3] != polygons[e1 / 3][(e1 % 3 + 1) % 3]) {
          ok = false;
          break;
        }
        opp[e0] = e1;
        opp[e1] = e0;
      }
    }
  });
  if (!ok) return false;
  // One fan per vertex: about a vertex, the edge out of it in triangle t is followed by the
  // reverse of the edge into it in t. Every cycle of that turn is one fan, so a polygon mesh
  // has exactly one cycle per vertex.
  // (An unused vertex has none: CGAL's builder would keep it, isolated.) Each vertex's first
  // edge out of it names the halfedge into it that the mesh keeps for it (CGAL's convention).
  std::vector<char> seen(ne, 0);
  std::vector<uint32_t> out_of(nv, UINT32_MAX);
  for (size_t e = 0; e < ne; ++e) {
    if (seen[e]) continue;
    const size_t v = polygons[e / 3][e % 3];
    if (out_of[v] != UINT32_MAX) return false;
    out_of[v] = uint32_t(e);
    for (size_t g = e; !seen[g]; g = opp[3 * (g / 3) + (g % 3 + 2) % 3]) seen[g] = 1;
  }
  if (std::find(out_of.begin(), out_of.end(), UINT32_MAX) != out_of.end()) return false;
  // Edge k for the k-th directed edge met before its reverse: its halfedge 2k is that edge,
  // 2k + 1 the reverse.
  std::vector<uint32_t> half(ne);
  uint32_t edges = 0;
  for (size_t e = 0; e < ne; ++e)
    if (opp[e] > e) {
      half[e] = 2 * edges;
      half[opp[e]] = 2 * edges + 1;
      ++edges;
    }
  using size_type = SurfaceMesh::size_type;
  sm.resize(size_type(nv), size_type(edges), size_type(nt));
  auto H = [&](size_t e) { return SurfaceMesh::Halfedge_index(size_type(half[e])); };
  auto V = [](size_t v) { return SurfaceMesh::Vertex_index(size_type(v)); };
  tbb::parallel_for(tbb::blocked_range<size_t>(0, nv, 4096), [&](const auto& range) {
    for (size_t v = range.begin(); v != range.end(); ++v) {
      sm.point(V(v)) = points[v];
      sm.set_halfedge(V(v), H(opp[out_of[v]]));
    }
  });
  // Every face's halfedges in its corners' order: each writes its own slots.
  tbb::parallel_for(tbb::blocked_range<size_t>(0, nt, 4096), [&](const auto& range) {
    for (size_t t = range.begin(); t != range.end(); ++t) {
      const SurfaceMesh::Face_index f{size_type(t)};
      for (int e = 0; e < 3; ++e) {
        const SurfaceMesh::Halfedge_index h = H(3 * t + e);
        sm.set_target(h, V(polygons[t][(e + 1) % 3]));
        sm.set_face(h, f);
        sm.set_next(h, H(3 * t + (e + 1) % 3));
      }
      sm.set_halfedge(f, H(3 * t + 2));  // into corner 0, as Euler::add_face sets it
    }
  });
  return true;
}

/// A face's vertices and the coordinate its plane's normal is largest along: the coordinate a
/// projection of the face drops.
struct FaceCorners {
  std::array<SurfaceMesh::Vertex_index, 3> v;
  int drop;
};

/// True when faces f and g, which share one or two vertices, certainly meet in those alone, by
/// a test cheaper than CGAL's own on the pairs a solid is made of. Two triangles meet only in
/// what they share when, in a projection onto a coordinate plane, a line through the shared
/// vertex (or along the shared edge) has each triangle's other vertices strictly on its own
/// side: the projections then meet only on the line, and a triangle that projects to a proper
/// triangle has just the shared vertex or edge over it. The sides are CGAL's exact 2D
/// orientations; the projections tried are the two faces' own. False decides nothing: CGAL's
/// test judges the pair. On the solids caustica builds half the box pairs are neighbours, many
/// exactly coplanar (walls, flat regions), where CGAL's test falls back to exact arithmetic.
bool onlyShareWhatTheyShare(const SurfaceMesh& sm, const FaceCorners& f, const FaceCorners& g) {
  std::array<SurfaceMesh::Vertex_index, 3> a = f.v, b = g.v;
  // Shared vertices first: a = (shared..., own...), likewise b.
  int shared = 0;
  for (int i = 0; i < 3; ++i)
    for (int j = shared; j < 3; ++j)
      if (a[i] == b[j]) {
        std::swap(a[shared], a[i]);
        std::swap(b[shared], b[j]);
        ++shared;
        break;
      }
  if (shared == 0 || shared == 3) return false;
  const Kernel::Orientation_2 orientation;
  using Point2 = Kernel::Point_2;
  for (int drop : {f.drop, g.drop}) {
    auto project = [&](SurfaceMesh::Vertex_index v) {
      const Point& p = sm.point(v);
      return drop == 0   ? Point2(p.y(), p.z())
             : drop == 1 ? Point2(p.z(), p.x())
                         : Point2(p.x(), p.y());
    };
    const Point2 pa[3] = {project(a[0]), project(a[1]), project(a[2])};
    const Point2 pb[3] = {project(b[0]), project(b[1]), project(b[2])};
    // Each own vertex strictly on one side of the line (o, d), a's on one, b's on the other.
    auto separates = [&](const Point2& o, const Point2& d, const Point2* own_a, int ka,
                         const Point2* own_b, int kb) {
      CGAL::Orientation side_a = CGAL::COLLINEAR;
      for (int k = 0; k < ka; ++k) {
        const CGAL::Orientation s = orientation(o, d, own_a[k]);
        if (s == CGAL::COLLINEAR || (side_a != CGAL::COLLINEAR && s != side_a)) return false;
        side_a = s;
      }
      for (int k = 0; k < kb; ++k)
        if (orientation(o, d, own_b[k]) != -side_a) return false;
      return true;
    };
    if (shared == 2) {
      if (separates(pa[0], pa[1], pa + 2, 1, pb + 2, 1)) return true;
    } else {
      // One shared vertex: the line along one of the four edges through it.
      const Point2 ca[2] = {pa[2], pa[1]}, cb[2] = {pb[2], pb[1]};
      if (separates(pa[0], pa[1], ca, 1, pb + 1, 2) ||
          separates(pa[0], pa[2], ca + 1, 1, pb + 1, 2) ||
          separates(pa[0], pb[1], cb, 1, pa + 1, 2) ||
          separates(pa[0], pb[2], cb + 1, 1, pa + 1, 2))
        return true;
    }
    if (g.drop == f.drop) break;
  }
  return false;
}

/// CGAL's self-intersection test run tile by tile. The faces are binned into tiles of the
/// mesh's bounding box by their own boxes (a face goes to every tile its box reaches), and
/// each tile's boxes are intersected by CGAL's box_self_intersection_d, the tiles in parallel;
/// every pair of overlapping boxes is judged by CGAL's own pair test (the one
/// PMP::self_intersections calls), unless onlyShareWhatTheyShare clears it first. Two faces
/// whose boxes overlap share the tile that holds the lowest corner of the overlap, so every
/// pair that CGAL's box test would meet on the whole mesh is met there; each pair is counted
/// in that tile only, so the pairs are exactly those of one call on the whole mesh. A tile's
/// faces lie close together in memory, where the one call shuffles its boxes to balance its
/// tasks, and the back face's long fan triangles share a tile with the sides only.
/// Self-intersections of the single star's solid at 256² (573k triangles): one call 2.7-3.0 s,
/// tiles 1.4-1.5 s; BM_CgalCheck's whole check of a random 256² solid: 13.2 -> 3.5 s.
/// Returns the pairs found, at most `cap`; `capped` says when counting stopped there.
size_t tiledSelfIntersections(const SurfaceMesh& sm, size_t tile_faces, size_t cap, bool* capped) {
  using Face = SurfaceMesh::Face_index;
  using FaceBox =
      CGAL::Box_intersection_d::Box_with_info_d<double, 3, Face,
                                                CGAL::Box_intersection_d::ID_FROM_BOX_ADDRESS>;
  const size_t n = sm.number_of_faces();
  std::vector<CGAL::Bbox_3> box(n);
  std::vector<FaceCorners> corners(n);
  tbb::parallel_for(size_t(0), n, [&](size_t i) {
    CGAL::Bbox_3 b;
    FaceCorners& c = corners[i];
    int k = 0;
    for (auto v : CGAL::vertices_around_face(sm.halfedge(Face(SurfaceMesh::size_type(i))), sm)) {
      b += sm.point(v).bbox();
      c.v[k++] = v;
    }
    box[i] = b;
    const auto normal = CGAL::cross_product(sm.point(c.v[1]) - sm.point(c.v[0]),
                                            sm.point(c.v[2]) - sm.point(c.v[0]));
    const double m[3] = {std::abs(normal.x()), std::abs(normal.y()), std::abs(normal.z())};
    c.drop = m[2] >= m[0] && m[2] >= m[1] ? 2 : m[0] >= m[1] ? 0 : 1;
  });
  CGAL::Bbox_3 all;
  for (const CGAL::Bbox_3& b : box) all += b;
  // About `tile_faces` to a tile in plan, two tiles in height.
  const int side = std::clamp(int(std::lround(std::sqrt(double(n) / double(tile_faces)))), 1, 256);
  const std::array<int, 3> count = {side, side, 2};
  std::array<double, 3> width;
  for (int d = 0; d < 3; ++d) width[d] = std::max(all.max(d) - all.min(d), 1e-300) / count[d];
  // Monotone in v, so a point inside a box falls in a tile of the box's range.
  auto tile = [&](int d, double v) {
    return std::clamp(int((v - all.min(d)) / width[d]), 0, count[d] - 1);
  };
  auto index = [&](int x, int y, int z) { return (size_t(z) * count[1] + y) * count[0] + x; };
  const size_t tiles = size_t(count[0]) * size_t(count[1]) * size_t(count[2]);
  std::vector<std::vector<Face>> faces(tiles);
  for (size_t i = 0; i < n; ++i) {
    const CGAL::Bbox_3& b = box[i];
    for (int z = tile(2, b.zmin()); z <= tile(2, b.zmax()); ++z)
      for (int y = tile(1, b.ymin()); y <= tile(1, b.ymax()); ++y)
        for (int x = tile(0, b.xmin()); x <= tile(0, b.xmax()); ++x)
          faces[index(x, y, z)].push_back(Face(SurfaceMesh::size_type(i)));
  }
  std::vector<std::vector<std::pair<Face, Face>>> found(faces.size());
  std::vector<char> stopped(faces.size(), 0);  // a tile whose own count reached the cap
  const Kernel kernel;
  struct Full {};
  tbb::parallel_for(size_t(0), faces.size(), [&](size_t k) {
    if (faces[k].size() < 2) return;
    std::vector<FaceBox> boxes;
    boxes.reserve(faces[k].size());
    for (Face f : faces[k]) boxes.emplace_back(box[f.idx()], f);
    std::vector<const FaceBox*> ptrs;
    ptrs.reserve(boxes.size());
    for (const FaceBox& b : boxes) ptrs.push_back(&b);
    size_t pairs = 0;
    auto judge = [&](const FaceBox* p, const FaceBox* q) {
      const Face f = p->info(), g = q->info();
      if (onlyShareWhatTheyShare(sm, corners[f.idx()], corners[g.idx()])) return;
      if (!PMP::internal::do_faces_intersect<Kernel>(
              sm.halfedge(f), sm.halfedge(g), sm, sm.points(), kernel.construct_segment_3_object(),
              kernel.construct_triangle_3_object(), kernel.do_intersect_3_object()))
        return;
      const CGAL::Bbox_3 &a = box[f.idx()], &b = box[g.idx()];
      auto low = [&](int d) { return tile(d, std::max(a.min(d), b.min(d))); };
      if (index(low(0), low(1), low(2)) == k) found[k].push_back({f, g});
      if (++pairs >= cap) throw Full{};
    };
    try {
      CGAL::box_self_intersection_d<CGAL::Sequential_tag>(ptrs.begin(), ptrs.end(), judge,
                                                          std::ptrdiff_t(2000));
    } catch (const Full&) {
      stopped[k] = 1;
    }
  });
  size_t total = 0;
  for (const auto& f : found) total += f.size();
  // A tile's own pairs are distinct real pairs too: when they reach the cap, so does the count.
  *capped = total >= cap || std::find(stopped.begin(), stopped.end(), 1) != stopped.end();
  return *capped ? cap : total;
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

DirectBuild directBuildAgainstCgal(const TriMesh& mesh) {
  std::vector<Point> points;
  for (const Vec3& v : mesh.vertices) points.emplace_back(v.x, v.y, v.z);
  const auto polygons = polygonsOf(mesh);
  SurfaceMesh direct, cgal;
  if (!buildClosedMesh(points, polygons, direct)) return DirectBuild::Declined;
  if (!PMP::is_polygon_soup_a_polygon_mesh(polygons)) return DirectBuild::Differs;
  PMP::polygon_soup_to_polygon_mesh(points, polygons, cgal);
  if (!direct.is_valid(false) || !cgal.is_valid(false) ||
      direct.number_of_vertices() != cgal.number_of_vertices() ||
      direct.number_of_faces() != cgal.number_of_faces() ||
      direct.number_of_edges() != cgal.number_of_edges())
    return DirectBuild::Differs;
  // A cycle of indices (a face's vertices, a vertex's faces) from its smallest one.
  auto fromSmallest = [](const auto& range) {
    std::vector<SurfaceMesh::size_type> c;
    for (auto x : range) c.push_back(x.idx());
    std::rotate(c.begin(), std::min_element(c.begin(), c.end()), c.end());
    return c;
  };
  auto cycle = [&](const SurfaceMesh& sm, SurfaceMesh::Face_index f) {
    return fromSmallest(CGAL::vertices_around_face(sm.halfedge(f), sm));
  };
  auto fan = [&](const SurfaceMesh& sm, SurfaceMesh::Vertex_index v) {
    return fromSmallest(CGAL::faces_around_target(sm.halfedge(v), sm));
  };
  // Faces in polygon order in both, with the same first halfedge; every vertex's fan.
  for (auto f : direct.faces())
    if (cycle(direct, f) != cycle(cgal, f) ||
        direct.target(direct.halfedge(f)) != cgal.target(cgal.halfedge(f)))
      return DirectBuild::Differs;
  for (auto v : direct.vertices())
    if (direct.point(v) != cgal.point(v) || fan(direct, v) != fan(cgal, v))
      return DirectBuild::Differs;
  return DirectBuild::Agrees;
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
  // A closed polygon mesh is built at once; anything else goes the general way.
  SurfaceMesh sm;
  const bool built = opts.direct_build && buildClosedMesh(points, polygons, sm);
  // Edges used by more than two triangles: none where every directed edge is used once (three
  // uses of an edge take one of its two directions twice); otherwise sort the undirected
  // edges and count the runs.
  const bool certain = built || certainlyPolygonMesh(polygons, points.size());
  if (!certain) {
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
  }
  r.polygon_mesh = certain || PMP::is_polygon_soup_a_polygon_mesh(polygons);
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

  if (!built) PMP::polygon_soup_to_polygon_mesh(points, polygons, sm);
  for (auto h : sm.halfedges())
    if (sm.is_border(h)) ++r.border_edges;
  r.closed = r.border_edges == 0;
  std::vector<SurfaceMesh::Halfedge_index> nm;
  PMP::non_manifold_vertices(sm, std::back_inserter(nm));
  r.non_manifold_vertices = nm.size();
  r.manifold =
      r.non_manifold_vertices == 0 && r.non_manifold_edges == 0 && !r.analysed_after_orienting;

  // The measures on one core, the self-intersections (tile by tile) beside them; both only
  // read the mesh (the components' map is added before).
  auto fcc = sm.add_property_map<SurfaceMesh::Face_index, std::size_t>("f:cc", 0).first;
  auto measure = [&] {
    r.components = PMP::connected_components(sm, fcc);
    r.area_mm2 = PMP::area(sm);
    if (r.closed) {
      r.volume_mm3 = PMP::volume(sm);
      r.outward = PMP::is_outward_oriented(sm);
    }
  };
  auto intersections = [&] {
    if (r.degenerate_faces != 0) return;  // CGAL's self-intersection test needs proper faces
    if (opts.tile_faces > 0) {
      r.self_intersections = tiledSelfIntersections(
          sm, opts.tile_faces, opts.max_self_intersections, &r.self_intersection_capped);
      return;
    }
    size_t count = 0;
    try {
      PMP::self_intersections<CGAL::Parallel_if_available_tag>(
          sm, CappedCounter{&count, opts.max_self_intersections});
    } catch (const CappedCounter::Stop&) {
      r.self_intersection_capped = true;
    }
    r.self_intersections = count;
  };
  tbb::parallel_invoke(measure, intersections);
  return r;
}

}  // namespace caustica
