// The form-error study: how far a made surface may depart from the designed one before the
// image loses more than the tolerance. Every facet is tilted at random (the height difference
// across it along x and along y normal with standard deviation sigma, seeded), the open
// facets traced as the facets stage was (its rays, its shadows), and sigma doubled or halved
// from the height error that moves the most sensitive beam by a tenth of a pixel
// (report/precision.h) until the largest within the tolerance is bracketed.
#pragma once

#include <optional>
#include <ostream>

#include "pipeline/record.h"

namespace caustica {

/// The study against the design's facets stage; `sigma0_nm` the first sigma tried. At most
/// kFormStudyTraces traces. Empty where r.stages holds no facets stage or sigma0 is not a
/// positive number.
std::optional<FormErrorStudy> runFormErrorStudy(const DesignRecord& r, double sigma0_nm,
                                                std::ostream& log);

/// The traces a study may take: from sigma0, up by doublings while within the tolerance or
/// down by halvings while not.
constexpr int kFormStudyTraces = 6;

/// `f` with every facet tilted at random: the height across it along x and along y changed by
/// sigma_mm times a standard normal draw (stream `seed`, two draws a cell in cell order).
FacetField tiltedAtRandom(const FacetField& f, double sigma_mm, uint64_t seed);

}  // namespace caustica
