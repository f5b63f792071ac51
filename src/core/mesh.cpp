#include "core/mesh.h"

#include <algorithm>
#include <cmath>
#include <unordered_map>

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

namespace {
struct Vec3BitsHash {
  size_t operator()(const Vec3& v) const {
    std::hash<double> h;
    size_t s = h(v.x);
    s ^= h(v.y) + 0x9e3779b97f4a7c15ull + (s << 6) + (s >> 2);
    s ^= h(v.z) + 0x9e3779b97f4a7c15ull + (s << 6) + (s >> 2);
    return s;
  }
};
}  // namespace

void weldExact(TriMesh& mesh) {
  std::unordered_map<Vec3, uint32_t, Vec3BitsHash> index;
  index.reserve(mesh.vertices.size());
  std::vector<Vec3> welded;
  std::vector<uint32_t> remap(mesh.vertices.size(), UINT32_MAX);
  for (auto& t : mesh.triangles) {
    for (uint32_t& vi : t) {
      if (remap[vi] == UINT32_MAX) {
        // -0.0 and 0.0 are one point.
        Vec3 p = mesh.vertices[vi];
        p = {p.x + 0.0, p.y + 0.0, p.z + 0.0};
        auto [it, inserted] = index.emplace(p, static_cast<uint32_t>(welded.size()));
        if (inserted) welded.push_back(p);
        remap[vi] = it->second;
      }
      vi = remap[vi];
    }
  }
  mesh.vertices = std::move(welded);
}

void roundToFloat(TriMesh& mesh) {
  for (Vec3& v : mesh.vertices)
    v = {static_cast<float>(v.x), static_cast<float>(v.y), static_cast<float>(v.z)};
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
