// caustica design: scene -> targets -> joint-pmf directions -> facets -> closed solid -> STL,
// with every stage re-traced by the Embree tracer and measured against the targets.
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <sstream>

#include "core/atomic_file.h"
#include "core/error.h"
#include "examples/examples.h"
#include "export/export.h"
#include "geometry/facets.h"
#include "geometry/heights.h"
#include "meshio/mesh_io.h"
#include "optics/optics.h"
#include "pipeline/jobs.h"
#include "report/report.h"
#include "solver/candidates.h"
#include "solver/fast_model.h"
#include "solver/joint_pmf.h"
#include "solver/lbfgs_solver.h"
#include "solver/optimize.h"

namespace fs = std::filesystem;

namespace caustica {
namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

/// Refuses a design that would not fit in memory, before allocating anything big. The
/// estimate is per cell (solid, CGAL's copy, Embree's BVH, traced images), measured on the
/// 256 x 256 default scene (~10 KB per cell peak) with a margin.
void checkMemory(const Scene& scene) {
  constexpr double kBytesPerCell = 12e3, kBytesPerPixel = 64;
  const ObjectSpec& o = scene.object;
  double bytes = double(o.nx) * o.ny * kBytesPerCell;
  for (size_t k = 0; k < scene.patterns.size(); ++k) {
    const Receiver r = receiverFor(scene, k);
    bytes += double(r.res_x) * r.res_y * kBytesPerPixel;
  }
  const double physical = double(::sysconf(_SC_PHYS_PAGES)) * double(::sysconf(_SC_PAGE_SIZE));
  const double allowed = 0.8 * physical;
  if (bytes > allowed) {
    char msg[256];
    std::snprintf(msg, sizeof msg,
                  ": object.cells: [%d, %d] needs an estimated %.1f GiB, more than the %.1f GiB "
                  "allowed (80%% of this machine's memory); use fewer cells",
                  o.nx, o.ny, bytes / 1073741824.0, allowed / 1073741824.0);
    throw InputError(scene.path + msg);
  }
}

/// The closed solid over `facets`, rounded to float32 (what the STL stores) and checked by CGAL.
TriMesh closedSolid(const FacetField& facets, SolidStats& stats, MeshCheck& check) {
  TriMesh solid = buildSolid(facets, {}, &stats);
  roundToFloat(solid);
  weldExact(solid);
  const auto t0 = Clock::now();
  check = checkMesh(solid);
  check.seconds = since(t0);
  if (!check.validSolid())
    throw InternalError("the closed solid failed its CGAL check (" + check.problem() +
                        "); nothing was written");
  return solid;
}

FacetField facetsForMode(const std::string& mode, const Scene& scene, const DirectionGrid& grid,
                         std::vector<Vec3> dirs, const std::vector<Receiver>& receivers) {
  const ObjectSpec& obj = scene.object;
  FacetField f = facetsFromDirections(obj, grid.d_in, dirs, scene.referenceZ());
  if (mode == "integrated") {
    HeightOptions ho;
    ho.min_thickness = obj.min_thickness;
    ho.max_tilt_deg = obj.max_tilt_deg;
    integrateAndReaim(f, dirs, grid.d_in, obj.ior, scene.referenceZ(), receivers, ho);
  }
  return f;
}

/// Whether two meshes hold the same triangles, corner for corner, bit for bit.
bool sameTriangles(const TriMesh& a, const TriMesh& b) {
  if (a.triangles.size() != b.triangles.size()) return false;
  for (size_t t = 0; t < a.triangles.size(); ++t)
    for (int k = 0; k < 3; ++k) {
      const Vec3& p = a.vertices[a.triangles[t][k]];
      const Vec3& q = b.vertices[b.triangles[t][k]];
      if (p.x != q.x || p.y != q.y || p.z != q.z) return false;
    }
  return true;
}

/// Above this many cells the comparison of the two height modes (a second solid, CGAL check
/// and trace) is left out unless asked for.
constexpr size_t kCompareHeightsCells = 128 * 128;

}  // namespace

DesignResult runDesign(const DesignOptions& opts, std::ostream& log) {
  const auto t_start = Clock::now();
  DesignResult res;

  std::string scene_path = opts.scene;
  res.out_dir = opts.out_dir;
  if (res.out_dir.empty())
    res.out_dir =
        scene_path.empty() ? "out/default" : "out/" + fs::path(scene_path).stem().string();
  ensureDirectory(res.out_dir);
  if (scene_path.empty()) {
    scene_path = writeExample("default", res.out_dir + "/scene");
    log << "scene: bundled default, written to " << scene_path << "\n";
  }
  Scene scene = loadScene(scene_path);
  if (opts.solver) scene.solver.name = *opts.solver;
  if (scene.solver.name != "joint-pmf" && scene.solver.name != "lbfgs")
    throw InputError("--solver: '" + scene.solver.name + "' is not allowed: joint-pmf or lbfgs");
  if (opts.seed) scene.solver.seed = *opts.seed;
  if (opts.mode) {
    if (*opts.mode != "sample" && *opts.mode != "mode")
      throw InputError("--mode: '" + *opts.mode + "' is not allowed: sample or mode");
    scene.solver.mode = *opts.mode;
  }
  if (opts.optimize) {
    const std::string& o = *opts.optimize;
    if (o != "none" && o != "placement" && o != "shape" && o != "both")
      throw InputError("--optimize: '" + o + "' is not allowed: none, placement, shape or both");
    scene.optimize.placement.enabled = o == "placement" || o == "both";
    scene.optimize.shape.enabled = o == "shape" || o == "both";
  }
  checkMemory(scene);
  std::vector<Target> targets = loadTargets(scene);
  const ObjectSpec& obj = scene.object;
  log << "object " << obj.width << " x " << obj.height << " mm, " << obj.nx << " x " << obj.ny
      << " cells, " << targets.size() << " patterns\n";
  JointPmfOptions jo;
  jo.sample = scene.solver.mode == "sample";
  jo.seed = scene.solver.seed;

  // The seed's two-step optimisation (on request): moves the receivers, extends the regions.
  auto t0 = Clock::now();
  std::optional<DirectionField> optimized;
  nlohmann::json optimization_json;
  const bool optimizing = scene.optimize.placement.enabled || scene.optimize.shape.enabled;
  if (optimizing && scene.solver.name != "joint-pmf" && !opts.solver &&
      (opts.optimize || !scene.solver.name_given)) {
    // The seed's optimisation asked for (on the command line, or in a scene that names no
    // solver): it runs on the seed's solver.
    scene.solver.name = "joint-pmf";
    log << "[optimize] the seed's two-step optimisation: solving with joint-pmf\n";
  }
  if (scene.solver.place_receivers && scene.solver.name != "lbfgs")
    throw InputError(scene.path +
                     ": solver.placement: the receivers move with the lbfgs solver, not '" +
                     scene.solver.name + "'; joint-pmf moves them with optimize.placement");
  if (optimizing && scene.solver.name != "joint-pmf")
    throw InputError(
        scene.path +
        ": optimize: the seed's two-step optimisation works with the joint-pmf solver, not '" +
        scene.solver.name + "'; use --optimize none or --solver joint-pmf");
  if (optimizing) {
    OptimizationResult opt = runOptimization(scene, targets, jo, res.out_dir, log);
    scene = std::move(opt.scene);
    targets = std::move(opt.targets);
    optimized = std::move(opt.field);
    optimization_json = std::move(opt.json);
    optimization_json["seconds"] = since(t0);
  }
  std::vector<Receiver> receivers;
  for (const Target& t : targets) receivers.push_back(t.receiver);
  nlohmann::json warnings = nlohmann::json::array();
  {
    // Patterns the light cannot reach within the tilt limit: an error when none of the
    // rectangle can be lit, a warning when part of it cannot.
    const std::vector<double> reach = reachableFraction(scene, receivers);
    for (size_t k = 0; k < reach.size(); ++k) {
      const PatternSpec& p = scene.patterns[k];
      const std::string who = "patterns[" + std::to_string(k) + "] ('" + p.name + "')";
      char pct[32];
      std::snprintf(pct, sizeof pct, "%.1f%%", 100 * reach[k]);
      if (reach[k] == 0)
        throw InputError(
            scene.path + ": " + who + ": no facet tilted at most object.max_tilt_deg (" +
            std::to_string(obj.max_tilt_deg) + " degrees) can throw light into its rectangle at " +
            std::to_string(p.distance) +
            " mm; use a larger max_tilt_deg, or move the pattern towards the axis");
      if (reach[k] < 0.999) {
        const std::string w =
            who + ": only " + pct +
            " of its rectangle can receive light within object.max_tilt_deg; the rest stays dark";
        log << "warning: " << w << "\n";
        warnings.push_back(w);
      }
    }
  }

  // Solve.
  DirectionGrid grid = buildCandidates(scene, receivers);
  DirectionField dirs;
  nlohmann::json solver_json;
  if (scene.solver.name == "lbfgs") {
    log << "[solve] lbfgs (coarse to fine, " << scene.solver.iterations
        << " iterations per level)\n";
    LbfgsOptions lo;
    lo.iterations = scene.solver.iterations;
    lo.smoothness = scene.solver.smoothness;
    lo.guide_smoothness = scene.solver.guide_smoothness;
    lo.place_receivers = scene.solver.place_receivers;
    lo.max_shift = scene.solver.max_shift;
    lo.max_distance_change = scene.solver.max_distance_change;
    LbfgsReport rep;
    dirs = solveLbfgs(scene, targets, lo, &rep);
    log << "        " << rep.evaluations << " loss evaluations, " << since(t0) << " s\n";
    solver_json = {{"loss_per_level", rep.loss_per_level},
                   {"evaluations", rep.evaluations},
                   {"max_deflection_tan", rep.max_deflection_tan}};
    if (lo.place_receivers) {
      // The solver moved the receivers: every later stage uses them, and the scene with
      // them says where the screens go.
      std::vector<Placement> moves;
      for (const auto& m : rep.receiver_moves) moves.push_back({m[0], m[1], m[2], 1.0});
      scene = placedScene(scene, moves);
      targets = placedTargets(targets, scene);
      receivers.clear();
      for (const Target& t : targets) receivers.push_back(t.receiver);
      grid = buildCandidates(scene, receivers);
      nlohmann::json placed = nlohmann::json::array();
      for (size_t k = 0; k < moves.size(); ++k) {
        const PatternSpec& p = scene.patterns[k];
        placed.push_back({{"name", p.name},
                          {"dx_mm", moves[k].dx},
                          {"dy_mm", moves[k].dy},
                          {"dz_mm", moves[k].dz},
                          {"center", {p.center_x, p.center_y}},
                          {"distance", p.distance}});
        log << "        " << p.name << " moved by (" << moves[k].dx << ", " << moves[k].dy
            << ") mm, distance " << p.distance << " mm (" << (moves[k].dz >= 0 ? "+" : "")
            << moves[k].dz << ")\n";
      }
      solver_json["receivers"] = placed;
      solver_json["adjusted_scene"] = "scene_adjusted.json";
      Scene adjusted = scene;
      adjusted.solver.place_receivers = false;  // they are where they go now
      const std::string text = sceneToJson(adjusted, fs::absolute(res.out_dir).string());
      writeFileAtomically(res.out_dir + "/scene_adjusted.json",
                          [&](std::ostream& o) { o << text; });
    }
  } else {
    log << "[solve] joint-pmf (" << scene.solver.mode << ", seed " << scene.solver.seed << ")\n";
    dirs = optimized ? *optimized : solveJointPmf(scene, targets, grid, jo);
  }
  res.missing_cells = dirs.missing;
  res.unreachable_cells = dirs.unreachable;
  const double direction_seconds = since(t0);
  FacetField facets = facetsForMode(obj.heights, scene, grid, dirs.dirs, receivers);
  const double solve_seconds = since(t0);
  log << "        facet heights (" << obj.heights << "): " << solve_seconds - direction_seconds
      << " s\n";
  log << "        " << grid.nu * size_t(grid.nv) << " candidate directions, " << dirs.missing
      << " missing cells (" << dirs.unreachable << " unreachable), " << solve_seconds << " s\n";
  if (obj.heights == "integrated" && facets.minCornerZ() > 0) {
    double mean = 0;
    for (double z : facets.z0) mean += z / double(facets.cells());
    if (mean > scene.referenceZ() + 1e-9)
      log << "        integrated heights: facets lifted by " << mean - scene.referenceZ()
          << " mm on average to keep object.min_thickness\n";
  }
  if (facets.minCornerZ() < obj.min_thickness) {
    const double need = scene.referenceZ() - facets.minCornerZ() + obj.min_thickness;
    throw InputError(scene.path + ": object.thickness: " + std::to_string(obj.thickness) +
                     " mm is too thin: the steepest facets dip to " +
                     std::to_string(facets.minCornerZ()) + " mm, under object.min_thickness (" +
                     std::to_string(obj.min_thickness) + " mm); use at least " +
                     std::to_string(need) + " mm, or a smaller max_tilt_deg or cells");
  }

  std::vector<Vec3> facet_dirs(facets.cells());  // the directions the facets now produce
  for (size_t c = 0; c < facets.cells(); ++c) {
    const Vec3 n = normalize(Vec3{-facets.a[c], -facets.b[c], 1.0});
    facet_dirs[c] = refract(grid.d_in, -n, obj.ior, 1.0).value_or(grid.d_in);
  }
  StageResult model =
      evaluateModel("model", fastModel(facets, facet_dirs, grid.d_in, obj.ior, receivers), targets);
  model.seconds = solve_seconds;
  res.stages.push_back(std::move(model));

  // Facets alone, lit from inside the glass.
  t0 = Clock::now();
  log << "[facets] tracing the open facet sheet\n";
  {
    const TriMesh sheet = facetSheet(facets);
    Tracer tracer(sheet);
    StageResult s = evaluateTrace(
        "facets",
        tracer.trace(receivers, traceOptionsFor(scene, true, opts.progress ? &log : nullptr)),
        targets);
    s.seconds = since(t0);
    res.stages.push_back(std::move(s));
  }

  // The closed solid, rounded to the float32 an STL stores, checked by CGAL before writing.
  t0 = Clock::now();
  log << "[closed] building walls, checking with CGAL\n";
  const TriMesh solid = closedSolid(facets, res.solid, res.mesh);
  log << "        " << solid.triangles.size() << " triangles, built and checked in " << since(t0)
      << " s\n";
  {
    Tracer tracer(solid);
    StageResult s = evaluateTrace(
        "closed",
        tracer.trace(receivers, traceOptionsFor(scene, false, opts.progress ? &log : nullptr)),
        targets);
    s.seconds = since(t0);
    res.stages.push_back(std::move(s));
  }

  // The STL as written, read back and re-traced.
  t0 = Clock::now();
  const std::string stl_path = res.out_dir + "/object.stl";
  log << "[stl] writing " << stl_path << " and re-tracing it\n";
  writeStl(stl_path, solid, opts.ascii_stl);
  // The read-back check and the fabrication exports of the same solid (OBJ, PLY, 3MF, and the
  // front surface as a heightmap) share nothing: they run at once, each writer sequential.
  log << "[export] OBJ, PLY, 3MF, heightmap\n";
  HeightmapInfo hm;
  tbb::parallel_invoke(
      [&] {
        const TriMesh back = readMesh(stl_path);
        if (sameTriangles(back, solid)) {
          // The file holds exactly the triangles just traced (the solid is already in float32):
          // the closed stage's trace is the STL's.
          StageResult s = res.stages.back();
          s.name = "stl";
          s.seconds = since(t0);
          s.trace_reused = true;
          res.stages.push_back(std::move(s));
        } else {
          Tracer tracer(back);
          StageResult s = evaluateTrace(
              "stl",
              tracer.trace(receivers,
                           traceOptionsFor(scene, false, opts.progress ? &log : nullptr)),
              targets);
          s.seconds = since(t0);
          res.stages.push_back(std::move(s));
        }
      },
      [&] { writeObj(res.out_dir + "/object.obj", solid); },
      [&] { writePly(res.out_dir + "/object.ply", solid); },
      [&] { write3mf(res.out_dir + "/object.3mf", solid, "caustica caustic object"); },
      [&] { hm = writeHeightmap(res.out_dir + "/heightmap", facets, 4); });

  // Smoothing under the fidelity constraint (on request).
  nlohmann::json smoothing_json;
  if (opts.smooth || scene.mesh.smooth) {
    const std::vector<PatternMetrics> faceted = res.stages.back().patterns;  // the STL stage
    SmoothingResult sr =
        runSmoothing(facets, scene, targets, faceted, res.out_dir, opts.ascii_stl, log);
    smoothing_json = std::move(sr.json);
    if (sr.stage) res.stages.push_back(std::move(*sr.stage));
  }

  // The other height mode, closed and traced, for the comparison in metrics.json.
  nlohmann::json heights_json;
  heights_json["used"] = obj.heights;
  if (facets.cells() > kCompareHeightsCells && !opts.compare_heights) {
    heights_json["compared"] = false;
    log << "[heights] not comparing height modes above " << kCompareHeightsCells
        << " cells (--compare-heights does)\n";
  } else {
    const std::string other = obj.heights == "equal" ? "integrated" : "equal";
    log << "[heights] comparing with '" << other << "' heights\n";
    SolidStats other_stats;
    MeshCheck other_check;
    const FacetField other_facets = facetsForMode(other, scene, grid, dirs.dirs, receivers);
    const TriMesh other_solid = closedSolid(other_facets, other_stats, other_check);
    Tracer tracer(other_solid);
    const StageResult other_stage =
        evaluateTrace("closed", tracer.trace(receivers, traceOptionsFor(scene, false)), targets);
    auto mode_json = [&](const SolidStats& st, const StageResult& stage, const FacetField& f) {
      nlohmann::json pats = nlohmann::json::object();
      for (size_t k = 0; k < targets.size(); ++k)
        pats[targets[k].receiver.name] = stage.patterns[k].rel_l2;
      return nlohmann::json{
          {"wall_area_mm2", st.wall_area}, {"max_step_mm", st.max_step},
          {"mean_step_mm", st.mean_step},  {"flux_hitting_walls", stage.budget.wall_hits},
          {"notches", st.notches},         {"min_corner_z_mm", f.minCornerZ()},
          {"closed_rel_l2", pats}};
    };
    heights_json["compared"] = true;
    heights_json[obj.heights] = mode_json(res.solid, res.stages[2], facets);
    heights_json[other] = mode_json(other_stats, other_stage, other_facets);
  }

  // Images and metrics.
  // One task per folder: the PNG and EXR writers are sequential.
  tbb::parallel_for(size_t(0), res.stages.size() + 1, [&](size_t i) {
    if (i == res.stages.size())
      writeTargetImages(res.out_dir + "/targets", targets);
    else
      writeStageImages(res.out_dir + "/" + res.stages[i].name, res.stages[i], targets);
  });
  res.seconds_total = since(t_start);

  nlohmann::json j;
  j["solver"] = scene.solver.name;
  if (!solver_json.is_null()) j["solver_details"] = solver_json;
  j["solver_mode"] = scene.solver.mode;
  j["seed"] = scene.solver.seed;
  j["cells"] = {obj.nx, obj.ny};
  j["seconds_total"] = res.seconds_total;
  j["warnings"] = warnings;
  j["missing_cells"] = res.missing_cells;
  j["unreachable_cells"] = res.unreachable_cells;
  j["candidates"] = grid.nu * size_t(grid.nv);
  j["stages"] = nlohmann::json::array();
  for (const StageResult& s : res.stages) j["stages"].push_back(stageJson(s, targets));
  j["mesh"] = meshJson(res.mesh);
  double mean_height = 0;
  for (double z : facets.z0) mean_height += z / double(facets.cells());
  j["geometry"] = {{"max_tilt_deg", maxTiltDeg(facets)},   {"heights", obj.heights},
                   {"mean_facet_height_mm", mean_height},  {"min_corner_z_mm", facets.minCornerZ()},
                   {"wall_area_mm2", res.solid.wall_area}, {"side_area_mm2", res.solid.side_area},
                   {"max_step_mm", res.solid.max_step},    {"mean_step_mm", res.solid.mean_step},
                   {"crossings", res.solid.crossings},     {"notches", res.solid.notches}};
  j["heights"] = heights_json;
  if (!optimization_json.is_null()) j["optimization"] = optimization_json;
  if (!smoothing_json.is_null()) j["smoothing"] = smoothing_json;
  j["exports"] = {{"stl", "object.stl"},
                  {"obj", "object.obj"},
                  {"ply", "object.ply"},
                  {"3mf", "object.3mf"},
                  {"heightmap",
                   {{"png", "heightmap.png"},
                    {"exr", "heightmap.exr"},
                    {"scale", "heightmap.json"},
                    {"size_px", {hm.width, hm.height}},
                    {"pixel_mm", hm.pixel_mm}}}};
  j["scene"] =
      nlohmann::json::parse(sceneToJson(scene, fs::absolute(scene_path).parent_path().string()));
  writeJson(res.out_dir + "/metrics.json", j);

  // The quality report of what was written, with every stage's fidelity.
  {
    ReportOptions ro;
    ro.ior = obj.ior;
    ro.tool_radius_mm = opts.tool_radius_mm;
    ro.check = &res.mesh;  // the check closedSolid made of this solid
    std::vector<FidelityStage> fidelity;
    for (const StageResult& s : res.stages) {
      FidelityStage fs{stageJson(s, targets), {}};
      for (const Target& t : targets)
        fs.images.push_back({"targets/" + t.receiver.name + "_target.png",
                             s.name + "/" + t.receiver.name + "_render.png",
                             s.name + "/" + t.receiver.name + "_error.png"});
      fidelity.push_back(fs);
    }
    nlohmann::json mf = analyseMesh(solid, ro);
    if (!smoothing_json.is_null()) mf["smoothing"] = smoothing_json;
    if (!optimization_json.is_null()) mf["optimization"] = optimization_json;
    writeReport(res.out_dir, "caustica design: " + scene_path, mf, fidelity);
  }

  log << "\n" << formatStageTable(res.stages, targets);
  log << "mesh: " << res.mesh.triangles
      << " triangles, closed, 2-manifold, outward, no self-intersections, "
      << "volume " << res.mesh.volume_mm3 << " mm^3\n";
  log << "wrote " << stl_path << " and " << res.out_dir << "/metrics.json in " << res.seconds_total
      << " s\n";
  return res;
}

}  // namespace caustica
