// The solver registry: every solver caustica knows, in one list (registry.cpp). Adding a solver
// is one file that defines its entry and one line there; the scene parser, `caustica design
// --solver`, its help text, the design and the bench all read this list.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "scene/settings.h"
#include "solver/solver.h"

namespace caustica {

struct SolverEntry {
  std::string name;     ///< as the scene's solver.name and --solver spell it
  std::string summary;  ///< one line, for --help and the docs
  std::string fields;   ///< its own fields of the scene's "solver" section, for messages
  /// Reads its fields of the "solver" section (defaults for the absent ones).
  std::function<std::shared_ptr<const SolverSettings>(SettingsReader&)> parse;
  /// Runs the scene's optimize section (the seed's two-step optimisation) itself.
  bool optimizes = false;
  /// Solves; `in.scene.solver.settings` are the ones `parse` made.
  std::function<SolveResult(const SolveInput&)> solve;
  /// The bench's second configuration of this solver: the suffix of its name ("+place") and
  /// the scene fields it sets, as JSON text merged into the run's scene; empty: none.
  std::string bench_variant, bench_variant_scene;
  /// The kinds of light it designs for (the design refuses a scene with another).
  std::vector<Light::Kind> lights = {Light::Kind::Directional};
  /// It designs one object for several lights, each lighting its own patterns.
  bool several_lights = false;
  /// What the front may do to the light (object.mode) in the designs it makes.
  std::vector<Surface> surfaces = {Surface::Refract};
  /// It models an extended source's blur (otherwise the design warns that it ignores it).
  bool source_size = false;
};

/// Every solver, the default (the scene's solver.name when absent) first.
const std::vector<SolverEntry>& solverRegistry();

/// The entry called `name`; throws InputError naming `field` and the allowed names.
const SolverEntry& findSolver(const std::string& name, const std::string& field = "solver.name");

/// The registry as the scene parser sees it.
const SolverCatalog& solverCatalog();

/// "joint-pmf or lbfgs": the names for messages and help.
std::string solverNameList();

// The entries, each defined beside its solver.
SolverEntry lbfgsSolverEntry();
SolverEntry jointPmfSolverEntry();

}  // namespace caustica
