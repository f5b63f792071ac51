#include "geometry/heights.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

#include "core/error.h"
#include "optics/optics.h"

namespace caustica {

namespace {

/// The orthonormal eigenvectors (columns, DCT-II) of the Laplacian of a path of n nodes, and
/// their eigenvalues 4 sin^2(pi k / 2n).
Eigen::MatrixXd pathEigenbasis(int n, Eigen::VectorXd& eigenvalues) {
  Eigen::MatrixXd q(n, n);
  eigenvalues.resize(n);
  for (int k = 0; k < n; ++k) {
    const double scale = std::sqrt((k == 0 ? 1.0 : 2.0) / n);
    for (int i = 0; i < n; ++i) q(i, k) = scale * std::cos(M_PI * k * (i + 0.5) / n);
    const double s = std::sin(M_PI * k / (2.0 * n));
    eigenvalues[k] = 4 * s * s;
  }
  return q;
}

}  // namespace

void integrateHeights(FacetField& f, double z_mean, double min_thickness) {
  // Least squares over every interior edge: x-edges (weight dy, the edge's length) ask
  // z(i) - z(i+1) = g, y-edges (weight dx) likewise along y. The normal equations are
  // (dy Lx (x) I + dx I (x) Ly + reg I) z = rhs with Lx, Ly the Laplacians of a path of nx
  // and ny cells: both are diagonal in the cosine basis, so the solve is two transforms.
  const int nx = f.nx, ny = f.ny;
  const double dx = f.dx(), dy = f.dy();
  using Grid = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  Grid rhs = Grid::Zero(ny, nx);  // row j, column i: cell j * nx + i
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      const size_t c = size_t(j) * nx + i;
      if (i + 1 < nx) {
        const double g = -(f.a[c] + f.a[c + 1]) * dx / 2;
        rhs(j, i) += dy * g;
        rhs(j, i + 1) -= dy * g;
      }
      if (j + 1 < ny) {
        const double g = -(f.b[c] + f.b[c + nx]) * dy / 2;
        rhs(j, i) += dx * g;
        rhs(j + 1, i) -= dx * g;
      }
    }
  // The Laplacian is singular (heights are defined up to a constant): a tiny pull towards the
  // mean fixes the constant without bending the solution.
  const double reg = 1e-9 * std::max(dx, dy);
  rhs.array() += reg * z_mean;
  Eigen::VectorXd lx, ly;
  const Eigen::MatrixXd qx = pathEigenbasis(nx, lx), qy = pathEigenbasis(ny, ly);
  Grid t = qy.transpose() * rhs * qx;
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) t(j, i) /= dy * lx[i] + dx * ly[j] + reg;
  const Grid z = qy * t * qx.transpose();
  const double shift = z_mean - z.mean();
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) f.z0[size_t(j) * nx + i] = z(j, i) + shift;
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
