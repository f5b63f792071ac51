// The solver's coarse copies of an image (LbfgsOptions::coarse_levels): linear interpolation
// by two and its transpose, a tent filter that shrinks by two and keeps the total. A loss on
// the shrunk image back-propagates through the interpolation, so its gradient is smooth
// across the fine pixels: a box of light anywhere in a uniformly lit dark area feels the slope
// towards where light is missing, which the fine residual alone (flat there) never shows it.
#pragma once

#include <vector>

namespace caustica {

/// `img` (w x h, row-major) shrunk to (w + 1) / 2 x (h + 1) / 2 into `out`: the transpose of
/// addGrownByTwo, so each fine pixel's value is shared between the coarse pixels it is
/// interpolated from and the total is kept. `scratch` is working memory (kept by callers
/// that shrink often: a fresh large buffer costs a page fault per 4 KiB).
void shrinkByTwo(const std::vector<double>& img, int w, int h, std::vector<double>& out,
                 std::vector<double>& scratch);
std::vector<double> shrinkByTwo(const std::vector<double>& img, int w, int h);

/// `coarse` ((w + 1) / 2 x (h + 1) / 2) linearly interpolated up to w x h and added to `fine`:
/// fine pixel i sits at i / 2 - 1 / 4 in coarse pixels (the centres aligned), clamped at the
/// edges.
void addGrownByTwo(const std::vector<double>& coarse, int w, int h, std::vector<double>& fine,
                   std::vector<double>& scratch);

}  // namespace caustica
