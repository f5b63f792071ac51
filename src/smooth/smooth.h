// A smooth front surface from the facets: the Catmull-Clark limit surface (OpenSubdiv) of a
// control mesh that follows the facets, with creases along the cell boundaries whose sharpness
// sets how much is smoothed. OpenSubdiv types stay in smooth.cpp.
#pragma once

#include <vector>

#include "core/mesh.h"
#include "geometry/facets.h"

namespace caustica {

struct SmoothOptions {
  /// 0 keeps the facets' shape as far as a continuous surface can (sharp creases on every cell
  /// boundary), 1 is the plain Catmull-Clark limit surface (no creases).
  double amount = 0.5;
  int control_per_cell = 3;  ///< control quads per cell side (the inner ones lie on the facet)
  int level = 1;             ///< uniform refinement level before taking limit positions
};

/// The crease sharpness used for `amount` at refinement `level`: (1 - amount) * level, so the
/// whole range of semi-sharp creases is used (a crease sharper than the level is fully sharp).
double creaseSharpness(double amount, int level);

/// The closed solid under the smooth front: a heightfield (one continuous top surface, so no
/// walls at all), side walls down to z = 0 and the flat back. Valid by construction; the caller
/// checks it with CGAL like any other stage.
TriMesh smoothSolid(const FacetField& facets, const SmoothOptions& opts);

/// Largest slope angle of the smooth front, degrees (from the same surface).
double smoothMaxSlopeDeg(const TriMesh& solid);

}  // namespace caustica
