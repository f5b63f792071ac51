// Integrated facet heights: smaller walls than equal heights, min_thickness kept, exact for
// slopes that come from a real surface.
#include <gtest/gtest.h>

#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>
#include <cmath>
#include <vector>

#include "core/rng.h"
#include "geometry/heights.h"
#include "geometry/solid.h"
#include "geometry/validate.h"
#include "optics/optics.h"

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

// The cosine-basis solve against the least-squares problem it solves, assembled as a sparse
// matrix and factorised by Eigen's LDLT: the same heights on random fields, rectangular grids
// and cells, one row or column included.
TEST(Heights, IntegrationMatchesASparseLeastSquaresSolve) {
  for (uint64_t seed = 1; seed <= 30; ++seed) {
    Rng rng(seed);
    FacetField f;
    f.nx = 1 + int(rng.below(40));
    f.ny = 1 + int(rng.below(40));
    f.width = 5 + 50 * rng.uniform();
    f.height = 5 + 50 * rng.uniform();
    for (size_t c = 0; c < size_t(f.nx) * f.ny; ++c) {
      f.z0.push_back(0);
      f.a.push_back(0.6 * rng.uniform() - 0.3);
      f.b.push_back(0.6 * rng.uniform() - 0.3);
    }
    const int n = int(f.cells());
    const double dx = f.dx(), dy = f.dy();
    std::vector<Eigen::Triplet<double>> trip;
    Eigen::VectorXd rhs = Eigen::VectorXd::Zero(n);
    auto edge = [&](int p, int q, double g, double w) {
      trip.emplace_back(p, p, w);
      trip.emplace_back(q, q, w);
      trip.emplace_back(p, q, -w);
      trip.emplace_back(q, p, -w);
      rhs[p] += w * g;
      rhs[q] -= w * g;
    };
    for (int j = 0; j < f.ny; ++j)
      for (int i = 0; i < f.nx; ++i) {
        const int c = j * f.nx + i;
        if (i + 1 < f.nx) edge(c, c + 1, -(f.a[c] + f.a[c + 1]) * dx / 2, dy);
        if (j + 1 < f.ny) edge(c, c + f.nx, -(f.b[c] + f.b[c + f.nx]) * dy / 2, dx);
      }
    // The same tiny pull towards the mean height as integrateHeights (it fixes the constant).
    const double reg = 1e-9 * std::max(dx, dy);
    for (int c = 0; c < n; ++c) {
      trip.emplace_back(c, c, reg);
      rhs[c] += reg * 5.0;
    }
    Eigen::SparseMatrix<double> A(n, n);
    A.setFromTriplets(trip.begin(), trip.end());
    const Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt(A);
    ASSERT_EQ(ldlt.info(), Eigen::Success);
    Eigen::VectorXd want = ldlt.solve(rhs);
    want.array() += 5.0 - want.mean();
    integrateHeights(f, 5.0, -1e300);  // no lift: the least-squares heights themselves
    double scale = 0;
    for (int c = 0; c < n; ++c) scale = std::max(scale, std::abs(want[c] - 5.0));
    for (int c = 0; c < n; ++c)
      ASSERT_NEAR(f.z0[c], want[c], 1e-9 * (1 + scale))
          << "seed " << seed << ", " << f.nx << " x " << f.ny << " cells, cell " << c;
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

/// Integrable slopes (a per column, b per row: every edge can close) with a few cells tilted
/// off them: the mismatch that no heights close lies around those cells alone.
FacetField fieldWithDefects(uint64_t seed, int& defects) {
  Rng rng(seed);
  FacetField f;
  f.nx = 8 + int(rng.below(17));
  f.ny = 8 + int(rng.below(17));
  f.width = 10 + 30 * rng.uniform();
  f.height = 10 + 30 * rng.uniform();
  std::vector<double> col(size_t(f.nx)), row(size_t(f.ny));
  for (double& a : col) a = 0.4 * rng.uniform() - 0.2;
  for (double& b : row) b = 0.4 * rng.uniform() - 0.2;
  for (int j = 0; j < f.ny; ++j)
    for (int i = 0; i < f.nx; ++i) {
      f.z0.push_back(5);
      f.a.push_back(col[size_t(i)]);
      f.b.push_back(row[size_t(j)]);
    }
  defects = 1 + int(rng.below(3));
  for (int k = 0; k < defects; ++k) {
    const size_t c = rng.below(f.cells());
    f.a[c] += 0.3 * rng.uniform() - 0.15;
    f.b[c] += 0.3 * rng.uniform() - 0.15;
  }
  return f;
}

/// Interior edges whose two planes' mean mismatch exceeds `tol` mm.
int steppedEdges(const FacetField& f, double tol) {
  int n = 0;
  for (int j = 0; j < f.ny; ++j)
    for (int i = 0; i < f.nx; ++i) {
      const size_t c = size_t(j) * f.nx + i;
      const double x = f.xEdge(i + 1), y = f.yEdge(j + 1);
      if (i + 1 < f.nx && std::abs(f.zAt(c, x, f.yCenter(j)) - f.zAt(c + 1, x, f.yCenter(j))) > tol)
        ++n;
      if (j + 1 < f.ny &&
          std::abs(f.zAt(c, f.xCenter(i), y) - f.zAt(c + f.nx, f.xCenter(i), y)) > tol)
        ++n;
    }
  return n;
}

TEST(Heights, SparseHeightsGatherTheMismatchIntoFewSteps) {
  for (uint64_t seed = 1; seed <= 30; ++seed) {
    int defects = 0;
    FacetField ls = fieldWithDefects(seed, defects);
    FacetField sparse = ls;
    integrateHeights(ls, 5.0, 1.0);
    integrateHeightsSparse(sparse, 5.0, 1.0);
    // Least squares spreads every defect's mismatch over the whole grid; the L^0.5 cost keeps
    // it near the defects: each one's four edges close the four loops about it (its cost is
    // not convex, so a few more where the reweighting settles in a local minimum).
    const int ls_steps = steppedEdges(ls, 1e-5), sparse_steps = steppedEdges(sparse, 1e-5);
    EXPECT_LE(sparse_steps, 10 * defects)
        << "seed " << seed << ", " << defects << " defects (least squares: " << ls_steps << ")";
    EXPECT_GT(ls_steps, 4 * sparse_steps) << "seed " << seed;
    EXPECT_LT(sparseStepCost(sparse), sparseStepCost(ls)) << "seed " << seed;
    EXPECT_GE(sparse.minCornerZ(), 1.0 - 1e-9) << "seed " << seed;
    const TriMesh m = buildSolid(sparse);
    EXPECT_TRUE(checkMesh(m).validSolid()) << "seed " << seed;
  }
}

TEST(Heights, SparseHeightsOfRandomSlopesCostLessAndKeepTheMeanAndMinThickness) {
  for (uint64_t seed = 1; seed <= 20; ++seed) {
    FacetField ls = randomField(seed, 4 + int(seed % 13), 0.05 + 0.3 * double(seed % 5) / 5);
    FacetField sparse = ls;
    integrateHeights(ls, 8.0, -1e300);
    integrateHeightsSparse(sparse, 8.0, -1e300);
    EXPECT_LT(sparseStepCost(sparse), sparseStepCost(ls)) << "seed " << seed;
    double mean = 0;
    for (double z : sparse.z0) mean += z / double(sparse.cells());
    EXPECT_NEAR(mean, 8.0, 1e-9) << "seed " << seed;
    FacetField again = ls;
    integrateHeightsSparse(again, 8.0, -1e300);
    EXPECT_EQ(again.z0, sparse.z0) << "seed " << seed << ": deterministic";
    FacetField lifted = sparse;
    integrateHeightsSparse(lifted, 0.0, 2.0);
    EXPECT_NEAR(lifted.minCornerZ(), 2.0, 1e-9) << "seed " << seed;
  }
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
  integrateAndReaim(f, dirs, o, light, 5.0, {r}, ho);
  for (size_t c = 0; c < f.cells(); ++c) {
    const double before = (r.z - 5.0) * aimed[c].x / aimed[c].z;
    const double after = (r.z - f.z0[c]) * dirs[c].x / dirs[c].z;
    EXPECT_NEAR(after, before, 1e-9) << c;
  }
}

/// Where the ray of a point light at `light` that meets (x, y, z) inside the glass (entering the
/// back face z = 0) leaves a facet of normal `n` there, landing on the plane z = z_r: found by
/// fixed-point iteration on the back-face point, independently of the solver's illumination.
Vec2 landingOfPointLight(const Vec3& light, double ior, double x, double y, double z, const Vec3& n,
                         double z_r) {
  double px = x, py = y;
  Vec3 d_in;
  for (int it = 0; it < 60; ++it) {
    d_in = *refract(normalize(Vec3{px, py, 0} - light), Vec3{0, 0, -1}, 1.0, ior);
    px += x - (px + z * d_in.x / d_in.z);
    py += y - (py + z * d_in.y / d_in.z);
  }
  const auto out = refract(normalize(d_in), n * -1.0, ior, 1.0);
  EXPECT_TRUE(out.has_value());
  return {x + (z_r - z) * out->x / out->z, y + (z_r - z) * out->y / out->z};
}

TEST(Heights, ReaimUnderAPointLightLandsEveryCentralRayWhereItWasAimed) {
  // A lamp 150 mm behind the back face: a facet raised or lowered from the reference plane
  // meets the lamp's light from another direction. Re-aimed with that light, every facet's
  // central ray, traced exactly, lands where the solver aimed it; with the reference plane's
  // light (the old re-aim) the landings stray by over 0.2 mm here.
  for (uint64_t seed = 1; seed <= 6; ++seed) {
    FacetField f = randomField(seed, 12, 0.15);
    ObjectSpec o;
    o.width = f.width;
    o.height = f.height;
    o.nx = f.nx;
    o.ny = f.ny;
    o.thickness = 5;
    Light lamp;
    lamp.kind = Light::Kind::Point;
    lamp.position = {3.0 * double(seed % 3) - 3, 2, -150};
    const Illumination flat = illuminate(o, lamp);
    std::vector<Vec3> dirs(f.cells());
    Rng rng(seed + 100);
    for (size_t c = 0; c < f.cells(); ++c) {
      // A converging lens (heights that bow by millimetres) with random aims on top.
      const double x = f.xCenter(int(c % f.nx)), y = f.yCenter(int(c / f.nx));
      dirs[c] =
          normalize(flat.cells[c].d_air + Vec3{-0.02 * x + 0.05 * (2 * rng.uniform() - 1),
                                               -0.02 * y + 0.05 * (2 * rng.uniform() - 1), 0});
    }
    f = facetsFromDirections(o, flat, dirs, o.thickness);
    Receiver r;
    r.z = 205;
    const std::vector<Vec3> aimed = dirs;
    HeightOptions ho;
    ho.min_thickness = 1.0;
    integrateAndReaim(f, dirs, o, lamp, o.thickness, {r}, ho);
    double spread = 0, worst = 0;
    for (size_t c = 0; c < f.cells(); ++c) {
      const int i = int(c % f.nx), j = int(c / f.nx);
      spread = std::max(spread, std::abs(f.z0[c] - o.thickness));
      const Vec3 n = normalize(Vec3{-f.a[c], -f.b[c], 1.0});
      const Vec2 got =
          landingOfPointLight(lamp.position, o.ior, f.xCenter(i), f.yCenter(j), f.z0[c], n, r.z);
      const double want_x = f.xCenter(i) + (r.z - o.thickness) * aimed[c].x / aimed[c].z;
      const double want_y = f.yCenter(j) + (r.z - o.thickness) * aimed[c].y / aimed[c].z;
      worst = std::max(worst, std::hypot(got.x - want_x, got.y - want_y));
    }
    EXPECT_GT(spread, 1.0) << "seed " << seed << ": heights must move for the test to bite";
    EXPECT_LT(worst, 1e-6) << "seed " << seed << " (mm)";
  }
}

}  // namespace
}  // namespace caustica
