// Forward light tracing through a triangle mesh with Embree: the scene's light over the
// object's aperture, exact Snell refraction and unpolarised Fresnel splitting at every
// interface, flux gathered on each receiver plane. Embree types never leave trace/.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <vector>

#include "core/mesh.h"
#include "image/image.h"
#include "optics/interaction.h"
#include "optics/light.h"
#include "scene/receiver.h"

namespace caustica {

/// How the tracer finds the light that crosses the back face, leaves through one front
/// triangle and meets nothing else on its way to the receivers (the first-order image).
enum class DirectLight {
  Traced,  ///< by the rays, like every other path
  /// Exactly: each front triangle's beam is a triangle of uniform irradiance on every receiver,
  /// spread over the pixels by exact area coverage; the rays then carry only the rest (Fresnel
  /// reflections, and beams that a wall or another facet intercepts, whose would-be landing
  /// they subtract), so the image is unbiased and its noise is the rest's alone. Used where it
  /// is exact: a directional light with no source size, along +z through a refracting mesh or
  /// along -z onto a mirror (its beams: the light reflected once by a front triangle), and a
  /// front whose triangles do not overlap seen along z (a heightfield: the caller vouches for
  /// it); anywhere else the tracer traces the direct light too.
  Exact,
};

struct TraceOptions {
  int rays_per_cell = 16;  ///< stratified samples per aperture cell
  int max_depth = 12;      ///< interfaces a path may cross before its flux counts as trapped
  uint64_t seed = 1;       ///< jitter seed; results do not depend on the thread count
  double min_flux = 1e-3;  ///< branches below this fraction of a ray's flux stop (negligible)
  /// Branches below this fraction of a ray's flux play Russian roulette: one goes on with
  /// probability (its flux / this), carrying this fraction, or stops. Unbiased: every image
  /// keeps its mean, and min_flux no longer applies. The faint branches (a solid's second
  /// internal reflection, 0.16% of a ray, and what follows it) then cost a few rays in a
  /// hundred instead of one per path, for a little noise. 0: every branch goes on, down to
  /// min_flux.
  double roulette = 0;
  double ior = 1.49;  ///< the mesh's refractive index (outside is air, 1.0)
  Light light;        ///< every ray is launched through light.sampleAt
  /// Refract: the mesh is glass, lit through its back. Mirror: the light comes from above
  /// (travelling towards -z) and every front and wall triangle reflects it all; the other
  /// triangles (back, sides) absorb what meets them.
  Surface surface = Surface::Refract;
  /// Refract: the side faces (Face::Side) are black, painted or held in a frame: light that
  /// meets them, from inside or out, is absorbed. False: they are polished glass like the rest.
  bool black_sides = false;
  double width = 0, height = 0;  ///< mm, the aperture, centred on the z axis
  int nx = 1, ny = 1;            ///< aperture cells
  /// Rays start inside the glass (travelling along the light refracted by the flat back face),
  /// just below the mesh: for tracing an open sheet of facets on its own (refraction only).
  bool start_inside = false;
  bool context = true;  ///< also gather a wider image (3x) around every rectangle
  DirectLight direct = DirectLight::Traced;
  /// With DirectLight::Exact under a parallel light along z: the walls' shadows on the direct
  /// beams are cut out of the exact image (BeamShadows), and the rays take back only what
  /// lies beyond them. False: the rays take back all that the walls intercept (the same image
  /// on average, noisier: what a coarse design's noise budget affords, for less time).
  bool exact_shadows = true;
  /// Where light enters the aperture (the object's outline); empty: everywhere. A ray whose
  /// aperture point lies outside counts as missed.
  std::function<bool(double x, double y)> aperture;
  /// Called now and then with the fraction of cells done (from any thread, one call at a time).
  std::function<void(double)> progress;
};

/// Where the light went, as fractions of the flux sent into the aperture.
struct FluxBudget {
  double incident = 0;        ///< sent (1 by definition)
  double missed = 0;          ///< never met the mesh
  double entered = 0;         ///< met the mesh (incident - missed)
  double reflected_back = 0;  ///< left the mesh travelling away from the receivers (z <= 0)
  double forward = 0;         ///< left the mesh towards the receivers (z > 0)
  double trapped = 0;         ///< still bouncing at max_depth
  double negligible = 0;      ///< branches dropped under min_flux
  double lost_in_glass = 0;   ///< left an open mesh from the inside (facet-only tracing)
  double absorbed = 0;        ///< mirror: met a triangle that is not the mirror (back, sides)
  /// Flux of the branches that met an interior wall: a vertical triangle not on the mesh's
  /// outer sides (each meeting counts; a measure of the light the walls disturb).
  double wall_hits = 0;
  /// Flux that roulette (TraceOptions::roulette) added to its survivors less the flux of the
  /// branches it stopped: zero on average, and what makes the budget close exactly.
  double roulette = 0;
  std::vector<double> landed;  ///< per receiver: landed inside its rectangle
};

struct TraceResult {
  std::vector<Image> renders;  ///< per receiver: flux (fraction of incident) per pixel
  std::vector<Image> context;  ///< per receiver: the 3x wider view, same pixel count
  /// Per receiver: the flux of every cell's odd-numbered samples, an independent half of the
  /// rays (the noise floor compares it with the other half, renders - half).
  std::vector<Image> half;
  FluxBudget budget;
  uint64_t paths = 0;            ///< rays sent
  uint64_t segments = 0;         ///< rays traced by Embree (all branches)
  uint64_t culled_segments = 0;  ///< branches that left the bounding box: no Embree call needed
  /// Vertical branches (every path's start under a light along z), whose hits a plan grid of
  /// the triangles answers (VerticalHits) instead of Embree.
  uint64_t vertical_segments = 0;
  uint64_t self_hits = 0;      ///< continuing rays that met the triangle they left (must be 0)
  bool direct_exact = false;   ///< the direct light was computed exactly (DirectLight::Exact)
  bool exact_shadows = false;  ///< and the walls' shadows on it (TraceOptions::exact_shadows)
  /// DirectLight::Exact asked for under a lamp: the direct light's control variate was used.
  bool direct_control = false;
  double direct_flux = 0;  ///< that exact light landing on the receivers, summed (fraction)
  double seconds = 0;
};

/// An Embree device and scene over one mesh. Non-copyable; released in the destructor.
class Tracer {
 public:
  /// `mesh` is taken as closed and outward-oriented where that matters (entering/leaving is
  /// decided by the side of each hit triangle).
  explicit Tracer(const TriMesh& mesh);
  ~Tracer();
  Tracer(const Tracer&) = delete;
  Tracer& operator=(const Tracer&) = delete;

  TraceResult trace(const std::vector<Receiver>& receivers, const TraceOptions& opts) const;

  /// Traces one ray (origin, unit direction) and returns the hit distance, or a negative value
  /// on a miss; for tests and the throughput benchmark.
  double intersect(const Vec3& origin, const Vec3& dir, uint32_t* prim = nullptr) const;

  /// Every hit along a ray, nearest first (distances), for probing a mesh's shape (thickness,
  /// heightfield tests). Stops after `max_hits`.
  void hitsAlong(const Vec3& origin, const Vec3& dir, std::vector<double>& ts,
                 size_t max_hits = 64) const;

  const Box3& bounds() const { return bounds_; }

  /// Builds Embree's scene as trace(receivers, opts) would on its first use (the build's
  /// quality follows the rays), for a caller that probes the mesh first (intersect, hitsAlong
  /// would build it for few rays); no effect once it is built.
  void prepare(const TraceOptions& opts) const;

 private:
  friend uint64_t rawEmbreeUpRays(const Tracer&, double, double, int);
  /// Builds Embree's scene (once, thread-safe) on the first call: `rays`, about the rays that
  /// use will trace, picks the build's quality. Every use of the scene calls it first.
  void commit(double rays) const;
  struct Impl;
  std::unique_ptr<Impl> impl_;
  Box3 bounds_;
};

/// The raw Embree throughput on the same scene: `n` coherent rays straight up through the
/// aperture with rtcIntersect1, in parallel. Returns rays hit; for the benchmark.
uint64_t rawEmbreeUpRays(const Tracer& tracer, double width, double height, int n_side);

}  // namespace caustica
