// The set-up sheet: a to-scale side view of the installation (light, object, every screen at
// its distance), drawn as SVG from the scene the design settled on (scene_adjusted.json where
// the screens moved), with the sizes and which face faces the light.
#pragma once

#include <string>

#include "scene/scene.h"

namespace caustica {

/// The side view (looking along -x: z runs to the right, y up), one uniform scale in both
/// directions, `width` pixels wide.
std::string setupSheetSvg(const Scene& scene, int width = 960);

}  // namespace caustica
