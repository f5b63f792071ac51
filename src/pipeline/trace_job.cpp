#include "core/atomic_file.h"
#include "image/outline_mask.h"
#include "meshio/mesh_io.h"
#include "pipeline/jobs.h"
#include "pipeline/serialize.h"
#include "solver/registry.h"

namespace caustica {

namespace {

DirectLight directLight(const std::string& how, const Tracer& tracer) {
  if (how == "exact") return DirectLight::Exact;
  if (how == "traced") return DirectLight::Traced;
  return directLightFor(tracer);
}

}  // namespace

TraceJobResult runTraceJob(const TraceJobOptions& opts, std::ostream& log) {
  Scene scene = loadScene(opts.scene, solverCatalog());
  loadOutline(scene);
  const std::vector<Target> targets = loadTargets(scene);
  TriMesh mesh = readMesh(opts.mesh);
  TraceJobResult res;
  if (signedVolume(mesh) < 0) {
    flipOrientation(mesh);
    res.flipped = true;
    log << "note: " << opts.mesh << " is oriented inward; traced with its triangles flipped\n";
  }
  ensureDirectory(opts.out_dir);
  std::vector<std::string> warnings;
  const std::unique_ptr<Tracer> tracer = tracerForScene(mesh, scene);
  res.stage = convergedStage(
      "trace", *tracer, scene, targets,
      {false, opts.progress ? &log : nullptr, 0, directLight(opts.direct, *tracer)}, warnings, log);
  writeTargetImages(opts.out_dir, targets);
  writeStageImages(opts.out_dir, res.stage, targets);
  nlohmann::json j;
  j["mesh"] = opts.mesh;
  j["scene"] = opts.scene;
  j["triangles"] = mesh.triangles.size();
  j["flipped"] = res.flipped;
  j["warnings"] = warnings;
  j["stages"] = nlohmann::json::array({toJson(res.stage, targets)});
  writeJson(opts.out_dir + "/metrics.json", j);
  log << formatStageTable({res.stage}, targets);
  return res;
}

}  // namespace caustica
