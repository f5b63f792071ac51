// Charts as SVG, the one way caustica draws them (the bench's plots, the smoothing trade-off,
// the report's tilt histogram): line and scatter plots on linear or logarithmic axes, with
// reference lines; horizontal bar charts; histograms. Text is real text in the SVG, set in the
// viewer's sans-serif font.
#pragma once

#include <string>
#include <vector>

namespace caustica {

struct ChartSeries {
  std::string label;
  std::vector<double> x, y;
  std::string colour = "#000000";
  bool line = true;     ///< join the points in order
  bool markers = true;  ///< a square at every point
  bool filled = false;  ///< markers filled (e.g. the Pareto front) or hollow
  bool dashed = false;
};

/// A labelled line across the plot at x = at (vertical) or y = at.
struct ReferenceLine {
  double at = 0;
  bool vertical = false;
  std::string label;
  std::string colour = "#cc0000";
};

struct ChartSpec {
  std::string title, x_label, y_label;
  bool log_x = false, log_y = false;
  int width = 900, height = 560;
  std::vector<std::string> notes;  ///< extra lines under the legend
  std::vector<ReferenceLine> references;
  bool legend = true;
};

/// Lines and markers of every series (non-finite points, and non-positive ones on a log axis,
/// are left out), axes with ticks, the legend on the right.
std::string lineChartSvg(const ChartSpec& spec, const std::vector<ChartSeries>& series);

struct Bar {
  std::string label;
  double value = 0;
  std::string colour = "#1f77b4";
};

/// One horizontal bar per value, its value at its end.
std::string barChartSvg(const ChartSpec& spec, const std::vector<Bar>& bars);

struct Bin {
  double from = 0, to = 0, value = 0;
};

/// Columns over [from, to) on a linear x axis from x_min to x_max.
std::string histogramSvg(const ChartSpec& spec, const std::vector<Bin>& bins, double x_min,
                         double x_max, const std::string& colour = "#44aa77");

/// Tick values covering [lo, hi]: powers of ten on a log axis, 1-2-5 steps on a linear one.
std::vector<double> chartTicks(double lo, double hi, bool log);

/// Writes an SVG file atomically.
void writeSvg(const std::string& path, const std::string& svg);

}  // namespace caustica
