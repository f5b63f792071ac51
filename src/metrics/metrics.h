// How close a render is to its target (definitions in docs/metrics.md).
#pragma once

#include <limits>

#include "image/image.h"

namespace caustica {

struct PatternMetrics {
  double rel_l2 = 0;      ///< ||E - T||2 / ||T||2, both normalised to unit sum
  double rmse = 0;        ///< on the display scale: target max = 1, render at the target's total
  double psnr = 0;        ///< dB, peak 1 on that scale (capped at 100 dB)
  double ssim = 0;        ///< Wang et al. 2004, 11x11 Gaussian window, sigma 1.5, same scale
  double efficiency = 0;  ///< flux landing in the rectangle / flux entering the object
  /// Where the target is dark (under kDarkFraction of its max): the fraction of the render's
  /// light in the rectangle that lands there, and the mean render there over the mean where the
  /// target is lit (0 when the target has no dark pixel).
  double leak = 0, dark_to_lit = 0;
  /// The Monte Carlo noise floor of rel_l2 (noiseFloor); NaN for an image that is not traced.
  double noise = std::numeric_limits<double>::quiet_NaN();
};

/// A target pixel under this fraction of the target's max counts as dark (leak, dark_to_lit).
constexpr double kDarkFraction = 0.02;

/// `render` is flux per pixel; `target` any non-negative image of the same size; `entered` the
/// flux that entered the object in the render's units.
PatternMetrics compareImages(const Image& render, const Image& target, double entered);

/// The noise floor of a traced render's rel_l2 from two independent halves of its rays, `half`
/// (one half's flux) and render - half (the other's): ||A/|A| - B/|B||| / (2 ||T/|T|||), the
/// norm the render's own noise adds to its rel_l2 (rel_l2^2 is about true^2 + noise^2). NaN
/// when a half is empty.
double noiseFloor(const Image& render, const Image& half, const Image& target);

/// Mean SSIM of two images of one size (values on a scale with dynamic range 1).
double ssim(const Image& a, const Image& b);

/// The render scaled to the target's total, minus the target, both divided by the target's max:
/// the signed error image that error maps show.
Image signedError(const Image& render, const Image& target);

}  // namespace caustica
