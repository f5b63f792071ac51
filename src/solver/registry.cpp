#include "solver/registry.h"

#include "core/error.h"

namespace caustica {

const std::vector<SolverEntry>& solverRegistry() {
  static const std::vector<SolverEntry> entries = {
      lbfgsSolverEntry(),     // the default
      jointPmfSolverEntry(),  // the seed's (with its two-step optimisation)
  };
  return entries;
}

std::string solverNameList() {
  const auto& r = solverRegistry();
  std::string s;
  for (size_t i = 0; i < r.size(); ++i)
    s += (i == 0 ? "" : i + 1 == r.size() ? " or " : ", ") + ("\"" + r[i].name + "\"");
  return s;
}

const SolverEntry& findSolver(const std::string& name, const std::string& field) {
  for (const SolverEntry& e : solverRegistry())
    if (e.name == name) return e;
  throw InputError(field + ": \"" + name + "\" is not allowed: " + solverNameList());
}

namespace {

class RegistryCatalog final : public SolverCatalog {
 public:
  std::vector<std::string> names() const override {
    std::vector<std::string> n;
    for (const SolverEntry& e : solverRegistry()) n.push_back(e.name);
    return n;
  }
  std::shared_ptr<const SolverSettings> parse(const std::string& name,
                                              SettingsReader& r) const override {
    return findSolver(name).parse(r);
  }
  std::string fields(const std::string& name) const override { return findSolver(name).fields; }
};

}  // namespace

const SolverCatalog& solverCatalog() {
  static const RegistryCatalog catalog;
  return catalog;
}

}  // namespace caustica
