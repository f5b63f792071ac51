// The seed's two-step optimisation inside `caustica design`: placement, then shapes, each
// measured by the fast model (the cost it optimises) and re-traced with Embree, with the seed's
// cell maps (green: cannot be reconstructed, blue: added by shape extension).
#include <chrono>
#include <cmath>
#include <filesystem>

#include "core/atomic_file.h"
#include "core/error.h"
#include "geometry/facets.h"
#include "metrics/metrics.h"
#include "optics/optics.h"
#include "pipeline/jobs.h"
#include "solver/candidates.h"

namespace fs = std::filesystem;

namespace caustica {
namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

/// The seed's error map: grey is |signed error| (target max = 1), green marks target pixels
/// the joint pmf cannot reach, blue pixels added to the region by shape extension.
void writeCellMap(const std::string& path, const Image& model, const Target& t,
                  const std::vector<uint8_t>& missing, const std::vector<uint8_t>* extension) {
  const Image err = signedError(model, t.pmf);
  std::vector<float> rgb(err.pixels.size() * 3);
  for (size_t i = 0; i < err.pixels.size(); ++i) {
    const float g = linearToSrgb(std::min(1.0f, std::abs(err.pixels[i])));
    float r = g, gr = g, b = g;
    if (!missing.empty() && missing[i]) r = 0.f, gr = 0.85f, b = 0.f;
    if (extension && (*extension)[i]) r = 0.15f, gr = 0.35f, b = 1.f;
    rgb[3 * i] = r;
    rgb[3 * i + 1] = gr;
    rgb[3 * i + 2] = b;
  }
  writePngRgb(path, err.width, err.height, rgb);
}

/// The field's facets (equal heights, as the cost sees them) traced as an open sheet.
std::vector<double> tracedRelL2(const Scene& scene, const std::vector<Target>& targets,
                                const DirectionField& field) {
  std::vector<Receiver> receivers;
  for (const Target& t : targets) receivers.push_back(t.receiver);
  const Vec3 d_in = directionInGlass(scene.light.direction, scene.object.ior);
  const FacetField f = facetsFromDirections(scene.object, d_in, field.dirs, scene.referenceZ());
  Tracer tracer(facetSheet(f));
  const StageResult s =
      evaluateTrace("traced", tracer.trace(receivers, traceOptionsFor(scene, true)), targets);
  std::vector<double> out;
  for (const PatternMetrics& m : s.patterns) out.push_back(m.rel_l2);
  return out;
}

size_t count(const std::vector<std::vector<uint8_t>>& masks) {
  size_t n = 0;
  for (const auto& m : masks)
    for (uint8_t v : m) n += v;
  return n;
}

}  // namespace

OptimizationResult runOptimization(const Scene& scene_in, const std::vector<Target>& targets_in,
                                   const JointPmfOptions& solver, const std::string& out_dir,
                                   std::ostream& log) {
  const OptimizeSpec& spec = scene_in.optimize;
  OptimizationResult res;
  res.scene = scene_in;
  res.targets = targets_in;
  nlohmann::json& j = res.json;
  nlohmann::json steps = nlohmann::json::array();
  const size_t np = targets_in.size();

  auto stepJson = [&](const std::string& name, const SolveEvaluation& ev, const Scene& sc,
                      const std::vector<Target>& tg, double seconds) {
    nlohmann::json s;
    s["name"] = name;
    s["cost"] = ev.cost;
    s["seconds"] = seconds;
    s["missing_pixels"] = count(ev.missing);
    nlohmann::json pats = nlohmann::json::array();
    const std::vector<double> traced = tracedRelL2(sc, tg, ev.field);
    for (size_t k = 0; k < np; ++k)
      pats.push_back({{"name", tg[k].receiver.name},
                      {"model_rel_l2", ev.rel_l2[k]},
                      {"cost_term", ev.cost_terms[k]},
                      {"traced_rel_l2", traced[k]},
                      {"dark_fraction", ev.dark[k]},
                      {"missing_pixels", std::count(ev.missing[k].begin(), ev.missing[k].end(), 1)},
                      {"map", "optimize/" + name + "/" + tg[k].receiver.name + "_cells.png"}});
    s["patterns"] = pats;
    return s;
  };
  auto writeMaps = [&](const std::string& name, const SolveEvaluation& ev,
                       const std::vector<Target>& tg,
                       const std::vector<std::vector<uint8_t>>* ext) {
    const std::string dir = out_dir + "/optimize/" + name;
    ensureDirectory(dir);
    for (size_t k = 0; k < np; ++k)
      writeCellMap(dir + "/" + tg[k].receiver.name + "_cells.png", ev.model[k], tg[k],
                   ev.missing[k], ext ? &(*ext)[k] : nullptr);
  };

  // Without optimisation.
  auto t0 = Clock::now();
  SolveEvaluation ev = evaluateSolve(res.scene, res.targets, res.targets, solver, 0.0, true);
  log << "[optimize] cost without optimisation " << ev.cost << " (" << count(ev.missing)
      << " target pixels cannot be reconstructed)\n";
  steps.push_back(stepJson("none", ev, res.scene, res.targets, since(t0)));
  writeMaps("none", ev, res.targets, nullptr);

  // Step 1: placement.
  if (spec.placement.enabled) {
    t0 = Clock::now();
    const PlacementResult pr = optimizePlacement(res.scene, res.targets, spec.placement, solver);
    const Scene placed = placedScene(res.scene, pr.placement);
    const std::vector<Target> placed_targets = placedTargets(res.targets, placed);
    SolveEvaluation ev1 = evaluateSolve(placed, placed_targets, placed_targets, solver, 0.0, true);
    const bool kept = ev1.cost < ev.cost;
    log << "[optimize] step 1, placement: " << pr.iterations << " annealing moves on " << pr.cells_x
        << " x " << pr.cells_y << " cells, annealed cost " << pr.coarse_cost_before << " -> "
        << pr.coarse_cost_after << "; full-resolution cost " << ev1.cost
        << (kept ? " (kept)" : " (not lower: placement unchanged)") << "\n";
    nlohmann::json pj;
    pj["annealing"] = {{"iterations", pr.iterations},
                       {"accepted", pr.accepted},
                       {"improved", pr.improved},
                       {"cells", {pr.cells_x, pr.cells_y}},
                       {"cost_before", pr.coarse_cost_before},
                       {"cost_after", pr.coarse_cost_after}};
    pj["full_resolution_cost"] = ev1.cost;
    pj["kept"] = kept;
    if (kept) {
      res.scene = placed;
      res.targets = placed_targets;
      ev = std::move(ev1);
    }
    nlohmann::json placement = nlohmann::json::array();
    for (size_t k = 0; k < np; ++k) {
      const PatternSpec& p = res.scene.patterns[k];
      const Placement q = kept ? pr.placement[k] : Placement{};
      placement.push_back({{"name", p.name},
                           {"dx_mm", q.dx},
                           {"dy_mm", q.dy},
                           {"dz_mm", q.dz},
                           {"scale", q.scale},
                           {"center", {p.center_x, p.center_y}},
                           {"distance", p.distance},
                           {"size", {p.size_w, p.size_h}}});
    }
    pj["receivers"] = placement;
    j["placement"] = pj;
    nlohmann::json s = stepJson("placement", ev, res.scene, res.targets, since(t0));
    steps.push_back(s);
    writeMaps("placement", ev, res.targets, nullptr);

    // Where the screens must go: the scene with the adjusted receivers (step 1 is done).
    Scene adjusted = res.scene;
    adjusted.optimize.placement.enabled = false;
    const std::string text = sceneToJson(adjusted, fs::absolute(out_dir).string());
    writeFileAtomically(out_dir + "/scene_adjusted.json", [&](std::ostream& o) { o << text; });
    j["adjusted_scene"] = "scene_adjusted.json";
  }

  // Step 2: shapes.
  if (spec.shape.enabled) {
    t0 = Clock::now();
    ShapeResult sr = optimizeShape(res.scene, res.targets, spec.shape, solver, ev);
    if (!sr.needed)
      log << "[optimize] step 2, shapes: not needed (every lit target pixel can be "
             "reconstructed)\n";
    else
      log << "[optimize] step 2, shapes: " << sr.missing_before
          << " missing pixels, maximum adjustment " << sr.max_radius_px << " px; " << sr.evaluations
          << " evaluations; chosen radius " << sr.radius_px << " px, amount " << sr.amount
          << ", miss floor " << sr.miss_floor << "; cost " << sr.cost_before << " -> "
          << sr.cost_after << ", " << sr.missing_after << " missing after, " << sr.extension_pixels
          << " pixels added\n";
    nlohmann::json sj;
    sj["needed"] = sr.needed;
    sj["missing_before"] = sr.missing_before;
    sj["missing_after"] = sr.missing_after;
    sj["max_radius_px"] = sr.max_radius_px;
    sj["radius_px"] = sr.radius_px;
    sj["amount"] = sr.amount;
    sj["miss_floor"] = sr.miss_floor;
    sj["extension_pixels"] = sr.extension_pixels;
    sj["evaluations"] = sr.evaluations;
    sj["max_miss_fraction"] = spec.shape.max_miss_fraction;
    sj["dark_before"] = sr.dark_before;
    sj["dark_after"] = sr.dark_after;
    sj["trials"] = nlohmann::json::array();
    for (const auto& t : sr.trials)
      sj["trials"].push_back({{"radius_px", t.radius_px},
                              {"amount", t.amount},
                              {"miss_floor", t.miss_floor},
                              {"cost", t.cost},
                              {"allowed", t.allowed}});
    j["shape"] = sj;
    ev = std::move(sr.best);
    steps.push_back(stepJson("shape", ev, res.scene, res.targets, since(t0)));
    writeMaps("shape", ev, res.targets, &sr.extension);
    res.miss_floor = sr.miss_floor;
  }
  j["steps"] = steps;
  res.field = std::move(ev.field);
  return res;
}

}  // namespace caustica
