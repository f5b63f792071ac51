#include "report/setup_sheet.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "report/document.h"

namespace caustica {
namespace {

struct View {
  double z0, z1, y0, y1, scale;  // world window (mm) and pixels per mm
  double left = 20, top = 70;    // pixel margins (text goes above and below)
  double px(double z) const { return left + (z - z0) * scale; }
  double py(double y) const { return top + (y1 - y) * scale; }
};

std::string num(double v) {
  std::ostringstream os;
  os.precision(4);
  os << v;
  return os.str();
}

void line(std::ostringstream& o, double x0, double y0, double x1, double y1, const char* colour,
          double w, bool arrow = false) {
  o << "<line x1='" << x0 << "' y1='" << y0 << "' x2='" << x1 << "' y2='" << y1 << "' stroke='"
    << colour << "' stroke-width='" << w << "'" << (arrow ? " marker-end='url(#arrow)'" : "")
    << "/>\n";
}

void text(std::ostringstream& o, double x, double y, const std::string& s, const char* anchor,
          int size = 12, const char* colour = "#222") {
  o << "<text x='" << x << "' y='" << y << "' font-size='" << size << "' text-anchor='" << anchor
    << "' fill='" << colour << "' font-family='sans-serif'>" << escapeXml(s) << "</text>\n";
}

/// Arrows of the light arriving at the object: parallel for a directional light, from the
/// source for a point light.
void drawLight(std::ostringstream& o, const View& v, const Light& l, const ObjectSpec& obj,
               bool mirror) {
  const double face = mirror ? obj.thickness : 0.0;  // the face the light arrives at
  for (int k = 0; k < 5; ++k) {
    const double y = -0.4 * obj.height + 0.2 * obj.height * k;
    Vec3 start;
    if (l.kind == Light::Kind::Point) {
      start = l.position;
    } else {
      const Vec3 d = normalize(l.direction);  // travelling direction
      const double run = mirror ? (v.z1 - face) : (face - v.z0);
      const double s = run / std::max(std::abs(d.z), 1e-6);
      start = {0, y - d.y * s, face - d.z * s};
    }
    line(o, v.px(start.z), v.py(start.y), v.px(face), v.py(y), "#e0a000", 1.5, true);
  }
  if (l.kind == Light::Kind::Point) {
    o << "<circle cx='" << v.px(l.position.z) << "' cy='" << v.py(l.position.y)
      << "' r='6' fill='#ffcc33' stroke='#a07000'/>\n";
    text(o, v.px(l.position.z), v.py(l.position.y) - 12,
         (l.name.empty() ? "lamp" : l.name) + ", " + num(-l.position.z) + " mm behind",
         "start");  // from the lamp rightwards: the lamp is at the sheet's left edge
  }
}

}  // namespace

std::string setupSheetSvg(const Scene& scene, int width) {
  const ObjectSpec& obj = scene.object;
  const bool mirror = obj.surface == Surface::Mirror;
  View v;
  v.z0 = -std::max(0.5 * obj.height, 20.0);
  v.z1 = obj.thickness;
  v.y0 = -0.5 * obj.height;
  v.y1 = 0.5 * obj.height;
  for (size_t k = 0; k < scene.patterns.size(); ++k) {
    const PatternSpec& p = scene.patterns[k];
    v.z1 = std::max(v.z1, scene.receiverZ(k));
    v.y0 = std::min(v.y0, p.center_y - 0.5 * p.size_h);
    v.y1 = std::max(v.y1, p.center_y + 0.5 * p.size_h);
  }
  for (const Light& l : scene.lights)
    if (l.kind == Light::Kind::Point) {
      v.z0 = std::min(v.z0, l.position.z - 10);
      v.y0 = std::min(v.y0, l.position.y);
      v.y1 = std::max(v.y1, l.position.y);
    }
  v.z1 += 0.08 * (v.z1 - v.z0);
  if (mirror) v.z1 += 0.15 * (v.z1 - v.z0);  // room for the light arriving from the right
  v.scale = (width - 2 * v.left) / (v.z1 - v.z0);
  const double height = v.top + (v.y1 - v.y0) * v.scale + 30.0 * double(scene.patterns.size()) + 60;
  std::ostringstream o;
  o << "<svg xmlns='http://www.w3.org/2000/svg' width='" << width << "' height='" << height
    << "' viewBox='0 0 " << width << ' ' << height << "'>\n"
    << "<defs><marker id='arrow' markerWidth='8' markerHeight='8' refX='7' refY='4' "
       "orient='auto'><path d='M0,0 L8,4 L0,8 z' fill='#e0a000'/></marker></defs>\n"
    << "<rect width='100%' height='100%' fill='white'/>\n";
  text(o, v.left, 20,
       "Set-up, side view to scale (1 mm = " + num(v.scale) + " px): light from the " +
           (mirror ? "right onto the mirror front" : "left through the back face") +
           ", screens facing the object",
       "start", 13);
  for (const Light& l : scene.lights) drawLight(o, v, l, obj, mirror);
  // The view looks along x: say what of the light it cannot show.
  double note_y = height - 12;
  for (const Light& l : scene.lights) {
    std::string s = (l.name.empty() ? std::string("light") : l.name) + ": ";
    if (l.kind == Light::Kind::Point) {
      s += "a lamp at (" + num(l.position.x) + ", " + num(l.position.y) + ", " + num(l.position.z) +
           ") mm";
    } else {
      const Vec3 d = normalize(l.direction);
      s += "travelling along (" + num(d.x) + ", " + num(d.y) + ", " + num(d.z) + "), " +
           num(std::acos(std::min(1.0, std::abs(d.z))) * 180 / M_PI) + "° off the z axis";
      if (std::abs(d.x) > 1e-6) s += "; its tilt along x does not show in this view";
    }
    text(o, v.left, note_y, s, "start", 11, "#7a5a00");
    note_y -= 15;
  }
  // The object: back face at z = 0, facets' reference plane at z = thickness.
  o << "<rect x='" << v.px(0) << "' y='" << v.py(0.5 * obj.height) << "' width='"
    << std::max(2.0, obj.thickness * v.scale) << "' height='" << obj.height * v.scale
    << "' fill='#9cc3e6' stroke='#2a5d8a'/>\n";
  line(o, v.px(obj.thickness), v.py(0.5 * obj.height), v.px(obj.thickness), v.py(-0.5 * obj.height),
       mirror ? "#555" : "#2a5d8a", 3);
  const double below = v.py(v.y0) + 18;
  text(o, v.px(0), 42,
       "object " + num(obj.width) + " x " + num(obj.height) + " x " + num(obj.thickness) + " mm",
       "start");
  text(o, v.px(0), 57,
       mirror ? "faceted front (right): the mirror, polish or coat it"
              : "flat back (left) faces the light; faceted front (right) faces the screens",
       "start", 11, "#2a5d8a");
  if (blackSides(scene))
    text(o, v.px(0), 72, "sides: black (paint them or frame the part)", "start", 11, "#2a5d8a");
  for (size_t k = 0; k < scene.patterns.size(); ++k) {
    const PatternSpec& p = scene.patterns[k];
    const double z = scene.receiverZ(k);
    line(o, v.px(z), v.py(p.center_y + 0.5 * p.size_h), v.px(z), v.py(p.center_y - 0.5 * p.size_h),
         "#333", 4);
    const double y = below + 30.0 * double(k);
    line(o, v.px(obj.thickness), y - 4, v.px(z), y - 4, "#888", 1);
    text(o, v.px(z), y - 8,
         p.name + ": " + num(p.distance) + " mm from the front, image " + num(p.size_w) + " x " +
             num(p.size_h) + " mm",
         "end", 11);
  }
  o << "</svg>\n";
  return o.str();
}

}  // namespace caustica
