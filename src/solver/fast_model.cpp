#include "solver/fast_model.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

#include "core/error.h"
#include "optics/optics.h"
#include "solver/pillbox.h"

namespace caustica {
namespace {

/// Overlap of [lo, hi] with each unit pixel interval, as fractions of the interval's length.
void overlaps(double lo, double hi, int n, int& first, std::vector<double>& w) {
  w.clear();
  first = std::max(0, int(std::floor(lo)));
  const int last = std::min(n - 1, int(std::ceil(hi)) - 1);
  const double len = hi - lo;
  for (int p = first; p <= last; ++p)
    w.push_back((std::min(hi, p + 1.0) - std::max(lo, double(p))) / len);
}

}  // namespace

std::vector<Image> fastModel(const FacetField& f, const std::vector<const Illumination*>& lights,
                             double ior, const std::vector<Receiver>& receivers) {
  CAUSTICA_CHECK(lights.size() == receivers.size(), "one light per receiver");
  const size_t n = f.cells();
  double z_mean = 0;
  for (double z : f.z0) z_mean += z / double(n);
  std::vector<Image> out(receivers.size());
  // One receiver per task, cells in order: the same sums whatever the thread count.
  tbb::parallel_for(size_t(0), receivers.size(), [&](size_t k) {
    const Illumination& il = *lights[k];
    CAUSTICA_CHECK(il.cells.size() == n, "the light's cells are the facets' cells");
    // An extended source blurs every beam by its image: on pixels 4 times finer, then binned
    // back, so that the blur meets the beams where they lie inside each pixel (blurred on the
    // receiver's own pixels, the light of each pixel spread over it first, the sun example's
    // model read 0.0300 against 0.0271 traced).
    const double blur_mm = il.blurAt(receivers[k].z - z_mean);
    const int fine =
        pillbox(blur_mm / std::sqrt(receivers[k].pixelWidth() * receivers[k].pixelHeight())).empty()
            ? 1
            : 4;
    Receiver r = receivers[k];
    r.res_x *= fine;
    r.res_y *= fine;
    std::vector<double> acc(size_t(r.res_x) * r.res_y, 0.0);
    std::vector<double> wx, wy;
    for (size_t c = 0; c < n; ++c) {
      const int i = int(c % f.nx), j = int(c / f.nx);
      const Vec3 nrm = normalize(Vec3{-f.a[c], -f.b[c], 1.0});
      const auto d = il.leave(c, nrm);
      if (!d || !(d->z > 0)) continue;
      const double dist = r.z - f.z0[c];
      const double px = f.xCenter(i) + dist * d->x / d->z, py = f.yCenter(j) + dist * d->y / d->z;
      // The facet's plan maps onto the receiver by x + (Z - z) u: a side along x gains
      // -a u of the cell's width, one along y -b v of its height, beside a point light's
      // spread (the shear, -b u and -a v, is left out).
      const double spread = il.spreadAt(dist);
      const double hx = 0.5 * f.dx() * (spread - f.a[c] * d->x / d->z);
      const double hy = 0.5 * f.dy() * (spread - f.b[c] * d->y / d->z);
      double c0, r0, c1, r1;
      r.toPixel(px + hx, py + hy, c0, r0);  // columns run towards -x
      r.toPixel(px - hx, py - hy, c1, r1);
      int fx, fy;
      overlaps(c0, c1, r.res_x, fx, wx);
      overlaps(r0, r1, r.res_y, fy, wy);
      const double flux =
          il.leavingShare(c, nrm) * il.cells[c].share * il.catchAt(c, f.a[c], f.b[c]);
      for (size_t b = 0; b < wy.size(); ++b)
        for (size_t a = 0; a < wx.size(); ++a)
          acc[size_t(fy + b) * r.res_x + fx + a] += flux * wx[a] * wy[b];
    }
    const double pixel = std::sqrt(r.pixelWidth() * r.pixelHeight());
    convolve(acc, r.res_x, r.res_y, pillbox(blur_mm / pixel));
    const Receiver& own = receivers[k];
    std::vector<double> binned(size_t(own.res_x) * own.res_y, 0.0);
    for (int y = 0; y < r.res_y; ++y)
      for (int x = 0; x < r.res_x; ++x)
        binned[size_t(y / fine) * own.res_x + x / fine] += acc[size_t(y) * r.res_x + x];
    Image img(own.res_x, own.res_y);
    for (size_t p = 0; p < binned.size(); ++p) img.pixels[p] = float(binned[p]);
    out[k] = std::move(img);
  });
  return out;
}

std::vector<Image> fastModel(const FacetField& f, const Illumination& light, double ior,
                             const std::vector<Receiver>& receivers) {
  return fastModel(f, std::vector<const Illumination*>(receivers.size(), &light), ior, receivers);
}

}  // namespace caustica
