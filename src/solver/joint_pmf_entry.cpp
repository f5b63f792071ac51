// The joint-pmf solver's registry entry: the seed's method, with its two-step optimisation when
// the scene's optimize section asks for it.
#include <memory>

#include "solver/candidates.h"
#include "solver/joint_pmf.h"
#include "solver/registry.h"
#include "solver/seed_optimization.h"

namespace caustica {
namespace {

class JointPmfSettings final : public SolverSettings {
 public:
  bool sample = true;  ///< "sample" (seeded, the seed's) or "mode" (the most probable direction)

  void write(SettingsWriter& w) const override { w.string("mode", sample ? "sample" : "mode"); }
};

std::shared_ptr<const SolverSettings> parseJointPmf(SettingsReader& r) {
  auto s = std::make_shared<JointPmfSettings>();
  s->sample = r.choice("mode", {"sample", "mode"}, "sample") == "sample";
  return s;
}

SolveResult solveWithJointPmf(const SolveInput& in) {
  const auto& settings = dynamic_cast<const JointPmfSettings&>(*in.scene.solver.settings);
  JointPmfOptions jo;
  jo.sample = settings.sample;
  jo.seed = in.scene.solver.seed;
  SolveResult res;
  const OptimizeSpec& opt = in.scene.optimize;
  if (opt.placement.enabled || opt.shape.enabled) {
    OptimizationResult o = runOptimization(in.scene, in.targets, jo, in.out_dir, in.trace, in.log);
    if (opt.placement.enabled) {
      // Where the screens must go: the scene with the adjusted receivers (step 1 is done).
      o.scene.optimize.placement.enabled = false;
      res.placed_scene = std::move(o.scene);
    }
    res.field = std::move(o.field);
    res.optimization = std::make_shared<const OptimizationReport>(std::move(o.report));
  }
  in.log << "[solve] joint-pmf (" << (settings.sample ? "sample" : "mode") << ", seed "
         << in.scene.solver.seed << ")\n";
  if (!res.optimization) {
    std::vector<Receiver> receivers;
    for (const Target& t : in.targets) receivers.push_back(t.receiver);
    res.field = solveJointPmf(in.scene, in.targets, buildCandidates(in.scene, receivers), jo);
  }
  return res;
}

}  // namespace

SolverEntry jointPmfSolverEntry() {
  SolverEntry e;
  e.name = "joint-pmf";
  e.summary =
      "the seed's method: every cell's direction drawn from the joint pmf of the patterns; "
      "the scene's optimize section adds the seed's two-step optimisation";
  e.fields = "mode";
  e.parse = parseJointPmf;
  e.optimizes = true;
  e.solve = solveWithJointPmf;
  e.bench_variant = "+opt";
  e.bench_variant_scene = R"({"optimize": {"placement": {}, "shape": {}}})";
  return e;
}

}  // namespace caustica
