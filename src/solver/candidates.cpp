#include "solver/candidates.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

#include "core/error.h"
#include "optics/optics.h"
#include "scene/illumination.h"

namespace caustica {

double requiredTiltDeg(Surface s, const Vec3& d_in, const Vec3& d_out, double ior,
                       double* transmission) {
  const Vec3 n = facetNormal(s, d_in, d_out, ior);  // facing the receivers
  if (s == Surface::Mirror) {
    if (!(n.z > 0) || dot(d_in, n) >= 0 || dot(d_out, n) <= 0) return -1;
    if (transmission) *transmission = 1.0;
    return std::acos(std::clamp(n.z, -1.0, 1.0)) * 180.0 / M_PI;
  }
  if (!(n.z > 0) || dot(d_in, n) <= 0 || dot(d_out, n) <= 0) return -1;
  // Check the refraction really produces d_out (it does unless the exit is past critical).
  auto t = refract(d_in, -n, ior, 1.0);
  if (!t) return -1;
  if (transmission) *transmission = 1.0 - fresnelReflectance(d_in, -n, ior, 1.0);
  return std::acos(std::clamp(n.z, -1.0, 1.0)) * 180.0 / M_PI;
}

double feasibleDeflectionRadius(Surface s, const Vec3& d_in, const Vec3& d_air, double ior,
                                double max_tilt_deg) {
  const double tx = d_air.x / d_air.z, ty = d_air.y / d_air.z;
  auto ok = [&](double r, double a) {
    const Vec3 d = normalize(Vec3{tx + r * std::cos(a), ty + r * std::sin(a), 1.0});
    const double tilt = requiredTiltDeg(s, d_in, d, ior, nullptr);
    return tilt >= 0 && tilt <= max_tilt_deg;
  };
  double radius = 1e300;
  for (int i = 0; i < 64; ++i) {
    const double a = 2 * M_PI * i / 64;
    double lo = 0, hi = 4;
    for (int it = 0; it < 50; ++it) {
      const double mid = 0.5 * (lo + hi);
      (ok(mid, a) ? lo : hi) = mid;
    }
    radius = std::min(radius, lo);
  }
  return 0.995 * radius;
}

std::vector<double> reachableFraction(const Scene& scene, const std::vector<Receiver>& receivers) {
  const ObjectSpec& o = scene.object;
  std::vector<double> out;
  for (size_t k = 0; k < receivers.size(); ++k) {
    const Receiver& r = receivers[k];
    const Illumination il = illuminate(o, scene.lightOf(k));
    const double dist = r.z - scene.referenceZ();
    // Straight through, the cells' centres land within this rectangle (the corner cells' landing
    // points bound it: the central rays diverge from one point or are parallel); anything
    // within dist * R of it can be reached, R the smallest feasible radius at the corners.
    double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300, radius = 1e300;
    for (int a : {0, 1})
      for (int b : {0, 1}) {
        const int i = a * (o.nx - 1), j = b * (o.ny - 1);
        const CellLight& c = il.cells[size_t(j) * o.nx + i];
        const double x = -0.5 * o.width + (i + 0.5) * o.cellWidth() + dist * c.d_air.x / c.d_air.z;
        const double y =
            -0.5 * o.height + (j + 0.5) * o.cellHeight() + dist * c.d_air.y / c.d_air.z;
        x0 = std::min(x0, x), x1 = std::max(x1, x), y0 = std::min(y0, y), y1 = std::max(y1, y);
        radius = std::min(
            radius, feasibleDeflectionRadius(o.surface, c.d_in, c.d_air, o.ior, o.max_tilt_deg));
      }
    const double reach = dist * radius;
    size_t ok = 0;
    for (int row = 0; row < r.res_y; ++row)
      for (int col = 0; col < r.res_x; ++col) {
        double x, y;
        r.toWorld(col + 0.5, row + 0.5, x, y);
        const double dx = std::max({x0 - x, 0.0, x - x1}), dy = std::max({y0 - y, 0.0, y - y1});
        ok += std::hypot(dx, dy) <= reach;
      }
    out.push_back(double(ok) / (double(r.res_x) * r.res_y));
  }
  return out;
}

DirectionGrid buildCandidates(const Scene& scene, const std::vector<Receiver>& receivers,
                              size_t max_candidates) {
  const ObjectSpec& o = scene.object;
  DirectionGrid g;
  g.d_in = lightAtFront(o.surface, scene.designLight().incidentAt(0, 0), o.ior);
  double step = 1e300;
  double ulo = 1e300, uhi = -1e300, vlo = 1e300, vhi = -1e300;
  for (const Receiver& r : receivers) {
    const double dist = r.z - scene.referenceZ();
    step = std::min(step, std::min(r.pixelWidth(), r.pixelHeight()) / dist);
    ulo = std::min(ulo, (r.cx - 0.5 * r.w - 0.5 * o.width) / dist);
    uhi = std::max(uhi, (r.cx + 0.5 * r.w + 0.5 * o.width) / dist);
    vlo = std::min(vlo, (r.cy - 0.5 * r.h - 0.5 * o.height) / dist);
    vhi = std::max(vhi, (r.cy + 0.5 * r.h + 0.5 * o.height) / dist);
  }
  // Never wider than the steepest deflection any facet allows.
  const double tilt = o.max_tilt_deg * M_PI / 180.0;
  const double sin_out = std::min(1.0, o.ior * std::sin(tilt));
  const double bend = o.surface == Surface::Mirror ? 2 * tilt : std::asin(sin_out) - tilt;
  const double max_angle = std::asin(std::hypot(g.d_in.x, g.d_in.y)) + bend;
  const double reach = std::tan(std::min(max_angle, 89.0 * M_PI / 180.0));
  ulo = std::max(ulo, -reach);
  uhi = std::min(uhi, reach);
  vlo = std::max(vlo, -reach);
  vhi = std::min(vhi, reach);
  g.step = 0.9 * step;  // strictly less than a pixel apart on the farthest receiver
  if (!(uhi > ulo) || !(vhi > vlo)) {
    g.nu = g.nv = 0;
    return g;
  }
  g.u0 = std::floor(ulo / g.step) * g.step;
  g.v0 = std::floor(vlo / g.step) * g.step;
  const double nu = std::ceil((uhi - g.u0) / g.step) + 1, nv = std::ceil((vhi - g.v0) / g.step) + 1;
  if (nu * nv > double(max_candidates))
    throw InputError(
        scene.path + ": patterns: the receivers' pixels are so fine for their distance that " +
        std::to_string(size_t(nu * nv)) + " candidate directions would be needed (at most " +
        std::to_string(max_candidates) + "); use a coarser pattern resolution");
  g.nu = int(nu);
  g.nv = int(nv);
  g.feasible.assign(size_t(g.nu) * g.nv, 0);
  g.transmission.assign(size_t(g.nu) * g.nv, 0.f);
  tbb::parallel_for(0, g.nv, [&](int j) {
    for (int i = 0; i < g.nu; ++i) {
      double t = 0;
      const double tilt_deg = requiredTiltDeg(o.surface, g.d_in, g.direction(i, j), o.ior, &t);
      if (tilt_deg >= 0 && tilt_deg <= o.max_tilt_deg) {
        g.feasible[g.index(i, j)] = 1;
        g.transmission[g.index(i, j)] = float(t);
      }
    }
  });
  return g;
}

}  // namespace caustica
