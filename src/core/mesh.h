// The plain triangle mesh at every boundary between pipeline stages (mm).
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <vector>

#include "core/vec.h"

namespace caustica {

/// What a triangle of a caustic solid is: part of the front (a facet, or a notch's floor), an
/// interior wall between facets, an outer side wall, or the flat back face.
enum class Face : uint8_t { Front, Wall, Side, Back };

struct TriMesh {
  std::vector<Vec3> vertices;                      ///< mm
  std::vector<std::array<uint32_t, 3>> triangles;  ///< counter-clockwise seen from outside
  /// Per triangle, when the builder knows it (buildSolid); empty for a mesh read from a file.
  std::vector<Face> faces;
};

struct Box3 {
  Vec3 lo{1e300, 1e300, 1e300};
  Vec3 hi{-1e300, -1e300, -1e300};
  void extend(const Vec3& p) {
    lo = {std::min(lo.x, p.x), std::min(lo.y, p.y), std::min(lo.z, p.z)};
    hi = {std::max(hi.x, p.x), std::max(hi.y, p.y), std::max(hi.z, p.z)};
  }
  bool empty() const { return lo.x > hi.x; }
  /// Largest absolute coordinate: the scale that floating-point tolerances are taken from.
  double magnitude() const;
};

Box3 boundingBox(const TriMesh& mesh);

/// Per triangle: `mesh.faces` when set; otherwise read from the shape: upward triangles (and
/// degenerate ones) are Front, downward ones Back, vertical ones Side on the bounding box's
/// sides and Wall inside it.
std::vector<Face> faceKinds(const TriMesh& mesh);

/// Signed volume (mm^3) by the divergence theorem; positive for a closed, outward mesh.
double signedVolume(const TriMesh& mesh);

/// Total surface area (mm^2).
double surfaceArea(const TriMesh& mesh);

/// Reverses every triangle's winding.
void flipOrientation(TriMesh& mesh);

/// Merges vertices with bit-identical coordinates (the welding a triangle soup from STL needs).
/// Triangles keep their order; unused vertices are dropped.
void weldExact(TriMesh& mesh);

/// Rounds every coordinate to the nearest float32, the precision an STL file stores.
void roundToFloat(TriMesh& mesh);

/// Removes the triangles two of whose corners are one vertex (after weldExact: corners that
/// rounding made one point), keeping the others' order and `faces` in step; returns how many.
/// Such a triangle has no area, and its two edges between the same vertices, one each way,
/// add nothing to a closed mesh but an edge shared by more than two triangles.
size_t dropCollapsedTriangles(TriMesh& mesh);

}  // namespace caustica
