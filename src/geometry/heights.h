// Facet heights. "equal" keeps every facet centre on the reference plane (the seed's choice);
// "integrated" chooses the heights by least squares so that neighbouring facets meet as closely
// as possible (smaller walls), then re-aims each facet for its new height; "sparse" chooses them
// so that the mismatch gathers into few steps (fewer walls for a ball-end mill to round).
#pragma once

#include <vector>

#include "geometry/facets.h"
#include "scene/receiver.h"

namespace caustica {

struct HeightOptions {
  int iterations = 3;          ///< integrate, re-aim, integrate again...
  double min_thickness = 1.0;  ///< mm: the lowest facet corner is kept at least this high
  double max_tilt_deg = 90.0;  ///< a re-aim that would need a steeper facet is not made
  bool sparse = false;         ///< integrateHeightsSparse instead of integrateHeights
};

/// Least-squares heights for the facets' current slopes: for every interior edge the two
/// planes' mean mismatch along the edge is driven to zero (weighted by the edge's length), the
/// mean height kept at `z_mean`, then everything raised if a corner would dip under
/// min_thickness. Solved exactly in the grid Laplacian's cosine eigenbasis (two dense
/// transforms a side, O(n^1.5) for n cells; the sparse Cholesky it replaces took 179 ms at 256²).
void integrateHeights(FacetField& facets, double z_mean, double min_thickness);

/// Heights whose mismatch gathers into few steps: for every interior edge the two planes'
/// mismatch along it, e(t) = m + s t, costs the edge's length times (m^2 + s^2 l^2 / 12)^(1/4)
/// (the root of its RMS: an L^0.5 norm, whose concave cost prefers one tall step to many small
/// ones, as a ball-end tool does: the fillet it leaves at the foot of a step of height h < r is
/// sqrt(2 r h) wide), minimised by iteratively reweighted least squares from the least-squares
/// heights (`rounds` rounds, each a weighted Laplacian solve, the smoothing of the root's kink at
/// zero halved from a tenth of a cell each round down to 1e-4 of one). The part s of the
/// mismatch no height removes (the planes' different slopes along the edge) stays in every
/// edge's cost. The mean height is kept at `z_mean`, then everything raised if a corner would
/// dip under min_thickness, as integrateHeights does. Deterministic (one thread).
void integrateHeightsSparse(FacetField& facets, double z_mean, double min_thickness,
                            int rounds = 12);

/// The cost integrateHeightsSparse minimises for the facets' current heights: the sum over
/// interior edges of length * (m^2 + s^2 l^2 / 12)^(1/4), mm^1.5. For tests and reports.
double sparseStepCost(const FacetField& facets);

/// Integrates heights and re-aims every facet so that its beam still lands where the solver
/// aimed it (`dirs`, chosen for centres at `z_ref`), best over all receivers (weighted least
/// squares); repeats `opts.iterations` times. Every re-aim refracts `light` as it meets the
/// facet centres at their new heights (illuminate with front heights). Updates `facets` and
/// `dirs`; returns that light at the final heights, the one the facets are aimed for.
Illumination integrateAndReaim(FacetField& facets, std::vector<Vec3>& dirs, const ObjectSpec& obj,
                               const Light& light, double z_ref,
                               const std::vector<Receiver>& receivers, const HeightOptions& opts);

}  // namespace caustica
