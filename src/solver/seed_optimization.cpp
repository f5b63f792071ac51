// The seed's two-step optimisation run by the joint-pmf solver: placement, then shapes, each
// measured by the fast model (the cost it optimises) and re-traced, with the seed's cell maps.
#include "solver/seed_optimization.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "core/atomic_file.h"
#include "image/image.h"
#include "metrics/metrics.h"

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

size_t count(const std::vector<std::vector<uint8_t>>& masks) {
  size_t n = 0;
  for (const auto& m : masks)
    for (uint8_t v : m) n += v;
  return n;
}

/// The optimisation in progress: the current scene, targets and solve, and the report so far.
class Run {
 public:
  Run(const Scene& scene, const std::vector<Target>& targets, const JointPmfOptions& solver,
      const std::string& out_dir, const TraceDirections& trace, std::ostream& log)
      : solver_(solver), out_dir_(out_dir), trace_(trace), log_(log) {
    res_.scene = scene;
    res_.targets = targets;
  }

  void start() {
    const auto t0 = Clock::now();
    ev_ = evaluateSolve(res_.scene, res_.targets, res_.targets, solver_, 0.0, true);
    log_ << "[optimize] cost without optimisation " << ev_.cost << " (" << count(ev_.missing)
         << " target pixels cannot be reconstructed)\n";
    record("none", since(t0), nullptr);
  }

  void placement(const PlacementSpec& spec) {
    const auto t0 = Clock::now();
    PlacementSummary sum;
    sum.annealing = optimizePlacement(res_.scene, res_.targets, spec, solver_);
    const PlacementResult& pr = sum.annealing;
    const Scene placed = placedScene(res_.scene, pr.placement);
    const std::vector<Target> placed_targets = placedTargets(res_.targets, placed);
    SolveEvaluation ev1 = evaluateSolve(placed, placed_targets, placed_targets, solver_, 0.0, true);
    sum.full_resolution_cost = ev1.cost;
    sum.kept = ev1.cost < ev_.cost;
    log_ << "[optimize] step 1, placement: " << pr.iterations << " annealing moves on "
         << pr.cells_x << " x " << pr.cells_y << " cells, annealed cost " << pr.coarse_cost_before
         << " -> " << pr.coarse_cost_after << "; full-resolution cost " << ev1.cost
         << (sum.kept ? " (kept)" : " (not lower: placement unchanged)") << "\n";
    if (sum.kept) {
      res_.scene = placed;
      res_.targets = placed_targets;
      ev_ = std::move(ev1);
    }
    for (size_t k = 0; k < res_.targets.size(); ++k) {
      const PatternSpec& p = res_.scene.patterns[k];
      sum.receivers.push_back({p.name, sum.kept ? pr.placement[k] : Placement{}, p.center_x,
                               p.center_y, p.distance, p.size_w, p.size_h});
    }
    res_.report.placement = std::move(sum);
    record("placement", since(t0), nullptr);
  }

  void shape(const ShapeSpec& spec) {
    const auto t0 = Clock::now();
    ShapeResult sr = optimizeShape(res_.scene, res_.targets, spec, solver_, ev_);
    if (!sr.needed)
      log_ << "[optimize] step 2, shapes: not needed (every lit target pixel can be "
              "reconstructed)\n";
    else
      log_ << "[optimize] step 2, shapes: " << sr.missing_before
           << " missing pixels, maximum adjustment " << sr.max_radius_px << " px; "
           << sr.evaluations << " evaluations; chosen radius " << sr.radius_px << " px, amount "
           << sr.amount << ", miss floor " << sr.miss_floor << "; cost " << sr.cost_before << " -> "
           << sr.cost_after << ", " << sr.missing_after << " missing after, " << sr.extension_pixels
           << " pixels added\n";
    res_.report.shape = ShapeSummary{
        sr.needed,    sr.missing_before, sr.missing_after, sr.extension_pixels,    sr.max_radius_px,
        sr.radius_px, sr.amount,         sr.miss_floor,    spec.max_miss_fraction, sr.evaluations,
        sr.trials,    sr.dark_before,    sr.dark_after};
    ev_ = std::move(sr.best);
    record("shape", since(t0), &sr.extension);
  }

  OptimizationResult finish() {
    res_.field = std::move(ev_.field);
    return std::move(res_);
  }

 private:
  /// The current solve as step `name`: its report row (with the traced rel_l2) and cell maps.
  void record(const std::string& name, double seconds,
              const std::vector<std::vector<uint8_t>>* extension) {
    OptimizationStep s;
    s.name = name;
    s.cost = ev_.cost;
    s.missing_pixels = count(ev_.missing);
    const std::vector<Target>& tg = res_.targets;
    const std::vector<double> traced =
        trace_ ? trace_(res_.scene, tg, ev_.field) : std::vector<double>(tg.size(), NAN);
    const std::string dir = out_dir_ + "/optimize/" + name;
    ensureDirectory(dir);
    for (size_t k = 0; k < tg.size(); ++k) {
      const std::string map = "optimize/" + name + "/" + tg[k].receiver.name + "_cells.png";
      s.patterns.push_back(
          {tg[k].receiver.name, ev_.rel_l2[k], ev_.cost_terms[k], traced[k], ev_.dark[k],
           size_t(std::count(ev_.missing[k].begin(), ev_.missing[k].end(), 1)), map});
      writeCellMap(out_dir_ + "/" + map, ev_.model[k], tg[k], ev_.missing[k],
                   extension ? &(*extension)[k] : nullptr);
    }
    s.seconds = seconds;
    res_.report.steps.push_back(std::move(s));
  }

  const JointPmfOptions& solver_;
  const std::string& out_dir_;
  const TraceDirections& trace_;
  std::ostream& log_;
  OptimizationResult res_;
  SolveEvaluation ev_;
};

}  // namespace

OptimizationResult runOptimization(const Scene& scene, const std::vector<Target>& targets,
                                   const JointPmfOptions& solver, const std::string& out_dir,
                                   const TraceDirections& trace, std::ostream& log) {
  const auto t0 = Clock::now();
  Run run(scene, targets, solver, out_dir, trace, log);
  run.start();
  if (scene.optimize.placement.enabled) run.placement(scene.optimize.placement);
  if (scene.optimize.shape.enabled) run.shape(scene.optimize.shape);
  OptimizationResult res = run.finish();
  res.report.seconds = since(t0);
  return res;
}

}  // namespace caustica
