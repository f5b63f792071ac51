#include "solver/joint_pmf.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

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
  const double du_straight = g.d_in.x / g.d_in.z, dv_straight = g.d_in.y / g.d_in.z;

  tbb::parallel_for(tbb::blocked_range<size_t>(0, ncells, 64), [&](const tbb::blocked_range<size_t>& br) {
    std::vector<Weighted> cand;
    for (size_t c = br.begin(); c < br.end(); ++c) {
      const int ci = int(c % o.nx), cj = int(c / o.nx);
      const double xc = -0.5 * o.width + (ci + 0.5) * o.cellWidth();
      const double yc = -0.5 * o.height + (cj + 0.5) * o.cellHeight();
      // Joint pmf (product) over the intersection of every pattern's reachable window; the
      // fallback (weighted sum) over their union.
      auto evaluate = [&](bool product) {
        IndexRange ru{0, g.nu - 1}, rv{0, g.nv - 1};
        IndexRange uu{g.nu, -1}, uv{g.nv, -1};
        for (const Target& t : targets) {
          const Receiver& r = t.receiver;
          const double dist = r.z - z_ref;
          IndexRange a = rangeFor(xc, r.cx - 0.5 * r.w, r.cx + 0.5 * r.w, dist, g.u0, g.step, g.nu);
          IndexRange b = rangeFor(yc, r.cy - 0.5 * r.h, r.cy + 0.5 * r.h, dist, g.v0, g.step, g.nv);
          ru = {std::max(ru.lo, a.lo), std::min(ru.hi, a.hi)};
          rv = {std::max(rv.lo, b.lo), std::min(rv.hi, b.hi)};
          uu = {std::min(uu.lo, a.lo), std::max(uu.hi, a.hi)};
          uv = {std::min(uv.lo, b.lo), std::max(uv.hi, b.hi)};
        }
        if (!product) {
          ru = uu;
          rv = uv;
        }
        cand.clear();
        if (ru.empty() || rv.empty()) return;
        for (int j = rv.lo; j <= rv.hi; ++j)
          for (int i = ru.lo; i <= ru.hi; ++i) {
            const size_t gi = g.index(i, j);
            if (!g.feasible[gi]) continue;
            double p = product ? 1.0 : 0.0;
            for (const Target& t : targets) {
              const Receiver& r = t.receiver;
              const double dist = r.z - z_ref;
              int col, row;
              double f = 0.0;
              if (r.pixelOf(xc + dist * g.u(i), yc + dist * g.v(j), col, row)) f = t.pmf.at(col, row);
              if (product) {
                if (f <= 0.0) {
                  p = 0.0;
                  break;
                }
                p *= r.weight == 1.0 ? f : std::pow(f, r.weight);
              } else {
                p += r.weight * f;
              }
            }
            if (p > 0.0) cand.push_back({uint32_t(gi), p});
          }
      };
      auto choose = [&]() -> uint32_t {
        if (opts.sample) {
          double total = 0;
          for (const Weighted& w : cand) total += w.p;
          Rng rng(opts.seed, c);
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
          const double dev = std::pow(g.u(i) - du_straight, 2) + std::pow(g.v(j) - dv_straight, 2);
          if (w.p > best->p || (w.p == best->p && dev < best_dev)) {
            best = &w;
            best_dev = dev;
          }
        }
        return best->index;
      };
      evaluate(true);
      if (cand.empty()) {
        field.missing_mask[c] = 1;
        evaluate(false);
        if (cand.empty()) {
          field.missing_mask[c] = 2;  // keeps the flat facet (straight through)
          continue;
        }
      }
      const uint32_t k = choose();
      field.dirs[c] = g.direction(int(k % g.nu), int(k / g.nu));
    }
  });
  for (uint8_t m : field.missing_mask) {
    field.missing += m != 0;
    field.unreachable += m == 2;
  }
  return field;
}

}  // namespace caustica
