// What two patterns thrown by the same cells demand of each other.
//
// Every ray that leaves the front at exit point e with lateral slope t (d.x / d.z, d.y / d.z)
// lands at e + D t on a receiver D past the reference plane. Two receivers at D_near < D_far
// lit by the same light see the same rays, so each landing on the near one is fixed by the
// exit point and the landing on the far one:
//
//     p_near = (1 - lambda) e + lambda p_far,      lambda = D_near / D_far.
//
// Whatever the facets, the light's spread obeys it. With r_c(Y) = sqrt(E |Y - c|^2) for any
// centre c, Minkowski's inequality bounds the near pattern's spread by the object's and the far
// pattern's:
//
//     |(1 - lambda) r_c(e) - lambda r_c(p_far)|  <=  r_c(p_near)  <=  (1 - lambda) r_c(e) + lambda
//     r_c(p_far),
//
// and the means are tied exactly: m_near = (1 - lambda) m_e + lambda m_far. A pair of targets
// outside these limits cannot both be thrown: the solver trades one against the other (a ring
// whose spread the outline cannot reach comes out shrunk, its hole filled). This is the check
// a user needs before choosing an outline, an object size or a pair of screen distances.
#pragma once

#include <string>
#include <vector>

#include "image/targets.h"
#include "scene/illumination.h"
#include "scene/scene.h"

namespace caustica {

struct PatternPair {
  size_t near = 0, far = 0;  ///< pattern indices, the near receiver closer to the object
  double lambda = 0;         ///< D_near / D_far
  /// mm: radii of gyration sqrt(E |. - c|^2) about c, the near target's centroid
  double object_mm = 0;  ///< the exit points (the lit aperture, weighted by the light's share)
  double near_mm = 0;    ///< the near target
  double far_mm = 0;     ///< the far target
  double near_min_mm = 0, near_max_mm = 0;  ///< the near pattern's spread the pair allows
  /// mm: how far the near target's centroid lies from where the exit points and the far
  /// target put it ((1 - lambda) m_e + lambda m_far); 0 when they agree
  double centroid_offset_mm = 0;

  /// The fraction by which the near target's spread lies outside what the pair allows (0: it
  /// lies within): the least relative change of its size the design must make.
  double shortfall() const;
  /// The object's spread that would allow the near target as it is, with the far one kept:
  /// [(r_near - lambda r_far) / (1 - lambda), (r_near + lambda r_far) / (1 - lambda)] (mm; the
  /// upper end infinite for receivers at one distance).
  double objectNeededMinMm() const;
  double objectNeededMaxMm() const;
};

/// Every pair of patterns lit by the same light at different receivers, nearer first; `lights`
/// holds each scene light's illumination (scene.lights' order), `targets` the patterns' final
/// receivers and images. Exit points are sampled 8 x 8 per cell inside the outline.
std::vector<PatternPair> patternPairs(const Scene& scene, const std::vector<Illumination>& lights,
                                      const std::vector<Target>& targets);

/// The user's sentence for a pair whose shortfall exceeds `tolerance`, empty otherwise.
std::string pairWarning(const Scene& scene, const PatternPair& p, double tolerance = 0.02);

}  // namespace caustica
