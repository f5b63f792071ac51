// Construction of the closed solid. Vocabulary:
//  - grid point (gi, gj): a corner of the cell grid, gi in [0, nx], gj in [0, ny];
//  - column: the vertical line through a grid point; its vertices are the distinct heights of
//    the facet corners that meet there (and z = 0 on the object's border);
//  - edge: a grid segment between two grid points; a wall fills the gap between the height
//    profiles of the two cells beside it (or between one cell and z = 0 on the border);
//  - profile: a cell's height along one of its sides, piecewise linear in t (distance from the
//    side's first grid point), with knots at the corners and at notch points.
// Every decision (equal, above, crossing) compares heights with one tolerance: 2^-22 of the
// largest height (2 to 4 float32 steps at it), so that rounding to float32 for STL cannot merge
// or fold anything, or SolidOptions::merge_fraction of a cell when larger (walls thinner than
// that would be slivers);
// positions along a side closer than 64 float32 steps at the object's size are one.
#include "geometry/solid.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <map>

#include "core/error.h"
#include "geometry/outline_clip.h"
#include "geometry/planar_regions.h"

namespace caustica {
namespace {

/// Heights closer than 2^this times the largest height are one (SolidBuilder::tol_z_).
constexpr int kHeightToleranceExponent = -22;

enum class Kind : uint8_t { Corner, NotchPoint, NotchCorner, Inserted };

struct LoopEntry {
  uint32_t v;
  Kind kind;
};

/// A cell's height along one side: knots at t ascending, the first at 0 and the last at the
/// side's length (its two corners), and at most two notch points between.
struct Profile {
  std::array<double, 4> t, z;
  std::array<Kind, 4> kind;
  int n = 0;
  void push(double tt, double zz, Kind k) {
    t[n] = tt;
    z[n] = zz;
    kind[n] = k;
    ++n;
  }
  double front() const { return z[0]; }
  double back() const { return z[n - 1]; }
  double at(double tt) const {
    if (tt <= t[0]) return z[0];
    if (tt >= t[n - 1]) return z[n - 1];
    size_t k = std::upper_bound(t.begin(), t.begin() + n, tt) - t.begin();
    const double s = (tt - t[k - 1]) / (t[k] - t[k - 1]);
    return z[k - 1] + s * (z[k] - z[k - 1]);
  }
};

/// A run of entries in a flat pool.
struct Span {
  uint32_t begin = 0, size = 0;
};

class SolidBuilder {
 public:
  SolidBuilder(const FacetField& f, const SolidOptions& o) : f_(f), opts_(o) {
    const double scale = std::max({f.width, f.height, maxAbsHeight()});
    const double cell = f.minSide();
    // Positions along a side: 64 float32 steps at the largest coordinate. Heights: 2^-22 of
    // the largest height, or the merge size when larger: two heights further apart than 2
    // float32 steps round to two floats, in the same order (rounding is monotonic), so
    // rounding neither merges nor folds what the builder kept apart. A fixed size would tilt
    // the facets of finer grids more (1.5e-4 mm at a 40 mm object tilted 256^2 cells by up to
    // 1e-3 rad, half a pixel at 200 mm), and so did 16 float32 steps where the design is exact:
    // corners merged to their mean within 6.1e-6 mm tilted the mirror example's 256^2 facets
    // by up to 4e-5 rad, beams moved by up to 0.12 px, stl 0.0147 against 0.0121 at its facets.
    tol_ = std::ldexp(scale, -18);
    tol_z_ =
        std::max(std::ldexp(maxAbsHeight(), kHeightToleranceExponent), opts_.merge_fraction * cell);
    delta_ = std::max(opts_.notch_fraction * cell, 16 * std::max(tol_, tol_z_));
    CAUSTICA_CHECK(delta_ <= 0.25 * cell, "cells too small for float32 at this object size");
  }

  TriMesh build(SolidStats* stats) {
    cornerHeights();
    resolveSaddles();
    buildColumns();
    side_.assign(f_.cells() * 4, {});
    side_pool_.clear();
    side_pool_.reserve(f_.cells() * 4 * 3);
    for (int gj = 0; gj <= f_.ny; ++gj)
      for (int gi = 0; gi < f_.nx; ++gi) horizontalEdge(gi, gj);
    for (int gi = 0; gi <= f_.nx; ++gi)
      for (int gj = 0; gj < f_.ny; ++gj) verticalEdge(gi, gj);
    for (size_t c = 0; c < f_.cells(); ++c) cellTop(c);
    bottom();
    if (stats) {
      stats_.mean_step = step_count_ ? step_sum_ / double(step_count_) : 0.0;
      stats_.merge_mm = tol_z_;
      *stats = stats_;
    }
    return std::move(mesh_);
  }

 private:
  // Corner index of a cell: 0 = (x0, y0), 1 = (x1, y0), 2 = (x1, y1), 3 = (x0, y1).
  static constexpr int kCornerDi[4] = {0, 1, 1, 0};
  static constexpr int kCornerDj[4] = {0, 0, 1, 1};

  double maxAbsHeight() const {
    double m = 0;
    for (size_t c = 0; c < f_.cells(); ++c) m = std::max(m, std::abs(f_.z0[c]));
    return m;
  }
  size_t cellIndex(int i, int j) const { return size_t(j) * f_.nx + i; }
  size_t gridIndex(int gi, int gj) const { return size_t(gj) * (f_.nx + 1) + gi; }
  double& corner(size_t c, int k) { return corner_[4 * c + k]; }

  void cornerHeights() {
    corner_.resize(4 * f_.cells());
    notched_.assign(4 * f_.cells(), false);
    for (int j = 0; j < f_.ny; ++j)
      for (int i = 0; i < f_.nx; ++i) {
        const size_t c = cellIndex(i, j);
        for (int k = 0; k < 4; ++k) {
          const double x = f_.xEdge(i + kCornerDi[k]), y = f_.yEdge(j + kCornerDj[k]);
          corner(c, k) = f_.zAt(c, x, y);
          CAUSTICA_CHECK(corner(c, k) > 0 && std::isfinite(corner(c, k)),
                         "facet corner at or below the back face");
        }
      }
    // Heights at one grid point that follow each other within the tolerance become one height,
    // their mean: each corner moves half as far as it would to the lowest, and so tilts its
    // facet half as much.
    forEachGridPoint([&](int, int, std::vector<std::pair<size_t, int>>& inc) {
      std::sort(inc.begin(), inc.end(), [&](auto& p, auto& q) {
        return corner(p.first, p.second) < corner(q.first, q.second);
      });
      for (size_t a = 0, b; a < inc.size(); a = b) {
        double sum = corner(inc[a].first, inc[a].second);
        for (b = a + 1; b < inc.size(); ++b) {
          const double h = corner(inc[b].first, inc[b].second);
          if (h - corner(inc[b - 1].first, inc[b - 1].second) > tol_z_) break;
          sum += h;
        }
        const double mean = sum / double(b - a);
        for (size_t k = a; k < b; ++k) corner(inc[k].first, inc[k].second) = mean;
      }
    });
  }

  /// Calls fn(gi, gj, incident) with the (cell, corner index) pairs meeting at each grid point.
  template <class Fn>
  void forEachGridPoint(Fn fn) {
    std::vector<std::pair<size_t, int>> inc;
    for (int gj = 0; gj <= f_.ny; ++gj)
      for (int gi = 0; gi <= f_.nx; ++gi) {
        inc.clear();
        // Cells around the point, in counter-clockwise order: SW, SE, NE, NW.
        const int ci[4] = {gi - 1, gi, gi, gi - 1}, cj[4] = {gj - 1, gj - 1, gj, gj};
        const int ck[4] = {2, 3, 0, 1};
        for (int q = 0; q < 4; ++q)
          if (ci[q] >= 0 && ci[q] < f_.nx && cj[q] >= 0 && cj[q] < f_.ny)
            inc.push_back({cellIndex(ci[q], cj[q]), ck[q]});
        fn(gi, gj, inc);
      }
  }

  void resolveSaddles() {
    forEachGridPoint([&](int, int, std::vector<std::pair<size_t, int>>& inc) {
      if (inc.size() != 4) return;
      double h[4];
      for (int q = 0; q < 4; ++q) h[q] = corner(inc[q].first, inc[q].second);
      for (int d = 0; d < 2; ++d) {
        // Diagonal pair (d, d+2) strictly above both of the other pair: the solid would touch
        // itself along the column between the two pairs.
        const int hi1 = d, hi2 = d + 2, lo1 = 1 - d, lo2 = 3 - d;
        const double low_top = std::max(h[lo1], h[lo2]);
        if (std::min(h[hi1], h[hi2]) > low_top) {
          const int q = h[hi1] <= h[hi2] ? hi1 : hi2;
          corner(inc[q].first, inc[q].second) = low_top;
          notched_[4 * inc[q].first + inc[q].second] = true;
          ++stats_.notches;
          return;
        }
      }
    });
  }

  uint32_t addVertex(const Vec3& p) {
    mesh_.vertices.push_back(p);
    return uint32_t(mesh_.vertices.size() - 1);
  }

  /// Each grid point's column, in grid order: its distinct heights ascending, each with its
  /// vertex (`column_` holds every column's run in `column_pool_`).
  void buildColumns() {
    const size_t points = size_t(f_.nx + 1) * (f_.ny + 1);
    column_.assign(points, {});
    column_pool_.clear();
    column_pool_.reserve(points * 2);
    double hs[5];
    forEachGridPoint([&](int gi, int gj, std::vector<std::pair<size_t, int>>& inc) {
      int n = 0;
      for (auto& [c, k] : inc) hs[n++] = corner(c, k);
      if (inc.size() < 4) hs[n++] = 0.0;  // the border: the back face's edge
      std::sort(hs, hs + n);
      n = int(std::unique(hs, hs + n) - hs);
      Span& col = column_[gridIndex(gi, gj)];
      col.begin = uint32_t(column_pool_.size());
      col.size = uint32_t(n);
      for (int k = 0; k < n; ++k)
        column_pool_.push_back({hs[k], addVertex({f_.xEdge(gi), f_.yEdge(gj), hs[k]})});
    });
  }

  const std::pair<double, uint32_t>* columnBegin(int gi, int gj) const {
    return column_pool_.data() + column_[gridIndex(gi, gj)].begin;
  }
  const std::pair<double, uint32_t>* columnEnd(int gi, int gj) const {
    const Span& col = column_[gridIndex(gi, gj)];
    return column_pool_.data() + col.begin + col.size;
  }

  uint32_t columnVertex(int gi, int gj, double z) const {
    for (auto it = columnBegin(gi, gj); it != columnEnd(gi, gj); ++it)
      if (it->first == z) return it->second;
    CAUSTICA_CHECK(false, "column height not found");
    return 0;
  }

  /// Appends to `loop` the column vertices strictly between heights za and zb at a grid point,
  /// ordered from za to zb.
  void appendColumnBetween(int gi, int gj, double za, double zb,
                           std::vector<LoopEntry>& loop) const {
    const auto *first = columnBegin(gi, gj), *last = columnEnd(gi, gj);
    if (za < zb) {
      for (auto it = first; it != last; ++it)
        if (it->first > za && it->first < zb) loop.push_back({it->second, Kind::Inserted});
    } else {
      for (auto it = last; it != first;) {
        --it;
        if (it->first < za && it->first > zb) loop.push_back({it->second, Kind::Inserted});
      }
    }
  }

  /// The profile of cell c along its side s (0 = south, 1 = east, 2 = north, 3 = west), t from
  /// the side's lower-left grid point. Notched corners start a linear ramp to the facet plane.
  Profile profile(size_t c, int s) const {
    const int i = int(c % f_.nx), j = int(c / f_.nx);
    // Corner indices at t = 0 and t = L for each side (sides run along +x or +y).
    static constexpr int k0[4] = {0, 1, 3, 0}, k1[4] = {1, 2, 2, 3};
    const bool along_x = s == 0 || s == 2;
    const double L = along_x ? f_.dxAt(i) : f_.dyAt(j);
    const double x0 = f_.xEdge(i + kCornerDi[k0[s]]), y0 = f_.yEdge(j + kCornerDj[k0[s]]);
    auto point = [&](double t) { return along_x ? std::pair{x0 + t, y0} : std::pair{x0, y0 + t}; };
    Profile p;
    p.push(0, corner_[4 * c + k0[s]], notched_[4 * c + k0[s]] ? Kind::NotchCorner : Kind::Corner);
    if (notched_[4 * c + k0[s]]) {
      auto [x, y] = point(delta_);
      p.push(delta_, f_.zAt(c, x, y), Kind::NotchPoint);
    }
    if (notched_[4 * c + k1[s]]) {
      auto [x, y] = point(L - delta_);
      p.push(L - delta_, f_.zAt(c, x, y), Kind::NotchPoint);
    }
    p.push(L, corner_[4 * c + k1[s]], notched_[4 * c + k1[s]] ? Kind::NotchCorner : Kind::Corner);
    return p;
  }

  static Profile flatProfile(double L) {
    Profile p;
    p.push(0, 0, Kind::Corner);
    p.push(L, 0, Kind::Corner);
    return p;
  }

  /// Emits a planar convex polygon (vertex loop, corners flagged) as triangles facing `out`.
  /// Loops whose sides carry extra collinear points are fanned from their centroid.
  void emitPolygon(const std::vector<LoopEntry>& loop, const Vec3& out, Face face) {
    // Drop repeated vertices (zero-height wall ends collapse that way).
    std::vector<LoopEntry>& clean = clean_;
    clean.clear();
    for (const LoopEntry& e : loop)
      if (clean.empty() || clean.back().v != e.v) clean.push_back(e);
    while (clean.size() > 1 && clean.front().v == clean.back().v) clean.pop_back();
    if (clean.size() < 3) return;
    auto orient = [&](uint32_t a, uint32_t b, uint32_t c) {
      const Vec3 n =
          cross(mesh_.vertices[b] - mesh_.vertices[a], mesh_.vertices[c] - mesh_.vertices[a]);
      if (dot(n, out) < 0) std::swap(b, c);
      mesh_.triangles.push_back({a, b, c});
      mesh_.faces.push_back(face);
      if (face == Face::Wall) ++stats_.walls_triangles;
    };
    size_t corners = 0;
    bool inserted = false;
    for (const LoopEntry& e : clean) {
      if (e.kind == Kind::Inserted)
        inserted = true;
      else
        ++corners;
    }
    if (!inserted) {
      for (size_t k = 1; k + 1 < clean.size(); ++k) orient(clean[0].v, clean[k].v, clean[k + 1].v);
      return;
    }
    Vec3 centre{0, 0, 0};
    for (const LoopEntry& e : clean)
      if (e.kind != Kind::Inserted) centre += mesh_.vertices[e.v];
    const uint32_t cv = addVertex(centre / double(corners));
    for (size_t k = 0; k < clean.size(); ++k)
      orient(cv, clean[k].v, clean[(k + 1) % clean.size()].v);
  }

  struct SidePoint {
    double t;
    uint32_t va, vb;
    Kind ka, kb;
  };

  /// Builds the wall along one edge between profile A (cell ca's side sa) and profile B (cell
  /// cb's side sb, or z = 0 when cb is absent). `origin` is the edge's first grid point, `axis`
  /// the unit direction of t, `normal_a_to_b` the horizontal unit vector from A's side to B's.
  void edge(int gi0, int gj0, int gi1, int gj1, const Vec3& axis, const Vec3& a_to_b, long ca,
            int sa, long cb, int sb) {
    const bool along_x = axis.x != 0;
    const double L = along_x ? f_.dxAt(gi0) : f_.dyAt(gj0);
    const Profile A = ca >= 0 ? profile(size_t(ca), sa) : flatProfile(L);
    const Profile B = cb >= 0 ? profile(size_t(cb), sb) : flatProfile(L);
    const Vec3 origin{f_.xEdge(gi0), f_.yEdge(gj0), 0};

    // Breakpoints of both profiles; breakpoints closer than 3 tol are one.
    double ts[8];
    std::copy(A.t.begin(), A.t.begin() + A.n, ts);
    std::copy(B.t.begin(), B.t.begin() + B.n, ts + A.n);
    const int nts = A.n + B.n;
    for (int k = 1; k < nts; ++k)  // insertion sort: eight at most
      for (int m = k; m > 0 && ts[m] < ts[m - 1]; --m) std::swap(ts[m], ts[m - 1]);
    std::vector<double>& merged = merged_;
    merged.clear();
    for (int k = 0; k < nts; ++k)
      if (merged.empty() || ts[k] - merged.back() > 3 * tol_) merged.push_back(ts[k]);
    merged.back() = L;
    merged.front() = 0;
    // Crossings: the sign of A - B flips strictly between two breakpoints.
    auto diff = [&](double t) {
      const double d = A.at(t) - B.at(t);
      return std::abs(d) <= tol_z_ ? 0.0 : d;
    };
    std::vector<double>& all = all_;
    std::vector<char>& crossing = crossing_;
    all.clear();
    crossing.clear();
    for (size_t k = 0; k < merged.size(); ++k) {
      all.push_back(merged[k]);
      crossing.push_back(false);
      if (k + 1 == merged.size()) break;
      const double d0 = diff(merged[k]), d1 = diff(merged[k + 1]);
      if ((d0 > 0 && d1 < 0) || (d0 < 0 && d1 > 0)) {
        double t = merged[k] + (merged[k + 1] - merged[k]) * d0 / (d0 - d1);
        t = std::clamp(t, merged[k] + tol_, merged[k + 1] - tol_);
        all.push_back(t);
        crossing.push_back(true);
        ++stats_.crossings;
      }
    }
    auto kindAt = [](const Profile& p, double t) {
      for (int k = 0; k < p.n; ++k)
        if (p.t[k] == t) return p.kind[k];
      return Kind::Inserted;
    };
    std::vector<SidePoint>& pts = pts_;
    pts.clear();
    for (size_t k = 0; k < all.size(); ++k) {
      const double t = all[k];
      SidePoint sp{t, 0, 0, kindAt(A, t), kindAt(B, t)};
      if (k == 0 || k + 1 == all.size()) {
        const int gi = k == 0 ? gi0 : gi1, gj = k == 0 ? gj0 : gj1;
        const double za = k == 0 ? A.front() : A.back();
        const double zb = k == 0 ? B.front() : B.back();
        sp.va = columnVertex(gi, gj, za);
        sp.vb = columnVertex(gi, gj, zb);
        if (ca >= 0 && cb >= 0) {
          step_sum_ += std::abs(za - zb);
          ++step_count_;
          stats_.max_step = std::max(stats_.max_step, std::abs(za - zb));
        }
      } else {
        double za = A.at(t), zb = B.at(t);
        if (crossing[k] || std::abs(za - zb) <= tol_z_) zb = za;
        const Vec3 base = origin + axis * t;
        sp.va = addVertex({base.x, base.y, za});
        sp.vb = zb == za ? sp.va : addVertex({base.x, base.y, zb});
      }
      pts.push_back(sp);
    }
    // Hand each cell its side's vertex sequence, in t order (each side lies on one edge).
    auto handTo = [&](long c, int side, bool a) {
      side_[4 * size_t(c) + side] = {uint32_t(side_pool_.size()), uint32_t(pts.size())};
      for (auto& sp : pts)
        side_pool_.push_back(a ? LoopEntry{sp.va, sp.ka} : LoopEntry{sp.vb, sp.kb});
    };
    if (ca >= 0) handTo(ca, sa, true);
    if (cb >= 0) handTo(cb, sb, false);
    if (ca < 0 || cb < 0) {
      auto& bottom_seq = border_[borderKey(gi0, gj0, gi1, gj1)];
      for (auto& sp : pts) bottom_seq.push_back(ca < 0 ? sp.va : sp.vb);
    }
    // One convex piece per interval between consecutive points.
    for (size_t k = 0; k + 1 < pts.size(); ++k) {
      const SidePoint &p0 = pts[k], &p1 = pts[k + 1];
      const double zA0 = mesh_.vertices[p0.va].z, zB0 = mesh_.vertices[p0.vb].z;
      const double zA1 = mesh_.vertices[p1.va].z, zB1 = mesh_.vertices[p1.vb].z;
      const double sgn = (zA0 - zB0) + (zA1 - zB1);  // the ends never disagree in sign
      if (p0.va == p0.vb && p1.va == p1.vb) continue;
      // Material lies on the higher side: the wall faces the lower side.
      const Vec3 out = sgn > 0 ? a_to_b : -a_to_b;
      std::vector<LoopEntry>& loop = loop_;
      loop.assign({{p0.va, Kind::Corner}, {p1.va, Kind::Corner}});
      if (k + 1 == pts.size() - 1) appendColumnBetween(gi1, gj1, zA1, zB1, loop);
      loop.push_back({p1.vb, Kind::Corner});
      loop.push_back({p0.vb, Kind::Corner});
      if (k == 0) appendColumnBetween(gi0, gj0, zB0, zA0, loop);
      const size_t before = mesh_.triangles.size();
      emitPolygon(loop, out, ca >= 0 && cb >= 0 ? Face::Wall : Face::Side);
      for (size_t t = before; t < mesh_.triangles.size(); ++t) {
        const auto& tri = mesh_.triangles[t];
        const double area = 0.5 * length(cross(mesh_.vertices[tri[1]] - mesh_.vertices[tri[0]],
                                               mesh_.vertices[tri[2]] - mesh_.vertices[tri[0]]));
        (ca >= 0 && cb >= 0 ? stats_.wall_area : stats_.side_area) += area;
      }
    }
  }

  static uint64_t borderKey(int gi0, int gj0, int gi1, int gj1) {
    return (uint64_t(gi0) << 48) | (uint64_t(gj0) << 32) | (uint64_t(gi1) << 16) | uint64_t(gj1);
  }

  void horizontalEdge(int gi, int gj) {
    // Edge from (gi, gj) to (gi + 1, gj): cell below is A (its north side), cell above is B.
    const long below = gj > 0 ? long(cellIndex(gi, gj - 1)) : -1;
    const long above = gj < f_.ny ? long(cellIndex(gi, gj)) : -1;
    edge(gi, gj, gi + 1, gj, {1, 0, 0}, {0, 1, 0}, below, 2, above, 0);
  }

  void verticalEdge(int gi, int gj) {
    // Edge from (gi, gj) to (gi, gj + 1): cell left is A (its east side), cell right is B.
    const long left = gi > 0 ? long(cellIndex(gi - 1, gj)) : -1;
    const long right = gi < f_.nx ? long(cellIndex(gi, gj)) : -1;
    edge(gi, gj, gi, gj + 1, {0, 1, 0}, {1, 0, 0}, left, 1, right, 3);
  }

  void cellTop(size_t c) {
    // Counter-clockwise from above: south (t up), east (t up), north (t down), west (t down).
    std::vector<LoopEntry>& loop = loop_;
    loop.clear();
    auto append = [&](const Span& side, bool reverse) {
      const LoopEntry* seq = side_pool_.data() + side.begin;
      for (uint32_t k = 0; k < side.size; ++k) {
        const LoopEntry& e = seq[reverse ? side.size - 1 - k : k];
        if (loop.empty() || loop.back().v != e.v) loop.push_back(e);
      }
    };
    append(side_[4 * c + 0], false);
    append(side_[4 * c + 1], false);
    append(side_[4 * c + 2], true);
    append(side_[4 * c + 3], true);
    if (loop.size() > 1 && loop.front().v == loop.back().v) loop.pop_back();
    const Vec3 up{0, 0, 1};
    const size_t n = loop.size();
    std::vector<char>& in_facet = in_facet_;
    in_facet.assign(n, 1);
    for (size_t k = 0; k < n; ++k) {
      if (loop[k].kind != Kind::NotchCorner) continue;
      size_t a = k, b = k;
      while (loop[a].kind != Kind::NotchPoint) a = (a + n - 1) % n;
      while (loop[b].kind != Kind::NotchPoint) b = (b + 1) % n;
      std::vector<LoopEntry>& floor = floor_;
      floor.clear();
      for (size_t m = a;; m = (m + 1) % n) {
        LoopEntry e = loop[m];
        if (e.kind == Kind::NotchPoint || e.kind == Kind::NotchCorner) e.kind = Kind::Corner;
        floor.push_back(e);
        if (m != a && m != b) in_facet[m] = 0;
        if (m == b) break;
      }
      emitPolygon(floor, up, Face::Front);
    }
    std::vector<LoopEntry>& facet = facet_;
    facet.clear();
    for (size_t k = 0; k < n; ++k)
      if (in_facet[k]) {
        LoopEntry e = loop[k];
        if (e.kind == Kind::NotchPoint) e.kind = Kind::Corner;
        facet.push_back(e);
      }
    emitPolygon(facet, up, Face::Front);
  }

  void bottom() {
    // The back face's border, counter-clockwise from above: south, east, north (reversed),
    // west (reversed); its outward normal is -z.
    std::vector<LoopEntry> loop;
    auto add = [&](const std::vector<uint32_t>& seq, bool reverse) {
      std::vector<uint32_t> s = seq;
      if (reverse) std::reverse(s.begin(), s.end());
      for (uint32_t v : s)
        if (loop.empty() || loop.back().v != v) loop.push_back({v, Kind::Inserted});
    };
    for (int gi = 0; gi < f_.nx; ++gi) add(border_[borderKey(gi, 0, gi + 1, 0)], false);
    for (int gj = 0; gj < f_.ny; ++gj) add(border_[borderKey(f_.nx, gj, f_.nx, gj + 1)], false);
    for (int gi = f_.nx - 1; gi >= 0; --gi) add(border_[borderKey(gi, f_.ny, gi + 1, f_.ny)], true);
    for (int gj = f_.ny - 1; gj >= 0; --gj) add(border_[borderKey(0, gj, 0, gj + 1)], true);
    if (loop.front().v == loop.back().v) loop.pop_back();
    const uint32_t corners[4] = {columnVertex(0, 0, 0.0), columnVertex(f_.nx, 0, 0.0),
                                 columnVertex(f_.nx, f_.ny, 0.0), columnVertex(0, f_.ny, 0.0)};
    for (LoopEntry& e : loop)
      for (uint32_t cv : corners)
        if (e.v == cv) e.kind = Kind::Corner;
    emitPolygon(loop, {0, 0, -1}, Face::Back);
  }

  const FacetField& f_;
  SolidOptions opts_;
  double tol_ = 0, tol_z_ = 0, delta_ = 0;
  std::vector<double> corner_;
  std::vector<bool> notched_;
  std::vector<Span> column_;  // per grid point
  std::vector<std::pair<double, uint32_t>> column_pool_;
  std::vector<Span> side_;  // per cell side (4 c + s): its vertex sequence in t order
  std::vector<LoopEntry> side_pool_;
  // Scratch of edge(), cellTop() and emitPolygon(), kept between calls.
  std::vector<double> merged_, all_;
  std::vector<char> crossing_, in_facet_;
  std::vector<SidePoint> pts_;
  std::vector<LoopEntry> loop_, floor_, facet_, clean_;
  std::map<uint64_t, std::vector<uint32_t>> border_;
  TriMesh mesh_;
  SolidStats stats_;
  double step_sum_ = 0;
  size_t step_count_ = 0;
};

}  // namespace

TriMesh buildSolid(const FacetField& facets, const SolidOptions& opts, SolidStats* stats) {
  CAUSTICA_CHECK(facets.nx > 0 && facets.ny > 0, "empty facet field");
  SolidBuilder b(facets, opts);
  return b.build(stats);
}

namespace {

/// The boundary with every vertex at least `gap` mm off the cell grid's lines, shrunk about
/// its centroid by `shrink` (a fraction of its size).
std::vector<Vec2> offGrid(std::vector<Vec2> b, const FacetField& f, double gap, double shrink) {
  Vec2 c{0, 0};
  for (const Vec2& p : b) c = {c.x + p.x / double(b.size()), c.y + p.y / double(b.size())};
  auto nudge = [gap](double v, double origin, double step) {
    const double e = origin + std::round((v - origin) / step) * step;
    if (std::abs(v - e) >= gap) return v;
    return e + (v >= e ? gap : -gap);
  };
  for (Vec2& p : b) {
    p = {c.x + (p.x - c.x) * (1 - shrink), c.y + (p.y - c.y) * (1 - shrink)};
    p = {nudge(p.x, f.xEdge(0), f.dx()), nudge(p.y, f.yEdge(0), f.dy())};
  }
  return b;
}

/// CGAL's check, with the seconds it took.
MeshCheck timedCheck(const TriMesh& solid) {
  const auto t0 = std::chrono::steady_clock::now();
  MeshCheck c = checkMesh(solid);
  c.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return c;
}

/// The solid as written: rounded to float32, welded, and its planar regions re-cut by CGAL's
/// constrained Delaunay triangulation; the builder's own triangles where the re-cut one fails
/// CGAL's check. Empty (no triangles) when neither passes; `check` is the last check's.
TriMesh finishSolid(TriMesh solid, SolidStats* stats, MeshCheck& check) {
  auto t0 = std::chrono::steady_clock::now();
  auto lap = [&t0](double* into) {
    const auto now = std::chrono::steady_clock::now();
    if (into) *into += std::chrono::duration<double>(now - t0).count();
    t0 = now;
  };
  roundToFloat(solid);
  weldExact(solid);
  // Corefinement to an outline can leave needles shorter than float32 resolves: rounding
  // makes two of their corners one (the disc example at 256^2: a few pairs of them, each
  // pair's edge then shared by four triangles, on every one of five outline offsets tried).
  dropCollapsedTriangles(solid);
  lap(stats ? &stats->build_seconds : nullptr);
  RetriangulationStats rs;
  TriMesh recut;
  std::vector<PlanarRegion> regions;
  try {
    recut = retriangulate(solid, planarRegions(solid), &rs, &regions);
    lap(stats ? &stats->recut_seconds : nullptr);
    check = timedCheck(recut);
    rs.used = check.validSolid();
  } catch (const InternalError&) {
    rs.used = false;  // not a 2-manifold (a cut that rounding broke): no regions to re-cut
  }
  if (!rs.used) {
    if (stats) stats->check_seconds += check.seconds;
    check = timedCheck(solid);
    recut = check.validSolid() ? std::move(solid) : TriMesh{};
    regions.clear();
    if (stats && !recut.triangles.empty()) regions = planarRegions(recut);
  }
  if (stats) {
    stats->check_seconds += check.seconds;
    stats->triangulation = rs;
    stats->regions = std::move(regions);
  }
  return recut;
}

}  // namespace

double mergeFractionFor(double pixel_mm, double distance_mm, double deflection, double pixels) {
  const double fraction = pixels * pixel_mm / (deflection * distance_mm);
  return std::clamp(fraction, 0.0, SolidOptions{}.merge_fraction);
}

TriMesh finishedSolid(TriMesh built, SolidStats* stats, MeshCheck& check) {
  TriMesh solid = finishSolid(std::move(built), stats, check);
  if (solid.triangles.empty())
    throw InternalError("the closed solid failed its CGAL check (" + check.problem() +
                        "); nothing was written");
  return solid;
}

TriMesh outlinedSolid(const FacetField& facets, const ObjectSpec& obj, SolidStats* stats,
                      MeshCheck& check, const SolidOptions& opts) {
  const auto t0 = std::chrono::steady_clock::now();
  TriMesh full = buildSolid(facets, opts, stats);
  if (stats)
    stats->build_seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (obj.outline.kind == Outline::Kind::Rectangle)
    return finishedSolid(std::move(full), stats, check);
  const std::vector<std::vector<Vec2>> rings = obj.outline.boundaries(obj.width, obj.height);
  std::string problem;
  for (int attempt = 0; attempt < 5; ++attempt) {
    std::vector<std::vector<Vec2>> moved;
    for (const std::vector<Vec2>& r : rings)
      moved.push_back(offGrid(r, facets, 2e-3, 2e-5 * attempt));
    TriMesh solid = finishSolid(clipToOutline(full, moved), stats, check);
    if (!solid.triangles.empty()) return solid;
    problem = check.problem();
  }
  throw InternalError("the solid cut to the outline failed its CGAL check (" + problem +
                      "); nothing was written");
}

}  // namespace caustica
