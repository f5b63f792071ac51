// The light, as the scene states it and as the tracer and the solvers use it:
//  - directional: a parallel beam, or, with an angular diameter, a source of uniform radiance
//    over a cone of directions (the sun's disc is 0.53 degrees wide);
//  - point: a lamp at a finite distance behind the flat back face; with a diameter, a flat
//    emitting disc of uniform radiance facing the object (an LED's die and lens).
// The tracer launches every ray through sampleAt, the solvers see the central ray (incidentAt)
// and the source's size (scene/illumination.h), and each solver states which kinds it designs
// for (docs/architecture.md).
#pragma once

#include <algorithm>
#include <cmath>
#include <string>

#include "core/vec.h"

namespace caustica {

/// Shirley and Chiu's concentric map of the unit square onto the unit disc: area-preserving,
/// so stratified square samples stay stratified on the disc.
inline Vec2 concentricDisc(double u, double v) {
  const double a = 2 * u - 1, b = 2 * v - 1;
  if (a == 0 && b == 0) return {0, 0};
  double r, phi;
  if (std::abs(a) > std::abs(b)) {
    r = a;
    phi = M_PI / 4 * (b / a);
  } else {
    r = b;
    phi = M_PI / 2 - M_PI / 4 * (a / b);
  }
  return {r * std::cos(phi), r * std::sin(phi)};
}

/// Two unit vectors completing unit `w` to an orthonormal frame (Duff et al.'s branchless one).
inline void orthonormalFrame(const Vec3& w, Vec3& e1, Vec3& e2) {
  const double sign = std::copysign(1.0, w.z);
  const double a = -1.0 / (sign + w.z), b = w.x * w.y * a;
  e1 = {1 + sign * w.x * w.x * a, sign * b, -sign * w.x};
  e2 = {b, sign + w.y * w.y * a, -w.y};
}

struct Light {
  enum class Kind { Directional, Point };
  Kind kind = Kind::Directional;
  std::string name;         ///< its name in the scene's "lights" list (empty: the one light)
  Vec3 direction{0, 0, 1};  ///< directional: unit, travelling towards +z (the cone's axis)
  double angular_diameter_deg = 0;  ///< directional: the source's apparent size (0 = parallel)
  Vec3 position{0, 0, -300};        ///< point: mm, z < 0 (behind the back face z = 0)
  double diameter = 0;              ///< point: the emitting disc's diameter, mm (0 = a point)

  /// A ray of the light arriving at (x, y) on the back face: its unit direction (in air,
  /// towards +z) and its flux relative to the central ray's at the aperture's centre.
  struct Ray {
    Vec3 direction;
    double weight = 1;
  };

  /// The source has a size: its rays at one point come from a spread of directions.
  bool extended() const {
    return kind == Kind::Directional ? angular_diameter_deg > 0 : diameter > 0;
  }

  /// The central ray's direction at (x, y, 0): from the centre of the source.
  Vec3 incidentAt(double x, double y) const {
    if (kind == Kind::Directional) return direction;
    return normalize(Vec3{x, y, 0} - position);
  }

  /// The ray reaching (x, y, 0) from the point of the source that (u, v) in [0, 1)^2 picks:
  /// stratified (u, v) give stratified source samples, and the weights make the mean over
  /// (u, v) the irradiance of the back face (uniform radiance over the source).
  Ray sampleAt(double x, double y, double u, double v) const {
    if (kind == Kind::Directional) {
      if (angular_diameter_deg <= 0) return {direction, 1.0};
      // Uniform in solid angle over the cap of half-angle a: the disc's radius rho maps to
      // cos(theta) = 1 - rho^2 (1 - cos a), which preserves area.
      const Vec2 p = concentricDisc(u, v);
      const double rho2 = p.x * p.x + p.y * p.y;
      const double cos_a = std::cos(0.5 * angular_diameter_deg * M_PI / 180);
      const double cos_t = 1 - rho2 * (1 - cos_a);
      const double sin_t = std::sqrt(std::max(0.0, 1 - cos_t * cos_t));
      const double rho = std::sqrt(rho2);
      Vec3 e1, e2;
      orthonormalFrame(direction, e1, e2);
      Vec3 d = direction * cos_t;
      if (rho > 0) d = d + (e1 * (p.x / rho) + e2 * (p.y / rho)) * sin_t;
      return {normalize(d), d.z / (length(d) * direction.z)};  // projected onto the back face
    }
    // A Lambertian disc facing +z: dE = L cos(emit) cos(arrive) / r^2 dA with both cosines
    // h / r, so the flux goes as (h / r)^4 relative to the axis at the light's depth h.
    const Vec2 p = concentricDisc(u, v);
    const Vec3 e = position + Vec3{p.x, p.y, 0} * (0.5 * diameter);
    const Vec3 to = Vec3{x, y, 0} - e;
    const double r = length(to), h = -position.z;
    const double c = h / r;
    return {to / r, c * c * c * c};
  }

  /// The source's angular diameter seen from the back face's centre, radians.
  double angularDiameter() const {
    if (kind == Kind::Directional) return angular_diameter_deg * M_PI / 180;
    return 2 * std::atan(0.5 * diameter / -position.z);
  }

  /// The scene file's name of the kind.
  std::string typeName() const { return kind == Kind::Directional ? "directional" : "point"; }
};

}  // namespace caustica
