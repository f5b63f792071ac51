// Exact area coverage of a triangle over a pixel grid: how much of the triangle each unit
// pixel [c, c + 1) x [r, r + 1) holds. The exact direct light (tracer.cpp) spreads every
// facet's beam, a triangle of uniform irradiance on the receiver, over the pixels it covers.
#pragma once

#include <functional>

#include "core/vec.h"

namespace caustica {

/// Calls `add(col, row, area)` for every pixel of the res_x x res_y grid that triangle
/// (a, b, c), in continuous pixel coordinates, overlaps with positive area; the areas are in
/// square pixels and sum to the part of the triangle inside the grid. Either winding.
void pixelCoverage(const Vec2& a, const Vec2& b, const Vec2& c, int res_x, int res_y,
                   const std::function<void(int col, int row, double area)>& add);

/// The triangle's area in the same units (unsigned).
double triangleArea(const Vec2& a, const Vec2& b, const Vec2& c);

}  // namespace caustica
