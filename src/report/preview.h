// A picture of the part for the people who receive it: the mesh rendered with Embree (one
// primary ray per pixel through an orthographic camera above and to the side), flat-shaded per
// triangle so that every facet shows as its own plane.
#pragma once

#include <string>

#include "core/mesh.h"

namespace caustica {

class Tracer;

struct PreviewOptions {
  int width = 960, height = 640;  ///< pixels
  double elevation_deg = 38;      ///< camera above the back face's plane
  double azimuth_deg = -58;       ///< camera around +z, from +x
  /// A key light grazing the front from the upper left, a fill from the camera: the facets' tilts
  /// show as shades of the part's colour.
  float colour[3] = {0.62f, 0.74f, 0.86f};
  const Tracer* tracer = nullptr;  ///< Embree's BVH of this very mesh, when the caller has one
};

/// Renders `mesh` (closed, outward) and writes it as an 8-bit RGB PNG to `path` (atomically).
/// Returns the fraction of pixels that show the part (0 for an empty mesh).
double writePreview(const std::string& path, const TriMesh& mesh, const PreviewOptions& opts = {});

}  // namespace caustica
