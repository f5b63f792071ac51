// What every command writes and prints about a traced stage: metrics per pattern, the flux
// budget and images (render, error, context). Serialised by pipeline/serialize.h.
#pragma once

#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "geometry/solid.h"
#include "geometry/validate.h"
#include "image/targets.h"
#include "metrics/metrics.h"
#include "scene/scene.h"
#include "trace/tracer.h"

namespace caustica {

struct StageResult {
  std::string name;
  double seconds = 0;  ///< building this stage's mesh plus tracing it
  double trace_seconds = 0;
  bool traced = true;  ///< false for the fast model's prediction
  bool trace_reused =
      false;  ///< the mesh was identical to the previous stage's, whose trace this is
  std::vector<PatternMetrics> patterns;
  FluxBudget budget;  ///< with several lights, the mean over them (each switched on alone)
  std::vector<FluxBudget> light_budgets;  ///< several lights: each one's own (landed: its own)
  uint64_t paths = 0, segments = 0, self_hits = 0;
  int rays_per_cell = 0;       ///< the trace's rays per aperture cell
  bool direct_exact = false;   ///< the direct light was computed exactly (DirectLight::Exact)
  bool exact_shadows = false;  ///< and the walls' shadows on it (TraceOptions::exact_shadows)
  /// The direct light's control variate (a lamp's beams as linear maps) was used.
  bool direct_control = false;
  double direct_flux = 0;  ///< that exact light on the receivers (mean per pattern)
  std::vector<Image> renders, context;
};

/// Tracing settings from the scene (its design light; traceStage traces every light);
/// `start_inside` for an open sheet of facets. With `log`,
/// progress is shown there (a percentage, at most every half second, for long traces).
TraceOptions traceOptionsFor(const Scene& scene, bool start_inside, std::ostream* log = nullptr);

/// How a stage is traced: from inside the glass (an open sheet of facets) or outside, with
/// progress on a log, with this many rays per cell (0: the scene's trace.rays_per_cell), and
/// the direct light exact where the tracer can (the mesh's front a heightfield: caustica's own
/// solids and facet sheets; directLightFor decides for a mesh from elsewhere).
struct StageTrace {
  bool start_inside = false;
  std::ostream* progress = nullptr;
  int rays_per_cell = 0;
  DirectLight direct = DirectLight::Exact;
  /// TraceOptions::exact_shadows to start with; convergedStage turns them on before it adds
  /// rays.
  bool shadows = true;
};

/// How a solid compared with stage `s` is traced: a closed solid, with s's rays per cell and
/// s's choice of the walls' exact shadows, so that the two differ by what the solids do.
StageTrace tracedLike(const StageResult& s, std::ostream* progress = nullptr);

/// Whether a design whose smallest model rel_l2 is `model_rel_l2` needs the walls' exact
/// shadows (TraceOptions::exact_shadows) to meet trace.noise_ratio at `rays` per cell: the
/// rays' take-backs alone left a noise floor of at most 0.004 at 16 rays per cell on every
/// bundled example and bench grid from 64² to 512² (0.0030 on the single star at 256², 0.0036
/// on four patterns at 512²); the shadows are left out where twice that is within the rule.
/// True where the model's error is not known.
bool shadowsNeeded(double model_rel_l2, double noise_ratio, int rays);

/// DirectLight::Exact for a mesh whose every vertical probe (256 x 256 over its bounds, off any
/// regular grid) crosses its surface at most twice, a heightfield slab or sheet; Traced
/// otherwise.
DirectLight directLightFor(const TriMesh& mesh);
/// directLightFor with Embree's BVH of the mesh already built (`tracer`).
DirectLight directLightFor(const Tracer& tracer);

/// A tracer of a mesh from elsewhere, its BVH built for the rays of the scene's first trace:
/// directLightFor's probes, which come first, then use the BVH the trace will (`caustica trace`
/// and `caustica report` build one where they built two, and three with the preview).
std::unique_ptr<Tracer> tracerForScene(const TriMesh& mesh, const Scene& scene);

/// The solid builder's options for these receivers: heights merged only where the facet's
/// tilt moves its beam by at most mergePixelsFor(model_rel_l2) of the finest pixel on the
/// farthest receiver (mergeFractionFor), so that a finer grid, and a more exact design, keep
/// their facets' aim. `model_rel_l2`: the design's smallest model rel_l2 over its patterns
/// (NaN: not known, the largest shift).
SolidOptions solidOptionsFor(const Scene& scene, const std::vector<Target>& targets,
                             double model_rel_l2 = std::numeric_limits<double>::quiet_NaN());

/// How far, in pixels, a merge may move a beam for a design whose model reads `model_rel_l2`:
/// 2.5 times it, at most 0.075. Merges add an error of about 0.05 per pixel of shift (the single
/// star at 256²: 0.0034 at 0.075 px, 0.0014 at 0.04 px, in quadrature with its 0.0095), so a
/// design accurate to 1% needs its beams within 2% of a pixel and one at 4% needs only the cap.
double mergePixelsFor(double model_rel_l2);

/// Metrics of a traced stage against the targets; `entered` per pattern, the flux that entered
/// the mesh from its light (empty: tr.budget.entered for every pattern).
StageResult evaluateTrace(const std::string& name, TraceResult tr,
                          const std::vector<Target>& targets,
                          const std::vector<double>& entered = {});

/// Traces `mesh` in the scene's frame and measures it against the targets: the stage called
/// `name`. `start_inside` for an open sheet of facets; with `progress`, shown there.
StageResult traceStage(const std::string& name, const TriMesh& mesh, const Scene& scene,
                       const std::vector<Target>& targets, const StageTrace& how = {});

/// traceStage, with the rays per cell raised (x4 a step, to the scene's
/// trace.max_rays_per_cell) until every pattern's noise floor is at most trace.noise_ratio of
/// its rel_l2. Where the limit stops it first, a warning says so (in `warnings`).
StageResult convergedStage(const std::string& name, const TriMesh& mesh, const Scene& scene,
                           const std::vector<Target>& targets, const StageTrace& how,
                           std::vector<std::string>& warnings, std::ostream& log);
/// convergedStage with Embree's BVH of the mesh already built (`tracer`).
StageResult convergedStage(const std::string& name, const Tracer& tracer, const Scene& scene,
                           const std::vector<Target>& targets, const StageTrace& how,
                           std::vector<std::string>& warnings, std::ostream& log);

/// Metrics of the fast model's images (flux as a fraction of the light inside the glass).
StageResult evaluateModel(const std::string& name, std::vector<Image> renders,
                          const std::vector<Target>& targets);

/// DIR/<pattern>_target.png for every pattern.
void writeTargetImages(const std::string& dir, const std::vector<Target>& targets);

/// DIR/<pattern>_render.exr (linear flux), _render.png, _error.png and _context.png.
void writeStageImages(const std::string& dir, const StageResult& stage,
                      const std::vector<Target>& targets);

/// A fixed-width table: stage, seconds, then rel_l2 / ssim / efficiency per pattern.
std::string formatStageTable(const std::vector<StageResult>& stages,
                             const std::vector<Target>& targets);

}  // namespace caustica
