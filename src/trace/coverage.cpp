#include "trace/coverage.h"

#include <algorithm>
#include <array>
#include <cmath>

namespace caustica {
namespace {

/// A convex polygon of at most a triangle clipped by four half-planes (3 + 4 vertices).
struct Poly {
  std::array<Vec2, 8> v;
  int n = 0;
};

/// Sutherland-Hodgman against one axis-aligned half-plane: keeps coordinate `axis` (0: x,
/// 1: y) >= bound when `keep_above`, else <= bound.
Poly clip(const Poly& p, int axis, double bound, bool keep_above) {
  Poly out;
  auto coord = [axis](const Vec2& q) { return axis == 0 ? q.x : q.y; };
  auto inside = [&](const Vec2& q) { return keep_above ? coord(q) >= bound : coord(q) <= bound; };
  for (int i = 0; i < p.n; ++i) {
    const Vec2& s = p.v[i];
    const Vec2& e = p.v[(i + 1) % p.n];
    const bool si = inside(s), ei = inside(e);
    if (si != ei) {
      const double t = (bound - coord(s)) / (coord(e) - coord(s));
      Vec2 x{s.x + t * (e.x - s.x), s.y + t * (e.y - s.y)};
      if (axis == 0)
        x.x = bound;
      else
        x.y = bound;
      out.v[out.n++] = x;
    }
    if (ei) out.v[out.n++] = e;
  }
  return out;
}

double area(const Poly& p) {
  double a = 0;
  for (int i = 0; i < p.n; ++i) {
    const Vec2& s = p.v[i];
    const Vec2& e = p.v[(i + 1) % p.n];
    a += s.x * e.y - e.x * s.y;
  }
  return 0.5 * std::abs(a);
}

}  // namespace

double triangleArea(const Vec2& a, const Vec2& b, const Vec2& c) {
  return 0.5 * std::abs((b.x - a.x) * (c.y - a.y) - (c.x - a.x) * (b.y - a.y));
}

void pixelCoverage(const Vec2& a, const Vec2& b, const Vec2& c, int res_x, int res_y,
                   const std::function<void(int, int, double)>& add) {
  if (!(std::isfinite(a.x) && std::isfinite(a.y) && std::isfinite(b.x) && std::isfinite(b.y) &&
        std::isfinite(c.x) && std::isfinite(c.y)))
    return;
  const double y_lo = std::min({a.y, b.y, c.y}), y_hi = std::max({a.y, b.y, c.y});
  const double x_lo = std::min({a.x, b.x, c.x}), x_hi = std::max({a.x, b.x, c.x});
  // A triangle inside one pixel (a small facet's beam, a milled sub-facet's): all of it there.
  if (std::floor(x_lo) == std::floor(x_hi) && std::floor(y_lo) == std::floor(y_hi)) {
    const double col = std::floor(x_lo), row = std::floor(y_lo);
    const double s = triangleArea(a, b, c);
    if (col >= 0 && col < res_x && row >= 0 && row < res_y && s > 0) add(int(col), int(row), s);
    return;
  }
  const int r0 = std::max(0, int(std::floor(y_lo))),
            r1 = std::min(res_y - 1, int(std::floor(y_hi)));
  const bool one_row = std::floor(y_lo) == std::floor(y_hi);
  Poly tri;
  tri.v[0] = a;
  tri.v[1] = b;
  tri.v[2] = c;
  tri.n = 3;
  for (int r = r0; r <= r1; ++r) {
    // Within one row, the row's bounds cut nothing.
    Poly strip = one_row ? tri : clip(clip(tri, 1, r, true), 1, r + 1, false);
    if (strip.n < 3) continue;
    double x_lo = strip.v[0].x, x_hi = strip.v[0].x;
    for (int i = 1; i < strip.n; ++i) {
      x_lo = std::min(x_lo, strip.v[i].x);
      x_hi = std::max(x_hi, strip.v[i].x);
    }
    const int c0 = std::max(0, int(std::floor(x_lo)));
    const int c1 = std::min(res_x - 1, int(std::floor(x_hi)));
    for (int col = c0; col <= c1; ++col) {
      const Poly px = clip(clip(strip, 0, col, true), 0, col + 1, false);
      if (px.n < 3) continue;
      const double s = area(px);
      if (s > 0) add(col, r, s);
    }
  }
}

}  // namespace caustica
