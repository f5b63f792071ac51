// The ball-end cut: never below the surface, exact where the ball reaches, a fillet of the
// ball's radius at the foot of a step; the milled facets keep every facet the ball reaches whole.
#include <gtest/gtest.h>

#include <cmath>

#include "core/rng.h"
#include "geometry/milling.h"
#include "geometry/solid.h"

namespace caustica {
namespace {

FacetField flat(int n, double size, double z) {
  FacetField f;
  f.nx = f.ny = n;
  f.width = f.height = size;
  f.z0.assign(f.cells(), z);
  f.a.assign(f.cells(), 0.0);
  f.b.assign(f.cells(), 0.0);
  return f;
}

TEST(Milling, CutIsNeverBelowTheSurfaceAndExactOnAPlane) {
  Rng rng(3);
  const int n = 40;
  std::vector<double> h(n * n), plane(n * n);
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      h[j * n + i] = 2 + rng.uniform();
      plane[j * n + i] = 1 + 0.1 * i + 0.05 * j;  // a tilted plane: every ball reaches it
    }
  for (double r : {0.05, 0.3, 1.0}) {
    const auto cut = ballEndCut(h, n, n, 0.1, r);
    for (size_t k = 0; k < h.size(); ++k) EXPECT_GE(cut[k], h[k] - 1e-12) << r;
    const auto p = ballEndCut(plane, n, n, 0.1, r);
    for (size_t k = 0; k < h.size(); ++k) EXPECT_NEAR(p[k], plane[k], 1e-9) << r;
  }
}

// A step of height 1 between two flat halves: the ball leaves a quarter circle of its radius at
// the foot (the analytic fillet), and nothing elsewhere.
TEST(Milling, StepLeavesTheBallsFilletAtItsFoot) {
  const int n = 200;
  const double pitch = 0.01, r = 0.3;
  std::vector<double> h(n * n);
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) h[j * n + i] = i < n / 2 ? 2.0 : 1.0;
  const auto cut = ballEndCut(h, n, n, pitch, r);
  const int j = n / 2;
  for (int i = n / 2; i < n; ++i) {
    // The samples are points, each the top of a column: a ball may not touch a column's top
    // at its rim, so the fillet starts one pitch out, at the first low sample.
    const double d = (i - n / 2) * pitch;
    const double fillet = d < r ? 1.0 + r - std::sqrt(r * r - (r - d) * (r - d)) : 1.0;
    EXPECT_NEAR(cut[j * n + i], fillet, 1e-3) << "d = " << d;
  }
  for (int i = 0; i < n / 2; ++i) EXPECT_NEAR(cut[j * n + i], 2.0, 1e-9);
}

TEST(Milling, MilledFacetsKeepWhatTheBallReachesAndCloseIntoASolid) {
  FacetField f = flat(4, 8, 3);
  EXPECT_EQ(millFacets(f, 0.5).z0, flat(16, 8, 3).z0);  // a flat front: nothing changes
  f.z0[5] = 3.5;                                        // one raised cell: a step all round
  const FacetField g = millFacets(f, 0.5, 4, 3);
  size_t changed = 0;
  for (size_t c = 0; c < g.cells(); ++c) {
    const int I = int(c % g.nx), J = int(c / g.nx);
    const size_t parent = size_t(J / 4) * f.nx + I / 4;
    const bool same = std::abs(g.z0[c] - f.zAt(parent, g.xCenter(I), g.yCenter(J))) < 1e-12 &&
                      g.a[c] == f.a[parent] && g.b[c] == f.b[parent];
    changed += !same;
    if (parent == 5) {
      EXPECT_TRUE(same) << "the raised cell's own top is reached";
    }
  }
  EXPECT_GT(changed, 8u);   // the ring of sub-facets at the foot of the step
  EXPECT_LT(changed, 40u);  // and nothing far from it
  ObjectSpec o;
  o.nx = g.nx;
  o.ny = g.ny;
  o.width = o.height = 8;
  MeshCheck check;
  outlinedSolid(g, o, nullptr, check);
  EXPECT_TRUE(check.validSolid()) << check.problem();
}

}  // namespace
}  // namespace caustica
