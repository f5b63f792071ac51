#include "report/chart.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "core/atomic_file.h"
#include "report/document.h"

namespace caustica {
namespace {

std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f", v);
  return buf;
}

std::string tickLabel(double v) {
  char buf[32];
  if (v != 0 && (std::abs(v) >= 1e4 || std::abs(v) < 1e-2))
    std::snprintf(buf, sizeof buf, "%.0e", v);
  else
    std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

/// An SVG being written: shapes and text in user units (pixels).
class Svg {
 public:
  Svg(int w, int h) {
    os_ << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << w << "\" height=\"" << h
        << "\" viewBox=\"0 0 " << w << " " << h << "\" font-family=\"sans-serif\">"
        << "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>";
  }
  void line(double x0, double y0, double x1, double y1, const std::string& colour, double width,
            bool dashed = false) {
    os_ << "<line x1=\"" << num(x0) << "\" y1=\"" << num(y0) << "\" x2=\"" << num(x1) << "\" y2=\""
        << num(y1) << "\" stroke=\"" << colour << "\" stroke-width=\"" << width << "\""
        << (dashed ? " stroke-dasharray=\"5 4\"" : "") << "/>";
  }
  void rect(double x0, double y0, double x1, double y1, const std::string& fill,
            const std::string& stroke = "none") {
    os_ << "<rect x=\"" << num(std::min(x0, x1)) << "\" y=\"" << num(std::min(y0, y1))
        << "\" width=\"" << num(std::abs(x1 - x0)) << "\" height=\"" << num(std::abs(y1 - y0))
        << "\" fill=\"" << fill << "\" stroke=\"" << stroke << "\"/>";
  }
  void polyline(const std::vector<std::pair<double, double>>& pts, const std::string& colour,
                bool dashed) {
    os_ << "<polyline fill=\"none\" stroke=\"" << colour << "\" stroke-width=\"2\""
        << (dashed ? " stroke-dasharray=\"5 4\"" : "") << " points=\"";
    for (const auto& [x, y] : pts) os_ << num(x) << "," << num(y) << " ";
    os_ << "\"/>";
  }
  /// anchor: "start", "middle" or "end"; rotate: degrees about the anchor point.
  void text(double x, double y, const std::string& s, int size, const std::string& anchor = "start",
            const std::string& colour = "#000000", int rotate = 0) {
    os_ << "<text x=\"" << num(x) << "\" y=\"" << num(y) << "\" font-size=\"" << size
        << "\" text-anchor=\"" << anchor << "\" fill=\"" << colour << "\"";
    if (rotate) os_ << " transform=\"rotate(" << rotate << " " << num(x) << " " << num(y) << ")\"";
    os_ << ">" << escapeXml(s) << "</text>";
  }
  std::string finish() { return os_.str() + "</svg>\n"; }

 private:
  std::ostringstream os_;
};

/// A data range widened for the eye: 5% each side (a decade at least on a log axis).
void pad(double& lo, double& hi, bool log) {
  if (log) {
    lo /= 1.3;
    hi *= 1.3;
    if (hi / lo < 10) {
      const double m = std::sqrt(hi * lo);
      lo = m / std::sqrt(10.0);
      hi = m * std::sqrt(10.0);
    }
  } else {
    const double span = hi > lo ? hi - lo : std::max(std::abs(hi), 1.0);
    lo -= 0.05 * span;
    hi += 0.05 * span;
    if (lo > 0 && lo < 0.3 * span) lo = 0;
  }
}

bool usable(double x, double y, const ChartSpec& spec) {
  return std::isfinite(x) && std::isfinite(y) && !(spec.log_x && !(x > 0)) &&
         !(spec.log_y && !(y > 0));
}

/// Maps data to the plot area [px0, px1] x [py0, py1] (y up).
struct Axes {
  double xlo = 1e300, xhi = -1e300, ylo = 1e300, yhi = -1e300;
  double px0 = 0, px1 = 0, py0 = 0, py1 = 0;
  bool log_x = false, log_y = false;
  double x(double v) const {
    const double f = log_x ? std::log(v / xlo) / std::log(xhi / xlo) : (v - xlo) / (xhi - xlo);
    return px0 + f * (px1 - px0);
  }
  double y(double v) const {
    const double f = log_y ? std::log(v / ylo) / std::log(yhi / ylo) : (v - ylo) / (yhi - ylo);
    return py1 - f * (py1 - py0);
  }
};

Axes fitAxes(const ChartSpec& spec, const std::vector<ChartSeries>& series) {
  Axes a;
  a.log_x = spec.log_x;
  a.log_y = spec.log_y;
  for (const ChartSeries& s : series)
    for (size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
      if (!usable(s.x[i], s.y[i], spec)) continue;
      a.xlo = std::min(a.xlo, s.x[i]);
      a.xhi = std::max(a.xhi, s.x[i]);
      a.ylo = std::min(a.ylo, s.y[i]);
      a.yhi = std::max(a.yhi, s.y[i]);
    }
  for (const ReferenceLine& r : spec.references) {
    if (!std::isfinite(r.at)) continue;
    double& lo = r.vertical ? a.xlo : a.ylo;
    double& hi = r.vertical ? a.xhi : a.yhi;
    lo = std::min(lo, r.at);
    hi = std::max(hi, r.at);
  }
  // Nothing to show: a unit range (a decade on a log axis).
  if (!(a.xhi >= a.xlo)) a.xlo = spec.log_x ? 1 : 0, a.xhi = spec.log_x ? 10 : 1;
  if (!(a.yhi >= a.ylo)) a.ylo = spec.log_y ? 1 : 0, a.yhi = spec.log_y ? 10 : 1;
  pad(a.xlo, a.xhi, spec.log_x);
  pad(a.ylo, a.yhi, spec.log_y);
  return a;
}

void drawFrame(Svg& svg, const ChartSpec& spec, const Axes& a) {
  for (double v : chartTicks(a.xlo, a.xhi, spec.log_x)) {
    svg.line(a.x(v), a.py0, a.x(v), a.py1, "#e0e0e0", 1);
    svg.text(a.x(v), a.py1 + 18, tickLabel(v), 12, "middle");
  }
  for (double v : chartTicks(a.ylo, a.yhi, spec.log_y)) {
    svg.line(a.px0, a.y(v), a.px1, a.y(v), "#e0e0e0", 1);
    svg.text(a.px0 - 8, a.y(v) + 4, tickLabel(v), 12, "end");
  }
  svg.rect(a.px0, a.py0, a.px1, a.py1, "none", "#000000");
  svg.text((a.px0 + a.px1) / 2, a.py1 + 42, spec.x_label, 14, "middle");
  svg.text(18, (a.py0 + a.py1) / 2, spec.y_label, 14, "middle", "#000000", -90);
  svg.text(a.px0, 24, spec.title, 16);
}

void drawReferences(Svg& svg, const ChartSpec& spec, const Axes& a) {
  for (const ReferenceLine& r : spec.references) {
    if (!std::isfinite(r.at)) continue;
    if (r.vertical) {
      svg.line(a.x(r.at), a.py0, a.x(r.at), a.py1, r.colour, 2, true);
      svg.text(a.x(r.at) + 4, a.py0 + 14, r.label, 12, "start", r.colour);
    } else {
      svg.line(a.px0, a.y(r.at), a.px1, a.y(r.at), r.colour, 1.5, true);
      svg.text(a.px0 + 4, a.y(r.at) - 4, r.label, 12, "start", r.colour);
    }
  }
}

}  // namespace

std::vector<double> chartTicks(double lo, double hi, bool log) {
  std::vector<double> out;
  if (!std::isfinite(lo) || !std::isfinite(hi) || !(hi > lo) || (log && !(lo > 0))) return out;
  if (log) {
    for (double e = std::floor(std::log10(lo)); e <= std::ceil(std::log10(hi)); e += 1) {
      const double v = std::pow(10.0, e);
      if (v >= lo * 0.999 && v <= hi * 1.001) out.push_back(v);
    }
    if (out.size() < 2) {
      for (double e = std::floor(std::log10(lo)); e <= std::ceil(std::log10(hi)); e += 1)
        for (double m : {2.0, 5.0}) {
          const double v = m * std::pow(10.0, e);
          if (v >= lo && v <= hi) out.push_back(v);
        }
      std::sort(out.begin(), out.end());
    }
    return out;
  }
  const double span = hi - lo;
  const double raw = span / 6;
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  double step = mag;
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (m * mag >= raw) {
      step = m * mag;
      break;
    }
  if (!(step > 0) || !std::isfinite(step)) return out;
  for (double v = std::ceil(lo / step) * step; v <= hi + 1e-9 * span && out.size() < 100; v += step)
    out.push_back(std::abs(v) < 1e-12 * span ? 0 : v);
  return out;
}

std::string lineChartSvg(const ChartSpec& spec, const std::vector<ChartSeries>& series) {
  Svg svg(spec.width, spec.height);
  // The legend sits right of the plot, with room for its longest label (~7 px a character).
  size_t longest = 0;
  for (const ChartSeries& s : series) longest = std::max(longest, s.label.size());
  for (const std::string& n : spec.notes) longest = std::max(longest, n.size());
  const int right = spec.legend ? std::max(160, 50 + int(longest) * 7) : 30;
  Axes a = fitAxes(spec, series);
  a.px0 = 80;
  a.px1 = spec.width - right;
  a.py0 = 44;
  a.py1 = spec.height - 60;
  drawFrame(svg, spec, a);
  drawReferences(svg, spec, a);
  double ly = a.py0;
  for (const ChartSeries& s : series) {
    std::vector<std::pair<double, double>> pts;
    for (size_t i = 0; i < s.x.size() && i < s.y.size(); ++i)
      if (usable(s.x[i], s.y[i], spec)) pts.push_back({a.x(s.x[i]), a.y(s.y[i])});
    if (s.line && pts.size() > 1) svg.polyline(pts, s.colour, s.dashed);
    if (s.markers)
      for (const auto& [x, y] : pts)
        svg.rect(x - 4, y - 4, x + 4, y + 4, s.filled ? s.colour : "white", s.colour);
    if (!spec.legend) continue;
    svg.rect(a.px1 + 16, ly + 2, a.px1 + 28, ly + 14, s.colour);
    svg.text(a.px1 + 36, ly + 13, s.label, 13);
    ly += 22;
  }
  ly += 10;
  for (const std::string& n : spec.notes) {
    svg.text(a.px1 + 16, ly + 13, n, 12);
    ly += 18;
  }
  return svg.finish();
}

std::string barChartSvg(const ChartSpec& spec, const std::vector<Bar>& bars) {
  const int bar_h = 32, gap = 16, top = 50;
  const int height = std::max(
      spec.height, top + int(bars.size()) * (bar_h + gap) + 60 + 18 * int(spec.notes.size()));
  Svg svg(spec.width, height);
  svg.text(20, 26, spec.title, 16);
  double vmax = 0;
  for (const Bar& b : bars) vmax = std::max(vmax, b.value);
  const double x0 = 220, x1 = spec.width - 120;
  double y = top;
  for (const Bar& b : bars) {
    svg.text(x0 - 10, y + bar_h / 2 + 5, b.label, 13, "end");
    const double len = vmax > 0 ? (x1 - x0) * b.value / vmax : 0;
    svg.rect(x0, y, x0 + std::max(len, 1.0), y + bar_h, b.colour);
    char value[32];
    std::snprintf(value, sizeof value, "%.3g", b.value);
    svg.text(x0 + len + 8, y + bar_h / 2 + 5, value, 13);
    y += bar_h + gap;
  }
  svg.text(x0, y + 6, spec.x_label, 13);
  y += 30;
  for (const std::string& n : spec.notes) {
    svg.text(20, y, n, 12);
    y += 18;
  }
  return svg.finish();
}

std::string histogramSvg(const ChartSpec& spec, const std::vector<Bin>& bins, double x_min,
                         double x_max, const std::string& colour) {
  Svg svg(spec.width, spec.height);
  Axes a;
  a.xlo = x_min;
  a.xhi = x_max;
  a.ylo = 0;
  a.yhi = 1e-12;
  for (const Bin& b : bins) a.yhi = std::max(a.yhi, b.value);
  a.yhi *= 1.1;
  a.px0 = 70;
  a.px1 = spec.width - 20;
  a.py0 = 34;
  a.py1 = spec.height - 50;
  drawFrame(svg, spec, a);
  for (const Bin& b : bins)
    svg.rect(a.x(b.from) + 0.5, a.y(b.value), a.x(b.to) - 0.5, a.py1, colour);
  drawReferences(svg, spec, a);
  return svg.finish();
}

void writeSvg(const std::string& path, const std::string& svg) {
  writeFileAtomically(path, [&](std::ostream& o) { o << svg; });
}

}  // namespace caustica
