// One light as the object's cells receive it, for the solvers and the facet builder: the
// central ray of the source through every cell's centre on the facets' reference plane, the
// share of the light each cell gets, and how far the source's distance and size spread what a
// cell throws. The tracer samples the source exactly (optics/light.h); this is the model.
#pragma once

#include <limits>
#include <vector>

#include "optics/light.h"
#include "scene/scene.h"

namespace caustica {

struct CellLight {
  Vec3 d_air;        ///< what a flat facet sends out along the central ray (in air, towards +z)
  Vec3 d_in;         ///< the central ray meeting the front: in the glass, or in air at a mirror
  double share = 0;  ///< the cell's fraction of the light the cells receive (they sum to 1)
};

struct Illumination {
  std::vector<CellLight> cells;        ///< index j * nx + i, as the object's cells
  Surface surface = Surface::Refract;  ///< what the front does to the light (the object's)
  double ior = 1.49;
  /// mm behind the reference plane from which the cells' beams seem to diverge (the light's
  /// depth plus the glass's apparent thickness, thickness / ior); infinite for parallel light.
  double source_distance = std::numeric_limits<double>::infinity();
  double angular_diameter = 0;  ///< radians: the source's size as the facets see it

  /// A cell's beam at distance D past the reference plane, relative to the cell's size.
  double spreadAt(double D) const { return 1.0 + D / source_distance; }
  /// mm: the diameter of the source's image that every cell throws at distance D, the blur of
  /// every detail there (a cell is a pinhole camera of the source).
  double blurAt(double D) const { return angular_diameter * D; }

  /// Cell c's facet normal that sends its light out along `d_out`.
  Vec3 normalFor(size_t c, const Vec3& d_out) const {
    return facetNormal(surface, cells[c].d_in, d_out, ior);
  }
  /// Where cell c's light leaves a facet of normal `n` (empty: it does not).
  std::optional<Vec3> leave(size_t c, const Vec3& n) const {
    return leaving(surface, cells[c].d_in, n, ior);
  }
  /// The fraction of cell c's light that leaves a facet of normal `n`.
  double leavingShare(size_t c, const Vec3& n) const {
    return leavingFraction(surface, cells[c].d_in, n, ior);
  }
  /// The light a facet of slopes (a, b) (z = a x + b y + const) catches over cell c, relative
  /// to a level facet's: where the light meets the front aslant, a facet tilted towards it
  /// catches more (catchment(), optics/interaction.h). 1 for light along z.
  double catchAt(size_t c, double a, double b) const { return catchment(cells[c].d_in, a, b); }
};

/// The light `l` at every cell of `o`'s grid, its centre on the reference plane z = thickness.
Illumination illuminate(const ObjectSpec& o, const Light& l);

/// The same with cell c's centre at height `front_z[c]` above the back face (the facets'
/// centres once their heights are chosen). A point light's central ray then crosses more or
/// less glass and meets the front from another direction: over the 2 to 8 mm of a 256 x 256
/// lamp design, up to 0.75 of a pixel on its receiver. Parallel light is the same at any height.
Illumination illuminate(const ObjectSpec& o, const Light& l, const std::vector<double>& front_z);

}  // namespace caustica
