// The fast light model the solvers and optimisers use: each cell's beam lands on every
// receiver as a translated copy of the cell's footprint, weighted by the facet's Fresnel
// transmission. No walls, no multiple reflections.
#pragma once

#include <vector>

#include "geometry/facets.h"
#include "image/image.h"
#include "scene/receiver.h"

namespace caustica {

/// Per receiver: flux per pixel as a fraction of the light inside the glass.
/// `dirs` holds each cell's exit direction; `d_in` the light inside the glass; `ior` the glass.
std::vector<Image> fastModel(const FacetField& facets, const std::vector<Vec3>& dirs,
                             const Vec3& d_in, double ior, const std::vector<Receiver>& receivers);

}  // namespace caustica
