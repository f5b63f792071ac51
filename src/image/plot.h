// Small raster plots for the bench (PNG): axes with linear or logarithmic scales, polylines,
// markers and text in a built-in 5x7 pixel font. No dependency beyond the PNG writer.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "image/image.h"

namespace caustica {

using Rgb = std::array<float, 3>;  ///< display-encoded, each in [0, 1]

/// A 5 x 7 glyph of the built-in font: bit (4 - x) of row y is set where the glyph is drawn.
/// Letters are upper case only; unknown characters draw as a box.
const std::array<uint8_t, 7>& glyph(char c);

/// Draws `text` into a luminance image at (x, y) (top left), `scale` pixels per font pixel.
void drawText(Image& img, int x, int y, const std::string& text, int scale, float value);

struct Series {
  std::string label;
  std::vector<double> x, y;
  Rgb colour{0, 0, 0};
  bool line = true;  ///< join the points in order
  bool markers = true;
  bool filled = false;  ///< markers filled (e.g. the Pareto front) or hollow
};

struct PlotSpec {
  std::string title, x_label, y_label;
  bool log_x = false, log_y = false;
  int width = 900, height = 600;
  std::vector<std::string> notes;  ///< extra lines under the legend
};

/// Renders the series and writes an 8-bit RGB PNG atomically.
void writePlot(const std::string& path, const PlotSpec& spec, const std::vector<Series>& series);

/// A horizontal bar chart (one bar per label), written as PNG.
void writeBarChart(const std::string& path, const PlotSpec& spec,
                   const std::vector<std::string>& labels, const std::vector<double>& values,
                   const std::vector<Rgb>& colours);

}  // namespace caustica
