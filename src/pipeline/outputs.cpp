#include "pipeline/outputs.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <sstream>

#include "core/atomic_file.h"

namespace caustica {

TraceOptions traceOptionsFor(const Scene& scene, bool start_inside, std::ostream* log) {
  TraceOptions t;
  if (log) {
    using Clock = std::chrono::steady_clock;
    auto last = std::make_shared<Clock::time_point>(Clock::now());
    auto shown = std::make_shared<bool>(false);
    t.progress = [log, last, shown](double f) {
      const auto now = Clock::now();
      if (f < 1.0 && now - *last < std::chrono::milliseconds(500)) return;
      if (f >= 1.0 && !*shown) return;  // short traces print nothing
      *last = now;
      *shown = true;
      char buf[64];
      std::snprintf(buf, sizeof buf, "\r        tracing %5.1f%%%s", 100.0 * f,
                    f >= 1.0 ? "\n" : "");
      *log << buf << std::flush;
    };
  }
  t.rays_per_cell = scene.trace.rays_per_cell;
  t.max_depth = scene.trace.max_depth;
  t.seed = scene.trace.seed;
  t.min_flux = scene.trace.min_flux;
  t.roulette = scene.trace.roulette;
  t.ior = scene.object.ior;
  t.light = scene.designLight();
  t.surface = scene.object.surface;
  t.black_sides = blackSides(scene);
  if (scene.object.outline.kind != Outline::Kind::Rectangle) {
    const ObjectSpec o = scene.object;
    t.aperture = [o](double x, double y) { return o.outline.contains(x, y, o.width, o.height); };
  }
  t.width = scene.object.width;
  t.height = scene.object.height;
  t.nx = scene.object.nx;
  t.ny = scene.object.ny;
  t.start_inside = start_inside;
  return t;
}

double mergePixelsFor(double model_rel_l2) {
  constexpr double kCap = 0.075, kPerError = 2.5;
  return model_rel_l2 > 0 ? std::min(kCap, kPerError * model_rel_l2) : kCap;
}

SolidOptions solidOptionsFor(const Scene& scene, const std::vector<Target>& targets,
                             double model_rel_l2) {
  double pixel = std::numeric_limits<double>::infinity(), distance = 0;
  for (const Target& t : targets) {
    const Receiver& r = t.receiver;
    pixel = std::min({pixel, r.pixelWidth(), r.pixelHeight()});
    distance = std::max(distance, r.z);
  }
  SolidOptions o;
  if (distance > 0 && std::isfinite(pixel))
    o.merge_fraction = mergeFractionFor(
        pixel, distance, scene.object.surface == Surface::Mirror ? 2.0 : scene.object.ior - 1.0,
        mergePixelsFor(model_rel_l2));
  return o;
}

DirectLight directLightFor(const TriMesh& mesh) { return directLightFor(Tracer(mesh)); }

std::unique_ptr<Tracer> tracerForScene(const TriMesh& mesh, const Scene& scene) {
  auto tracer = std::make_unique<Tracer>(mesh);
  tracer->prepare(traceOptionsFor(scene, /*start_inside=*/false));
  return tracer;
}

DirectLight directLightFor(const Tracer& tracer) {
  const Box3& b = tracer.bounds();
  constexpr int kProbes = 256;
  std::vector<double> hits;
  // Probes off any regular grid (golden-ratio offsets): at (i + 0.5) / 256 of the bounds, a
  // 512-cell grid's edges lay under every probe, which ran down the walls' planes and met a
  // wall between the two facets. A probe that still finds more than two crossings is asked
  // again a seventh of a probe spacing away: only both together say "no heightfield".
  auto crossings = [&](double fx, double fy) {
    const Vec3 o{b.lo.x + fx * (b.hi.x - b.lo.x), b.lo.y + fy * (b.hi.y - b.lo.y), b.lo.z - 1.0};
    tracer.hitsAlong(o, {0, 0, 1}, hits, 3);
    return hits.size();
  };
  constexpr double kOffset = 0.6180339887498949, kAside = 1.0 / 7.0;
  for (int j = 0; j < kProbes; ++j)
    for (int i = 0; i < kProbes; ++i) {
      const double fx = (i + kOffset) / kProbes, fy = (j + (1 - kOffset)) / kProbes;
      if (crossings(fx, fy) > 2 && crossings(fx + kAside / kProbes, fy + kAside / kProbes) > 2)
        return DirectLight::Traced;
    }
  return DirectLight::Exact;
}

StageResult evaluateTrace(const std::string& name, TraceResult tr,
                          const std::vector<Target>& targets, const std::vector<double>& entered) {
  StageResult s;
  s.name = name;
  s.trace_seconds = tr.seconds;
  s.seconds = tr.seconds;
  s.budget = tr.budget;
  s.paths = tr.paths;
  s.segments = tr.segments;
  s.self_hits = tr.self_hits;
  s.direct_exact = tr.direct_exact;
  s.exact_shadows = tr.exact_shadows;
  s.direct_control = tr.direct_control;
  s.direct_flux = tr.direct_flux / double(std::max<size_t>(1, targets.size()));
  for (size_t k = 0; k < targets.size(); ++k) {
    const double in = entered.empty() ? tr.budget.entered : entered[k];
    PatternMetrics m = compareImages(tr.renders[k], targets[k].pmf, in);
    m.noise = noiseFloor(tr.renders[k], tr.half[k], targets[k].pmf);
    s.patterns.push_back(m);
  }
  s.renders = std::move(tr.renders);
  s.context = std::move(tr.context);
  return s;
}

namespace {

/// The mean of the lights' budgets (each light switched on alone, each sending 1).
FluxBudget meanBudget(const std::vector<FluxBudget>& bs, size_t receivers) {
  FluxBudget m;
  m.landed.assign(receivers, 0.0);
  const double w = 1.0 / double(bs.size());
  for (const FluxBudget& b : bs) {
    m.incident += w * b.incident;
    m.missed += w * b.missed;
    m.entered += w * b.entered;
    m.reflected_back += w * b.reflected_back;
    m.forward += w * b.forward;
    m.trapped += w * b.trapped;
    m.negligible += w * b.negligible;
    m.lost_in_glass += w * b.lost_in_glass;
    m.wall_hits += w * b.wall_hits;
    m.roulette += w * b.roulette;
  }
  return m;
}

StageResult traceWith(const Tracer& tracer, const std::string& name, const Scene& scene,
                      const std::vector<Target>& targets, const StageTrace& how) {
  TraceOptions opts = traceOptionsFor(scene, how.start_inside, how.progress);
  if (how.rays_per_cell > 0) opts.rays_per_cell = how.rays_per_cell;
  opts.direct = how.direct;
  opts.exact_shadows = how.shadows;
  const std::vector<Receiver> receivers = receiversOf(targets);
  if (scene.lights.size() == 1) {
    StageResult s = evaluateTrace(name, tracer.trace(receivers, opts), targets);
    s.rays_per_cell = opts.rays_per_cell;
    return s;
  }
  // Several lights: each is traced on its own onto the receivers of its patterns.
  const size_t n = targets.size();
  TraceResult all;
  all.renders.resize(n);
  all.half.resize(n);
  if (opts.context) all.context.resize(n);
  std::vector<double> entered(n, 0.0), landed(n, 0.0);
  std::vector<FluxBudget> budgets;
  for (size_t l = 0; l < scene.lights.size(); ++l) {
    std::vector<size_t> mine;
    for (size_t k = 0; k < n; ++k)
      if (size_t(scene.patterns[k].light) == l) mine.push_back(k);
    if (mine.empty()) continue;
    std::vector<Receiver> rs;
    for (size_t k : mine) rs.push_back(receivers[k]);
    opts.light = scene.lights[l];
    TraceResult tr = tracer.trace(rs, opts);
    for (size_t i = 0; i < mine.size(); ++i) {
      const size_t k = mine[i];
      all.renders[k] = std::move(tr.renders[i]);
      all.half[k] = std::move(tr.half[i]);
      if (opts.context) all.context[k] = std::move(tr.context[i]);
      entered[k] = tr.budget.entered;
      landed[k] = tr.budget.landed[i];
    }
    budgets.push_back(tr.budget);
    all.paths += tr.paths;
    all.segments += tr.segments;
    all.self_hits += tr.self_hits;
    all.direct_exact = (budgets.size() == 1 || all.direct_exact) && tr.direct_exact;
    all.exact_shadows = (budgets.size() == 1 || all.exact_shadows) && tr.exact_shadows;
    all.direct_control = all.direct_control || tr.direct_control;
    all.direct_flux += tr.direct_flux;
    all.seconds += tr.seconds;
  }
  all.budget = meanBudget(budgets, n);
  all.budget.landed = landed;
  StageResult s = evaluateTrace(name, std::move(all), targets, entered);
  s.light_budgets = budgets;
  s.rays_per_cell = opts.rays_per_cell;
  return s;
}

}  // namespace

StageResult traceStage(const std::string& name, const TriMesh& mesh, const Scene& scene,
                       const std::vector<Target>& targets, const StageTrace& how) {
  return traceWith(Tracer(mesh), name, scene, targets, how);
}

namespace {

/// The rays per cell with which every pattern's noise floor in `s` (traced with `rays` per
/// cell) falls to `ratio` of its rel_l2 (noise falls as 1 / sqrt(rays)); `rays` where every
/// pattern is there already. A square, so that a cell's
/// samples stay a jittered grid; the next square rather than the next power of 4 (16 -> 49
/// instead of 64 for the single star at 256^2) saves a quarter of the rays.
int64_t raysNeeded(const StageResult& s, int rays, double ratio) {
  double worst = 1;
  for (const PatternMetrics& m : s.patterns) {
    if (!std::isfinite(m.noise) || m.noise <= ratio * m.rel_l2) continue;
    // rel_l2^2 ~ signal^2 + noise^2: aim at the signal that stays once the noise is gone.
    const double signal =
        std::sqrt(std::max(m.rel_l2 * m.rel_l2 - m.noise * m.noise, 0.25 * m.rel_l2 * m.rel_l2));
    worst = std::max(worst, std::pow(m.noise / (ratio * signal), 2));
  }
  if (worst == 1) return rays;
  const auto side = int64_t(std::ceil(std::sqrt(std::min(double(rays) * worst, 0x1.0p40))));
  return std::max<int64_t>(side * side, int64_t(rays) + 1);
}

}  // namespace

StageResult convergedStage(const std::string& name, const TriMesh& mesh, const Scene& scene,
                           const std::vector<Target>& targets, const StageTrace& how,
                           std::vector<std::string>& warnings, std::ostream& log) {
  return convergedStage(name, Tracer(mesh), scene, targets, how, warnings, log);
}

StageResult convergedStage(const std::string& name, const Tracer& tracer, const Scene& scene,
                           const std::vector<Target>& targets, const StageTrace& how,
                           std::vector<std::string>& warnings, std::ostream& log) {
  const TraceSpec& spec = scene.trace;
  StageTrace t = how;
  if (t.rays_per_cell <= 0) t.rays_per_cell = spec.rays_per_cell;
  StageResult s = traceWith(tracer, name, scene, targets, t);
  double seconds = s.seconds;
  while (spec.noise_ratio > 0) {
    const int64_t next = raysNeeded(s, t.rays_per_cell, spec.noise_ratio);
    if (next == t.rays_per_cell) break;
    if (!t.shadows && s.direct_exact) {  // the exact shadows first, at the same rays
      t.shadows = true;
      log << "        " << name << ": noise floor above " << spec.noise_ratio
          << " of rel_l2; re-tracing with the walls' shadows exact\n";
      s = traceWith(tracer, name, scene, targets, t);
      seconds += s.seconds;
      continue;
    }
    if (t.rays_per_cell >= spec.max_rays_per_cell) {
      std::string w =
          name + " stage: at trace.max_rays_per_cell (" + std::to_string(spec.max_rays_per_cell) +
          " rays per cell) the noise floor is still above trace.noise_ratio of rel_l2 for";
      for (size_t k = 0; k < s.patterns.size(); ++k)
        if (s.patterns[k].noise > spec.noise_ratio * s.patterns[k].rel_l2) {
          char buf[160];
          std::snprintf(buf, sizeof buf, " %s (noise %.4f, rel_l2 %.4f)",
                        targets[k].receiver.name.c_str(), s.patterns[k].noise,
                        s.patterns[k].rel_l2);
          w += buf;
        }
      log << "warning: " << w << "\n";
      warnings.push_back(w);
      break;
    }
    t.rays_per_cell = int(std::min<int64_t>(next, spec.max_rays_per_cell));
    log << "        " << name << ": noise floor above " << spec.noise_ratio
        << " of rel_l2; re-tracing with " << t.rays_per_cell << " rays per cell\n";
    s = traceWith(tracer, name, scene, targets, t);
    seconds += s.seconds;
  }
  s.seconds = seconds;
  s.trace_seconds = seconds;
  return s;
}

StageTrace tracedLike(const StageResult& s, std::ostream* progress) {
  StageTrace how{false, progress, s.rays_per_cell};
  how.shadows = s.exact_shadows;
  return how;
}

bool shadowsNeeded(double model_rel_l2, double noise_ratio, int rays) {
  constexpr double kTakeBackNoise = 0.004;  // at 16 rays per cell
  if (!(model_rel_l2 > 0) || !(noise_ratio > 0) || rays <= 0) return true;
  return noise_ratio * model_rel_l2 < 2 * kTakeBackNoise * std::sqrt(16.0 / rays);
}

StageResult evaluateModel(const std::string& name, std::vector<Image> renders,
                          const std::vector<Target>& targets) {
  StageResult s;
  s.name = name;
  s.traced = false;
  for (size_t k = 0; k < targets.size(); ++k)
    s.patterns.push_back(compareImages(renders[k], targets[k].pmf, 1.0));
  s.renders = std::move(renders);
  return s;
}

void writeTargetImages(const std::string& dir, const std::vector<Target>& targets) {
  ensureDirectory(dir);
  for (const Target& t : targets)
    writePngRgb(dir + "/" + t.receiver.name + "_target.png", t.pmf.width, t.pmf.height,
                toneMap(t.pmf, t.pmf.maxValue()));
}

void writeStageImages(const std::string& dir, const StageResult& stage,
                      const std::vector<Target>& targets) {
  ensureDirectory(dir);
  for (size_t k = 0; k < targets.size(); ++k) {
    const std::string base = dir + "/" + targets[k].receiver.name;
    const Image& r = stage.renders[k];
    writeExr(base + "_render.exr", r);
    writePngRgb(base + "_render.png", r.width, r.height, toneMap(r));
    const Image err = signedError(r, targets[k].pmf);
    writePngRgb(base + "_error.png", err.width, err.height, divergingMap(err));
    if (k < stage.context.size()) {
      const Image& c = stage.context[k];
      std::vector<float> rgb = toneMap(c);
      // Outline the pattern's rectangle (the middle third) in orange.
      const int x0 = c.width / 3, x1 = 2 * c.width / 3, y0 = c.height / 3, y1 = 2 * c.height / 3;
      auto mark = [&](int x, int y) {
        if (x < 0 || y < 0 || x >= c.width || y >= c.height) return;
        float* p = &rgb[3 * (size_t(y) * c.width + x)];
        p[0] = 1.f, p[1] = 0.55f, p[2] = 0.f;
      };
      for (int x = x0; x <= x1; ++x) mark(x, y0), mark(x, y1);
      for (int y = y0; y <= y1; ++y) mark(x0, y), mark(x1, y);
      writePngRgb(base + "_context.png", c.width, c.height, rgb);
    }
  }
}

std::string formatStageTable(const std::vector<StageResult>& stages,
                             const std::vector<Target>& targets) {
  std::ostringstream os;
  char buf[256];
  std::snprintf(buf, sizeof buf, "%-8s %8s %5s", "stage", "seconds", "rays");
  os << buf;
  for (const Target& t : targets) {
    std::snprintf(buf, sizeof buf, "  %-34.34s",
                  (t.receiver.name + " rel_l2 (noise) / ssim / leak").c_str());
    os << buf;
  }
  os << '\n';
  for (const StageResult& s : stages) {
    if (s.traced)
      std::snprintf(buf, sizeof buf, "%-8s %8.2f %5d", s.name.c_str(), s.seconds, s.rays_per_cell);
    else
      std::snprintf(buf, sizeof buf, "%-8s %8.2f %5s", s.name.c_str(), s.seconds, "-");
    os << buf;
    for (const PatternMetrics& m : s.patterns) {
      char noise[16] = "  -   ";
      if (std::isfinite(m.noise)) std::snprintf(noise, sizeof noise, "%6.4f", m.noise);
      std::snprintf(buf, sizeof buf, "  %6.4f (%s) / %6.4f / %6.4f   ", m.rel_l2, noise, m.ssim,
                    m.leak);
      os << buf;
    }
    os << '\n';
  }
  return os.str();
}

}  // namespace caustica
