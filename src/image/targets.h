// Target images: each pattern's image, as linear luminance on its receiver's working grid,
// normalised to unit sum (a pmf over the pattern's pixels).
#pragma once

#include <vector>

#include "image/image.h"
#include "scene/receiver.h"

namespace caustica {

struct Target {
  Receiver receiver;
  Image pmf;  ///< receiver.res_x x receiver.res_y, sums to 1
};

/// The targets' receivers, in order.
std::vector<Receiver> receiversOf(const std::vector<Target>& targets);

/// Loads and resamples every pattern's image. Throws InputError naming the pattern and file for
/// missing, unreadable, all-zero or non-finite images.
std::vector<Target> loadTargets(const Scene& scene);

}  // namespace caustica
