#include "pipeline/report_content.h"

#include <algorithm>
#include <cmath>

#include "core/atomic_file.h"
#include "report/chart.h"
#include "report/document.h"

namespace caustica {
namespace {

std::string yesNo(bool v) { return v ? "yes" : "no"; }

std::string triple(const Vec3& v) {
  return "[" + formatNumber(v.x) + ", " + formatNumber(v.y) + ", " + formatNumber(v.z) + "]";
}

void meshSection(Document& d, const MeshCheck& c) {
  if (c.validSolid())
    d.paragraph("Valid solid", "good");
  else
    d.paragraph("Not a valid solid: " + c.problem(), "bad");
  d.heading(2, "Mesh");
  d.table({"check", "value"},
          {{"vertices", std::to_string(c.vertices)},
           {"triangles", std::to_string(c.triangles)},
           {"closed", yesNo(c.closed) + " (" + std::to_string(c.border_edges) + " border edges)"},
           {"non-manifold edges", std::to_string(c.non_manifold_edges)},
           {"non-manifold vertices", std::to_string(c.non_manifold_vertices)},
           {"orientation", orientationOf(c)},
           {"self-intersections", std::to_string(c.self_intersections) +
                                      (c.self_intersection_capped ? " (counting stopped)" : "")},
           {"degenerate faces", std::to_string(c.degenerate_faces)},
           {"components", std::to_string(c.components)},
           {"volume (mm³)", formatNumber(c.volume_mm3)},
           {"area (mm²)", formatNumber(c.area_mm2)},
           {"bounding box min (mm)", triple(c.bounds.lo)},
           {"bounding box max (mm)", triple(c.bounds.hi)}});
}

std::string tiltSvg(const FabricationReport& f) {
  ChartSpec spec;
  spec.title = "Front area by facet tilt";
  spec.x_label = "tilt from +z (degrees)";
  spec.y_label = "fraction of the front";
  spec.width = 560;
  spec.height = 260;
  spec.references.push_back(
      {f.critical_angle_deg, true, "critical " + formatNumber(f.critical_angle_deg, 3) + "°"});
  std::vector<Bin> bins;
  for (const TiltBin& b : f.tilt_histogram) bins.push_back({b.from_deg, b.to_deg, b.area_fraction});
  return histogramSvg(spec, bins, 0, 90);
}

void fabricationSection(Document& d, const FabricationReport& f) {
  d.heading(2, "Fabrication");
  std::vector<std::vector<std::string>> rows = {
      {"thinnest (mm)", f.min_thickness_mm ? formatNumber(*f.min_thickness_mm) : "n/a"},
      {"largest step (mm)", formatNumber(f.max_step_mm)},
      {"mean step (mm)", formatNumber(f.mean_step_mm)},
      {"wall area / front area", formatNumber(f.wall_area_fraction)},
      {"critical angle (°)", formatNumber(f.critical_angle_deg)},
      {"front tilted past it", formatNumber(100 * f.front_beyond_critical_fraction, 3) + "%"},
      {"smallest triangle angle (°)", formatNumber(f.min_triangle_angle_deg)},
      {"largest aspect ratio", formatNumber(f.max_aspect_ratio)},
      {"heightfield", yesNo(f.heightfield)}};
  if (f.milling) {
    rows.push_back({"milling: ball radius (mm)", formatNumber(f.milling->tool_radius_mm)});
    rows.push_back(
        {"milling: uncut area", formatNumber(100 * f.milling->uncut_area_fraction, 3) + "%"});
    rows.push_back({"milling: deepest uncut (mm)", formatNumber(f.milling->max_uncut_depth_mm)});
  }
  d.table({"measure", "value"}, rows);
  d.heading(3, "Facet tilts against the total-internal-reflection limit");
  std::vector<std::vector<std::string>> bins;
  for (const TiltBin& b : f.tilt_histogram)
    bins.push_back({formatNumber(b.from_deg) + "-" + formatNumber(b.to_deg) + "°",
                    formatNumber(100 * b.area_fraction, 3) + "%"});
  d.svg(tiltSvg(f));
  d.table({"tilt", "front area"}, bins);
  d.heading(3, "Notes");
  d.list(f.notes);
}

void fidelitySection(Document& d, const ReportInput& in) {
  d.heading(2, "Caustic fidelity");
  std::vector<std::vector<std::string>> rows;
  for (const StageResult* s : in.stages)
    for (size_t k = 0; k < s->patterns.size(); ++k) {
      const PatternMetrics& m = s->patterns[k];
      rows.push_back({s->name, formatNumber(s->seconds, 3), (*in.targets)[k].receiver.name,
                      formatNumber(m.rel_l2), formatNumber(m.noise, 2), formatNumber(m.ssim),
                      formatNumber(100 * m.leak, 3) + "%", formatNumber(m.efficiency),
                      s->traced ? std::to_string(s->rays_per_cell) : "model"});
    }
  d.table({"stage", "seconds", "pattern", "rel_l2", "noise floor", "ssim", "leak", "efficiency",
           "rays per cell"},
          rows);
  d.paragraph(
      "The noise floor is the part of rel_l2 the trace's own Monte Carlo noise makes (two "
      "independent halves of the rays compared); leak is the share of the pattern's light that "
      "lands where the target is dark (under 2% of its maximum). Per stage and pattern: target, "
      "render, signed error (red too bright, blue too dark).");
  for (const StageResult* s : in.stages) {
    d.heading(3, s->name);
    for (const Target& t : *in.targets) {
      const std::string& p = t.receiver.name;
      d.images(p, {"targets/" + p + "_target.png", s->name + "/" + p + "_render.png",
                   s->name + "/" + p + "_error.png"});
    }
  }
}

std::string perPattern(const std::vector<double>& v, const std::vector<Target>& targets) {
  std::string s;
  for (size_t k = 0; k < v.size(); ++k)
    s += (k ? ", " : "") + targets[k].receiver.name + " " + formatNumber(v[k]);
  return s;
}

void smoothingSection(Document& d, const SmoothingReport& sm, const std::vector<Target>& targets,
                      const std::string& dir) {
  d.heading(2, "Smoothing");
  d.paragraph("Tolerance: +" + formatNumber(100 * sm.tolerance, 3) +
              "% rel_l2 over the faceted STL; chosen amount: " +
              (sm.chosen_amount ? formatNumber(*sm.chosen_amount) : std::string("none")));
  std::vector<std::vector<std::string>> rows;
  for (const SmoothingRow& r : sm.table)
    rows.push_back({formatNumber(r.amount), formatNumber(r.crease_sharpness),
                    perPattern(r.rel_l2, targets), perPattern(r.ssim, targets),
                    formatNumber(r.max_slope_deg), std::to_string(r.triangles),
                    yesNo(r.within_tolerance)});
  d.table({"amount", "crease sharpness", "rel_l2", "ssim", "max slope (°)", "triangles",
           "within tolerance"},
          rows);
  d.svg(readFileBytes(dir + "/" + sm.plot), sm.plot);
}

std::string describe(const Light& l) {
  if (l.kind == Light::Kind::Point)
    return "point light at " + triple(l.position) + " mm" +
           (l.diameter > 0 ? ", emitting disc " + formatNumber(l.diameter, 3) + " mm wide"
                           : std::string());
  return "directional light along " + triple(l.direction) +
         (l.angular_diameter_deg > 0
              ? ", source " + formatNumber(l.angular_diameter_deg, 3) + "° wide"
              : std::string(", parallel"));
}

/// The lights and what each pattern's light can show: the blur of an extended source.
void lightSection(Document& d, const std::vector<Light>& lights,
                  const std::vector<SourceBlur>& blur, Surface surface) {
  d.heading(2, "Light");
  if (surface == Surface::Mirror)
    d.paragraph(
        "Mirror: the faceted front face (the top, z near the thickness) is the mirror. Polish "
        "it or coat it (vacuum-deposited aluminium or silver, with a protective layer); light "
        "it from the front at the design's angle, the screens standing where the reflection "
        "lands. The flat back and the sides take no part in the image.");
  else
    d.paragraph(
        "Refraction: the flat back face faces the light, the faceted front faces the screens. "
        "Both faces must be optically clear (polished, or a clear-printed resin finished "
        "smooth).");
  std::vector<std::vector<std::string>> rows;
  for (const Light& l : lights) rows.push_back({l.name.empty() ? "light" : l.name, describe(l)});
  d.table({"light", "source"}, rows);
  d.paragraph(
      "An extended source blurs every detail by the image of the source each cell throws: "
      "detail finer than the blur cannot show at that receiver, however fine the cells.");
  rows.clear();
  for (const SourceBlur& b : blur)
    rows.push_back({b.pattern, b.light, formatNumber(b.blur_mm, 3), formatNumber(b.cell_mm, 3),
                    formatNumber(b.pixel_mm, 3),
                    std::isfinite(b.resolvable_cells) ? formatNumber(b.resolvable_cells, 3)
                                                      : std::string("no limit")});
  d.table({"pattern", "light", "blur (mm)", "cell's beam (mm)", "pixel (mm)",
           "detail the source resolves (across the pattern)"},
          rows);
}

void optimizationSection(Document& d, const OptimizationReport& op) {
  d.heading(2, "The seed's two-step optimisation");
  d.paragraph(
      "Cost (fast model, L2 against the targets) and the Embree-traced rel_l2 of each step's "
      "facets. Maps: grey |error|, green target pixels that cannot be reconstructed, blue "
      "pixels added by shape extension.");
  std::vector<std::vector<std::string>> rows;
  for (const OptimizationStep& st : op.steps) {
    std::string per;
    for (const OptimizationStep::Pattern& p : st.patterns)
      per += (per.empty() ? "" : ", ") + p.name + " " + formatNumber(p.traced_rel_l2);
    rows.push_back({st.name, formatNumber(st.cost), std::to_string(st.missing_pixels),
                    formatNumber(st.seconds, 3), per});
  }
  d.table({"step", "cost", "missing pixels", "seconds", "traced rel_l2 per pattern"}, rows);
  for (const OptimizationStep& st : op.steps) {
    std::vector<std::string> maps;
    for (const OptimizationStep::Pattern& p : st.patterns) maps.push_back(p.map);
    d.images(st.name, maps);
  }
}

}  // namespace

void writeReport(const std::string& dir, const ReportInput& in) {
  ensureDirectory(dir);
  writeJson(dir + "/report.json", reportJson(in));
  Document d(in.title);
  meshSection(d, in.mesh.check);
  fabricationSection(d, in.mesh.fabrication);
  if (in.lights && in.source_blur) lightSection(d, *in.lights, *in.source_blur, in.surface);
  if (!in.stages.empty()) fidelitySection(d, in);
  if (in.smoothing) smoothingSection(d, *in.smoothing, *in.targets, dir);
  if (in.optimization) optimizationSection(d, *in.optimization);
  const std::string html = renderHtml(d, dir), md = renderMarkdown(d);
  writeFileAtomically(dir + "/report.html", [&](std::ostream& o) { o << html; });
  writeFileAtomically(dir + "/report.md", [&](std::ostream& o) { o << md; });
}

}  // namespace caustica
