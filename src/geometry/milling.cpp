#include "geometry/milling.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

#include "core/error.h"

namespace caustica {

std::vector<double> ballEndCut(const std::vector<double>& h, int nx, int ny, double pitch,
                               double r) {
  const int R = std::max(1, int(std::ceil(r / pitch)));
  const int side = 2 * R + 1;
  std::vector<double> cap(size_t(side) * side, -1.0);  // -1: outside the ball's disc
  for (int dy = -R; dy <= R; ++dy)
    for (int dx = -R; dx <= R; ++dx) {
      const double d2 = (dx * dx + dy * dy) * pitch * pitch;
      if (d2 <= r * r) cap[size_t(dy + R) * side + dx + R] = std::sqrt(r * r - d2);
    }
  // The tool's centre, on a grid R samples wider on every side: the tool passes beyond the
  // part's edge, where there is no material to stop it.
  const int px = nx + 2 * R, py = ny + 2 * R;
  std::vector<double> centre(size_t(px) * py, -1e300);
  tbb::parallel_for(0, py, [&](int cy) {
    for (int cx = 0; cx < px; ++cx) {
      double best = -1e300;
      for (int dy = -R; dy <= R; ++dy) {
        const int y = cy - R + dy;
        if (y < 0 || y >= ny) continue;
        for (int dx = -R; dx <= R; ++dx) {
          const int x = cx - R + dx;
          const double k = cap[size_t(dy + R) * side + dx + R];
          if (k >= 0 && x >= 0 && x < nx) best = std::max(best, h[size_t(y) * nx + x] + k);
        }
      }
      centre[size_t(cy) * px + cx] = best;
    }
  });
  // The surface the ball's lowest points sweep.
  std::vector<double> cut(h.size());
  tbb::parallel_for(0, ny, [&](int y) {
    for (int x = 0; x < nx; ++x) {
      double low = 1e300;
      for (int dy = -R; dy <= R; ++dy)
        for (int dx = -R; dx <= R; ++dx) {
          const double k = cap[size_t(dy + R) * side + dx + R];
          const double c = centre[size_t(y + R + dy) * px + (x + R + dx)];
          if (k >= 0 && c > -1e299) low = std::min(low, c - k);
        }
      cut[size_t(y) * nx + x] = low;
    }
  });
  return cut;
}

std::vector<double> sampleFront(const FacetField& f, int s, double* pitch) {
  const int nx = f.nx * s, ny = f.ny * s;
  std::vector<double> z(size_t(nx) * ny);
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      const double x = -0.5 * f.width + (i + 0.5) * f.width / nx;
      const double y = -0.5 * f.height + (j + 0.5) * f.height / ny;
      z[size_t(j) * nx + i] = f.zAt(size_t(j / s) * f.nx + i / s, x, y);
    }
  if (pitch) *pitch = std::min(f.width / nx, f.height / ny);
  return z;
}

FacetField millFacets(const FacetField& f, double r, int sub, int q, double* changed) {
  size_t refit = 0;
  const int s = sub * q;
  double pitch = 0;
  const std::vector<double> front = sampleFront(f, s, &pitch);
  const int nx = f.nx * s, ny = f.ny * s;
  const std::vector<double> cut = ballEndCut(front, nx, ny, pitch, r);
  FacetField g;
  g.nx = f.nx * sub;
  g.ny = f.ny * sub;
  g.width = f.width;
  g.height = f.height;
  g.z0.resize(g.cells());
  g.a.resize(g.cells());
  g.b.resize(g.cells());
  const double tol = 1e-6;  // mm: the cut's own rounding
  for (int J = 0; J < g.ny; ++J)
    for (int I = 0; I < g.nx; ++I) {
      const size_t c = size_t(J) * g.nx + I, parent = size_t(J / sub) * f.nx + I / sub;
      const double xc = g.xCenter(I), yc = g.yCenter(J);
      // Least squares z = z0 + a dx + b dy over the sub-facet's samples (a symmetric grid:
      // the normal equations decouple).
      double sz = 0, sxz = 0, syz = 0, sxx = 0, syy = 0;
      bool reached = true;
      for (int v = 0; v < q; ++v)
        for (int u = 0; u < q; ++u) {
          const int i = I * q + u, j = J * q + v;
          const double z = cut[size_t(j) * nx + i];
          reached = reached && z <= front[size_t(j) * nx + i] + tol;
          const double dx = -0.5 * f.width + (i + 0.5) * pitch - xc;
          const double dy = -0.5 * f.height + (j + 0.5) * pitch - yc;
          sz += z, sxz += dx * z, syz += dy * z, sxx += dx * dx, syy += dy * dy;
        }
      if (reached) {
        g.z0[c] = f.zAt(parent, xc, yc);
        g.a[c] = f.a[parent];
        g.b[c] = f.b[parent];
      } else {
        ++refit;
        g.z0[c] = sz / (q * q);
        g.a[c] = sxx > 0 ? sxz / sxx : 0.0;
        g.b[c] = syy > 0 ? syz / syy : 0.0;
      }
    }
  if (changed) *changed = double(refit) / double(g.cells());
  return g;
}

}  // namespace caustica
