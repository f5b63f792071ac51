#include "examples/examples.h"

#include <qrencode.h>

#include <cmath>
#include <nlohmann/json.hpp>

#include "core/atomic_file.h"
#include "core/error.h"
#include "image/bitmap_font.h"

namespace caustica {
namespace {

bool ring(double x, double y) {
  const double r = std::hypot(x, y);
  return r > 0.45 && r < 0.75;
}

/// Even-odd point-in-polygon test.
bool insidePolygon(const std::vector<std::pair<double, double>>& poly, double x, double y) {
  bool in = false;
  for (size_t i = 0, j = poly.size() - 1; i < poly.size(); j = i++) {
    const auto [xi, yi] = poly[i];
    const auto [xj, yj] = poly[j];
    if ((yi > y) != (yj > y) && x < (xj - xi) * (y - yi) / (yj - yi) + xi) in = !in;
  }
  return in;
}

/// A regular star with `points` tips, outer radius `ro`, inner `ri`, turned by `turn` radians
/// (one tip points up when turn = 0).
std::function<bool(double, double)> star(int points, double ro, double ri, double turn) {
  std::vector<std::pair<double, double>> poly;
  for (int k = 0; k < 2 * points; ++k) {
    const double a = M_PI / 2 + turn + k * M_PI / points;
    const double r = k % 2 ? ri : ro;
    poly.push_back({r * std::cos(a), r * std::sin(a)});
  }
  return [poly](double x, double y) { return insidePolygon(poly, x, y); };
}

/// A bar of half-length `hl` and half-width `hw` through the centre, turned by `turn` radians
/// from horizontal.
std::function<bool(double, double)> bar(double hl, double hw, double turn) {
  const double c = std::cos(turn), s = std::sin(turn);
  return [=](double x, double y) {
    const double u = c * x + s * y, v = -s * x + c * y;
    return std::abs(u) < hl && std::abs(v) < hw;
  };
}

/// A regular polygon with `sides` corners on radius `r`, one corner turned `turn` from +x.
std::function<bool(double, double)> polygon(int sides, double r, double turn) {
  std::vector<std::pair<double, double>> poly;
  for (int k = 0; k < sides; ++k) {
    const double a = turn + 2 * M_PI * k / sides;
    poly.push_back({r * std::cos(a), r * std::sin(a)});
  }
  return [poly](double x, double y) { return insidePolygon(poly, x, y); };
}

/// A square of half-side `h` with corners rounded to radius `rc`.
bool roundedSquare(double x, double y) {
  constexpr double h = 0.65, rc = 0.25;
  const double qx = std::max(std::abs(x) - (h - rc), 0.0),
               qy = std::max(std::abs(y) - (h - rc), 0.0);
  return std::abs(x) < h && std::abs(y) < h && std::hypot(qx, qy) < rc;
}

/// An image of `text` lines in the built-in 5x7 font, centred, `size` x `size` pixels.
Image textImage(const std::vector<std::string>& lines, int size) {
  size_t longest = 0;
  for (const std::string& l : lines) longest = std::max(longest, l.size());
  const int scale = std::max(1, int(size / (6.0 * longest + 2)));
  const int line_h = 9 * scale;
  Image img(size, size, 0.f);
  int y = (size - line_h * int(lines.size())) / 2 + scale;
  for (const std::string& l : lines) {
    const int x = (size - int(l.size()) * 6 * scale + scale) / 2;
    drawText(img, x, y, l, scale, 1.f);
    y += line_h;
  }
  return img;
}

/// A QR code of `text` (libqrencode, level M), light where the code's modules are dark,
/// with a two-module quiet zone, `px` pixels per module.
Image qrImage(const std::string& text, int px) {
  QRcode* code = QRcode_encodeString(text.c_str(), 0, QR_ECLEVEL_M, QR_MODE_8, 1);
  if (!code) throw InternalError("libqrencode could not encode '" + text + "'");
  const int n = code->width, quiet = 2, side = (n + 2 * quiet) * px;
  Image img(side, side, 0.f);
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x)
      if (code->data[y * n + x] & 1)
        for (int sy = 0; sy < px; ++sy)
          for (int sx = 0; sx < px; ++sx)
            img.at((x + quiet) * px + sx, (y + quiet) * px + sy) = 1.f;
  QRcode_free(code);
  return img;
}

struct PatternDef {
  std::string name;
  std::function<bool(double, double)> shape;  ///< drawn at image_px, unless `image` is given
  double distance;
  Image image = {};
};

const nlohmann::json kParallelLight = {{"type", "directional"}, {"direction", {0, 0, 1}}};

std::string writeScene(const std::string& dir, const nlohmann::json& object,
                       const std::vector<PatternDef>& pats, double size, int image_px,
                       const nlohmann::json& trace, const nlohmann::json& light = kParallelLight) {
  ensureDirectory(dir);
  nlohmann::json j;
  j["object"] = object;
  j["light"] = light;
  j["patterns"] = nlohmann::json::array();
  for (const PatternDef& p : pats) {
    writeGreyPng(dir + "/" + p.name + ".png",
                 p.image.width > 0 ? p.image : drawShape(image_px, p.shape));
    j["patterns"].push_back({{"name", p.name},
                             {"image", p.name + ".png"},
                             {"distance", p.distance},
                             {"size", {size, size}},
                             {"center", {0, 0}},
                             {"weight", 1}});
  }
  j["trace"] = trace;
  j["solver"] = {{"name", "lbfgs"}};
  const std::string path = dir + "/scene.json";
  writeFileAtomically(path, [&](std::ostream& out) { out << j.dump(2) << '\n'; });
  return path;
}

}  // namespace

Image drawShape(int size, const std::function<bool(double, double)>& inside) {
  Image img(size, size);
  constexpr int kSuper = 4;
  for (int y = 0; y < size; ++y)
    for (int x = 0; x < size; ++x) {
      int hits = 0;
      for (int sy = 0; sy < kSuper; ++sy)
        for (int sx = 0; sx < kSuper; ++sx) {
          const double u = -1 + 2 * (x + (sx + 0.5) / kSuper) / size;
          const double v = 1 - 2 * (y + (sy + 0.5) / kSuper) / size;  // row 0 at the top
          hits += inside(u, v);
        }
      img.at(x, y) = float(hits) / (kSuper * kSuper);
    }
  return img;
}

void writeGreyPng(const std::string& path, const Image& img) {
  std::vector<float> rgb(img.pixels.size() * 3);
  for (size_t i = 0; i < img.pixels.size(); ++i)
    rgb[3 * i] = rgb[3 * i + 1] = rgb[3 * i + 2] = linearToSrgb(img.pixels[i]);
  writePngRgb(path, img.width, img.height, rgb);
}

std::vector<std::string> exampleNames() {
  return {"default", "single", "four-bars", "rotating-star", "similar", "text",
          "qr",      "lamp",   "sun",       "mirror",        "disc"};
}

std::string writeExample(const std::string& name, const std::string& dir) {
  const nlohmann::json object = {{"width", 40},       {"height", 40}, {"cells", {64, 64}},
                                 {"thickness", 6},    {"ior", 1.49},  {"max_tilt_deg", 30},
                                 {"min_thickness", 2}};
  const nlohmann::json trace = {{"rays_per_cell", 16}, {"max_depth", 12}, {"seed", 1}};
  if (name == "default")
    return writeScene(dir, object, {{"ring", ring, 150.0}, {"star", star(5, 0.9, 0.4, 0.0), 300.0}},
                      40.0, 128, trace);
  if (name == "single")
    return writeScene(dir, object, {{"star", star(5, 0.9, 0.4, 0.0), 200.0}}, 40.0, 128, trace);
  // The seed's hard cases (slides 28-30), at 128 x 128 cells.
  nlohmann::json hard = object;
  hard["cells"] = {128, 128};
  if (name == "four-bars") {
    // Four bars at very different orientations: the hardest case in the paper.
    std::vector<PatternDef> pats;
    for (int k = 0; k < 4; ++k)
      pats.push_back(
          {"bar" + std::to_string(45 * k), bar(0.8, 0.16, k * M_PI / 4), 150.0 + 50.0 * k});
    return writeScene(dir, hard, pats, 40.0, 128, trace);
  }
  if (name == "rotating-star") {
    // Nine patterns of a star turning 4 degrees from one distance to the next.
    std::vector<PatternDef> pats;
    for (int k = 0; k < 9; ++k)
      pats.push_back(
          {"star" + std::to_string(k), star(5, 0.9, 0.4, k * 4.0 * M_PI / 180), 150.0 + 20.0 * k});
    return writeScene(dir, hard, pats, 40.0, 128, trace);
  }
  if (name == "similar") {
    // Four similar convex shapes.
    auto disc = [](double x, double y) { return std::hypot(x, y) < 0.7; };
    return writeScene(dir, hard,
                      {{"disc", disc, 150.0},
                       {"hexagon", polygon(6, 0.75, 0.0), 200.0},
                       {"octagon", polygon(8, 0.72, M_PI / 8), 250.0},
                       {"rounded", roundedSquare, 300.0}},
                      40.0, 128, trace);
  }
  if (name == "text")
    return writeScene(dir, object, {{"text", nullptr, 200.0, textImage({"CAUS", "TICA"}, 128)}},
                      40.0, 128, trace);
  if (name == "qr")
    // The seed's information encoding: two QR codes at two distances.
    return writeScene(dir, object,
                      {{"qr_caustica", nullptr, 150.0, qrImage("caustica", 4)},
                       {"qr_2026", nullptr, 300.0, qrImage("2026", 4)}},
                      40.0, 128, trace);
  if (name == "lamp") {
    // A torch or a bare LED 300 mm behind the object: the beams diverge, so the star is
    // thrown larger than the object (60 mm at 200 mm, where straight-through light covers 66).
    const std::string path =
        writeScene(dir, object, {{"star", star(5, 0.9, 0.4, 0.0), 200.0}}, 60.0, 128, trace,
                   {{"type", "point"}, {"position", {0, 0, -300}}});
    // Its 0.040 error needs more than 1024 rays a cell to converge (noise floor 0.0084 there).
    auto j = nlohmann::json::parse(readFileBytes(path));
    j["trace"]["max_rays_per_cell"] = 4096;
    writeFileAtomically(path, [&](std::ostream& out) { out << j.dump(2) << '\n'; });
    return path;
  }
  if (name == "sun") {
    // A sun-catcher: the sun's 0.53 degree disc blurs every detail by 1.4 mm at 150 mm, so
    // the cells are 1.67 mm (48 over 80 mm), about what the sun can show there.
    nlohmann::json window = object;
    window["width"] = window["height"] = 80;
    window["cells"] = {48, 48};
    return writeScene(
        dir, window, {{"star", star(5, 0.9, 0.4, 0.0), 150.0}}, 80.0, 128, trace,
        {{"type", "directional"}, {"direction", {0, 0, 1}}, {"angular_diameter_deg", 0.53}});
  }
  if (name == "disc") {
    // The default ring and star from a round object (the circle inscribed in 40 x 40 mm).
    nlohmann::json disc = object;
    disc["outline"] = {{"type", "circle"}};
    return writeScene(dir, disc, {{"ring", ring, 150.0}, {"star", star(5, 0.9, 0.4, 0.0), 300.0}},
                      40.0, 128, trace);
  }
  if (name == "mirror") {
    // A polished front lit from the side (17 degrees off the axis, from -x): the screen at
    // 250 mm stands where the reflection lands, clear of the incoming beam.
    nlohmann::json mirror = object;
    mirror["mode"] = "mirror";
    const double tan_in = 0.3, distance = 250;
    std::vector<PatternDef> pats = {{"star", star(5, 0.9, 0.4, 0.0), distance}};
    const std::string path = writeScene(dir, mirror, pats, 40.0, 128, trace,
                                        {{"type", "directional"}, {"direction", {tan_in, 0, -1}}});
    auto j = nlohmann::json::parse(readFileBytes(path));
    j["patterns"][0]["center"] = {tan_in * distance, 0};
    // A mirror's direct light is traced, not computed exactly: its 0.020 error needs 4096 rays
    // a cell to converge (noise floor 0.0037; 0.0078 at 1024).
    j["trace"]["max_rays_per_cell"] = 4096;
    writeFileAtomically(path, [&](std::ostream& out) { out << j.dump(2) << '\n'; });
    return path;
  }
  std::string names;
  for (const std::string& n : exampleNames()) names += (names.empty() ? "" : ", ") + n;
  throw InputError("example '" + name + "' is not allowed: one of " + names);
}

}  // namespace caustica
