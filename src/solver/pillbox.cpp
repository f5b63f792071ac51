#include "solver/pillbox.h"

#include <cmath>

namespace caustica {

Pillbox pillbox(double diameter_px) {
  Pillbox k;
  if (!(diameter_px >= 0.01)) return k;
  const double rad = 0.5 * diameter_px;
  k.radius = int(std::ceil(rad));
  const int side = 2 * k.radius + 1;
  k.weights.assign(size_t(side) * side, 0.0);
  // The disc sampled on a grid fine for both the disc and the pixels.
  const int n = std::max(32, int(std::ceil(16 * diameter_px)));
  auto tri = [](double t) { return std::max(0.0, 1.0 - std::abs(t)); };
  double total = 0;
  std::vector<double> wx(side), wy(side);
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const double x = -rad + (i + 0.5) * diameter_px / n, y = -rad + (j + 0.5) * diameter_px / n;
      if (x * x + y * y > rad * rad) continue;
      for (int m = 0; m < side; ++m) {
        wx[m] = tri(x - (m - k.radius));
        wy[m] = tri(y - (m - k.radius));
      }
      for (int my = 0; my < side; ++my)
        for (int mx = 0; mx < side; ++mx) k.weights[size_t(my) * side + mx] += wx[mx] * wy[my];
      total += 1;
    }
  for (double& w : k.weights) w /= total;
  return k;
}

void convolve(std::vector<double>& img, int w, int h, const Pillbox& k) {
  if (k.empty()) return;
  const std::vector<double> src = img;
  const int r = k.radius, side = 2 * r + 1;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      double sum = 0;
      for (int dy = -r; dy <= r; ++dy) {
        const int yy = y + dy;
        if (yy < 0 || yy >= h) continue;
        const double* row = &src[size_t(yy) * w];
        const double* kr = &k.weights[size_t(dy + r) * side + r];
        for (int dx = -r; dx <= r; ++dx) {
          const int xx = x + dx;
          if (xx >= 0 && xx < w) sum += kr[dx] * row[xx];
        }
      }
      img[size_t(y) * w + x] = sum;
    }
}

}  // namespace caustica
