#include "core/mesh.h"

#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <vector>

namespace caustica {

double Box3::magnitude() const {
  if (empty()) return 0.0;
  double m = 0.0;
  for (int i = 0; i < 3; ++i) m = std::max({m, std::abs(lo[i]), std::abs(hi[i])});
  return m;
}

Box3 boundingBox(const TriMesh& mesh) {
  Box3 b;
  for (const Vec3& v : mesh.vertices) b.extend(v);
  return b;
}

double signedVolume(const TriMesh& mesh) {
  double v = 0.0;
  for (const auto& t : mesh.triangles)
    v += dot(mesh.vertices[t[0]], cross(mesh.vertices[t[1]], mesh.vertices[t[2]]));
  return v / 6.0;
}

double surfaceArea(const TriMesh& mesh) {
  double a = 0.0;
  for (const auto& t : mesh.triangles) {
    const Vec3& p = mesh.vertices[t[0]];
    a += 0.5 * length(cross(mesh.vertices[t[1]] - p, mesh.vertices[t[2]] - p));
  }
  return a;
}

void flipOrientation(TriMesh& mesh) {
  for (auto& t : mesh.triangles) std::swap(t[1], t[2]);
}

void weldExact(TriMesh& mesh) {
  // The vertices in the order the triangles first use them; a point's welded index is its
  // rank in that order among distinct points.
  std::vector<uint32_t> order, rank(mesh.vertices.size(), UINT32_MAX);
  order.reserve(mesh.vertices.size());
  for (const auto& t : mesh.triangles)
    for (uint32_t v : t)
      if (rank[v] == UINT32_MAX) {
        rank[v] = uint32_t(order.size());
        order.push_back(v);
      }
  // Equal points sorted together by their bits (-0.0 and 0.0 are one point; a point with a NaN
  // equals no other), the first used first.
  struct Key {
    std::array<uint64_t, 3> bits;
    uint32_t k;
    bool nan;
    bool samePoint(const Key& o) const {
      return bits[0] == o.bits[0] && bits[1] == o.bits[1] && bits[2] == o.bits[2];
    }
    // Word by word: std::array's comparisons call memcmp, which was most of the sort's time.
    bool operator<(const Key& o) const {
      if (bits[0] != o.bits[0]) return bits[0] < o.bits[0];
      if (bits[1] != o.bits[1]) return bits[1] < o.bits[1];
      if (bits[2] != o.bits[2]) return bits[2] < o.bits[2];
      return k < o.k;
    }
  };
  std::vector<Key> keys(order.size());
  std::vector<Vec3> points(order.size());
  tbb::parallel_for(size_t(0), order.size(), [&](size_t k) {
    const Vec3& v = mesh.vertices[order[k]];
    const Vec3 p{v.x + 0.0, v.y + 0.0, v.z + 0.0};
    points[k] = p;
    Key& key = keys[k];
    std::memcpy(&key.bits[0], &p.x, 8);
    std::memcpy(&key.bits[1], &p.y, 8);
    std::memcpy(&key.bits[2], &p.z, 8);
    key.k = uint32_t(k);
    key.nan = std::isnan(p.x) || std::isnan(p.y) || std::isnan(p.z);
  });
  tbb::parallel_sort(keys.begin(), keys.end());
  std::vector<uint32_t> first(order.size());  // per rank: the first-used rank of its point
  for (size_t i = 0, j; i < keys.size(); i = j) {
    for (j = i + 1; j < keys.size() && !keys[i].nan && keys[j].samePoint(keys[i]); ++j)
      first[keys[j].k] = keys[i].k;
    first[keys[i].k] = keys[i].k;
  }
  std::vector<Vec3> welded;
  std::vector<uint32_t> index(order.size());
  for (size_t k = 0; k < order.size(); ++k) {
    if (first[k] == k) {
      index[k] = uint32_t(welded.size());
      welded.push_back(points[k]);
    } else {
      index[k] = index[first[k]];  // an earlier rank: already numbered
    }
  }
  for (auto& t : mesh.triangles)
    for (uint32_t& v : t) v = index[rank[v]];
  mesh.vertices = std::move(welded);
}

void roundToFloat(TriMesh& mesh) {
  // (g++ 12.2's SLP vectoriser rounded z alone here: CMakeLists.txt turns it off.)
  for (Vec3& v : mesh.vertices) {
    v.x = static_cast<float>(v.x);
    v.y = static_cast<float>(v.y);
    v.z = static_cast<float>(v.z);
  }
}

size_t dropCollapsedTriangles(TriMesh& mesh) {
  const bool tagged = mesh.faces.size() == mesh.triangles.size();
  size_t kept = 0;
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const auto& tri = mesh.triangles[t];
    if (tri[0] == tri[1] || tri[1] == tri[2] || tri[2] == tri[0]) continue;
    mesh.triangles[kept] = tri;
    if (tagged) mesh.faces[kept] = mesh.faces[t];
    ++kept;
  }
  const size_t dropped = mesh.triangles.size() - kept;
  mesh.triangles.resize(kept);
  if (tagged) mesh.faces.resize(kept);
  return dropped;
}

std::vector<Face> faceKinds(const TriMesh& mesh) {
  if (mesh.faces.size() == mesh.triangles.size()) return mesh.faces;
  const Box3 b = boundingBox(mesh);
  const double tol = 1e-6 * std::max(1.0, b.magnitude());
  std::vector<Face> kinds(mesh.triangles.size(), Face::Front);
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const Vec3 &p0 = mesh.vertices[mesh.triangles[t][0]], &p1 = mesh.vertices[mesh.triangles[t][1]],
               &p2 = mesh.vertices[mesh.triangles[t][2]];
    const Vec3 n = cross(p1 - p0, p2 - p0);
    const double len = length(n);
    if (!(len > 0)) continue;
    const double nz = n.z / len;
    if (nz < -1e-6) kinds[t] = Face::Back;
    if (std::abs(nz) > 1e-6) continue;
    const Vec3 c = (p0 + p1 + p2) / 3.0;
    const bool inside =
        c.x > b.lo.x + tol && c.x < b.hi.x - tol && c.y > b.lo.y + tol && c.y < b.hi.y - tol;
    kinds[t] = inside ? Face::Wall : Face::Side;
  }
  return kinds;
}

}  // namespace caustica
