// The closed solid: every invariant on thousands of seeded random facet fields, and the named
// hard cases (crossing facet edges, zero-height walls, saddle corners, tilt limit, thin grids,
// tiny cells, a metre-sized object, a 512 x 512 grid).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <set>

#include "core/error.h"
#include "core/rng.h"
#include "geometry/facets.h"
#include "geometry/outline_clip.h"
#include "geometry/planar_regions.h"
#include "geometry/retriangulate.h"
#include "geometry/solid.h"
#include "geometry/validate.h"
#include "image/outline_mask.h"

namespace caustica {
namespace {

FacetField field(int nx, int ny, double w, double h) {
  FacetField f;
  f.nx = nx;
  f.ny = ny;
  f.width = w;
  f.height = h;
  f.z0.assign(f.cells(), 5.0);
  f.a.assign(f.cells(), 0.0);
  f.b.assign(f.cells(), 0.0);
  return f;
}

/// The analytic volume under the facets (each plane through its cell centre: z0 * area).
double plannedVolume(const FacetField& f) {
  double v = 0;
  for (size_t c = 0; c < f.cells(); ++c) v += f.z0[c] * f.dx() * f.dy();
  return v;
}

/// Every field of two checks of one mesh is the same (seconds apart).
void expectSameCheck(const MeshCheck& a, const MeshCheck& b, const std::string& what) {
  EXPECT_EQ(a.polygon_mesh, b.polygon_mesh) << what;
  EXPECT_EQ(a.non_manifold_edges, b.non_manifold_edges) << what;
  EXPECT_EQ(a.analysed_after_orienting, b.analysed_after_orienting) << what;
  EXPECT_EQ(a.closed, b.closed) << what;
  EXPECT_EQ(a.border_edges, b.border_edges) << what;
  EXPECT_EQ(a.non_manifold_vertices, b.non_manifold_vertices) << what;
  EXPECT_EQ(a.manifold, b.manifold) << what;
  EXPECT_EQ(a.outward, b.outward) << what;
  EXPECT_EQ(a.self_intersections, b.self_intersections) << what;
  EXPECT_EQ(a.degenerate_faces, b.degenerate_faces) << what;
  EXPECT_EQ(a.components, b.components) << what;
  EXPECT_EQ(a.volume_mm3, b.volume_mm3) << what;
  EXPECT_EQ(a.area_mm2, b.area_mm2) << what;
  EXPECT_EQ(a.validSolid(), b.validSolid()) << what;
}

/// A loop as a cyclic sequence: rotated to start at its smallest vertex.
std::vector<uint32_t> canonicalLoop(std::vector<uint32_t> loop) {
  std::rotate(loop.begin(), std::min_element(loop.begin(), loop.end()), loop.end());
  return loop;
}

/// The regions the re-cut carries over partition the re-cut mesh into planar regions: every
/// triangle in one region of its kind, every vertex on the region's plane, the loops exactly
/// its boundary edges. Where planarRegions, searching the re-cut mesh afresh, finds a region of
/// the same triangles, it has the same loops and normal. (It may split a region the re-cut
/// kept whole: its seed is another triangle, whose plane differs by float32's rounding.)
void expectCarriedRegions(const TriMesh& r, const std::vector<PlanarRegion>& carried,
                          const std::string& what) {
  std::vector<int> owner(r.triangles.size(), -1);
  size_t twice = 0, wrong_kind = 0, off_plane = 0, bad_loops = 0;
  double size = 0;
  for (const Vec3& v : r.vertices) size = std::max({size, std::abs(v.x), std::abs(v.y)});
  const double tolerance = 1e-5 + 1e-7 * size;  // float32's rounding of the coordinates
  for (size_t i = 0; i < carried.size(); ++i) {
    const PlanarRegion& c = carried[i];
    std::multiset<std::pair<uint32_t, uint32_t>> edges, boundary;
    for (uint32_t t : c.triangles) {
      twice += owner[t] != -1;
      owner[t] = int(i);
      wrong_kind += r.faces[t] != c.face;
      for (int e = 0; e < 3; ++e) {
        const uint32_t v = r.triangles[t][e];
        off_plane += std::abs(dot(r.vertices[v] - c.centroid, c.normal)) > tolerance;
        edges.insert({v, r.triangles[t][(e + 1) % 3]});
      }
    }
    for (const auto& [a, b] : edges)
      if (edges.count({b, a}) == 0) boundary.insert({a, b});
    std::multiset<std::pair<uint32_t, uint32_t>> looped;
    for (const auto& loop : c.loops)
      for (size_t k = 0; k < loop.size(); ++k)
        looped.insert({loop[k], loop[(k + 1) % loop.size()]});
    bad_loops += looped != boundary;
  }
  EXPECT_EQ(std::count(owner.begin(), owner.end(), -1), 0) << what;
  EXPECT_EQ(twice, 0u) << what;
  EXPECT_EQ(wrong_kind, 0u) << what;
  EXPECT_EQ(off_plane, 0u) << what;
  EXPECT_EQ(bad_loops, 0u) << what;
  std::map<std::vector<uint32_t>, const PlanarRegion*> found;
  const std::vector<PlanarRegion> fresh = planarRegions(r);
  for (const PlanarRegion& g : fresh) found[g.triangles] = &g;
  size_t differ = 0;
  for (const PlanarRegion& c : carried) {
    const auto it = found.find(c.triangles);
    if (it == found.end()) continue;
    const PlanarRegion& g = *it->second;
    std::set<std::vector<uint32_t>> a, b;
    for (const auto& loop : c.loops) a.insert(canonicalLoop(loop));
    for (const auto& loop : g.loops) b.insert(canonicalLoop(loop));
    differ += c.face != g.face || a != b ||
              canonicalLoop(c.loops[0]) != canonicalLoop(g.loops[0]) ||
              length(c.normal - g.normal) > 1e-9;
  }
  EXPECT_EQ(differ, 0u) << what;
}

/// The planar regions re-cut by constrained Delaunay: still one valid solid of the same volume
/// over a subset of the same vertices, tags kept, no more triangles, no region left as built.
/// (The same to float32's precision: a facet's float32 corners lie off its plane by ~1e-7 of
/// the object's size, so its other diagonal, or a fan centre gone, moves the volume that much.)
/// Whether a re-cut may keep regions as built (where its constrained Delaunay fails).
enum class RecutKeeps { None, Some };

void expectSameSolidRecut(const TriMesh& m, const MeshCheck& c, const std::string& what,
                          RecutKeeps keeps = RecutKeeps::None) {
  RetriangulationStats rs;
  std::vector<PlanarRegion> carried;
  const TriMesh r = retriangulate(m, planarRegions(m), &rs, &carried);
  expectCarriedRegions(r, carried, what);
  const MeshCheck rc = checkMesh(r);
  EXPECT_TRUE(rc.validSolid()) << what << " (re-cut): " << rc.problem();
  if (r.triangles.size() < 50000) {  // the Surface_mesh built directly is CGAL's own
    EXPECT_EQ(directBuildAgainstCgal(r), DirectBuild::Agrees) << what;
    CheckOptions general;
    general.direct_build = false;
    expectSameCheck(rc, checkMesh(r, general), what + " (re-cut, CGAL's build)");
  }
  EXPECT_NEAR(rc.volume_mm3, c.volume_mm3, 1e-7 * c.volume_mm3) << what;
  EXPECT_NEAR(rc.area_mm2, c.area_mm2, 1e-7 * c.area_mm2) << what;
  if (keeps == RecutKeeps::None) EXPECT_EQ(rs.regions_kept, 0u) << what;
  EXPECT_LE(r.triangles.size(), m.triangles.size()) << what;
  EXPECT_LE(r.vertices.size(), m.vertices.size()) << what;
  EXPECT_EQ(r.faces.size(), r.triangles.size()) << what;
  TriMesh untagged = r;
  untagged.faces.clear();
  EXPECT_EQ(faceKinds(untagged), r.faces) << what << " (re-cut tags)";
}

/// Builds, rounds to float32 (as written to STL) and checks every invariant.
MeshCheck expectValid(const FacetField& f, const std::string& what, SolidStats* stats = nullptr,
                      const SolidOptions& opts = {}, RecutKeeps keeps = RecutKeeps::None) {
  TriMesh m = buildSolid(f, opts, stats);
  roundToFloat(m);
  weldExact(m);
  const MeshCheck c = checkMesh(m);
  EXPECT_TRUE(c.validSolid()) << what << ": " << c.problem();
  EXPECT_EQ(c.components, 1u) << what;
  EXPECT_NEAR(c.volume_mm3, plannedVolume(f), 2e-3 * plannedVolume(f)) << what;
  EXPECT_NEAR(signedVolume(m), c.volume_mm3, 1e-6 * c.volume_mm3) << what;
  // The builder's tags are what the shape says (walls inside, sides on the outline, back down).
  EXPECT_EQ(m.faces.size(), m.triangles.size()) << what;
  TriMesh untagged = m;
  untagged.faces.clear();
  const std::vector<Face> shape = faceKinds(untagged);
  size_t differ = 0, walls = 0;
  for (size_t t = 0; t < shape.size() && t < m.faces.size(); ++t) {
    differ += shape[t] != m.faces[t];
    walls += m.faces[t] == Face::Wall;
  }
  EXPECT_EQ(differ, 0u) << what;
  if (stats) {
    EXPECT_EQ(walls, stats->walls_triangles) << what;
  }
  if (m.triangles.size() < 200000) expectSameSolidRecut(m, c, what, keeps);  // (512^2: 80 s)
  return c;
}

TEST(Solid, PropertyThousandsOfRandomFacetFields) {
  size_t crossings = 0, notches = 0;
  for (uint64_t seed = 0; seed < 2000; ++seed) {
    Rng rng(seed, 77);
    const int nx = 1 + int(rng.below(6)), ny = 1 + int(rng.below(6));
    FacetField f = field(nx, ny, 1 + 40 * rng.uniform(), 1 + 40 * rng.uniform());
    const double max_slope = std::tan((5 + 40 * rng.uniform()) * M_PI / 180);
    const int style = int(seed % 4);
    const double base = 1 + max_slope * (f.dx() + f.dy());  // every corner stays above z = 0
    for (size_t c = 0; c < f.cells(); ++c) {
      // Styles: free heights; equal heights (the seed's); heights on a few levels (exact ties);
      // flat facets on a few levels (zero-height walls and pure steps).
      f.z0[c] = base + (style == 1   ? 0.0
                        : style >= 2 ? 0.5 * double(rng.below(3))
                                     : 2 * rng.uniform());
      if (style == 3 && rng.below(2)) continue;
      f.a[c] = max_slope * (2 * rng.uniform() - 1);
      f.b[c] = max_slope * (2 * rng.uniform() - 1);
    }
    // The merge sizes designs use: the default, a fine grid's (0.05 px at 200 mm), none.
    SolidOptions o;
    o.merge_fraction = seed % 3 == 0 ? 5e-4 : seed % 3 == 1 ? 5e-5 : 0.0;
    SolidStats st;
    expectValid(f, "seed " + std::to_string(seed), &st, o);
    crossings += st.crossings;
    notches += st.notches;
    if (::testing::Test::HasFailure()) break;
  }
  // The generator does reach the hard configurations.
  EXPECT_GT(crossings, 100u);
  EXPECT_GT(notches, 100u);
}

/// A random simple polygon: a star-shaped one (radii at sorted random angles about a point),
/// some of it possibly outside the object.
std::vector<Vec2> randomPolygon(Rng& rng, double w, double h) {
  const int n = 3 + int(rng.below(14));
  std::vector<double> angles(n);
  for (double& a : angles) a = 2 * M_PI * rng.uniform();
  std::sort(angles.begin(), angles.end());
  const double cx = 0.2 * w * (2 * rng.uniform() - 1), cy = 0.2 * h * (2 * rng.uniform() - 1);
  std::vector<Vec2> p;
  for (double a : angles) {
    const double r = (0.1 + 0.6 * rng.uniform()) * std::min(w, h);
    p.push_back({cx + r * std::cos(a), cy + r * std::sin(a)});
  }
  return p;
}

/// Distance from (x, y) to the polygon's edges.
double distanceToPolygon(const std::vector<Vec2>& b, const Vec3& q) {
  double best = 1e300;
  for (size_t i = 0; i < b.size(); ++i) {
    const Vec2 &p = b[i], &r = b[(i + 1) % b.size()];
    const double dx = r.x - p.x, dy = r.y - p.y;
    const double t =
        std::clamp(((q.x - p.x) * dx + (q.y - p.y) * dy) / (dx * dx + dy * dy), 0.0, 1.0);
    best = std::min(best, std::hypot(q.x - p.x - t * dx, q.y - p.y - t * dy));
  }
  return best;
}

// Random simple polygons over random facet fields: the solid cut to each is valid (closed,
// 2-manifold, outward, no self-intersection, after float32 rounding), lies within the outline
// and the object, and is tagged with its outline as Side.
TEST(Solid, PropertyRandomPolygonOutlinesGiveValidSolids) {
  int cut = 0;
  for (uint64_t seed = 0; seed < 300; ++seed) {
    Rng rng(seed, 91);
    ObjectSpec o;
    o.nx = 2 + int(rng.below(14));
    o.ny = 2 + int(rng.below(14));
    o.width = 5 + 40 * rng.uniform();
    o.height = 5 + 40 * rng.uniform();
    o.outline.kind = Outline::Kind::Polygon;
    o.outline.points = randomPolygon(rng, o.width, o.height);
    if (!polygonIsSimple(o.outline.points)) continue;
    FacetField f = field(o.nx, o.ny, o.width, o.height);
    const double slope = std::tan((5 + 30 * rng.uniform()) * M_PI / 180);
    for (size_t c = 0; c < f.cells(); ++c) {
      f.z0[c] = 1 + slope * (f.dx() + f.dy()) + 2 * rng.uniform();
      f.a[c] = slope * (2 * rng.uniform() - 1);
      f.b[c] = slope * (2 * rng.uniform() - 1);
    }
    const std::string what = "seed " + std::to_string(seed);
    MeshCheck check;
    TriMesh m;
    try {
      m = outlinedSolid(f, o, nullptr, check);
    } catch (const InputError&) {
      continue;  // the outline misses the object
    }
    ++cut;
    EXPECT_TRUE(check.validSolid()) << what << ": " << check.problem();
    const std::vector<Vec2> b = o.outline.boundary(o.width, o.height);
    for (const Vec3& v : m.vertices) {
      const bool inside = o.outline.contains(v.x, v.y, o.width, o.height);
      // (Within 0.002 mm: the cut keeps the outline's vertices that far off the grid's lines.)
      EXPECT_TRUE(inside || distanceToPolygon(b, v) < 2.5e-3) << what << ": vertex outside";
      EXPECT_LE(std::abs(v.x), 0.5 * o.width + 1e-4) << what;
      EXPECT_LE(std::abs(v.y), 0.5 * o.height + 1e-4) << what;
    }
    size_t sides = 0;
    for (Face k : m.faces) sides += k == Face::Side;
    EXPECT_GT(sides, 2 * b.size() / 3) << what;
    if (::testing::Test::HasFailure()) break;
  }
  EXPECT_GT(cut, 150);
}

// Random blob masks traced into rings, at the cell grid's resolution and twice it (their
// contours run along the walls between facets, the hardest case for the cut): one valid solid
// each, holes and all.
TEST(Solid, PropertyRandomMaskOutlinesGiveValidSolids) {
  int cut = 0;
  for (uint64_t seed = 0; seed < 60; ++seed) {
    Rng rng(seed, 17);
    ObjectSpec o;
    o.nx = o.ny = 8 + int(rng.below(17));
    o.width = o.height = 10 + 30 * rng.uniform();
    const int res = o.nx * (1 + int(seed % 2));
    Image mask(res, res, 0.f);
    const int blobs = 1 + int(rng.below(4));
    for (int b = 0; b < blobs; ++b) {
      const double cx = res * (0.3 + 0.4 * rng.uniform()), cy = res * (0.3 + 0.4 * rng.uniform());
      const double r = res * (0.1 + 0.25 * rng.uniform()), hole = rng.below(3) == 0 ? 0.4 * r : 0;
      for (int y = 0; y < res; ++y)
        for (int x = 0; x < res; ++x) {
          const double d = std::hypot(x + 0.5 - cx, y + 0.5 - cy);
          if (d < r && d >= hole) mask.at(x, y) = 1.f;
        }
    }
    o.outline.kind = Outline::Kind::Mask;
    try {
      o.outline.rings = maskRings(mask, o.width, o.height, "mask");
    } catch (const InputError&) {
      continue;  // several pieces
    }
    FacetField f = field(o.nx, o.ny, o.width, o.height);
    for (size_t c = 0; c < f.cells(); ++c) {
      f.z0[c] = 3 + rng.uniform();
      f.a[c] = 0.3 * (2 * rng.uniform() - 1);
      f.b[c] = 0.3 * (2 * rng.uniform() - 1);
    }
    MeshCheck check;
    outlinedSolid(f, o, nullptr, check);
    ++cut;
    EXPECT_TRUE(check.validSolid()) << "seed " << seed << ": " << check.problem();
    if (::testing::Test::HasFailure()) break;
  }
  EXPECT_GT(cut, 30);
}

// The ellipse inscribed in the object: every vertex of the cut solid within 0.01 mm of it.
TEST(Solid, CircleOutlineKeepsEveryVertexWithinTheCircle) {
  ObjectSpec o;
  o.nx = o.ny = 48;
  o.width = 40;
  o.height = 30;
  o.outline.kind = Outline::Kind::Circle;
  FacetField f = field(o.nx, o.ny, o.width, o.height);
  Rng rng(3);
  for (size_t c = 0; c < f.cells(); ++c) {
    f.z0[c] = 4 + rng.uniform();
    f.a[c] = 0.3 * (2 * rng.uniform() - 1);
    f.b[c] = 0.3 * (2 * rng.uniform() - 1);
  }
  MeshCheck check;
  const TriMesh m = outlinedSolid(f, o, nullptr, check);
  EXPECT_TRUE(check.validSolid()) << check.problem();
  double worst = 0;
  for (const Vec3& v : m.vertices) {
    // Distance outside the ellipse, to first order: (r - 1) times the local semi-axis.
    const double u = v.x / 20, w = v.y / 15, r = std::hypot(u, w);
    worst = std::max(worst, (r - 1) * std::hypot(20 * u, 15 * w) / std::max(r, 1e-9));
  }
  EXPECT_LT(worst, 0.01);
}

TEST(Solid, FacetEdgesCrossingInsideAWall) {
  FacetField f = field(2, 1, 10, 10);
  f.b[0] = 0.3;   // left facet rises to +y
  f.b[1] = -0.3;  // right facet falls: their shared edge crosses at y = 0
  SolidStats st;
  expectValid(f, "crossing", &st);
  EXPECT_EQ(st.crossings, 1u);
}

TEST(Solid, ZeroHeightWallsAddNoWallTriangles) {
  FacetField f = field(3, 3, 9, 9);
  SolidStats st;
  const MeshCheck c = expectValid(f, "flat", &st);
  EXPECT_EQ(st.walls_triangles, 0u);
  EXPECT_EQ(st.wall_area, 0.0);
  // Coplanar tilted neighbours also meet exactly.
  FacetField g = field(4, 1, 8, 2);
  for (int i = 0; i < 4; ++i) {
    g.a[i] = 0.2;
    g.z0[i] = 5 + 0.2 * g.xCenter(i);
  }
  expectValid(g, "one plane", &st);
  EXPECT_EQ(st.wall_area, 0.0);
  (void)c;
}

TEST(Solid, FourFacetsAtACornerAllAtDifferentHeights) {
  // Every ordering of four distinct corner heights around a grid point, saddles included.
  const double levels[4] = {5.0, 5.3, 5.7, 6.2};
  int perm[4] = {0, 1, 2, 3};
  size_t notches = 0;
  do {
    FacetField f = field(2, 2, 4, 4);
    const int corner_of_cell[4] = {2, 3, 1, 0};  // corners at the centre: SW, SE, NW, NE cells
    (void)corner_of_cell;
    // Flat facets at the given levels make the corner heights exactly those levels.
    for (int c = 0; c < 4; ++c) f.z0[c] = levels[perm[c]];
    SolidStats st;
    expectValid(f, "permutation", &st);
    notches += st.notches;
  } while (std::next_permutation(perm, perm + 4));
  EXPECT_GT(notches, 0u);  // the diagonal orders are saddles
}

TEST(Solid, FacetsAtTheTiltLimit) {
  const double slope = std::tan(41.0 * M_PI / 180);  // just under PMMA's critical angle
  FacetField f = field(6, 6, 12, 12);
  for (size_t c = 0; c < f.cells(); ++c) {
    f.z0[c] = 8;
    f.a[c] = (c % 2 ? 1 : -1) * slope;
    f.b[c] = (c % 3 ? -1 : 1) * slope * 0.3;
  }
  expectValid(f, "tilt limit");
}

TEST(Solid, OneByOneAndOneByNGrids) {
  FacetField one = field(1, 1, 5, 5);
  one.a[0] = 0.3;
  expectValid(one, "1x1");
  for (auto [nx, ny] : {std::pair{1, 7}, std::pair{9, 1}}) {
    FacetField f = field(nx, ny, 10, 6);
    Rng rng(uint64_t(nx * 31 + ny));
    for (size_t c = 0; c < f.cells(); ++c)
      f.a[c] = 0.4 * rng.uniform() - 0.2, f.b[c] = 0.4 * rng.uniform() - 0.2;
    expectValid(f, "1xN");
  }
}

TEST(Solid, TinyCellsAndAMetreSizedObject) {
  FacetField tiny = field(40, 40, 2, 2);  // 0.05 mm cells
  FacetField big = field(8, 8, 1000, 1000);
  Rng rng(9);
  for (size_t c = 0; c < tiny.cells(); ++c)
    tiny.z0[c] = 1.0, tiny.a[c] = 0.5 * rng.uniform() - 0.25,
    tiny.b[c] = 0.5 * rng.uniform() - 0.25;
  for (size_t c = 0; c < big.cells(); ++c)
    big.z0[c] = 200.0, big.a[c] = 0.5 * rng.uniform() - 0.25, big.b[c] = 0.5 * rng.uniform() - 0.25;
  expectValid(tiny, "0.05 mm cells");
  expectValid(big, "1 m object");
}

/// The share of the front's area (seen from above) whose triangle's normal is more than
/// `bound` rad off its cell's facet normal.
double frontAreaTiltedBeyond(const TriMesh& m, const FacetField& f, double bound) {
  double off = 0, total = 0;
  for (size_t t = 0; t < m.triangles.size(); ++t) {
    if (m.faces[t] != Face::Front) continue;
    const auto& tri = m.triangles[t];
    const Vec3 &a = m.vertices[tri[0]], &b = m.vertices[tri[1]], &c = m.vertices[tri[2]];
    const Vec3 centre = (a + b + c) / 3.0;
    const int i = std::clamp(int((centre.x - f.xEdge(0)) / f.dx()), 0, f.nx - 1);
    const int j = std::clamp(int((centre.y - f.yEdge(0)) / f.dy()), 0, f.ny - 1);
    const size_t cell = size_t(j) * f.nx + i;
    const Vec3 n = cross(b - a, c - a);
    const Vec3 want = normalize(Vec3{-f.a[cell], -f.b[cell], 1});
    const double area = 0.5 * n.z;
    total += area;
    if (std::acos(std::clamp(dot(normalize(n), want), -1.0, 1.0)) > bound) off += area;
  }
  return off / total;
}

/// n x n facets over 40 mm, each the tangent plane at its centre of the smooth surface
/// h = 5 + 0.3 sin(x / 7) cos(y / 9).
FacetField smoothTangentFacets(int n) {
  FacetField f = field(n, n, 40, 40);
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const double x = f.xCenter(i), y = f.yCenter(j);
      const size_t c = size_t(j) * n + i;
      f.z0[c] = 5 + 0.3 * std::sin(x / 7) * std::cos(y / 9);
      f.a[c] = 0.3 / 7 * std::cos(x / 7) * std::cos(y / 9);
      f.b[c] = -0.3 / 9 * std::sin(x / 7) * std::sin(y / 9);
    }
  return f;
}

// A smooth surface's tangent facets meet their neighbours within a hair (integrated heights
// do this everywhere): merging those corners tilts the facets, by at most about the merge
// fraction, whatever the grid (only the saddles' small notches, by design, are steeper). A
// fixed merge size (64 float32 steps at the object's size) tilted 58% of the 256^2 grid's
// front past the bound for a 5e-5 merge, by up to 1e-3 rad: half a pixel at 200 mm.
TEST(Solid, MergedHeightsTiltFacetsByTheMergeFractionAtMost) {
  for (int n : {64, 256}) {
    const FacetField f = smoothTangentFacets(n);
    for (double merge : {5e-4, 5e-5}) {
      SolidOptions o;
      o.merge_fraction = merge;
      TriMesh m = buildSolid(f, o);
      EXPECT_LT(frontAreaTiltedBeyond(m, f, 3 * merge + 2e-5), 0.01)
          << n << "^2 cells, merge " << merge;
    }
  }
}

// With no merge asked for, heights are still one within the builder's float32 tolerance, and
// a design whose model is exact (the mirror example at 256^2 cells, merge at that floor) sees
// every tilt it leaves: at 16 float32 steps of the largest height 9.5% of the smooth surface's
// 256^2 front tilted past 2e-5 rad, and the mirror's closed solid read 0.0147 against 0.0121
// for its facets; at 2^-22 of it 0.12% (the saddles' notches), and the mirror reads 0.0124.
TEST(Solid, UnmergedHeightsTiltFacetsByFloat32StepsAtMost) {
  const FacetField f = smoothTangentFacets(256);
  SolidOptions o;
  o.merge_fraction = 0;
  SolidStats st;
  TriMesh m = buildSolid(f, o, &st);
  EXPECT_LE(st.merge_mm, std::ldexp(5.3, -22));
  EXPECT_LT(frontAreaTiltedBeyond(m, f, 2e-5), 0.01);  // 2^-20 of it: 9.5%
  roundToFloat(m);
  weldExact(m);
  EXPECT_TRUE(checkMesh(m).validSolid());
}

// Heights a few float32 steps apart, no merge: the builder's tolerance alone keeps them apart
// or one, and rounding to float32 then neither merges nor folds anything (many seeded fields of
// near ties, 0 to 40 float32 steps apart at heights up to 8 mm).
TEST(Solid, PropertyHeightsFloat32StepsApartStayValidWhenRounded) {
  for (uint64_t seed = 0; seed < 300; ++seed) {
    Rng rng(seed, 91);
    const int nx = 2 + int(rng.below(7)), ny = 2 + int(rng.below(7));
    FacetField f = field(nx, ny, 5 + 35 * rng.uniform(), 5 + 35 * rng.uniform());
    const double level = 2 + 6 * rng.uniform();
    const double step = std::ldexp(1.0, std::ilogb(level) - 23);  // float32's step there
    const double slope = seed % 2 ? 0.0 : 1e-4 * rng.uniform();
    for (size_t c = 0; c < f.cells(); ++c) {
      f.z0[c] = level + step * double(rng.below(41));
      f.a[c] = slope * (2 * rng.uniform() - 1);
      f.b[c] = slope * (2 * rng.uniform() - 1);
    }
    SolidOptions o;
    o.merge_fraction = 0;
    // (Near ties leave the re-cut a few regions it keeps as built, as they did before.)
    expectValid(f, "seed " + std::to_string(seed), nullptr, o, RecutKeeps::Some);
    if (::testing::Test::HasFailure()) break;
  }
}

// Two flat cells side by side, 0.6 of the merge size apart in height: they meet at their mean
// height, with no wall between them (the lower one would tilt the upper facet twice as much).
TEST(Solid, MergedHeightsMeetAtTheirMean) {
  FacetField f = field(2, 1, 2, 1);
  SolidOptions o;
  o.merge_fraction = 1e-3;  // of the 1 mm cell side
  f.z0 = {5.0, 5.0 + 0.6e-3};
  const TriMesh m = buildSolid(f, o);
  ASSERT_TRUE(checkMesh(m).validSolid());
  // The front's vertices on the shared side x = 0: one height per end, the mean.
  size_t on_side = 0;
  for (const Vec3& v : m.vertices)
    if (std::abs(v.x) < 1e-9 && v.z > 1) {
      EXPECT_NEAR(v.z, 5.0 + 0.3e-3, 1e-12);
      ++on_side;
    }
  EXPECT_EQ(on_side, 2u);
  for (size_t t = 0; t < m.triangles.size(); ++t) EXPECT_NE(m.faces[t], Face::Wall);
}

TEST(Solid, Grid512x512) {
  FacetField f = field(512, 512, 100, 100);
  Rng rng(512);
  for (size_t c = 0; c < f.cells(); ++c)
    f.a[c] = 0.6 * rng.uniform() - 0.3, f.b[c] = 0.6 * rng.uniform() - 0.3;
  const MeshCheck m = expectValid(f, "512x512");
  EXPECT_GT(m.triangles, 2u * 512 * 512);
}

TEST(Validate, DetectsBrokenMeshes) {
  FacetField f = field(2, 2, 4, 4);
  TriMesh good = buildSolid(f);
  EXPECT_TRUE(checkMesh(good).validSolid());
  TriMesh open = good;
  open.triangles.pop_back();
  EXPECT_FALSE(checkMesh(open).closed);
  TriMesh flipped = good;
  flipOrientation(flipped);
  const MeshCheck fc = checkMesh(flipped);
  EXPECT_TRUE(fc.closed);
  EXPECT_FALSE(fc.outward);
  TriMesh degenerate = good;
  degenerate.vertices.push_back(good.vertices[0]);
  degenerate.triangles.push_back({0, 1, uint32_t(degenerate.vertices.size() - 1)});
  EXPECT_GT(checkMesh(degenerate).degenerate_faces, 0u);
}

// checkMesh's own polygon-mesh test never says yes where CGAL's says no, and says yes on
// every valid solid; over random corruptions of random solids (a triangle removed, repeated,
// flipped, two vertices merged, a vertex of another part shared).
TEST(Validate, FastPolygonMeshTestAgreesWithCgal) {
  int fast_yes = 0, cgal_yes = 0, cases = 0, direct_built = 0;
  for (int trial = 0; trial < 300; ++trial) {
    Rng r(uint64_t(trial), 91);
    auto rng = [&] { return r.below(1u << 30); };
    const int nx = 1 + int(rng() % 4), ny = 1 + int(rng() % 4);
    FacetField f = field(nx, ny, 2.0 * nx, 2.0 * ny);
    for (size_t c = 0; c < f.cells(); ++c) {
      f.z0[c] = 2 + r.uniform();
      f.a[c] = 0.3 * (2 * r.uniform() - 1);
      f.b[c] = 0.3 * (2 * r.uniform() - 1);
    }
    TriMesh m = buildSolid(f);
    EXPECT_TRUE(soupIsPolygonMesh(m, true));
    const int kind = trial % 6;
    auto tri = [&] { return size_t(rng() % m.triangles.size()); };
    auto vert = [&] { return uint32_t(rng() % m.vertices.size()); };
    if (kind == 0) m.triangles.erase(m.triangles.begin() + long(tri()));
    if (kind == 1) m.triangles.push_back(m.triangles[tri()]);
    if (kind == 2) std::swap(m.triangles[tri()][0], m.triangles[tri()][1]);
    if (kind == 3) {  // merge two vertices
      const uint32_t a = vert(), b = vert();
      for (auto& t : m.triangles)
        for (uint32_t& v : t)
          if (v == b) v = a;
      std::vector<std::array<uint32_t, 3>> kept;
      for (const auto& t : m.triangles)
        if (t[0] != t[1] && t[1] != t[2] && t[0] != t[2]) kept.push_back(t);
      m.triangles = kept;
      if (m.triangles.empty()) continue;
    }
    if (kind == 4) {  // a second copy of the solid that shares one vertex with the first
      const uint32_t n = uint32_t(m.vertices.size()), shared = vert();
      const size_t nt = m.triangles.size();
      m.vertices.insert(m.vertices.end(), m.vertices.begin(), m.vertices.end());
      for (size_t k = 0; k < nt; ++k) {
        auto t = m.triangles[k];
        for (uint32_t& v : t) v = v == shared ? shared : v + n;
        m.triangles.push_back(t);
      }
    }
    const bool fast = soupIsPolygonMesh(m, true), cgal = soupIsPolygonMesh(m, false);
    EXPECT_TRUE(!fast || cgal) << "trial " << trial << " kind " << kind;
    // The direct build takes exactly the closed polygon meshes, and makes CGAL's mesh of them;
    // the whole check says the same either way.
    const DirectBuild direct = directBuildAgainstCgal(m);
    EXPECT_NE(direct, DirectBuild::Differs) << "trial " << trial << " kind " << kind;
    std::vector<char> used(m.vertices.size(), 0);
    for (const auto& t : m.triangles)
      for (uint32_t v : t) used[v] = 1;
    const bool all_used = std::find(used.begin(), used.end(), 0) == used.end();
    EXPECT_EQ(direct == DirectBuild::Agrees, cgal && all_used && checkMesh(m).closed)
        << "trial " << trial << " kind " << kind;
    direct_built += direct == DirectBuild::Agrees;
    CheckOptions general;
    general.direct_build = false;
    expectSameCheck(checkMesh(m), checkMesh(m, general),
                    "trial " + std::to_string(trial) + " kind " + std::to_string(kind));
    if (kind == 5) {
      EXPECT_TRUE(fast && cgal);
    }
    fast_yes += fast;
    cgal_yes += cgal;
    ++cases;
  }
  // The corruptions really produce both answers, and the fast test is not needlessly strict.
  EXPECT_GT(cgal_yes, 50);
  EXPECT_LT(cgal_yes, cases - 50);
  EXPECT_EQ(fast_yes, cgal_yes);
  EXPECT_GT(direct_built, 50);
}

// The self-intersection test tile by tile finds the same pairs as CGAL's one call on the whole
// mesh: random solids with random vertices moved (up to a cell, so that faces cross), checked
// with tiles of 40 to 400 faces (so a face reaches several tiles), and with a cap of 5. Half
// the solids are flat terraces (facets at three heights, untilted) whose vertices move only
// sideways: neighbours stay exactly coplanar, so a moved vertex folds coplanar triangles over
// each other, the pairs the tiles' own clearing of neighbours must leave to CGAL.
TEST(Validate, TiledSelfIntersectionsAgreeWithOneCall) {
  int intersecting = 0, capped = 0, flat_intersecting = 0;
  for (int trial = 0; trial < 120; ++trial) {
    Rng r(uint64_t(trial), 93);
    const bool flat = trial % 2 == 1;
    const int nx = 2 + int(r.below(12)), ny = 2 + int(r.below(12));
    FacetField f = field(nx, ny, 2.0 * nx, 2.0 * ny);
    for (size_t c = 0; c < f.cells(); ++c) {
      f.z0[c] = flat ? 2 + 0.5 * r.below(3) : 2 + r.uniform();
      f.a[c] = flat ? 0 : 0.3 * (2 * r.uniform() - 1);
      f.b[c] = flat ? 0 : 0.3 * (2 * r.uniform() - 1);
    }
    TriMesh m = buildSolid(f);
    const int moved = int(r.below(4));
    for (int k = 0; k < moved; ++k) {
      Vec3& v = m.vertices[r.below(uint32_t(m.vertices.size()))];
      v = {v.x + 2 * (2 * r.uniform() - 1), v.y + 2 * (2 * r.uniform() - 1),
           flat ? v.z : v.z + 2 * (2 * r.uniform() - 1)};
    }
    CheckOptions whole, tiled, whole5, tiled5;
    whole.tile_faces = whole5.tile_faces = 0;
    tiled.tile_faces = tiled5.tile_faces = 40 + r.below(360);
    whole.max_self_intersections = tiled.max_self_intersections = 1u << 30;
    whole5.max_self_intersections = tiled5.max_self_intersections = 5;
    const MeshCheck a = checkMesh(m, whole), b = checkMesh(m, tiled);
    const std::string what = "trial " + std::to_string(trial);
    ASSERT_EQ(a.degenerate_faces, b.degenerate_faces) << what;
    EXPECT_EQ(a.self_intersections, b.self_intersections) << what;
    EXPECT_FALSE(a.self_intersection_capped || b.self_intersection_capped) << what;
    const MeshCheck a5 = checkMesh(m, whole5), b5 = checkMesh(m, tiled5);
    EXPECT_EQ(a5.self_intersection_capped, b5.self_intersection_capped) << what;
    EXPECT_EQ(a5.self_intersections, b5.self_intersections) << what;
    intersecting += a.self_intersections > 0;
    flat_intersecting += flat && a.self_intersections > 0;
    capped += a5.self_intersection_capped;
  }
  // The moved vertices do make solids that cross themselves, some many times, flat ones too.
  EXPECT_GT(intersecting, 30);
  EXPECT_GT(flat_intersecting, 10);
  EXPECT_GT(capped, 10);
}

// A triangle folded over its coplanar neighbour: a vertex of a flat sheet's front moved
// sideways past the edge it shares with the next triangle. Both triangles lie in one plane and
// overlap; the tiles' clearing of edge neighbours must not clear them.
TEST(Validate, CoplanarFoldIsASelfIntersection) {
  FacetField f = field(3, 3, 6, 6);
  for (size_t c = 0; c < f.cells(); ++c) f.z0[c] = 2, f.a[c] = f.b[c] = 0;
  const TriMesh flat = buildSolid(f);
  ASSERT_TRUE(checkMesh(flat).validSolid());
  int folds = 0, tried = 0;
  for (uint32_t v = 0; v < flat.vertices.size(); ++v) {
    const Vec3 p = flat.vertices[v];
    if (std::abs(p.z - 2) > 1e-12 || std::abs(p.x) > 1.01 || std::abs(p.y) > 1.01) continue;
    for (const Vec3 d : {Vec3{2.5, 0.3, 0}, Vec3{-0.3, -2.5, 0}}) {
      TriMesh m = flat;
      m.vertices[v] = p + d;  // still in the plane z = 2, past the cells around it
      CheckOptions whole, tiled;
      whole.tile_faces = 0;
      tiled.tile_faces = 8;
      const MeshCheck a = checkMesh(m, whole), b = checkMesh(m, tiled);
      EXPECT_EQ(a.self_intersections, b.self_intersections) << "vertex " << v;
      folds += b.self_intersections > 0;
      ++tried;
    }
  }
  EXPECT_GT(tried, 4);
  EXPECT_EQ(folds, tried);
}

// The regions need every edge shared by exactly two triangles: an open or a fanned edge is
// refused, named by how many triangles it has.
TEST(PlanarRegions, RefuseAnEdgeNotSharedByTwoTriangles) {
  TriMesh tet;
  tet.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  tet.triangles = {{0, 2, 1}, {0, 1, 3}, {1, 2, 3}, {0, 3, 2}};
  const std::vector<PlanarRegion> regions = planarRegions(tet);
  ASSERT_EQ(regions.size(), 4u);  // no two faces coplanar
  for (const PlanarRegion& r : regions) {
    ASSERT_EQ(r.loops.size(), 1u);
    EXPECT_EQ(r.loops[0].size(), 3u);
  }
  TriMesh open = tet;
  open.triangles.pop_back();
  try {
    planarRegions(open);
    ADD_FAILURE() << "an open mesh was accepted";
  } catch (const InternalError& e) {
    EXPECT_NE(std::string(e.what()).find("an edge has 1 triangles"), std::string::npos) << e.what();
  }
  TriMesh fan = tet;
  fan.vertices.push_back({1, 1, -1});
  fan.triangles.push_back({0, 1, 4});  // a third triangle on edge 0-1
  fan.triangles.push_back({1, 0, 4});
  try {
    planarRegions(fan);
    ADD_FAILURE() << "an edge with three triangles was accepted";
  } catch (const InternalError& e) {
    EXPECT_NE(std::string(e.what()).find("an edge has"), std::string::npos) << e.what();
  }
}

// Every coordinate of every vertex, whatever their number (a vectorised loop's remainder too).
TEST(Mesh, RoundToFloatRoundsEveryCoordinate) {
  for (int n = 1; n <= 9; ++n) {
    TriMesh m;
    for (int k = 0; k < n; ++k) m.vertices.push_back({1.0 - 1e-9, 2.0 + 1e-9, -(1.0 - 1e-9)});
    roundToFloat(m);
    for (const Vec3& v : m.vertices) {
      EXPECT_EQ(v.x, 1.0) << n;
      EXPECT_EQ(v.y, 2.0) << n;
      EXPECT_EQ(v.z, -1.0) << n;
    }
  }
}

// A cut can leave a needle shorter than float32 resolves (corefinement to the disc's outline at
// 256^2 did): a unit cube with one edge split a nanometre from its end, which float32 cannot tell
// apart from the end. Rounding makes the
// needles' two near corners one vertex, and each needle's edges back and forth between the
// same two vertices leave that edge shared by three triangles; with the collapsed triangles
// dropped the cube is whole again.
TEST(Solid, NeedlesThatRoundingCollapsesAreDropped) {
  TriMesh cube;
  for (int k = 0; k < 8; ++k)
    cube.vertices.push_back({double(k & 1), double(k >> 1 & 1), double(k >> 2)});
  // Outward, counter-clockwise seen from outside.
  cube.triangles = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                    {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
  ASSERT_TRUE(checkMesh(cube).validSolid()) << checkMesh(cube).problem();
  // Edge 0-2 (x = 0, z = 0) is shared by triangles 0 (0 -> 2) and 8 (2 -> 0): split it at p.
  TriMesh cut = cube;
  const uint32_t p = uint32_t(cut.vertices.size());
  cut.vertices.push_back({0.0, 1.0 - 1e-9, 0.0});  // rounds onto vertex 2
  cut.triangles[0] = {0, p, 1};
  cut.triangles.push_back({p, 2, 1});
  cut.triangles[8] = {p, 0, 4};
  cut.triangles.push_back({2, p, 4});
  ASSERT_TRUE(checkMesh(cut).validSolid()) << checkMesh(cut).problem();
  roundToFloat(cut);
  weldExact(cut);
  EXPECT_FALSE(checkMesh(cut).validSolid());
  EXPECT_EQ(dropCollapsedTriangles(cut), 2u);
  const MeshCheck c = checkMesh(cut);
  EXPECT_TRUE(c.validSolid()) << c.problem();
  EXPECT_NEAR(c.volume_mm3, 1.0, 1e-12);
  EXPECT_EQ(cut.triangles.size(), 12u);
}

}  // namespace
}  // namespace caustica
