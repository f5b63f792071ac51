// The faceted front face: one plane per cell, from the refraction direction the solver chose.
#pragma once

#include <vector>

#include "core/mesh.h"
#include "scene/illumination.h"
#include "scene/scene.h"

namespace caustica {

/// Cell (i, j) covers x in [-W/2 + i dx, -W/2 + (i+1) dx], y likewise; index j * nx + i. A
/// graded field (x_edges, y_edges given) has columns and rows of their own widths instead: only
/// the solid's builder takes one (the milling study's cut surface, fine where a tool cuts).
struct FacetField {
  int nx = 0, ny = 0;
  double width = 0, height = 0;  ///< mm
  /// Per cell: the plane z = z0 + a (x - xc) + b (y - yc) through the cell centre (xc, yc).
  std::vector<double> z0, a, b;
  /// Graded fields: the columns' edges (nx + 1, ascending from -width / 2 to width / 2) and
  /// the rows' (ny + 1); empty: uniform.
  std::vector<double> x_edges, y_edges;

  /// The uniform grid's cell sides (a graded field's: its mean ones).
  double dx() const { return width / nx; }
  double dy() const { return height / ny; }
  double xEdge(int i) const {
    return x_edges.empty() ? -0.5 * width + i * dx() : x_edges[size_t(i)];
  }
  double yEdge(int j) const {
    return y_edges.empty() ? -0.5 * height + j * dy() : y_edges[size_t(j)];
  }
  double xCenter(int i) const {
    return x_edges.empty() ? -0.5 * width + (i + 0.5) * dx()
                           : 0.5 * (x_edges[size_t(i)] + x_edges[size_t(i) + 1]);
  }
  double yCenter(int j) const {
    return y_edges.empty() ? -0.5 * height + (j + 0.5) * dy()
                           : 0.5 * (y_edges[size_t(j)] + y_edges[size_t(j) + 1]);
  }
  /// Column i's width and row j's height.
  double dxAt(int i) const {
    return x_edges.empty() ? dx() : x_edges[size_t(i) + 1] - x_edges[size_t(i)];
  }
  double dyAt(int j) const {
    return y_edges.empty() ? dy() : y_edges[size_t(j) + 1] - y_edges[size_t(j)];
  }
  /// The narrowest column or row.
  double minSide() const;
  size_t cells() const { return size_t(nx) * ny; }
  double zAt(size_t c, double x, double y) const {
    const int i = int(c % nx), j = int(c / nx);
    return z0[c] + a[c] * (x - xCenter(i)) + b[c] * (y - yCenter(j));
  }
  /// Lowest and highest corner over all facets (mm).
  double minCornerZ() const;
  double maxCornerZ() const;
};

/// Facets whose normals refract each cell's light inside the glass (`light`'s d_in) into the
/// cell's `d_out` (unit, in air), centres at height `z_ref` (the seed's equal-height choice).
FacetField facetsFromDirections(const ObjectSpec& obj, const Illumination& light,
                                const std::vector<Vec3>& d_out, double z_ref);

/// The facets alone, two triangles per cell, normals up: an open sheet for tracing what the
/// solver intended.
TriMesh facetSheet(const FacetField& f);

/// Largest facet tilt from +z, degrees.
double maxTiltDeg(const FacetField& f);

}  // namespace caustica
