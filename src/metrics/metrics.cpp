#include "metrics/metrics.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"

namespace caustica {
namespace {

/// Both images on the display scale: target / max(target), render at the target's total.
void displayScale(const Image& render, const Image& target, Image& e, Image& t) {
  const double st = target.sum(), se = render.sum();
  const double tmax = target.maxValue();
  e = render;
  t = target;
  const double ke = (se > 0 && tmax > 0) ? st / se / tmax : 0.0;
  const double kt = tmax > 0 ? 1.0 / tmax : 0.0;
  for (float& v : e.pixels) v = float(v * ke);
  for (float& v : t.pixels) v = float(v * kt);
}

std::vector<double> gaussianKernel(int radius, double sigma) {
  std::vector<double> k(2 * radius + 1);
  for (int i = -radius; i <= radius; ++i) k[i + radius] = std::exp(-0.5 * i * i / (sigma * sigma));
  return k;
}

/// Separable Gaussian blur with the window truncated and renormalised at the borders.
std::vector<double> blur(const std::vector<double>& src, int w, int h,
                         const std::vector<double>& k) {
  const int r = int(k.size() / 2);
  std::vector<double> tmp(src.size()), out(src.size());
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      double s = 0, ws = 0;
      for (int i = -r; i <= r; ++i) {
        int xx = x + i;
        if (xx < 0 || xx >= w) continue;
        s += k[i + r] * src[size_t(y) * w + xx];
        ws += k[i + r];
      }
      tmp[size_t(y) * w + x] = s / ws;
    }
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      double s = 0, ws = 0;
      for (int i = -r; i <= r; ++i) {
        int yy = y + i;
        if (yy < 0 || yy >= h) continue;
        s += k[i + r] * tmp[size_t(yy) * w + x];
        ws += k[i + r];
      }
      out[size_t(y) * w + x] = s / ws;
    }
  return out;
}

/// Leak and dark-to-lit ratio of `render` where `target` is dark.
void darkAreas(const Image& render, const Image& target, PatternMetrics& m) {
  const double threshold = kDarkFraction * target.maxValue();
  double dark = 0, lit = 0, total = 0;
  size_t n_dark = 0, n_lit = 0;
  for (size_t i = 0; i < render.pixels.size(); ++i) {
    const double e = render.pixels[i];
    total += e;
    if (target.pixels[i] < threshold) {
      dark += e;
      ++n_dark;
    } else {
      lit += e;
      ++n_lit;
    }
  }
  m.leak = total > 0 ? dark / total : 0.0;
  m.dark_to_lit =
      n_dark && n_lit && lit > 0 ? (dark / double(n_dark)) / (lit / double(n_lit)) : 0.0;
}

}  // namespace

double ssim(const Image& a, const Image& b) {
  CAUSTICA_CHECK(a.width == b.width && a.height == b.height, "ssim of images of different sizes");
  const int w = a.width, h = a.height;
  const size_t n = size_t(w) * h;
  std::vector<double> x(n), y(n), xx(n), yy(n), xy(n);
  for (size_t i = 0; i < n; ++i) {
    x[i] = a.pixels[i];
    y[i] = b.pixels[i];
    xx[i] = x[i] * x[i];
    yy[i] = y[i] * y[i];
    xy[i] = x[i] * y[i];
  }
  const auto k = gaussianKernel(5, 1.5);
  auto mx = blur(x, w, h, k), my = blur(y, w, h, k);
  auto sxx = blur(xx, w, h, k), syy = blur(yy, w, h, k), sxy = blur(xy, w, h, k);
  const double c1 = 0.01 * 0.01, c2 = 0.03 * 0.03;  // K1 = 0.01, K2 = 0.03, L = 1
  double total = 0;
  for (size_t i = 0; i < n; ++i) {
    const double vx = sxx[i] - mx[i] * mx[i], vy = syy[i] - my[i] * my[i];
    const double cxy = sxy[i] - mx[i] * my[i];
    total += ((2 * mx[i] * my[i] + c1) * (2 * cxy + c2)) /
             ((mx[i] * mx[i] + my[i] * my[i] + c1) * (vx + vy + c2));
  }
  return total / double(n);
}

PatternMetrics compareImages(const Image& render, const Image& target, double entered) {
  CAUSTICA_CHECK(render.width == target.width && render.height == target.height,
                 "render and target differ in size");
  PatternMetrics m;
  const double se = render.sum(), st = target.sum();
  CAUSTICA_CHECK(st > 0, "target with no light");
  double num = 0, den = 0;
  for (size_t i = 0; i < render.pixels.size(); ++i) {
    const double e = se > 0 ? render.pixels[i] / se : 0.0;
    const double t = target.pixels[i] / st;
    num += (e - t) * (e - t);
    den += t * t;
  }
  m.rel_l2 = std::sqrt(num / den);
  Image e, t;
  displayScale(render, target, e, t);
  double sq = 0;
  for (size_t i = 0; i < e.pixels.size(); ++i)
    sq += double(e.pixels[i] - t.pixels[i]) * (e.pixels[i] - t.pixels[i]);
  m.rmse = std::sqrt(sq / double(e.pixels.size()));
  m.psnr = m.rmse > 0 ? std::min(100.0, -20.0 * std::log10(m.rmse)) : 100.0;
  m.ssim = ssim(e, t);
  m.efficiency = entered > 0 ? se / entered : 0.0;
  darkAreas(render, target, m);
  return m;
}

double noiseFloor(const Image& render, const Image& half, const Image& target) {
  CAUSTICA_CHECK(
      render.pixels.size() == half.pixels.size() && render.pixels.size() == target.pixels.size(),
      "noise floor of images of different sizes");
  const double sb = half.sum(), sa = render.sum() - sb, st = target.sum();
  if (!(sa > 0) || !(sb > 0) || !(st > 0)) return std::numeric_limits<double>::quiet_NaN();
  double num = 0, den = 0;
  for (size_t i = 0; i < render.pixels.size(); ++i) {
    const double b = half.pixels[i], a = double(render.pixels[i]) - b;
    const double d = a / sa - b / sb, t = target.pixels[i] / st;
    num += d * d;
    den += t * t;
  }
  return 0.5 * std::sqrt(num / den);
}

Image signedError(const Image& render, const Image& target) {
  Image e, t;
  displayScale(render, target, e, t);
  for (size_t i = 0; i < e.pixels.size(); ++i) e.pixels[i] -= t.pixels[i];
  return e;
}

}  // namespace caustica
