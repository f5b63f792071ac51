#include "solver/fast_model.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

#include "core/error.h"
#include "optics/optics.h"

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

std::vector<Image> fastModel(const FacetField& f, const std::vector<Vec3>& dirs, const Vec3& d_in,
                             double ior, const std::vector<Receiver>& receivers) {
  CAUSTICA_CHECK(dirs.size() == f.cells(), "one direction per cell");
  const size_t n = f.cells();
  std::vector<double> trans(n);
  for (size_t c = 0; c < n; ++c) {
    const Vec3 nrm = normalize(Vec3{-f.a[c], -f.b[c], 1.0});
    trans[c] = 1.0 - fresnelReflectance(d_in, -nrm, ior, 1.0);
  }
  std::vector<Image> out(receivers.size());
  // One receiver per task, cells in order: the same sums whatever the thread count.
  tbb::parallel_for(size_t(0), receivers.size(), [&](size_t k) {
    const Receiver& r = receivers[k];
    std::vector<double> acc(size_t(r.res_x) * r.res_y, 0.0);
    std::vector<double> wx, wy;
    for (size_t c = 0; c < n; ++c) {
      const int i = int(c % f.nx), j = int(c / f.nx);
      const Vec3& d = dirs[c];
      const double dist = r.z - f.z0[c];
      const double px = f.xCenter(i) + dist * d.x / d.z, py = f.yCenter(j) + dist * d.y / d.z;
      double c0, r0, c1, r1;
      r.toPixel(px + 0.5 * f.dx(), py + 0.5 * f.dy(), c0, r0);  // columns run towards -x
      r.toPixel(px - 0.5 * f.dx(), py - 0.5 * f.dy(), c1, r1);
      int fx, fy;
      overlaps(c0, c1, r.res_x, fx, wx);
      overlaps(r0, r1, r.res_y, fy, wy);
      const double flux = trans[c] / double(n);
      for (size_t b = 0; b < wy.size(); ++b)
        for (size_t a = 0; a < wx.size(); ++a)
          acc[size_t(fy + b) * r.res_x + fx + a] += flux * wx[a] * wy[b];
    }
    Image img(r.res_x, r.res_y);
    for (size_t p = 0; p < acc.size(); ++p) img.pixels[p] = float(acc[p]);
    out[k] = std::move(img);
  });
  return out;
}

}  // namespace caustica
