#include "image/targets.h"

#include <memory>
#include <utility>

#include "core/error.h"

namespace caustica {

std::vector<Target> loadTargets(const Scene& scene) {
  std::vector<Target> targets;
  for (size_t k = 0; k < scene.patterns.size(); ++k) {
    const PatternSpec& p = scene.patterns[k];
    const std::string field = "patterns[" + std::to_string(k) + "].image";
    Image img;
    try {
      img = loadLuminance(p.image);
    } catch (const InputError& e) {
      throw InputError(scene.path + ": " + field + ": " + e.what());
    }
    Target t;
    t.receiver = receiverFor(scene, k);
    t.pmf = resample(img, t.receiver.res_x, t.receiver.res_y);
    t.source = std::make_shared<const Image>(std::move(img));
    if (!(normalizeToUnitSum(t.pmf) > 0))
      throw InputError(scene.path + ": " + field + ": " + p.image +
                       " is black everywhere (after resampling to " +
                       std::to_string(t.receiver.res_x) + "x" + std::to_string(t.receiver.res_y) +
                       "); a target needs some light");
    targets.push_back(std::move(t));
  }
  return targets;
}

std::vector<Target> finerTargets(const std::vector<Target>& targets, int factor) {
  if (factor <= 1) return targets;
  std::vector<Target> out = targets;
  for (Target& t : out) {
    const Image coarse = t.pmf;  // a copy: t.pmf is replaced below
    t.receiver.res_x = coarse.width * factor;
    t.receiver.res_y = coarse.height * factor;
    if (t.source) {
      t.pmf = resample(*t.source, t.receiver.res_x, t.receiver.res_y);
    } else {
      t.pmf = Image(t.receiver.res_x, t.receiver.res_y);
      for (int y = 0; y < t.pmf.height; ++y)
        for (int x = 0; x < t.pmf.width; ++x) t.pmf.at(x, y) = coarse.at(x / factor, y / factor);
    }
    normalizeToUnitSum(t.pmf);
  }
  return out;
}

std::vector<Receiver> receiversOf(const std::vector<Target>& targets) {
  std::vector<Receiver> out;
  out.reserve(targets.size());
  for (const Target& t : targets) out.push_back(t.receiver);
  return out;
}

}  // namespace caustica
