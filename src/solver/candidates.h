// The discrete set of refraction directions a facet can produce within the tilt limit, as a
// regular grid over (u, v) = (d.x / d.z, d.y / d.z) of the direction leaving the facet.
#pragma once

#include <cstdint>
#include <vector>

#include "scene/receiver.h"
#include "scene/scene.h"

namespace caustica {

struct DirectionGrid {
  double u0 = 0, v0 = 0, step = 0;  ///< candidate (i, j) is (u0 + i step, v0 + j step)
  int nu = 0, nv = 0;
  Vec3 d_in;                        ///< the design light inside the glass (at the centre)
  std::vector<uint8_t> feasible;    ///< nu*nv: reachable by a facet within max_tilt_deg, no TIR
  std::vector<float> transmission;  ///< nu*nv: Fresnel transmittance at the facet

  double u(int i) const { return u0 + i * step; }
  double v(int j) const { return v0 + j * step; }
  size_t index(int i, int j) const { return size_t(j) * nu + i; }
  Vec3 direction(int i, int j) const { return normalize(Vec3{u(i), v(j), 1.0}); }
};

/// Candidates fine enough that neighbouring ones land less than one pixel apart on every
/// receiver (the farthest sets the step), over every direction that can reach a pattern from
/// some cell. Throws InputError when that would need more than `max_candidates`.
DirectionGrid buildCandidates(const Scene& scene, const std::vector<Receiver>& receivers,
                              size_t max_candidates = 64u << 20);

/// The required facet tilt (degrees) for refracting `d_in` into `d_out` at index `ior` (or
/// reflecting it, at a mirror), or a negative value when no facet can (the exit would need
/// total internal reflection, or the mirror would face away).
double requiredTiltDeg(Surface s, const Vec3& d_in, const Vec3& d_out, double ior,
                       double* transmission);

/// The largest r such that every direction t_0 + r (cos a, sin a), in (u, v) = (d_x/d_z,
/// d_y/d_z) around t_0 of `d_air` (what a flat facet lets out: the light's own direction), can
/// be produced from `d_in` (the light inside the glass): tilt within `max_tilt_deg`, no total
/// internal reflection (64 angles, bisection, 0.5% margin).
double feasibleDeflectionRadius(Surface s, const Vec3& d_in, const Vec3& d_air, double ior,
                                double max_tilt_deg);

/// Per receiver: the fraction of its rectangle's pixels that some cell can throw light onto
/// within the tilt limit (the straight-through landing area widened by the feasible radius).
std::vector<double> reachableFraction(const Scene& scene, const std::vector<Receiver>& receivers);

}  // namespace caustica
