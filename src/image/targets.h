// Target images: each pattern's image, as linear luminance on its receiver's working grid,
// normalised to unit sum (a pmf over the pattern's pixels).
#pragma once

#include <memory>
#include <vector>

#include "image/image.h"
#include "scene/receiver.h"

namespace caustica {

struct Target {
  Receiver receiver;
  Image pmf;  ///< receiver.res_x x receiver.res_y, sums to 1
  /// The image as loaded (linear luminance, its own size), for finer working grids; null for
  /// targets made in memory.
  std::shared_ptr<const Image> source;
};

/// The targets' receivers, in order.
std::vector<Receiver> receiversOf(const std::vector<Target>& targets);

/// Loads and resamples every pattern's image. Throws InputError naming the pattern and file for
/// missing, unreadable, all-zero or non-finite images.
std::vector<Target> loadTargets(const Scene& scene);

/// The targets on receivers `factor` times finer per axis (factor >= 1): each pmf resampled
/// from the source image (exact area means), or where there is none each pixel split into
/// factor x factor equal ones, so that the finer pmf's box-filtered image is the original.
std::vector<Target> finerTargets(const std::vector<Target>& targets, int factor);

}  // namespace caustica
