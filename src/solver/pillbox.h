// The blur an extended light source gives every detail: each cell throws an image of the source,
// a uniform disc (a pillbox) of the source's angular diameter times the distance. The models
// convolve their images with it, and the solver back-propagates through the same kernel.
#pragma once

#include <vector>

namespace caustica {

/// The pillbox of `diameter` pixels as a kernel between pixel images: an image of uniform
/// pixels blurred by the disc and binned again into pixels, so that weight m is the mean over
/// the disc of tri(x - m_x) tri(y - m_y), tri the unit box convolved with itself (a disc far
/// under a pixel still spills into the neighbours, as it does on the receiver). `radius`
/// pixels each side of the centre; empty when the disc is under a hundredth of a pixel.
struct Pillbox {
  int radius = 0;
  std::vector<double> weights;  ///< (2 radius + 1)^2, row-major

  bool empty() const { return weights.empty(); }
};

Pillbox pillbox(double diameter_px);

/// `img` (w x h, row-major) convolved with `k`, zero outside the image (light that the blur
/// spreads past the edge leaves it). The kernel is symmetric: the same call back-propagates.
void convolve(std::vector<double>& img, int w, int h, const Pillbox& k);

}  // namespace caustica
