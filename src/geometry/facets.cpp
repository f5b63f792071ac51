#include "geometry/facets.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"
#include "optics/optics.h"

namespace caustica {

double FacetField::minCornerZ() const {
  double m = 1e300;
  for (size_t c = 0; c < cells(); ++c) {
    const double hx = 0.5 * dxAt(int(c % nx)), hy = 0.5 * dyAt(int(c / nx));
    m = std::min(m, z0[c] - std::abs(a[c]) * hx - std::abs(b[c]) * hy);
  }
  return m;
}

double FacetField::maxCornerZ() const {
  double m = -1e300;
  for (size_t c = 0; c < cells(); ++c) {
    const double hx = 0.5 * dxAt(int(c % nx)), hy = 0.5 * dyAt(int(c / nx));
    m = std::max(m, z0[c] + std::abs(a[c]) * hx + std::abs(b[c]) * hy);
  }
  return m;
}

double FacetField::minSide() const {
  double m = std::min(dx(), dy());
  for (size_t i = 0; i + 1 < x_edges.size(); ++i) m = std::min(m, x_edges[i + 1] - x_edges[i]);
  for (size_t j = 0; j + 1 < y_edges.size(); ++j) m = std::min(m, y_edges[j + 1] - y_edges[j]);
  return m;
}

FacetField facetsFromDirections(const ObjectSpec& obj, const Illumination& light,
                                const std::vector<Vec3>& d_out, double z_ref) {
  CAUSTICA_CHECK(d_out.size() == size_t(obj.nx) * obj.ny, "one direction per cell");
  CAUSTICA_CHECK(light.cells.size() == d_out.size(), "the light's cells are the object's");
  FacetField f;
  f.nx = obj.nx;
  f.ny = obj.ny;
  f.width = obj.width;
  f.height = obj.height;
  f.z0.assign(f.cells(), z_ref);
  f.a.resize(f.cells());
  f.b.resize(f.cells());
  for (size_t c = 0; c < f.cells(); ++c) {
    const Vec3 n = light.normalFor(c, d_out[c]);
    CAUSTICA_CHECK(n.z > 0, "facet normal must point up");
    f.a[c] = -n.x / n.z;
    f.b[c] = -n.y / n.z;
  }
  return f;
}

TriMesh facetSheet(const FacetField& f) {
  TriMesh m;
  m.vertices.reserve(4 * f.cells());
  m.triangles.reserve(2 * f.cells());
  for (int j = 0; j < f.ny; ++j)
    for (int i = 0; i < f.nx; ++i) {
      const size_t c = size_t(j) * f.nx + i;
      const double x0 = f.xEdge(i), x1 = f.xEdge(i + 1), y0 = f.yEdge(j), y1 = f.yEdge(j + 1);
      const uint32_t base = uint32_t(m.vertices.size());
      m.vertices.push_back({x0, y0, f.zAt(c, x0, y0)});
      m.vertices.push_back({x1, y0, f.zAt(c, x1, y0)});
      m.vertices.push_back({x1, y1, f.zAt(c, x1, y1)});
      m.vertices.push_back({x0, y1, f.zAt(c, x0, y1)});
      m.triangles.push_back({base, base + 1, base + 2});
      m.triangles.push_back({base, base + 2, base + 3});
    }
  return m;
}

double maxTiltDeg(const FacetField& f) {
  double m = 0;
  for (size_t c = 0; c < f.cells(); ++c)
    m = std::max(m, std::atan(std::hypot(f.a[c], f.b[c])) * 180.0 / M_PI);
  return m;
}

}  // namespace caustica
