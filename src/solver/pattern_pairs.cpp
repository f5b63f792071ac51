#include "solver/pattern_pairs.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

namespace caustica {
namespace {

/// A distribution over the plane by its first and second moments (weights need not sum to 1).
struct Moments {
  double w = 0, x = 0, y = 0, xx = 0;  ///< sum of w, w x, w y, w (x^2 + y^2)

  /// Adds weight `w` spread uniformly over a rectangle of sides `sx`, `sy` centred at (x, y).
  void add(double wt, double px, double py, double sx, double sy) {
    w += wt;
    x += wt * px;
    y += wt * py;
    xx += wt * (px * px + py * py + (sx * sx + sy * sy) / 12);
  }
  Vec2 mean() const { return {x / w, y / w}; }
  /// sqrt(E |. - c|^2).
  double radiusAbout(const Vec2& c) const {
    const double e = xx / w - 2 * (c.x * x + c.y * y) / w + c.x * c.x + c.y * c.y;
    return std::sqrt(std::max(0.0, e));
  }
};

/// The exit points: every cell's share spread over its samples inside the outline.
Moments exitPoints(const ObjectSpec& o, const Illumination& il) {
  constexpr int kSub = 8;
  const double cw = o.cellWidth(), ch = o.cellHeight();
  const bool whole = o.outline.kind == Outline::Kind::Rectangle;
  Moments m;
  std::vector<Vec2> inside;
  for (int j = 0; j < o.ny; ++j)
    for (int i = 0; i < o.nx; ++i) {
      const double share = il.cells[size_t(j) * o.nx + i].share;
      if (share <= 0) continue;
      const double x0 = -0.5 * o.width + i * cw, y0 = -0.5 * o.height + j * ch;
      if (whole) {
        m.add(share, x0 + 0.5 * cw, y0 + 0.5 * ch, cw, ch);
        continue;
      }
      inside.clear();
      for (int sy = 0; sy < kSub; ++sy)
        for (int sx = 0; sx < kSub; ++sx) {
          const double x = x0 + (sx + 0.5) / kSub * cw, y = y0 + (sy + 0.5) / kSub * ch;
          if (o.outline.contains(x, y, o.width, o.height)) inside.push_back({x, y});
        }
      for (const Vec2& p : inside)
        m.add(share / double(inside.size()), p.x, p.y, cw / kSub, ch / kSub);
    }
  return m;
}

/// A target's light: every pixel's share spread over its rectangle on the receiver.
Moments targetMoments(const Target& t) {
  const Receiver& r = t.receiver;
  Moments m;
  for (int row = 0; row < t.pmf.height; ++row)
    for (int col = 0; col < t.pmf.width; ++col) {
      const double v = t.pmf.at(col, row);
      if (v <= 0) continue;
      double x, y;
      r.toWorld(col + 0.5, row + 0.5, x, y);
      m.add(v, x, y, r.pixelWidth(), r.pixelHeight());
    }
  return m;
}

}  // namespace

double PatternPair::shortfall() const {
  if (!(near_mm > 0)) return near_min_mm > 0 ? 1.0 : 0.0;
  if (near_mm > near_max_mm) return (near_mm - near_max_mm) / near_mm;
  if (near_mm < near_min_mm) return (near_min_mm - near_mm) / near_mm;
  return 0;
}

double PatternPair::objectNeededMinMm() const {
  if (lambda >= 1) return 0;
  return std::max(0.0, (near_mm - lambda * far_mm) / (1 - lambda));
}

double PatternPair::objectNeededMaxMm() const {
  if (lambda >= 1) return std::numeric_limits<double>::infinity();
  return (near_mm + lambda * far_mm) / (1 - lambda);
}

std::vector<PatternPair> patternPairs(const Scene& scene, const std::vector<Illumination>& lights,
                                      const std::vector<Target>& targets) {
  const double z0 = scene.referenceZ();
  std::vector<Moments> seen(targets.size()), exits(lights.size());
  for (size_t k = 0; k < targets.size(); ++k) seen[k] = targetMoments(targets[k]);
  for (size_t l = 0; l < lights.size(); ++l) exits[l] = exitPoints(scene.object, lights[l]);
  std::vector<PatternPair> out;
  for (size_t a = 0; a < targets.size(); ++a)
    for (size_t b = a + 1; b < targets.size(); ++b) {
      const int la = scene.patterns[a].light;
      if (la != scene.patterns[b].light) continue;  // other rays: nothing ties them
      const double da = targets[a].receiver.z - z0, db = targets[b].receiver.z - z0;
      PatternPair p;
      p.near = da <= db ? a : b;
      p.far = da <= db ? b : a;
      p.lambda = std::min(da, db) / std::max(da, db);
      const Moments& e = exits[size_t(la)];
      const Moments &n = seen[p.near], &f = seen[p.far];
      const Vec2 c = n.mean();
      p.object_mm = e.radiusAbout(c);
      p.near_mm = n.radiusAbout(c);
      p.far_mm = f.radiusAbout(c);
      p.near_max_mm = (1 - p.lambda) * p.object_mm + p.lambda * p.far_mm;
      p.near_min_mm = std::abs((1 - p.lambda) * p.object_mm - p.lambda * p.far_mm);
      const Vec2 me = e.mean(), mf = f.mean();
      p.centroid_offset_mm = std::hypot(c.x - ((1 - p.lambda) * me.x + p.lambda * mf.x),
                                        c.y - ((1 - p.lambda) * me.y + p.lambda * mf.y));
      out.push_back(p);
    }
  return out;
}

std::string pairWarning(const Scene& scene, const PatternPair& p, double tolerance) {
  if (!(p.shortfall() > tolerance)) return {};
  const std::string& near = scene.patterns[p.near].name;
  const std::string& far = scene.patterns[p.far].name;
  const bool wide = p.near_mm > p.near_max_mm;
  char buf[700];
  std::snprintf(
      buf, sizeof buf,
      "patterns[%zu] ('%s') and patterns[%zu] ('%s') cannot both be thrown: the same rays land "
      "on both, and with the '%s' image at %.0f%% of the distance the '%s' image can spread "
      "(radius of gyration) %.2f to %.2f mm, where its image spreads %.2f mm. Expect it %.0f%% "
      "%s, or the '%s' image traded for it. An object whose light spreads %s %.2f mm (now %.2f "
      "mm) would allow it, or a %s near image",
      p.near, near.c_str(), p.far, far.c_str(), far.c_str(), 100 * p.lambda, near.c_str(),
      p.near_min_mm, p.near_max_mm, p.near_mm, 100 * p.shortfall(), wide ? "smaller" : "larger",
      far.c_str(), wide ? "at least" : "at most",
      wide ? p.objectNeededMinMm() : p.objectNeededMaxMm(), p.object_mm,
      wide ? "smaller" : "larger");
  return buf;
}

}  // namespace caustica
