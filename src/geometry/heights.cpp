#include "geometry/heights.h"

#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>
#include <algorithm>
#include <cmath>

#include "core/error.h"
#include "optics/optics.h"

namespace caustica {

void integrateHeights(FacetField& f, double z_mean, double min_thickness) {
  const int n = int(f.cells());
  std::vector<Eigen::Triplet<double>> trip;
  Eigen::VectorXd rhs = Eigen::VectorXd::Zero(n);
  // One equation per interior edge: z0_p - z0_q = g, weight w (the edge's length).
  auto edge = [&](int p, int q, double g, double w) {
    trip.emplace_back(p, p, w);
    trip.emplace_back(q, q, w);
    trip.emplace_back(p, q, -w);
    trip.emplace_back(q, p, -w);
    rhs[p] += w * g;
    rhs[q] -= w * g;
  };
  const double dx = f.dx(), dy = f.dy();
  for (int j = 0; j < f.ny; ++j)
    for (int i = 0; i < f.nx; ++i) {
      const int c = j * f.nx + i;
      if (i + 1 < f.nx) edge(c, c + 1, -(f.a[c] + f.a[c + 1]) * dx / 2, dy);
      if (j + 1 < f.ny) edge(c, c + f.nx, -(f.b[c] + f.b[c + f.nx]) * dy / 2, dx);
    }
  // The Laplacian is singular (heights are defined up to a constant): a tiny pull towards the
  // mean fixes the constant without bending the solution.
  const double reg = 1e-9 * std::max(dx, dy);
  for (int c = 0; c < n; ++c) {
    trip.emplace_back(c, c, reg);
    rhs[c] += reg * z_mean;
  }
  Eigen::SparseMatrix<double> A(n, n);
  A.setFromTriplets(trip.begin(), trip.end());
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver(A);
  CAUSTICA_CHECK(solver.info() == Eigen::Success, "height integration: factorisation failed");
  Eigen::VectorXd z = solver.solve(rhs);
  CAUSTICA_CHECK(solver.info() == Eigen::Success, "height integration: solve failed");
  const double shift = z_mean - z.mean();
  for (int c = 0; c < n; ++c) f.z0[c] = z[c] + shift;
  const double low = f.minCornerZ();
  if (low < min_thickness)
    for (double& h : f.z0) h += min_thickness - low;
}

Illumination integrateAndReaim(FacetField& f, std::vector<Vec3>& dirs, const ObjectSpec& obj,
                               const Light& light, double z_ref,
                               const std::vector<Receiver>& receivers, const HeightOptions& opts) {
  CAUSTICA_CHECK(dirs.size() == f.cells(), "one direction per cell");
  const std::vector<Vec3> aimed = dirs;  // what the solver chose, for centres at z_ref
  Illumination lit;
  auto reaim = [&] {
    lit = illuminate(obj, light, f.z0);
    for (size_t c = 0; c < f.cells(); ++c) {
      // Landing offsets D_k (u, v) from centres at z_ref; with the centre at z0 the offset is
      // (D_k - delta) (u', v'): the best single scale s = u'/u over all receivers.
      const double delta = f.z0[c] - z_ref;
      double num = 0, den = 0;
      for (const Receiver& r : receivers) {
        const double D = r.z - z_ref;
        num += r.weight * D * (D - delta);
        den += r.weight * (D - delta) * (D - delta);
      }
      const double s = num / den;
      const Vec3& d = aimed[c];
      const Vec3 cand = normalize(Vec3{s * d.x / d.z, s * d.y / d.z, 1.0});
      const Vec3 nrm = lit.normalFor(c, cand);
      if (std::acos(std::clamp(nrm.z, -1.0, 1.0)) > opts.max_tilt_deg * M_PI / 180.0) continue;
      dirs[c] = cand;
      f.a[c] = -nrm.x / nrm.z;
      f.b[c] = -nrm.y / nrm.z;
    }
  };
  for (int it = 0; it < opts.iterations; ++it) {
    integrateHeights(f, z_ref, opts.min_thickness);
    reaim();
  }
  // Re-aiming tilts facets a little: lift everything if a corner now dips too low, and aim again.
  for (int it = 0; it < 4 && f.minCornerZ() < opts.min_thickness; ++it) {
    const double lift = opts.min_thickness - f.minCornerZ();
    for (double& h : f.z0) h += lift;
    reaim();
  }
  if (lit.cells.empty()) lit = illuminate(obj, light, f.z0);
  return lit;
}

}  // namespace caustica
