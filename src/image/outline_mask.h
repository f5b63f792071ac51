// A mask image as the object's outline: lit pixels (luminance at least half of white) are
// inside, the image spread over the object's width x height as seen from +z (columns towards
// +x, row 0 at +y, as the heightmap). Its contour is traced by marching squares through the
// pixel centres (diagonal neighbours kept apart), so the rings are simple and never touch.
#pragma once

#include <string>
#include <vector>

#include "image/image.h"
#include "scene/scene.h"

namespace caustica {

/// The rings (mm, counter-clockwise) around the lit pixels of `mask`, the outside first:
/// throws InputError naming `field` for a mask with nothing lit or lit in several pieces.
std::vector<std::vector<Vec2>> maskRings(const Image& mask, double width, double height,
                                         const std::string& field);

/// Reads a mask outline's image and traces its rings into the scene (nothing for the other
/// kinds of outline). Throws InputError naming the file and field.
void loadOutline(Scene& scene);

}  // namespace caustica
