// The solver's coarse copies of an image (LbfgsOptions::coarse_levels): linear interpolation
// by two and its transpose, a tent filter that shrinks by two and keeps the total. A loss on
// the shrunk image back-propagates through the interpolation, so its gradient is smooth
// across the fine pixels: a box of light anywhere in a uniformly lit dark area feels the slope
// towards where light is missing, which the fine residual alone (flat there) never shows it.
#pragma once

#include <algorithm>
#include <cstddef>
#include <vector>

namespace caustica {

/// The pixels [x0, x1) x [y0, y1) of an image.
struct PixelRect {
  int x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  bool empty() const { return x0 >= x1 || y0 >= y1; }
  size_t area() const { return empty() ? 0 : size_t(x1 - x0) * size_t(y1 - y0); }
  static PixelRect whole(int w, int h) { return {0, 0, w, h}; }
  /// The smallest rectangle holding both (either may be empty).
  void add(const PixelRect& o) {
    if (o.empty()) return;
    if (empty()) {
      *this = o;
      return;
    }
    x0 = std::min(x0, o.x0), y0 = std::min(y0, o.y0);
    x1 = std::max(x1, o.x1), y1 = std::max(y1, o.y1);
  }
  /// This rectangle of a w x h image as the (w + 1) / 2 x (h + 1) / 2 image's pixels that
  /// shrinkByTwo spreads it onto: those that addGrownByTwo reads for it.
  PixelRect shrunk(int w, int h) const;
};

/// `img` (w x h, row-major) shrunk to (w + 1) / 2 x (h + 1) / 2 into `out`: the transpose of
/// addGrownByTwo, so each fine pixel's value is shared between the coarse pixels it is
/// interpolated from and the total is kept. `scratch` is working memory (kept by callers
/// that shrink often: a fresh large buffer costs a page fault per 4 KiB).
void shrinkByTwo(const std::vector<double>& img, int w, int h, std::vector<double>& out,
                 std::vector<double>& scratch);
std::vector<double> shrinkByTwo(const std::vector<double>& img, int w, int h);
/// shrinkByTwo of an image that is zero outside `in`, reading `img` inside `in` alone and
/// writing `out` inside in.shrunk(w, h) alone: there the same bits as the whole image's
/// shrink (every sample outside `in` would add a zero), elsewhere `out` keeps what it held.
void shrinkByTwo(const std::vector<double>& img, int w, int h, std::vector<double>& out,
                 std::vector<double>& scratch, const PixelRect& in);

/// `coarse` ((w + 1) / 2 x (h + 1) / 2) linearly interpolated up to w x h and added to `fine`:
/// fine pixel i sits at i / 2 - 1 / 4 in coarse pixels (the centres aligned), clamped at the
/// edges.
void addGrownByTwo(const std::vector<double>& coarse, int w, int h, std::vector<double>& fine,
                   std::vector<double>& scratch);
/// addGrownByTwo into the fine pixels inside `out` alone (the same bits there), reading
/// `coarse` inside out.shrunk(w, h) alone.
void addGrownByTwo(const std::vector<double>& coarse, int w, int h, std::vector<double>& fine,
                   std::vector<double>& scratch, const PixelRect& out);

}  // namespace caustica
