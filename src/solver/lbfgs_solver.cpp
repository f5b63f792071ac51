#include "solver/lbfgs_solver.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/partitioner.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <deque>

#include "core/error.h"
#include "core/rng.h"
#include "image/image.h"
#include "metrics/metrics.h"
#include "optics/optics.h"
#include "scene/illumination.h"
#include "solver/candidates.h"
#include "solver/fast_model.h"
#include "solver/optimize.h"
#include "solver/pillbox.h"
#include "solver/registry.h"
#include "solver/tent.h"

namespace caustica {
namespace {

/// One pattern at one pyramid level.
struct LevelImage {
  int w = 0, h = 0;
  double pw = 0, ph = 0;         // pixel size, mm
  double x_left = 0, y_top = 0;  // world x of column 0's outer edge (+x side), y of row 0's (+y)
  double dist = 0;               // reference plane to receiver, mm
  double weight = 1, inv_norm = 1;
  double len_x = 1, len_y = 1;  // footprint size in pixels (at least one pixel)
  /// The footprint is at least a pixel wide without widening, so its tilt's scaling of its
  /// sides (Problem::sideScales) shows; narrower ones are widened to a pixel and keep it.
  bool tilt_scales = false;
  double cell_x = 1, cell_y = 1;     // the cell's plan in pixels (len_x is its beam's, spread)
  size_t light = 0;                  // index into the scene's lights
  Pillbox blur;                      // the light source's image at this distance (may be empty)
  std::vector<double> target;        // unit sum
  std::vector<double> pixel_weight;  // per pixel, with opts.dark_weight (empty: all 1)
  /// The target's coarser copies (each the last one tent-shrunk by 2, shrinkByTwo), compared
  /// too, with opts.coarse_weight: a residual that only the pixel under a box sees gives no
  /// box in a uniformly lit dark area a reason to leave; the coarse copies' residuals, spread
  /// back by linear interpolation, slope towards where light is missing.
  struct Coarse {
    int w = 0, h = 0;
    double inv_norm = 0;  // weight / |target|^2 (opts.coarse_weight included)
    std::vector<double> target;
  };
  std::vector<Coarse> coarse;
  /// On the finest level of a supersampled solve (LbfgsOptions::supersample = f): the
  /// receiver's own grid, each of its pixels the sum of f x f pixels inside the margin,
  /// compared too with opts.receiver_weight; empty elsewhere.
  struct OwnGrid {
    int f = 0, w = 0, h = 0, mx = 0, my = 0;  // factor, size, the fine image's margins
    double inv_norm = 0;                      // weight / |target|^2
    std::vector<double> target;
  } own;
};

/// Overlaps of [lo, lo + len] (len >= 1, inv = 1 / len) with the unit intervals [p, p + 1], p in
/// [0, n), as fractions of len, and their derivatives with respect to lo.
constexpr int kMaxFootprint = 64;  // pixels per axis; wider footprints are clamped (LevelImage)

struct Overlap {
  int first = 0;
  int count = 0;
  double w[kMaxFootprint + 2], dw[kMaxFootprint + 2];
  /// d w / d hi of the last pixel (hi = lo + len, lo fixed): 1 / len where hi lies inside it.
  double grow = 0;
};

/// floor(x) for |x| < 2^31, without a call to libm (the hottest loop of the solver).
inline int floorInt(double x) {
  const int i = int(x);
  return i - (x < double(i));
}

inline void overlap(double lo, double len, double inv, int n, Overlap& o) {
  o.first = 0;
  o.count = 0;
  o.grow = 0.0;
  const double hi = lo + len;
  if (!(hi > 0 && lo < n)) return;  // off the image (or not a number)
  const int p0 = std::max(0, floorInt(lo));
  const int p1 = std::min(n - 1, -floorInt(-hi) - 1);  // ceil(hi) - 1
  // Every pixel from p0 to p1 overlaps (len >= 1 > 0): the first and the last in part, and
  // only they move with lo; those between are covered whole.
  o.first = p0;
  o.count = std::min(p1 - p0 + 1, kMaxFootprint + 2);
  for (int k = 0; k < o.count; ++k) {
    o.w[k] = inv;
    o.dw[k] = 0.0;
  }
  for (const int k : {0, o.count - 1}) {
    const int p = p0 + k;
    const double a = std::max(lo, double(p)), b = std::min(hi, p + 1.0);
    o.w[k] = (b - a) * inv;
    o.dw[k] = (hi < p + 1.0 ? inv : 0.0) - (lo > p ? inv : 0.0);
  }
  o.grow = hi < p0 + o.count ? inv : 0.0;
}

void blurTarget(std::vector<double>& img, int w, int h, double bx, double by) {
  if (bx > 0) {
    const double side = bx / 8, mid = 1 - bx / 4;
    std::vector<double> row(w);
    for (int y = 0; y < h; ++y) {
      double* p = &img[size_t(y) * w];
      for (int x = 0; x < w; ++x)
        row[x] = mid * p[x] + side * ((x > 0 ? p[x - 1] : 0) + (x + 1 < w ? p[x + 1] : 0));
      std::copy(row.begin(), row.end(), p);
    }
  }
  if (by > 0) {
    const double side = by / 8, mid = 1 - by / 4;
    std::vector<double> col(h);
    for (int x = 0; x < w; ++x) {
      for (int y = 0; y < h; ++y)
        col[y] =
            mid * img[size_t(y) * w + x] + side * ((y > 0 ? img[size_t(y - 1) * w + x] : 0) +
                                                   (y + 1 < h ? img[size_t(y + 1) * w + x] : 0));
      for (int y = 0; y < h; ++y) img[size_t(y) * w + x] = col[y];
    }
  }
}

/// The light at every cell as the model needs it. Variables are the cells' exit directions for
/// the design light (pattern 0's): t_c = (d_x / d_z, d_y / d_z) around its straight-through
/// direction, within the feasible disc. A pattern lit by another light sees the direction
/// the same facet gives that light's rays (exact refraction, Jacobian by central differences).
struct CellFrames {
  std::vector<double> tx, ty;        ///< straight through, design light
  double radius = 0;                 ///< feasible disc of t, the smallest over the cells
  std::vector<Illumination> lights;  ///< per scene light
  size_t design = 0;                 ///< the design light's index
  double ior = 1.49;
};

CellFrames cellFrames(const Scene& scene) {
  const ObjectSpec& o = scene.object;
  CellFrames f;
  f.ior = o.ior;
  for (const Light& l : scene.lights) f.lights.push_back(illuminate(o, l));
  f.design = size_t(scene.patterns[0].light);
  const Illumination& il = f.lights[f.design];
  const size_t n = il.cells.size();
  f.tx.resize(n);
  f.ty.resize(n);
  for (size_t c = 0; c < n; ++c) {
    const Vec3& d = il.cells[c].d_air;
    f.tx[c] = d.x / d.z;
    f.ty[c] = d.y / d.z;
  }
  // The radius varies smoothly over the cells (it does not vary under parallel light): the
  // smallest over the corners, the edges' midpoints and the centre is used for every cell.
  f.radius = 1e300;
  const int samples = scene.designLight().kind == Light::Kind::Directional ? 1 : 3;
  for (int a = 0; a < samples; ++a)
    for (int b = 0; b < samples; ++b) {
      const size_t c = size_t((o.ny - 1) * b / 2) * o.nx + size_t((o.nx - 1) * a / 2);
      f.radius =
          std::min(f.radius, feasibleDeflectionRadius(o.surface, il.cells[c].d_in,
                                                      il.cells[c].d_air, o.ior, o.max_tilt_deg));
    }
  return f;
}

/// t of cell c from the variables s (2 per cell): t = t_in + R s / sqrt(1 + |s|^2), inside the
/// feasible disc of radius R whatever s is.
void directionOf(const std::vector<double>& s, size_t c, const CellFrames& f, double& tx,
                 double& ty) {
  const double sx = s[2 * c], sy = s[2 * c + 1];
  const double q = f.radius / std::sqrt(1.0 + sx * sx + sy * sy);
  tx = f.tx[c] + q * sx;
  ty = f.ty[c] + q * sy;
}

/// The exit direction (u, v) that cell c's facet, aimed to turn the design light into t,
/// gives light `l`; false when that light meets it past the critical angle.
bool exitFor(const CellFrames& f, size_t l, size_t c, double tx, double ty, double& u, double& v) {
  const Vec3 n = f.lights[f.design].normalFor(c, normalize(Vec3{tx, ty, 1.0}));
  const auto out = f.lights[l].leave(c, n);
  if (!out || !(out->z > 1e-6)) return false;
  u = out->x / out->z;
  v = out->y / out->z;
  return true;
}

/// exitFor and its Jacobian J (row-major, d(u, v) / d(tx, ty)).
bool exitWithJacobian(const CellFrames& f, size_t l, size_t c, double tx, double ty, double& u,
                      double& v, double J[4]) {
  if (!exitFor(f, l, c, tx, ty, u, v)) return false;
  const double h = 1e-6;
  double up, vp, um, vm;
  for (int b = 0; b < 2; ++b) {
    const double dx = b == 0 ? h : 0, dy = b == 0 ? 0 : h;
    if (!exitFor(f, l, c, tx + dx, ty + dy, up, vp) || !exitFor(f, l, c, tx - dx, ty - dy, um, vm))
      return false;
    J[b] = (up - um) / (2 * h);
    J[2 + b] = (vp - vm) / (2 * h);
  }
  return true;
}

/// The solver's long vectors in fixed chunks, each on its own task: fn(first, last) per chunk.
/// These loops, and every loop over the cells in an evaluation, split their range evenly
/// between the threads in the same way every time (tbb::static_partitioner): a cell's
/// variables, direction, slopes and gradient then stay in one core's cache from one loop to
/// the next, where each loop's own split sent them between the cores (the single star at 256^2:
/// solve 2.38 -> 2.31 s; with the cells' loops alone split so, no faster).
constexpr size_t kVectorChunk = 16384;
template <class Fn>
void forChunks(size_t n, const Fn& fn) {
  const size_t chunks = (n + kVectorChunk - 1) / kVectorChunk;
  if (chunks <= 1) return fn(size_t(0), n);
  tbb::parallel_for(
      tbb::blocked_range<size_t>(0, chunks),
      [&](const tbb::blocked_range<size_t>& r) {
        for (size_t c = r.begin(); c < r.end(); ++c)
          fn(c * kVectorChunk, std::min(n, (c + 1) * kVectorChunk));
      },
      tbb::static_partitioner());
}

/// Sums per fixed chunk (each on its own task) added in chunk order, so the same on any thread
/// count.
template <class ChunkSum>
double orderedSum(size_t n, const ChunkSum& chunk_sum) {
  std::vector<double> part(std::max<size_t>((n + kVectorChunk - 1) / kVectorChunk, 1), 0.0);
  forChunks(
      n, [&](size_t first, size_t last) { part[first / kVectorChunk] = chunk_sum(first, last); });
  double sum = 0;
  for (double v : part) sum += v;
  return sum;
}

/// orderedSum over the pixels of a w-wide image of n pixels inside `rect`, `term(i)` per pixel
/// i: the same chunks added in the same order, each chunk's pixels in index order, the
/// pixels outside `rect` left out. Where their terms are zero (adding a zero changes no sum)
/// that is orderedSum over every pixel, bit for bit.
template <class Term>
double orderedRectSum(size_t n, int w, const PixelRect& rect, const Term& term) {
  return orderedSum(n, [&](size_t first, size_t last) {
    double part = 0;
    if (rect.empty()) return part;
    const size_t width = size_t(w), y_end = std::min((last - 1) / width + 1, size_t(rect.y1));
    for (size_t y = std::max(first / width, size_t(rect.y0)); y < y_end; ++y) {
      const size_t row = y * width;
      const size_t i1 = std::min(last, row + size_t(rect.x1));
      for (size_t i = std::max(first, row + size_t(rect.x0)); i < i1; ++i) part += term(i);
    }
    return part;
  });
}

/// The pixels where `img` (w wide) is not zero.
PixelRect supportOf(const std::vector<double>& img, int w) {
  PixelRect r;
  for (size_t i = 0; i < img.size(); ++i)
    if (img[i] != 0) {
      const int x = int(i % size_t(w)), y = int(i / size_t(w));
      r.add({x, y, x + 1, y + 1});
    }
  return r;
}

class Problem {
 public:
  /// `bounds`: when not empty, three per pattern (the largest shift in x and y and change of
  /// distance, mm), and the variables end with three per pattern moving its receiver within
  /// them (shift = bound * tanh(variable)).
  Problem(const Scene& scene, const std::vector<LevelImage>& images, const CellFrames& frames,
          double smoothness, const std::vector<double>& bounds = {}, double integrability = 0)
      : o_(scene.object),
        images_(images),
        f_(frames),
        smooth_(smoothness),
        bounds_(bounds),
        integrability_(integrability) {
    n_ = size_t(o_.nx) * o_.ny;
    residual_.resize(images.size());
    parts_.resize(images.size());
    lit_rects_.resize(images.size());
    coarse_scratch_.resize(images.size());
    centre_x_.resize(n_);
    centre_y_.resize(n_);
    for (size_t c = 0; c < n_; ++c) {
      const int i = int(c % o_.nx), j = int(c / o_.nx);
      centre_x_[c] = -0.5 * o_.width + (i + 0.5) * o_.cellWidth();
      centre_y_[c] = -0.5 * o_.height + (j + 0.5) * o_.cellHeight();
    }
    move_.assign(3 * images.size(), 0.0);
    for (const LevelImage& L : images) tilt_scales_ = tilt_scales_ || L.tilt_scales;
    // Every pixel that a target or the receiver's own grid covers is computed on every
    // evaluation; the others only where light lands (Problem::dataLoss).
    fixed_rect_.resize(images.size());
    for (size_t k = 0; k < images.size(); ++k) {
      const LevelImage& L = images[k];
      PixelRect& q = fixed_rect_[k];
      q = L.blur.empty() ? supportOf(L.target, L.w) : PixelRect::whole(L.w, L.h);
      const LevelImage::OwnGrid& R = L.own;
      if (!R.target.empty()) q.add({R.mx, R.my, R.mx + R.w * R.f, R.my + R.h * R.f});
    }
    need_slopes_ = tilt_scales_ || integrability_ > 0;
    for (const Illumination& il : f_.lights) {
      bool any = false;
      for (const CellLight& cl : il.cells) any = any || cl.d_in.x != 0 || cl.d_in.y != 0;
      aslant_.push_back(any && !std::isfinite(il.source_distance));
    }
  }

  double evaluate(const std::vector<double>& s, std::vector<double>& grad) {
    std::vector<double>& t = t_;
    t.resize(2 * n_);
    slopes_.resize(need_slopes_ ? 6 * n_ : 0);
    tbb::parallel_for(
        tbb::blocked_range<size_t>(0, n_, 4096),
        [&](const tbb::blocked_range<size_t>& br) {
          for (size_t c = br.begin(); c < br.end(); ++c) {
            directionOf(s, c, f_, t[2 * c], t[2 * c + 1]);
            if (need_slopes_)
              facetSlopes(c, t[2 * c], t[2 * c + 1], slopes_[6 * c], slopes_[6 * c + 1],
                          &slopes_[6 * c + 2]);
          }
        },
        tbb::static_partitioner());
    const bool placing = !bounds_.empty();
    const size_t nk = images_.size();
    if (placing)
      for (size_t i = 0; i < 3 * nk; ++i) move_[i] = bounds_[i] * std::tanh(s[2 * n_ + i]);
    double f = dataLoss(t) + (integrability_ > 0 ? curlLoss() : 0.0);
    // Per cell and pattern: d loss / d (shift x, shift y, distance), summed in cell order below.
    std::vector<double>& dmove = dmove_;
    dmove.assign(placing ? 3 * nk * n_ : 0, 0.0);
    grad.assign(2 * n_, 0.0);
    std::vector<double>& off = off_;
    off.assign(n_, 0.0);
    tbb::parallel_for(
        tbb::blocked_range<size_t>(0, n_, 256),
        [&](const tbb::blocked_range<size_t>& br) {
          for (size_t c = br.begin(); c < br.end(); ++c)
            cellGradient(c, s, t, grad, off[c], placing ? &dmove[c * nk * 3] : nullptr);
        },
        tbb::static_partitioner());
    const double smooth_f = smooth_ > 0 ? smoothLoss(t) : 0.0;
    for (double v : off) f += v;
    if (placing) {
      grad.resize(2 * n_ + 3 * nk, 0.0);
      for (size_t i = 0; i < 3 * nk; ++i) {
        double g = 0;
        for (size_t c = 0; c < n_; ++c) g += dmove[c * 3 * nk + i];
        const double th = std::tanh(s[2 * n_ + i]);
        grad[2 * n_ + i] = g * bounds_[i] * (1 - th * th);
      }
    }
    return f + smooth_ * smooth_f;
  }

 private:
  /// The light cell c's facet catches of light `light` (Illumination::catchAt), the facet being
  /// the one that turns the design light into t = (tx, ty); 1 where that light meets the front
  /// along z (so nothing to compute for it), and under a lamp. A lamp's light also reaches a
  /// cell more or less with the height the facet ends at, which the solver does not know (the
  /// fast model, after the heights, has both): with the tilt's part alone the lamp example read
  /// 0.0140 traced instead of 0.0108. With `dx`, `dy`: its derivatives in t as well (central
  /// differences; the catchment is smooth in t).
  double catchFor(size_t light, size_t c, double tx, double ty, double* dx = nullptr,
                  double* dy = nullptr) const {
    if (!aslant_[light]) return 1.0;
    const Vec3& d = f_.lights[light].cells[c].d_in;
    if (d.x == 0 && d.y == 0) return 1.0;
    const Illumination& design = f_.lights[f_.design];
    auto at = [&](double x, double y) {
      const Vec3 n = design.normalFor(c, normalize(Vec3{x, y, 1.0}));
      return catchment(d, -n.x / n.z, -n.y / n.z);
    };
    if (dx) {
      constexpr double h = 1e-6;
      *dx = (at(tx + h, ty) - at(tx - h, ty)) / (2 * h);
      *dy = (at(tx, ty + h) - at(tx, ty - h)) / (2 * h);
    }
    return at(tx, ty);
  }

  /// Cells [first, last)'s boxes added to pattern k's image e; returns the pixels they cover.
  PixelRect splat(size_t k, const std::vector<double>& t, size_t first, size_t last,
                  std::vector<double>& e) const {
    const LevelImage& L = images_[k];
    Overlap ox, oy;
    PixelRect lit_px;
    const std::vector<CellLight>& lit = f_.lights[L.light].cells;
    for (size_t c = first; c < last; ++c) {
      double u = t[2 * c], v = t[2 * c + 1];
      if (L.light != f_.design && !exitFor(f_, L.light, c, t[2 * c], t[2 * c + 1], u, v)) continue;
      boxOn(k, c, u, v, nullptr, nullptr, ox, oy);
      if (ox.count == 0 || oy.count == 0) continue;
      lit_px.add({ox.first, oy.first, ox.first + ox.count, oy.first + oy.count});
      const double share = lit[c].share * catchFor(L.light, c, t[2 * c], t[2 * c + 1]);
      for (int b = 0; b < oy.count; ++b)
        for (int a = 0; a < ox.count; ++a)
          e[size_t(oy.first + b) * L.w + ox.first + a] += share * ox.w[a] * oy.w[b];
    }
    return lit_px;
  }

  /// Zeroes `rect` of the w-wide image img.
  static void clear(std::vector<double>& img, int w, const PixelRect& rect) {
    for (int y = rect.y0; y < rect.y1; ++y)
      std::fill(img.begin() + ptrdiff_t(y) * w + rect.x0, img.begin() + ptrdiff_t(y) * w + rect.x1,
                0.0);
  }

  /// Pattern k's image of the boxes: the cells in a fixed number of slices (one per 4096 cells,
  /// at most 4, fewer where clearing and adding the slices' images would cost more than the
  /// cells), each splatted into its own image on its own task and the images added in slice
  /// order, so the sums are the same on any thread count. The images are kept from one
  /// evaluation to the next (fresh large buffers cost a page fault per 4 KiB every time), and
  /// only the pixels the last evaluation lit are cleared and added (lit_rects_): with the
  /// dark margin around every target, the single star's finest images at 256^2 are lit on
  /// 30% of their pixels. Per-pixel work in the loss follows the same rectangles (dataLoss):
  /// the single star's 256^2 solve 2.26 -> 2.17 s, the four bars' 5.71 -> 5.32 s, same bits.
  /// The slices' cost is counted on the pixels the last evaluation lit (a slice's clearing and
  /// adding follow its lit rectangle), not on the whole image, which left the finest two
  /// levels of a 256^2 grid on one slice and one core: the four bars' 256^2 solve 11.7 ->
  /// 10.6 s (median of 3 alternating runs on a slow period of the 2-core machine; the single
  /// star's, within the noise, the same STL), for 0.1-0.27 GB more at 512^2 (the slices'
  /// images). Capping the slices by the pattern count (4 / patterns) read as slow as before.
  std::vector<double>& boxImage(size_t k, const std::vector<double>& t) {
    const LevelImage& L = images_[k];
    const size_t pixels = size_t(L.w) * L.h;
    std::vector<std::vector<double>>& part = parts_[k];
    std::vector<PixelRect>& lit = lit_rects_[k];  // where each slice's image is not zero
    const bool kept = !part.empty() && part[0].size() == pixels;
    const size_t cleared = kept ? lit[0].area() : pixels;  // per slice: cleared, then added
    size_t slices = std::clamp<size_t>(n_ / 4096, 1, 4);
    while (slices > 1 && slices * cleared > 16 * n_) --slices;
    part.resize(slices);
    lit.resize(slices);
    tbb::parallel_for(
        tbb::blocked_range<size_t>(0, slices),
        [&](const tbb::blocked_range<size_t>& r) {
          for (size_t q = r.begin(); q < r.end(); ++q) {
            if (part[q].size() != pixels)
              part[q].assign(pixels, 0.0);
            else
              clear(part[q], L.w, lit[q]);  // the last evaluation's light
            lit[q] = splat(k, t, q * n_ / slices, (q + 1) * n_ / slices, part[q]);
          }
        },
        tbb::static_partitioner());
    PixelRect all;
    for (const PixelRect& q : lit) all.add(q);
    if (slices > 1) {  // every lit pixel's slices added in slice order, the pixels in parallel
      forChunks(pixels, [&](size_t first, size_t last) {
        for (int y = all.y0; y < all.y1; ++y) {
          const size_t row = size_t(y) * L.w;
          const size_t i0 = std::max(first, row + all.x0), i1 = std::min(last, row + all.x1);
          for (size_t q = 1; q < slices; ++q)
            for (size_t i = i0; i < i1; ++i) part[0][i] += part[q][i];
        }
      });
      lit[0] = all;
    }
    return part[0];
  }

  /// The images of the boxes and their residuals against the targets, one pattern per task;
  /// returns the data term.
  double dataLoss(const std::vector<double>& t) {
    std::vector<double> loss(images_.size(), 0.0);
    tbb::parallel_for(size_t(0), images_.size(), [&](size_t k) {
      const LevelImage& L = images_[k];
      std::vector<double>& e = boxImage(k, t);
      convolve(e, L.w, L.h, L.blur);  // the source's size blurs every cell's box
      if (!L.blur.empty()) lit_rects_[k][0] = PixelRect::whole(L.w, L.h);  // spread everywhere
      // The pixels computed: where light landed, the target and the receiver's own grid
      // (fixed_rect_; with a blur, every pixel). Elsewhere the image and the target are zero,
      // so the loss gains nothing there, and the residual is read nowhere (a cell's gradient
      // reads it under the cell's box only).
      PixelRect q = fixed_rect_[k];
      q.add(lit_rects_[k][0]);
      std::vector<double>& r = residual_[k];
      r.resize(e.size());
      const double scale = 2.0 * L.weight * L.inv_norm;
      const double sum = orderedRectSum(e.size(), L.w, q, [&](size_t i) {
        const double d = e[i] - L.target[i];
        const double m = L.pixel_weight.empty() ? 1.0 : L.pixel_weight[i];
        r[i] = scale * m * d;
        return m * d * d;
      });
      loss[k] = L.weight * L.inv_norm * sum + coarseLoss(k, e, q, r) + receiverLoss(L, e, r);
      convolve(r, L.w, L.h, L.blur);  // back through the (symmetric) blur
    });
    double f = 0;
    for (double v : loss) f += v;
    return f;
  }

  /// The coarse copies' part of pattern k's loss for its image e; their gradient with respect
  /// to e added to r. `q`: the pixels of e and r computed (dataLoss); each copy's are those
  /// its tent spreads the finer copy's onto (PixelRect::shrunk), outside which its image and
  /// its target are zero: the sums are those over every pixel, bit for bit.
  double coarseLoss(size_t k, const std::vector<double>& e, const PixelRect& q,
                    std::vector<double>& r) {
    const LevelImage& L = images_[k];
    const size_t n = L.coarse.size();
    if (n == 0) return 0.0;
    CoarseScratch& m = coarse_scratch_[k];
    m.img.resize(n);
    m.res.resize(n);
    m.rect.resize(n);
    double loss = 0;
    for (size_t l = 0; l < n; ++l) {  // down: every copy's image and residual
      const LevelImage::Coarse& C = L.coarse[l];
      if (l == 0) {
        shrinkByTwo(e, L.w, L.h, m.img[0], m.rows, q);
        m.rect[0] = q.shrunk(L.w, L.h);
      } else {
        const LevelImage::Coarse& F = L.coarse[l - 1];
        shrinkByTwo(m.img[l - 1], F.w, F.h, m.img[l], m.rows, m.rect[l - 1]);
        m.rect[l] = m.rect[l - 1].shrunk(F.w, F.h);
      }
      const std::vector<double>& img = m.img[l];
      std::vector<double>& res = m.res[l];
      res.resize(img.size());
      const double sum = orderedRectSum(img.size(), C.w, m.rect[l], [&](size_t i) {
        const double d = img[i] - C.target[i];
        res[i] = 2.0 * C.inv_norm * d;
        return d * d;
      });
      loss += C.inv_norm * sum;
    }
    // Up: every residual grown into the next finer one's, the finest copy's into r.
    for (size_t l = n; l-- > 1;)
      addGrownByTwo(m.res[l], L.coarse[l - 1].w, L.coarse[l - 1].h, m.res[l - 1], m.rows,
                    m.rect[l - 1]);
    addGrownByTwo(m.res[0], L.w, L.h, r, m.rows, q);
    return loss;
  }

  /// The receiver grid's part of a supersampled level's loss (LevelImage::own) for its image
  /// e; its gradient with respect to e added to r.
  static double receiverLoss(const LevelImage& L, const std::vector<double>& e,
                             std::vector<double>& r) {
    const LevelImage::OwnGrid& R = L.own;
    if (R.target.empty()) return 0.0;
    double sum = 0;
    for (int y = 0; y < R.h; ++y)
      for (int x = 0; x < R.w; ++x) {
        const size_t first = size_t(R.my + y * R.f) * L.w + R.mx + x * R.f;
        double v = 0;
        for (int b = 0; b < R.f; ++b)
          for (int a = 0; a < R.f; ++a) v += e[first + size_t(b) * L.w + a];
        const double d = v - R.target[size_t(y) * R.w + x];
        sum += d * d;
        const double g = 2.0 * R.inv_norm * d;
        for (int b = 0; b < R.f; ++b)
          for (int a = 0; a < R.f; ++a) r[first + size_t(b) * L.w + a] += g;
      }
    return R.inv_norm * sum;
  }

  /// Cell c's gradient: with respect to its box's corner on every pattern, then t, then s.
  /// `off` receives its off-canvas penalty; `dmove` (3 per pattern) d loss / d receiver move.
  void cellGradient(size_t c, const std::vector<double>& s, const std::vector<double>& t,
                    std::vector<double>& grad, double& off, double* dmove) const {
    Overlap ox, oy;
    double gx = 0, gy = 0;
    for (size_t k = 0; k < images_.size(); ++k) {
      const LevelImage& L = images_[k];
      const std::vector<double>& r = residual_[k];
      double u = t[2 * c], v = t[2 * c + 1];
      double J[4] = {1, 0, 0, 1};
      if (L.light != f_.design &&
          !exitWithJacobian(f_, L.light, c, t[2 * c], t[2 * c + 1], u, v, J)) {
        if (dmove) std::fill(dmove + 3 * k, dmove + 3 * k + 3, 0.0);
        continue;
      }
      const double lit_share = f_.lights[L.light].cells[c].share;
      double dcx = 0, dcy = 0;  // d catchment / d t
      const double catch_c = catchFor(L.light, c, t[2 * c], t[2 * c + 1], &dcx, &dcy);
      const double share = lit_share * catch_c;
      double ds[4];
      const Box box = boxOn(k, c, u, v, J, ds, ox, oy);
      const double cx = box.cx, cy = box.cy, len_x = box.len_x, len_y = box.len_y;
      // The residual under the box row by row: weighed by the box's weights (sum), by their
      // derivatives along x (dlx) and y (dly), and its last column's (last_x, for the sides).
      double dlx = 0, dly = 0, sum = 0, last_x = 0, last_row = 0;
      for (int b = 0; b < (ox.count > 0 ? oy.count : 0); ++b) {
        const double* row = &r[size_t(oy.first + b) * L.w + ox.first];
        double rw = 0, rd = 0;
        for (int a = 0; a < ox.count; ++a) {
          rw += row[a] * ox.w[a];
          rd += row[a] * ox.dw[a];
        }
        dlx += rd * oy.w[b];
        dly += rw * oy.dw[b];
        sum += rw * oy.w[b];
        last_x += row[ox.count - 1] * oy.w[b];
        last_row = rw;
      }
      // The sides' lengths move with t through the facet's tilt (sideScales), the centre
      // fixed: every weight shrinks by w / len, the ends move half the change each way, and
      // the last pixel grows (Overlap::grow). A side widened to a pixel does not move.
      if (L.tilt_scales) {
        const double dsx = ox.grow * last_x - sum / len_x - 0.5 * dlx;
        const double dsy = oy.grow * last_row - sum / len_y - 0.5 * dly;
        const double gsx = len_x > 1.0 ? share * dsx * L.cell_x : 0.0;
        const double gsy = len_y > 1.0 ? share * dsy * L.cell_y : 0.0;
        gx += gsx * ds[0] + gsy * ds[2];
        gy += gsx * ds[1] + gsy * ds[3];
      }
      if (dcx != 0 || dcy != 0) {  // the light the facet catches moves with its tilt
        gx += sum * lit_share * dcx;
        gy += sum * lit_share * dcy;
      }
      // d loss / d (box centre), the data term and, off the canvas where the images see
      // nothing, a quadratic pull back to its edge.
      double glx = share * dlx, gly = share * dly;
      const double mu = L.weight * L.inv_norm * lit_share * lit_share;
      const double ex = cx < 0 ? cx : (cx > L.w ? cx - L.w : 0.0);
      const double ey = cy < 0 ? cy : (cy > L.h ? cy - L.h : 0.0);
      if (ex != 0 || ey != 0) {
        off += mu * (ex * ex + ey * ey);
        glx += 2 * mu * ex;
        gly += 2 * mu * ey;
      }
      // Columns run towards -x and rows towards -y: d(lo)/dt = -dist / pixel.
      const double dist = L.dist + move_[3 * k + 2];
      const double gu = glx * (-dist / L.pw), gv = gly * (-dist / L.ph);
      gx += gu * J[0] + gv * J[2];
      gy += gu * J[1] + gv * J[3];
      if (dmove) {
        double* d = &dmove[k * 3];
        d[0] = glx / L.pw;
        d[1] = gly / L.ph;
        d[2] = -(glx * u / L.pw + gly * v / L.ph);
      }
    }
    if (integrability_ > 0) {
      gx += curl_grad_[2 * c];
      gy += curl_grad_[2 * c + 1];
    }
    if (smooth_ > 0) {
      const int i = int(c % o_.nx), j = int(c / o_.nx);
      auto pull = [&](size_t other) {
        gx += 2 * smooth_ * (t[2 * c] - t[2 * other]);
        gy += 2 * smooth_ * (t[2 * c + 1] - t[2 * other + 1]);
      };
      if (i > 0) pull(c - 1);
      if (i + 1 < o_.nx) pull(c + 1);
      if (j > 0) pull(c - o_.nx);
      if (j + 1 < o_.ny) pull(c + o_.nx);
    }
    // Chain rule through t = t_in + R s / sqrt(1 + |s|^2).
    const double sx = s[2 * c], sy = s[2 * c + 1];
    const double q2 = 1.0 + sx * sx + sy * sy;
    const double k3 = f_.radius / (q2 * std::sqrt(q2));
    grad[2 * c] = k3 * ((q2 - sx * sx) * gx - sx * sy * gy);
    grad[2 * c + 1] = k3 * (-sx * sy * gx + (q2 - sy * sy) * gy);
  }

  /// The integrability term: integrability_ times the mean over the grid's 2 x 2 loops of cell
  /// centres of the height the facets' slopes leave unclosed around the loop, squared, in cell
  /// sizes. Going round through the edges' midpoints, the facets of slopes (a, b) climb
  /// w (a + a') / 2 along x and h (b + b') / 2 along y; what does not come back to zero is
  /// the curl of the slopes, which no choice of heights closes and which the solid's walls
  /// therefore take up. Fills curl_grad_ (d term / d t, 2 per cell); needs slopes_.
  double curlLoss() {
    const int nx = o_.nx, ny = o_.ny;
    curl_grad_.assign(2 * n_, 0.0);
    if (nx < 2 || ny < 2) return 0.0;
    const double w = o_.cellWidth(), h = o_.cellHeight(), inv = 1.0 / std::sqrt(w * h);
    const double scale = integrability_ / (double(nx - 1) * (ny - 1));
    std::vector<double>& ga = curl_scratch_;  // d term / d (a, b), 2 per cell
    ga.assign(2 * n_, 0.0);
    double sum = 0;
    for (int j = 0; j + 1 < ny; ++j)
      for (int i = 0; i + 1 < nx; ++i) {
        const size_t c00 = size_t(j) * nx + i, c10 = c00 + 1, c01 = c00 + nx, c11 = c01 + 1;
        auto a = [&](size_t c) { return slopes_[6 * c]; };
        auto b = [&](size_t c) { return slopes_[6 * c + 1]; };
        const double loop = inv * (0.5 * w * (a(c00) + a(c10) - a(c01) - a(c11)) +
                                   0.5 * h * (b(c10) + b(c11) - b(c00) - b(c01)));
        sum += loop * loop;
        const double gw = 2 * scale * loop * inv * 0.5 * w, gh = 2 * scale * loop * inv * 0.5 * h;
        ga[2 * c00] += gw, ga[2 * c10] += gw, ga[2 * c01] -= gw, ga[2 * c11] -= gw;
        ga[2 * c10 + 1] += gh, ga[2 * c11 + 1] += gh, ga[2 * c00 + 1] -= gh, ga[2 * c01 + 1] -= gh;
      }
    for (size_t c = 0; c < n_; ++c) {  // through the slopes' derivatives in t
      const double* d = &slopes_[6 * c + 2];
      curl_grad_[2 * c] = ga[2 * c] * d[0] + ga[2 * c + 1] * d[2];
      curl_grad_[2 * c + 1] = ga[2 * c] * d[1] + ga[2 * c + 1] * d[3];
    }
    return scale * sum;
  }

  /// sum over neighbouring cells of |t_c - t_c'|^2.
  double smoothLoss(const std::vector<double>& t) const {
    double smooth_f = 0;
    for (int j = 0; j < o_.ny; ++j)
      for (int i = 0; i < o_.nx; ++i) {
        const size_t c = size_t(j) * o_.nx + i;
        if (i + 1 < o_.nx)
          smooth_f +=
              std::pow(t[2 * c] - t[2 * c + 2], 2) + std::pow(t[2 * c + 1] - t[2 * c + 3], 2);
        if (j + 1 < o_.ny) {
          const size_t u = c + o_.nx;
          smooth_f += std::pow(t[2 * c] - t[2 * u], 2) + std::pow(t[2 * c + 1] - t[2 * u + 1], 2);
        }
      }
    return smooth_f;
  }

  /// The centre (in continuous pixel coordinates) of cell c's footprint box on pattern k's
  /// image, its receiver moved by move_, for light leaving along (tx, ty).
  void boxCentre(size_t k, size_t c, double tx, double ty, double& cx, double& cy) const {
    const LevelImage& L = images_[k];
    const double dist = L.dist + move_[3 * k + 2];
    const double px = centre_x_[c] + dist * tx;
    const double py = centre_y_[c] + dist * ty;
    cx = (L.x_left + move_[3 * k] - px) / L.pw;
    cy = (L.y_top + move_[3 * k + 1] - py) / L.ph;
  }

  /// Cell c's box on pattern k, its light leaving along (u, v): its centre (continuous pixel
  /// coordinates) and sides (pixels), its overlaps with the pixels into ox and oy, and with
  /// `ds` the derivatives of its sides' scales (sideScales, J as there).
  struct Box {
    double cx, cy, len_x, len_y;
  };
  Box boxOn(size_t k, size_t c, double u, double v, const double* J, double* ds, Overlap& ox,
            Overlap& oy) const {
    const LevelImage& L = images_[k];
    Box box;
    double sx, sy;
    boxCentre(k, c, u, v, box.cx, box.cy);
    sideScales(k, c, u, v, J, sx, sy, ds);
    box.len_x = std::max(1.0, L.len_x + L.cell_x * (sx - 1.0));
    box.len_y = std::max(1.0, L.len_y + L.cell_y * (sy - 1.0));
    overlap(box.cx - 0.5 * box.len_x, box.len_x, 1.0 / box.len_x, L.w, ox);
    overlap(box.cy - 0.5 * box.len_y, box.len_y, 1.0 / box.len_y, L.h, oy);
    return box;
  }

  /// Slopes (a, b) of cell c's facet (z = a x + b y + const) when it turns the design light
  /// into t = (tx, ty), and with `d` their derivatives (da/dtx, da/dty, db/dtx, db/dty). The
  /// facet's normal lies along p L d_in + q (tx, ty, 1), L = |(tx, ty, 1)|: refraction's
  /// ior d_in - d_out (p = ior, q = -1), a mirror's bisector d_out - d_in (p = -1, q = 1).
  void facetSlopes(size_t c, double tx, double ty, double& a, double& b, double d[4]) const {
    const Illumination& il = f_.lights[f_.design];
    const Vec3& di = il.cells[c].d_in;
    const bool mirror = il.surface == Surface::Mirror;
    const double p = mirror ? -1.0 : il.ior, q = mirror ? 1.0 : -1.0;
    const double len = std::sqrt(1.0 + tx * tx + ty * ty), pl = p * len;
    const double nx = pl * di.x + q * tx, ny = pl * di.y + q * ty, nz = pl * di.z + q;
    a = -nx / nz;
    b = -ny / nz;
    const double pdx = p * tx / len, pdy = p * ty / len;  // d(p L) / d(tx, ty)
    const double inv2 = 1.0 / (nz * nz);
    // d(-nx / nz) = -(dnx nz - nx dnz) / nz^2, and the same for ny.
    d[0] = -((pdx * di.x + q) * nz - nx * pdx * di.z) * inv2;
    d[1] = -((pdy * di.x) * nz - nx * pdy * di.z) * inv2;
    d[2] = -((pdx * di.y) * nz - ny * pdx * di.z) * inv2;
    d[3] = -((pdy * di.y + q) * nz - ny * pdy * di.z) * inv2;
  }

  /// How cell c's facet changes its box's sides on pattern k, its light leaving along (u, v)
  /// (J: d(u, v) / d(tx, ty), row-major): the facet's plan maps onto a receiver by
  /// x + (Z - z) u, so a side along x gains -a u of the cell's width and one along y -b v of
  /// its height (beside a point light's spread; the shear, -b u and -a v, is left out).
  /// sx = 1 - a u, sy = 1 - b v; with `ds`: d(sx, sy) / d(tx, ty), row-major.
  void sideScales(size_t k, size_t c, double u, double v, const double* J, double& sx, double& sy,
                  double* ds) const {
    sx = sy = 1.0;
    if (!images_[k].tilt_scales) {
      if (ds) std::fill(ds, ds + 4, 0.0);
      return;
    }
    const double a = slopes_[6 * c], b = slopes_[6 * c + 1], *d = &slopes_[6 * c + 2];
    sx = 1.0 - a * u;
    sy = 1.0 - b * v;
    if (!ds) return;
    ds[0] = -(d[0] * u + a * J[0]);
    ds[1] = -(d[1] * u + a * J[1]);
    ds[2] = -(d[2] * v + b * J[2]);
    ds[3] = -(d[3] * v + b * J[3]);
  }

  const ObjectSpec& o_;
  const std::vector<LevelImage>& images_;
  const CellFrames& f_;
  double smooth_;
  std::vector<double> bounds_, move_;
  size_t n_ = 0;
  std::vector<std::vector<double>> residual_;
  std::vector<char> aslant_;  ///< per light: parallel, and aslant at some cell (catchFor)
  bool tilt_scales_ = false;  ///< some pattern's boxes scale with their facets' tilt
  double integrability_ = 0;  ///< weight of curlLoss
  bool need_slopes_ = false;  ///< tilt_scales_ or integrability_
  std::vector<double> curl_grad_, curl_scratch_;
  /// Per cell, with tilt_scales_: its facet's slopes and their derivatives (facetSlopes).
  std::vector<double> slopes_;
  // Scratch kept between evaluations: directions, off-canvas penalties, receiver gradients,
  // and per pattern the slices' images.
  std::vector<double> t_, off_, dmove_;
  std::vector<double> centre_x_, centre_y_;  // every cell's centre, mm
  std::vector<std::vector<std::vector<double>>> parts_;
  /// Per pattern and slice: the pixels its image of the boxes is not zero in (the last
  /// evaluation's, cleared by the next), slice 0's after the others are added to it.
  std::vector<std::vector<PixelRect>> lit_rects_;
  std::vector<PixelRect> fixed_rect_;  ///< per pattern: its target's and own grid's pixels
  struct CoarseScratch {
    std::vector<std::vector<double>> img, res;  // per coarse copy
    std::vector<PixelRect> rect;                // per coarse copy: its pixels computed
    std::vector<double> rows;
  };
  std::vector<CoarseScratch> coarse_scratch_;  // per pattern
};

/// sum a[i] b[i] in four interleaved partial sums (a fixed order, so the same on every run;
/// four times the throughput of one running sum, whose every add waits for the last).
double dot(const double* a, const double* b, size_t n) {
  double s0 = 0, s1 = 0, s2 = 0, s3 = 0;
  size_t i = 0;
  for (; i + 4 <= n; i += 4) {
    s0 += a[i] * b[i];
    s1 += a[i + 1] * b[i + 1];
    s2 += a[i + 2] * b[i + 2];
    s3 += a[i + 3] * b[i + 3];
  }
  for (; i < n; ++i) s0 += a[i] * b[i];
  return (s0 + s1) + (s2 + s3);
}

/// x[i] = next(i) for every i, and then sum a[i] x[i], in one pass over the vectors: the same
/// partial sums as dot() per chunk, added in order (orderedSum), so the same bits as an update
/// followed by a chunked dot product.
template <class Next>
double updateThenDot(std::vector<double>& x, const std::vector<double>& a, const Next& next) {
  return orderedSum(x.size(), [&](size_t first, size_t last) {
    double p[4] = {0, 0, 0, 0};
    size_t i = first;
    for (; i + 4 <= last; i += 4)
      for (int j = 0; j < 4; ++j) {
        x[i + j] = next(i + j);
        p[j] += a[i + j] * x[i + j];
      }
    for (; i < last; ++i) {
      x[i] = next(i);
      p[0] += a[i] * x[i];
    }
    return (p[0] + p[1]) + (p[2] + p[3]);
  });
}

/// L-BFGS's correction pairs: the last `history` steps s and gradient changes y, with 1 / (s.y),
/// and the newest pair's s.y and y.y (the scale of the first Hessian guess).
struct Corrections {
  std::deque<std::vector<double>> S, Y;
  std::deque<double> rho;
  double sy = 0, yy = 0;
  std::vector<double> spare_s, spare_y;  // buffers for the next pair (no allocation per step)

  void clear() {
    S.clear();
    Y.clear();
    rho.clear();
  }

  /// d = -H g by the two-loop recursion, in 2 m + 1 fused passes over the vectors (m pairs);
  /// returns the slope g.d. The same bits as the textbook loops, one update and one dot
  /// product per pass.
  double direction(const std::vector<double>& g, std::vector<double>& d) const {
    const size_t m = S.size();
    if (m == 0) {
      double gmax = 0;
      for (double v : g) gmax = std::max(gmax, std::abs(v));
      const double gamma = gmax > 0 ? 0.5 / gmax : 1.0;  // first step moves a variable by 0.5
      return updateThenDot(d, g, [&](size_t i) { return -g[i] * gamma; });
    }
    const double gamma = sy / yy;
    std::vector<double> alpha(m);
    double dot_next = updateThenDot(d, S[m - 1], [&](size_t i) { return -g[i]; });
    for (size_t k = m; k-- > 0;) {  // first loop: d -= alpha_k y_k, newest pair first
      alpha[k] = rho[k] * dot_next;
      const double ak = alpha[k];
      const std::vector<double>& yk = Y[k];
      if (k > 0)
        dot_next = updateThenDot(d, S[k - 1], [&](size_t i) { return d[i] - ak * yk[i]; });
      else  // then d *= gamma, and the second loop's first dot
        dot_next = updateThenDot(d, Y[0], [&](size_t i) { return (d[i] - ak * yk[i]) * gamma; });
    }
    for (size_t k = 0; k < m; ++k) {  // second loop: d += (alpha_k - beta_k) s_k, oldest first
      const double ak = alpha[k] - rho[k] * dot_next;
      const std::vector<double>& sk = S[k];
      dot_next =
          updateThenDot(d, k + 1 < m ? Y[k + 1] : g, [&](size_t i) { return d[i] + sk[i] * ak; });
    }
    return dot_next;  // g.d
  }

  /// Adds the pair (x_new - x, g_new - g) when s.y > 0, dropping the oldest past `history`.
  void add(const std::vector<double>& x, const std::vector<double>& x_new,
           const std::vector<double>& g, const std::vector<double>& g_new, int history) {
    const size_t n = x.size();
    std::vector<double>& s = spare_s;
    std::vector<double>& y = spare_y;
    s.resize(n);
    y.resize(n);
    std::vector<double> yy_part(std::max<size_t>((n + kVectorChunk - 1) / kVectorChunk, 1), 0.0);
    const double s_dot_y = orderedSum(n, [&](size_t first, size_t last) {
      for (size_t i = first; i < last; ++i) {
        s[i] = x_new[i] - x[i];
        y[i] = g_new[i] - g[i];
      }
      yy_part[first / kVectorChunk] = dot(y.data() + first, y.data() + first, last - first);
      return dot(s.data() + first, y.data() + first, last - first);
    });
    if (!(s_dot_y > 1e-300)) return;
    sy = s_dot_y;
    yy = 0;
    for (double v : yy_part) yy += v;
    S.push_back(std::move(s));
    Y.push_back(std::move(y));
    rho.push_back(1.0 / s_dot_y);
    spare_s.clear();
    spare_y.clear();
    if (int(S.size()) > history) {
      spare_s = std::move(S.front());
      spare_y = std::move(Y.front());
      S.pop_front();
      Y.pop_front();
      rho.pop_front();
    }
  }
};

/// Limited-memory BFGS with a backtracking (Armijo) line search; returns the final loss. The
/// two-loop recursion's dot products and updates run on fixed chunks in parallel (on one
/// thread they were a third of the single star's solve time at 256²), each update fused with
/// the dot product that follows it.
double minimise(Problem& p, std::vector<double>& x, int iterations, int history, int& evaluations) {
  const size_t n = x.size();
  std::vector<double> g, g_new, d(n), x_new(n);
  double f = p.evaluate(x, g);
  ++evaluations;
  Corrections h;
  for (int it = 0; it < iterations; ++it) {
    double slope = h.direction(g, d);
    if (!(slope < 0)) {  // not a descent direction: restart from steepest descent
      h.clear();
      double gmax = 0;
      for (double v : g) gmax = std::max(gmax, std::abs(v));
      if (gmax == 0) break;
      slope = updateThenDot(d, g, [&](size_t i) { return -g[i] * 0.5 / gmax; });
    }
    double step = 1.0, f_new = f;
    bool accepted = false;
    for (int ls = 0; ls < 30; ++ls) {
      forChunks(n, [&](size_t first, size_t last) {
        for (size_t i = first; i < last; ++i) x_new[i] = x[i] + step * d[i];
      });
      f_new = p.evaluate(x_new, g_new);
      ++evaluations;
      if (f_new <= f + 1e-4 * step * slope) {
        accepted = true;
        break;
      }
      step *= 0.5;
    }
    if (!accepted) break;
    h.add(x, x_new, g, g_new, history);
    const double rel = (f - f_new) / std::max(std::abs(f), 1e-300);
    x.swap(x_new);
    g.swap(g_new);
    f = f_new;
    if (rel < 1e-7) break;
  }
  return f;
}

/// LbfgsOptions::coarse_weight = -1, for any number of patterns. Measured in docs/solvers.md
/// ("Coarse copies"): against 1 for one pattern and 0 for several (the weights before), the
/// single star at 256² reads 0.0258 -> 0.0101 (0.0136 -> 0.0032 at 64 px), text at 64²
/// 0.0745 -> 0.0307, the default pair at 256² 0.0867 / 0.0559 -> 0.0773 / 0.0417; `similar`
/// loses 2% and the disc's ring 17%. 4 and 8 were worse than 16 on most examples measured, 32
/// and 64 no better.
constexpr double kAutoCoarseWeight = 16.0;

/// LbfgsOptions::coarse_weight, -1 resolved.
double coarseWeight(const LbfgsOptions& opts) {
  return opts.coarse_weight >= 0 ? opts.coarse_weight : kAutoCoarseWeight;
}

/// L's coarse copies: opts.coarse_levels of them, fewer where a copy would have a side under
/// 4 pixels, each weighted `weight` against its own target's norm.
void addCoarseCopies(LevelImage& L, const LbfgsOptions& opts, double weight) {
  if (!(weight > 0)) return;
  L.coarse.reserve(size_t(std::max(0, opts.coarse_levels)));  // `fine` points into it
  const std::vector<double>* fine = &L.target;
  int w = L.w, h = L.h;
  for (int l = 0; l < opts.coarse_levels && std::min((w + 1) / 2, (h + 1) / 2) >= 4; ++l) {
    LevelImage::Coarse C;
    C.target = shrinkByTwo(*fine, w, h);
    C.w = w = (w + 1) / 2;
    C.h = h = (h + 1) / 2;
    double norm = 0;
    for (double v : C.target) norm += v * v;
    C.inv_norm = norm > 0 ? L.weight * weight / norm : 0.0;
    L.coarse.push_back(std::move(C));
    fine = &L.coarse.back().target;
  }
}

/// L's receiver grid (LevelImage::own): its w0 x h0 target inside margins mx, my summed over
/// f x f blocks (w0, h0 multiples of f: the solve's targets are f times the receivers').
void addReceiverGrid(LevelImage& L, int f, int w0, int h0, int mx, int my, double weight) {
  LevelImage::OwnGrid& R = L.own;
  R.f = f;
  R.w = w0 / f;
  R.h = h0 / f;
  R.mx = mx;
  R.my = my;
  R.target.assign(size_t(R.w) * R.h, 0.0);
  for (int y = 0; y < R.h * f; ++y)
    for (int x = 0; x < R.w * f; ++x)
      R.target[size_t(y / f) * R.w + x / f] += L.target[size_t(y + my) * L.w + x + mx];
  double norm = 0;
  for (double v : R.target) norm += v * v;
  R.inv_norm = norm > 0 ? L.weight * weight / norm : 0.0;
}

/// Every pattern at one pyramid level (images shrunk by `factor`), each with a dark margin of
/// opts.margin of its size on every side, so that light thrown off the pattern still feels
/// the loss.
std::vector<LevelImage> levelImages(const Scene& scene, const std::vector<Target>& targets,
                                    const CellFrames& frames, const LbfgsOptions& opts,
                                    double factor) {
  const ObjectSpec& o = scene.object;
  std::vector<LevelImage> out;
  for (size_t k = 0; k < targets.size(); ++k) {
    const Target& t = targets[k];
    const Receiver& r = t.receiver;
    const int w0 = std::max(1, int(std::lround(r.res_x / factor)));
    const int h0 = std::max(1, int(std::lround(r.res_y / factor)));
    const int mx = int(std::ceil(opts.margin * w0)), my = int(std::ceil(opts.margin * h0));
    LevelImage L;
    L.w = w0 + 2 * mx;
    L.h = h0 + 2 * my;
    L.pw = r.w / w0;
    L.ph = r.h / h0;
    L.x_left = r.cx + 0.5 * r.w + mx * L.pw;
    L.y_top = r.cy + 0.5 * r.h + my * L.ph;
    L.dist = r.z - scene.referenceZ();
    L.weight = r.weight;
    // A light at a finite distance widens every cell's beam; an extended one blurs it.
    L.light = size_t(scene.patterns[k].light);
    const Illumination& il = frames.lights[L.light];
    const double cw = o.cellWidth() * il.spreadAt(L.dist),
                 ch = o.cellHeight() * il.spreadAt(L.dist);
    L.len_x = std::clamp(cw / L.pw, 1.0, double(kMaxFootprint));
    L.len_y = std::clamp(ch / L.ph, 1.0, double(kMaxFootprint));
    L.tilt_scales = cw >= L.pw && ch >= L.ph;
    L.cell_x = o.cellWidth() / L.pw;
    L.cell_y = o.cellHeight() / L.ph;
    L.blur = pillbox(il.blurAt(L.dist) / std::sqrt(L.pw * L.ph));
    std::vector<double> img = areaResample(t.pmf, w0, h0);
    double total = 0;
    for (double v : img) total += v;
    L.target.assign(size_t(L.w) * L.h, 0.0);
    for (int y = 0; y < h0; ++y)
      for (int x = 0; x < w0; ++x)
        L.target[size_t(y + my) * L.w + x + mx] = img[size_t(y) * w0 + x] / total;
    // A footprint narrower than a pixel is widened to one (so that it always has a gradient);
    // the target gets the blur that widening gives a uniform spread of light, [b/8, 1 - b/4,
    // b/8] per axis for a widening of b pixels, so that the widened model can still match it.
    blurTarget(L.target, L.w, L.h, L.len_x - cw / L.pw, L.len_y - ch / L.ph);
    double norm = 0;
    for (double v : L.target) norm += v * v;
    L.inv_norm = norm > 0 ? 1.0 / norm : 0.0;
    if (opts.dark_weight > 0) {
      const double dark = kDarkFraction * *std::max_element(L.target.begin(), L.target.end());
      L.pixel_weight.resize(L.target.size());
      for (size_t i = 0; i < L.target.size(); ++i)
        L.pixel_weight[i] = L.target[i] < dark ? 1.0 + opts.dark_weight : 1.0;
    }
    addCoarseCopies(L, opts, coarseWeight(opts));
    if (factor == 1.0 && opts.supersample > 1 && opts.receiver_weight > 0)
      addReceiverGrid(L, opts.supersample, w0, h0, mx, my, opts.receiver_weight);
    out.push_back(std::move(L));
  }
  return out;
}

/// Inverse of directionOf for cell c: the variables giving direction (tx, ty).
void variablesOf(double tx, double ty, const CellFrames& f, size_t c, double& sx, double& sy) {
  double ux = (tx - f.tx[c]) / f.radius, uy = (ty - f.ty[c]) / f.radius;
  const double u2 = ux * ux + uy * uy;
  if (u2 > 0.998) {  // keep inside the open disc
    const double k = std::sqrt(0.998 / u2);
    ux *= k;
    uy *= k;
  }
  const double q = 1.0 / std::sqrt(1.0 - (ux * ux + uy * uy));
  sx = ux * q;
  sy = uy * q;
}

/// The bounds of the receivers' moves (x, y, distance, mm; three per pattern), or none.
std::vector<double> receiverBounds(const Scene& scene, const std::vector<Target>& targets,
                                   const LbfgsOptions& opts) {
  std::vector<double> bounds;
  if (opts.place_receivers)
    for (const Target& t : targets) {
      const Receiver& r = t.receiver;
      bounds.insert(bounds.end(), {opts.max_shift * r.w, opts.max_shift * r.h,
                                   opts.max_distance_change * (r.z - scene.referenceZ())});
    }
  return bounds;
}

/// The half grid a grid above kBaseCells is first solved on: (n + 1) / 2 cells a side. Where
/// the object is a rectangle every half-grid cell is exactly two of this grid's: an odd side
/// gets an object one cell wider on its + side, which the half problem sees centred, so the
/// receivers (and a point light) move by half a cell the other way, and the real rectangle
/// becomes the half problem's outline (its parents half outside get half their light; its own
/// half grid falls back to the centres). Returns whether cell i's
/// parent is i / 2 (otherwise the half-grid cell that holds its centre, over the same object:
/// an outline cut from a wider object would be another outline).
bool halfGrid(const Scene& scene, const std::vector<Target>& targets, Scene& half,
              std::vector<Target>& half_targets) {
  const ObjectSpec& o = scene.object;
  half = scene;
  half_targets = targets;
  half.object.nx = std::max(1, (o.nx + 1) / 2);
  half.object.ny = std::max(1, (o.ny + 1) / 2);
  if (o.outline.kind != Outline::Kind::Rectangle) return false;
  const double dx = o.nx % 2 ? 0.5 * o.cellWidth() : 0.0;
  const double dy = o.ny % 2 ? 0.5 * o.cellHeight() : 0.0;
  half.object.width = o.width + 2 * dx;
  half.object.height = o.height + 2 * dy;
  for (Target& t : half_targets) {
    t.receiver.cx -= dx;
    t.receiver.cy -= dy;
  }
  for (Light& l : half.lights) l.position = l.position - Vec3{dx, dy, 0};
  if (dx > 0 || dy > 0) {
    // Light enters only the real object: the parents half outside it get half their share.
    const double x0 = -0.5 * o.width - dx, x1 = 0.5 * o.width - dx;
    const double y0 = -0.5 * o.height - dy, y1 = 0.5 * o.height - dy;
    half.object.outline.kind = Outline::Kind::Polygon;
    half.object.outline.points = {{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}};
  }
  return true;
}

/// Grids above this many cells per side are solved from their half grid only; the grid asked
/// for, when above kTryHalfCells (and up to kBaseCells), is solved both directly and from its
/// half grid, and keeps the one whose fast-model image is closer to the targets (modelError),
/// the half grids of larger grids directly (LbfgsOptions::start): at 128 x 128
/// cells the half grid's start wins on the default scene (stl 0.086 / 0.055 -> 0.083 / 0.050)
/// and the lamp (0.095 -> 0.070), the direct solve on the single star (0.045 against 0.147).
/// The solver's own loss would keep the direct solve on the default scene (0.0190 against
/// 0.0208): its smooth footprints flatter the direct solve's scattered cells.
constexpr int kBaseCells = 128;
constexpr int kTryHalfCells = 64;
/// How far each of LbfgsOptions::restarts moves its start (beyond start_jitter's move).
constexpr double kRestartJitter = 0.01;
/// LbfgsOptions::restarts = -1 on grids of at most kTryHalfCells per side, for one pattern and
/// for several. Two took the single star at 64^2 from 0.0307 to 0.0206 (docs/solvers.md);
/// four, scored on the receiver's grid, read better than two on the mean over four starts of
/// every single-pattern example (single star 0.0105 -> 0.0094, text -2%, lamp -4%, sun -4%,
/// mirror -3%), and solved side by side the five starts take the single star's 64^2 solve
/// 1.16-1.26 s (three, one after another) -> 1.31-1.34 s. Two patterns gained under 0.5%
/// (default pair, QR pair), and the nine patterns of the rotating star paid 1.9 s.
constexpr int kAutoRestartsOnePattern = 4;
constexpr int kAutoRestarts = 2;

/// The image pyramid's levels for `scene`: `levels` in all, `finest` the first one used.
struct PyramidLevels {
  int levels = 1, finest = 0;
  static double shrink(int l) { return std::pow(2.0, 0.5 * l); }
};

PyramidLevels pyramidLevels(const Scene& scene, const std::vector<Target>& targets,
                            const LbfgsOptions& opts) {
  const ObjectSpec& o = scene.object;
  // Pyramid depth: the coarsest level's smaller image side has about opts.coarsest_pixels.
  int min_side = 1 << 30;
  for (const Target& t : targets)
    min_side = std::min({min_side, t.receiver.res_x, t.receiver.res_y});
  // Levels shrink the images by sqrt(2) each: gentle steps keep the layout found on the
  // coarser level while the finer one adds detail.
  PyramidLevels p;
  // (rounded: a 3.97-pixel level is a 4-pixel image; starting from 5.6 pixels instead
  // left the single star at 127^2 cells in a poor minimum, rel_l2 0.20 against 0.06.)
  while (std::lround(min_side / PyramidLevels::shrink(p.levels)) >= opts.coarsest_pixels)
    ++p.levels;
  // Images much finer than the cells add cost, not detail: the finest level used has at most
  // twice as many pixels per side as the grid has cells.
  while (p.finest + 1 < p.levels &&
         min_side / PyramidLevels::shrink(p.finest) > 2.0 * std::min(o.nx, o.ny))
    ++p.finest;
  return p;
}

/// Minimises on pyramid levels levels - 1 down to finest, from `s`; returns the finest loss.
/// `guided`: the finest level first settles with a pull towards neighbouring directions (it
/// untangles cells that landed in each other's way), then without it.
double descendPyramid(const Scene& scene, const std::vector<Target>& targets,
                      const LbfgsOptions& opts, const CellFrames& frames, int levels, int finest,
                      int iterations, bool guided, std::vector<double>& s, LbfgsReport* report,
                      int& evaluations) {
  const std::vector<double> bounds = receiverBounds(scene, targets, opts);
  double f = 0;
  for (int l = levels - 1; l >= finest; --l) {
    const std::vector<LevelImage> images =
        levelImages(scene, targets, frames, opts, PyramidLevels::shrink(l));
    if (l == finest && guided && opts.guide_smoothness > 0) {
      Problem pull(scene, images, frames, opts.smoothness + opts.guide_smoothness, bounds,
                   opts.integrability);
      minimise(pull, s, iterations, opts.history, evaluations);
    }
    Problem p(scene, images, frames, opts.smoothness, bounds, opts.integrability);
    f = minimise(p, s, iterations, opts.history, evaluations);
    if (report) report->loss_per_level.push_back(f);
  }
  return f;
}

double solveVariables(const Scene& scene, const std::vector<Target>& targets,
                      const LbfgsOptions& opts, LbfgsReport* report, int& evaluations,
                      std::vector<double>& s);

/// The unit direction in glass of every cell the variables `s` hold.
std::vector<Vec3> directionsOf(const std::vector<double>& s, const CellFrames& frames, size_t n) {
  std::vector<Vec3> dirs(n);
  for (size_t c = 0; c < n; ++c) {
    double tx, ty;
    directionOf(s, c, frames, tx, ty);
    dirs[c] = normalize(Vec3{tx, ty, 1.0});
  }
  return dirs;
}

/// The weighted mean rel_l2 against the targets of the fast model's images (solver/fast_model.h:
/// every facet's beam landing where its central ray does, Fresnel-weighted, the reference
/// plane's heights) of the directions `s` holds, both images area-averaged from the
/// supersampled grid of `targets` down to the receiver's own (`supersample` times coarser):
/// the grid the design is seen on. On the supersampled grid the score kept the single star's
/// solves whose receiver-grid images were up to 50% worse (docs/solvers.md, "Restarts").
double modelError(const Scene& scene, const std::vector<Target>& targets, const CellFrames& frames,
                  const std::vector<double>& s, int supersample) {
  const ObjectSpec& o = scene.object;
  std::vector<Illumination> lights;
  for (const Light& l : scene.lights) lights.push_back(illuminate(o, l));
  const size_t design = size_t(scene.patterns[0].light);
  const FacetField facets = facetsFromDirections(
      o, lights[design], directionsOf(s, frames, size_t(o.nx) * o.ny), scene.referenceZ());
  std::vector<const Illumination*> lit;
  for (const PatternSpec& p : scene.patterns) lit.push_back(&lights[size_t(p.light)]);
  const std::vector<Image> renders = fastModel(facets, lit, o.ior, receiversOf(targets));
  double error = 0, weights = 0;
  for (size_t k = 0; k < targets.size(); ++k) {
    const double w = scene.patterns[k].weight;
    const int rw = std::max(1, renders[k].width / supersample);
    const int rh = std::max(1, renders[k].height / supersample);
    error +=
        w *
        compareImages(resample(renders[k], rw, rh), resample(targets[k].pmf, rw, rh), 1.0).rel_l2;
    weights += w;
  }
  return weights > 0 ? error / weights : error;
}

/// Solves the half grid (solveVariables), starts every cell at its parent's direction and
/// refines on the finest opts.refine_levels levels; returns the finest loss.
double refineFromHalfGrid(const Scene& scene, const std::vector<Target>& targets,
                          const LbfgsOptions& opts, const CellFrames& frames,
                          const PyramidLevels& pl, std::vector<double>& s, LbfgsReport* report,
                          int& evaluations) {
  const ObjectSpec& o = scene.object;
  Scene half;
  std::vector<Target> half_targets;
  const bool pairs = halfGrid(scene, targets, half, half_targets);
  // The half grid one way only: trying both there cost the 256^2 default scene 8 s of solve
  // and changed nothing its trace can see (the same start won); the lamp at 256^2 read 0.087 /
  // SSIM 0.72 against 0.082 / 0.63.
  LbfgsOptions half_opts = opts;
  if (half_opts.start == LbfgsOptions::Start::Best) half_opts.start = LbfgsOptions::Start::Direct;
  if (half_opts.restarts < 0) half_opts.restarts = 0;  // automatic restarts: the grid asked for
  std::vector<double> sc;
  solveVariables(half, half_targets, half_opts, report, evaluations, sc);
  const ObjectSpec& h = half.object;
  const CellFrames half_frames = cellFrames(half);
  const size_t n_bounds = s.size() - 2 * size_t(o.nx) * o.ny;
  std::copy(sc.end() - long(n_bounds), sc.end(), s.end() - long(n_bounds));
  // Every cell takes the direction of the half grid's cell that holds its centre. Children
  // sharing a parent's direction land as the pieces of the parent's beam (x_c + d t: the
  // same t, offsets of a quarter cell), so this grid starts from the half grid's image
  // exactly; interpolating directions would blend neighbours that throw their light to
  // different places (the ring's and the star's cells) and scatter it (docs/solvers.md).
  for (int j = 0; j < o.ny; ++j)
    for (int i = 0; i < o.nx; ++i) {
      const int pi = pairs ? i / 2 : std::min(int((i + 0.5) * h.nx / o.nx), h.nx - 1);
      const int pj = pairs ? j / 2 : std::min(int((j + 0.5) * h.ny / o.ny), h.ny - 1);
      double tx, ty;
      directionOf(sc, size_t(pj) * h.nx + pi, half_frames, tx, ty);
      const size_t c = size_t(j) * o.nx + i;
      variablesOf(tx, ty, frames, c, s[2 * c], s[2 * c + 1]);
    }
  // The guided pass only hurts from this start. Above kBaseCells, where this is the only
  // start, the levels refined reach as coarse as without supersampling (each sqrt(2) step of
  // the pyramid is half an octave): the single star at 256^2 read 0.0274 / 0.0168 at its own
  // grid / 64 px with the finest four levels, 0.0249 / 0.0133 so; where the half grid's
  // start is compared with the direct one it lost on the text at 128^2 (0.074 -> 0.085).
  const int extra = std::max(o.nx, o.ny) > kBaseCells
                        ? int(std::lround(2 * std::log2(std::max(1, opts.supersample))))
                        : 0;
  return descendPyramid(scene, targets, opts, frames,
                        std::min(pl.levels, pl.finest + opts.refine_levels + extra), pl.finest,
                        opts.refine_iterations, false, s, report, evaluations);
}

/// One finished solve of a grid: its variables, its finest loss and its levels' losses.
struct Solve {
  std::vector<double> s;
  double loss = 0;
  std::vector<double> levels;
};

/// The solve from straight through, coarse to fine over the whole pyramid, moved by
/// opts.start_jitter (stream 0 of the grid's own seed) and, for `restart` above 0, by
/// kRestartJitter more (stream `restart`): every start takes the same move of the path, and
/// the restarts explore as far from it whatever that move (they moved by start_jitter alone
/// when it was set, so a start moved by 1e-9 restarted within 1e-9 of itself).
Solve solveFromStraight(const Scene& scene, const std::vector<Target>& targets,
                        const LbfgsOptions& opts, const CellFrames& frames, const PyramidLevels& pl,
                        size_t n_vars, uint64_t restart, int& evaluations) {
  const ObjectSpec& o = scene.object;
  const size_t n_cells = size_t(o.nx) * o.ny;
  Solve r;
  r.s.assign(n_vars, 0.0);  // straight through, receivers in place
  auto move = [&](double jitter, uint64_t stream) {
    Rng rng(uint64_t(o.nx) << 32 | uint64_t(o.ny), stream);
    for (size_t i = 0; i < 2 * n_cells; ++i) r.s[i] += jitter * (2 * rng.uniform() - 1);
  };
  if (opts.start_jitter > 0) move(opts.start_jitter, 0);
  if (restart > 0) move(kRestartJitter, restart);
  LbfgsReport rep;
  r.loss = descendPyramid(scene, targets, opts, frames, pl.levels, pl.finest, opts.iterations, true,
                          r.s, &rep, evaluations);
  r.levels = std::move(rep.loss_per_level);
  return r;
}

/// The variables of every cell of `scene`'s grid (and the receivers' moves) into `s`; returns
/// the finest level's loss. Grids above kBaseCells per side are refined from their half grid
/// (recursively); the others are solved coarse to fine over the whole pyramid from straight
/// through (and from opts.restarts jittered starts), and the grid asked for, when above
/// kTryHalfCells, from its half grid too. Of several solves, the one whose fast-model image is
/// closest to the targets is kept (with the receivers moving, the lowest loss: the solves'
/// images lie on different screens).
double solveVariables(const Scene& scene, const std::vector<Target>& targets,
                      const LbfgsOptions& opts, LbfgsReport* report, int& evaluations,
                      std::vector<double>& s) {
  const ObjectSpec& o = scene.object;
  const CellFrames frames = cellFrames(scene);
  const PyramidLevels pl = pyramidLevels(scene, targets, opts);
  const size_t n_vars = 2 * size_t(o.nx) * o.ny + receiverBounds(scene, targets, opts).size();
  const int side = std::max(o.nx, o.ny);
  using Start = LbfgsOptions::Start;
  if (side > kBaseCells || (side > kTryHalfCells && opts.start == Start::HalfGrid)) {
    s.assign(n_vars, 0.0);
    return refineFromHalfGrid(scene, targets, opts, frames, pl, s, report, evaluations);
  }
  const int auto_restarts = targets.size() == 1 ? kAutoRestartsOnePattern : kAutoRestarts;
  const int restarts =
      opts.restarts >= 0 ? opts.restarts : (side <= kTryHalfCells ? auto_restarts : 0);
  const bool from_half = side > kTryHalfCells && opts.start == Start::Best;
  // The starts are independent, so they run side by side: on grids this small one solve keeps
  // two cores only 1.1 times as busy as one (the single star at 64^2: 2.13 s on one thread,
  // 1.95 s on two). Each solve is the same on any thread count, and so is the choice.
  const size_t n_solves = size_t(restarts) + 1 + (from_half ? 1 : 0);
  std::vector<Solve> solves(n_solves);
  std::vector<int> solve_evaluations(n_solves, 0);
  tbb::parallel_for(size_t(0), n_solves, [&](size_t r) {
    int& e = solve_evaluations[r];
    if (r <= size_t(restarts)) {
      solves[r] = solveFromStraight(scene, targets, opts, frames, pl, n_vars, r, e);
    } else {  // from the half grid
      Solve& h = solves[r];
      h.s.assign(n_vars, 0.0);
      LbfgsReport rep;
      h.loss = refineFromHalfGrid(scene, targets, opts, frames, pl, h.s, &rep, e);
      h.levels = std::move(rep.loss_per_level);
    }
  });
  for (int e : solve_evaluations) evaluations += e;
  size_t best = 0;
  if (solves.size() > 1) {
    std::vector<double> score;
    for (const Solve& v : solves)
      score.push_back(opts.place_receivers
                          ? v.loss
                          : modelError(scene, targets, frames, v.s, opts.supersample));
    best = size_t(std::min_element(score.begin(), score.end()) - score.begin());
    if (report) {
      report->start_scores = score;
      report->start_kept = int(best);
    }
  }
  if (report)
    report->loss_per_level.insert(report->loss_per_level.end(), solves[best].levels.begin(),
                                  solves[best].levels.end());
  s = std::move(solves[best].s);
  return solves[best].loss;
}

}  // namespace

double lbfgsFinestLoss(const Scene& scene, const std::vector<Target>& receiver_targets,
                       const LbfgsOptions& opts, const std::vector<double>& s,
                       std::vector<double>& grad) {
  const std::vector<Target> targets = finerTargets(receiver_targets, opts.supersample);
  const CellFrames frames = cellFrames(scene);
  const std::vector<LevelImage> images = levelImages(scene, targets, frames, opts, 1.0);
  Problem p(scene, images, frames, opts.smoothness, receiverBounds(scene, targets, opts),
            opts.integrability);
  return p.evaluate(s, grad);
}

DirectionField solveLbfgs(const Scene& scene, const std::vector<Target>& receiver_targets,
                          const LbfgsOptions& opts, LbfgsReport* report) {
  const ObjectSpec& o = scene.object;
  const std::vector<Target> targets = finerTargets(receiver_targets, opts.supersample);
  int evaluations = 0;
  std::vector<double> s;
  solveVariables(scene, targets, opts, report, evaluations, s);
  const CellFrames frames = cellFrames(scene);
  if (report) report->max_deflection_tan = frames.radius;
  if (report) report->evaluations = evaluations;
  const size_t n = size_t(o.nx) * o.ny;
  if (report && opts.place_receivers) {
    const std::vector<double> b = receiverBounds(scene, targets, opts);
    for (size_t k = 0; k < targets.size(); ++k) {
      std::array<double, 3> m{};
      for (size_t j = 0; j < 3; ++j) m[j] = b[3 * k + j] * std::tanh(s[2 * n + 3 * k + j]);
      report->receiver_moves.push_back(m);
    }
  }
  DirectionField field;
  field.nx = o.nx;
  field.ny = o.ny;
  field.missing_mask.assign(n, 0);
  field.dirs = directionsOf(s, frames, n);
  return field;
}

namespace {

/// The scene's "solver" fields for lbfgs.
class LbfgsSettings final : public SolverSettings {
 public:
  LbfgsOptions options;

  void write(SettingsWriter& w) const override {
    w.integer("iterations", options.iterations);
    w.integer("supersample", options.supersample);
    w.number("receiver_weight", options.receiver_weight);
    w.number("smoothness", options.smoothness);
    w.number("guide_smoothness", options.guide_smoothness);
    if (options.dark_weight > 0) w.number("dark_weight", options.dark_weight);
    if (options.integrability > 0) w.number("integrability", options.integrability);
    if (options.start_jitter > 0) w.number("start_jitter", options.start_jitter);
    if (options.restarts >= 0) w.integer("restarts", options.restarts);
    w.integer("coarse_levels", options.coarse_levels);
    if (options.coarse_weight >= 0) w.number("coarse_weight", options.coarse_weight);
    if (options.place_receivers) {
      SettingsWriter& p = w.object("placement");
      p.number("max_shift", options.max_shift);
      p.number("max_distance_change", options.max_distance_change);
    }
  }
};

std::shared_ptr<const SolverSettings> parseLbfgs(SettingsReader& r) {
  auto s = std::make_shared<LbfgsSettings>();
  LbfgsOptions& o = s->options;
  o.iterations = r.integer("iterations", 1, 100000, "an integer in [1, 100000]", o.iterations);
  o.supersample = r.integer("supersample", 1, 4, "an integer in [1, 4]", o.supersample);
  o.receiver_weight =
      r.number("receiver_weight", 0, 1e6, false, "a weight in [0, 1000000]", o.receiver_weight);
  o.smoothness = r.number("smoothness", 0, 1e6, false, "a weight in [0, 1000000]", o.smoothness);
  o.guide_smoothness =
      r.number("guide_smoothness", 0, 1e6, false, "a weight in [0, 1000000]", o.guide_smoothness);
  o.dark_weight = r.number("dark_weight", 0, 1e6, false, "a weight in [0, 1000000]", o.dark_weight);
  o.integrability =
      r.number("integrability", 0, 1e6, false, "a weight in [0, 1000000]", o.integrability);
  o.restarts = r.integer("restarts", 0, 16, "an integer in [0, 16]", o.restarts);
  o.start_jitter = r.number("start_jitter", 0, 1, false, "a number in [0, 1]", o.start_jitter);
  o.coarse_levels = r.integer("coarse_levels", 0, 8, "an integer in [0, 8]", o.coarse_levels);
  o.coarse_weight =
      r.number("coarse_weight", 0, 1e6, false, "a weight in [0, 1000000]", o.coarse_weight);
  if (r.has("placement")) {
    std::unique_ptr<SettingsReader> p = r.object("placement");
    o.place_receivers = true;
    o.max_shift = p->number("max_shift", 0, 1, false, "a fraction of the pattern's size in [0, 1]",
                            o.max_shift);
    o.max_distance_change =
        p->number("max_distance_change", 0, 0.9, false,
                  "a fraction of the pattern's distance in [0, 0.9]", o.max_distance_change);
    p->rejectUnknown("max_shift, max_distance_change");
  }
  return s;
}

SolveResult solveWithLbfgs(const SolveInput& in) {
  const auto t0 = std::chrono::steady_clock::now();
  const LbfgsOptions& lo = dynamic_cast<const LbfgsSettings&>(*in.scene.solver.settings).options;
  in.log << "[solve] lbfgs (coarse to fine, " << lo.iterations << " iterations per level)\n";
  LbfgsReport rep;
  SolveResult res;
  res.field = solveLbfgs(in.scene, in.targets, lo, &rep);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  in.log << "        " << rep.evaluations << " loss evaluations, " << seconds << " s\n";
  res.details = {{"loss_per_level", rep.loss_per_level},
                 {"evaluations", int64_t(rep.evaluations)},
                 {"max_deflection_tan", rep.max_deflection_tan}};
  if (!rep.start_scores.empty()) {
    res.details.push_back({"start_scores", rep.start_scores});
    res.details.push_back({"start_kept", int64_t(rep.start_kept)});
    in.log << "        " << rep.start_scores.size() << " starts compared, kept start "
           << rep.start_kept << " (score " << rep.start_scores[size_t(rep.start_kept)] << ")\n";
  }
  if (lo.place_receivers) {
    // The receivers moved: every later stage uses them, and the scene with them (which no
    // longer asks to move them) says where the screens go.
    for (const auto& m : rep.receiver_moves) res.moves.push_back({m[0], m[1], m[2], 1.0});
    Scene placed = placedScene(in.scene, res.moves);
    auto settled = std::make_shared<LbfgsSettings>();
    settled->options = lo;
    settled->options.place_receivers = false;
    placed.solver.settings = settled;
    for (size_t k = 0; k < res.moves.size(); ++k) {
      const PatternSpec& p = placed.patterns[k];
      const Placement& m = res.moves[k];
      in.log << "        " << p.name << " moved by (" << m.dx << ", " << m.dy << ") mm, distance "
             << p.distance << " mm (" << (m.dz >= 0 ? "+" : "") << m.dz << ")\n";
    }
    res.placed_scene = std::move(placed);
  }
  return res;
}

}  // namespace

SolverEntry lbfgsSolverEntry() {
  SolverEntry e;
  e.name = "lbfgs";
  e.summary =
      "every cell's direction at once by L-BFGS on the footprint model, coarse to fine; "
      "solver.placement also moves the receivers";
  e.fields =
      "iterations, supersample, receiver_weight, smoothness, guide_smoothness, dark_weight, "
      "integrability, start_jitter, restarts, "
      "coarse_levels, coarse_weight, placement";
  e.parse = parseLbfgs;
  e.optimizes = false;
  e.solve = solveWithLbfgs;
  e.lights = {Light::Kind::Directional, Light::Kind::Point};
  e.several_lights = true;
  e.surfaces = {Surface::Refract, Surface::Mirror};
  e.source_size = true;
  e.bench_variant = "+place";
  e.bench_variant_scene = R"({"solver": {"placement": {}}})";
  return e;
}

}  // namespace caustica
