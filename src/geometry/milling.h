// What a 3-axis ball-end mill leaves of a heightfield, and those facets as a field that closes
// into a solid. The tool's centre rides on the heightfield dilated by the ball; the cut surface
// is that dilation eroded by the ball again (the heightfield's grey-scale closing by a
// hemisphere, the air above it opened): material in hollows narrower than the ball stays.
#pragma once

#include <vector>

#include "core/mesh.h"
#include "geometry/facets.h"

namespace caustica {

/// Where a cut can differ from the surface: within `samples_x` (along x) or `samples_y` (along
/// y) of the edges of cells of `cell_samples` samples a side (the concave edges of a facet
/// field all lie on its cell grid); cell_samples 0: everywhere.
struct CutBand {
  int cell_samples = 0;
  int samples_x = 0, samples_y = 0;
};

/// The surface a ball of radius `r` mm cuts from above into the heightfield `h` (nx x ny
/// samples, row-major, `pitch` mm apart along x and `pitch_y` along y, `pitch` when 0): never
/// below `h`, equal to it where the ball reaches; outside `band`, taken to be `h`.
std::vector<double> ballEndCut(const std::vector<double>& h, int nx, int ny, double pitch, double r,
                               const CutBand& band = {}, double pitch_y = 0);

/// The facets' front sampled at the centres of an (nx * s) x (ny * s) grid (s samples per cell
/// side), row-major from -y, the grid's pitches along x and y in `pitch_x` and `pitch_y`.
std::vector<double> sampleFront(const FacetField& f, int s, double* pitch_x,
                                double* pitch_y = nullptr);

/// The facets as a ball-end mill of radius `r` cuts them: every cell split into sub x sub
/// sub-facets, each the plane of its parent facet where the ball reaches all of it (so that an
/// uncut facet stays exactly as designed), else the least-squares plane through the cut
/// surface sampled q x q times over it. The result closes into a solid like any facet field.
/// `changed`, when given, receives the fraction of the front under sub-facets the ball could
/// not reach whole. `graded`: far fewer sub-facets, a graded field (FacetField::x_edges). A ball
/// cuts only near the cells' edges (the concave edges of a facet field all lie on its grid), so
/// the sub-facets are that fine only within the farthest any cut sample lies from its cell's
/// nearest edge, over the whole front; beyond, each cell's middle is split into pieces four
/// sub-facets wide. Sub-facets fine both ways are the uniform ones; a piece of the middle the
/// ball reaches whole is its facet's plane, as the uniform ones under it are; a strip along an
/// edge (fine across, a piece long) fits its cut samples with one plane.
FacetField millFacets(const FacetField& f, double r, int sub = 4, int q = 3,
                      double* changed = nullptr, bool graded = false);

}  // namespace caustica
