// What the faceted front face does to the light: it refracts (a transparent slab lit from
// behind, the light leaving through the facets) or reflects (a mirror lit from the front).
// The solvers, the facet builder and the fast model meet the front only through these
// functions; the tracer has its own exact version of both (trace/tracer.cpp, PathTracer::split).
#pragma once

#include <cmath>
#include <optional>
#include <string>

#include "optics/optics.h"

namespace caustica {

enum class Surface { Refract, Mirror };

inline std::string surfaceName(Surface s) { return s == Surface::Refract ? "refract" : "mirror"; }

/// The unit facet normal (its +z side facing the receivers) that turns `d_in` (the light
/// meeting the front: inside the glass when refracting, in air when reflecting) into `d_out`
/// (in air, towards +z).
inline Vec3 facetNormal(Surface s, const Vec3& d_in, const Vec3& d_out, double ior) {
  if (s == Surface::Mirror) return normalize(d_out - d_in);  // the bisector of the two
  return facetNormalFor(d_in, d_out, ior, 1.0);
}

/// The direction `d_in` leaves a facet of unit normal `n` (+z side up) in: refracted out of the
/// glass, or reflected; empty where no light leaves (total internal reflection).
inline std::optional<Vec3> leaving(Surface s, const Vec3& d_in, const Vec3& n, double ior) {
  if (s == Surface::Mirror) return reflect(d_in, n);
  return refract(d_in, -n, ior, 1.0);
}

/// The fraction of the flux that leaves along `leaving`: Fresnel's transmittance out of the
/// glass, or the mirror's reflectance (an ideal mirror: 1).
inline double leavingFraction(Surface s, const Vec3& d_in, const Vec3& n, double ior) {
  if (s == Surface::Mirror) return 1.0;
  return 1.0 - fresnelReflectance(d_in, -n, ior, 1.0);
}

/// The light a planar facet of slopes (a, b) (z = a x + b y + const) catches from a parallel
/// beam along `d_in`, relative to a level facet over the same cell: the facet's plan maps onto
/// the plane the beam crosses by x - (a x + b y) d_x / d_z (and y likewise), whose Jacobian is
/// 1 - (a d_x + b d_y) / d_z. A facet tilted towards aslant light catches more of it, one
/// tilted away less (a heightfield's facets and walls together catch it all); light along z
/// meets every facet alike.
inline double catchment(const Vec3& d_in, double a, double b) {
  return std::abs(1.0 - (a * d_in.x + b * d_in.y) / d_in.z);
}

/// What a flat facet (normal +z) sends out: the light itself when refracting (the slab only
/// shifts it), its mirror image when reflecting. `d` is the light in air before the object.
inline Vec3 flatFacetOut(Surface s, const Vec3& d) {
  return s == Surface::Mirror ? Vec3{d.x, d.y, -d.z} : d;
}

/// The light meeting the front face, for light `d` in air before the object: refracted by the
/// flat back face into the glass, or unchanged (a mirror is lit directly).
inline Vec3 lightAtFront(Surface s, const Vec3& d, double ior) {
  return s == Surface::Mirror ? d : directionInGlass(d, ior);
}

}  // namespace caustica
