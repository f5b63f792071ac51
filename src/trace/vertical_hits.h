// Hits of vertical rays without a BVH. Under a light along the z axis every path starts
// vertical, and a flat back face at normal incidence keeps it vertical inside the glass: on a
// closed solid two of its six or so segments are vertical (the launch onto the back face and
// the climb to the front). A vertical ray meets exactly the triangles whose plan holds its
// (x, y), so a grid over the plan answers it with a few 2-D point-in-triangle tests, where
// Embree traverses its tree. The tests are watertight: an edge shared by two triangles is
// evaluated the same way from both (its end points in index order), so a ray on it counts
// for both and never for neither.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "core/vec.h"

namespace caustica {

class VerticalHits {
 public:
  /// Over the triangles of `verts` (float32 values, as traced) whose plan has an area;
  /// vertical triangles, which a vertical ray cannot meet, are left out.
  VerticalHits(const std::vector<Vec3>& verts, const std::vector<std::array<uint32_t, 3>>& tris);

  struct Hit {
    uint32_t prim = UINT32_MAX;
    double t = 0;         ///< distance along the ray (its direction is a unit vector)
    double u = 0, v = 0;  ///< barycentric: p = v0 (1 - u - v) + v1 u + v2 v, as Embree's
  };

  /// The nearest triangle met by the ray from (x, y, z) going up (+z) or down (-z), at a
  /// distance t > 0; false when it meets none.
  bool nearest(double x, double y, double z, bool up, Hit& hit) const;

  size_t indexed() const { return indexed_; }

 private:
  /// What a lookup needs of one triangle, in one place: its edges' lines and its corners' z.
  struct Plan {
    std::array<std::array<double, 3>, 3> edge;  ///< edge opposite corner k: a x + b y + c
    std::array<double, 3> z;
    double zmin;
    uint32_t prim;
  };
  /// Every plan into the grid cells its triangle overlaps (first_, list_), each cell's
  /// triangles lowest first (then by index).
  void fillCells(const std::vector<Vec3>& verts, const std::vector<std::array<uint32_t, 3>>& tris);

  std::vector<Plan> plans_;
  double x0_ = 0, y0_ = 0, inv_cell_x_ = 0, inv_cell_y_ = 0;
  int nx_ = 0, ny_ = 0;
  std::vector<uint32_t> first_;  ///< per grid cell: its triangles' range in `list_` (CSR)
  std::vector<uint32_t> list_;   ///< indices into plans_, lowest triangles first
  size_t indexed_ = 0;
};

}  // namespace caustica
