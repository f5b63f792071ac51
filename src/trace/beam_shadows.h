// The shadows that a heightfield's own walls and taller facets cast on the direct beams. Under
// a parallel light along z, the light leaving a planar front triangle is one parallel beam;
// the part of it that meets another triangle on its way out is the triangle's shadow, the
// other triangles' parts in front of its plane carried back onto it along the beam. Its
// complement (a few convex polygons) leaves unobstructed and lands as an exact image, where
// the rays had to find each interception one sample at a time (the noise of a traced
// solid's image at a fine grid: its walls intercept a thin strip of every facet's beam).
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <vector>

#include "core/mesh.h"
#include "core/vec.h"

namespace caustica {

class BeamShadows {
 public:
  /// A convex polygon in plan (x, y), counter-clockwise, on its triangle's plane.
  struct Point {
    double x, y;
  };
  struct Piece {
    static constexpr int kMax = 16;
    Point p[kMax];  // p[0, n) set: a copy copies those
    int n = 0;
    Piece() = default;
    Piece(const Piece& o) : n(o.n) { std::copy(o.p, o.p + o.n, p); }
    Piece& operator=(const Piece& o) {
      n = o.n;
      std::copy(o.p, o.p + o.n, p);
      return *this;
    }
  };

  /// Per-thread working memory of visible().
  struct Scratch {
    std::vector<uint32_t> stamp;  ///< per triangle: the query that last met it
    uint32_t query = 0;
    std::vector<Piece> pieces, next;  ///< the beam's unshadowed part, as it is cut
    std::vector<Piece> cut;           ///< what one shadow cuts from it
    std::vector<Piece> shadowed;      ///< the shadows, disjoint: shadows()' answer
  };

  /// Over the triangles of `verts` (as traced) that stand in a beam's way: a solid's walls and
  /// sides, an open sheet's facets. `reach`, mm: how far along the plan a beam is followed for what
  /// it may meet (farther occluders are left to the rays).
  BeamShadows(const std::vector<Vec3>& verts, const std::vector<std::array<uint32_t, 3>>& tris,
              const std::vector<Face>& kind, double reach);

  /// The part of front triangle t's beam leaving along unit `d` (d.z > 0) that meets a
  /// triangle within the reach: disjoint convex pieces into `s.shadowed`, and the triangles
  /// that cast them into `occluders` (a ray from t that meets one of them starts in a piece).
  /// False where the pieces could not be kept exactly (too many): then both are empty and
  /// the caller leaves the whole of t's beam to the rays. `more`: cut from what an earlier
  /// call for t left, and add to its pieces (the light a slanted mirror's facet receives
  /// along one direction and reflects along another: both shadows, disjoint).
  bool shadows(uint32_t t, const Vec3& d, Scratch& s, std::vector<uint32_t>& occluders,
               bool more = false) const;

  /// Whether the ray from o along d meets triangle t at a positive distance (double
  /// precision; a ray on an edge may go either way).
  bool meets(uint32_t t, const Vec3& o, const Vec3& d) const;

  Scratch scratch() const;

 private:
  const std::vector<Vec3>& verts_;
  const std::vector<std::array<uint32_t, 3>>& tris_;
  double reach_;
  double top_ = 0;  ///< the highest vertex
  double x0_ = 0, y0_ = 0, inv_cell_ = 0;
  int nx_ = 0, ny_ = 0;
  std::vector<uint32_t> first_;  ///< per grid cell: its triangles' range in list_ (CSR)
  struct Entry {
    uint32_t prim;
    float zmax;            ///< its highest vertex
    float x0, y0, x1, y1;  ///< its plan's bounds
  };
  std::vector<Entry> list_;
  /// Where a beam from a triangle of plan bounds lo..hi (lo.z: its lowest corner) along d may
  /// meet something: plan bounds and grid cells.
  struct Reach {
    double x0, y0, x1, y1;
    int i0, i1, j0, j1;
    double rise_per_mm;  ///< the beam's rise per mm of plan
  };
  Reach reachOf(const Vec3& lo, const Vec3& hi, const Vec3& d) const;
  /// Cuts `shadow` out of s.pieces, into s.shadowed: 1, or 0 where it cut nothing (within
  /// `tiny` mm²), or -1 where the pieces would be too many.
  static int cut(Scratch& s, const Piece& shadow, double tiny);
  /// The shadow of triangle o along d on the plane through a of normal n, into `shadow`
  /// (counter-clockwise); false where it has no area.
  bool shadowOf(uint32_t o, const Vec3& a, const Vec3& n, const Vec3& d, Piece& shadow) const;
  std::vector<float> cell_top_;  ///< per grid cell: the highest vertex of its triangles
};

}  // namespace caustica
