// caustica design: scene -> targets -> directions (a registered solver) -> facets -> closed
// solid -> exports, with every stage re-traced by the Embree tracer and measured against the
// targets. runDesign at the bottom reads as the list of stages; each fills the DesignRecord.
#include <tbb/parallel_for.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <functional>
#include <limits>
#include <sstream>

#include "core/atomic_file.h"
#include "core/error.h"
#include "examples/examples.h"
#include "geometry/heights.h"
#include "geometry/outline_clip.h"
#include "image/image_library.h"
#include "image/outline_mask.h"
#include "meshio/mesh_io.h"
#include "optics/optics.h"
#include "pipeline/form_study.h"
#include "pipeline/jobs.h"
#include "pipeline/milling_study.h"
#include "pipeline/report_content.h"
#include "pipeline/serialize.h"
#include "pipeline/smoothing.h"
#include "solver/fast_model.h"
#include "solver/optimize.h"
#include "solver/registry.h"

namespace fs = std::filesystem;

namespace caustica {
namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

/// Runs `f`, adding its seconds to the record's profile as `step`.
/// Runs every task at once and rethrows the first task's exception in the list's order,
/// whichever failed first in time: the same error for the same input.
void invokeAll(const std::vector<std::function<void()>>& tasks) {
  std::vector<std::exception_ptr> failed(tasks.size());
  tbb::parallel_for(size_t(0), tasks.size(), [&](size_t i) {
    try {
      tasks[i]();
    } catch (...) {
      failed[i] = std::current_exception();
    }
  });
  for (const std::exception_ptr& e : failed)
    if (e) std::rethrow_exception(e);
}

template <class F>
void timed(DesignRecord& r, const char* step, F&& f) {
  const auto t0 = Clock::now();
  f();
  r.profile.push_back({step, since(t0)});
}

/// Above this many cells the comparison of the two height modes (a second solid, CGAL check
/// and trace) is left out unless asked for.
constexpr size_t kCompareHeightsCells = 128 * 128;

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

/// The command line's overrides of the scene, and the solver the requested steps need.
void applyOverrides(const DesignOptions& opts, Scene& scene, std::ostream& log) {
  const SolverCatalog& solvers = solverCatalog();
  if (opts.solver && *opts.solver != scene.solver.name) {
    findSolver(*opts.solver, "--solver");
    if (scene.solver.name_given)
      log << "note: --solver " << *opts.solver << ": the scene's settings for " << scene.solver.name
          << " do not apply; " << *opts.solver << "'s defaults do\n";
    setSolver(scene, solvers, *opts.solver);
  }
  if (opts.optimize) {
    const std::string& o = *opts.optimize;
    if (o != "none" && o != "placement" && o != "shape" && o != "both")
      throw InputError("--optimize: '" + o + "' is not allowed: none, placement, shape or both");
    scene.optimize.placement.enabled = o == "placement" || o == "both";
    scene.optimize.shape.enabled = o == "shape" || o == "both";
  }
  const bool optimizing = scene.optimize.placement.enabled || scene.optimize.shape.enabled;
  if (optimizing && !findSolver(scene.solver.name).optimizes) {
    // The seed's optimisation asked for on the command line, or in a scene that names no
    // solver: it runs on the solver that implements it.
    std::string optimizer;
    for (const SolverEntry& e : solverRegistry())
      if (e.optimizes && optimizer.empty()) optimizer = e.name;
    if (opts.solver || !(opts.optimize || !scene.solver.name_given))
      throw InputError(scene.path + ": optimize: the seed's two-step optimisation works with the " +
                       optimizer + " solver, not '" + scene.solver.name +
                       "'; use --optimize none or --solver " + optimizer);
    setSolver(scene, solvers, optimizer);
    log << "[optimize] the seed's two-step optimisation: solving with " << optimizer << "\n";
  }
  if (opts.seed) scene.solver.seed = *opts.seed;
  for (const auto& [field, value] : opts.solver_settings)
    overrideSolverSetting(scene, solvers, field, value, "--" + field);
}

/// A polygon outline must be simple (CGAL decides) and overlap the object.
void checkOutline(const Scene& scene) {
  const ObjectSpec& o = scene.object;
  if (o.outline.kind == Outline::Kind::Rectangle) return;
  std::string why;
  if (o.outline.kind == Outline::Kind::Polygon && !polygonIsSimple(o.outline.points, &why))
    throw InputError(scene.path + ": object.outline.points: " + why);
  double inside = 0;
  for (int j = 0; j < o.ny; ++j)
    for (int i = 0; i < o.nx; ++i) inside += o.insideFraction(i, j);
  if (!(inside > 0))
    throw InputError(scene.path +
                     ": object.outline: it misses the object's width x height (no cell lies "
                     "inside it)");
}

/// The scene to design (the file, or the bundled default written to DIR/scene/) and its targets.
void prepare(const DesignOptions& opts, DesignRecord& r, std::ostream& log) {
  r.scene_path = opts.scene;
  r.out_dir = opts.out_dir;
  if (r.out_dir.empty())
    r.out_dir = opts.scene.empty() ? "out/default" : "out/" + fs::path(opts.scene).stem().string();
  ensureDirectory(r.out_dir);
  if (r.scene_path.empty()) {
    r.scene_path = writeExample("default", r.out_dir + "/scene");
    log << "scene: bundled default, written to " << r.scene_path << "\n";
  }
  r.scene = loadScene(r.scene_path, solverCatalog());
  applyOverrides(opts, r.scene, log);
  checkMemory(r.scene);
  loadOutline(r.scene);
  checkOutline(r.scene);
  r.targets = loadTargets(r.scene);
  const ObjectSpec& obj = r.scene.object;
  log << "object " << obj.width << " x " << obj.height << " mm, " << obj.nx << " x " << obj.ny
      << " cells, " << r.targets.size() << " patterns\n";
}

/// Per pattern, the fraction of its rectangle the light can reach within the tilt limit.
std::vector<double> reach(const DesignRecord& r) {
  return reachableFraction(r.scene, receiversOf(r.targets));
}

/// Patterns the light cannot reach within the tilt limit: an error when none of the rectangle
/// can be lit, a warning when part of it cannot.
void checkReach(DesignRecord& r, const std::vector<double>& fraction, bool warn,
                std::ostream& log) {
  for (size_t k = 0; k < fraction.size(); ++k) {
    const PatternSpec& p = r.scene.patterns[k];
    const std::string who = "patterns[" + std::to_string(k) + "] ('" + p.name + "')";
    char pct[32];
    std::snprintf(pct, sizeof pct, "%.1f%%", 100 * fraction[k]);
    if (fraction[k] == 0)
      throw InputError(
          r.scene.path + ": " + who + ": no facet tilted at most object.max_tilt_deg (" +
          std::to_string(r.scene.object.max_tilt_deg) +
          " degrees) can throw light into its rectangle at " + std::to_string(p.distance) +
          " mm; use a larger max_tilt_deg, or move the pattern towards the axis");
    if (warn && fraction[k] < 0.999) {
      const std::string w = who + ": only " + pct +
                            " of its rectangle can receive light within object.max_tilt_deg; "
                            "the rest stays dark";
      log << "warning: " << w << "\n";
      r.warnings.push_back(w);
    }
  }
}

/// The open sheet of a direction field's facets (equal heights) traced: rel_l2 per pattern.
std::vector<double> traceDirections(const Scene& scene, const std::vector<Target>& targets,
                                    const DirectionField& field) {
  const Illumination light = illuminate(scene.object, scene.designLight());
  const FacetField f = facetsFromDirections(scene.object, light, field.dirs, scene.referenceZ());
  const StageResult s = traceStage("traced", facetSheet(f), scene, targets, {true});
  std::vector<double> out;
  for (const PatternMetrics& m : s.patterns) out.push_back(m.rel_l2);
  return out;
}

/// The scene's name of light i, for messages: "lights[i] ('name')" or "light".
std::string lightField(const Scene& scene, size_t i) {
  if (scene.lights.size() == 1 && scene.lights[0].name.empty()) return "light";
  return "lights[" + std::to_string(i) + "] ('" + scene.lights[i].name + "')";
}

/// Refuses lights the solver cannot design for; warns for what it leaves out.
void checkLights(DesignRecord& r, const SolverEntry& solver, std::ostream& log) {
  const Scene& scene = r.scene;
  if (std::find(solver.surfaces.begin(), solver.surfaces.end(), scene.object.surface) ==
      solver.surfaces.end())
    throw InputError(scene.path + ": object.mode: \"" + surfaceName(scene.object.surface) +
                     "\" is not a front the " + solver.name +
                     " solver designs for (solver.name \"lbfgs\" designs mirrors)");
  std::vector<int> used(scene.lights.size(), 0);
  for (const PatternSpec& p : scene.patterns) used[size_t(p.light)] = 1;
  std::string kinds;
  for (Light::Kind k : solver.lights) {
    Light l;
    l.kind = k;
    kinds += (kinds.empty() ? "\"" : ", \"") + l.typeName() + "\"";
  }
  for (size_t i = 0; i < scene.lights.size(); ++i) {
    const Light& l = scene.lights[i];
    if (std::find(solver.lights.begin(), solver.lights.end(), l.kind) == solver.lights.end())
      throw InputError(scene.path + ": " + lightField(scene, i) + ".type: \"" + l.typeName() +
                       "\" is not a light the " + solver.name +
                       " solver designs for (it designs for " + kinds +
                       "; solver.name \"lbfgs\" designs for every light)");
    std::string w;
    if (!used[i])
      w = lightField(scene, i) + " lights no pattern";
    else if (l.extended() && !solver.source_size)
      w = lightField(scene, i) + ": the " + solver.name +
          " solver does not model the source's size; the traces show its blur";
    if (!w.empty()) {
      log << "warning: " << w << "\n";
      r.warnings.push_back(w);
    }
  }
  if (std::count(used.begin(), used.end(), 1) > 1 && !solver.several_lights)
    throw InputError(scene.path + ": lights: the " + solver.name +
                     " solver designs for one light; its patterns name " +
                     std::to_string(std::count(used.begin(), used.end(), 1)) +
                     " (solver.name \"lbfgs\" designs for several)");
}

/// Per pattern, the blur its light's size gives at its receiver, with a warning where the
/// cells are finer than the source can show.
void measureSourceBlur(DesignRecord& r, std::ostream& log) {
  r.source_blur.clear();
  const ObjectSpec& o = r.scene.object;
  for (size_t k = 0; k < r.targets.size(); ++k) {
    const Receiver& rec = r.targets[k].receiver;
    const size_t l = size_t(r.scene.patterns[k].light);
    const Illumination& il = r.lights[l];
    const double dist = rec.z - r.scene.referenceZ();
    SourceBlur b;
    b.pattern = rec.name;
    b.light =
        r.scene.lights[l].name.empty() ? r.scene.lights[l].typeName() : r.scene.lights[l].name;
    b.blur_mm = il.blurAt(dist);
    b.pixel_mm = std::sqrt(rec.pixelWidth() * rec.pixelHeight());
    b.cell_mm = std::sqrt(o.cellWidth() * o.cellHeight()) * il.spreadAt(dist);
    b.resolvable_cells =
        b.blur_mm > 0 ? rec.w / b.blur_mm : std::numeric_limits<double>::infinity();
    if (b.blur_mm > b.cell_mm) {
      char buf[400];
      std::snprintf(
          buf, sizeof buf,
          "patterns[%zu] ('%s'): the light's source is %.2f mm wide at this distance "
          "(each cell throws its image), wider than a cell's beam (%.2f mm): detail finer "
          "than about %.0f x %.0f over the pattern cannot show",
          k, rec.name.c_str(), b.blur_mm, b.cell_mm, b.resolvable_cells, rec.h / b.blur_mm);
      log << "warning: " << buf << "\n";
      r.warnings.push_back(buf);
    }
    r.source_blur.push_back(b);
  }
}

/// What the patterns lit by one light demand of each other (solver/pattern_pairs.h), with a
/// warning for every pair that cannot both be thrown.
void checkPatternPairs(DesignRecord& r, std::ostream& log) {
  r.pattern_pairs = patternPairs(r.scene, r.lights, r.targets);
  for (const PatternPair& p : r.pattern_pairs) {
    const std::string w = pairWarning(r.scene, p);
    if (w.empty()) continue;
    log << "warning: " << w << "\n";
    r.warnings.push_back(w);
  }
}

/// The registered solver's directions. Where it moved the receivers, every later stage uses
/// them and DIR/scene_adjusted.json says where the screens go.
void solveDirections(DesignRecord& r, std::ostream& log) {
  const SolverEntry& solver = findSolver(r.scene.solver.name);
  checkLights(r, solver, log);
  const SolveInput in{r.scene, r.targets, r.out_dir, log, traceDirections};
  r.solve = solver.solve(in);
  if (r.solve.placed_scene) {
    r.scene = *r.solve.placed_scene;
    r.targets = placedTargets(r.targets, r.scene);
    const std::string text = sceneToJson(r.scene, fs::absolute(r.out_dir).string());
    writeFileAtomically(r.out_dir + "/scene_adjusted.json", [&](std::ostream& o) { o << text; });
  }
  r.grid = buildCandidates(r.scene, receiversOf(r.targets));
  r.lights.clear();
  for (const Light& l : r.scene.lights) r.lights.push_back(illuminate(r.scene.object, l));
  measureSourceBlur(r, log);
  checkPatternPairs(r, log);
}

/// The facets for the solver's directions, with heights by `mode` ("equal", "integrated" or
/// "sparse");
/// `lit`, when given, receives every scene light as it meets the facets at their heights.
FacetField facetsForMode(const std::string& mode, const DesignRecord& r,
                         std::vector<Illumination>* lit = nullptr) {
  const ObjectSpec& obj = r.scene.object;
  std::vector<Vec3> dirs = r.solve.field.dirs;
  const size_t design = size_t(r.scene.patterns[0].light);
  FacetField f = facetsFromDirections(obj, r.lights[design], dirs, r.scene.referenceZ());
  std::vector<Illumination> at_heights = r.lights;  // equal heights: the reference plane's
  if (mode == "integrated" || mode == "sparse") {
    HeightOptions ho;
    ho.sparse = mode == "sparse";
    ho.min_thickness = obj.min_thickness;
    ho.max_tilt_deg = obj.max_tilt_deg;
    at_heights[design] = integrateAndReaim(f, dirs, obj, r.scene.lights[design],
                                           r.scene.referenceZ(), receiversOf(r.targets), ho);
    for (size_t l = 0; l < r.scene.lights.size(); ++l)
      if (l != design) at_heights[l] = illuminate(obj, r.scene.lights[l], f.z0);
  }
  if (lit) *lit = std::move(at_heights);
  return f;
}

/// The facets, checked against the thickness limit, and the fast model's image of them.
void buildFacets(DesignRecord& r, Clock::time_point solve_start, std::ostream& log) {
  const ObjectSpec& obj = r.scene.object;
  const double direction_seconds = since(solve_start);
  std::vector<Illumination> lights_at_facets;
  r.facets = facetsForMode(obj.heights, r, &lights_at_facets);
  const FacetField& facets = r.facets;
  const double solve_seconds = since(solve_start);
  log << "        facet heights (" << obj.heights << "): " << solve_seconds - direction_seconds
      << " s\n";
  log << "        " << r.grid.nu * size_t(r.grid.nv) << " candidate directions, "
      << r.solve.field.missing << " missing cells (" << r.solve.field.unreachable
      << " unreachable), " << solve_seconds << " s\n";
  if (obj.heights != "equal" && facets.minCornerZ() > 0) {
    double mean = 0;
    for (double z : facets.z0) mean += z / double(facets.cells());
    if (mean > r.scene.referenceZ() + 1e-9)
      log << "        integrated heights: facets lifted by " << mean - r.scene.referenceZ()
          << " mm on average to keep object.min_thickness\n";
  }
  // A nanometre's slack: under a lamp the heights' last lift re-aims the facets, which can
  // leave a corner that much under min_thickness (the lamp at 2 x 2 cells: 6 mm was "too thin,
  // use at least 6.000000 mm").
  constexpr double kThicknessSlackMm = 1e-6;
  if (facets.minCornerZ() < obj.min_thickness - kThicknessSlackMm) {
    // The thickness to ask for, rounded up to a micrometre so that it reads above the one given.
    const double need =
        std::ceil(1e3 * (r.scene.referenceZ() - facets.minCornerZ() + obj.min_thickness)) / 1e3;
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.3f", need);
    throw InputError(r.scene.path + ": object.thickness: " + std::to_string(obj.thickness) +
                     " mm is too thin: the steepest facets dip to " +
                     std::to_string(facets.minCornerZ()) + " mm, under object.min_thickness (" +
                     std::to_string(obj.min_thickness) + " mm); use at least " + buf +
                     " mm, or a smaller max_tilt_deg or cells");
  }
  // A screen inside the object: its front is known only now (the tracer would refuse it too,
  // naming no field).
  const double top = facets.maxCornerZ();
  for (size_t k = 0; k < r.targets.size(); ++k)
    if (const Receiver& rc = r.targets[k].receiver; !(rc.z > top)) {
      const PatternSpec& p = r.scene.patterns[k];
      throw InputError(
          r.scene.path + ": patterns[" + std::to_string(k) + "] ('" + p.name +
          "').distance: its screen at z = " + std::to_string(rc.z) +
          " mm lies inside the object, whose front rises to z = " + std::to_string(top) +
          " mm; use more than " + std::to_string(p.distance + top - rc.z) + " mm");
    }
  std::vector<const Illumination*> lit;  // each receiver's light
  for (size_t k = 0; k < r.targets.size(); ++k)
    lit.push_back(&lights_at_facets[size_t(r.scene.patterns[k].light)]);
  StageResult model =
      evaluateModel("model", fastModel(facets, lit, obj.ior, receiversOf(r.targets)), r.targets);
  model.seconds = solve_seconds;
  r.stages.push_back(std::move(model));
}

std::ostream* progressLog(const DesignOptions& opts, std::ostream& log) {
  return opts.progress ? &log : nullptr;
}

/// The smallest rel_l2 of the model stage's patterns; NaN before it.
double modelError(const DesignRecord& r) {
  double error = std::numeric_limits<double>::quiet_NaN();
  for (const StageResult& s : r.stages)
    if (s.name == "model")
      for (const PatternMetrics& m : s.patterns)
        if (!(error <= m.rel_l2)) error = m.rel_l2;
  return error;
}

/// The facets alone, lit from inside the glass: what the solver intended. The walls' exact
/// shadows only where the design's accuracy needs them (shadowsNeeded; they cost the four
/// patterns at 512² 2 s of trace and take their noise floor from 0.0036 to 0.0020 where the
/// rule asks for 0.016).
void traceFacetSheet(DesignRecord& r, const DesignOptions& opts, std::ostream& log) {
  const auto t0 = Clock::now();
  log << "[facets] tracing the open facet sheet\n";
  StageTrace how{true, progressLog(opts, log)};
  how.shadows =
      shadowsNeeded(modelError(r), r.scene.trace.noise_ratio, r.scene.trace.rays_per_cell);
  StageResult s =
      convergedStage("facets", facetSheet(r.facets), r.scene, r.targets, how, r.warnings, log);
  s.seconds = since(t0);
  r.stages.push_back(std::move(s));
}

/// The closed solid over `facets`, rounded to float32 (what the STL stores) and checked by CGAL.
TriMesh closedSolid(const FacetField& facets, const DesignRecord& r, SolidStats& stats,
                    MeshCheck& check) {
  return outlinedSolid(facets, r.scene.object, &stats, check,
                       solidOptionsFor(r.scene, r.targets, modelError(r)));
}

/// The closed solid, checked by CGAL before anything is written.
void closeSolid(DesignRecord& r, std::ostream& log) {
  const auto t0 = Clock::now();
  log << "[closed] building walls, checking with CGAL\n";
  r.solid = closedSolid(r.facets, r, r.solid_stats, r.check);
  log << "        " << r.solid.triangles.size() << " triangles, built and checked in " << since(t0)
      << " s\n";
}

/// The facets' trace and the closed solid's build and check at once: the walls and the
/// welding run on one thread, and the trace keeps the other core busy. Each writes its own log,
/// the facets' first, as when one ran after the other. The profile keeps adding up to the
/// whole: the solid's steps as they ran, the facets trace as what it added to them.
void traceFacetsAndCloseSolid(DesignRecord& r, const DesignOptions& opts, std::ostream& log) {
  const auto t0 = Clock::now();
  std::ostringstream facets_log, solid_log;
  invokeAll({[&] { traceFacetSheet(r, opts, facets_log); }, [&] { closeSolid(r, solid_log); }});
  log << facets_log.str() << solid_log.str();
  const SolidStats& st = r.solid_stats;
  const double solid = st.build_seconds + st.recut_seconds + st.check_seconds;
  r.profile.push_back({"facets trace (beside the solid's build: the time it added)",
                       std::max(0.0, since(t0) - solid)});
  r.profile.push_back({"solid: walls, rounding, welding", st.build_seconds});
  r.profile.push_back({"solid: planar regions re-cut", st.recut_seconds});
  r.profile.push_back({"solid: CGAL check", st.check_seconds});
}

/// The closed solid traced lit from outside; its stage's seconds include the solid's build.
/// Returns the trace's seconds (the BVH's build included).
double traceClosed(DesignRecord& r, const DesignOptions& opts, std::ostream& log) {
  const auto t0 = Clock::now();
  r.solid_tracer = std::make_shared<const Tracer>(r.solid);
  // The facets' trace has the same direct light and about the same noise: its converged ray
  // count, and whether it needed the walls' exact shadows, are where this one starts (instead
  // of tracing at trace.rays_per_cell and again).
  StageTrace how{false, progressLog(opts, log)};
  for (const StageResult& f : r.stages)
    if (f.name == "facets") {
      how.rays_per_cell = f.rays_per_cell;
      how.shadows = f.exact_shadows;
    }
  StageResult s =
      convergedStage("closed", *r.solid_tracer, r.scene, r.targets, how, r.warnings, log);
  const double seconds = since(t0);
  const SolidStats& st = r.solid_stats;
  s.seconds = seconds + st.build_seconds + st.recut_seconds + st.check_seconds;
  r.stages.push_back(std::move(s));
  return seconds;
}

/// object.step from the solid's planar regions, when asked for or small enough.
StepRecord stepFile(const DesignRecord& r, const DesignOptions& opts, const std::string& name) {
  StepRecord rec;
  const size_t cells = r.facets.cells();
  if (opts.step == "off") {
    rec.skipped = "--step off";
  } else if (opts.step == "auto" && cells > kStepAutoCells) {
    rec.skipped = std::to_string(r.facets.nx) + " x " + std::to_string(r.facets.ny) +
                  " cells is above the automatic limit of 128 x 128 (about 0.5 ms per face); "
                  "--step on writes it";
  } else {
    const std::vector<PlanarRegion>& known = r.solid_stats.regions;
    rec.summary = writeStep(r.out_dir + "/object.step", r.solid,
                            known.empty() ? planarRegions(r.solid) : known, name);
    rec.written = true;
  }
  return rec;
}

/// Every export of the solid but STEP, and the front's heightmap, at once: their seconds.
double writeExports(DesignRecord& r, const DesignOptions& opts) {
  const auto t0 = Clock::now();
  ExportOptions eo;
  eo.ascii_stl = opts.ascii_stl;
  invokeAll({[&] { r.exports = exportMesh(r.out_dir, "object", r.solid, eo); },
             [&] {
               const ObjectSpec& o = r.scene.object;
               std::function<bool(double, double)> inside;
               if (o.outline.kind != Outline::Kind::Rectangle)
                 inside = [&o](double x, double y) {
                   return o.outline.contains(x, y, o.width, o.height);
                 };
               r.heightmap = writeHeightmap(r.out_dir + "/heightmap", r.facets, 4, inside);
             }});
  return since(t0);
}

/// The STL read back: its stage is the closed stage's trace when the file holds exactly the
/// triangles traced. Its seconds count the exports' (`export_seconds`).
void verifyStl(DesignRecord& r, const DesignOptions& opts, std::ostream& log,
               double export_seconds) {
  const auto t0 = Clock::now();
  const std::string stl_path = r.out_dir + "/object.stl";
  StageResult s;
  if (binaryStlHolds(stl_path, r.solid)) {
    s = r.stages.back();  // the solid is already in float32: the closed trace is the STL's
    s.name = "stl";
    s.trace_reused = true;
  } else {  // ASCII, or a file that differs: trace what the file holds
    s = traceStage("stl", readMesh(stl_path), r.scene, r.targets,
                   tracedLike(r.stages.back(), progressLog(opts, log)));
  }
  s.seconds = export_seconds + since(t0);
  r.stages.push_back(std::move(s));
}

/// Which ball-end tool can cut the part (pipeline/milling_study.h), when asked for or small
/// enough; right after the stl stage, which it is measured against.
void studyMilling(DesignRecord& r, const DesignOptions& opts, std::ostream& log) {
  const size_t cells = r.facets.cells();
  if (opts.milling == "off")
    r.milling_skipped = "--milling off";
  else if (r.scene.object.outline.kind != Outline::Kind::Rectangle)
    r.milling_skipped = "the study samples a rectangular front; this object has an outline";
  else if (opts.milling == "auto" && cells > kMillingAutoCells)
    r.milling_skipped = std::to_string(r.facets.nx) + " x " + std::to_string(r.facets.ny) +
                        " cells is above the automatic limit of 64 x 64 (a traced solid per "
                        "tool); --milling on runs it";
  else if (MillingStudy st = runMillingStudy(r, log); !st.rows.empty())
    r.milling = std::move(st);
  else
    r.milling_skipped = "the cells are too large for the sampling to resolve a 1 mm ball";
  if (!r.milling) log << "[milling] no study: " << r.milling_skipped << "\n";
}

/// The closed trace with the exports and the STEP file written beside it, then the STL read
/// back and the milling study (which measures against the STL's stage), the STEP file still
/// beside them: the trace runs on every core, the exports' writers on one each, OCCT's check of
/// the B-rep mostly on one, the milling study's solids are built on one. The profile counts
/// what the exports and the STEP file added, so that its steps still sum to the whole. Errors
/// come in the order the steps had one after the other: the closed trace's, the exports', the
/// STEP file's, the milling study's (which runs only when the trace and the exports succeed).
void traceExportAndStudy(DesignRecord& r, const DesignOptions& opts, std::ostream& log) {
  const auto t0 = Clock::now();
  double trace_seconds = 0, export_seconds = 0, both = 0, verify = 0, milling = 0, others = 0;
  std::exception_ptr failed[4];  // closed trace, exports, STEP, milling
  auto guarded = [](std::exception_ptr& e, const std::function<void()>& f) {
    try {
      f();
    } catch (...) {
      e = std::current_exception();
    }
  };
  std::ostringstream later;  // the exports' and the milling study's lines, after the trace's
  invokeAll({[&] { guarded(failed[2], [&] { r.step = stepFile(r, opts, ExportOptions{}.name); }); },
             [&] {
               const auto t = Clock::now();
               invokeAll(
                   {[&] { guarded(failed[0], [&] { trace_seconds = traceClosed(r, opts, log); }); },
                    [&] { guarded(failed[1], [&] { export_seconds = writeExports(r, opts); }); }});
               both = since(t);
               later << "[export] STL, OBJ, PLY, 3MF, STEP, heightmap; re-tracing " << r.out_dir
                     << "/object.stl\n";
               if (!failed[0] && !failed[1]) {
                 const auto tv = Clock::now();
                 guarded(failed[1], [&] { verifyStl(r, opts, later, export_seconds); });
                 verify = since(tv);
               }
               if (!failed[0] && !failed[1]) {
                 const auto tm = Clock::now();
                 guarded(failed[3], [&] { studyMilling(r, opts, later); });
                 milling = since(tm);
               }
               others = since(t);
             }});
  log << later.str();
  for (const std::exception_ptr& e : failed)
    if (e) std::rethrow_exception(e);
  r.profile.push_back({"closed trace (BVH, rays, metrics)", trace_seconds});
  r.profile.push_back(
      {"exports (STL, OBJ, PLY, 3MF, heightmap at once; beside the closed trace: "
       "the time they added)",
       std::max(0.0, both - trace_seconds)});
  r.profile.push_back({"STL read back and compared", verify});
  r.profile.push_back({"milling study", milling});
  r.profile.push_back(
      {"STEP file (beside the trace, the exports and the milling study: the time "
       "it added)",
       std::max(0.0, since(t0) - others)});
}

/// The surface accuracy the image needs (report/precision.h), and the form-error study where
/// asked for or small enough (pipeline/form_study.h), from the most sensitive pattern's height
/// error for a tenth of a pixel.
void surfaceAccuracy(DesignRecord& r, const DesignOptions& opts, std::ostream& log) {
  double highest = 0;
  for (const Vec3& v : r.solid.vertices) highest = std::max(highest, std::abs(v.z));
  r.precision = precisionOf(r.facets, r.scene, r.targets, highest);
  double sigma0_nm = std::numeric_limits<double>::infinity();
  for (const PatternPrecision& p : r.precision.patterns)
    sigma0_nm = std::min(sigma0_nm, 1e3 * p.um_for_tenth_px);
  std::string& skipped = r.precision.study_skipped;
  if (opts.form_study == "off")
    skipped = "--form-study off";
  else if (opts.form_study == "auto" && r.facets.cells() > kFormStudyAutoCells)
    skipped = std::to_string(r.facets.nx) + " x " + std::to_string(r.facets.ny) +
              " cells is above the automatic limit of 64 x 64 (up to " +
              std::to_string(kFormStudyTraces) + " traces); --form-study on runs it";
  else if (!std::isfinite(sigma0_nm))
    skipped = "no pattern's beams move with the facets' tilts";
  else if (!(r.precision.study = runFormErrorStudy(r, sigma0_nm, log)))
    skipped = "no facets stage to compare with";
  if (!r.precision.study) log << "[form] no form-error study: " << skipped << "\n";
}

/// The smoothed stage under the fidelity constraint (on request).
void smooth(DesignRecord& r, const DesignOptions& opts, std::ostream& log) {
  if (!opts.smooth && !r.scene.mesh.smooth) return;
  ExportOptions eo;
  eo.ascii_stl = opts.ascii_stl;
  SmoothingResult sr =
      runSmoothing(r.facets, r.scene, r.targets, r.stages.back(), r.out_dir, eo, log);
  r.smoothing = std::move(sr.report);
  if (sr.stage) r.stages.push_back(std::move(*sr.stage));
}

HeightModeSummary modeSummary(const std::string& mode, const SolidStats& st,
                              const StageResult& closed, const FacetField& f) {
  HeightModeSummary m{mode, st, closed.budget.wall_hits, f.minCornerZ(), {}};
  for (const PatternMetrics& p : closed.patterns) m.closed_rel_l2.push_back(p.rel_l2);
  return m;
}

/// The other height mode, closed, checked and traced, for the comparison in metrics.json.
void compareHeights(DesignRecord& r, const DesignOptions& opts, std::ostream& log) {
  const ObjectSpec& obj = r.scene.object;
  r.heights.used = obj.heights;
  if (r.facets.cells() > kCompareHeightsCells && !opts.compare_heights) {
    log << "[heights] not comparing height modes above " << kCompareHeightsCells
        << " cells (--compare-heights does)\n";
    return;
  }
  // Sparse heights against the least-squares ones they start from; those against equal heights.
  const std::string other = obj.heights == "integrated" ? "equal" : "integrated";
  log << "[heights] comparing with '" << other << "' heights\n";
  SolidStats other_stats;
  MeshCheck other_check;
  const FacetField other_facets = facetsForMode(other, r);
  const TriMesh other_solid = closedSolid(other_facets, r, other_stats, other_check);
  const StageResult other_stage =
      traceStage("closed", other_solid, r.scene, r.targets, tracedLike(r.stages[2]));
  r.heights.compared = true;
  r.heights.modes = {modeSummary(obj.heights, r.solid_stats, r.stages[2], r.facets),
                     modeSummary(other, other_stats, other_stage, other_facets)};
}

/// The quality report of what was written.
void report(const DesignRecord& r, const DesignOptions& opts) {
  ReportOptions ro;
  ro.ior = r.scene.object.ior;
  ro.tool_radius_mm = opts.tool_radius_mm;
  ro.check = &r.check;  // the check closedSolid made of this solid
  ro.tracer = r.solid_tracer.get();
  ro.regions = &r.solid_stats.regions;
  ro.min_thickness_mm = r.scene.object.min_thickness;
  ro.density_g_cm3 = r.scene.object.density;
  ReportInput in{"caustica design: " + r.scene_path,    analyseMesh(r.solid, ro),  &r.targets, {},
                 r.smoothing ? &*r.smoothing : nullptr, r.solve.optimization.get()};
  if (r.milling)
    in.mesh.verdict = decideVerdict(in.mesh.check, in.mesh.fabrication, ro, &r.milling->limit);
  in.milling = r.milling ? &*r.milling : nullptr;
  for (const StageResult& s : r.stages) in.stages.push_back(&s);
  in.source_blur = &r.source_blur;
  in.pattern_pairs = &r.pattern_pairs;
  in.lights = &r.scene.lights;
  in.surface = r.scene.object.surface;
  in.black_sides = blackSides(r.scene);
  in.solid = &r.solid;
  in.solid_tracer = r.solid_tracer.get();
  in.scene = &r.scene;
  in.solid_stats = &r.solid_stats;
  in.step = &r.step;
  in.precision = &r.precision;
  writeReport(r.out_dir, in);
}

/// Images of every stage, metrics.json and the quality report of what was written.
void writeOutputs(DesignRecord& r, const DesignOptions& opts, Clock::time_point start,
                  std::ostream& log) {
  // One task per folder: the PNG and EXR writers are sequential.
  timed(r, "stage images", [&] {
    tbb::parallel_for(size_t(0), r.stages.size() + 1, [&](size_t i) {
      if (i == r.stages.size())
        writeTargetImages(r.out_dir + "/targets", r.targets);
      else
        writeStageImages(r.out_dir + "/" + r.stages[i].name, r.stages[i], r.targets);
    });
  });
  timed(r, "report (analysis, preview, set-up sheet, HTML)", [&] { report(r, opts); });
  r.seconds_total = since(start);
  writeJson(r.out_dir + "/metrics.json", metricsJson(r));

  log << "\n" << formatStageTable(r.stages, r.targets);
  log << "mesh: " << r.check.triangles
      << " triangles, closed, 2-manifold, outward, no self-intersections, "
      << "volume " << r.check.volume_mm3 << " mm^3\n";
  log << "wrote " << r.out_dir << "/object.stl and " << r.out_dir << "/metrics.json in "
      << r.seconds_total << " s\n";
}

}  // namespace

DesignRecord runDesign(const DesignOptions& opts, std::ostream& log) {
  const auto start = Clock::now();
  DesignRecord r;
  timed(r, "scene and targets", [&] {
    prepare(opts, r, log);
    checkReach(r, reach(r), false, log);  // before solving: nothing is reachable is an error
  });
  // The first image this design writes comes after its solve: the codec loads beside it. TBB
  // starts its workers first, since that takes the dynamic loader's lock, which the load
  // holds throughout.
  tbb::parallel_for(0, 2, [](int) {});
  loadImageCodecAhead();
  const auto solve_start = Clock::now();
  timed(r, "solve", [&] {
    solveDirections(r, log);
    checkReach(r, reach(r), true, log);  // where the receivers are now: warnings
  });
  timed(r, "facet heights and model image", [&] { buildFacets(r, solve_start, log); });
  traceFacetsAndCloseSolid(r, opts, log);
  traceExportAndStudy(r, opts, log);
  timed(r, "surface accuracy and form-error study", [&] { surfaceAccuracy(r, opts, log); });
  timed(r, "smoothing", [&] { smooth(r, opts, log); });
  timed(r, "height modes compared", [&] { compareHeights(r, opts, log); });
  writeOutputs(r, opts, start, log);
  return r;
}

}  // namespace caustica
