// Geometric optics at one interface: vector Snell's law, unpolarised Fresnel, and the facet
// normal that turns one direction into another.
#pragma once

#include <cmath>
#include <optional>

#include "core/vec.h"

namespace caustica {

/// Refracts unit direction `d` at a surface with unit normal `n` facing the incoming side
/// (dot(d, n) < 0), from index `n1` into index `n2`. Empty on total internal reflection.
inline std::optional<Vec3> refract(const Vec3& d, const Vec3& n, double n1, double n2) {
  const double eta = n1 / n2;
  const double cosi = -dot(d, n);
  const double k = 1.0 - eta * eta * (1.0 - cosi * cosi);
  if (k < 0.0) return std::nullopt;
  return d * eta + n * (eta * cosi - std::sqrt(k));
}

/// Mirror reflection of `d` at normal `n` (either orientation).
inline Vec3 reflect(const Vec3& d, const Vec3& n) { return d - n * (2.0 * dot(d, n)); }

/// Unpolarised Fresnel reflectance for incidence cosine `cosi` and transmission cosine `cost`
/// (both positive), from `n1` into `n2`: the mean of the s and p reflectances.
inline double fresnelReflectance(double cosi, double cost, double n1, double n2) {
  const double rs = (n1 * cosi - n2 * cost) / (n1 * cosi + n2 * cost);
  const double rp = (n2 * cosi - n1 * cost) / (n2 * cosi + n1 * cost);
  return 0.5 * (rs * rs + rp * rp);
}

/// Reflectance for direction `d` hitting normal `n` (facing the incoming side); 1 under total
/// internal reflection.
inline double fresnelReflectance(const Vec3& d, const Vec3& n, double n1, double n2) {
  const double cosi = -dot(d, n);
  const double eta = n1 / n2;
  const double k = 1.0 - eta * eta * (1.0 - cosi * cosi);
  if (k < 0.0) return 1.0;
  return fresnelReflectance(cosi, std::sqrt(k), n1, n2);
}

/// The unit normal (pointing into the `n2` side) of the interface that refracts unit `d_in`
/// (travelling in index `n1`) into unit `d_out` (in index `n2`): n1 d_in - n2 d_out, for n1 > n2.
inline Vec3 facetNormalFor(const Vec3& d_in, const Vec3& d_out, double n1, double n2) {
  return normalize(d_in * n1 - d_out * n2);
}

/// The light's direction inside the glass after the flat back face (normal -z).
inline Vec3 directionInGlass(const Vec3& light_dir, double ior) {
  auto t = refract(light_dir, Vec3{0, 0, -1}, 1.0, ior);
  return normalize(*t);  // never empty: air to glass cannot reflect totally
}

/// Transmitted fraction through a slab at normal incidence counting every internal reflection:
/// (1 - R) / (1 + R) with R the single-interface reflectance.
inline double slabTransmission(double ior) {
  const double r = (ior - 1) * (ior - 1) / ((ior + 1) * (ior + 1));
  return (1 - r) / (1 + r);
}

}  // namespace caustica
