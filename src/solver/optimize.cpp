#include "solver/optimize.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>

#include "core/error.h"
#include "core/rng.h"
#include "geometry/facets.h"
#include "optics/optics.h"
#include "solver/candidates.h"
#include "solver/fast_model.h"

namespace caustica {
namespace {

/// Chamfer distance (1, sqrt 2) in pixels from every pixel to the nearest lit one; +inf when
/// nothing is lit.
std::vector<double> distanceToLit(const Image& img) {
  const int w = img.width, h = img.height;
  constexpr double inf = std::numeric_limits<double>::infinity();
  std::vector<double> d(size_t(w) * h, inf);
  for (size_t i = 0; i < d.size(); ++i)
    if (img.pixels[i] > 0) d[i] = 0;
  const double diag = std::sqrt(2.0);
  auto at = [&](int x, int y) -> double& { return d[size_t(y) * w + x]; };
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      double& v = at(x, y);
      if (x > 0) v = std::min(v, at(x - 1, y) + 1);
      if (y > 0) {
        v = std::min(v, at(x, y - 1) + 1);
        if (x > 0) v = std::min(v, at(x - 1, y - 1) + diag);
        if (x + 1 < w) v = std::min(v, at(x + 1, y - 1) + diag);
      }
    }
  for (int y = h - 1; y >= 0; --y)
    for (int x = w - 1; x >= 0; --x) {
      double& v = at(x, y);
      if (x + 1 < w) v = std::min(v, at(x + 1, y) + 1);
      if (y + 1 < h) {
        v = std::min(v, at(x, y + 1) + 1);
        if (x + 1 < w) v = std::min(v, at(x + 1, y + 1) + diag);
        if (x > 0) v = std::min(v, at(x - 1, y + 1) + diag);
      }
    }
  return d;
}

double meanLit(const Image& pmf) {
  double sum = 0;
  size_t lit = 0;
  for (float v : pmf.pixels)
    if (v > 0) {
      sum += v;
      ++lit;
    }
  return lit ? sum / double(lit) : 0.0;
}

}  // namespace

Scene placedScene(const Scene& scene, const std::vector<Placement>& placement) {
  CAUSTICA_CHECK(placement.size() == scene.patterns.size(), "one placement per pattern");
  Scene s = scene;
  for (size_t k = 0; k < s.patterns.size(); ++k) {
    PatternSpec& p = s.patterns[k];
    const Placement& q = placement[k];
    p.center_x += q.dx;
    p.center_y += q.dy;
    p.distance += q.dz;
    p.size_w *= q.scale;
    p.size_h *= q.scale;
  }
  return s;
}

std::vector<Target> placedTargets(const std::vector<Target>& targets, const Scene& placed) {
  std::vector<Target> out = targets;
  for (size_t k = 0; k < out.size(); ++k) {
    const Receiver moved = receiverFor(placed, k);
    Receiver& r = out[k].receiver;
    r.z = moved.z;
    r.cx = moved.cx;
    r.cy = moved.cy;
    r.w = moved.w;
    r.h = moved.h;
  }
  return out;
}

double seedCost(const std::vector<Image>& model, double out, const std::vector<Target>& targets,
                std::vector<double>* per_pattern) {
  CAUSTICA_CHECK(model.size() == targets.size(), "one model image per target");
  double num = 0, den = 0;
  if (per_pattern) per_pattern->clear();
  for (size_t k = 0; k < targets.size(); ++k) {
    const Image& e = model[k];
    const Image& t = targets[k].pmf;
    double st = 0;
    for (float v : t.pixels) st += v;
    double err = 0, norm = 0;
    for (size_t i = 0; i < t.pixels.size(); ++i) {
      const double tv = t.pixels[i] / st, ev = out > 0 ? e.pixels[i] / out : 0.0;
      err += (ev - tv) * (ev - tv);
      norm += tv * tv;
    }
    const double rel = std::sqrt(err / norm);
    if (per_pattern) per_pattern->push_back(rel);
    num += targets[k].receiver.weight * rel * rel;
    den += targets[k].receiver.weight;
  }
  return std::sqrt(num / den);
}

std::vector<double> modelRelL2(const std::vector<Image>& model,
                               const std::vector<Target>& targets) {
  std::vector<double> out;
  for (size_t k = 0; k < targets.size(); ++k) {
    double se = 0;
    for (float v : model[k].pixels) se += v;
    std::vector<double> one;
    seedCost({model[k]}, se, {targets[k]}, &one);
    out.push_back(one[0]);
  }
  return out;
}

SolveEvaluation evaluateSolve(const Scene& scene, const std::vector<Target>& targets,
                              const std::vector<Target>& solve_targets, const JointPmfOptions& base,
                              double miss_floor, bool want_masks) {
  const ObjectSpec& o = scene.object;
  const std::vector<Receiver> receivers = receiversOf(targets);
  const DirectionGrid grid = buildCandidates(scene, receiversOf(solve_targets));
  JointPmfOptions jo = base;
  jo.miss_floor = miss_floor;
  jo.expected = nullptr;
  SolveEvaluation ev;
  jo.reachable = want_masks ? &ev.reachable : nullptr;
  ev.field = solveJointPmf(scene, solve_targets, grid, jo);
  const Illumination light = illuminate(o, scene.designLight());
  const FacetField facets = facetsFromDirections(o, light, ev.field.dirs, scene.referenceZ());
  ev.model = fastModel(facets, light, o.ior, receivers);
  double out = 0;
  for (size_t c = 0; c < facets.cells(); ++c) {
    const Vec3 n = normalize(Vec3{-facets.a[c], -facets.b[c], 1.0});
    out += (1.0 - fresnelReflectance(grid.d_in, -n, o.ior, 1.0)) / double(facets.cells());
  }
  ev.out = out;
  ev.cost = seedCost(ev.model, out, targets, &ev.cost_terms);
  ev.rel_l2 = modelRelL2(ev.model, targets);
  for (size_t k = 0; k < targets.size(); ++k) {
    double lit = 0;
    for (size_t i = 0; i < targets[k].pmf.pixels.size(); ++i)
      if (targets[k].pmf.pixels[i] > 0) lit += ev.model[k].pixels[i];
    ev.dark.push_back(out > 0 ? std::clamp(1.0 - lit / out, 0.0, 1.0) : 1.0);
  }
  if (want_masks) {
    ev.missing.resize(targets.size());
    for (size_t k = 0; k < targets.size(); ++k) {
      const auto& px = targets[k].pmf.pixels;
      ev.missing[k].assign(px.size(), 0);
      for (size_t i = 0; i < px.size(); ++i) ev.missing[k][i] = px[i] > 0 && !ev.reachable[k][i];
    }
  }
  return ev;
}

// ---- Step 1: placement ----------------------------------------------------------------------

PlacementResult optimizePlacement(const Scene& scene, const std::vector<Target>& targets,
                                  const PlacementSpec& spec, const JointPmfOptions& solver) {
  const size_t np = targets.size();
  PlacementResult res;
  // The annealing's grid: cells and pixels reduced to at most spec.resolution per axis.
  Scene coarse = scene;
  {
    ObjectSpec& o = coarse.object;
    const double s = std::max(1.0, double(std::max(o.nx, o.ny)) / spec.resolution);
    o.nx = std::max(1, int(std::lround(o.nx / s)));
    o.ny = std::max(1, int(std::lround(o.ny / s)));
  }
  std::vector<Target> coarse_targets = targets;
  for (size_t k = 0; k < np; ++k) {
    Target& t = coarse_targets[k];
    const double s =
        std::max(1.0, double(std::max(t.receiver.res_x, t.receiver.res_y)) / spec.resolution);
    const int w = std::max(1, int(std::lround(t.receiver.res_x / s)));
    const int h = std::max(1, int(std::lround(t.receiver.res_y / s)));
    coarse.patterns[k].res_x = w;
    coarse.patterns[k].res_y = h;
    t.receiver.res_x = w;
    t.receiver.res_y = h;
    t.pmf = resample(targets[k].pmf, w, h);
    normalizeToUnitSum(t.pmf);
  }
  res.cells_x = coarse.object.nx;
  res.cells_y = coarse.object.ny;

  auto cost = [&](const std::vector<Placement>& p) {
    const Scene s = placedScene(coarse, p);
    const std::vector<Target> tg = placedTargets(coarse_targets, s);
    const DirectionGrid grid = buildCandidates(s, receiversOf(tg));
    std::vector<Image> expected;
    double out = 0;
    JointPmfOptions jo = solver;
    jo.miss_floor = 0;
    jo.reachable = nullptr;
    jo.expected = &expected;
    jo.expected_out = &out;
    solveJointPmf(s, tg, grid, jo);
    return seedCost(expected, out, tg);
  };

  std::vector<Placement> cur(np), best(np);
  double cur_cost = cost(cur), best_cost = cur_cost;
  res.coarse_cost_before = cur_cost;
  Rng rng(spec.seed, 0x9a11ce);
  const int n = spec.iterations;
  for (int it = 0; it < n; ++it) {
    const double f = n > 1 ? double(it) / (n - 1) : 1.0;
    const double temp = spec.t_start * std::pow(spec.t_end / spec.t_start, f);
    const double reach = 0.5 * (1.0 - f) + 0.05;  // move size, a fraction of each bound
    std::vector<Placement> cand = cur;
    const size_t k = size_t(rng.below(np));
    const int which = int(rng.below(4));
    const PatternSpec& ps = scene.patterns[k];
    const double step = 2.0 * rng.uniform() - 1.0;
    Placement& q = cand[k];
    const double sx = spec.max_shift * ps.size_w, sy = spec.max_shift * ps.size_h;
    const double sz = spec.max_distance_change * ps.distance;
    switch (which) {
      case 0:
        q.dx = std::clamp(q.dx + step * reach * sx, -sx, sx);
        break;
      case 1:
        q.dy = std::clamp(q.dy + step * reach * sy, -sy, sy);
        break;
      case 2:
        q.dz = std::clamp(q.dz + step * reach * sz, -sz, sz);
        break;
      default: {
        const double lo = std::log(spec.min_scale), hi = std::log(spec.max_scale);
        const double ls =
            std::clamp(std::log(q.scale) + step * reach * std::max(hi - lo, 1e-12), lo, hi);
        q.scale = std::exp(ls);
      }
    }
    const double c = cost(cand);
    const double delta = c - cur_cost;
    const double u = rng.uniform();
    if (delta <= 0 || u < std::exp(-delta / temp)) {
      cur = cand;
      cur_cost = c;
      ++res.accepted;
    }
    if (c < best_cost) {
      best = cand;
      best_cost = c;
      ++res.improved;
    }
    res.best_cost_trace.push_back(best_cost);
  }
  res.iterations = n;
  res.placement = best;
  res.coarse_cost_after = best_cost;
  return res;
}

// ---- Step 2: shapes -------------------------------------------------------------------------

namespace {

constexpr double kMissed = 1e9;

/// Where the ray that would reconstruct a missing pixel lands on the other patterns: the cell
/// (of a sampled subset) whose landings are nearest the others' lit regions.
struct Projection {
  double score = std::numeric_limits<double>::infinity();
  std::vector<std::pair<size_t, double>> landing;  // (pattern << 40 | pixel, or SIZE_MAX), distance
};

Projection projectPixel(const Scene& scene, const std::vector<Target>& targets,
                        const DirectionGrid& grid, const std::vector<std::vector<double>>& dist,
                        size_t k, size_t pixel, int stride) {
  const ObjectSpec& o = scene.object;
  const size_t np = targets.size();
  const double z_ref = scene.referenceZ();
  const Receiver& rk = targets[k].receiver;
  double px, py;
  rk.toWorld(double(pixel % rk.res_x) + 0.5, double(pixel / rk.res_x) + 0.5, px, py);
  const double dk = rk.z - z_ref;
  Projection best;
  std::vector<std::pair<size_t, double>> landing;
  for (int cj = stride / 2; cj < o.ny; cj += stride)
    for (int ci = stride / 2; ci < o.nx; ci += stride) {
      const double xc = -0.5 * o.width + (ci + 0.5) * o.cellWidth();
      const double yc = -0.5 * o.height + (cj + 0.5) * o.cellHeight();
      const int iu = int(std::lround(((px - xc) / dk - grid.u0) / grid.step));
      const int iv = int(std::lround(((py - yc) / dk - grid.v0) / grid.step));
      if (iu < 0 || iv < 0 || iu >= grid.nu || iv >= grid.nv || !grid.feasible[grid.index(iu, iv)])
        continue;
      const double u = grid.u(iu), v = grid.v(iv);
      double score = 0;
      landing.clear();
      for (size_t j = 0; j < np && score < best.score; ++j) {
        if (j == k) continue;
        const Receiver& rj = targets[j].receiver;
        const double dj = rj.z - z_ref;
        int col, row;
        if (!rj.pixelOf(xc + dj * u, yc + dj * v, col, row)) {
          score = std::max(score, kMissed);
          landing.push_back({SIZE_MAX, kMissed});
          continue;
        }
        const size_t pix = size_t(row) * rj.res_x + col;
        const double d = dist[j][pix];
        score = std::max(score, d);
        if (d > 0) landing.push_back({j * (size_t(1) << 40) + pix, d});
      }
      if (score < best.score) {
        best.score = score;
        best.landing = landing;
      }
    }
  return best;
}

/// Projects every missing pixel through the cells: where its ray lands dark on the other
/// patterns, those need extending by that distance. Per pattern and pixel: the smallest
/// distance some projection asked for (+inf where none did).
std::vector<std::vector<double>> extensionNeeds(const Scene& scene,
                                                const std::vector<Target>& targets,
                                                const SolveEvaluation& start, double& max_radius) {
  const size_t np = targets.size();
  const ObjectSpec& o = scene.object;
  const DirectionGrid grid = buildCandidates(scene, receiversOf(targets));
  std::vector<std::vector<double>> dist(np);
  for (size_t k = 0; k < np; ++k) dist[k] = distanceToLit(targets[k].pmf);
  std::vector<std::pair<size_t, size_t>> missing;  // (pattern, pixel)
  for (size_t k = 0; k < np; ++k)
    for (size_t i = 0; i < start.missing[k].size(); ++i)
      if (start.missing[k][i]) missing.push_back({k, i});
  const int stride = std::max(1, int(std::ceil(std::sqrt(double(o.nx) * o.ny / 2048.0))));
  std::vector<Projection> proj(missing.size());
  tbb::parallel_for(size_t(0), missing.size(), [&](size_t m) {
    proj[m] = projectPixel(scene, targets, grid, dist, missing[m].first, missing[m].second, stride);
  });
  std::vector<std::vector<double>> need(np);
  for (size_t k = 0; k < np; ++k)
    need[k].assign(targets[k].pmf.pixels.size(), std::numeric_limits<double>::infinity());
  for (const Projection& p : proj)
    for (const auto& [code, d] : p.landing) {
      if (code == SIZE_MAX) continue;  // this path would miss that pattern entirely
      const size_t j = code >> 40, pix = code & ((size_t(1) << 40) - 1);
      need[j][pix] = std::min(need[j][pix], d);
      max_radius = std::max(max_radius, d);
    }
  return need;
}

/// The search for a good extension, spec.iterations evaluations in all: radii from the maximum
/// adjustment down at full brightness, then the brightness and the miss floor at the best
/// radius, then the brightness refined.
class ShapeSearch {
 public:
  struct Setting {
    double radius, amount, floor;
  };

  ShapeSearch(const Scene& scene, const std::vector<Target>& targets, const ShapeSpec& spec,
              const JointPmfOptions& solver, const SolveEvaluation& start,
              const std::vector<std::vector<double>>& need, ShapeResult& res)
      : scene_(scene),
        targets_(targets),
        spec_(spec),
        solver_(solver),
        start_(start),
        need_(need),
        res_(res),
        best_cost_(start.cost),
        cur_{res.max_radius_px, 1.0, 0.0} {
    for (const Target& t : targets) mean_lit_.push_back(meanLit(t.pmf));
  }

  /// The setting that lowered the cost most, if any did (its solve is in res.best).
  std::optional<Setting> run() {
    for (double r : radii()) tryRun({r, 1.0, 0.0});
    const double r_best = cur_.radius;
    for (double a : {0.1, 0.3, 3.0}) tryRun({r_best, a, 0.0});
    for (double f : {0.02, 0.05, 0.1}) tryRun({r_best, cur_.amount, f});
    for (double m = 1.5; res_.evaluations < spec_.iterations && m > 1.01; m = std::sqrt(m)) {
      const Setting c = cur_;
      tryRun({c.radius, c.amount * m, c.floor});
      tryRun({c.radius, c.amount / m, c.floor});
    }
    return chosen_;
  }

  double bestCost() const { return best_cost_; }

  /// The targets with every pixel that needs at most `radius` brightened by `amount` times
  /// the pattern's mean lit value.
  std::vector<Target> extended(double radius, double amount) const {
    std::vector<Target> t = targets_;
    for (size_t k = 0; k < t.size(); ++k) {
      for (size_t i = 0; i < need_[k].size(); ++i)
        if (need_[k][i] <= radius) t[k].pmf.pixels[i] += float(amount * mean_lit_[k]);
      normalizeToUnitSum(t[k].pmf);
    }
    return t;
  }

 private:
  /// Radii: the distinct distances the projections asked for, at most four (quantiles).
  std::vector<double> radii() const {
    std::vector<double> asked;
    for (const auto& n : need_)
      for (double d : n)
        if (std::isfinite(d)) asked.push_back(d);
    std::sort(asked.begin(), asked.end());
    asked.erase(std::unique(asked.begin(), asked.end()), asked.end());
    std::vector<double> radii;
    for (double q : {1.0, 0.5, 0.25, 0.0}) {
      const double r = asked[size_t(std::lround(q * double(asked.size() - 1)))];
      if (radii.empty() || r < radii.back()) radii.push_back(r);
    }
    return radii;
  }

  bool allowed(const SolveEvaluation& ev) const {
    for (size_t k = 0; k < targets_.size(); ++k)
      if (ev.dark[k] > start_.dark[k] + spec_.max_miss_fraction) return false;
    return true;
  }

  void tryRun(const Setting& s) {
    if (res_.evaluations >= spec_.iterations) return;
    ++res_.evaluations;
    SolveEvaluation ev =
        evaluateSolve(scene_, targets_, extended(s.radius, s.amount), solver_, s.floor, false);
    const bool ok = allowed(ev);
    res_.trials.push_back({s.radius, s.amount, s.floor, ev.cost, ok});
    if (ok && ev.cost < cur_cost_) {
      cur_ = s;
      cur_cost_ = ev.cost;
    }
    if (ok && ev.cost < best_cost_) {
      best_cost_ = ev.cost;
      res_.best = std::move(ev);
      chosen_ = s;
    }
  }

  const Scene& scene_;
  const std::vector<Target>& targets_;
  const ShapeSpec& spec_;
  const JointPmfOptions& solver_;
  const SolveEvaluation& start_;
  const std::vector<std::vector<double>>& need_;
  ShapeResult& res_;
  std::vector<double> mean_lit_;
  double best_cost_;
  Setting cur_;
  double cur_cost_ = std::numeric_limits<double>::infinity();
  std::optional<Setting> chosen_;
};

}  // namespace

ShapeResult optimizeShape(const Scene& scene, const std::vector<Target>& targets,
                          const ShapeSpec& spec, const JointPmfOptions& solver,
                          const SolveEvaluation& start) {
  const size_t np = targets.size();
  ShapeResult res;
  res.cost_before = res.cost_after = start.cost;
  res.dark_before = res.dark_after = start.dark;
  res.best = start;
  res.solve_targets = targets;
  res.extension.assign(np, {});
  for (size_t k = 0; k < np; ++k) res.extension[k].assign(targets[k].pmf.pixels.size(), 0);
  CAUSTICA_CHECK(start.missing.size() == np, "the start needs its masks");
  for (const auto& m : start.missing)
    for (uint8_t v : m) res.missing_before += v;
  res.missing_after = res.missing_before;
  if (res.missing_before == 0) return res;  // every lit pixel is reachable: nothing to extend
  res.needed = true;

  const std::vector<std::vector<double>> need =
      extensionNeeds(scene, targets, start, res.max_radius_px);
  ShapeSearch search(scene, targets, spec, solver, start, need, res);
  const std::optional<ShapeSearch::Setting> chosen = search.run();
  if (!chosen) return res;  // no setting lowered the cost: the unextended solve stays

  res.radius_px = chosen->radius;
  res.amount = chosen->amount;
  res.miss_floor = chosen->floor;
  res.cost_after = search.bestCost();
  res.dark_after = res.best.dark;
  res.solve_targets = search.extended(chosen->radius, chosen->amount);
  res.extension_pixels = 0;
  for (size_t k = 0; k < np; ++k)
    for (size_t i = 0; i < need[k].size(); ++i)
      if (need[k][i] <= chosen->radius) {
        res.extension[k][i] = 1;
        ++res.extension_pixels;
      }
  // What can be reconstructed now, by the joint pmf proper (without the miss floor).
  const SolveEvaluation masks = evaluateSolve(scene, targets, res.solve_targets, solver, 0.0, true);
  res.best.missing = masks.missing;
  res.best.reachable = masks.reachable;
  res.missing_after = 0;
  for (const auto& m : masks.missing)
    for (uint8_t v : m) res.missing_after += v;
  return res;
}

}  // namespace caustica
