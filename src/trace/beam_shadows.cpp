#include "trace/beam_shadows.h"

#include <algorithm>
#include <cmath>

namespace caustica {
namespace {

double cross2(const BeamShadows::Point& a, const BeamShadows::Point& b,
              const BeamShadows::Point& c) {
  return (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
}

double areaOf(const BeamShadows::Piece& p) {
  double twice = 0;
  for (int i = 0; i < p.n; ++i) {
    const BeamShadows::Point &a = p.p[i], &b = p.p[(i + 1) % p.n];
    twice += a.x * b.y - b.x * a.y;
  }
  return 0.5 * twice;
}

/// Corners closer than this (mm) are one: the cuts of a corner by lines through it.
constexpr double kSamePoint = 1e-12;

bool same(const BeamShadows::Point& a, const BeamShadows::Point& b) {
  return std::abs(a.x - b.x) <= kSamePoint && std::abs(a.y - b.y) <= kSamePoint;
}

void append(BeamShadows::Piece& piece, const BeamShadows::Point& p) {
  if (piece.n == 0 || !same(piece.p[piece.n - 1], p)) piece.p[piece.n++] = p;
}

/// Sutherland-Hodgman against the line a -> b at once: the part of `in` on its right into
/// `out`, the part on its left into `in` (a piece wholly on one side is moved, not clipped);
/// false when a part would exceed its capacity.
bool splitBy(BeamShadows::Piece& in, const BeamShadows::Point& a, const BeamShadows::Point& b,
             BeamShadows::Piece& out) {
  using Piece = BeamShadows::Piece;
  double side[Piece::kMax];
  bool any_left = false, any_right = false;
  for (int i = 0; i < in.n; ++i) {
    side[i] = cross2(a, b, in.p[i]);
    any_left |= side[i] > 0;
    any_right |= side[i] < 0;
  }
  if (!any_right) {  // nothing on the right
    out.n = 0;
    return true;
  }
  if (!any_left) {
    out = in;
    in.n = 0;
    return true;
  }
  Piece left;
  left.n = out.n = 0;
  for (int i = 0; i < in.n; ++i) {
    const int j = (i + 1) % in.n;
    const BeamShadows::Point &p = in.p[i], &q = in.p[j];
    const double sp = side[i], sq = side[j];
    if (left.n + 2 > Piece::kMax || out.n + 2 > Piece::kMax) return false;
    if (sp >= 0) append(left, p);
    if (sp <= 0) append(out, p);
    if ((sp > 0 && sq < 0) || (sp < 0 && sq > 0)) {
      const double f = sp / (sp - sq);
      const BeamShadows::Point x{p.x + f * (q.x - p.x), p.y + f * (q.y - p.y)};
      append(left, x);
      append(out, x);
    }
  }
  for (Piece* piece : {&left, &out})  // the last corner may repeat the first
    if (piece->n > 1 && same(piece->p[piece->n - 1], piece->p[0])) --piece->n;
  in = left;
  return true;
}

constexpr size_t kMaxPieces = 64;
constexpr double kMinRise = 1e-5;  ///< mm

}  // namespace

BeamShadows::BeamShadows(const std::vector<Vec3>& verts,
                         const std::vector<std::array<uint32_t, 3>>& tris,
                         const std::vector<Face>& kind, double reach)
    : verts_(verts), tris_(tris), reach_(reach) {
  std::vector<float> zmax(tris.size());
  // A solid's walls (and sides) stand in the beams' way; a ray that passes over a wall's top
  // and meets the facet behind it is left to the rays. An open sheet of facets has no walls:
  // there its taller facets are what a beam meets.
  const bool walls = std::find(kind.begin(), kind.end(), Face::Wall) != kind.end();
  std::vector<uint8_t> held(tris.size());
  for (size_t t = 0; t < tris.size(); ++t)
    held[t] = kind[t] == Face::Side || kind[t] == (walls ? Face::Wall : Face::Front);
  double lo_x = INFINITY, lo_y = INFINITY, hi_x = -INFINITY, hi_y = -INFINITY;
  size_t count = 0;
  for (size_t t = 0; t < tris.size(); ++t) {
    double z = -INFINITY;
    for (uint32_t v : tris[t]) {
      z = std::max(z, verts[v].z);
      top_ = std::max(top_, verts[v].z);
      if (!held[t]) continue;
      lo_x = std::min(lo_x, verts[v].x), hi_x = std::max(hi_x, verts[v].x);
      lo_y = std::min(lo_y, verts[v].y), hi_y = std::max(hi_y, verts[v].y);
    }
    zmax[t] = float(z);
    count += held[t];
  }
  if (count == 0) return;
  // About four triangles to a grid cell.
  const double w = std::max(hi_x - lo_x, 1e-9), h = std::max(hi_y - lo_y, 1e-9);
  const double cell = std::sqrt(w * h / std::max<double>(1, count / 4));
  inv_cell_ = 1.0 / cell;
  nx_ = std::clamp(int(std::ceil(w * inv_cell_)), 1, 4096);
  ny_ = std::clamp(int(std::ceil(h * inv_cell_)), 1, 4096);
  inv_cell_ = std::min(nx_ / w, ny_ / h);
  x0_ = lo_x, y0_ = lo_y;
  auto entry = [&](size_t t) {
    Entry e{uint32_t(t), zmax[t], INFINITY, INFINITY, -INFINITY, -INFINITY};
    for (uint32_t v : tris[t]) {
      e.x0 = std::min(e.x0, float(verts[v].x)), e.x1 = std::max(e.x1, float(verts[v].x));
      e.y0 = std::min(e.y0, float(verts[v].y)), e.y1 = std::max(e.y1, float(verts[v].y));
    }
    return e;
  };
  auto cells = [&](size_t t, auto&& f) {
    const Entry e = entry(t);
    const double bx0 = e.x0, bx1 = e.x1, by0 = e.y0, by1 = e.y1;
    const int i0 = std::clamp(int((bx0 - x0_) * inv_cell_), 0, nx_ - 1);
    const int i1 = std::clamp(int((bx1 - x0_) * inv_cell_), 0, nx_ - 1);
    const int j0 = std::clamp(int((by0 - y0_) * inv_cell_), 0, ny_ - 1);
    const int j1 = std::clamp(int((by1 - y0_) * inv_cell_), 0, ny_ - 1);
    for (int j = j0; j <= j1; ++j)
      for (int i = i0; i <= i1; ++i) f(size_t(j) * nx_ + i);
  };
  first_.assign(size_t(nx_) * ny_ + 1, 0);
  for (size_t t = 0; t < tris.size(); ++t)
    if (held[t]) cells(t, [&](size_t c) { ++first_[c + 1]; });
  for (size_t c = 1; c < first_.size(); ++c) first_[c] += first_[c - 1];
  list_.resize(first_.back());
  cell_top_.assign(size_t(nx_) * ny_, -INFINITY);
  std::vector<uint32_t> fill(first_.begin(), first_.end() - 1);
  for (size_t t = 0; t < tris.size(); ++t)
    if (held[t])
      cells(t, [&](size_t c) {
        list_[fill[c]++] = entry(t);
        cell_top_[c] = std::max(cell_top_[c], zmax[t]);
      });
}

BeamShadows::Scratch BeamShadows::scratch() const {
  Scratch s;
  s.stamp.assign(tris_.size(), 0);
  return s;
}

bool BeamShadows::shadowOf(uint32_t o, const Vec3& a, const Vec3& n, const Vec3& d,
                           Piece& shadow) const {
  std::array<Vec3, 4> poly;
  int np = 0;
  const auto& tri = tris_[o];
  const std::array<Vec3, 3> v{verts_[tri[0]], verts_[tri[1]], verts_[tri[2]]};
  // Nothing that rises less than float32's rounding of the coordinates above t's plane (t's
  // coplanar neighbours) is taken for an occluder; the rays take back what such a sliver
  // intercepts.
  std::array<double, 3> h;
  for (int i = 0; i < 3; ++i) h[i] = dot(n, v[i] - a);
  if (!(std::max({h[0], h[1], h[2]}) > kMinRise)) return false;
  for (int i = 0; i < 3; ++i) {
    const Vec3 &p = v[i], &q = v[(i + 1) % 3];
    const double hp = h[i], hq = h[(i + 1) % 3];
    if (hp >= 0) poly[np++] = p;
    if ((hp >= 0) != (hq >= 0)) poly[np++] = p + (q - p) * (hp / (hp - hq));
  }
  const double nd = dot(n, d);
  shadow.n = np;
  for (int i = 0; i < np; ++i) {
    const Vec3 s = poly[i] - d * (dot(n, poly[i] - a) / nd);
    shadow.p[i] = {s.x, s.y};
  }
  const double area = areaOf(shadow);
  if (area < 0) std::reverse(shadow.p, shadow.p + np);
  return std::abs(area) > 0;
}

namespace {

struct Bounds {
  double x0 = INFINITY, y0 = INFINITY, x1 = -INFINITY, y1 = -INFINITY;
  explicit Bounds(const BeamShadows::Piece& p) {
    for (int v = 0; v < p.n; ++v) {
      x0 = std::min(x0, p.p[v].x), x1 = std::max(x1, p.p[v].x);
      y0 = std::min(y0, p.p[v].y), y1 = std::max(y1, p.p[v].y);
    }
  }
  bool apart(const Bounds& o) const { return o.x0 >= x1 || o.x1 <= x0 || o.y0 >= y1 || o.y1 <= y0; }
};

/// Whether convex `shadow` lies wholly outside one of the triangle's edges (counter-clockwise).
bool outsideAnEdge(const BeamShadows::Piece& triangle, const BeamShadows::Piece& shadow) {
  for (int e = 0; e < 3; ++e) {
    bool outside = true;
    for (int v = 0; v < shadow.n && outside; ++v)
      outside = cross2(triangle.p[e], triangle.p[(e + 1) % 3], shadow.p[v]) <= 0;
    if (outside) return true;
  }
  return false;
}

}  // namespace

int BeamShadows::cut(Scratch& s, const Piece& shadow, double tiny) {
  const Bounds sb(shadow);
  double removed = 0;
  s.next.clear();
  s.cut.clear();
  Piece rest, out;
  for (const Piece& p : s.pieces) {
    if (Bounds(p).apart(sb)) {
      s.next.push_back(p);
      continue;
    }
    // Its parts outside each of the shadow's edges in turn are kept; what remains inside them
    // all is the shadow's.
    rest = p;
    const double before = areaOf(p);
    double kept = 0;
    for (int e = 0; e < shadow.n && rest.n >= 3; ++e) {
      if (!splitBy(rest, shadow.p[e], shadow.p[(e + 1) % shadow.n], out)) return -1;
      const double ao = out.n >= 3 ? areaOf(out) : 0;
      if (ao > tiny) {
        s.next.push_back(out);
        kept += ao;
      }
    }
    if (rest.n >= 3 && areaOf(rest) > tiny) s.cut.push_back(rest);
    removed += before - kept;
  }
  if (!(removed > tiny)) return 0;  // the shadow missed every piece
  if (s.next.size() > kMaxPieces) return -1;
  s.pieces.swap(s.next);
  s.shadowed.insert(s.shadowed.end(), s.cut.begin(), s.cut.end());
  return 1;
}

BeamShadows::Reach BeamShadows::reachOf(const Vec3& lo, const Vec3& hi, const Vec3& d) const {
  // A ray from the triangle rises as it goes: it meets nothing above the top of the mesh, and
  // nothing above the top of the grid cells it has crossed (twice shortened to those).
  Reach r;
  const double dxy = std::hypot(d.x, d.y);
  r.rise_per_mm = dxy > 0 ? d.z / dxy : INFINITY;
  auto cover = [&](double run) {
    const double ux = dxy > 0 ? d.x / dxy * run : 0, uy = dxy > 0 ? d.y / dxy * run : 0;
    const double margin = 1e-6 * (1 + std::max(std::abs(lo.x), std::abs(lo.y)));  // float32
    r.x0 = lo.x + std::min(0.0, ux) - margin, r.x1 = hi.x + std::max(0.0, ux) + margin;
    r.y0 = lo.y + std::min(0.0, uy) - margin, r.y1 = hi.y + std::max(0.0, uy) + margin;
    r.i0 = std::clamp(int(std::floor((r.x0 - x0_) * inv_cell_)), 0, nx_ - 1);
    r.i1 = std::clamp(int(std::floor((r.x1 - x0_) * inv_cell_)), 0, nx_ - 1);
    r.j0 = std::clamp(int(std::floor((r.y0 - y0_) * inv_cell_)), 0, ny_ - 1);
    r.j1 = std::clamp(int(std::floor((r.y1 - y0_) * inv_cell_)), 0, ny_ - 1);
  };
  double run = dxy > 0 ? std::min(reach_, (top_ - lo.z) / r.rise_per_mm) : 0;
  for (int pass = 0; pass < 2 && run > 0; ++pass) {
    cover(run);
    double high = -INFINITY;
    for (int j = r.j0; j <= r.j1; ++j)
      for (int i = r.i0; i <= r.i1; ++i)
        high = std::max(high, double(cell_top_[size_t(j) * nx_ + i]));
    run = std::min(run, std::max(0.0, high - lo.z) / r.rise_per_mm);
  }
  cover(run);
  return r;
}

bool BeamShadows::shadows(uint32_t t, const Vec3& d, Scratch& s, std::vector<uint32_t>& occluders,
                          bool more) const {
  occluders.clear();
  const auto& tri = tris_[t];
  const Vec3 &a = verts_[tri[0]], &b = verts_[tri[1]], &c = verts_[tri[2]];
  Vec3 n = normalize(cross(b - a, c - a));
  if (dot(n, d) < 0) n = -n;
  Piece whole;
  whole.n = 3;
  whole.p[0] = {a.x, a.y}, whole.p[1] = {b.x, b.y}, whole.p[2] = {c.x, c.y};
  const double area = areaOf(whole);
  if (area < 0) std::swap(whole.p[1], whole.p[2]);
  if (!more) {
    s.pieces.assign(1, whole);
    s.shadowed.clear();
  }
  if (nx_ == 0 || !(dot(n, d) > 1e-9) || !(std::abs(area) > 0)) return true;
  const double tiny = 1e-12 * std::abs(area);
  const Vec3 lo{std::min({a.x, b.x, c.x}), std::min({a.y, b.y, c.y}), std::min({a.z, b.z, c.z})};
  const Vec3 hi{std::max({a.x, b.x, c.x}), std::max({a.y, b.y, c.y}), 0};
  const Reach r = reachOf(lo, hi, d);
  if (++s.query == 0) {  // the stamps wrapped: start them again
    std::fill(s.stamp.begin(), s.stamp.end(), 0);
    s.query = 1;
  }
  const Bounds tb(whole);
  Piece shadow;
  for (int j = r.j0; j <= r.j1; ++j)
    for (int i = r.i0; i <= r.i1; ++i) {
      const size_t cell = size_t(j) * nx_ + i;
      for (uint32_t k = first_[cell]; k < first_[cell + 1]; ++k) {
        const Entry& e = list_[k];
        if (e.x0 > r.x1 || e.x1 < r.x0 || e.y0 > r.y1 || e.y1 < r.y0) continue;
        // It must stand higher than a ray from t has risen where it first reaches its plan.
        const double gx = std::max({0.0, e.x0 - hi.x, lo.x - e.x1});
        const double gy = std::max({0.0, e.y0 - hi.y, lo.y - e.y1});
        const double gap = gx > 0 || gy > 0 ? std::sqrt(gx * gx + gy * gy) * r.rise_per_mm : 0;
        if (!(e.zmax > lo.z + gap)) continue;
        // Wholly behind t along the beam's run in plan (exact: float32 coordinates both): a ray
        // from t moves away from it, and its shadow would fall outside t. Half the walls
        // around a facet; the single star's 256^2 traces 4% faster, the same images.
        if ((d.x > 0 && e.x1 <= lo.x) || (d.x < 0 && e.x0 >= hi.x) || (d.y > 0 && e.y1 <= lo.y) ||
            (d.y < 0 && e.y0 >= hi.y))
          continue;
        if (e.prim == t || s.stamp[e.prim] == s.query) continue;
        s.stamp[e.prim] = s.query;
        if (!shadowOf(e.prim, a, n, d, shadow) || Bounds(shadow).apart(tb) ||
            outsideAnEdge(whole, shadow))
          continue;
        const int cut_it = cut(s, shadow, tiny);
        if (cut_it < 0) {  // more pieces than kept exactly: the rays take the whole triangle
          occluders.clear();
          s.shadowed.clear();
          return false;
        }
        if (cut_it > 0) occluders.push_back(e.prim);
      }
    }
  return true;
}

bool BeamShadows::meets(uint32_t t, const Vec3& o, const Vec3& d) const {
  const auto& tri = tris_[t];
  const Vec3 &a = verts_[tri[0]], &b = verts_[tri[1]], &c = verts_[tri[2]];
  const Vec3 e1 = b - a, e2 = c - a, p = cross(d, e2);
  const double det = dot(e1, p);
  if (det == 0) return false;
  const double inv = 1.0 / det;
  const Vec3 s = o - a;
  const double u = dot(s, p) * inv;
  if (u < 0 || u > 1) return false;
  const Vec3 q = cross(s, e1);
  const double v = dot(d, q) * inv;
  if (v < 0 || u + v > 1) return false;
  return dot(e2, q) * inv > 0;
}

}  // namespace caustica
