#include "report/report.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

#include "core/atomic_file.h"
#include "geometry/validate.h"
#include "trace/tracer.h"

namespace caustica {
namespace {

struct TriangleClass {
  enum Kind { Front, Wall, Side, Bottom };
};

double triArea(const TriMesh& m, const std::array<uint32_t, 3>& t, Vec3* normal) {
  const Vec3 n = cross(m.vertices[t[1]] - m.vertices[t[0]], m.vertices[t[2]] - m.vertices[t[0]]);
  const double l = length(n);
  if (normal) *normal = l > 0 ? n / l : Vec3{0, 0, 0};
  return 0.5 * l;
}

/// Ball-end milling of a heightfield from above: the surface a ball of radius r leaves (grey
/// morphology: the tool centre rides at C = dilation of h by the ball, the cut is C's erosion).
std::vector<double> ballCut(const std::vector<double>& h, int n, double pitch, double r) {
  const int R = std::max(1, int(std::ceil(r / pitch)));
  std::vector<double> cap(size_t(2 * R + 1) * (2 * R + 1), -1.0);
  for (int dy = -R; dy <= R; ++dy)
    for (int dx = -R; dx <= R; ++dx) {
      const double d2 = (dx * dx + dy * dy) * pitch * pitch;
      if (d2 <= r * r) cap[size_t(dy + R) * (2 * R + 1) + dx + R] = std::sqrt(r * r - d2);
    }
  std::vector<double> centre(h.size(), -1e300), cut(h.size(), 1e300);
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x) {
      double c = -1e300;
      for (int dy = -R; dy <= R; ++dy)
        for (int dx = -R; dx <= R; ++dx) {
          const int xx = x + dx, yy = y + dy;
          const double k = cap[size_t(dy + R) * (2 * R + 1) + dx + R];
          if (k < 0 || xx < 0 || yy < 0 || xx >= n || yy >= n) continue;
          c = std::max(c, h[size_t(yy) * n + xx] + k);
        }
      centre[size_t(y) * n + x] = c;
    }
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x) {
      double s = 1e300;
      for (int dy = -R; dy <= R; ++dy)
        for (int dx = -R; dx <= R; ++dx) {
          const int xx = x + dx, yy = y + dy;
          const double k = cap[size_t(dy + R) * (2 * R + 1) + dx + R];
          if (k < 0 || xx < 0 || yy < 0 || xx >= n || yy >= n) continue;
          s = std::min(s, centre[size_t(yy) * n + xx] - k);
        }
      cut[size_t(y) * n + x] = s;
    }
  return cut;
}

std::string base64(const std::string& in) {
  static const char* k = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((in.size() + 2) / 3 * 4);
  for (size_t i = 0; i < in.size(); i += 3) {
    uint32_t v = uint32_t(uint8_t(in[i])) << 16;
    if (i + 1 < in.size()) v |= uint32_t(uint8_t(in[i + 1])) << 8;
    if (i + 2 < in.size()) v |= uint32_t(uint8_t(in[i + 2]));
    out += k[(v >> 18) & 63];
    out += k[(v >> 12) & 63];
    out += i + 1 < in.size() ? k[(v >> 6) & 63] : '=';
    out += i + 2 < in.size() ? k[v & 63] : '=';
  }
  return out;
}

std::string slurp(const std::string& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string fmt(double v, int prec = 4) {
  if (!std::isfinite(v)) return "n/a";
  std::ostringstream os;
  os.precision(prec);
  os << v;
  return os.str();
}

std::string esc(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '<')
      o += "&lt;";
    else if (c == '>')
      o += "&gt;";
    else if (c == '&')
      o += "&amp;";
    else
      o += c;
  }
  return o;
}

}  // namespace

nlohmann::json analyseMesh(const TriMesh& mesh, const ReportOptions& opts) {
  nlohmann::json out;
  const MeshCheck c = opts.check ? *opts.check : checkMesh(mesh);
  const Box3& b = c.bounds;
  std::string orientation = "unknown (not closed)";
  if (c.closed) orientation = c.outward ? "outward" : "inward";
  out["mesh"] = {{"vertices", c.vertices},
                 {"triangles", c.triangles},
                 {"valid_solid", c.validSolid()},
                 {"problem", c.problem()},
                 {"polygon_mesh", c.polygon_mesh},
                 {"closed", c.closed},
                 {"border_edges", c.border_edges},
                 {"non_manifold_edges", c.non_manifold_edges},
                 {"non_manifold_vertices", c.non_manifold_vertices},
                 {"manifold", c.manifold},
                 {"orientation", orientation},
                 {"self_intersections", c.self_intersections},
                 {"self_intersections_capped", c.self_intersection_capped},
                 {"degenerate_faces", c.degenerate_faces},
                 {"components", c.components},
                 {"analysed_after_orienting", c.analysed_after_orienting},
                 {"volume_mm3", c.volume_mm3},
                 {"area_mm2", c.area_mm2},
                 {"bbox_min_mm", {b.lo.x, b.lo.y, b.lo.z}},
                 {"bbox_max_mm", {b.hi.x, b.hi.y, b.hi.z}}};

  // Triangle classes, tilts, steps, quality.
  const double tol = 1e-6 * std::max(1.0, b.magnitude());
  const double critical = std::asin(1.0 / opts.ior) * 180.0 / M_PI;
  std::vector<double> tilt_hist(45, 0.0);  // 2-degree bins of front area
  double front_area = 0, wall_area = 0, beyond_critical = 0, max_step = 0, step_weighted = 0;
  double min_angle = 180, max_aspect = 0;
  size_t slivers = 0;
  for (const auto& t : mesh.triangles) {
    Vec3 n;
    const double area = triArea(mesh, t, &n);
    const Vec3 &p0 = mesh.vertices[t[0]], &p1 = mesh.vertices[t[1]], &p2 = mesh.vertices[t[2]];
    const double e[3] = {length(p1 - p0), length(p2 - p1), length(p0 - p2)};
    const double longest = std::max({e[0], e[1], e[2]});
    if (area > 0) {
      max_aspect = std::max(max_aspect, longest * longest / (2 * area));
      for (int k = 0; k < 3; ++k) {
        const double a = e[(k + 1) % 3], bb = e[(k + 2) % 3], opp = e[k];
        const double cosv = std::clamp((a * a + bb * bb - opp * opp) / (2 * a * bb), -1.0, 1.0);
        min_angle = std::min(min_angle, std::acos(cosv) * 180.0 / M_PI);
      }
    } else {
      ++slivers;
    }
    if (n.z > 1e-6) {
      front_area += area;
      const double tilt = std::acos(std::clamp(n.z, -1.0, 1.0)) * 180.0 / M_PI;
      tilt_hist[std::min<size_t>(44, size_t(tilt / 2))] += area;
      if (tilt > critical) beyond_critical += area;
    } else if (std::abs(n.z) <= 1e-6 && area > 0) {
      const Vec3 ctr = (p0 + p1 + p2) / 3.0;
      const bool side = ctr.x <= b.lo.x + tol || ctr.x >= b.hi.x - tol || ctr.y <= b.lo.y + tol ||
                        ctr.y >= b.hi.y - tol;
      if (!side) {
        wall_area += area;
        const double h = std::max({p0.z, p1.z, p2.z}) - std::min({p0.z, p1.z, p2.z});
        max_step = std::max(max_step, h);
        step_weighted += h * area;
      }
    }
  }
  nlohmann::json hist = nlohmann::json::array();
  for (size_t k = 0; k < tilt_hist.size(); ++k)
    if (tilt_hist[k] > 0)
      hist.push_back({{"from_deg", 2.0 * k},
                      {"to_deg", 2.0 * k + 2},
                      {"area_fraction", tilt_hist[k] / front_area}});

  // Vertical probes: thickness, heightfield, the top surface for the milling check.
  const int N = std::max(8, opts.probe_grid);
  std::vector<double> top(size_t(N) * N, b.lo.z);
  double min_thick = 1e300;
  size_t probes_hit = 0, not_heightfield = 0;
  bool probed = false;
  const double pitch = std::max(b.hi.x - b.lo.x, b.hi.y - b.lo.y) / N;
  if (!mesh.triangles.empty() && pitch > 0) {
    probed = true;
    const Tracer tracer(mesh);
    std::vector<double> ts;
    for (int j = 0; j < N; ++j)
      for (int i = 0; i < N; ++i) {
        // Off the grid lines caustica's cells lie on (an irrational fraction of the pitch).
        const double x = b.lo.x + (i + 0.5 + 0.0137) * (b.hi.x - b.lo.x) / N;
        const double y = b.lo.y + (j + 0.5 + 0.0291) * (b.hi.y - b.lo.y) / N;
        tracer.hitsAlong({x, y, b.lo.z - 1.0}, {0, 0, 1}, ts);
        if (ts.empty()) continue;
        ++probes_hit;
        if (ts.size() != 2) ++not_heightfield;
        if (ts.size() >= 2) min_thick = std::min(min_thick, ts[1] - ts[0]);
        top[size_t(j) * N + i] = b.lo.z - 1.0 + ts.back();
      }
  }
  nlohmann::json milling;
  if (probed && probes_hit) {
    const double r = opts.tool_radius_mm;
    // A tool much wider than the probe pitch: mill a grid of blocks (each block's highest
    // probe), so that the ball spans at most ~24 probes; the cost stays bounded.
    const int block = std::max(1, int(std::ceil(r / pitch / 24.0)));
    const int M = (N + block - 1) / block;
    std::vector<double> coarse(size_t(M) * M, -1e300);
    for (int j = 0; j < N; ++j)
      for (int i = 0; i < N; ++i) {
        double& c = coarse[size_t(j / block) * M + i / block];
        c = std::max(c, top[size_t(j) * N + i]);
      }
    const auto cut = ballCut(coarse, M, pitch * block, r);
    double max_left = 0;
    size_t uncut = 0;
    for (int j = 0; j < N; ++j)
      for (int i = 0; i < N; ++i) {
        const double left = cut[size_t(j / block) * M + i / block] - top[size_t(j) * N + i];
        max_left = std::max(max_left, left);
        uncut += left > 0.01;
      }
    milling = {{"tool", "ball end, 3-axis from above"},
               {"tool_radius_mm", r},
               {"probe_pitch_mm", pitch},
               {"milling_pitch_mm", pitch * block},
               {"uncut_area_fraction", double(uncut) / double(top.size())},
               {"max_uncut_depth_mm", max_left},
               {"note", "material a ball of this radius cannot remove (more than 0.01 mm), on a " +
                            std::to_string(N) + " x " + std::to_string(N) +
                            " probe grid; concave corners "
                            "at the foot of every wall are the usual cause"}};
  }
  const bool heightfield = probed && probes_hit > 0 && not_heightfield == 0;
  nlohmann::json notes = nlohmann::json::array();
  if (!c.validSolid())
    notes.push_back("The mesh is not a valid solid (" + c.problem() +
                    "): repair it before slicing.");
  if (heightfield)
    notes.push_back(
        "The front is a heightfield: 3-axis millable from above, and printable with no overhang.");
  else
    notes.push_back(
        "Some vertical lines cross the surface more than twice: not a heightfield, overhangs need "
        "support.");
  notes.push_back(
      "Print or mill with the flat back face down; clear resin or acrylic needs polishing of the "
      "front to refract as designed.");
  if (max_step > 0 && max_step < 0.05)
    notes.push_back("The largest step (" + fmt(max_step, 3) +
                    " mm) is below a typical 0.05 mm layer: a printer will round the steps away.");
  if (beyond_critical > 0)
    notes.push_back(fmt(100 * beyond_critical / front_area, 3) +
                    "% of the front is tilted past the critical angle: no light leaves there.");
  out["fabrication"] = {
      {"min_thickness_mm", probed && min_thick < 1e299 ? min_thick : NAN},
      {"max_step_mm", max_step},
      {"mean_step_mm", wall_area > 0 ? step_weighted / wall_area : 0.0},
      {"front_area_mm2", front_area},
      {"wall_area_mm2", wall_area},
      {"wall_area_fraction", front_area > 0 ? wall_area / front_area : 0.0},
      {"critical_angle_deg", critical},
      {"front_beyond_critical_fraction", front_area > 0 ? beyond_critical / front_area : 0.0},
      {"tilt_histogram", hist},
      {"min_triangle_angle_deg", min_angle},
      {"max_aspect_ratio", max_aspect},
      {"zero_area_triangles", slivers},
      {"heightfield", heightfield},
      {"probes", {{"grid", N}, {"hit", probes_hit}, {"not_two_crossings", not_heightfield}}},
      {"milling", milling},
      {"notes", notes}};
  return out;
}

void writeReport(const std::string& dir, const std::string& title, const nlohmann::json& mf,
                 const std::vector<FidelityStage>& fidelity) {
  ensureDirectory(dir);
  nlohmann::json j = mf;
  j["title"] = title;
  j["fidelity"] = nlohmann::json::array();
  for (const FidelityStage& s : fidelity) j["fidelity"].push_back(s.metrics);
  writeFileAtomically(dir + "/report.json", [&](std::ostream& o) { o << j.dump(2) << '\n'; });

  const nlohmann::json& m = mf["mesh"];
  const nlohmann::json& f = mf["fabrication"];
  std::vector<std::pair<std::string, std::string>> mesh_rows, fab_rows;
  for (const char* k :
       {"valid_solid", "problem", "vertices", "triangles", "closed", "border_edges",
        "non_manifold_edges", "non_manifold_vertices", "orientation", "self_intersections",
        "degenerate_faces", "components", "volume_mm3", "area_mm2", "bbox_min_mm", "bbox_max_mm"})
    mesh_rows.push_back({k, m[k].is_string() ? m[k].get<std::string>() : m[k].dump()});
  for (const char* k : {"min_thickness_mm", "max_step_mm", "mean_step_mm", "wall_area_fraction",
                        "critical_angle_deg", "front_beyond_critical_fraction",
                        "min_triangle_angle_deg", "max_aspect_ratio", "heightfield"})
    fab_rows.push_back({k, f[k].dump()});
  if (!f["milling"].is_null())
    for (const char* k : {"tool_radius_mm", "uncut_area_fraction", "max_uncut_depth_mm"})
      fab_rows.push_back({std::string("milling ") + k, f["milling"][k].dump()});

  // Markdown.
  std::ostringstream md;
  md << "# " << title << "\n\n## Mesh\n\n| check | value |\n| --- | --- |\n";
  for (auto& [k, v] : mesh_rows) md << "| " << k << " | " << v << " |\n";
  md << "\n## Fabrication\n\n| measure | value |\n| --- | --- |\n";
  for (auto& [k, v] : fab_rows) md << "| " << k << " | " << v << " |\n";
  md << "\nFacet tilts (front area, 2° bins; critical angle "
     << fmt(f["critical_angle_deg"].get<double>()) << "°):\n\n| tilt | area |\n| --- | --- |\n";
  for (const auto& h : f["tilt_histogram"])
    md << "| " << h["from_deg"].get<double>() << "-" << h["to_deg"].get<double>() << "° | "
       << fmt(100 * h["area_fraction"].get<double>(), 3) << "% |\n";
  md << "\nNotes:\n\n";
  for (const auto& n : f["notes"]) md << "- " << n.get<std::string>() << "\n";
  if (!fidelity.empty()) {
    md << "\n## Caustic fidelity\n\n| stage | seconds | pattern | rel_l2 | ssim | efficiency |\n| "
          "--- | --- | --- | --- | --- | --- |\n";
    for (const FidelityStage& s : fidelity)
      for (const auto& p : s.metrics["patterns"])
        md << "| " << s.metrics["name"].get<std::string>() << " | "
           << fmt(s.metrics["seconds"].get<double>(), 3) << " | " << p["name"].get<std::string>()
           << " | " << fmt(p["rel_l2"].get<double>()) << " | " << fmt(p["ssim"].get<double>())
           << " | " << fmt(p["efficiency"].get<double>()) << " |\n";
    md << "\n";
    for (const FidelityStage& s : fidelity)
      for (const auto& imgs : s.images) {
        md << "**" << s.metrics["name"].get<std::string>() << "**:";
        for (const std::string& p : imgs) md << " ![" << p << "](" << p << ")";
        md << "\n\n";
      }
  }
  if (mf.contains("smoothing")) {
    const auto& sm = mf["smoothing"];
    md << "\n## Smoothing\n\nTolerance: +" << fmt(100 * sm["tolerance"].get<double>(), 3)
       << "% rel_l2 over the faceted STL; chosen amount: "
       << (sm["chosen_amount"].is_null() ? std::string("none")
                                         : fmt(sm["chosen_amount"].get<double>()))
       << "\n\n"
       << "| amount | crease sharpness | rel_l2 | ssim | max slope (deg) | triangles | within "
          "tolerance |\n| --- | --- | --- | --- | --- | --- | --- |\n";
    for (const auto& r : sm["table"])
      md << "| " << fmt(r["amount"].get<double>()) << " | "
         << fmt(r["crease_sharpness"].get<double>()) << " | " << r["rel_l2"].dump() << " | "
         << r["ssim"].dump() << " | " << fmt(r["max_slope_deg"].get<double>()) << " | "
         << r["triangles"] << " | " << (r["within_tolerance"].get<bool>() ? "yes" : "no") << " |\n";
    md << "\n![smoothing trade-off](" << sm["plot"].get<std::string>() << ")\n";
  }
  if (mf.contains("optimization")) {
    const auto& op = mf["optimization"];
    md << "\n## The seed's two-step optimisation\n\nCost (fast model, L2 against the targets) and "
          "the Embree-traced "
          "rel_l2 of each step's facets. Maps: grey |error|, green target pixels that cannot be "
          "reconstructed, blue "
          "pixels added by shape extension.\n\n| step | cost | missing pixels | seconds | traced "
          "rel_l2 per pattern |\n"
          "| --- | --- | --- | --- | --- |\n";
    for (const auto& st : op["steps"]) {
      std::string per;
      for (const auto& p : st["patterns"])
        per += (per.empty() ? "" : ", ") + p["name"].get<std::string>() + " " +
               fmt(p["traced_rel_l2"].get<double>());
      md << "| " << st["name"].get<std::string>() << " | " << fmt(st["cost"].get<double>()) << " | "
         << st["missing_pixels"] << " | " << fmt(st["seconds"].get<double>(), 3) << " | " << per
         << " |\n";
    }
    md << "\n";
    for (const auto& st : op["steps"]) {
      md << "**" << st["name"].get<std::string>() << "**:";
      for (const auto& p : st["patterns"])
        md << " ![" << p["map"].get<std::string>() << "](" << p["map"].get<std::string>() << ")";
      md << "\n\n";
    }
  }
  const std::string md_text = md.str();
  writeFileAtomically(dir + "/report.md", [&](std::ostream& o) { o << md_text; });

  // HTML: one file, images as data URIs, the tilt histogram as inline SVG.
  std::ostringstream h;
  h << "<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>" << esc(title)
    << "</title><style>"
    << "body{font-family:sans-serif;margin:2em;max-width:72em}table{border-collapse:collapse;"
       "margin:1em 0}"
    << "td,th{border:1px solid #ccc;padding:.2em "
       ".6em;text-align:left}img{width:160px;image-rendering:pixelated;margin:2px}"
    << ".bad{color:#b00;font-weight:bold}.good{color:#070;font-weight:bold}</style></head><body>\n";
  h << "<h1>" << esc(title) << "</h1>\n<p class=\""
    << (m["valid_solid"].get<bool>()
            ? "good\">Valid solid"
            : "bad\">Not a valid solid: " + esc(m["problem"].get<std::string>()))
    << "</p>\n<h2>Mesh</h2><table>";
  for (auto& [k, v] : mesh_rows) h << "<tr><th>" << esc(k) << "</th><td>" << esc(v) << "</td></tr>";
  h << "</table>\n<h2>Fabrication</h2><table>";
  for (auto& [k, v] : fab_rows) h << "<tr><th>" << esc(k) << "</th><td>" << esc(v) << "</td></tr>";
  h << "</table>\n<h3>Facet tilts against the total-internal-reflection limit</h3>\n";
  {
    const int W = 540, H = 160;
    double maxf = 1e-12;
    for (const auto& b : f["tilt_histogram"])
      maxf = std::max(maxf, b["area_fraction"].get<double>());
    h << "<svg width=\"" << W << "\" height=\"" << H + 30
      << "\" xmlns=\"http://www.w3.org/2000/svg\">";
    for (const auto& b : f["tilt_histogram"]) {
      const double x = b["from_deg"].get<double>() / 90.0 * W, w = 2.0 / 90.0 * W;
      const double bh = b["area_fraction"].get<double>() / maxf * H;
      h << "<rect x=\"" << x << "\" y=\"" << H - bh << "\" width=\"" << w - 1 << "\" height=\""
        << bh << "\" fill=\"#4a7\"/>";
    }
    const double cx = f["critical_angle_deg"].get<double>() / 90.0 * W;
    h << "<line x1=\"" << cx << "\" y1=\"0\" x2=\"" << cx << "\" y2=\"" << H
      << "\" stroke=\"#c00\" stroke-width=\"2\"/>"
      << "<text x=\"" << cx + 4 << "\" y=\"14\" font-size=\"12\" fill=\"#c00\">critical "
      << fmt(f["critical_angle_deg"].get<double>(), 3) << "°</text>";
    for (int d = 0; d <= 90; d += 10)
      h << "<text x=\"" << d / 90.0 * W << "\" y=\"" << H + 16 << "\" font-size=\"11\">" << d
        << "°</text>";
    h << "</svg>\n";
  }
  h << "<h3>Notes</h3><ul>";
  for (const auto& n : f["notes"]) h << "<li>" << esc(n.get<std::string>()) << "</li>";
  h << "</ul>\n";
  if (!fidelity.empty()) {
    h << "<h2>Caustic "
         "fidelity</h2><table><tr><th>stage</th><th>seconds</th><th>pattern</th><th>rel_l2</"
         "th><th>ssim</th><th>efficiency</th></tr>";
    for (const FidelityStage& s : fidelity)
      for (const auto& p : s.metrics["patterns"])
        h << "<tr><td>" << esc(s.metrics["name"].get<std::string>()) << "</td><td>"
          << fmt(s.metrics["seconds"].get<double>(), 3) << "</td><td>"
          << esc(p["name"].get<std::string>()) << "</td><td>" << fmt(p["rel_l2"].get<double>())
          << "</td><td>" << fmt(p["ssim"].get<double>()) << "</td><td>"
          << fmt(p["efficiency"].get<double>()) << "</td></tr>";
    h << "</table>\n<p>Per stage and pattern: target, render, signed error (red too bright, blue "
         "too dark).</p>\n";
    for (const FidelityStage& s : fidelity) {
      h << "<h3>" << esc(s.metrics["name"].get<std::string>()) << "</h3>";
      for (size_t k = 0; k < s.images.size(); ++k) {
        h << "<div>" << esc(s.metrics["patterns"][k]["name"].get<std::string>()) << "<br>";
        for (const std::string& p : s.images[k]) {
          const std::string bytes = slurp(dir + "/" + p);
          if (!bytes.empty())
            h << "<img alt=\"" << esc(p) << "\" src=\"data:image/png;base64," << base64(bytes)
              << "\">";
        }
        h << "</div>";
      }
    }
  }
  if (mf.contains("smoothing")) {
    const auto& sm = mf["smoothing"];
    h << "<h2>Smoothing</h2><p>Tolerance +" << fmt(100 * sm["tolerance"].get<double>(), 3)
      << "% rel_l2; chosen amount: "
      << (sm["chosen_amount"].is_null() ? std::string("none")
                                        : fmt(sm["chosen_amount"].get<double>()))
      << "</p><table><tr><th>amount</th><th>crease "
         "sharpness</th><th>rel_l2</th><th>ssim</th><th>max slope "
         "(deg)</th><th>triangles</th><th>within tolerance</th></tr>";
    for (const auto& r : sm["table"])
      h << "<tr><td>" << fmt(r["amount"].get<double>()) << "</td><td>"
        << fmt(r["crease_sharpness"].get<double>()) << "</td><td>" << esc(r["rel_l2"].dump())
        << "</td><td>" << esc(r["ssim"].dump()) << "</td><td>"
        << fmt(r["max_slope_deg"].get<double>()) << "</td><td>" << r["triangles"] << "</td><td>"
        << (r["within_tolerance"].get<bool>() ? "yes" : "no") << "</td></tr>";
    h << "</table>" << slurp(dir + "/" + sm["plot"].get<std::string>()) << "\n";
  }
  if (mf.contains("optimization")) {
    const auto& op = mf["optimization"];
    h << "<h2>The seed's two-step optimisation</h2><p>Cost (fast model, L2 against the targets) "
         "and the Embree-traced "
         "rel_l2 of each step's facets. Maps: grey |error|, <span "
         "style=\"color:#0a0\">green</span> target pixels that "
         "cannot be reconstructed, <span style=\"color:#25f\">blue</span> pixels added by shape "
         "extension.</p>"
         "<table><tr><th>step</th><th>cost</th><th>missing pixels</th><th>seconds</th><th>traced "
         "rel_l2</th></tr>";
    for (const auto& st : op["steps"]) {
      std::string per;
      for (const auto& p : st["patterns"])
        per += (per.empty() ? "" : ", ") + p["name"].get<std::string>() + " " +
               fmt(p["traced_rel_l2"].get<double>());
      h << "<tr><td>" << esc(st["name"].get<std::string>()) << "</td><td>"
        << fmt(st["cost"].get<double>()) << "</td><td>" << st["missing_pixels"] << "</td><td>"
        << fmt(st["seconds"].get<double>(), 3) << "</td><td>" << esc(per) << "</td></tr>";
    }
    h << "</table>\n";
    for (const auto& st : op["steps"]) {
      h << "<div>" << esc(st["name"].get<std::string>()) << "<br>";
      for (const auto& p : st["patterns"]) {
        const std::string bytes = slurp(dir + "/" + p["map"].get<std::string>());
        if (!bytes.empty())
          h << "<img alt=\"" << esc(p["map"].get<std::string>())
            << "\" src=\"data:image/png;base64," << base64(bytes) << "\">";
      }
      h << "</div>";
    }
  }
  h << "</body></html>\n";
  const std::string html = h.str();
  writeFileAtomically(dir + "/report.html", [&](std::ostream& o) { o << html; });
}

}  // namespace caustica
