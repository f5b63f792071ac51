#include "geometry/planar_regions.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <cmath>
#include <cstring>

#include "core/error.h"

namespace caustica {
namespace {

constexpr uint32_t kNone = ~uint32_t(0);

/// For each triangle edge 3t+e (from vertex e to vertex e+1), the edge 3t'+e' that runs the
/// other way; throws when an edge is not shared by exactly two triangles (the first such edge
/// in the order of its lower and then its upper vertex).
std::vector<uint32_t> oppositeEdges(const TriMesh& m) {
  const size_t ne = 3 * m.triangles.size(), nv = m.vertices.size();
  auto ends = [&](uint32_t edge, uint32_t& lo, uint32_t& hi) {
    const auto& tri = m.triangles[edge / 3];
    const uint32_t a = tri[edge % 3], b = tri[(edge % 3 + 1) % 3];
    lo = std::min(a, b);
    hi = std::max(a, b);
  };
  // Every edge under its lower vertex (a counting sort, in edge order), then each vertex's few
  // edges by their upper vertex.
  std::vector<uint32_t> first(nv + 1, 0);
  uint32_t lo, hi;
  for (uint32_t e = 0; e < ne; ++e) {
    ends(e, lo, hi);
    CAUSTICA_CHECK(hi < nv, "a triangle names a missing vertex");
    ++first[lo + 1];
  }
  for (size_t v = 0; v < nv; ++v) first[v + 1] += first[v];
  // (upper vertex, edge) in one key per edge, so that a bucket's sort orders by both.
  std::vector<uint64_t> key(ne);
  {
    std::vector<uint32_t> fill(first.begin(), first.end() - 1);
    for (uint32_t e = 0; e < ne; ++e) {
      ends(e, lo, hi);
      key[fill[lo]++] = uint64_t(hi) << 32 | e;
    }
  }
  std::vector<uint32_t> opp(ne, kNone);
  for (size_t v = 0; v < nv; ++v) {
    const auto b = key.begin() + first[v], end = key.begin() + first[v + 1];
    std::sort(b, end);
    for (auto k = b; k != end;) {
      auto g = k + 1;
      while (g != end && *g >> 32 == *k >> 32) ++g;
      if (g - k != 2)
        throw InternalError("planar regions need a closed 2-manifold mesh: an edge has " +
                            std::to_string(g - k) + " triangles");
      const auto e0 = uint32_t(*k), e1 = uint32_t(*(k + 1));
      opp[e0] = e1;
      opp[e1] = e0;
      k = g;
    }
  }
  return opp;
}

Vec3 areaVector(const TriMesh& m, uint32_t t) {
  const auto& tri = m.triangles[t];
  const Vec3& p = m.vertices[tri[0]];
  return 0.5 * cross(m.vertices[tri[1]] - p, m.vertices[tri[2]] - p);
}

/// Chains the region's boundary edges into loops, walking the triangle fan at each vertex so
/// that a loop that touches itself at a vertex is still followed correctly.
std::vector<std::vector<uint32_t>> boundaryLoops(const TriMesh& m,
                                                 const std::vector<uint32_t>& tris,
                                                 const std::vector<uint32_t>& region,
                                                 const std::vector<uint32_t>& opp, uint32_t id) {
  auto vertexOf = [&](uint32_t edge) { return m.triangles[edge / 3][edge % 3]; };
  auto next = [](uint32_t edge) { return 3 * (edge / 3) + (edge % 3 + 1) % 3; };
  auto isBoundary = [&](uint32_t edge) { return region[opp[edge] / 3] != id; };
  std::vector<uint32_t> boundary;
  for (uint32_t t : tris)
    for (uint32_t e = 0; e < 3; ++e)
      if (isBoundary(3 * t + e)) boundary.push_back(3 * t + e);
  std::sort(boundary.begin(), boundary.end());
  std::vector<char> used(boundary.size(), 0);
  auto mark = [&](uint32_t edge) {
    const size_t k = std::lower_bound(boundary.begin(), boundary.end(), edge) - boundary.begin();
    CAUSTICA_CHECK(k < boundary.size() && boundary[k] == edge && !used[k],
                   "a region's boundary does not close into loops");
    used[k] = 1;
  };
  std::vector<std::vector<uint32_t>> loops;
  for (size_t s = 0; s < boundary.size(); ++s) {
    if (used[s]) continue;
    std::vector<uint32_t> loop;
    uint32_t edge = boundary[s];
    do {
      mark(edge);
      loop.push_back(vertexOf(edge));
      uint32_t n = next(edge);  // starts at the end vertex of `edge`
      while (!isBoundary(n)) n = next(opp[n]);
      edge = n;
    } while (edge != boundary[s]);
    loops.push_back(std::move(loop));
  }
  return loops;
}

double loopArea(const TriMesh& m, const std::vector<uint32_t>& loop, const Vec3& n) {
  Vec3 s{0, 0, 0};
  const Vec3& o = m.vertices[loop[0]];
  for (size_t k = 1; k + 1 < loop.size(); ++k)
    s += cross(m.vertices[loop[k]] - o, m.vertices[loop[k + 1]] - o);
  return 0.5 * dot(s, n);
}

}  // namespace

std::vector<PlanarRegion> planarRegions(const TriMesh& m, const RegionOptions& opts) {
  const std::vector<uint32_t> opp = oppositeEdges(m);
  const std::vector<Face> kinds = faceKinds(m);
  const size_t nt = m.triangles.size();
  std::vector<double> area(nt);
  tbb::parallel_for(tbb::blocked_range<uint32_t>(0, uint32_t(nt), 4096), [&](const auto& ts) {
    for (uint32_t t = ts.begin(); t != ts.end(); ++t) area[t] = length(areaVector(m, t));
  });
  // Seeds in decreasing area (then by index: a stable sort's order): a large triangle's
  // normal is the accurate one. Sorted as keys, the area's bits reversed (a non-negative
  // double's bits order as its value does), which needs no look-up per comparison.
  std::vector<std::pair<uint64_t, uint32_t>> key(nt);
  tbb::parallel_for(tbb::blocked_range<uint32_t>(0, uint32_t(nt), 4096), [&](const auto& ts) {
    for (uint32_t t = ts.begin(); t != ts.end(); ++t) {
      uint64_t bits;
      std::memcpy(&bits, &area[t], sizeof bits);
      key[t] = {~bits, t};
    }
  });
  tbb::parallel_sort(key.begin(), key.end());
  std::vector<uint32_t> order(nt);
  for (size_t k = 0; k < nt; ++k) order[k] = key[k].second;
  std::vector<uint32_t> region(nt, kNone);
  std::vector<PlanarRegion> out;
  std::vector<uint32_t> stack;
  for (uint32_t seed : order) {
    if (region[seed] != kNone) continue;
    const uint32_t id = uint32_t(out.size());
    PlanarRegion r;
    r.face = kinds[seed];
    const Vec3 n0 = area[seed] > 0 ? areaVector(m, seed) / area[seed] : Vec3{0, 0, 0};
    const Vec3 p0 = m.vertices[m.triangles[seed][0]];
    auto onPlane = [&](uint32_t t) {
      for (uint32_t v : m.triangles[t])
        if (std::abs(dot(m.vertices[v] - p0, n0)) > opts.plane_tolerance_mm) return false;
      return dot(areaVector(m, t), n0) >= 0;
    };
    region[seed] = id;
    stack.assign(1, seed);
    while (!stack.empty()) {
      const uint32_t t = stack.back();
      stack.pop_back();
      r.triangles.push_back(t);
      for (uint32_t e = 0; e < 3; ++e) {
        const uint32_t u = opp[3 * t + e] / 3;
        if (region[u] != kNone || kinds[u] != r.face || !onPlane(u)) continue;
        region[u] = id;
        stack.push_back(u);
      }
    }
    std::sort(r.triangles.begin(), r.triangles.end());
    Vec3 sum{0, 0, 0};
    for (uint32_t t : r.triangles) sum += areaVector(m, t);
    r.normal = length(sum) > 0 ? sum / length(sum) : n0;
    out.push_back(std::move(r));
  }
  tbb::parallel_for(
      tbb::blocked_range<uint32_t>(0, uint32_t(out.size()), 64), [&](const auto& ids) {
        for (uint32_t id = ids.begin(); id != ids.end(); ++id) {
          PlanarRegion& r = out[id];
          r.loops = boundaryLoops(m, r.triangles, region, opp, id);
          std::stable_sort(r.loops.begin(), r.loops.end(), [&](const auto& a, const auto& b) {
            return loopArea(m, a, r.normal) > loopArea(m, b, r.normal);
          });
          Vec3 c{0, 0, 0};
          size_t count = 0;
          for (const auto& loop : r.loops)
            for (uint32_t v : loop) c += m.vertices[v], ++count;
          r.centroid = c / double(std::max<size_t>(count, 1));
        }
      });
  return out;
}

TriangleQuality triangleQuality(const TriMesh& m) {
  // Counts, a minimum and a maximum: the same whatever the split between threads.
  auto range = [&](const tbb::blocked_range<size_t>& ts, TriangleQuality q) {
    for (size_t i = ts.begin(); i != ts.end(); ++i) {
      const auto& t = m.triangles[i];
      const Vec3 &p0 = m.vertices[t[0]], &p1 = m.vertices[t[1]], &p2 = m.vertices[t[2]];
      const Vec3 n = cross(p1 - p0, p2 - p0);
      const double area = 0.5 * length(n);
      const double longest = std::max({length(p1 - p0), length(p2 - p1), length(p0 - p2)});
      if (!(area > 0) || !(longest > 0)) {
        ++q.degenerate;
        continue;
      }
      q.max_aspect_ratio = std::max(q.max_aspect_ratio, longest * longest / (2 * area));
      const Vec3* p[3] = {&p0, &p1, &p2};
      for (int k = 0; k < 3; ++k) {
        // atan2 of |cross| and dot keeps a thin triangle's small angle accurate.
        const Vec3 a = *p[(k + 1) % 3] - *p[k], b = *p[(k + 2) % 3] - *p[k];
        const double angle = std::atan2(length(cross(a, b)), dot(a, b));
        q.min_angle_deg = std::min(q.min_angle_deg, angle * 180.0 / M_PI);
      }
    }
    return q;
  };
  auto join = [](TriangleQuality a, const TriangleQuality& b) {
    a.degenerate += b.degenerate;
    a.max_aspect_ratio = std::max(a.max_aspect_ratio, b.max_aspect_ratio);
    a.min_angle_deg = std::min(a.min_angle_deg, b.min_angle_deg);
    return a;
  };
  TriangleQuality q = tbb::parallel_reduce(tbb::blocked_range<size_t>(0, m.triangles.size(), 8192),
                                           TriangleQuality{}, range, join);
  q.triangles = m.triangles.size();
  return q;
}

}  // namespace caustica
