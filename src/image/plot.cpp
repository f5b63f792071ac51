#include "image/plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>

#include "core/error.h"

namespace caustica {
namespace {

// The font: 5 x 7, rows top to bottom, bit 4 is the leftmost column.
const std::map<char, std::array<uint8_t, 7>>& font() {
  static const std::map<char, std::array<uint8_t, 7>> f = {
      {' ', {0, 0, 0, 0, 0, 0, 0}},
      {'0', {0x0E, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0E}},
      {'1', {0x04, 0x0C, 0x04, 0x04, 0x04, 0x04, 0x0E}},
      {'2', {0x0E, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1F}},
      {'3', {0x1F, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0E}},
      {'4', {0x02, 0x06, 0x0A, 0x12, 0x1F, 0x02, 0x02}},
      {'5', {0x1F, 0x10, 0x1E, 0x01, 0x01, 0x11, 0x0E}},
      {'6', {0x06, 0x08, 0x10, 0x1E, 0x11, 0x11, 0x0E}},
      {'7', {0x1F, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08}},
      {'8', {0x0E, 0x11, 0x11, 0x0E, 0x11, 0x11, 0x0E}},
      {'9', {0x0E, 0x11, 0x11, 0x0F, 0x01, 0x02, 0x0C}},
      {'A', {0x0E, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11}},
      {'B', {0x1E, 0x11, 0x11, 0x1E, 0x11, 0x11, 0x1E}},
      {'C', {0x0E, 0x11, 0x10, 0x10, 0x10, 0x11, 0x0E}},
      {'D', {0x1C, 0x12, 0x11, 0x11, 0x11, 0x12, 0x1C}},
      {'E', {0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x1F}},
      {'F', {0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x10}},
      {'G', {0x0E, 0x11, 0x10, 0x17, 0x11, 0x11, 0x0F}},
      {'H', {0x11, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11}},
      {'I', {0x0E, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0E}},
      {'J', {0x07, 0x02, 0x02, 0x02, 0x02, 0x12, 0x0C}},
      {'K', {0x11, 0x12, 0x14, 0x18, 0x14, 0x12, 0x11}},
      {'L', {0x10, 0x10, 0x10, 0x10, 0x10, 0x10, 0x1F}},
      {'M', {0x11, 0x1B, 0x15, 0x15, 0x11, 0x11, 0x11}},
      {'N', {0x11, 0x11, 0x19, 0x15, 0x13, 0x11, 0x11}},
      {'O', {0x0E, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E}},
      {'P', {0x1E, 0x11, 0x11, 0x1E, 0x10, 0x10, 0x10}},
      {'Q', {0x0E, 0x11, 0x11, 0x11, 0x15, 0x12, 0x0D}},
      {'R', {0x1E, 0x11, 0x11, 0x1E, 0x14, 0x12, 0x11}},
      {'S', {0x0F, 0x10, 0x10, 0x0E, 0x01, 0x01, 0x1E}},
      {'T', {0x1F, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04}},
      {'U', {0x11, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E}},
      {'V', {0x11, 0x11, 0x11, 0x11, 0x11, 0x0A, 0x04}},
      {'W', {0x11, 0x11, 0x11, 0x15, 0x15, 0x15, 0x0A}},
      {'X', {0x11, 0x11, 0x0A, 0x04, 0x0A, 0x11, 0x11}},
      {'Y', {0x11, 0x11, 0x11, 0x0A, 0x04, 0x04, 0x04}},
      {'Z', {0x1F, 0x01, 0x02, 0x04, 0x08, 0x10, 0x1F}},
      {'.', {0, 0, 0, 0, 0, 0x0C, 0x0C}},
      {',', {0, 0, 0, 0, 0x0C, 0x04, 0x08}},
      {':', {0, 0x0C, 0x0C, 0, 0x0C, 0x0C, 0}},
      {'-', {0, 0, 0, 0x1F, 0, 0, 0}},
      {'+', {0, 0x04, 0x04, 0x1F, 0x04, 0x04, 0}},
      {'=', {0, 0, 0x1F, 0, 0x1F, 0, 0}},
      {'_', {0, 0, 0, 0, 0, 0, 0x1F}},
      {'/', {0x01, 0x01, 0x02, 0x04, 0x08, 0x10, 0x10}},
      {'(', {0x02, 0x04, 0x08, 0x08, 0x08, 0x04, 0x02}},
      {')', {0x08, 0x04, 0x02, 0x02, 0x02, 0x04, 0x08}},
      {'^', {0x04, 0x0A, 0x11, 0, 0, 0, 0}},
      {'%', {0x18, 0x19, 0x02, 0x04, 0x08, 0x13, 0x03}},
      {'x', {0, 0, 0x11, 0x0A, 0x04, 0x0A, 0x11}},
      {'*', {0, 0x04, 0x15, 0x0E, 0x15, 0x04, 0}},
  };
  return f;
}

constexpr int kScale = 2;  // font pixels to image pixels in plots

struct Canvas {
  int w, h;
  std::vector<float> rgb;
  Canvas(int w_, int h_) : w(w_), h(h_), rgb(size_t(w_) * h_ * 3, 1.f) {}
  void set(int x, int y, const Rgb& c) {
    if (x < 0 || y < 0 || x >= w || y >= h) return;
    for (int k = 0; k < 3; ++k) rgb[(size_t(y) * w + x) * 3 + k] = c[k];
  }
  void line(double x0, double y0, double x1, double y1, const Rgb& c, int thick = 1) {
    if (!std::isfinite(x0) || !std::isfinite(y0) || !std::isfinite(x1) || !std::isfinite(y1))
      return;
    const int n = int(std::max(std::abs(x1 - x0), std::abs(y1 - y0))) + 1;
    for (int i = 0; i <= n; ++i) {
      const double t = double(i) / n;
      const int x = int(std::lround(x0 + t * (x1 - x0))), y = int(std::lround(y0 + t * (y1 - y0)));
      for (int dy = -(thick / 2); dy <= thick / 2; ++dy)
        for (int dx = -(thick / 2); dx <= thick / 2; ++dx) set(x + dx, y + dy, c);
    }
  }
  void rect(int x0, int y0, int x1, int y1, const Rgb& c, bool fill) {
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x)
        if (fill || y == y0 || y == y1 || x == x0 || x == x1) set(x, y, c);
  }
  void text(int x, int y, const std::string& s, const Rgb& c, int scale = kScale) {
    for (char ch : s) {
      const auto& g = glyph(ch);
      for (int gy = 0; gy < 7; ++gy)
        for (int gx = 0; gx < 5; ++gx)
          if (g[gy] & (0x10 >> gx))
            for (int sy = 0; sy < scale; ++sy)
              for (int sx = 0; sx < scale; ++sx) set(x + gx * scale + sx, y + gy * scale + sy, c);
      x += 6 * scale;
    }
  }
  /// Text rotated a quarter turn (reading bottom to top), its first character at the bottom.
  void textUp(int x, int y, const std::string& s, const Rgb& c) {
    for (char ch : s) {
      const auto& g = glyph(ch);
      for (int gy = 0; gy < 7; ++gy)
        for (int gx = 0; gx < 5; ++gx)
          if (g[gy] & (0x10 >> gx))
            for (int sy = 0; sy < kScale; ++sy)
              for (int sx = 0; sx < kScale; ++sx)
                set(x + gy * kScale + sx, y - gx * kScale - sy, c);
      y -= 6 * kScale;
    }
  }
};

int textWidth(const std::string& s) { return int(s.size()) * 6 * kScale; }

std::string tick(double v) {
  char buf[32];
  if (v != 0 && (std::abs(v) >= 1e4 || std::abs(v) < 1e-2))
    std::snprintf(buf, sizeof buf, "%.0e", v);
  else
    std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

/// Tick values covering [lo, hi]: powers of ten on a log axis, 1-2-5 steps on a linear one.
std::vector<double> ticks(double lo, double hi, bool log) {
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

}  // namespace

const std::array<uint8_t, 7>& glyph(char c) {
  static const std::array<uint8_t, 7> box = {0x1F, 0x11, 0x11, 0x11, 0x11, 0x11, 0x1F};
  const auto& f = font();
  char u = c;
  if (c >= 'a' && c <= 'z' && c != 'x') u = char(c - 'a' + 'A');
  auto it = f.find(u);
  return it == f.end() ? box : it->second;
}

void drawText(Image& img, int x, int y, const std::string& text, int scale, float value) {
  for (char ch : text) {
    const auto& g = glyph(ch);
    for (int gy = 0; gy < 7; ++gy)
      for (int gx = 0; gx < 5; ++gx)
        if (g[gy] & (0x10 >> gx))
          for (int sy = 0; sy < scale; ++sy)
            for (int sx = 0; sx < scale; ++sx) {
              const int px = x + gx * scale + sx, py = y + gy * scale + sy;
              if (px >= 0 && py >= 0 && px < img.width && py < img.height) img.at(px, py) = value;
            }
    x += 6 * scale;
  }
}

void writePlot(const std::string& path, const PlotSpec& spec, const std::vector<Series>& series) {
  Canvas cv(spec.width, spec.height);
  // The legend sits right of the plot: room for its longest label (a swatch, then 6 px a
  // character at kScale).
  size_t longest = 0;
  for (const Series& s : series) longest = std::max(longest, s.label.size());
  const int right = std::max(260, 60 + int(longest) * 6 * kScale);
  const int left = 110, top = 50, bottom = 70;
  const int px0 = left, px1 = spec.width - right, py0 = top, py1 = spec.height - bottom;
  double xlo = 1e300, xhi = -1e300, ylo = 1e300, yhi = -1e300;
  for (const Series& s : series)
    for (size_t i = 0; i < s.x.size(); ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
      if (spec.log_x && !(s.x[i] > 0)) continue;
      if (spec.log_y && !(s.y[i] > 0)) continue;
      xlo = std::min(xlo, s.x[i]);
      xhi = std::max(xhi, s.x[i]);
      ylo = std::min(ylo, s.y[i]);
      yhi = std::max(yhi, s.y[i]);
    }
  // Nothing to show: a unit range (a decade on a log axis).
  if (!(xhi >= xlo)) xlo = spec.log_x ? 1 : 0, xhi = spec.log_x ? 10 : 1;
  if (!(yhi >= ylo)) ylo = spec.log_y ? 1 : 0, yhi = spec.log_y ? 10 : 1;
  auto pad = [](double& lo, double& hi, bool log) {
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
  };
  pad(xlo, xhi, spec.log_x);
  pad(ylo, yhi, spec.log_y);
  auto mapx = [&](double v) {
    const double f = spec.log_x ? std::log(v / xlo) / std::log(xhi / xlo) : (v - xlo) / (xhi - xlo);
    return px0 + f * (px1 - px0);
  };
  auto mapy = [&](double v) {
    const double f = spec.log_y ? std::log(v / ylo) / std::log(yhi / ylo) : (v - ylo) / (yhi - ylo);
    return py1 - f * (py1 - py0);
  };
  const Rgb black{0, 0, 0}, grid{0.88f, 0.88f, 0.88f};
  for (double v : ticks(xlo, xhi, spec.log_x)) {
    const double x = mapx(v);
    cv.line(x, py0, x, py1, grid);
    const std::string t = tick(v);
    cv.text(int(x) - textWidth(t) / 2, py1 + 8, t, black);
  }
  for (double v : ticks(ylo, yhi, spec.log_y)) {
    const double y = mapy(v);
    cv.line(px0, y, px1, y, grid);
    const std::string t = tick(v);
    cv.text(px0 - 8 - textWidth(t), int(y) - 7, t, black);
  }
  cv.rect(px0, py0, px1, py1, black, false);
  cv.text((px0 + px1) / 2 - textWidth(spec.x_label) / 2, py1 + 36, spec.x_label, black);
  cv.textUp(14, (py0 + py1) / 2 + textWidth(spec.y_label) / 2, spec.y_label, black);
  cv.text(px0, 14, spec.title, black);
  int ly = py0;
  for (const Series& s : series) {
    std::vector<std::pair<double, double>> pts;
    for (size_t i = 0; i < s.x.size(); ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
      if ((spec.log_x && !(s.x[i] > 0)) || (spec.log_y && !(s.y[i] > 0))) continue;
      pts.push_back({mapx(s.x[i]), mapy(s.y[i])});
    }
    if (s.line)
      for (size_t i = 1; i < pts.size(); ++i)
        cv.line(pts[i - 1].first, pts[i - 1].second, pts[i].first, pts[i].second, s.colour, 2);
    if (s.markers)
      for (const auto& [x, y] : pts)
        cv.rect(int(x) - 4, int(y) - 4, int(x) + 4, int(y) + 4, s.colour, s.filled);
    cv.rect(px1 + 16, ly + 2, px1 + 28, ly + 12, s.colour, true);
    cv.text(px1 + 36, ly, s.label, black);
    ly += 22;
  }
  ly += 8;
  for (const std::string& n : spec.notes) {
    cv.text(px1 + 16, ly, n, black);
    ly += 20;
  }
  writePngRgb(path, cv.w, cv.h, cv.rgb);
}

void writeBarChart(const std::string& path, const PlotSpec& spec,
                   const std::vector<std::string>& labels, const std::vector<double>& values,
                   const std::vector<Rgb>& colours) {
  CAUSTICA_CHECK(labels.size() == values.size() && labels.size() == colours.size(),
                 "one value and colour per bar");
  Canvas cv(spec.width, spec.height);
  const Rgb black{0, 0, 0};
  cv.text(20, 14, spec.title, black);
  double vmax = 0;
  for (double v : values) vmax = std::max(vmax, v);
  const int x0 = 300, x1 = spec.width - 160, bar_h = 36;
  int y = 60;
  for (size_t i = 0; i < labels.size(); ++i) {
    cv.text(20, y + 10, labels[i], black);
    const int len = vmax > 0 ? int((x1 - x0) * values[i] / vmax) : 0;
    cv.rect(x0, y, x0 + std::max(len, 1), y + bar_h, colours[i], true);
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.3g", values[i]);
    cv.text(x0 + len + 10, y + 10, buf, black);
    y += bar_h + 20;
  }
  cv.text(x0, y + 4, spec.x_label, black);
  y += 30;
  for (const std::string& n : spec.notes) {
    cv.text(20, y, n, black);
    y += 20;
  }
  writePngRgb(path, cv.w, cv.h, cv.rgb);
}

}  // namespace caustica
