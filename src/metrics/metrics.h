// How close a render is to its target (definitions in docs/metrics.md).
#pragma once

#include "image/image.h"

namespace caustica {

struct PatternMetrics {
  double rel_l2 = 0;      ///< ||E - T||2 / ||T||2, both normalised to unit sum
  double rmse = 0;        ///< on the display scale: target max = 1, render at the target's total
  double psnr = 0;        ///< dB, peak 1 on that scale (capped at 100 dB)
  double ssim = 0;        ///< Wang et al. 2004, 11x11 Gaussian window, sigma 1.5, same scale
  double efficiency = 0;  ///< flux landing in the rectangle / flux entering the object
};

/// `render` is flux per pixel; `target` any non-negative image of the same size; `entered` the
/// flux that entered the object in the render's units.
PatternMetrics compareImages(const Image& render, const Image& target, double entered);

/// Mean SSIM of two images of one size (values on a scale with dynamic range 1).
double ssim(const Image& a, const Image& b);

/// The render scaled to the target's total, minus the target, both divided by the target's max:
/// the signed error image that error maps show.
Image signedError(const Image& render, const Image& target);

}  // namespace caustica
