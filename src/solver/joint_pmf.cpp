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

struct LitPixel {
  double x0, x1, y0, y1;  // world rectangle
  uint32_t pixel;
};

/// One solve: the patterns' lit pixels and pmfs as the cells query them, and the optional
/// outputs (reachable masks, expected images) filled in order-independent sums.
class JointPmfSolve {
 public:
  JointPmfSolve(const Scene& scene, const std::vector<Target>& targets, const DirectionGrid& g,
                const JointPmfOptions& opts)
      : o_(scene.object), targets_(targets), g_(g), opts_(opts), np_(targets.size()) {
    ncells_ = size_t(o_.nx) * o_.ny;
    field_.nx = o_.nx;
    field_.ny = o_.ny;
    field_.dirs.assign(ncells_, scene.designLight().direction);
    field_.missing_mask.assign(ncells_, 0);
    const Vec3& d_air = scene.designLight().direction;  // straight through a flat facet
    du_straight_ = d_air.x / d_air.z;
    dv_straight_ = d_air.y / d_air.z;
    const bool floor_on = opts.miss_floor > 0;
    CAUSTICA_CHECK(!(floor_on && opts.reachable), "reachable masks need miss_floor = 0");
    // Per pattern: the value a dark pixel takes in the product when light may miss it.
    floor_value_.assign(np_, 0.0);
    for (size_t k = 0; k < np_ && floor_on; ++k) {
      size_t lit = 0;
      for (float v : targets[k].pmf.pixels) lit += v > 0;
      floor_value_[k] = opts.miss_floor / double(std::max<size_t>(lit, 1));
    }
    for (const Target& t : targets) {
      const size_t npx = size_t(t.receiver.res_x) * t.receiver.res_y;
      if (opts.reachable) {
        reach_.emplace_back(new std::atomic<uint8_t>[npx]);
        for (size_t i = 0; i < npx; ++i) reach_.back()[i].store(0, std::memory_order_relaxed);
      }
      if (opts.expected) expect_.emplace_back(npx);
    }
    indexPatterns(scene.referenceZ());
  }

  DirectionField run() {
    tbb::parallel_for(tbb::blocked_range<size_t>(0, ncells_, 16),
                      [&](const tbb::blocked_range<size_t>& br) {
                        std::vector<Weighted> cand;
                        for (size_t c = br.begin(); c < br.end(); ++c) solveCell(c, cand);
                      });
    return finish();
  }

 private:
  /// The product is zero unless the ray lands on a lit pixel of every pattern, so it is
  /// evaluated only over the candidates landing on the lit pixels of one pattern, the "driver"
  /// (the one whose lit pixels hold the fewest candidates). With a miss floor the other
  /// patterns may be missed, the driver may not.
  void indexPatterns(double z_ref) {
    lit_.resize(np_);
    cdf_.resize(np_);
    dist_.resize(np_);
    double driver_load = 1e300;
    for (size_t k = 0; k < np_; ++k) {
      const Receiver& r = targets_[k].receiver;
      dist_[k] = r.z - z_ref;
      weight_total_ += r.weight;
      const Image& pmf = targets_[k].pmf;
      double acc = 0;
      cdf_[k].resize(pmf.pixels.size());
      for (int row = 0; row < r.res_y; ++row)
        for (int col = 0; col < r.res_x; ++col) {
          const uint32_t px = uint32_t(row) * r.res_x + col;
          acc += pmf.pixels[px];
          cdf_[k][px] = acc;
          if (!(pmf.pixels[px] > 0)) continue;
          double xa, ya, xb, yb;
          r.toWorld(col, row, xa, ya);
          r.toWorld(col + 1, row + 1, xb, yb);
          lit_[k].push_back(
              {std::min(xa, xb), std::max(xa, xb), std::min(ya, yb), std::max(ya, yb), px});
        }
      const double per_pixel =
          (r.pixelWidth() / (dist_[k] * g_.step)) * (r.pixelHeight() / (dist_[k] * g_.step));
      const double load = double(lit_[k].size()) * per_pixel;
      if (load < driver_load) {
        driver_load = load;
        driver_ = k;
      }
    }
  }

  /// The pixel of pattern k that candidate (i, j) from (xc, yc) lands on, or -1.
  long landing(size_t k, double xc, double yc, int i, int j) const {
    const Receiver& r = targets_[k].receiver;
    int col, row;
    if (!r.pixelOf(xc + dist_[k] * g_.u(i), yc + dist_[k] * g_.v(j), col, row)) return -1;
    return long(row) * r.res_x + col;
  }

  /// The feasible candidate nearest to the ray from (xc, yc) to (x, y) on pattern k, or -1.
  long nearestCandidate(size_t k, double xc, double yc, double x, double y) const {
    const long i = std::lround(((x - xc) / dist_[k] - g_.u0) / g_.step);
    const long j = std::lround(((y - yc) / dist_[k] - g_.v0) / g_.step);
    if (i < 0 || j < 0 || i >= g_.nu || j >= g_.nv || !g_.feasible[g_.index(int(i), int(j))])
      return -1;
    return long(g_.index(int(i), int(j)));
  }

  /// The joint pmf of candidate (i, j) from (xc, yc): the product over patterns.
  double product(double xc, double yc, int i, int j) const {
    double p = 1.0;
    for (size_t k = 0; k < np_ && p > 0.0; ++k) {
      const long px = landing(k, xc, yc, i, j);
      double f = px >= 0 ? targets_[k].pmf.pixels[size_t(px)] : 0.0;
      f = std::max(f, floor_value_[k]);
      if (!(f > 0.0))
        p = 0.0;
      else
        p *= targets_[k].receiver.weight == 1.0 ? f : std::pow(f, targets_[k].receiver.weight);
    }
    return p;
  }

  /// The joint pmf (product) over the candidates landing on the driver's lit pixels.
  void evaluateProduct(double xc, double yc, std::vector<Weighted>& cand) const {
    cand.clear();
    const size_t s = driver_;
    for (const LitPixel& lp : lit_[s]) {
      const IndexRange ru = rangeFor(xc, lp.x0, lp.x1, dist_[s], g_.u0, g_.step, g_.nu);
      if (ru.empty()) continue;
      const IndexRange rv = rangeFor(yc, lp.y0, lp.y1, dist_[s], g_.v0, g_.step, g_.nv);
      for (int j = rv.lo; j <= rv.hi; ++j)
        for (int i = ru.lo; i <= ru.hi; ++i) {
          const size_t gi = g_.index(i, j);
          if (!g_.feasible[gi] || landing(s, xc, yc, i, j) != long(lp.pixel)) continue;
          const double p = product(xc, yc, i, j);
          if (!(p > 0.0)) continue;
          cand.push_back({uint32_t(gi), p});
          if (opts_.reachable)
            for (size_t k = 0; k < np_; ++k) {
              const long px = landing(k, xc, yc, i, j);
              if (px >= 0) reach_[k][size_t(px)].store(1, std::memory_order_relaxed);
            }
        }
    }
  }

  /// The fallback (the patterns' weighted sum), every candidate of their union window.
  void evaluateSum(double xc, double yc, std::vector<Weighted>& cand) const {
    IndexRange uu{g_.nu, -1}, uv{g_.nv, -1};
    for (size_t k = 0; k < np_; ++k) {
      const Receiver& r = targets_[k].receiver;
      IndexRange a =
          rangeFor(xc, r.cx - 0.5 * r.w, r.cx + 0.5 * r.w, dist_[k], g_.u0, g_.step, g_.nu);
      IndexRange b =
          rangeFor(yc, r.cy - 0.5 * r.h, r.cy + 0.5 * r.h, dist_[k], g_.v0, g_.step, g_.nv);
      uu = {std::min(uu.lo, a.lo), std::max(uu.hi, a.hi)};
      uv = {std::min(uv.lo, b.lo), std::max(uv.hi, b.hi)};
    }
    cand.clear();
    if (uu.empty() || uv.empty()) return;
    for (int j = uv.lo; j <= uv.hi; ++j)
      for (int i = uu.lo; i <= uu.hi; ++i) {
        const size_t gi = g_.index(i, j);
        if (!g_.feasible[gi]) continue;
        double p = 0.0;
        for (size_t k = 0; k < np_; ++k) {
          const long px = landing(k, xc, yc, i, j);
          if (px >= 0) p += targets_[k].receiver.weight * targets_[k].pmf.pixels[size_t(px)];
        }
        if (p > 0.0) cand.push_back({uint32_t(gi), p});
      }
  }

  /// Samples the weighted sum as a mixture: a pattern by weight, a pixel by its pmf, a point in
  /// the pixel, the nearest feasible candidate towards it. -1 when 64 tries fail.
  long sampleSum(double xc, double yc, Rng& rng) const {
    for (int attempt = 0; attempt < 64; ++attempt) {
      double x = rng.uniform() * weight_total_;
      size_t k = 0;
      while (k + 1 < np_ && x >= targets_[k].receiver.weight) x -= targets_[k].receiver.weight, ++k;
      const double u = rng.uniform() * cdf_[k].back();
      const size_t px =
          size_t(std::upper_bound(cdf_[k].begin(), cdf_[k].end(), u) - cdf_[k].begin());
      const double fx = rng.uniform(), fy = rng.uniform();
      if (px >= cdf_[k].size()) continue;
      const Receiver& r = targets_[k].receiver;
      double wx, wy;
      r.toWorld(double(px % r.res_x) + fx, double(px / r.res_x) + fy, wx, wy);
      const long gi = nearestCandidate(k, xc, yc, wx, wy);
      if (gi >= 0) return gi;
    }
    return -1;
  }

  /// A candidate drawn in proportion to its weight, or the mode (ties go to the smallest
  /// deflection, then the lowest index).
  uint32_t choose(const std::vector<Weighted>& cand, Rng& rng) const {
    if (opts_.sample) {
      double total = 0;
      for (const Weighted& w : cand) total += w.p;
      double x = rng.uniform() * total;
      for (const Weighted& w : cand) {
        x -= w.p;
        if (x < 0) return w.index;
      }
      return cand.back().index;
    }
    const Weighted* best = &cand.front();
    double best_dev = 1e300;
    for (const Weighted& w : cand) {
      const int i = int(w.index % g_.nu), j = int(w.index / g_.nu);
      const double dev = std::pow(g_.u(i) - du_straight_, 2) + std::pow(g_.v(j) - dv_straight_, 2);
      if (w.p > best->p ||
          (w.p == best->p && (dev < best_dev || (dev == best_dev && w.index < best->index)))) {
        best = &w;
        best_dev = dev;
      }
    }
    return best->index;
  }

  /// Spreads the cell's light over `cand` in proportion to their weights, each landing point's
  /// pixel taking its share of every pattern's expected image.
  void splat(double xc, double yc, const std::vector<Weighted>& cand, double total) {
    for (const Weighted& w : cand) {
      const double share = w.p / total * g_.transmission[w.index] / double(ncells_);
      expect_out_.add(0, share);
      const int i = int(w.index % g_.nu), j = int(w.index / g_.nu);
      for (size_t k = 0; k < np_; ++k) {
        const long px = landing(k, xc, yc, i, j);
        if (px >= 0) expect_[k].add(size_t(px), share);
      }
    }
  }

  /// The mixture's expectation for a missing cell: every lit pixel of every pattern by weight
  /// and pmf, each reached through the nearest feasible candidate towards its centre.
  void splatMixture(double xc, double yc, std::vector<Weighted>& cand) {
    cand.clear();
    double total = 0;
    for (size_t q = 0; q < np_; ++q)
      for (const LitPixel& lp : lit_[q]) {
        const long gi = nearestCandidate(q, xc, yc, 0.5 * (lp.x0 + lp.x1), 0.5 * (lp.y0 + lp.y1));
        if (gi < 0) continue;
        const double p = targets_[q].receiver.weight * targets_[q].pmf.pixels[lp.pixel];
        cand.push_back({uint32_t(gi), p});
        total += p;
      }
    splat(xc, yc, cand, total);
  }

  void solveCell(size_t c, std::vector<Weighted>& cand) {
    const int ci = int(c % o_.nx), cj = int(c / o_.nx);
    const double xc = -0.5 * o_.width + (ci + 0.5) * o_.cellWidth();
    const double yc = -0.5 * o_.height + (cj + 0.5) * o_.cellHeight();
    Rng rng(opts_.seed, c);
    evaluateProduct(xc, yc, cand);
    if (!cand.empty()) {
      if (opts_.expected) {
        double total = 0;
        for (const Weighted& w : cand) total += w.p;
        splat(xc, yc, cand, total);
      }
      const uint32_t k = choose(cand, rng);
      field_.dirs[c] = g_.direction(int(k % g_.nu), int(k / g_.nu));
      return;
    }
    field_.missing_mask[c] = 1;
    long k = -1;
    if (opts_.sample) k = sampleSum(xc, yc, rng);
    if (k < 0) {  // the mode, or a cell whose mixture samples all failed: every candidate
      evaluateSum(xc, yc, cand);
      if (cand.empty()) {
        field_.missing_mask[c] = 2;  // keeps the flat facet (straight through)
        return;
      }
      k = long(choose(cand, rng));
    }
    field_.dirs[c] = g_.direction(int(k % g_.nu), int(k / g_.nu));
    if (opts_.expected) splatMixture(xc, yc, cand);
  }

  DirectionField finish() {
    if (opts_.reachable) {
      opts_.reachable->assign(np_, {});
      for (size_t k = 0; k < np_; ++k) {
        const size_t npx = size_t(targets_[k].receiver.res_x) * targets_[k].receiver.res_y;
        auto& m = (*opts_.reachable)[k];
        m.resize(npx);
        for (size_t i = 0; i < npx; ++i) m[i] = reach_[k][i].load(std::memory_order_relaxed);
      }
    }
    if (opts_.expected_out) *opts_.expected_out = expect_out_.get(0);
    if (opts_.expected) {
      opts_.expected->clear();
      for (size_t k = 0; k < np_; ++k) {
        Image img(targets_[k].receiver.res_x, targets_[k].receiver.res_y);
        for (size_t i = 0; i < img.pixels.size(); ++i) img.pixels[i] = float(expect_[k].get(i));
        opts_.expected->push_back(std::move(img));
      }
    }
    for (uint8_t m : field_.missing_mask) {
      field_.missing += m != 0;
      field_.unreachable += m == 2;
    }
    return std::move(field_);
  }

  const ObjectSpec& o_;
  const std::vector<Target>& targets_;
  const DirectionGrid& g_;
  const JointPmfOptions& opts_;
  size_t np_, ncells_ = 0;
  DirectionField field_;
  double du_straight_ = 0, dv_straight_ = 0, weight_total_ = 0;
  std::vector<double> floor_value_;
  std::vector<std::unique_ptr<std::atomic<uint8_t>[]>> reach_;
  std::vector<FixedPointImage> expect_;
  FixedPointImage expect_out_{1};
  std::vector<std::vector<LitPixel>> lit_;
  std::vector<std::vector<double>> cdf_;  // per pattern: prefix sums of the pmf (fallback)
  std::vector<double> dist_;
  size_t driver_ = 0;
};

}  // namespace

DirectionField solveJointPmf(const Scene& scene, const std::vector<Target>& targets,
                             const DirectionGrid& g, const JointPmfOptions& opts) {
  return JointPmfSolve(scene, targets, g, opts).run();
}

}  // namespace caustica
