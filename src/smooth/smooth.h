// A smooth front surface from the facets for polished parts: the Catmull-Clark limit surface
// (OpenSubdiv) of a control mesh that lies on every facet over the middle of its cell and
// blends into the neighbours only within `blend` of each cell edge, so the facets' centres stay
// exactly planar and the walls become short ramps. OpenSubdiv types stay in smooth.cpp.
#pragma once

#include <vector>

#include "core/mesh.h"
#include "geometry/facets.h"

namespace caustica {

struct SmoothOptions {
  /// 1: the widest blend (kMaxBlend of a cell side at every edge); towards 0 the blends narrow
  /// in proportion and the surface approaches the facets.
  double amount = 0.5;
  /// Uniform refinement levels before taking limit positions (0: the limit points of the
  /// control vertices, which already resolve the blends: kLinesPerCell a cell side).
  int level = 0;
};

/// The widest blend, a fraction of the cell side at each cell edge (amount 1).
constexpr double kMaxBlend = 0.3;

/// How far into its cell, as a fraction of the side, the surface leaves a facet at `amount`:
/// the facet is exact over the middle [blend, 1 - blend] of its cell, in both directions.
double blendWidth(double amount);

/// The closed solid under the smooth front: a heightfield (one continuous top surface, so no
/// walls at all), side walls down to z = 0 and the flat back. Valid by construction; the caller
/// checks it with CGAL like any other stage.
TriMesh smoothSolid(const FacetField& facets, const SmoothOptions& opts);

/// Largest slope angle of the smooth front, degrees (from the same surface).
double smoothMaxSlopeDeg(const TriMesh& solid);

}  // namespace caustica
