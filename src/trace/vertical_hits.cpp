#include "trace/vertical_hits.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <cmath>

namespace caustica {
namespace {

/// Twice the signed area of (a, b, p) in plan: positive when p lies left of a -> b.
inline double orient(const Vec3& a, const Vec3& b, double px, double py) {
  return (b.x - a.x) * (py - a.y) - (b.y - a.y) * (px - a.x);
}

/// The edge (i, j)'s line as a x + b y + c, positive on its left, its coefficients computed
/// with the end points in index order: the two triangles that share an edge hold exactly
/// opposite coefficients, so exactly opposite values at any point.
std::array<double, 3> edgeLine(const std::vector<Vec3>& v, uint32_t i, uint32_t j) {
  const bool in_order = i < j;
  const Vec3 &p = v[in_order ? i : j], &q = v[in_order ? j : i];
  // Differences and products of float32 values: exact in double, but for c's one rounding.
  std::array<double, 3> e = {p.y - q.y, q.x - p.x, p.x * q.y - p.y * q.x};
  if (!in_order)
    for (double& k : e) k = -k;
  return e;
}

}  // namespace

VerticalHits::VerticalHits(const std::vector<Vec3>& verts,
                           const std::vector<std::array<uint32_t, 3>>& tris) {
  // Every pass runs in parallel and leaves the same arrays on any thread count: each
  // triangle's work writes its own slots, and the one serial pass (the counting sort into the
  // cells) goes in a fixed order.
  std::vector<uint8_t> flat(tris.size());  // has a plan: a vertical ray may meet it
  tbb::parallel_for(tbb::blocked_range<size_t>(0, tris.size(), 4096), [&](const auto& r) {
    for (size_t t = r.begin(); t < r.end(); ++t) {
      const Vec3 &a = verts[tris[t][0]], &b = verts[tris[t][1]], &c = verts[tris[t][2]];
      flat[t] = orient(a, b, c.x, c.y) != 0;  // vertical (or degenerate): never met
    }
  });
  std::vector<uint32_t> kept;
  for (uint32_t t = 0; t < tris.size(); ++t)
    if (flat[t]) kept.push_back(t);
  indexed_ = kept.size();
  if (kept.empty()) return;
  plans_.resize(kept.size());
  tbb::parallel_for(tbb::blocked_range<size_t>(0, kept.size(), 4096), [&](const auto& r) {
    for (size_t k = r.begin(); k < r.end(); ++k) {
      const uint32_t t = kept[k];
      const Vec3 &a = verts[tris[t][0]], &b = verts[tris[t][1]], &c = verts[tris[t][2]];
      Plan& pl = plans_[k];
      pl.prim = t;
      pl.z = {a.z, b.z, c.z};
      pl.zmin = std::min({a.z, b.z, c.z});
      pl.edge[0] = edgeLine(verts, tris[t][1], tris[t][2]);
      pl.edge[1] = edgeLine(verts, tris[t][2], tris[t][0]);
      pl.edge[2] = edgeLine(verts, tris[t][0], tris[t][1]);
    }
  });
  double x1 = verts[tris[kept[0]][0]].x, y1 = verts[tris[kept[0]][0]].y;
  x0_ = x1;
  y0_ = y1;
  for (uint32_t t : kept)
    for (uint32_t v : tris[t]) {
      x0_ = std::min(x0_, verts[v].x);
      x1 = std::max(x1, verts[v].x);
      y0_ = std::min(y0_, verts[v].y);
      y1 = std::max(y1, verts[v].y);
    }
  // About one triangle to a grid cell, the cells about square.
  const double w = std::max(x1 - x0_, 1e-9), h = std::max(y1 - y0_, 1e-9);
  const double cells = double(kept.size());
  nx_ = std::clamp(int(std::ceil(std::sqrt(cells * w / h))), 1, 4096);
  ny_ = std::clamp(int(std::ceil(cells / nx_)), 1, 4096);
  inv_cell_x_ = nx_ / w;
  inv_cell_y_ = ny_ / h;
  // The plans in the order of the grid cell their first corner lies in (then by index), so that
  // a cell's triangles, and its neighbours', lie together in memory: the lookups of a trace go
  // cell by cell over the plan, and sorted by height they met a cache miss per triangle.
  auto cellOf = [&](const Plan& pl) {
    const Vec3& a = verts[tris[pl.prim][0]];
    const int i = std::clamp(int((a.x - x0_) * inv_cell_x_), 0, nx_ - 1);
    const int j = std::clamp(int((a.y - y0_) * inv_cell_y_), 0, ny_ - 1);
    return std::pair(size_t(j) * nx_ + i, pl.prim);
  };
  tbb::parallel_sort(plans_.begin(), plans_.end(),
                     [&](const Plan& a, const Plan& b) { return cellOf(a) < cellOf(b); });
  fillCells(verts, tris);
}

void VerticalHits::fillCells(const std::vector<Vec3>& verts,
                             const std::vector<std::array<uint32_t, 3>>& tris) {
  // Every triangle in the cells its plan overlaps: per grid row, the columns that the
  // triangle clipped to the row's band spans (a long thin triangle across the plan, as a flat
  // back face's fan has, then sits in the few cells it crosses, not in its whole box).
  const double ex = 1e-3 / inv_cell_x_, ey = 1e-3 / inv_cell_y_;  // slack: a thousandth of a cell
  auto forCells = [&](const Plan& pl, auto&& add) {
    const auto& tri = tris[pl.prim];
    const Vec3* p[3] = {&verts[tri[0]], &verts[tri[1]], &verts[tri[2]]};
    const double ylo = std::min({p[0]->y, p[1]->y, p[2]->y});
    const double yhi = std::max({p[0]->y, p[1]->y, p[2]->y});
    const int j0 = std::clamp(int((ylo - ey - y0_) * inv_cell_y_), 0, ny_ - 1);
    const int j1 = std::clamp(int((yhi + ey - y0_) * inv_cell_y_), 0, ny_ - 1);
    for (int j = j0; j <= j1; ++j) {
      const double ya = std::max(ylo, y0_ + j / inv_cell_y_ - ey);
      const double yb = std::min(yhi, y0_ + (j + 1) / inv_cell_y_ + ey);
      double xa = INFINITY, xb = -INFINITY;
      for (int k = 0; k < 3; ++k) {
        const Vec3 &a = *p[k], &b = *p[(k + 1) % 3];
        if (a.y >= ya && a.y <= yb) {
          xa = std::min(xa, a.x);
          xb = std::max(xb, a.x);
        }
        for (const double yl : {ya, yb})
          if ((a.y - yl) * (b.y - yl) < 0) {
            const double x = a.x + (b.x - a.x) * (yl - a.y) / (b.y - a.y);
            xa = std::min(xa, x);
            xb = std::max(xb, x);
          }
      }
      if (!(xa <= xb)) continue;
      // With slack on every side: the band's ends are rounded, and the lookup's cell too.
      const int i0 = std::clamp(int((xa - ex - x0_) * inv_cell_x_), 0, nx_ - 1);
      const int i1 = std::clamp(int((xb + ex - x0_) * inv_cell_x_), 0, nx_ - 1);
      for (int i = i0; i <= i1; ++i) add(uint32_t(size_t(j) * nx_ + i));
    }
  };
  // Each triangle's cells into its own slots of one array, then a counting sort by cell.
  std::vector<uint32_t> start(plans_.size() + 1, 0);
  tbb::parallel_for(tbb::blocked_range<size_t>(0, plans_.size(), 4096), [&](const auto& r) {
    for (size_t k = r.begin(); k < r.end(); ++k) {
      uint32_t n = 0;
      forCells(plans_[k], [&](uint32_t) { ++n; });
      start[k + 1] = n;
    }
  });
  for (size_t k = 1; k < start.size(); ++k) start[k] += start[k - 1];
  std::vector<uint32_t> cell_of(start.back());
  tbb::parallel_for(tbb::blocked_range<size_t>(0, plans_.size(), 4096), [&](const auto& r) {
    for (size_t k = r.begin(); k < r.end(); ++k) {
      uint32_t at = start[k];
      forCells(plans_[k], [&](uint32_t cell) { cell_of[at++] = cell; });
    }
  });
  first_.assign(size_t(nx_) * ny_ + 1, 0);
  for (uint32_t cell : cell_of) ++first_[cell + 1];
  for (size_t k = 1; k < first_.size(); ++k) first_[k] += first_[k - 1];
  list_.resize(first_.back());
  std::vector<uint32_t> fill(first_.begin(), first_.end() - 1);
  for (uint32_t k = 0; k < plans_.size(); ++k)
    for (uint32_t e = start[k]; e < start[k + 1]; ++e) list_[fill[cell_of[e]]++] = k;
  // Every cell's triangles lowest first (then by index): a ray going up stops at the first
  // triangle lower than its best hit so far.
  tbb::parallel_for(tbb::blocked_range<size_t>(0, size_t(nx_) * ny_, 1024), [&](const auto& r) {
    for (size_t cell = r.begin(); cell < r.end(); ++cell)
      std::sort(list_.begin() + first_[cell], list_.begin() + first_[cell + 1],
                [&](uint32_t a, uint32_t b) {
                  return std::pair(plans_[a].zmin, plans_[a].prim) <
                         std::pair(plans_[b].zmin, plans_[b].prim);
                });
  });
}

bool VerticalHits::nearest(double x, double y, double z, bool up, Hit& hit) const {
  if (list_.empty()) return false;
  const double fx = (x - x0_) * inv_cell_x_, fy = (y - y0_) * inv_cell_y_;
  if (!(fx >= 0 && fy >= 0 && fx <= nx_ && fy <= ny_)) return false;  // off the plan (or NaN)
  const int i = std::min(int(fx), nx_ - 1), j = std::min(int(fy), ny_ - 1);
  const size_t cell = size_t(j) * nx_ + i;
  bool found = false;
  for (uint32_t k = first_[cell]; k < first_[cell + 1]; ++k) {
    const Plan& pl = plans_[list_[k]];
    if (up && found && pl.zmin - z >= hit.t) break;  // this one and all after lie higher
    // e_k: the line of the edge opposite vertex k, positive inside a counter-clockwise plan.
    double e[3];
    for (int m = 0; m < 3; ++m) e[m] = pl.edge[m][0] * x + pl.edge[m][1] * y + pl.edge[m][2];
    const bool inside =
        (e[0] >= 0 && e[1] >= 0 && e[2] >= 0) || (e[0] <= 0 && e[1] <= 0 && e[2] <= 0);
    const double sum = e[0] + e[1] + e[2];
    if (!inside || sum == 0) continue;
    const double u = e[1] / sum, v = e[2] / sum;
    const double zt = pl.z[0] * (1 - u - v) + pl.z[1] * u + pl.z[2] * v;
    const double dist = up ? zt - z : z - zt;
    if (!(dist > 0) || (found && dist >= hit.t)) continue;  // behind, or not nearer
    hit = {pl.prim, dist, u, v};
    found = true;
  }
  return found;
}

}  // namespace caustica
