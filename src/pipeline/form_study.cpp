#include "pipeline/form_study.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"
#include "core/rng.h"
#include "pipeline/outputs.h"

namespace caustica {

FacetField tiltedAtRandom(const FacetField& f, double sigma_mm, uint64_t seed) {
  FacetField g = f;
  Rng rng(seed, 0);
  auto normal = [&] {  // Box-Muller: one draw from two uniforms
    const double u = 1.0 - rng.uniform(), v = rng.uniform();
    return std::sqrt(-2.0 * std::log(u)) * std::cos(2.0 * M_PI * v);
  };
  for (size_t c = 0; c < f.cells(); ++c) {
    g.a[c] += sigma_mm / f.dx() * normal();
    g.b[c] += sigma_mm / f.dy() * normal();
  }
  return g;
}

namespace {

constexpr double kFormTolerance = 0.1;  ///< the milling study's: +10% on the worst pattern
constexpr uint64_t kFormSeed = 0x5eed;
/// The largest sigma tried, as a tilt (sigma over the facet's side): beyond it a facet tilts
/// by degrees, a surface no longer the design's, which may reach a near receiver.
constexpr double kFormMaxTilt = 0.02;

const StageResult* facetsStage(const DesignRecord& r) {
  for (const StageResult& s : r.stages)
    if (s.name == "facets") return &s;
  return nullptr;
}

}  // namespace

std::optional<FormErrorStudy> runFormErrorStudy(const DesignRecord& r, double sigma0_nm,
                                                std::ostream& log) {
  const StageResult* base = facetsStage(r);
  if (!base || !(sigma0_nm > 0) || !std::isfinite(sigma0_nm)) return std::nullopt;
  FormErrorStudy st;
  st.tolerance = kFormTolerance;
  st.seed = kFormSeed;
  StageTrace how{true, nullptr, base->rays_per_cell};
  how.shadows = base->exact_shadows;
  st.cap_nm = 1e6 * kFormMaxTilt * std::min(r.facets.dx(), r.facets.dy());
  sigma0_nm = std::min(sigma0_nm, st.cap_nm);
  auto trace = [&](double sigma_nm) {
    const FacetField g = tiltedAtRandom(r.facets, 1e-6 * sigma_nm, st.seed);
    const StageResult s = traceStage("form", facetSheet(g), r.scene, r.targets, how);
    double worst = 0;
    for (size_t k = 0; k < s.patterns.size(); ++k)
      worst = std::max(worst, s.patterns[k].rel_l2 / base->patterns[k].rel_l2 - 1.0);
    st.rows.push_back({sigma_nm, worst, worst <= st.tolerance});
    log << "[form] facets tilted by " << sigma_nm << " nm across (sigma): rel_l2 +" << 100 * worst
        << "%\n";
    return st.rows.back().within;
  };
  // From sigma0 up while within (to the cap), or down while not: the answer lies between the
  // last two. A tilted sheet the scene cannot trace (it reaches a receiver) ends the study.
  try {
    const bool first = trace(sigma0_nm);
    double sigma = sigma0_nm;
    for (int n = 1; n < kFormStudyTraces; ++n) {
      if (first && 2 * sigma > st.cap_nm) break;
      sigma = first ? 2 * sigma : 0.5 * sigma;
      if (trace(sigma) != first) break;
    }
  } catch (const InputError& e) {
    st.stopped = e.what();
    log << "[form] stopped: " << st.stopped << "\n";
  }
  std::sort(st.rows.begin(), st.rows.end(),
            [](const FormErrorRow& a, const FormErrorRow& b) { return a.sigma_nm < b.sigma_nm; });
  for (const FormErrorRow& row : st.rows)
    if (row.within) st.largest_sigma_nm = std::max(st.largest_sigma_nm, row.sigma_nm);
  return st;
}

}  // namespace caustica
