#include "image/targets.h"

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
    if (!(normalizeToUnitSum(t.pmf) > 0))
      throw InputError(scene.path + ": " + field + ": " + p.image +
                       " is black everywhere (after resampling to " +
                       std::to_string(t.receiver.res_x) + "x" + std::to_string(t.receiver.res_y) +
                       "); a target needs some light");
    targets.push_back(std::move(t));
  }
  return targets;
}

std::vector<Receiver> receiversOf(const std::vector<Target>& targets) {
  std::vector<Receiver> out;
  out.reserve(targets.size());
  for (const Target& t : targets) out.push_back(t.receiver);
  return out;
}

}  // namespace caustica
