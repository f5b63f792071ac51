#include "pipeline/outputs.h"

#include <chrono>
#include <cstdio>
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
  t.ior = scene.object.ior;
  t.light = scene.light;
  t.width = scene.object.width;
  t.height = scene.object.height;
  t.nx = scene.object.nx;
  t.ny = scene.object.ny;
  t.start_inside = start_inside;
  return t;
}

StageResult evaluateTrace(const std::string& name, TraceResult tr,
                          const std::vector<Target>& targets) {
  StageResult s;
  s.name = name;
  s.trace_seconds = tr.seconds;
  s.seconds = tr.seconds;
  s.budget = tr.budget;
  s.paths = tr.paths;
  s.segments = tr.segments;
  s.self_hits = tr.self_hits;
  for (size_t k = 0; k < targets.size(); ++k)
    s.patterns.push_back(compareImages(tr.renders[k], targets[k].pmf, tr.budget.entered));
  s.renders = std::move(tr.renders);
  s.context = std::move(tr.context);
  return s;
}

StageResult traceStage(const std::string& name, const TriMesh& mesh, const Scene& scene,
                       const std::vector<Target>& targets, bool start_inside,
                       std::ostream* progress) {
  const Tracer tracer(mesh);
  return evaluateTrace(
      name, tracer.trace(receiversOf(targets), traceOptionsFor(scene, start_inside, progress)),
      targets);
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
  std::snprintf(buf, sizeof buf, "%-8s %8s", "stage", "seconds");
  os << buf;
  for (const Target& t : targets) {
    std::snprintf(buf, sizeof buf, "  %-26.26s", (t.receiver.name + " rel_l2/ssim/eff").c_str());
    os << buf;
  }
  os << '\n';
  for (const StageResult& s : stages) {
    std::snprintf(buf, sizeof buf, "%-8s %8.2f", s.name.c_str(), s.seconds);
    os << buf;
    for (const PatternMetrics& m : s.patterns) {
      std::snprintf(buf, sizeof buf, "  %7.4f / %6.4f / %6.4f   ", m.rel_l2, m.ssim, m.efficiency);
      os << buf;
    }
    os << '\n';
  }
  return os.str();
}

}  // namespace caustica
