#include "pipeline/report_content.h"

#include <algorithm>
#include <cmath>

#include "core/atomic_file.h"
#include "report/chart.h"
#include "report/document.h"
#include "report/preview.h"
#include "report/setup_sheet.h"

namespace caustica {
namespace {

std::string yesNo(bool v) { return v ? "yes" : "no"; }

std::string triple(const Vec3& v) {
  return "[" + formatNumber(v.x) + ", " + formatNumber(v.y) + ", " + formatNumber(v.z) + "]";
}

std::string mmText(double v) { return formatNumber(v, 3) + " mm"; }

void processVerdict(Document& d, const std::string& process, const ProcessVerdict& p) {
  d.paragraph(process + ": " + (p.ready ? "ready" : "not ready"), p.ready ? "good" : "bad");
  std::vector<std::string> items, styles;
  for (const Reason& r : p.reasons) {
    items.push_back(std::string(r.ok ? "\u2713 " : "\u2717 ") + r.text);
    styles.push_back(r.ok ? "" : "bad");
  }
  d.list(items, styles);
}

/// The answer first: can the part be milled, printed, and why.
void verdictSection(Document& d, const Verdict& v) {
  d.heading(2, "Verdict: " + v.summary);
  processVerdict(d, "Milling (3-axis, ball-end tool, from above)", v.mill);
  processVerdict(d, "Printing (back face down)", v.print);
}

/// The form accuracy the image needs, in one sentence for the verdict (the section below has
/// the numbers per pattern).
std::string accuracySummary(const PrecisionReport& p) {
  double per_um = 0, tenth_nm = INFINITY;
  for (const PatternPrecision& q : p.patterns) {
    per_um = std::max(per_um, q.px_per_um);
    tenth_nm = std::min(tenth_nm, 1e3 * q.um_for_tenth_px);
  }
  std::string s = "Surface accuracy: a micrometre of height error across one of its " +
                  mmText(p.facet_mm) + " facets moves a beam by up to " + formatNumber(per_um, 3) +
                  " px";
  if (p.study && p.study->largest_sigma_nm > 0)
    return s + "; traced, the image stays within +" + formatNumber(100 * p.study->tolerance, 3) +
           "% of its error for random form errors up to " +
           formatNumber(p.study->largest_sigma_nm, 3) + " nm across each facet.";
  if (p.study)
    return s + "; traced, even the smallest random form error tried costs more than +" +
           formatNumber(100 * p.study->tolerance, 3) + "% of its error.";
  return s + " (" + formatNumber(tenth_nm, 3) + " nm moves it by 0.1 px).";
}

constexpr const char* kBlackSides =
    "black: paint them matte black or hold the part in an opaque frame. The light runs "
    "outwards through the glass; what reaches a side before the front would be totally "
    "reflected back into the image (traced absorbed)";

/// What the part is, what to order, how it stands: the preview, the set-up sheet, material.
void partSection(Document& d, const ReportInput& in, const std::string& dir) {
  d.heading(2, "The part");
  d.images("Rendered with Embree from above and to the side; each facet is one shade",
           {"preview.png"}, 640, false);
  const MaterialReport& m = in.mesh.material;
  const bool mirror = in.surface == Surface::Mirror;
  d.table(
      {"", ""},
      {{"material", m.material + ", " + formatNumber(m.density_g_cm3, 3) + " g/cm³"},
       {"volume", formatNumber(m.volume_mm3 / 1000, 4) + " cm³"},
       {"mass", formatNumber(m.mass_g, 3) + " g"},
       {"size (bounding box)", formatNumber(m.size_mm.x, 4) + " x " + formatNumber(m.size_mm.y, 4) +
                                   " x " + formatNumber(m.size_mm.z, 4) + " mm"},
       {"stock to order", formatNumber(m.stock_mm.x, 4) + " x " + formatNumber(m.stock_mm.y, 4) +
                              " x " + formatNumber(m.stock_mm.z, 4) + " mm"},
       {"faces the light", mirror ? "the faceted front (top, +z)" : "the flat back (z = 0)"},
       {"polish", mirror ? "the faceted front, or coat it as a mirror"
                         : "both the flat back and the faceted front, optically clear"},
       {"sides", mirror           ? "take no part in the image"
                 : in.black_sides ? kBlackSides
                                  : "clear (as machined or polished)"}});
  if (in.scene) {
    const std::string svg = setupSheetSvg(*in.scene);
    writeFileAtomically(dir + "/setup.svg", [&](std::ostream& o) { o << svg; });
    d.heading(3, "Set-up sheet");
    d.svg(svg, "setup.svg");
  }
  if (in.step) {
    d.heading(3, "Files");
    std::vector<std::string> items = {"object.stl: any mesh tool", "object.3mf: the slicer",
                                      "heightmap.png / .exr / .json: relief CAM"};
    if (in.step->written)
      items.insert(items.begin(), "object.step: the CNC shop (one solid of " +
                                      std::to_string(in.step->summary.faces) + " planar faces, " +
                                      formatNumber(double(in.step->summary.bytes) / 1e6, 3) +
                                      " MB, checked by "
                                      "OpenCASCADE)");
    else
      items.insert(items.begin(), "object.step: not written (" + in.step->skipped + ")");
    d.list(items);
  }
}

void meshSection(Document& d, const MeshCheck& c, const SolidStats* solid) {
  d.heading(2, "Mesh");
  if (c.validSolid())
    d.paragraph("Valid solid", "good");
  else
    d.paragraph("Not a valid solid: " + c.problem(), "bad");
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
  if (!solid) return;
  const RetriangulationStats* tri = &solid->triangulation;
  d.paragraph(
      "Each planar region (a facet, a wall piece, a side) is triangulated as one "
      "polygon by CGAL's constrained Delaunay triangulation: the same shape, fewer and "
      "better triangles. Facet heights that meet within " +
      formatNumber(1e3 * solid->merge_mm, 3) +
      " µm at a cell corner were merged to their mean, so no wall is thinner: a wall that "
      "tapers from that height to nothing along a cell side sets the smallest angle any "
      "triangulation of this shape can have.");
  auto row = [](const std::string& what, const TriangleQuality& q) {
    return std::vector<std::string>{what, std::to_string(q.triangles),
                                    formatNumber(q.min_angle_deg, 3),
                                    formatNumber(q.max_aspect_ratio, 3)};
  };
  d.table({"triangles", "count", "smallest angle (°)", "largest aspect ratio"},
          {row("as built", tri->before), row("written", tri->after)});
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
  if (f.flat_in_print_fraction)
    rows.push_back({"front flat in a " + mmText(f.layer_height_mm) + " layer print",
                    formatNumber(100 * *f.flat_in_print_fraction, 3) + "%"});
  if (f.layer_for_5_percent_mm)
    rows.push_back({"layer keeping 95% of the front", mmText(*f.layer_for_5_percent_mm)});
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

/// A float32 step that moves beams by more than this many pixels reads in the traced error:
/// the mirror example's open facets in float32 against their own double-precision heights,
/// 0.012 px at 256² read 0.0121 against 0.0117, 0.047 px at 512² 0.0166 against 0.0105
/// (docs/fabrication.md, "Surface accuracy").
constexpr double kFloat32NoticePx = 0.02;

void precisionSection(Document& d, const PrecisionReport& p) {
  d.heading(2, "Surface accuracy");
  d.paragraph(
      "A height error across a facet tilts it, and the tilt turns its beam: on a screen "
      "far away a small error moves the light by whole pixels. The facets here are " +
      mmText(p.facet_mm) +
      " wide; at the facet where it matters most, per pattern (the rest move less):");
  std::vector<std::vector<std::string>> rows;
  for (const PatternPrecision& q : p.patterns)
    rows.push_back({q.pattern, mmText(q.pixel_mm), formatNumber(q.px_per_um, 3) + " px",
                    formatNumber(1e3 * q.um_for_tenth_px, 3) + " nm",
                    formatNumber(q.float32_px, 2) + " px"});
  d.table({"pattern", "screen pixel", "beam shift per µm of height error across a facet",
           "height error that moves a beam by 0.1 px", "beam shift of one float32 step"},
          rows);
  d.paragraph(
      "The STL stores coordinates in float32: heights up to " + mmText(p.highest_mm) +
      " are held to within half a step (one step there: " + formatNumber(p.float32_step_nm, 3) +
      " nm), so two corners of one facet can differ by a whole step from what was "
      "designed; the last column is what that alone does. The fidelity section's "
      "traces include it. A machined or printed surface adds its own form error: the "
      "shift per µm turns it into pixels.");
  if (p.study) {
    const FormErrorStudy& st = *p.study;
    d.heading(3, "Form error, traced");
    d.paragraph((st.largest_sigma_nm > 0
                     ? "The image stays within +" + formatNumber(100 * st.tolerance, 3) +
                           "% of its error while every facet is tilted at random by up to " +
                           formatNumber(st.largest_sigma_nm, 3) + " nm across (standard deviation)"
                     : "Even " + formatNumber(st.rows.empty() ? 0 : st.rows.front().sigma_nm, 3) +
                           " nm across every facet, at random, costs the image more than +" +
                           formatNumber(100 * st.tolerance, 3) + "% of its error") +
                ": the open facets traced with each facet's height difference across it, along x "
                "and along y, drawn at random (seeded), against the facets stage.");
    std::vector<std::vector<std::string>> srows;
    for (const FormErrorRow& row : st.rows)
      srows.push_back({formatNumber(row.sigma_nm, 3) + " nm",
                       "+" + formatNumber(100 * row.increase, 3) + "%", yesNo(row.within)});
    d.table({"height error across a facet (sigma)", "worst pattern's rel_l2", "within"}, srows);
    if (st.largest_sigma_nm > 0 && st.largest_sigma_nm >= st.cap_nm)
      d.paragraph(
          "That is the largest error the study tries (a tilt of about 0.02 rad): the "
          "image tolerates at least that much.");
    if (!st.stopped.empty()) d.paragraph("The study stopped there: " + st.stopped);
  } else if (!p.study_skipped.empty()) {
    d.paragraph("No form-error study: " + p.study_skipped + ".");
  }
  double worst = 0;
  for (const PatternPrecision& q : p.patterns) worst = std::max(worst, q.float32_px);
  if (worst > kFloat32NoticePx)
    d.paragraph("At this grid and throw the float32 step alone moves beams by up to " +
                formatNumber(worst, 2) +
                " px, enough to show in the traced error: the stl stage's error includes it, and "
                "no export of this solid is finer (they are all written from the same float32 "
                "coordinates).");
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
      d.images(p + ": target, render, error",
               {"targets/" + p + "_target.png", s->name + "/" + p + "_render.png",
                s->name + "/" + p + "_error.png"},
               256);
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
    rows.push_back({formatNumber(r.amount), formatNumber(r.blend), perPattern(r.rel_l2, targets),
                    perPattern(r.ssim, targets), formatNumber(r.max_slope_deg),
                    std::to_string(r.triangles), yesNo(r.within_tolerance)});
  d.table({"amount", "blend (of a cell side)", "rel_l2", "ssim", "max slope (°)", "triangles",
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

void pairsSection(Document& d, const std::vector<PatternPair>& pairs, const Scene& scene) {
  d.heading(2, "Patterns thrown by the same light");
  d.paragraph(
      "The same rays land on both screens of a pair, so the nearer pattern is fixed by the exit "
      "points and the farther one: p_near = (1 - lambda) e + lambda p_far, lambda = "
      "D_near / D_far. Its spread (radius of gyration about its centroid) can only lie between "
      "the limits below; a pattern outside them comes out smaller or larger, or its partner is "
      "traded for it, however the facets are chosen.");
  std::vector<std::vector<std::string>> rows;
  for (const PatternPair& p : pairs)
    rows.push_back({scene.patterns[p.near].name + " / " + scene.patterns[p.far].name,
                    formatNumber(p.lambda, 3), mmText(p.object_mm), mmText(p.near_mm),
                    mmText(p.near_min_mm) + " to " + mmText(p.near_max_mm),
                    p.shortfall() > 0.02
                        ? "out of reach by " + formatNumber(100 * p.shortfall(), 2) + "%"
                        : "within reach"});
  d.table({"near / far", "lambda", "object's light spreads", "near image spreads",
           "near spread allowed", "pair"},
          rows);
}

void millingSection(Document& d, const MillingStudy& m, const std::string& dir) {
  d.heading(2, "Milling: which ball-end tool");
  d.paragraph(
      "The surface a 3-axis ball-end mill of radius r leaves (the front closed by the ball, "
      "sampled every " +
      mmText(m.pitch_mm) +
      ", the toolpath's step), built as a solid and "
      "traced with the STL's rays; the largest tool whose error stays within +" +
      formatNumber(100 * m.tolerance, 3) + "% of the STL's is the one to use.");
  if (m.limit.radius_mm > 0)
    d.paragraph("Mills with a ball-end tool up to " + mmText(m.limit.radius_mm) + " radius at +" +
                    formatNumber(100 * m.limit.error_increase, 2) + "% error (" + m.stl + ")",
                "good");
  else
    d.paragraph("The smallest tool tried, a " + mmText(m.limit.smallest_tried_mm) +
                    " ball-end, costs +" + formatNumber(100 * m.limit.error_increase, 3) +
                    "% (allowed +" + formatNumber(100 * m.tolerance, 3) +
                    "%): mill with a finer tool and accept the loss, or print",
                "bad");
  std::vector<std::vector<std::string>> rows;
  for (const MillingRow& r : m.rows) {
    std::string per;
    for (double v : r.rel_l2) per += (per.empty() ? "" : ", ") + formatNumber(v, 3);
    const std::string increase = "+" + formatNumber(100 * r.increase, 3) + "%";
    rows.push_back({mmText(r.radius_mm),
                    std::to_string(r.sub_facets) + " x " + std::to_string(r.sub_facets) +
                        (r.graded ? " near the edges" : ""),
                    formatNumber(100 * r.cut_fraction, 3) + "%", per, increase,
                    yesNo(r.within_tolerance)});
  }
  d.table({"tool radius", "sub-facets a cell", "front the ball cannot reach", "rel_l2 per pattern",
           "worst increase", "within tolerance"},
          rows);
  d.paragraph(
      "Each sub-facet the ball cannot reach whole is one plane through the cut surface over it, "
      "which overstates the fillets, so the sub-facets are at most 0.4 of the tool's radius "
      "wide (that fine only near the cells' edges, where the row says so: a ball does not reach "
      "their middles).");
  d.svg(readFileBytes(dir + "/" + m.plot), m.plot);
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
  if (in.solid) {
    PreviewOptions po;
    po.tracer = in.solid_tracer;
    writePreview(dir + "/preview.png", *in.solid, po);
  }
  Document d(in.title);
  verdictSection(d, in.mesh.verdict);
  if (in.precision) d.paragraph(accuracySummary(*in.precision));
  partSection(d, in, dir);
  if (!in.stages.empty()) fidelitySection(d, in);
  if (in.lights && in.source_blur) lightSection(d, *in.lights, *in.source_blur, in.surface);
  if (in.pattern_pairs && in.scene && !in.pattern_pairs->empty())
    pairsSection(d, *in.pattern_pairs, *in.scene);
  fabricationSection(d, in.mesh.fabrication);
  if (in.precision) precisionSection(d, *in.precision);
  meshSection(d, in.mesh.check, in.solid_stats);
  if (in.milling) millingSection(d, *in.milling, dir);
  if (in.smoothing) smoothingSection(d, *in.smoothing, *in.targets, dir);
  if (in.optimization) optimizationSection(d, *in.optimization);
  const std::string html = renderHtml(d, dir), md = renderMarkdown(d);
  writeFileAtomically(dir + "/report.html", [&](std::ostream& o) { o << html; });
  writeFileAtomically(dir + "/report.md", [&](std::ostream& o) { o << md; });
}

}  // namespace caustica
