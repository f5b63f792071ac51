// A 5 x 7 pixel font for drawing text into target images (the bundled text scene). Charts are
// SVG (report/chart.h), not drawn with this.
#pragma once

#include <array>
#include <cstdint>
#include <string>

#include "image/image.h"

namespace caustica {

/// A 5 x 7 glyph: bit (4 - x) of row y is set where the glyph is drawn. Letters are upper case
/// only; unknown characters draw as a box.
const std::array<uint8_t, 7>& glyph(char c);

/// Draws `text` into a luminance image at (x, y) (top left), `scale` pixels per font pixel.
void drawText(Image& img, int x, int y, const std::string& text, int scale, float value);

}  // namespace caustica
