// The fast light model the solvers and optimisers use: each cell's beam lands on every
// receiver as a translated copy of the cell's footprint, weighted by the facet's Fresnel
// transmission. No walls, no multiple reflections.
#pragma once

#include <vector>

#include "geometry/facets.h"
#include "image/image.h"
#include "scene/illumination.h"
#include "scene/receiver.h"

namespace caustica {

/// Per receiver k: flux per pixel as a fraction of the light inside the glass, lit by
/// `lights[k]` (the light of its pattern): each facet refracts its cell's central ray of that
/// light (no light past the critical angle), the beam widened by the light's distance and
/// blurred by its size.
std::vector<Image> fastModel(const FacetField& facets,
                             const std::vector<const Illumination*>& lights, double ior,
                             const std::vector<Receiver>& receivers);

/// fastModel under one light for every receiver.
std::vector<Image> fastModel(const FacetField& facets, const Illumination& light, double ior,
                             const std::vector<Receiver>& receivers);

}  // namespace caustica
