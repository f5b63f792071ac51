#include "solver/joint_pmf.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <memory>

#include "core/error.h"
#include "core/rng.h"

namespace caustica {
namespace {

struct IndexRange {
  int lo = 0, hi = -1;  // inclusive
  bool empty() const { return hi < lo; }
};

/// Candidate indices whose landing point from `centre` lies inside [a, b] at distance `dist`.
IndexRange rangeFor(double centre, double a, double b, double dist, double origin, double step,
                    int n) {
  const double lo = (a - centre) / dist, hi = (b - centre) / dist;
  IndexRange r;
  r.lo = std::max(0, int(std::ceil((lo - origin) / step)));
  r.hi = std::min(n - 1, int(std::floor((hi - origin) / step)));
  return r;
}

struct Weighted {
  uint32_t index;
  double p;
};

/// Order-independent sums: every contribution is rounded to a multiple of 2^-44 and added as
/// an integer, so the totals do not depend on the thread schedule.
class FixedPointImage {
 public:
  explicit FixedPointImage(size_t n) : acc_(new std::atomic<int64_t>[n]), n_(n) {
    for (size_t i = 0; i < n; ++i) acc_[i].store(0, std::memory_order_relaxed);
  }
  void add(size_t i, double v) {
    acc_[i].fetch_add(std::llround(v * kScale), std::memory_order_relaxed);
  }
  double get(size_t i) const { return double(acc_[i].load(std::memory_order_relaxed)) / kScale; }
  size_t size() const { return n_; }

 private:
  static constexpr double kScale = 17592186044416.0;  // 2^44
  std::unique_ptr<std::atomic<int64_t>[]> acc_;
  size_t n_;
};

}  // namespace

DirectionField solveJointPmf(const Scene& scene, const std::vector<Target>& targets,
                             const DirectionGrid& g, const JointPmfOptions& opts) {
  const ObjectSpec& o = scene.object;
  DirectionField field;
  field.nx = o.nx;
  field.ny = o.ny;
  const size_t ncells = size_t(o.nx) * o.ny;
  field.dirs.assign(ncells, scene.light.direction);
  field.missing_mask.assign(ncells, 0);
  const double z_ref = scene.referenceZ();
  const Vec3& d_air = scene.light.direction;  // straight through a flat facet
  const double du_straight = d_air.x / d_air.z, dv_straight = d_air.y / d_air.z;
  const bool floor_on = opts.miss_floor > 0;
  CAUSTICA_CHECK(!(floor_on && opts.reachable), "reachable masks need miss_floor = 0");
  // Per pattern: the value a dark pixel takes in the product when light may miss it.
  std::vector<double> floor_value(targets.size(), 0.0);
  for (size_t k = 0; k < targets.size() && floor_on; ++k) {
    size_t lit = 0;
    for (float v : targets[k].pmf.pixels) lit += v > 0;
    floor_value[k] = opts.miss_floor / double(std::max<size_t>(lit, 1));
  }
  std::vector<std::unique_ptr<std::atomic<uint8_t>[]>> reach;
  std::vector<FixedPointImage> expect;
  FixedPointImage expect_out(1);
  for (const Target& t : targets) {
    const size_t npx = size_t(t.receiver.res_x) * t.receiver.res_y;
    if (opts.reachable) {
      reach.emplace_back(new std::atomic<uint8_t>[npx]);
      for (size_t i = 0; i < npx; ++i) reach.back()[i].store(0, std::memory_order_relaxed);
    }
    if (opts.expected) expect.emplace_back(npx);
  }

  // The product is zero unless the ray lands on a lit pixel of every pattern, so it is
  // evaluated only over the candidates landing on the lit pixels of one pattern, the "driver"
  // (the one whose lit pixels hold the fewest candidates). With a miss floor the other
  // patterns may be missed, the driver may not.
  const size_t np = targets.size();
  struct LitPixel {
    double x0, x1, y0, y1;  // world rectangle
    uint32_t pixel;
  };
  std::vector<std::vector<LitPixel>> lit(np);
  std::vector<std::vector<double>> cdf(np);  // per pattern: prefix sums of the pmf (fallback)
  std::vector<double> dist(np);
  size_t driver = 0;
  double driver_load = 1e300;
  double weight_total = 0;
  for (size_t k = 0; k < np; ++k) {
    const Receiver& r = targets[k].receiver;
    dist[k] = r.z - z_ref;
    weight_total += r.weight;
    const Image& pmf = targets[k].pmf;
    double acc = 0;
    cdf[k].resize(pmf.pixels.size());
    for (int row = 0; row < r.res_y; ++row)
      for (int col = 0; col < r.res_x; ++col) {
        const uint32_t px = uint32_t(row) * r.res_x + col;
        acc += pmf.pixels[px];
        cdf[k][px] = acc;
        if (!(pmf.pixels[px] > 0)) continue;
        double xa, ya, xb, yb;
        r.toWorld(col, row, xa, ya);
        r.toWorld(col + 1, row + 1, xb, yb);
        lit[k].push_back(
            {std::min(xa, xb), std::max(xa, xb), std::min(ya, yb), std::max(ya, yb), px});
      }
    const double per_pixel =
        (r.pixelWidth() / (dist[k] * g.step)) * (r.pixelHeight() / (dist[k] * g.step));
    const double load = double(lit[k].size()) * per_pixel;
    if (load < driver_load) {
      driver_load = load;
      driver = k;
    }
  }
  /// The pixel of pattern k that candidate (i, j) from (xc, yc) lands on, or -1.
  auto landing = [&](size_t k, double xc, double yc, int i, int j) -> long {
    const Receiver& r = targets[k].receiver;
    int col, row;
    if (!r.pixelOf(xc + dist[k] * g.u(i), yc + dist[k] * g.v(j), col, row)) return -1;
    return long(row) * r.res_x + col;
  };
  /// The feasible candidate nearest to the ray from (xc, yc) to (x, y) on pattern k, or -1.
  auto nearestCandidate = [&](size_t k, double xc, double yc, double x, double y) -> long {
    const long i = std::lround(((x - xc) / dist[k] - g.u0) / g.step);
    const long j = std::lround(((y - yc) / dist[k] - g.v0) / g.step);
    if (i < 0 || j < 0 || i >= g.nu || j >= g.nv || !g.feasible[g.index(int(i), int(j))]) return -1;
    return long(g.index(int(i), int(j)));
  };

  tbb::parallel_for(
      tbb::blocked_range<size_t>(0, ncells, 16), [&](const tbb::blocked_range<size_t>& br) {
        std::vector<Weighted> cand;
        for (size_t c = br.begin(); c < br.end(); ++c) {
          const int ci = int(c % o.nx), cj = int(c / o.nx);
          const double xc = -0.5 * o.width + (ci + 0.5) * o.cellWidth();
          const double yc = -0.5 * o.height + (cj + 0.5) * o.cellHeight();
          // The joint pmf (product) over the candidates landing on the drivers' lit pixels.
          auto evaluateProduct = [&]() {
            cand.clear();
            {
              const size_t s = driver;
              for (const LitPixel& lp : lit[s]) {
                const IndexRange ru = rangeFor(xc, lp.x0, lp.x1, dist[s], g.u0, g.step, g.nu);
                if (ru.empty()) continue;
                const IndexRange rv = rangeFor(yc, lp.y0, lp.y1, dist[s], g.v0, g.step, g.nv);
                for (int j = rv.lo; j <= rv.hi; ++j)
                  for (int i = ru.lo; i <= ru.hi; ++i) {
                    const size_t gi = g.index(i, j);
                    if (!g.feasible[gi] || landing(s, xc, yc, i, j) != long(lp.pixel)) continue;
                    double p = 1.0;
                    for (size_t k = 0; k < np && p > 0.0; ++k) {
                      const long px = landing(k, xc, yc, i, j);
                      double f = px >= 0 ? targets[k].pmf.pixels[size_t(px)] : 0.0;
                      f = std::max(f, floor_value[k]);
                      if (!(f > 0.0))
                        p = 0.0;
                      else
                        p *= targets[k].receiver.weight == 1.0
                                 ? f
                                 : std::pow(f, targets[k].receiver.weight);
                    }
                    if (!(p > 0.0)) continue;
                    cand.push_back({uint32_t(gi), p});
                    if (opts.reachable)
                      for (size_t k = 0; k < np; ++k) {
                        const long px = landing(k, xc, yc, i, j);
                        if (px >= 0) reach[k][size_t(px)].store(1, std::memory_order_relaxed);
                      }
                  }
              }
            }
          };
          // The fallback (the patterns' weighted sum), every candidate of their union window.
          auto evaluateSum = [&]() {
            IndexRange uu{g.nu, -1}, uv{g.nv, -1};
            for (size_t k = 0; k < np; ++k) {
              const Receiver& r = targets[k].receiver;
              IndexRange a =
                  rangeFor(xc, r.cx - 0.5 * r.w, r.cx + 0.5 * r.w, dist[k], g.u0, g.step, g.nu);
              IndexRange b =
                  rangeFor(yc, r.cy - 0.5 * r.h, r.cy + 0.5 * r.h, dist[k], g.v0, g.step, g.nv);
              uu = {std::min(uu.lo, a.lo), std::max(uu.hi, a.hi)};
              uv = {std::min(uv.lo, b.lo), std::max(uv.hi, b.hi)};
            }
            cand.clear();
            if (uu.empty() || uv.empty()) return;
            for (int j = uv.lo; j <= uv.hi; ++j)
              for (int i = uu.lo; i <= uu.hi; ++i) {
                const size_t gi = g.index(i, j);
                if (!g.feasible[gi]) continue;
                double p = 0.0;
                for (size_t k = 0; k < np; ++k) {
                  const long px = landing(k, xc, yc, i, j);
                  if (px >= 0) p += targets[k].receiver.weight * targets[k].pmf.pixels[size_t(px)];
                }
                if (p > 0.0) cand.push_back({uint32_t(gi), p});
              }
          };
          /// Samples the weighted sum as a mixture: a pattern by weight, a pixel by its pmf, a
          /// point in the pixel, the nearest feasible candidate towards it. -1 when 64 tries fail.
          auto sampleSum = [&](Rng& rng) -> long {
            for (int attempt = 0; attempt < 64; ++attempt) {
              double x = rng.uniform() * weight_total;
              size_t k = 0;
              while (k + 1 < np && x >= targets[k].receiver.weight)
                x -= targets[k].receiver.weight, ++k;
              const double u = rng.uniform() * cdf[k].back();
              const size_t px =
                  size_t(std::upper_bound(cdf[k].begin(), cdf[k].end(), u) - cdf[k].begin());
              const double fx = rng.uniform(), fy = rng.uniform();
              if (px >= cdf[k].size()) continue;
              const Receiver& r = targets[k].receiver;
              double wx, wy;
              r.toWorld(double(px % r.res_x) + fx, double(px / r.res_x) + fy, wx, wy);
              const long gi = nearestCandidate(k, xc, yc, wx, wy);
              if (gi >= 0) return gi;
            }
            return -1;
          };
          auto choose = [&](Rng& rng) -> uint32_t {
            if (opts.sample) {
              double total = 0;
              for (const Weighted& w : cand) total += w.p;
              double x = rng.uniform() * total;
              for (const Weighted& w : cand) {
                x -= w.p;
                if (x < 0) return w.index;
              }
              return cand.back().index;
            }
            // The mode; ties go to the smallest deflection, then the lowest index.
            const Weighted* best = &cand.front();
            double best_dev = 1e300;
            for (const Weighted& w : cand) {
              const int i = int(w.index % g.nu), j = int(w.index / g.nu);
              const double dev =
                  std::pow(g.u(i) - du_straight, 2) + std::pow(g.v(j) - dv_straight, 2);
              if (w.p > best->p ||
                  (w.p == best->p &&
                   (dev < best_dev || (dev == best_dev && w.index < best->index)))) {
                best = &w;
                best_dev = dev;
              }
            }
            return best->index;
          };
          /// Adds `share` of the light along candidate gi to every pattern's expected image.
          auto splat = [&](size_t gi, double share) {
            expect_out.add(0, share);
            const int i = int(gi % g.nu), j = int(gi / g.nu);
            for (size_t k = 0; k < np; ++k) {
              const long px = landing(k, xc, yc, i, j);
              if (px >= 0) expect[k].add(size_t(px), share);
            }
          };
          Rng rng(opts.seed, c);
          evaluateProduct();
          if (!cand.empty()) {
            if (opts.expected) {
              double total = 0;
              for (const Weighted& w : cand) total += w.p;
              for (const Weighted& w : cand)
                splat(w.index, w.p / total * g.transmission[w.index] / double(ncells));
            }
            const uint32_t k = choose(rng);
            field.dirs[c] = g.direction(int(k % g.nu), int(k / g.nu));
            continue;
          }
          field.missing_mask[c] = 1;
          long k = -1;
          if (opts.sample) k = sampleSum(rng);
          if (k < 0) {  // the mode, or a cell whose mixture samples all failed: every candidate
            evaluateSum();
            if (cand.empty()) {
              field.missing_mask[c] = 2;  // keeps the flat facet (straight through)
              continue;
            }
            k = long(choose(rng));
          }
          field.dirs[c] = g.direction(int(k % g.nu), int(k / g.nu));
          if (opts.expected) {
            // The mixture's expectation: every lit pixel of every pattern by weight and pmf, each
            // reached through the nearest feasible candidate towards its centre.
            cand.clear();
            double total = 0;
            for (size_t q = 0; q < np; ++q)
              for (const LitPixel& lp : lit[q]) {
                const long gi =
                    nearestCandidate(q, xc, yc, 0.5 * (lp.x0 + lp.x1), 0.5 * (lp.y0 + lp.y1));
                if (gi < 0) continue;
                const double p = targets[q].receiver.weight * targets[q].pmf.pixels[lp.pixel];
                cand.push_back({uint32_t(gi), p});
                total += p;
              }
            for (const Weighted& w : cand)
              splat(w.index, w.p / total * g.transmission[w.index] / double(ncells));
          }
        }
      });
  if (opts.reachable) {
    opts.reachable->assign(targets.size(), {});
    for (size_t k = 0; k < targets.size(); ++k) {
      const size_t npx = size_t(targets[k].receiver.res_x) * targets[k].receiver.res_y;
      auto& m = (*opts.reachable)[k];
      m.resize(npx);
      for (size_t i = 0; i < npx; ++i) m[i] = reach[k][i].load(std::memory_order_relaxed);
    }
  }
  if (opts.expected_out) *opts.expected_out = expect_out.get(0);
  if (opts.expected) {
    opts.expected->clear();
    for (size_t k = 0; k < targets.size(); ++k) {
      Image img(targets[k].receiver.res_x, targets[k].receiver.res_y);
      for (size_t i = 0; i < img.pixels.size(); ++i) img.pixels[i] = float(expect[k].get(i));
      opts.expected->push_back(std::move(img));
    }
  }
  for (uint8_t m : field.missing_mask) {
    field.missing += m != 0;
    field.unreachable += m == 2;
  }
  return field;
}

}  // namespace caustica
