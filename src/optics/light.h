// The light, as the scene states it and as the tracer and the solvers use it. Directional (an
// ideal parallel beam) is the one kind today; a new source (a point light, the sun's disc, an
// LED) adds its kind here, its parsing in scene/scene.cpp, and answers incidentAt for it; the
// tracer launches every ray through incidentAt, and each solver states which kinds it designs
// for (docs/architecture.md).
#pragma once

#include <string>

#include "core/vec.h"

namespace caustica {

struct Light {
  enum class Kind { Directional };
  Kind kind = Kind::Directional;
  Vec3 direction{0, 0, 1};  ///< Directional: unit, travelling towards +z

  /// The unit direction (in air, towards +z) of the light reaching point (x, y) of the flat
  /// back face z = 0.
  Vec3 incidentAt(double /*x*/, double /*y*/) const { return direction; }

  /// The scene file's name of the kind.
  std::string typeName() const { return "directional"; }
};

}  // namespace caustica
