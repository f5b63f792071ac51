#include "pipeline/serialize.h"

#include <cmath>
#include <filesystem>

#include "core/atomic_file.h"

namespace fs = std::filesystem;
using nlohmann::json;

namespace caustica {
namespace {

/// Per pattern name: value.
json byPattern(const std::vector<double>& v, const std::vector<Target>& targets) {
  json j = json::object();
  for (size_t k = 0; k < v.size() && k < targets.size(); ++k) j[targets[k].receiver.name] = v[k];
  return j;
}

json figureJson(const decltype(SolverFigure::value)& v) {
  return std::visit([](const auto& x) { return json(x); }, v);
}

json solverDetails(const DesignRecord& r) {
  const SolveResult& s = r.solve;
  json j = json::object();
  for (const SolverFigure& f : s.details) j[f.key] = figureJson(f.value);
  if (!s.moves.empty()) {
    json placed = json::array();
    for (size_t k = 0; k < s.moves.size(); ++k) {
      const PatternSpec& p = r.scene.patterns[k];
      placed.push_back({{"name", p.name},
                        {"dx_mm", s.moves[k].dx},
                        {"dy_mm", s.moves[k].dy},
                        {"dz_mm", s.moves[k].dz},
                        {"center", {p.center_x, p.center_y}},
                        {"distance", p.distance}});
    }
    j["receivers"] = placed;
    j["adjusted_scene"] = "scene_adjusted.json";
  }
  return j;
}

json heightsJson(const HeightComparison& h, const std::vector<Target>& targets) {
  json j = {{"used", h.used}, {"compared", h.compared}};
  for (const HeightModeSummary& m : h.modes)
    j[m.mode] = {{"wall_area_mm2", m.solid.wall_area},
                 {"max_step_mm", m.solid.max_step},
                 {"mean_step_mm", m.solid.mean_step},
                 {"flux_hitting_walls", m.flux_hitting_walls},
                 {"notches", m.solid.notches},
                 {"min_corner_z_mm", m.min_corner_z_mm},
                 {"closed_rel_l2", byPattern(m.closed_rel_l2, targets)}};
  return j;
}

json qualityJson(const TriangleQuality& q) {
  return {{"triangles", q.triangles},
          {"min_angle_deg", q.min_angle_deg},
          {"max_aspect_ratio", q.max_aspect_ratio}};
}

/// The builder's triangles against the planar regions re-cut by constrained Delaunay.
json triangulationJson(const RetriangulationStats& t) {
  return {{"planar_regions", t.regions},
          {"regions_kept_as_built", t.regions_kept},
          {"recut_used", t.used},
          {"as_built", qualityJson(t.before)},
          {"recut", qualityJson(t.after)}};
}

json stepJson(const StepSummary& s) {
  return {{"solids", s.solids}, {"shells", s.shells},         {"faces", s.faces},
          {"edges", s.edges},   {"volume_mm3", s.volume_mm3}, {"valid", s.valid},
          {"bytes", s.bytes},   {"seconds", s.seconds}};
}

json geometryJson(const DesignRecord& r) {
  const FacetField& f = r.facets;
  double mean_height = 0;
  for (double z : f.z0) mean_height += z / double(f.cells());
  const SolidStats& s = r.solid_stats;
  return {{"max_tilt_deg", maxTiltDeg(f)},
          {"heights", r.scene.object.heights},
          {"mean_facet_height_mm", mean_height},
          {"min_corner_z_mm", f.minCornerZ()},
          {"wall_area_mm2", s.wall_area},
          {"side_area_mm2", s.side_area},
          {"max_step_mm", s.max_step},
          {"mean_step_mm", s.mean_step},
          {"crossings", s.crossings},
          {"notches", s.notches},
          {"merge_mm", s.merge_mm},
          {"triangulation", triangulationJson(s.triangulation)}};
}

json exportsJson(const DesignRecord& r) {
  json j = json::object();
  for (const ExportedFile& e : r.exports) j[e.format] = e.path;
  if (r.step.written) j["step"] = "object.step";
  j["step_file"] = {{"written", r.step.written},
                    {"skipped", r.step.written ? json(nullptr) : json(r.step.skipped)},
                    {"summary", r.step.written ? stepJson(r.step.summary) : json(nullptr)},
                    {"stl_volume_mm3", r.check.volume_mm3}};
  const HeightmapInfo& hm = r.heightmap;
  j["heightmap"] = {{"png", "heightmap.png"},
                    {"exr", "heightmap.exr"},
                    {"scale", "heightmap.json"},
                    {"size_px", {hm.width, hm.height}},
                    {"pixel_mm", hm.pixel_mm}};
  return j;
}

json placementJson(const PlacementSummary& p) {
  const PlacementResult& a = p.annealing;
  json receivers = json::array();
  for (const PlacementSummary::Receiver& q : p.receivers)
    receivers.push_back({{"name", q.name},
                         {"dx_mm", q.move.dx},
                         {"dy_mm", q.move.dy},
                         {"dz_mm", q.move.dz},
                         {"scale", q.move.scale},
                         {"center", {q.center_x, q.center_y}},
                         {"distance", q.distance},
                         {"size", {q.size_w, q.size_h}}});
  return {{"annealing",
           {{"iterations", a.iterations},
            {"accepted", a.accepted},
            {"improved", a.improved},
            {"cells", {a.cells_x, a.cells_y}},
            {"cost_before", a.coarse_cost_before},
            {"cost_after", a.coarse_cost_after}}},
          {"full_resolution_cost", p.full_resolution_cost},
          {"kept", p.kept},
          {"receivers", receivers}};
}

json shapeJson(const ShapeSummary& s) {
  json trials = json::array();
  for (const auto& t : s.trials)
    trials.push_back({{"radius_px", t.radius_px},
                      {"amount", t.amount},
                      {"miss_floor", t.miss_floor},
                      {"cost", t.cost},
                      {"allowed", t.allowed}});
  return {{"needed", s.needed},
          {"missing_before", s.missing_before},
          {"missing_after", s.missing_after},
          {"max_radius_px", s.max_radius_px},
          {"radius_px", s.radius_px},
          {"amount", s.amount},
          {"miss_floor", s.miss_floor},
          {"extension_pixels", s.extension_pixels},
          {"evaluations", s.evaluations},
          {"max_miss_fraction", s.max_miss_fraction},
          {"dark_before", s.dark_before},
          {"dark_after", s.dark_after},
          {"trials", trials}};
}

}  // namespace

json toJson(const MeshCheck& m) {
  const Box3& b = m.bounds;
  return {{"vertices", m.vertices},
          {"triangles", m.triangles},
          {"valid_solid", m.validSolid()},
          {"problem", m.problem()},
          {"polygon_mesh", m.polygon_mesh},
          {"closed", m.closed},
          {"border_edges", m.border_edges},
          {"non_manifold_edges", m.non_manifold_edges},
          {"non_manifold_vertices", m.non_manifold_vertices},
          // 2-manifold as a polygon mesh: CGAL's counts after orienting a soup do not make it one.
          {"manifold", m.manifold && m.polygon_mesh},
          {"outward", m.outward},
          {"orientation", orientationOf(m)},
          {"self_intersections", m.self_intersections},
          {"self_intersections_capped", m.self_intersection_capped},
          {"degenerate_faces", m.degenerate_faces},
          {"components", m.components},
          {"analysed_after_orienting", m.analysed_after_orienting},
          {"volume_mm3", m.volume_mm3},
          {"area_mm2", m.area_mm2},
          {"bbox_min_mm", {b.lo.x, b.lo.y, b.lo.z}},
          {"bbox_max_mm", {b.hi.x, b.hi.y, b.hi.z}}};
}

json toJson(const StageResult& s, const std::vector<Target>& targets) {
  json j;
  j["name"] = s.name;
  j["seconds"] = s.seconds;
  j["traced"] = s.traced;
  if (s.trace_reused) j["trace_reused"] = true;
  j["patterns"] = json::array();
  for (size_t k = 0; k < s.patterns.size(); ++k) {
    const PatternMetrics& m = s.patterns[k];
    j["patterns"].push_back(
        {{"name", targets[k].receiver.name},
         {"rel_l2", m.rel_l2},
         {"rmse", m.rmse},
         {"psnr", m.psnr},
         {"ssim", m.ssim},
         {"efficiency", m.efficiency},
         {"noise_floor", std::isfinite(m.noise) ? json(m.noise) : json(nullptr)},
         {"leak", m.leak},
         {"dark_to_lit", m.dark_to_lit}});
  }
  if (s.traced) {
    const FluxBudget& b = s.budget;
    j["trace_seconds"] = s.trace_seconds;
    j["rays_per_cell"] = s.rays_per_cell;
    j["direct_light"] = s.direct_exact ? "exact" : s.direct_control ? "control variate" : "traced";
    if (s.direct_exact) j["direct_flux"] = s.direct_flux;
    if (s.direct_exact) j["exact_shadows"] = s.exact_shadows;
    j["paths"] = s.paths;
    j["segments"] = s.segments;
    j["flux"] = {{"incident", b.incident},
                 {"missed", b.missed},
                 {"entered", b.entered},
                 {"reflected_back", b.reflected_back},
                 {"forward", b.forward},
                 {"trapped", b.trapped},
                 {"negligible", b.negligible},
                 {"lost_in_glass", b.lost_in_glass},
                 {"wall_hits", b.wall_hits},
                 {"roulette", b.roulette},
                 {"landed", byPattern(b.landed, targets)}};
    if (b.absorbed > 0) j["flux"]["absorbed"] = b.absorbed;
    if (!s.light_budgets.empty()) {
      // Several lights: each one's own budget (landed: on its own patterns, in their order).
      j["flux_per_light"] = json::array();
      for (const FluxBudget& l : s.light_budgets)
        j["flux_per_light"].push_back({{"entered", l.entered},
                                       {"reflected_back", l.reflected_back},
                                       {"forward", l.forward},
                                       {"trapped", l.trapped},
                                       {"wall_hits", l.wall_hits},
                                       {"landed", l.landed}});
    }
  }
  return j;
}

json toJson(const OptimizationReport& o) {
  json j;
  j["steps"] = json::array();
  for (const OptimizationStep& s : o.steps) {
    json pats = json::array();
    for (const OptimizationStep::Pattern& p : s.patterns)
      pats.push_back({{"name", p.name},
                      {"model_rel_l2", p.model_rel_l2},
                      {"cost_term", p.cost_term},
                      {"traced_rel_l2", p.traced_rel_l2},
                      {"dark_fraction", p.dark_fraction},
                      {"missing_pixels", p.missing_pixels},
                      {"map", p.map}});
    j["steps"].push_back({{"name", s.name},
                          {"cost", s.cost},
                          {"seconds", s.seconds},
                          {"missing_pixels", s.missing_pixels},
                          {"patterns", pats}});
  }
  if (o.placement) {
    j["placement"] = placementJson(*o.placement);
    j["adjusted_scene"] = "scene_adjusted.json";
  }
  if (o.shape) j["shape"] = shapeJson(*o.shape);
  j["seconds"] = o.seconds;
  return j;
}

json toJson(const SmoothingReport& s, const std::vector<Target>& targets) {
  json j;
  j["tolerance"] = s.tolerance;
  j["table"] = json::array();
  for (const SmoothingRow& r : s.table)
    j["table"].push_back({{"amount", r.amount},
                          {"blend", r.blend},
                          {"rel_l2", byPattern(r.rel_l2, targets)},
                          {"ssim", byPattern(r.ssim, targets)},
                          {"max_slope_deg", r.max_slope_deg},
                          {"triangles", r.triangles},
                          {"within_tolerance", r.within_tolerance}});
  j["chosen_amount"] = s.chosen_amount ? json(*s.chosen_amount) : json(nullptr);
  if (s.mesh) j["mesh"] = toJson(*s.mesh);
  if (!s.files.empty()) {
    j["file"] = s.files.front().path;
    j["files"] = json::object();
    for (const ExportedFile& e : s.files) j["files"][e.format] = e.path;
  }
  j["plot"] = s.plot;
  return j;
}

json toJson(const FabricationReport& f) {
  json hist = json::array();
  for (const TiltBin& b : f.tilt_histogram)
    hist.push_back(
        {{"from_deg", b.from_deg}, {"to_deg", b.to_deg}, {"area_fraction", b.area_fraction}});
  json milling;
  if (f.milling)
    milling = {{"tool", "ball end, 3-axis from above"},
               {"tool_radius_mm", f.milling->tool_radius_mm},
               {"probe_pitch_mm", f.milling->probe_pitch_mm},
               {"milling_pitch_mm", f.milling->milling_pitch_mm},
               {"uncut_area_fraction", f.milling->uncut_area_fraction},
               {"max_uncut_depth_mm", f.milling->max_uncut_depth_mm},
               {"note", f.milling->note}};
  return {{"min_thickness_mm", f.min_thickness_mm ? json(*f.min_thickness_mm) : json(nullptr)},
          {"max_step_mm", f.max_step_mm},
          {"mean_step_mm", f.mean_step_mm},
          {"front_area_mm2", f.front_area_mm2},
          {"wall_area_mm2", f.wall_area_mm2},
          {"wall_area_fraction", f.wall_area_fraction},
          {"critical_angle_deg", f.critical_angle_deg},
          {"front_beyond_critical_fraction", f.front_beyond_critical_fraction},
          {"tilt_histogram", hist},
          {"min_triangle_angle_deg", f.min_triangle_angle_deg},
          {"max_aspect_ratio", f.max_aspect_ratio},
          {"zero_area_triangles", f.zero_area_triangles},
          {"heightfield", f.heightfield},
          {"probes",
           {{"grid", f.probe_grid},
            {"hit", f.probes_hit},
            {"not_two_crossings", f.probes_not_two_crossings}}},
          {"milling", milling},
          {"print",
           {{"layer_height_mm", f.layer_height_mm},
            {"flat_front_fraction",
             f.flat_in_print_fraction ? json(*f.flat_in_print_fraction) : json(nullptr)},
            {"layer_for_5_percent_mm",
             f.layer_for_5_percent_mm ? json(*f.layer_for_5_percent_mm) : json(nullptr)}}},
          {"notes", f.notes}};
}

json toJson(const MillingStudy& m) {
  json rows = json::array();
  for (const MillingRow& r : m.rows)
    rows.push_back({{"radius_mm", r.radius_mm},
                    {"rel_l2", r.rel_l2},
                    {"increase", r.increase},
                    {"cut_fraction", r.cut_fraction},
                    {"within_tolerance", r.within_tolerance},
                    {"sub_facets", r.sub_facets},
                    {"graded", r.graded}});
  return {{"tool", "ball end, 3-axis from above"},
          {"tolerance", m.tolerance},
          {"pitch_mm", m.pitch_mm},
          {"samples_per_cell", m.samples_per_cell},
          {"largest_radius_mm", m.limit.radius_mm},
          {"increase_at_largest", m.limit.error_increase},
          {"rows", rows},
          {"stl", m.stl},
          {"plot", m.plot},
          {"seconds", m.seconds}};
}

json processJson(const ProcessVerdict& p) {
  json reasons = json::array();
  for (const Reason& r : p.reasons) reasons.push_back({{"ok", r.ok}, {"text", r.text}});
  return {{"ready", p.ready}, {"reasons", reasons}};
}

json toJson(const Verdict& v) {
  return {{"summary", v.summary}, {"mill", processJson(v.mill)}, {"print", processJson(v.print)}};
}

json toJson(const MaterialReport& m) {
  return {{"material", m.material},
          {"density_g_cm3", m.density_g_cm3},
          {"volume_mm3", m.volume_mm3},
          {"mass_g", m.mass_g},
          {"size_mm", {m.size_mm.x, m.size_mm.y, m.size_mm.z}},
          {"stock_mm", {m.stock_mm.x, m.stock_mm.y, m.stock_mm.z}}};
}

json toJson(const SourceBlur& b) {
  return {{"pattern", b.pattern},
          {"light", b.light},
          {"blur_mm", b.blur_mm},
          {"pixel_mm", b.pixel_mm},
          {"cell_beam_mm", b.cell_mm},
          {"resolvable_cells",
           std::isfinite(b.resolvable_cells) ? json(b.resolvable_cells) : json(nullptr)}};
}

json toJson(const PatternPair& p, const Scene& scene) {
  return {{"near", scene.patterns[p.near].name},
          {"far", scene.patterns[p.far].name},
          {"lambda", p.lambda},
          {"object_spread_mm", p.object_mm},
          {"near_spread_mm", p.near_mm},
          {"far_spread_mm", p.far_mm},
          {"near_spread_allowed_mm", {p.near_min_mm, p.near_max_mm}},
          {"object_spread_needed_mm",
           {p.objectNeededMinMm(),
            std::isfinite(p.objectNeededMaxMm()) ? json(p.objectNeededMaxMm()) : json(nullptr)}},
          {"centroid_offset_mm", p.centroid_offset_mm},
          {"shortfall", p.shortfall()}};
}

json sourceBlurJson(const std::vector<SourceBlur>& blur) {
  json j = json::array();
  for (const SourceBlur& b : blur) j.push_back(toJson(b));
  return j;
}

json metricsJson(const DesignRecord& r) {
  const ObjectSpec& obj = r.scene.object;
  json j;
  j["solver"] = r.scene.solver.name;
  const json details = solverDetails(r);
  if (!details.empty()) j["solver_details"] = details;
  j["seed"] = r.scene.solver.seed;
  j["cells"] = {obj.nx, obj.ny};
  j["seconds_total"] = r.seconds_total;
  j["profile"] = json::array();
  for (const ProfileStep& p : r.profile)
    j["profile"].push_back({{"step", p.step}, {"seconds", p.seconds}});
  j["warnings"] = r.warnings;
  j["missing_cells"] = r.solve.field.missing;
  j["unreachable_cells"] = r.solve.field.unreachable;
  j["candidates"] = r.grid.nu * size_t(r.grid.nv);
  j["source_blur"] = sourceBlurJson(r.source_blur);
  j["pattern_pairs"] = json::array();
  for (const PatternPair& p : r.pattern_pairs) j["pattern_pairs"].push_back(toJson(p, r.scene));
  j["stages"] = json::array();
  for (const StageResult& s : r.stages) j["stages"].push_back(toJson(s, r.targets));
  j["mesh"] = toJson(r.check);
  j["geometry"] = geometryJson(r);
  j["heights"] = heightsJson(r.heights, r.targets);
  if (r.solve.optimization) j["optimization"] = toJson(*r.solve.optimization);
  if (r.smoothing) j["smoothing"] = toJson(*r.smoothing, r.targets);
  j["exports"] = exportsJson(r);
  j["milling_study"] = r.milling ? toJson(*r.milling) : json({{"skipped", r.milling_skipped}});
  j["surface_accuracy"] = toJson(r.precision);
  j["scene"] = json::parse(sceneToJson(r.scene, fs::absolute(r.scene_path).parent_path().string()));
  return j;
}

json toJson(const PrecisionReport& p) {
  json patterns = json::array();
  for (const PatternPrecision& q : p.patterns)
    patterns.push_back({{"pattern", q.pattern},
                        {"pixel_mm", q.pixel_mm},
                        {"beam_shift_px_per_um", q.px_per_um},
                        {"height_error_um_for_tenth_px", q.um_for_tenth_px},
                        {"float32_beam_shift_px", q.float32_px}});
  json study = {{"skipped", p.study_skipped}};
  if (p.study) {
    json rows = json::array();
    for (const FormErrorRow& r : p.study->rows)
      rows.push_back({{"sigma_nm", r.sigma_nm},
                      {"rel_l2_increase", r.increase},
                      {"within_tolerance", r.within}});
    study = {{"tolerance", p.study->tolerance},
             {"largest_sigma_nm", p.study->largest_sigma_nm},
             {"seed", p.study->seed},
             {"largest_tried_nm", p.study->cap_nm},
             {"stopped", p.study->stopped.empty() ? json(nullptr) : json(p.study->stopped)},
             {"what",
              "every facet tilted at random, the height across it along x and along y "
              "normal with standard deviation sigma; the open facets traced with the "
              "facets stage's rays; the worst pattern's rel_l2 increase over that stage"},
             {"rows", rows}};
  }
  return {{"facet_mm", p.facet_mm},
          {"form_error_study", study},
          {"highest_mm", p.highest_mm},
          {"float32_step_nm", p.float32_step_nm},
          {"what",
           "beam shift per micrometre of height error across one facet (the facet "
           "where it is largest), the height error that moves a beam by a tenth of a "
           "pixel, and the shift that one float32 step across a facet makes"},
          {"patterns", patterns}};
}

json reportJson(const ReportInput& in) {
  json j;
  j["title"] = in.title;
  j["verdict"] = toJson(in.mesh.verdict);
  j["material"] = toJson(in.mesh.material);
  j["sides"] = in.surface == Surface::Mirror ? "take no part" : in.black_sides ? "black" : "clear";
  j["images"] = {{"preview", in.solid ? json("preview.png") : json(nullptr)},
                 {"setup_sheet", in.scene ? json("setup.svg") : json(nullptr)}};
  if (in.solid_stats) {
    j["triangulation"] = triangulationJson(in.solid_stats->triangulation);
    j["triangulation"]["merge_mm"] = in.solid_stats->merge_mm;
  }
  if (in.milling) j["milling_study"] = toJson(*in.milling);
  if (in.precision) j["surface_accuracy"] = toJson(*in.precision);
  if (in.step)
    j["step"] = {{"written", in.step->written},
                 {"skipped", in.step->written ? json(nullptr) : json(in.step->skipped)},
                 {"summary", in.step->written ? stepJson(in.step->summary) : json(nullptr)}};
  j["mesh"] = toJson(in.mesh.check);
  j["fabrication"] = toJson(in.mesh.fabrication);
  j["fidelity"] = json::array();
  for (const StageResult* s : in.stages) j["fidelity"].push_back(toJson(*s, *in.targets));
  if (in.source_blur) j["source_blur"] = sourceBlurJson(*in.source_blur);
  if (in.pattern_pairs && in.scene) {
    j["pattern_pairs"] = json::array();
    for (const PatternPair& p : *in.pattern_pairs)
      j["pattern_pairs"].push_back(toJson(p, *in.scene));
  }
  if (in.smoothing) j["smoothing"] = toJson(*in.smoothing, *in.targets);
  if (in.optimization) j["optimization"] = toJson(*in.optimization);
  return j;
}

void writeJson(const std::string& path, const json& j) {
  writeFileAtomically(path, [&](std::ostream& out) { out << j.dump(2) << '\n'; });
}

}  // namespace caustica
