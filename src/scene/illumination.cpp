#include "scene/illumination.h"

#include <cmath>

#include "core/error.h"
#include "optics/optics.h"

namespace caustica {
namespace {

/// Where the central ray that reaches back-face point (x, y) crosses the reference plane.
Vec2 throughGlass(const Light& l, double ior, double thickness, double x, double y) {
  const Vec3 d = directionInGlass(l.incidentAt(x, y), ior);
  return {x + thickness * d.x / d.z, y + thickness * d.y / d.z};
}

/// The back-face point whose central ray crosses the reference plane at `target` (Newton on
/// the smooth, monotone map through the glass), and the map's Jacobian determinant there.
Vec2 backFacePoint(const Light& l, double ior, double thickness, const Vec2& target,
                   double& jacobian) {
  Vec2 p = target;
  const double h = 1e-6 * std::max(1.0, thickness);
  jacobian = 1;
  for (int it = 0; it < 30; ++it) {
    const Vec2 f = throughGlass(l, ior, thickness, p.x, p.y);
    const Vec2 fx = throughGlass(l, ior, thickness, p.x + h, p.y);
    const Vec2 fy = throughGlass(l, ior, thickness, p.x, p.y + h);
    const double a = (fx.x - f.x) / h, b = (fy.x - f.x) / h;
    const double c = (fx.y - f.y) / h, d = (fy.y - f.y) / h;
    jacobian = a * d - b * c;
    const double rx = target.x - f.x, ry = target.y - f.y;
    if (std::hypot(rx, ry) < 1e-12 * std::max(1.0, thickness)) break;
    p.x += (d * rx - b * ry) / jacobian;
    p.y += (-c * rx + a * ry) / jacobian;
  }
  return p;
}

}  // namespace

Illumination illuminate(const ObjectSpec& o, const Light& l) {
  return illuminate(o, l, std::vector<double>(size_t(o.nx) * o.ny, o.thickness));
}

Illumination illuminate(const ObjectSpec& o, const Light& l, const std::vector<double>& front_z) {
  CAUSTICA_CHECK(front_z.size() == size_t(o.nx) * o.ny, "one front height per cell");
  Illumination il;
  il.surface = o.surface;
  il.ior = o.ior;
  il.cells.resize(size_t(o.nx) * o.ny);
  double total = 0;
  for (int j = 0; j < o.ny; ++j)
    for (int i = 0; i < o.nx; ++i) {
      CellLight& c = il.cells[size_t(j) * o.nx + i];
      const Vec2 centre{-0.5 * o.width + (i + 0.5) * o.cellWidth(),
                        -0.5 * o.height + (j + 0.5) * o.cellHeight()};
      if (l.kind == Light::Kind::Directional) {
        c.d_air = flatFacetOut(o.surface, l.direction);
        c.d_in = lightAtFront(o.surface, l.direction, o.ior);
        c.share = 1;
      } else {
        CAUSTICA_CHECK(o.surface == Surface::Refract, "a mirror is lit by directional light");
        double jac = 1;
        const Vec2 p = backFacePoint(l, o.ior, front_z[size_t(j) * o.nx + i], centre, jac);
        c.d_air = l.incidentAt(p.x, p.y);
        // The back face's irradiance (optics/light.h: (h / r)^4 for the emitting disc),
        // gathered from the area that maps onto the cell (1 / the map's Jacobian).
        const double r = length(Vec3{p.x, p.y, 0} - l.position);
        const double k = -l.position.z / r;
        c.share = k * k * k * k / std::abs(jac);
        c.d_in = directionInGlass(c.d_air, o.ior);
      }
      c.share *= o.insideFraction(i, j);  // light enters only inside the outline
      total += c.share;
    }
  if (!(total > 0)) throw InputError("object.outline: no cell lies inside the outline");
  for (CellLight& c : il.cells) c.share /= total;
  if (l.kind == Light::Kind::Point) {
    il.source_distance = -l.position.z + o.thickness / o.ior;
    il.angular_diameter = l.diameter / il.source_distance;
  } else {
    il.angular_diameter = l.angularDiameter();
  }
  return il;
}

}  // namespace caustica
