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
  t.light_dir = scene.light.direction;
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

nlohmann::json meshJson(const MeshCheck& m) {
  return {{"closed", m.closed},
          {"manifold", m.manifold && m.polygon_mesh},
          {"outward", m.outward},
          {"self_intersections", m.self_intersections},
          {"degenerate_faces", m.degenerate_faces},
          {"components", m.components},
          {"volume_mm3", m.volume_mm3},
          {"area_mm2", m.area_mm2},
          {"vertices", m.vertices},
          {"triangles", m.triangles}};
}

nlohmann::json stageJson(const StageResult& s, const std::vector<Target>& targets) {
  nlohmann::json j;
  j["name"] = s.name;
  j["seconds"] = s.seconds;
  j["traced"] = s.traced;
  if (s.trace_reused) j["trace_reused"] = true;
  j["patterns"] = nlohmann::json::array();
  for (size_t k = 0; k < s.patterns.size(); ++k) {
    const PatternMetrics& m = s.patterns[k];
    j["patterns"].push_back({{"name", targets[k].receiver.name},
                             {"rel_l2", m.rel_l2},
                             {"rmse", m.rmse},
                             {"psnr", m.psnr},
                             {"ssim", m.ssim},
                             {"efficiency", m.efficiency}});
  }
  if (s.traced) {
    const FluxBudget& b = s.budget;
    nlohmann::json landed = nlohmann::json::object();
    for (size_t k = 0; k < b.landed.size(); ++k) landed[targets[k].receiver.name] = b.landed[k];
    j["trace_seconds"] = s.trace_seconds;
    j["paths"] = s.paths;
    j["segments"] = s.segments;
    j["flux"] = {{"incident", b.incident},     {"missed", b.missed},
                 {"entered", b.entered},       {"reflected_back", b.reflected_back},
                 {"forward", b.forward},       {"trapped", b.trapped},
                 {"negligible", b.negligible}, {"lost_in_glass", b.lost_in_glass},
                 {"wall_hits", b.wall_hits},   {"landed", landed}};
  }
  return j;
}

void writeJson(const std::string& path, const nlohmann::json& j) {
  writeFileAtomically(path, [&](std::ostream& out) { out << j.dump(2) << '\n'; });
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
