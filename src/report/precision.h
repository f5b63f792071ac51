// How exactly the front must be made for the image it aims at. A facet's height error e across
// its side s tilts it by e / s, and the tilt turns its beam: on a screen D away the beam moves
// by D times the change in its direction's slope. For facets a tenth of a millimetre wide and
// screens a few hundred millimetres away, a micrometre of error moves a beam by pixels, so the
// surface accuracy a design needs is its first fabrication number. The STL's float32
// coordinates hold heights to half a float32 step; at fine grids and long throws that step
// alone moves beams by a visible fraction of a pixel (docs/fabrication.md, "Surface accuracy").
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "geometry/facets.h"
#include "image/targets.h"
#include "scene/scene.h"

namespace caustica {

struct PatternPrecision {
  std::string pattern;
  double pixel_mm = 0;  ///< the receiver's pixel (its larger side)
  /// Beam shift in pixels on this receiver per micrometre of height error across one facet's
  /// side, at the facet where it is largest (the tilt about x or y that turns the beam most).
  double px_per_um = 0;
  /// The height error across one facet that moves that facet's beam by a tenth of a pixel.
  double um_for_tenth_px = 0;
  /// The beam shift that the float32 rounding of the heights alone can make there (one float32
  /// step across a facet: its two ends rounded half a step apart, each the other way).
  double float32_px = 0;
};

/// The traced answer: every facet tilted at random (the height difference across it along x
/// and along y, each normal with standard deviation sigma), the open facets traced as the
/// facets stage was, and the worst pattern's rel_l2 increase over that stage's.
struct FormErrorRow {
  double sigma_nm = 0;
  double increase = 0;  ///< relative, worst pattern
  bool within = false;  ///< increase <= the study's tolerance
};
struct FormErrorStudy {
  double tolerance = 0.1;
  double largest_sigma_nm = 0;     ///< the largest sigma within it; 0: not even the smallest tried
  std::vector<FormErrorRow> rows;  ///< by sigma
  uint64_t seed = 0;               ///< of the tilts
  /// The largest sigma tried (tilts of about 0.02 rad, pipeline/form_study.cpp): where it is
  /// within, the answer is at least this.
  double cap_nm = 0;
  std::string stopped;  ///< why the study stopped before bracketing the answer, when it did
};

struct PrecisionReport {
  double facet_mm = 0;         ///< the facets' smaller side
  double highest_mm = 0;       ///< the largest |z| of the solid's vertices
  double float32_step_nm = 0;  ///< one float32 step at that height
  std::vector<PatternPrecision> patterns;
  std::optional<FormErrorStudy> study;
  std::string study_skipped;  ///< why there is no study, when there is none
};

/// The beam's sensitivity to height errors over every cell of `facets`, each pattern lit by
/// its own light, onto its receiver (`targets`, as designed); `highest_mm` the solid's largest
/// |z| (for its float32 step).
PrecisionReport precisionOf(const FacetField& facets, const Scene& scene,
                            const std::vector<Target>& targets, double highest_mm);

/// One float32 step (the spacing of float32 values) at magnitude `v`, in the same unit.
double float32Step(double v);

}  // namespace caustica
