// Closes the faceted front into one solid: vertical walls between neighbouring facets, side
// walls, and the flat back face at z = 0. The result is watertight and 2-manifold by
// construction (checked again by CGAL in validate.h before anything is written).
#pragma once

#include <cmath>

#include "core/mesh.h"
#include "geometry/facets.h"
#include "geometry/retriangulate.h"
#include "geometry/validate.h"

namespace caustica {

struct SolidOptions {
  /// Saddle corners (two diagonal facets above the other two) would make the solid touch itself
  /// along a vertical segment; the lower of the two high facets gets a small triangular notch of
  /// this size (fraction of the smaller cell side) that lowers its corner.
  double notch_fraction = 0.05;
  /// Facet heights closer than this (fraction of the smaller cell side) at one point of a
  /// cell's side are one height, their mean: a wall thinner than that would be a sliver (a wall
  /// that tapers from height h to nothing over a cell side s has an angle of h / s that no
  /// triangulation avoids, so the smallest angle of the solid is about this fraction, in rad).
  /// The corner moved tilts half its facet by up to about this fraction (rad), which moves its
  /// beam: the design picks it per scene (at most this default; mergeFractionFor, below).
  /// On the default design at 64², 5e-4 raises the smallest angle from 0.0059 to 0.028 deg and
  /// moves the star's converged rel_l2 by 0.0008 (0.0015 when merging to the lowest height);
  /// at 256² it would move the beams by a third of a pixel.
  double merge_fraction = 5e-4;
};

struct SolidStats {
  size_t walls_triangles = 0;
  double wall_area = 0;  ///< mm^2, interior walls between facets
  double side_area = 0;  ///< mm^2, outer side walls
  double max_step = 0;   ///< mm, largest height difference across a facet edge
  double mean_step = 0;  ///< mm, mean over interior edge end points
  size_t crossings = 0;  ///< facet edges that cross inside a wall
  size_t notches = 0;    ///< saddle corners resolved by a notch
  /// mm: facet heights within this at a grid point were merged (the thinnest wall left, so the
  /// smallest angle any triangulation of the solid can have is about merge_mm / cell side).
  double merge_mm = 0;
  /// outlinedSolid: the builder's triangles (before) and the planar regions re-cut (after).
  RetriangulationStats triangulation;
  /// outlinedSolid and finishedSolid: the planar regions of the solid returned (as
  /// planarRegions finds them; the STEP file's faces and the report's layers use them).
  std::vector<PlanarRegion> regions;
  /// outlinedSolid's seconds: building the walls (and the outline's cut), rounding and welding,
  /// and the re-cut of the planar regions (CGAL's check: MeshCheck::seconds, summed here over
  /// every check it ran).
  double build_seconds = 0, recut_seconds = 0, check_seconds = 0;
};

/// The closed solid over `facets` cut to `obj`'s outline (as buildSolid for a rectangle),
/// rounded to float32 (what the STL stores) and welded: valid by CGAL's check, which `check`
/// receives. The outline's vertices are kept 0.002 mm off the cell grid's lines (a vertex on a
/// line, or an edge along a wall, makes CGAL's cut collapse when rounded); where the rounded
/// cut still fails
/// the check, it is cut again with the boundary 2e-5 of its size further in, up to 4 times.
/// Each planar region is then re-cut by a constrained Delaunay triangulation (no vertex moved:
/// geometry/retriangulate.h), kept when CGAL's check passes it.
/// Throws InternalError when no try gives a valid solid.
TriMesh outlinedSolid(const FacetField& facets, const ObjectSpec& obj, SolidStats* stats,
                      MeshCheck& check, const SolidOptions& opts = {});

/// The merge size for a scene's receivers: heights merged within it tilt a facet so little
/// that its beam moves by at most `pixels` (0.075) of the finest pattern pixel on the farthest
/// receiver, and never more than the default fraction. `pixel_mm` and `distance_mm`: the
/// finest pattern pixel and the farthest receiver's distance from the front; `deflection`: the
/// beam's turn per facet tilt (rad / rad), ior - 1 for refraction, 2 for a mirror. The design
/// asks for less where its model is exact enough to show it (mergePixelsFor,
/// pipeline/outputs.h; docs/fabrication.md, "Planar regions").
double mergeFractionFor(double pixel_mm, double distance_mm, double deflection,
                        double pixels = 0.075);

/// The narrowest column or row buildSolid takes in a facet field whose largest coordinate (its
/// width, height or highest corner) is `scale`: 16 float32 steps at that size must fit in a
/// quarter of a cell, or rounding to float32 could merge what the builder keeps apart.
inline double narrowestCellSide(double scale) { return std::ldexp(scale, -12); }

/// Builds the closed solid over `facets` (every facet corner must lie above z = 0).
TriMesh buildSolid(const FacetField& facets, const SolidOptions& opts = {},
                   SolidStats* stats = nullptr);

/// A solid from buildSolid finished as outlinedSolid finishes one: rounded to float32, welded,
/// its planar regions re-cut where CGAL's check passes the re-cut. For a rectangular outline,
/// outlinedSolid(f, obj, ...) is finishedSolid(buildSolid(f), ...). Throws InternalError when
/// neither the re-cut nor the builder's own triangles pass.
TriMesh finishedSolid(TriMesh built, SolidStats* stats, MeshCheck& check);

}  // namespace caustica
