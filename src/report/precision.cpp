#include "report/precision.h"

#include <algorithm>
#include <cmath>

#include "scene/illumination.h"

namespace caustica {

double float32Step(double v) {
  const float f = float(std::abs(v));
  return double(std::nextafter(f, INFINITY)) - double(f);
}

namespace {

/// Pixels the beam of cell c moves on `r` per unit change of the facet's slope along x (axis
/// 0) or y (axis 1); 0 where its light does not leave the facet or heads away from `r`.
double shiftPerSlope(const FacetField& f, const Illumination& il, const Receiver& r, size_t c,
                     int axis) {
  constexpr double kStep = 1e-6;  // a slope step: central differences, smooth in the slope
  auto landing = [&](double da, double db, double& x, double& y) {
    const Vec3 n = normalize(Vec3{-(f.a[c] + da), -(f.b[c] + db), 1.0});
    const std::optional<Vec3> e = il.leave(c, n);
    const double D = r.z - f.z0[c];
    if (!e || !(e->z * D > 0)) return false;
    x = D * e->x / e->z;
    y = D * e->y / e->z;
    return true;
  };
  double xp, yp, xm, ym;
  const double da = axis == 0 ? kStep : 0, db = axis == 0 ? 0 : kStep;
  if (!landing(da, db, xp, yp) || !landing(-da, -db, xm, ym)) return 0;
  return std::hypot((xp - xm) / r.pixelWidth(), (yp - ym) / r.pixelHeight()) / (2 * kStep);
}

}  // namespace

PrecisionReport precisionOf(const FacetField& f, const Scene& scene,
                            const std::vector<Target>& targets, double highest_mm) {
  PrecisionReport rep;
  rep.facet_mm = std::min(f.dx(), f.dy());
  rep.highest_mm = highest_mm;
  const double step_mm = float32Step(highest_mm);
  rep.float32_step_nm = 1e6 * step_mm;
  std::vector<Illumination> lights;
  for (const Light& l : scene.lights) lights.push_back(illuminate(scene.object, l, f.z0));
  for (size_t k = 0; k < targets.size() && k < scene.patterns.size(); ++k) {
    const Receiver& r = targets[k].receiver;
    const Illumination& il = lights[size_t(scene.patterns[k].light)];
    // A height error e across a facet's side s changes its slope along that side by e / s.
    double per_mm = 0;  // pixels per mm of height error across one facet, the worst cell
    for (size_t c = 0; c < f.cells(); ++c)
      per_mm = std::max(
          {per_mm, shiftPerSlope(f, il, r, c, 0) / f.dx(), shiftPerSlope(f, il, r, c, 1) / f.dy()});
    PatternPrecision p;
    p.pattern = r.name;
    p.pixel_mm = std::max(r.pixelWidth(), r.pixelHeight());
    p.px_per_um = 1e-3 * per_mm;
    p.um_for_tenth_px = per_mm > 0 ? 0.1 / p.px_per_um : INFINITY;
    p.float32_px = step_mm * per_mm;
    rep.patterns.push_back(p);
  }
  return rep;
}

}  // namespace caustica
