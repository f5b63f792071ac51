// The ball-end cut: never below the surface, exact where the ball reaches, a fillet of the
// ball's radius at the foot of a step; the milled facets keep every facet the ball reaches whole.
#include <gtest/gtest.h>

#include <cmath>

#include "core/rng.h"
#include "geometry/milling.h"
#include "geometry/solid.h"
#include "geometry/validate.h"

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

// A grid whose pitch differs along x and y (cells that are not square): a step across x, and one
// across y, leave the fillet a grid of that pitch both ways leaves, and the analytic quarter
// circle on the finer pitch.
TEST(Milling, StepLeavesTheSameFilletOnAGridOfTwoPitches) {
  const int nx = 200, ny = 80;
  const double px = 0.01, py = 0.025, r = 0.3;
  auto step = [](int w, int h, int axis) {
    std::vector<double> z(size_t(w) * h);
    for (int j = 0; j < h; ++j)
      for (int i = 0; i < w; ++i)
        z[size_t(j) * w + i] = (axis == 0 ? i < w / 2 : j < h / 2) ? 2 : 1;
    return z;
  };
  for (int axis = 0; axis < 2; ++axis) {
    const auto cut = ballEndCut(step(nx, ny, axis), nx, ny, px, r, {}, py);
    // The same step on a square grid of the pitch across it.
    const double pitch = axis == 0 ? px : py;
    const int n = axis == 0 ? nx : ny, m = 60;
    const auto square = axis == 0 ? ballEndCut(step(n, m, 0), n, m, pitch, r)
                                  : ballEndCut(step(m, n, 1), m, n, pitch, r);
    for (int k = 0; k < n; ++k) {
      const size_t at = axis == 0 ? size_t(ny / 2) * nx + k : size_t(k) * nx + nx / 2;
      const size_t sq = axis == 0 ? size_t(m / 2) * n + k : size_t(k) * m + m / 2;
      EXPECT_NEAR(cut[at], square[sq], 1e-12) << "axis " << axis << ", sample " << k;
      const double d = (k - n / 2) * pitch;
      const double fillet = d < 0   ? 2.0
                            : d < r ? 1.0 + r - std::sqrt(r * r - (r - d) * (r - d))
                                    : 1.0;
      if (axis == 0) EXPECT_NEAR(cut[at], fillet, 1e-3) << "d = " << d;
    }
  }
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

// Graded sub-facets on random stepped fronts: every sub-facet as fine as the uniform ones is
// the uniform sub-facet over the same samples, every graded sub-facet the ball reaches whole
// covers uniform ones that all keep their facet's plane, and the graded field has fewer
// sub-facets and closes into a valid solid.
TEST(Milling, GradedSubFacetsKeepTheUniformSurfaceWhereTheBallCuts) {
  for (uint64_t seed = 1; seed <= 12; ++seed) {
    Rng rng(seed);
    FacetField f = flat(3 + int(rng.below(4)), 6 + 6 * rng.uniform(), 3);
    for (size_t c = 0; c < f.cells(); ++c) {
      f.z0[c] += 0.3 * rng.uniform();
      f.a[c] = 0.4 * rng.uniform() - 0.2;
      f.b[c] = 0.4 * rng.uniform() - 0.2;
    }
    const double r = 0.05 + 0.1 * rng.uniform();
    // As the milling study samples: at least 4 samples across the ball.
    const int sub = 16, q = std::max(2, int(std::ceil(f.dx() / (sub * 0.5 * r))));
    double cut_uniform = 0, cut_graded = 0;
    const FacetField u = millFacets(f, r, sub, q, &cut_uniform);
    const FacetField g = millFacets(f, r, sub, q, &cut_graded, true);
    ASSERT_EQ(g.x_edges.size(), size_t(g.nx) + 1) << "seed " << seed;
    EXPECT_LT(g.cells(), u.cells()) << "seed " << seed;
    EXPECT_GT(cut_uniform, 0) << "seed " << seed;
    const double side = f.dx() / sub;
    for (int J = 0; J < g.ny; ++J)
      for (int I = 0; I < g.nx; ++I) {
        const size_t c = size_t(J) * g.nx + I;
        const size_t parent = size_t(J / (g.ny / f.ny)) * f.nx + size_t(I / (g.nx / f.nx));
        // The uniform sub-facets under this one.
        const int i0 = int(std::lround((g.xEdge(I) + 0.5 * f.width) / side));
        const int i1 = int(std::lround((g.xEdge(I + 1) + 0.5 * f.width) / side));
        const int j0 = int(std::lround((g.yEdge(J) + 0.5 * f.height) / side));
        const int j1 = int(std::lround((g.yEdge(J + 1) + 0.5 * f.height) / side));
        const bool keeps = g.a[c] == f.a[parent] && g.b[c] == f.b[parent];
        for (int j = j0; j < j1; ++j)
          for (int i = i0; i < i1; ++i) {
            const size_t k = size_t(j) * u.nx + i;
            if (i1 - i0 == 1 && j1 - j0 == 1) {
              EXPECT_NEAR(g.a[c], u.a[k], 1e-9) << "seed " << seed;
              EXPECT_NEAR(g.b[c], u.b[k], 1e-9) << "seed " << seed;
              EXPECT_NEAR(g.zAt(c, g.xCenter(I), g.yCenter(J)),
                          u.zAt(k, u.xCenter(i), u.yCenter(j)), 1e-9)
                  << "seed " << seed;
            } else if (keeps) {
              EXPECT_TRUE(u.a[k] == f.a[parent] && u.b[k] == f.b[parent]) << "seed " << seed;
            }
          }
      }
    ObjectSpec o;
    o.nx = g.nx;
    o.ny = g.ny;
    o.width = f.width;
    o.height = f.height;
    const TriMesh solid = buildSolid(g);
    EXPECT_TRUE(checkMesh(solid).validSolid())
        << "seed " << seed << ": " << checkMesh(solid).problem();
  }
}

// A facet field's concave edges all lie on its cell grid, so a ball cuts only within r (1 + sin
// tilt) of it: the cut computed only in that band (and the surface taken beyond it) is the cut
// computed everywhere, on random stepped and tilted fronts.
TEST(Milling, CutInTheBandAlongTheCellEdgesIsTheWholeCut) {
  for (uint64_t seed = 1; seed <= 8; ++seed) {
    Rng rng(seed);
    FacetField f = flat(3 + int(rng.below(3)), 4 + 4 * rng.uniform(), 3);
    double steepest = 0;
    for (size_t c = 0; c < f.cells(); ++c) {
      f.z0[c] += 0.3 * rng.uniform();
      f.a[c] = 1.2 * rng.uniform() - 0.6;
      f.b[c] = 1.2 * rng.uniform() - 0.6;
      steepest = std::max(steepest, std::hypot(f.a[c], f.b[c]));
    }
    const double r = 0.05 + 0.2 * rng.uniform();
    const int s = std::max(40, int(std::ceil(f.dx() / (0.5 * r))));  // 2 samples a radius
    double pitch = 0;
    const std::vector<double> h = sampleFront(f, s, &pitch);
    const int n = f.nx * s;
    const std::vector<double> all = ballEndCut(h, n, n, pitch, r);
    const double sin_tilt = steepest / std::sqrt(1 + steepest * steepest);
    const int margin = int(std::ceil(r * (1 + sin_tilt) / pitch)) + 2;
    const CutBand band{s, margin, margin};
    ASSERT_LT(2 * margin, s) << "seed " << seed << ": the band must leave a middle";
    const std::vector<double> banded = ballEndCut(h, n, n, pitch, r, band);
    size_t cut = 0;
    for (size_t k = 0; k < h.size(); ++k) {
      ASSERT_NEAR(banded[k], all[k], 1e-9) << "seed " << seed << ", sample " << k;
      cut += all[k] > h[k] + 1e-6;
    }
    EXPECT_GT(cut, 0u) << "seed " << seed;
  }
}

}  // namespace
}  // namespace caustica
