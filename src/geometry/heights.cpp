#include "geometry/heights.h"

#include <Eigen/Dense>
#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>
#include <algorithm>
#include <cmath>
#include <limits>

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

/// One interior edge between cells i and j: the heights ask z_i - z_j = g; what they cannot
/// remove, the planes' different slopes along the edge, has mean square s2 over it.
struct HeightEdge {
  size_t i, j;
  double length, g, s2;
};

std::vector<HeightEdge> heightEdges(const FacetField& f) {
  const int nx = f.nx, ny = f.ny;
  const double dx = f.dx(), dy = f.dy();
  std::vector<HeightEdge> edges;
  edges.reserve(2 * f.cells());
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      const size_t c = size_t(j) * nx + i;
      if (i + 1 < nx) {
        const double s = (f.b[c] - f.b[c + 1]) * dy;
        edges.push_back({c, c + 1, dy, -(f.a[c] + f.a[c + 1]) * dx / 2, s * s / 12});
      }
      if (j + 1 < ny) {
        const double s = (f.a[c] - f.a[c + nx]) * dx;
        edges.push_back({c, c + nx, dx, -(f.b[c] + f.b[c + nx]) * dy / 2, s * s / 12});
      }
    }
  return edges;
}

/// Keeps the mean height at z_mean, then lifts everything so no corner dips under min_thickness.
void placeHeights(FacetField& f, double z_mean, double min_thickness) {
  double mean = 0;
  for (double z : f.z0) mean += z;
  mean /= double(f.cells());
  for (double& z : f.z0) z += z_mean - mean;
  const double low = f.minCornerZ();
  if (low < min_thickness)
    for (double& h : f.z0) h += min_thickness - low;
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

void integrateHeightsSparse(FacetField& f, double z_mean, double min_thickness, int rounds) {
  integrateHeights(f, z_mean, -std::numeric_limits<double>::infinity());
  const size_t n = f.cells();
  if (n < 2) return placeHeights(f, z_mean, min_thickness);
  const std::vector<HeightEdge> edges = heightEdges(f);
  const double cell = std::max(f.dx(), f.dy());
  const double reg = 1e-9 * cell;  // fixes the free constant, as in integrateHeights
  Eigen::VectorXd z = Eigen::Map<const Eigen::VectorXd>(f.z0.data(), Eigen::Index(f.z0.size()));
  const auto rows = Eigen::Index(n);
  Eigen::SparseMatrix<double> a(rows, rows);
  std::vector<Eigen::Triplet<double>> entries;
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt;
  double eps = 0.1 * cell;
  for (int round = 0; round < rounds; ++round, eps = std::max(0.5 * eps, 1e-4 * cell)) {
    entries.clear();
    Eigen::VectorXd rhs = Eigen::VectorXd::Constant(rows, reg * z_mean);
    for (size_t c = 0; c < n; ++c) entries.emplace_back(c, c, reg);
    for (const HeightEdge& e : edges) {
      // Reweighted: the cost's slope at the current mismatch, over twice the mismatch.
      const double m = z[e.i] - z[e.j] - e.g;
      const double w = e.length * std::pow(m * m + e.s2 + eps * eps, -0.75);
      entries.emplace_back(e.i, e.i, w);
      entries.emplace_back(e.j, e.j, w);
      entries.emplace_back(e.i, e.j, -w);
      entries.emplace_back(e.j, e.i, -w);
      rhs[e.i] += w * e.g;
      rhs[e.j] -= w * e.g;
    }
    a.setFromTriplets(entries.begin(), entries.end());
    if (round == 0) ldlt.analyzePattern(a);  // the same pattern every round
    ldlt.factorize(a);
    z = ldlt.solve(rhs);
  }
  for (size_t c = 0; c < n; ++c) f.z0[c] = z[Eigen::Index(c)];
  placeHeights(f, z_mean, min_thickness);
}

double sparseStepCost(const FacetField& f) {
  double cost = 0;
  for (const HeightEdge& e : heightEdges(f)) {
    const double m = f.z0[e.i] - f.z0[e.j] - e.g;
    cost += e.length * std::pow(m * m + e.s2, 0.25);
  }
  return cost;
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
    // Sparse heights start from least-squares ones: the earlier rounds' re-aims need no more.
    if (opts.sparse && it + 1 == opts.iterations)
      integrateHeightsSparse(f, z_ref, opts.min_thickness);
    else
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
