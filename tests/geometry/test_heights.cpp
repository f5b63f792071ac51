// Integrated facet heights: smaller walls than equal heights, min_thickness kept, exact for
// slopes that come from a real surface.
#include <gtest/gtest.h>

#include <cmath>

#include "core/rng.h"
#include "geometry/heights.h"
#include "geometry/solid.h"
#include "geometry/validate.h"

namespace caustica {
namespace {

FacetField randomField(uint64_t seed, int n, double slope) {
  FacetField f;
  f.nx = f.ny = n;
  f.width = f.height = 20;
  Rng rng(seed);
  for (int c = 0; c < n * n; ++c) {
    f.z0.push_back(5);
    f.a.push_back(slope * (2 * rng.uniform() - 1));
    f.b.push_back(slope * (2 * rng.uniform() - 1));
  }
  return f;
}

TEST(Heights, IntegrationShrinksWallsOnRandomFieldsAndKeepsMinThickness) {
  for (uint64_t seed = 1; seed <= 40; ++seed) {
    FacetField equal = randomField(seed, 4 + int(seed % 12), 0.05 + 0.3 * double(seed % 5) / 5);
    FacetField integrated = equal;
    const double min_t = 1.0 + 3.0 * double(seed % 2);
    integrateHeights(integrated, 5.0, min_t);
    SolidStats se, si;
    buildSolid(equal, {}, &se);
    const TriMesh m = buildSolid(integrated, {}, &si);
    EXPECT_LT(si.wall_area, se.wall_area) << "seed " << seed;
    EXPECT_GE(integrated.minCornerZ(), min_t - 1e-9) << "seed " << seed;
    EXPECT_TRUE(checkMesh(m).validSolid()) << "seed " << seed;
  }
}

TEST(Heights, SlopesOfARealSurfaceIntegrateToZeroWalls) {
  // Slopes of the paraboloid z = 0.01 (x^2 + y^2) sampled at the cell centres: the least-squares
  // heights put every facet on the surface's tangent planes... which meet only approximately.
  // A plane's slopes, though, are integrable exactly.
  FacetField f = randomField(3, 10, 0.0);
  for (size_t c = 0; c < f.cells(); ++c) {
    f.a[c] = 0.2;
    f.b[c] = -0.1;
    f.z0[c] = 5 + 0.7 * double(c % 3);  // scrambled heights to start from
  }
  integrateHeights(f, 10.0, 1.0);
  SolidStats st;
  buildSolid(f, {}, &st);
  EXPECT_LT(st.wall_area, 1e-6);
  double mean = 0;
  for (double z : f.z0) mean += z / double(f.cells());
  EXPECT_NEAR(mean, 10.0, 1e-9);
}

TEST(Heights, ReaimKeepsTheLandingPointOnASingleReceiver) {
  FacetField f = randomField(8, 8, 0.1);
  const Vec3 d_in{0, 0, 1};
  std::vector<Vec3> dirs(f.cells());
  for (size_t c = 0; c < f.cells(); ++c)
    dirs[c] = normalize(Vec3{0.02 * double(c % 5) - 0.04, 0.01 * double(c % 7) - 0.03, 1.0});
  Receiver r;
  r.z = 105;
  const std::vector<Vec3> aimed = dirs;
  HeightOptions ho;
  ObjectSpec o;
  o.width = f.width;
  o.height = f.height;
  o.nx = f.nx;
  o.ny = f.ny;
  o.thickness = 5;
  Light light;
  light.direction = d_in;
  integrateAndReaim(f, dirs, illuminate(o, light), 1.49, 5.0, {r}, ho);
  for (size_t c = 0; c < f.cells(); ++c) {
    const double before = (r.z - 5.0) * aimed[c].x / aimed[c].z;
    const double after = (r.z - f.z0[c]) * dirs[c].x / dirs[c].z;
    EXPECT_NEAR(after, before, 1e-9) << c;
  }
}

}  // namespace
}  // namespace caustica
