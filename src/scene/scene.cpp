#include "scene/scene.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <sstream>

#include "core/error.h"
#include "optics/optics.h"

namespace fs = std::filesystem;
using nlohmann::json;

namespace caustica {
namespace {

constexpr int kMaxCellsPerAxis = 4096;
constexpr int kMaxPatterns = 64;

std::string show(const json& v) {
  std::string s = v.dump();
  if (s.size() > 60) s = s.substr(0, 57) + "...";
  return s;
}

/// Reads the fields of one JSON object, naming each by its full path in every message, and
/// rejects any field it was not asked about (unknown fields are usually typos).
class FieldReader {
 public:
  FieldReader(const json& obj, std::string path, const std::string& file)
      : obj_(obj), path_(std::move(path)), file_(file) {
    if (!obj_.is_object()) fail(path_, obj_, "must be a JSON object");
  }

  [[noreturn]] void fail(const std::string& field, const json& value,
                         const std::string& allowed) const {
    throw InputError(file_ + ": " + field + ": " + show(value) + " is not allowed: " + allowed);
  }
  [[noreturn]] void missing(const std::string& key, const std::string& allowed) const {
    throw InputError(file_ + ": " + full(key) + " is missing: " + allowed);
  }

  std::string full(const std::string& key) const { return path_.empty() ? key : path_ + "." + key; }
  const std::string& file() const { return file_; }
  bool has(const std::string& key) const { return obj_.contains(key); }
  const json& raw(const std::string& key) {
    seen_.insert(key);
    return obj_.at(key);
  }

  double number(const std::string& key, double lo, double hi, bool lo_open, const char* allowed,
                std::optional<double> def) {
    if (!has(key)) {
      if (def) return *def;
      missing(key, allowed);
    }
    const json& v = raw(key);
    if (!v.is_number()) fail(full(key), v, allowed);
    double d = v.get<double>();
    if (!std::isfinite(d) || d > hi || d < lo || (lo_open && d == lo)) fail(full(key), v, allowed);
    return d;
  }

  int integer(const json& v, const std::string& field, int lo, int hi, const char* allowed) {
    if (!v.is_number_integer() &&
        !(v.is_number_float() && std::floor(v.get<double>()) == v.get<double>()))
      fail(field, v, allowed);
    double d = v.get<double>();
    if (!std::isfinite(d) || d < lo || d > hi) fail(field, v, allowed);
    return static_cast<int>(d);
  }

  int integer(const std::string& key, int lo, int hi, const char* allowed, std::optional<int> def) {
    if (!has(key)) {
      if (def) return *def;
      missing(key, allowed);
    }
    return integer(raw(key), full(key), lo, hi, allowed);
  }

  std::string string(const std::string& key, const char* allowed, std::optional<std::string> def) {
    if (!has(key)) {
      if (def) return *def;
      missing(key, allowed);
    }
    const json& v = raw(key);
    if (!v.is_string() || v.get<std::string>().empty()) fail(full(key), v, allowed);
    return v.get<std::string>();
  }

  /// A fixed-length array of finite numbers.
  std::vector<double> numbers(const std::string& key, size_t n, const char* allowed) {
    const json& v = raw(key);
    if (!v.is_array() || v.size() != n) fail(full(key), v, allowed);
    std::vector<double> out;
    for (size_t i = 0; i < n; ++i) {
      if (!v[i].is_number() || !std::isfinite(v[i].get<double>()))
        fail(full(key) + "[" + std::to_string(i) + "]", v[i], allowed);
      out.push_back(v[i].get<double>());
    }
    return out;
  }

  /// Throws on the first field that was never read.
  void rejectUnknown(const char* known) const {
    for (auto it = obj_.begin(); it != obj_.end(); ++it)
      if (!seen_.count(it.key()))
        throw InputError(file_ + ": " + full(it.key()) + ": unknown field (allowed here: " + known +
                         ")");
  }

 private:
  const json& obj_;
  std::string path_;
  const std::string& file_;
  std::set<std::string> seen_;
};

/// The scene file's reader as the solvers see it (scene/settings.h).
class JsonSettingsReader final : public SettingsReader {
 public:
  JsonSettingsReader(const json& obj, std::string path, const std::string& file)
      : r_(obj, path, file), file_(file) {}

  bool has(const std::string& key) const override { return r_.has(key); }
  double number(const std::string& key, double lo, double hi, bool lo_open, const char* allowed,
                double def) override {
    return r_.number(key, lo, hi, lo_open, allowed, def);
  }
  int integer(const std::string& key, int lo, int hi, const char* allowed, int def) override {
    return r_.integer(key, lo, hi, allowed, def);
  }
  std::string choice(const std::string& key, const std::vector<std::string>& choices,
                     const std::string& def) override {
    std::string allowed;
    for (size_t i = 0; i < choices.size(); ++i)
      allowed += (i == 0                    ? ""
                  : i + 1 == choices.size() ? " or "
                                            : ", ") +
                 ("\"" + choices[i] + "\"");
    const std::string v = r_.string(key, allowed.c_str(), def);
    if (std::find(choices.begin(), choices.end(), v) == choices.end())
      r_.fail(r_.full(key), v, allowed);
    return v;
  }
  bool boolean(const std::string& key, bool def) override {
    if (!r_.has(key)) return def;
    const json& v = r_.raw(key);
    if (!v.is_boolean()) r_.fail(r_.full(key), v, "true or false");
    return v.get<bool>();
  }
  uint64_t unsignedInteger(const std::string& key, uint64_t def) override {
    if (!r_.has(key)) return def;
    const json& v = r_.raw(key);
    if (!v.is_number_unsigned() && !(v.is_number_integer() && v.get<int64_t>() >= 0))
      r_.fail(r_.full(key), v, "a non-negative integer");
    return v.get<uint64_t>();
  }
  std::unique_ptr<SettingsReader> object(const std::string& key) override {
    const json& v = r_.raw(key);
    return std::make_unique<JsonSettingsReader>(v, r_.full(key), file_);
  }
  void rejectUnknown(const std::string& known) const override { r_.rejectUnknown(known.c_str()); }

  FieldReader& fields() { return r_; }

 private:
  FieldReader r_;
  const std::string& file_;
};

/// Writes settings into a JSON object.
class JsonSettingsWriter final : public SettingsWriter {
 public:
  explicit JsonSettingsWriter(json& j) : j_(j) {}
  void number(const std::string& key, double v) override { j_[key] = v; }
  void integer(const std::string& key, int64_t v) override { j_[key] = v; }
  void string(const std::string& key, const std::string& v) override { j_[key] = v; }
  void boolean(const std::string& key, bool v) override { j_[key] = v; }
  SettingsWriter& object(const std::string& key) override {
    j_[key] = json::object();
    child_ = std::make_unique<JsonSettingsWriter>(j_[key]);
    return *child_;
  }

 private:
  json& j_;
  std::unique_ptr<JsonSettingsWriter> child_;
};

json settingsJson(const SolverSpec& s) {
  json j = json::object();
  JsonSettingsWriter w(j);
  if (s.settings) s.settings->write(w);
  return j;
}

/// object.outline: its type and, for a polygon, its points (at least three, finite, in mm,
/// no two consecutive the same; the design checks with CGAL that the polygon is simple).
void parseOutline(FieldReader& r, Outline& o, const std::string& base_dir) {
  const char* types = "\"rectangle\", \"circle\", \"polygon\" or \"mask\"";
  const std::string type = r.string("type", types, std::nullopt);
  if (type == "mask") {
    // The image is read, and its contour traced, when the scene is designed or traced
    // (image/outline_mask.h).
    o.kind = Outline::Kind::Mask;
    fs::path ip(
        r.string("image", "a path to an image file, relative to the scene file", std::nullopt));
    if (ip.is_relative()) ip = fs::path(base_dir) / ip;
    o.image = ip.lexically_normal().string();
    r.rejectUnknown("type, image");
    return;
  }
  if (type == "rectangle" || type == "circle") {
    o.kind = type == "circle" ? Outline::Kind::Circle : Outline::Kind::Rectangle;
    r.rejectUnknown("type");
    return;
  }
  if (type != "polygon") r.fail(r.full("type"), type, types);
  o.kind = Outline::Kind::Polygon;
  const char* allowed = "a list of at least 3 points [x, y] in mm, each in [-100000, 100000]";
  if (!r.has("points")) r.missing("points", allowed);
  const json& pts = r.raw("points");
  if (!pts.is_array() || pts.size() < 3 || pts.size() > 100000)
    r.fail(r.full("points"), pts, allowed);
  for (size_t i = 0; i < pts.size(); ++i) {
    const std::string field = r.full("points") + "[" + std::to_string(i) + "]";
    const json& p = pts[i];
    if (!p.is_array() || p.size() != 2 || !p[0].is_number() || !p[1].is_number())
      r.fail(field, p, "[x, y] in mm");
    const double x = p[0].get<double>(), y = p[1].get<double>();
    if (!std::isfinite(x) || !std::isfinite(y) || std::abs(x) > 1e5 || std::abs(y) > 1e5)
      r.fail(field, p, "[x, y] in mm, each in [-100000, 100000]");
    if (!o.points.empty() && o.points.back().x == x && o.points.back().y == y)
      r.fail(field, p, "a point other than the one before it");
    o.points.push_back({x, y});
  }
  if (o.points.front().x == o.points.back().x && o.points.front().y == o.points.back().y)
    o.points.pop_back();  // a closing point repeating the first
  if (o.points.size() < 3) r.fail(r.full("points"), pts, allowed);
  if (!(std::abs(Outline::signedArea(o.points)) > 0))
    r.fail(r.full("points"), pts, "a polygon that encloses an area");
  r.rejectUnknown("type, points");
}

void parseObject(FieldReader& r, ObjectSpec& o, const std::string& base_dir) {
  o.width = r.number("width", 0, 1e5, true, "a number of mm in (0, 100000]", std::nullopt);
  o.height = r.number("height", 0, 1e5, true, "a number of mm in (0, 100000]", std::nullopt);
  if (!r.has("cells")) r.missing("cells", "[nx, ny], integers in [1, 4096]");
  const json& cells = r.raw("cells");
  const char* cells_allowed = "[nx, ny], integers in [1, 4096]";
  if (!cells.is_array() || cells.size() != 2) r.fail(r.full("cells"), cells, cells_allowed);
  o.nx = r.integer(cells[0], r.full("cells") + "[0]", 1, kMaxCellsPerAxis, cells_allowed);
  o.ny = r.integer(cells[1], r.full("cells") + "[1]", 1, kMaxCellsPerAxis, cells_allowed);
  o.thickness = r.number("thickness", 0, 1e5, true, "a number of mm in (0, 100000]", std::nullopt);
  o.ior = r.number("ior", 1, 4, true, "a refractive index in (1, 4]", 1.49);
  o.max_tilt_deg = r.number("max_tilt_deg", 0, 89, true, "degrees in (0, 89]", 30.0);
  o.min_thickness = r.number("min_thickness", 0, 1e5, true, "a number of mm in (0, 100000]", 1.0);
  if (o.min_thickness >= o.thickness)
    r.fail(r.full("min_thickness"), o.min_thickness,
           "must be less than object.thickness (" + std::to_string(o.thickness) + " mm)");
  o.density = r.number("density", 0, 30, true, "g/cm^3 in (0, 30] (PMMA 1.18, glass 2.5)", 1.18);
  const char* heights = "\"equal\", \"integrated\" or \"sparse\"";
  o.heights = r.string("heights", heights, o.heights);
  if (o.heights != "equal" && o.heights != "integrated" && o.heights != "sparse")
    r.fail(r.full("heights"), o.heights, heights);
  if (r.has("outline")) {
    FieldReader orr(r.raw("outline"), r.full("outline"), r.file());
    parseOutline(orr, o.outline, base_dir);
  }
  const std::string mode = r.string("mode", "\"refract\" or \"mirror\"", std::string("refract"));
  if (mode != "refract" && mode != "mirror")
    r.fail(r.full("mode"), mode, "\"refract\" or \"mirror\"");
  o.surface = mode == "mirror" ? Surface::Mirror : Surface::Refract;
  const char* sides_allowed = "\"auto\", \"clear\" or \"black\"";
  o.sides = r.string("sides", sides_allowed, o.sides);
  if (o.sides != "auto" && o.sides != "clear" && o.sides != "black")
    r.fail(r.full("sides"), o.sides, sides_allowed);
  r.rejectUnknown(
      "width, height, cells, thickness, ior, max_tilt_deg, min_thickness, density, heights, mode, "
      "outline, sides");
}

bool isSafeName(const std::string& s);

/// A directional light; a mirror is lit from the front (travelling towards -z, the default
/// straight down), a refracting slab through its back (towards +z).
void parseDirectional(FieldReader& r, Light& l, Surface surface) {
  const bool mirror = surface == Surface::Mirror;
  if (mirror) l.direction = {0, 0, -1};
  if (r.has("direction")) {
    const char* allowed =
        mirror ? "[x, y, z] with z < 0: a mirror (object.mode \"mirror\") is lit from the front, "
                 "the light travelling towards -z"
               : "[x, y, z] with z > 0 (the light travels towards +z), not all zero";
    auto d = r.numbers("direction", 3, allowed);
    Vec3 v{d[0], d[1], d[2]};
    double len = length(v);
    const double z = mirror ? -v.z : v.z;
    if (!(len > 0) || !(z / len > 0.05)) r.fail(r.full("direction"), r.raw("direction"), allowed);
    l.direction = v / len;
  }
  l.angular_diameter_deg = r.number("angular_diameter_deg", 0, 20, false,
                                    "degrees in [0, 20] (the sun: 0.53; 0: a parallel beam)", 0.0);
}

/// A point light behind the back face, checked against the object it must light: every point
/// of the back face sees it less than 87 degrees off the axis.
void parsePoint(FieldReader& r, Light& l, const ObjectSpec& o) {
  const char* allowed = "[x, y, z] in mm with z < 0 (behind the flat back face at z = 0)";
  if (!r.has("position")) r.missing("position", allowed);
  auto p = r.numbers("position", 3, allowed);
  if (!(p[2] < 0) || std::abs(p[0]) > 1e6 || std::abs(p[1]) > 1e6 || p[2] < -1e7)
    r.fail(r.full("position"), r.raw("position"), allowed);
  l.position = {p[0], p[1], p[2]};
  for (double sx : {-0.5, 0.5})
    for (double sy : {-0.5, 0.5})
      if (!(l.incidentAt(sx * o.width, sy * o.height).z > 0.05))
        r.fail(r.full("position"), r.raw("position"),
               "a light that reaches every point of the back face less than 87 degrees off the "
               "z axis (this one is too close to the back face or too far to the side)");
  const std::string allowed_d =
      "a diameter in mm in [0, " + std::to_string(-p[2]) + "] (at most the light's distance)";
  l.diameter = r.number("diameter", 0, -p[2], false, allowed_d.c_str(), 0.0);
}

void parseLight(FieldReader& r, Light& l, const ObjectSpec& o, bool named) {
  if (named) {
    l.name = r.string("name", "letters, digits, '_' or '-', at most 64", std::nullopt);
    if (!isSafeName(l.name))
      r.fail(r.full("name"), l.name, "letters, digits, '_' or '-', at most 64");
  }
  const std::string type =
      r.string("type", "\"directional\" or \"point\"", std::string("directional"));
  if (type == "directional") {
    l.kind = Light::Kind::Directional;
    parseDirectional(r, l, o.surface);
    r.rejectUnknown(named ? "name, type, direction, angular_diameter_deg"
                          : "type, direction, angular_diameter_deg");
  } else if (type == "point") {
    if (o.surface == Surface::Mirror)
      r.fail(
          r.full("type"), type,
          "\"directional\": a mirror (object.mode \"mirror\") is designed for directional light");
    l.kind = Light::Kind::Point;
    parsePoint(r, l, o);
    r.rejectUnknown(named ? "name, type, position, diameter" : "type, position, diameter");
  } else {
    r.fail(r.full("type"), type, "\"directional\" or \"point\"");
  }
}

/// The scene's lights: "light" (one, the default a parallel beam along +z) or "lights" (a
/// list of named lights, 1 to 16).
void parseLights(FieldReader& top, Scene& scene, const std::string& source) {
  if (top.has("light") && top.has("lights"))
    top.fail("lights", top.raw("lights"), "either \"light\" (one light) or \"lights\", not both");
  scene.lights.assign(1, Light{});
  if (scene.object.surface == Surface::Mirror) scene.lights[0].direction = {0, 0, -1};
  if (top.has("light")) {
    FieldReader r(top.raw("light"), "light", source);
    parseLight(r, scene.lights[0], scene.object, false);
  }
  if (!top.has("lights")) return;
  const json& ls = top.raw("lights");
  if (!ls.is_array() || ls.empty() || ls.size() > 16)
    top.fail("lights", ls, "a list of 1 to 16 lights, each with a name");
  scene.lights.clear();
  for (size_t i = 0; i < ls.size(); ++i) {
    FieldReader r(ls[i], "lights[" + std::to_string(i) + "]", source);
    Light l;
    parseLight(r, l, scene.object, true);
    for (const Light& other : scene.lights)
      if (other.name == l.name) r.fail(r.full("name"), l.name, "a name not used by another light");
    scene.lights.push_back(l);
  }
}

/// Pattern k's "light": required when there are several, one of the lights' names.
void parsePatternLight(FieldReader& r, PatternSpec& p, const Scene& scene, bool listed) {
  std::string names;
  for (const Light& l : scene.lights) names += (names.empty() ? "\"" : ", \"") + l.name + "\"";
  const std::string allowed = listed ? "the name of one of the scene's lights: " + names
                                     : std::string(
                                           "nothing (the scene has one light, \"light\"; "
                                           "name lights in \"lights\")");
  if (!r.has("light")) {
    if (scene.lights.size() > 1) r.missing("light", allowed);
    p.light = 0;
    return;
  }
  const json& v = r.raw("light");
  if (!listed || !v.is_string()) r.fail(r.full("light"), v, allowed);
  for (size_t i = 0; i < scene.lights.size(); ++i)
    if (scene.lights[i].name == v.get<std::string>()) {
      p.light = int(i);
      return;
    }
  r.fail(r.full("light"), v, allowed);
}

bool isSafeName(const std::string& s) {
  if (s.empty() || s.size() > 64) return false;
  for (char c : s)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-')) return false;
  return true;
}

void parsePattern(FieldReader& r, PatternSpec& p, const std::string& base_dir) {
  p.name = r.string("name", "letters, digits, '_' or '-', at most 64", std::nullopt);
  if (!isSafeName(p.name))
    r.fail(r.full("name"), p.name, "letters, digits, '_' or '-', at most 64 (it names files)");
  p.image = r.string("image", "a path to an image file, relative to the scene file", std::nullopt);
  fs::path ip(p.image);
  if (ip.is_relative()) ip = fs::path(base_dir) / ip;
  p.image = ip.lexically_normal().string();
  p.distance = r.number("distance", 0, 1e6, true, "a number of mm in (0, 1000000]", std::nullopt);
  if (!r.has("size")) r.missing("size", "[w, h] in mm, each in (0, 100000]");
  auto sz = r.numbers("size", 2, "[w, h] in mm, each in (0, 100000]");
  if (!(sz[0] > 0 && sz[1] > 0 && sz[0] <= 1e5 && sz[1] <= 1e5))
    r.fail(r.full("size"), r.raw("size"), "[w, h] in mm, each in (0, 100000]");
  p.size_w = sz[0];
  p.size_h = sz[1];
  if (r.has("center")) {
    auto c = r.numbers("center", 2, "[x, y] in mm, each in [-1000000, 1000000]");
    if (std::abs(c[0]) > 1e6 || std::abs(c[1]) > 1e6)
      r.fail(r.full("center"), r.raw("center"), "[x, y] in mm, each in [-1000000, 1000000]");
    p.center_x = c[0];
    p.center_y = c[1];
  }
  p.weight = r.number("weight", 0, 1000, true, "a number in (0, 1000]", 1.0);
  if (r.has("resolution")) {
    const char* allowed = "[w, h], integers in [1, 4096]";
    const json& v = r.raw("resolution");
    if (!v.is_array() || v.size() != 2) r.fail(r.full("resolution"), v, allowed);
    p.res_x = r.integer(v[0], r.full("resolution") + "[0]", 1, 4096, allowed);
    p.res_y = r.integer(v[1], r.full("resolution") + "[1]", 1, 4096, allowed);
  }
}

void parseTrace(FieldReader& r, TraceSpec& t) {
  t.rays_per_cell =
      r.integer("rays_per_cell", 1, 65536, "an integer in [1, 65536]", t.rays_per_cell);
  t.max_depth = r.integer("max_depth", 1, 1000, "an integer in [1, 1000]", t.max_depth);
  if (r.has("seed")) {
    const json& v = r.raw("seed");
    if (!v.is_number_unsigned() && !(v.is_number_integer() && v.get<int64_t>() >= 0))
      r.fail(r.full("seed"), v, "a non-negative integer");
    t.seed = v.get<uint64_t>();
  }
  t.min_flux = r.number("min_flux", 0, 0.1, false, "a fraction in [0, 0.1]", t.min_flux);
  t.roulette =
      r.number("roulette", 0, 0.5, false, "a fraction in [0, 0.5] (0: no roulette)", t.roulette);
  t.noise_ratio =
      r.number("noise_ratio", 0, 1, false, "a fraction in [0, 1] (0: no raising)", t.noise_ratio);
  t.max_rays_per_cell = r.integer("max_rays_per_cell", 1, 65536, "an integer in [1, 65536]",
                                  std::max(t.max_rays_per_cell, t.rays_per_cell));
  if (t.max_rays_per_cell < t.rays_per_cell)
    r.fail(r.full("max_rays_per_cell"), t.max_rays_per_cell,
           "at least trace.rays_per_cell (" + std::to_string(t.rays_per_cell) + ")");
  r.rejectUnknown(
      "rays_per_cell, max_depth, seed, min_flux, roulette, noise_ratio, max_rays_per_cell");
}

void parseSolver(JsonSettingsReader& r, SolverSpec& s, const SolverCatalog& solvers) {
  FieldReader& f = r.fields();
  s.name_given = f.has("name");
  const std::vector<std::string> names = solvers.names();
  s.name = r.choice("name", names, names.front());
  s.seed = r.unsignedInteger("seed", s.seed);
  s.settings = solvers.parse(s.name, r);
  r.rejectUnknown("name, seed, " + solvers.fields(s.name) + " (the settings of solver \"" + s.name +
                  "\")");
}

void parseMesh(FieldReader& r, MeshSpec& m) {
  if (r.has("smooth")) {
    const json& v = r.raw("smooth");
    if (!v.is_boolean()) r.fail(r.full("smooth"), v, "true or false");
    m.smooth = v.get<bool>();
  }
  m.smooth_tolerance =
      r.number("smooth_tolerance", 0, 10, false, "a fraction in [0, 10]", m.smooth_tolerance);
  r.rejectUnknown("smooth, smooth_tolerance");
}

bool boolean(FieldReader& r, const std::string& key, bool def) {
  if (!r.has(key)) return def;
  const json& v = r.raw(key);
  if (!v.is_boolean()) r.fail(r.full(key), v, "true or false");
  return v.get<bool>();
}

uint64_t seedField(FieldReader& r, const std::string& key, uint64_t def) {
  if (!r.has(key)) return def;
  const json& v = r.raw(key);
  if (!v.is_number_unsigned() && !(v.is_number_integer() && v.get<int64_t>() >= 0))
    r.fail(r.full(key), v, "a non-negative integer");
  return v.get<uint64_t>();
}

void parsePlacement(FieldReader& r, PlacementSpec& p) {
  p.enabled = boolean(r, "enabled", true);
  p.iterations = r.integer("iterations", 1, 1000000, "an integer in [1, 1000000]", p.iterations);
  p.max_shift =
      r.number("max_shift", 0, 1, false, "a fraction of the pattern's size in [0, 1]", p.max_shift);
  p.max_distance_change =
      r.number("max_distance_change", 0, 0.9, false,
               "a fraction of the pattern's distance in [0, 0.9]", p.max_distance_change);
  if (r.has("scale")) {
    const char* allowed = "[min, max] with 0.1 <= min <= 1 <= max <= 10";
    auto sc = r.numbers("scale", 2, allowed);
    if (!(sc[0] >= 0.1 && sc[0] <= 1 && sc[1] >= 1 && sc[1] <= 10))
      r.fail(r.full("scale"), r.raw("scale"), allowed);
    p.min_scale = sc[0];
    p.max_scale = sc[1];
  }
  p.t_start = r.number("t_start", 0, 10, true, "a temperature in (0, 10]", p.t_start);
  p.t_end = r.number("t_end", 0, p.t_start, true, "a temperature in (0, t_start]", p.t_end);
  p.resolution = r.integer("resolution", 4, 4096, "an integer in [4, 4096]", p.resolution);
  p.seed = seedField(r, "seed", p.seed);
  r.rejectUnknown(
      "enabled, iterations, max_shift, max_distance_change, scale, t_start, t_end, resolution, "
      "seed");
}

void parseShape(FieldReader& r, ShapeSpec& s) {
  s.enabled = boolean(r, "enabled", true);
  s.max_miss_fraction =
      r.number("max_miss_fraction", 0, 1, false, "a fraction in [0, 1]", s.max_miss_fraction);
  s.iterations = r.integer("iterations", 1, 1000, "an integer in [1, 1000]", s.iterations);
  r.rejectUnknown("enabled, max_miss_fraction, iterations");
}

void parseOptimize(FieldReader& r, OptimizeSpec& o, const std::string& source) {
  if (r.has("placement")) {
    FieldReader pr(r.raw("placement"), r.full("placement"), source);
    parsePlacement(pr, o.placement);
  }
  if (r.has("shape")) {
    FieldReader sr(r.raw("shape"), r.full("shape"), source);
    parseShape(sr, o.shape);
  }
  r.rejectUnknown("placement, shape");
}

}  // namespace

bool blackSides(const Scene& scene) {
  const ObjectSpec& o = scene.object;
  if (o.surface == Surface::Mirror || o.sides == "clear") return false;
  if (o.sides == "black") return true;
  // "auto": the design light's central ray, refracted by the flat back, at the back's corners;
  // black where it runs outwards across the glass by more than a thousandth of a cell.
  const Light& l = scene.designLight();
  const double tol = 1e-3 * std::min(o.cellWidth(), o.cellHeight());
  for (double u : {-0.5, 0.5})
    for (double v : {-0.5, 0.5}) {
      const Vec3 d = directionInGlass(l.incidentAt(u * o.width, v * o.height), o.ior);
      if (u * o.thickness * d.x / d.z > tol || v * o.thickness * d.y / d.z > tol) return true;
    }
  return false;
}

Scene parseScene(const std::string& text, const std::string& source, const std::string& base_dir,
                 const SolverCatalog& solvers) {
  json root;
  try {
    root = json::parse(text);
  } catch (const json::exception& e) {
    throw InputError(source + ": not valid JSON: " + e.what());
  }
  Scene scene;
  scene.path = source;
  FieldReader top(root, "", source);
  if (!top.has("object")) top.missing("object", "the object's size, cells and material");
  {
    FieldReader r(top.raw("object"), "object", source);
    parseObject(r, scene.object, base_dir);
  }
  parseLights(top, scene, source);
  const bool listed = top.has("lights");
  if (!top.has("patterns")) top.missing("patterns", "a list of 1 to 64 patterns");
  const json& pats = top.raw("patterns");
  if (!pats.is_array() || pats.empty() || pats.size() > kMaxPatterns)
    top.fail("patterns", pats, "a list of 1 to 64 patterns");
  std::set<std::string> names;
  for (size_t i = 0; i < pats.size(); ++i) {
    FieldReader r(pats[i], "patterns[" + std::to_string(i) + "]", source);
    PatternSpec p;
    parsePattern(r, p, base_dir);
    parsePatternLight(r, p, scene, listed);
    r.rejectUnknown("name, image, distance, size, center, weight, resolution, light");
    if (!names.insert(p.name).second)
      r.fail(r.full("name"), p.name, "a name not used by another pattern");
    scene.patterns.push_back(p);
  }
  if (top.has("trace")) {
    FieldReader r(top.raw("trace"), "trace", source);
    parseTrace(r, scene.trace);
  }
  {
    const json no_solver = json::object();
    JsonSettingsReader r(top.has("solver") ? top.raw("solver") : no_solver, "solver", source);
    parseSolver(r, scene.solver, solvers);
  }
  if (top.has("mesh")) {
    FieldReader r(top.raw("mesh"), "mesh", source);
    parseMesh(r, scene.mesh);
  }
  if (top.has("optimize")) {
    FieldReader r(top.raw("optimize"), "optimize", source);
    parseOptimize(r, scene.optimize, source);
  }
  top.rejectUnknown("object, light, lights, patterns, trace, solver, mesh, optimize");
  return scene;
}

Scene loadScene(const std::string& path, const SolverCatalog& solvers) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw InputError(path + ": scene file does not exist");
  if (fs::is_directory(path, ec)) throw InputError(path + ": is a folder, not a scene file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError(path + ": cannot read the scene file");
  std::ostringstream ss;
  ss << in.rdbuf();
  if (ss.str().size() > (64u << 20)) throw InputError(path + ": scene file is larger than 64 MiB");
  fs::path base = fs::absolute(fs::path(path)).parent_path();
  return parseScene(ss.str(), path, base.string(), solvers);
}

namespace {

json lightJson(const Light& l) {
  json j;
  if (!l.name.empty()) j["name"] = l.name;
  j["type"] = l.typeName();
  if (l.kind == Light::Kind::Directional) {
    j["direction"] = {l.direction.x, l.direction.y, l.direction.z};
    if (l.angular_diameter_deg > 0) j["angular_diameter_deg"] = l.angular_diameter_deg;
  } else {
    j["position"] = {l.position.x, l.position.y, l.position.z};
    if (l.diameter > 0) j["diameter"] = l.diameter;
  }
  return j;
}

}  // namespace

std::string sceneToJson(const Scene& s, const std::string& base_dir) {
  json j;
  const ObjectSpec& o = s.object;
  j["object"] = {{"width", o.width},
                 {"height", o.height},
                 {"cells", {o.nx, o.ny}},
                 {"thickness", o.thickness},
                 {"ior", o.ior},
                 {"max_tilt_deg", o.max_tilt_deg},
                 {"min_thickness", o.min_thickness},
                 {"density", o.density},
                 {"heights", o.heights},
                 {"mode", surfaceName(o.surface)},
                 {"sides", o.sides}};
  if (o.outline.kind != Outline::Kind::Rectangle) {
    j["object"]["outline"] = {{"type", o.outline.typeName()}};
    if (o.outline.kind == Outline::Kind::Mask) {
      std::error_code ec;
      const fs::path rel = fs::relative(o.outline.image, base_dir, ec);
      j["object"]["outline"]["image"] = !ec && !rel.empty() ? rel.string() : o.outline.image;
    }
    if (o.outline.kind == Outline::Kind::Polygon) {
      json pts = json::array();
      for (const Vec2& p : o.outline.points) pts.push_back({p.x, p.y});
      j["object"]["outline"]["points"] = pts;
    }
  }
  const bool listed = s.lights.size() > 1 || !s.lights[0].name.empty();
  if (listed) {
    j["lights"] = json::array();
    for (const Light& l : s.lights) j["lights"].push_back(lightJson(l));
  } else {
    j["light"] = lightJson(s.lights[0]);
  }
  j["patterns"] = json::array();
  for (const PatternSpec& p : s.patterns) {
    std::string img = p.image;
    std::error_code ec;
    fs::path rel = fs::relative(p.image, base_dir, ec);
    if (!ec && !rel.empty()) img = rel.string();
    json pj = {{"name", p.name},
               {"image", img},
               {"distance", p.distance},
               {"size", {p.size_w, p.size_h}},
               {"center", {p.center_x, p.center_y}},
               {"weight", p.weight}};
    if (p.res_x > 0) pj["resolution"] = {p.res_x, p.res_y};
    if (listed) pj["light"] = s.lights[size_t(p.light)].name;
    j["patterns"].push_back(pj);
  }
  j["trace"] = {{"rays_per_cell", s.trace.rays_per_cell},
                {"max_depth", s.trace.max_depth},
                {"seed", s.trace.seed},
                {"min_flux", s.trace.min_flux},
                {"roulette", s.trace.roulette},
                {"noise_ratio", s.trace.noise_ratio},
                {"max_rays_per_cell", s.trace.max_rays_per_cell}};
  j["solver"] = settingsJson(s.solver);
  j["solver"]["name"] = s.solver.name;
  j["solver"]["seed"] = s.solver.seed;
  j["mesh"] = {{"smooth", s.mesh.smooth}, {"smooth_tolerance", s.mesh.smooth_tolerance}};
  const PlacementSpec& pl = s.optimize.placement;
  const ShapeSpec& sh = s.optimize.shape;
  j["optimize"] = {{"placement",
                    {{"enabled", pl.enabled},
                     {"iterations", pl.iterations},
                     {"max_shift", pl.max_shift},
                     {"max_distance_change", pl.max_distance_change},
                     {"scale", {pl.min_scale, pl.max_scale}},
                     {"t_start", pl.t_start},
                     {"t_end", pl.t_end},
                     {"resolution", pl.resolution},
                     {"seed", pl.seed}}},
                   {"shape",
                    {{"enabled", sh.enabled},
                     {"max_miss_fraction", sh.max_miss_fraction},
                     {"iterations", sh.iterations}}}};
  return j.dump(2) + "\n";
}

void setSolver(Scene& scene, const SolverCatalog& solvers, const std::string& name) {
  const json none = json::object();
  JsonSettingsReader r(none, "solver", scene.path);
  scene.solver.name = name;
  scene.solver.settings = solvers.parse(name, r);
}

void overrideSolverSetting(Scene& scene, const SolverCatalog& solvers, const std::string& field,
                           const std::string& value, const std::string& option) {
  json j = settingsJson(scene.solver);
  j[field] = value;
  JsonSettingsReader r(j, "solver", option);
  scene.solver.settings = solvers.parse(scene.solver.name, r);
  r.rejectUnknown(solvers.fields(scene.solver.name) + " (the settings of solver \"" +
                  scene.solver.name + "\")");
}

}  // namespace caustica
