#include "core/atomic_file.h"
#include "meshio/mesh_io.h"
#include "pipeline/jobs.h"
#include "report/report.h"

namespace caustica {

nlohmann::json runReportJob(const ReportJobOptions& opts, std::ostream& log) {
  TriMesh mesh = readMesh(opts.mesh);
  ensureDirectory(opts.out_dir);
  ReportOptions ro;
  ro.tool_radius_mm = opts.tool_radius_mm;
  std::vector<FidelityStage> fidelity;
  std::optional<Scene> scene;
  if (!opts.scene.empty()) {
    scene = loadScene(opts.scene);
    ro.ior = scene->object.ior;
  }
  const nlohmann::json mf = analyseMesh(mesh, ro);
  if (scene) {
    const std::vector<Target> targets = loadTargets(*scene);
    std::vector<Receiver> receivers;
    for (const Target& t : targets) receivers.push_back(t.receiver);
    if (signedVolume(mesh) < 0) flipOrientation(mesh);
    Tracer tracer(mesh);
    const StageResult s =
        evaluateTrace("trace", tracer.trace(receivers, traceOptionsFor(*scene, false)), targets);
    writeTargetImages(opts.out_dir + "/targets", targets);
    writeStageImages(opts.out_dir + "/trace", s, targets);
    FidelityStage fs{stageJson(s, targets), {}};
    for (const Target& t : targets)
      fs.images.push_back({"targets/" + t.receiver.name + "_target.png",
                           "trace/" + t.receiver.name + "_render.png",
                           "trace/" + t.receiver.name + "_error.png"});
    fidelity.push_back(fs);
  }
  writeReport(opts.out_dir, "caustica report: " + opts.mesh, mf, fidelity);
  const auto& m = mf["mesh"];
  log << opts.mesh << ": " << m["triangles"] << " triangles, "
      << (m["valid_solid"].get<bool>() ? std::string("a valid solid")
                                       : "not a valid solid: " + m["problem"].get<std::string>())
      << "\nwrote " << opts.out_dir << "/report.html, report.md, report.json\n";
  return mf;
}

}  // namespace caustica
