#include "geometry/milling.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

#include "core/error.h"

namespace caustica {

std::vector<double> ballEndCut(const std::vector<double>& h, int nx, int ny, double pitch, double r,
                               const CutBand& band, double pitch_y) {
  const double px = pitch, py = pitch_y > 0 ? pitch_y : pitch;
  const int Rx = std::max(1, int(std::ceil(r / px))), Ry = std::max(1, int(std::ceil(r / py)));
  const int side = 2 * Rx + 1;
  // The ball's cap over its disc, row by row: row dy spans dx in [-half[dy], half[dy]].
  std::vector<double> cap(size_t(2 * Ry + 1) * side, 0.0);
  std::vector<int> half(size_t(2 * Ry + 1), -1);
  for (int dy = -Ry; dy <= Ry; ++dy)
    for (int dx = -Rx; dx <= Rx; ++dx) {
      const double d2 = dx * dx * px * px + dy * dy * py * py;
      if (d2 <= r * r) {
        cap[size_t(dy + Ry) * side + dx + Rx] = std::sqrt(r * r - d2);
        half[size_t(dy + Ry)] = std::max(half[size_t(dy + Ry)], std::abs(dx));
      }
    }
  // Within `mx` samples of a cell's edge along x or `my` along y (everywhere without a band).
  auto near = [&](int i, int j, int mx, int my) {
    if (band.cell_samples <= 0) return true;
    const int s = band.cell_samples;
    auto from = [s](int k) {
      const int m = ((k % s) + s) % s;
      return std::min(m, s - 1 - m);
    };
    return from(i) < mx || from(j) < my;
  };
  // The tool's centre, on a grid Rx, Ry samples wider on every side: the tool passes beyond
  // the part's edge, where there is no material to stop it. Only centres whose ball covers a
  // sample within the band are needed.
  const int cw = nx + 2 * Rx, ch = ny + 2 * Ry;
  std::vector<double> centre(size_t(cw) * ch, -1e300);
  tbb::parallel_for(0, ch, [&](int cy) {
    for (int cx = 0; cx < cw; ++cx) {
      if (!near(cx - Rx, cy - Ry, band.samples_x + Rx, band.samples_y + Ry)) continue;
      double best = -1e300;
      for (int dy = -Ry; dy <= Ry; ++dy) {
        const int y = cy - Ry + dy, w = half[size_t(dy + Ry)];
        if (y < 0 || y >= ny || w < 0) continue;
        const int x0 = std::max(cx - Rx - w, 0), x1 = std::min(cx - Rx + w, nx - 1);
        const double* hy = h.data() + size_t(y) * nx;
        const double* ky = cap.data() + size_t(dy + Ry) * side + Rx - (cx - Rx);
        for (int x = x0; x <= x1; ++x) best = std::max(best, hy[x] + ky[x]);
      }
      centre[size_t(cy) * cw + cx] = best;
    }
  });
  // The surface the ball's lowest points sweep; outside the band, the surface itself.
  std::vector<double> cut(h);
  tbb::parallel_for(0, ny, [&](int y) {
    for (int x = 0; x < nx; ++x) {
      if (!near(x, y, band.samples_x, band.samples_y)) continue;
      double low = 1e300;
      for (int dy = -Ry; dy <= Ry; ++dy) {
        const int w = half[size_t(dy + Ry)];
        if (w < 0) continue;
        const double* cyr = centre.data() + size_t(y + Ry + dy) * cw + Rx + x;
        const double* ky = cap.data() + size_t(dy + Ry) * side + Rx;
        // Every centre here covers sample (x, y), so its height is set and finite.
        for (int dx = -w; dx <= w; ++dx) low = std::min(low, cyr[dx] - ky[dx]);
      }
      cut[size_t(y) * nx + x] = low;
    }
  });
  return cut;
}

std::vector<double> sampleFront(const FacetField& f, int s, double* pitch_x, double* pitch_y) {
  const int nx = f.nx * s, ny = f.ny * s;
  std::vector<double> z(size_t(nx) * ny);
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      const double x = -0.5 * f.width + (i + 0.5) * f.width / nx;
      const double y = -0.5 * f.height + (j + 0.5) * f.height / ny;
      z[size_t(j) * nx + i] = f.zAt(size_t(j / s) * f.nx + i / s, x, y);
    }
  if (pitch_x) *pitch_x = f.width / nx;
  if (pitch_y) *pitch_y = f.height / ny;
  return z;
}

namespace {

/// A graded field's middle pieces, in uniform sub-facets: on the default design's 0.05 mm ball
/// (32 sub-facets a cell side), pieces of 4 read +19.0% against the uniform sub-facets' +18.7%
/// on 6 times fewer sub-facets, pieces of 8 +20.3%.
constexpr int kGradedMiddle = 4;

/// The sub-facet boundaries along one axis of every cell, in samples from the cell's edge: every
/// q samples; for a graded field, every q samples only within `zone` samples of either edge, and
/// pieces of about `middle` samples (a multiple of q) between.
std::vector<int> subFacetCuts(int s, int q, int zone, int middle, bool graded) {
  std::vector<int> cuts;
  if (!graded || 2 * zone + middle >= s) {
    for (int b = 0; b <= s; b += q) cuts.push_back(b);
    return cuts;
  }
  for (int b = 0; b <= zone; b += q) cuts.push_back(b);
  const int span = (s - 2 * zone) / q, pieces = std::max(1, (span * q + middle / 2) / middle);
  for (int k = 1; k < pieces; ++k) cuts.push_back(zone + k * span / pieces * q);
  for (int b = s - zone; b <= s; b += q) cuts.push_back(b);
  return cuts;
}

/// How far (samples) into its cell the cut reaches from the cell's nearest edge: one more than
/// the farthest any cut sample lies from it, over the whole front.
int cutReach(const std::vector<double>& front, const std::vector<double>& cut, int nx, int ny,
             int s, double tol) {
  int reach = 0;
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i)
      if (cut[size_t(j) * nx + i] > front[size_t(j) * nx + i] + tol) {
        const int from_x = std::min(i % s, s - 1 - i % s), from_y = std::min(j % s, s - 1 - j % s);
        reach = std::max(reach, 1 + std::min(from_x, from_y));
      }
  return reach;
}

}  // namespace

FacetField millFacets(const FacetField& f, double r, int sub, int q, double* changed, bool graded) {
  const int s = sub * q;
  double px = 0, py = 0;
  const std::vector<double> front = sampleFront(f, s, &px, &py);
  const int nx = f.nx * s, ny = f.ny * s;
  // A ball touching a facet's plane at a point lies within r (1 + sin tilt) of it across: a
  // point farther than that from its cell's edges is reached.
  double steepest = 0;
  for (size_t c = 0; c < f.cells(); ++c) steepest = std::max(steepest, std::hypot(f.a[c], f.b[c]));
  const double sin_tilt = steepest / std::sqrt(1 + steepest * steepest);
  const double reach_mm = r * (1 + sin_tilt);
  const CutBand band{s, int(std::ceil(reach_mm / px)) + 2, int(std::ceil(reach_mm / py)) + 2};
  const std::vector<double> cut = ballEndCut(front, nx, ny, px, r, band, py);
  const double tol = 1e-6;  // mm: the cut's own rounding
  // A graded field: sub-facets as fine as the uniform ones only where the ball cuts, near the
  // cells' edges; pieces four times as wide over each cell's middle.
  const int reach = graded ? cutReach(front, cut, nx, ny, s, tol) : 0;
  const int zone = (reach + q - 1) / q * q, middle = kGradedMiddle * q;
  const std::vector<int> cx = subFacetCuts(s, q, zone, middle, graded);
  const std::vector<int> cy = subFacetCuts(s, q, zone, middle, graded);
  const int kx = int(cx.size()) - 1, ky = int(cy.size()) - 1;  // sub-facets a cell side
  FacetField g;
  g.nx = f.nx * kx;
  g.ny = f.ny * ky;
  g.width = f.width;
  g.height = f.height;
  // Sample ranges [first, last) of every sub-facet column and row.
  std::vector<int> x_first(size_t(g.nx) + 1), y_first(size_t(g.ny) + 1);
  for (int I = 0; I < g.nx; ++I) x_first[size_t(I)] = I / kx * s + cx[size_t(I % kx)];
  for (int J = 0; J < g.ny; ++J) y_first[size_t(J)] = J / ky * s + cy[size_t(J % ky)];
  x_first.back() = nx;
  y_first.back() = ny;
  if (graded) {
    // Edges on the facets' own cell edges, and the sample boundaries between them.
    auto edges = [](const std::vector<int>& first, int k, int s, double lo, double side) {
      std::vector<double> e(first.size());
      for (size_t I = 0; I < first.size(); ++I) {
        const int cell = int(I) / k, in = first[I] - cell * s;
        e[I] = lo + cell * side + (in == 0 ? 0.0 : in * side / s);
      }
      e.back() = -lo;
      return e;
    };
    g.x_edges = edges(x_first, kx, s, -0.5 * f.width, f.dx());
    g.y_edges = edges(y_first, ky, s, -0.5 * f.height, f.dy());
  }
  g.z0.resize(g.cells());
  g.a.resize(g.cells());
  g.b.resize(g.cells());
  double refit = 0;  // samples under sub-facets refitted
  for (int J = 0; J < g.ny; ++J)
    for (int I = 0; I < g.nx; ++I) {
      const size_t c = size_t(J) * g.nx + I, parent = size_t(J / ky) * f.nx + I / kx;
      const double xc = g.xCenter(I), yc = g.yCenter(J);
      // Least squares z = z0 + a dx + b dy over the sub-facet's samples (a grid symmetric about
      // its centre: the normal equations decouple).
      double sz = 0, sxz = 0, syz = 0, sxx = 0, syy = 0;
      bool reached = true;
      for (int j = y_first[size_t(J)]; j < y_first[size_t(J) + 1]; ++j)
        for (int i = x_first[size_t(I)]; i < x_first[size_t(I) + 1]; ++i) {
          const double z = cut[size_t(j) * nx + i];
          reached = reached && z <= front[size_t(j) * nx + i] + tol;
          const double dx = -0.5 * f.width + (i + 0.5) * px - xc;
          const double dy = -0.5 * f.height + (j + 0.5) * py - yc;
          sz += z, sxz += dx * z, syz += dy * z, sxx += dx * dx, syy += dy * dy;
        }
      if (reached) {
        g.z0[c] = f.zAt(parent, xc, yc);
        g.a[c] = f.a[parent];
        g.b[c] = f.b[parent];
      } else {
        const int n = (x_first[size_t(I) + 1] - x_first[size_t(I)]) *
                      (y_first[size_t(J) + 1] - y_first[size_t(J)]);
        refit += n;
        g.z0[c] = sz / n;
        g.a[c] = sxx > 0 ? sxz / sxx : 0.0;
        g.b[c] = syy > 0 ? syz / syy : 0.0;
      }
    }
  if (changed) *changed = refit / (double(nx) * double(ny));
  return g;
}

}  // namespace caustica
