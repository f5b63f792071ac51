#include "core/atomic_file.h"
#include "image/outline_mask.h"
#include "meshio/mesh_io.h"
#include "pipeline/jobs.h"
#include "pipeline/report_content.h"
#include "solver/registry.h"

namespace caustica {

MeshReport runReportJob(const ReportJobOptions& opts, std::ostream& log) {
  TriMesh mesh = readMesh(opts.mesh);
  ensureDirectory(opts.out_dir);
  ReportOptions ro;
  ro.tool_radius_mm = opts.tool_radius_mm;
  std::optional<Scene> scene;
  if (!opts.scene.empty()) {
    scene = loadScene(opts.scene, solverCatalog());
    loadOutline(*scene);
    ro.ior = scene->object.ior;
    ro.min_thickness_mm = scene->object.min_thickness;
    ro.density_g_cm3 = scene->object.density;
  }
  ReportInput in{
      "caustica report: " + opts.mesh, analyseMesh(mesh, ro), nullptr, {}, nullptr, nullptr};
  std::vector<Target> targets;
  StageResult traced;
  std::unique_ptr<Tracer> tracer;
  in.solid = &mesh;
  if (scene) {
    in.scene = &*scene;
    targets = loadTargets(*scene);
    if (signedVolume(mesh) < 0) flipOrientation(mesh);
    std::vector<std::string> warnings;
    tracer = tracerForScene(mesh, *scene);
    in.solid_tracer = tracer.get();  // the preview's too
    StageTrace how;
    how.direct = directLightFor(*tracer);
    traced = convergedStage("trace", *tracer, *scene, targets, how, warnings, log);
    writeTargetImages(opts.out_dir + "/targets", targets);
    writeStageImages(opts.out_dir + "/trace", traced, targets);
    in.targets = &targets;
    in.stages.push_back(&traced);
  }
  writeReport(opts.out_dir, in);
  const MeshCheck& c = in.mesh.check;
  log << opts.mesh << ": " << c.triangles << " triangles, "
      << (c.validSolid() ? std::string("a valid solid") : "not a valid solid: " + c.problem())
      << "\nwrote " << opts.out_dir << "/report.html, report.md, report.json\n";
  return in.mesh;
}

}  // namespace caustica
