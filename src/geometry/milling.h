// What a 3-axis ball-end mill leaves of a heightfield, and those facets as a field that closes
// into a solid. The tool's centre rides on the heightfield dilated by the ball; the cut surface
// is that dilation eroded by the ball again (the heightfield's grey-scale closing by a
// hemisphere, the air above it opened): material in hollows narrower than the ball stays.
#pragma once

#include <vector>

#include "core/mesh.h"
#include "geometry/facets.h"

namespace caustica {

/// The surface a ball of radius `r` mm cuts from above into the heightfield `h` (nx x ny
/// samples, row-major, `pitch` mm apart): never below `h`, equal to it where the ball reaches.
std::vector<double> ballEndCut(const std::vector<double>& h, int nx, int ny, double pitch,
                               double r);

/// The facets' front sampled at the centres of an (nx * s) x (ny * s) grid (s samples per cell
/// side), row-major from -y, the grid's pitch in `pitch`.
std::vector<double> sampleFront(const FacetField& f, int s, double* pitch);

/// The facets as a ball-end mill of radius `r` cuts them: every cell split into sub x sub
/// sub-facets, each the plane of its parent facet where the ball reaches all of it (so that an
/// uncut facet stays exactly as designed), else the least-squares plane through the cut
/// surface sampled q x q times over it. The result closes into a solid like any facet field.
/// `changed`, when given, receives the fraction of sub-facets the ball could not reach whole.
FacetField millFacets(const FacetField& f, double r, int sub = 4, int q = 3,
                      double* changed = nullptr);

}  // namespace caustica
