#include "trace/tracer.h"

#include <embree3/rtcore.h>
#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <mutex>
#include <numeric>

#include "core/error.h"
#include "core/rng.h"
#include "optics/optics.h"
#include "trace/beam_shadows.h"
#include "trace/coverage.h"
#include "trace/vertical_hits.h"

namespace caustica {
namespace {

void embreeError(void*, RTCError code, const char* str) {
  throw InternalError(std::string("Embree error ") + std::to_string(int(code)) + ": " +
                      (str ? str : ""));
}

/// Flux is carried as integer quanta: splits are exact (T + R = the parent) and sums do not
/// depend on the order of accumulation, so images are identical whatever the thread count.
using Quanta = int64_t;
constexpr double kTotalQuanta = 0x1.0p52;

// Float rounding unit and pbrt's gamma(n) bound for n float operations.
constexpr double kFloatEps = 0x1.0p-24;
constexpr double gammaF(int n) { return n * kFloatEps / (1 - n * kFloatEps); }

/// Where a branch stands on the direct path (DirectLight::Exact): launched towards the back
/// face, inside the glass on its way to the front, or leaving the front (the direct beam).
enum class Direct : uint8_t { No, Launched, InGlass, Leaving };

struct Branch {
  Vec3 o, d;
  Quanta q;
  int depth;
  bool inside;  ///< the medium of this segment is the glass
  uint32_t from_prim;
  Direct direct = Direct::No;
};

struct Accum {
  std::vector<std::vector<Quanta>> render, context;
  std::vector<std::vector<Quanta>> half;  ///< render of the odd-numbered samples of every cell
  bool odd = false;                       ///< the path being traced is an odd-numbered sample
  Rng roulette{0};                        ///< the path's own draws (TraceOptions::roulette)
  Quanta sent = 0;  ///< flux launched (rays carry the light's weight at their source sample)
  Quanta absorbed = 0;
  Quanta missed = 0, reflected_back = 0, forward = 0, trapped = 0, negligible = 0, lost = 0;
  Quanta wall_hits = 0;
  Quanta roulette_net = 0;  ///< flux the survivors of roulette gained less what it stopped
  Quanta exact_landed = 0;  ///< the exact direct light deposited on the receivers
  std::vector<Quanta> landed;
  uint64_t segments = 0, self_hits = 0;
  uint64_t culled = 0;    ///< segments that leave the bounding box, decided without Embree
  uint64_t vertical = 0;  ///< vertical segments, answered by VerticalHits
  std::vector<Branch> stack;
};

/// The mesh as the tracer holds it: Embree's scene and, per triangle, what a hit needs.
struct TracerMesh {
  RTCScene scene = nullptr;
  std::vector<Vec3> verts;
  std::vector<std::array<uint32_t, 3>> tris;
  std::vector<Vec3> normals;    ///< unit, from the winding (outward for an outward mesh)
  std::vector<double> err;      ///< per triangle: bound on a hit point's float rounding, mm
  std::vector<uint8_t> wall;    ///< per triangle: an interior wall between facets
  std::vector<uint8_t> mirror;  ///< per triangle: part of the faceted front (front or wall)
  std::vector<Face> kind;       ///< per triangle: front, wall, side or back
};

}  // namespace

struct Tracer::Impl : TracerMesh {
  RTCDevice device = nullptr;
  /// Hits of vertical rays without Embree, built by the first trace with rays enough to pay
  /// for it (verticalHits).
  std::unique_ptr<VerticalHits> vertical;
  std::once_flag vertical_once;
  std::once_flag commit_once;  ///< Embree's build of the scene, by its first use (committed)

  ~Impl() {
    if (scene) rtcReleaseScene(scene);
    if (device) rtcReleaseDevice(device);
  }
};

Tracer::Tracer(const TriMesh& mesh) : impl_(std::make_unique<Impl>()) {
  if (mesh.triangles.empty()) throw InputError("mesh has no triangles to trace");
  Impl& m = *impl_;
  m.device = rtcNewDevice(nullptr);
  if (!m.device) throw InternalError("Embree device could not be created");
  rtcSetDeviceErrorFunction(m.device, embreeError, nullptr);
  m.scene = rtcNewScene(m.device);
  RTCGeometry geom = rtcNewGeometry(m.device, RTC_GEOMETRY_TYPE_TRIANGLE);
  auto* vb = static_cast<float*>(rtcSetNewGeometryBuffer(
      geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), mesh.vertices.size()));
  auto* ib = static_cast<uint32_t*>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0,
                                                            RTC_FORMAT_UINT3, 3 * sizeof(uint32_t),
                                                            mesh.triangles.size()));
  m.verts.resize(mesh.vertices.size());
  for (size_t i = 0; i < mesh.vertices.size(); ++i) {
    const Vec3& v = mesh.vertices[i];
    if (!isFinite(v)) throw InputError("mesh vertex " + std::to_string(i) + " is not finite");
    float f[3] = {float(v.x), float(v.y), float(v.z)};
    std::copy(f, f + 3, vb + 3 * i);
    m.verts[i] = {f[0], f[1], f[2]};  // trace the geometry Embree sees
    bounds_.extend(m.verts[i]);
  }
  m.tris = mesh.triangles;
  m.normals.resize(m.tris.size());
  m.err.resize(m.tris.size());
  for (size_t t = 0; t < m.tris.size(); ++t) {
    const auto& tri = m.tris[t];
    for (int c = 0; c < 3; ++c) {
      if (tri[c] >= m.verts.size())
        throw InputError("mesh triangle " + std::to_string(t) + " names a missing vertex");
      ib[3 * t + c] = tri[c];
    }
    const Vec3 &a = m.verts[tri[0]], &b = m.verts[tri[1]], &c = m.verts[tri[2]];
    Vec3 n = cross(b - a, c - a);
    double len = length(n);
    m.normals[t] = len > 0 ? n / len : Vec3{0, 0, 1};
    double mag = 0;
    for (int i = 0; i < 3; ++i)
      mag = std::max({mag, std::abs(a[i]), std::abs(b[i]), std::abs(c[i])});
    // The origin handed to Embree is rounded to float and Embree intersects in float: offset
    // continuing rays by a bound on both (pbrt's gamma(7) for the hit, plus the rounding).
    m.err[t] = (gammaF(7) + 2 * kFloatEps) * mag * 3.0;
  }
  // Interior walls between facets, as the solid's builder tagged them (or read from the shape).
  const std::vector<Face> kinds = faceKinds(mesh);
  m.kind = kinds;
  m.wall.assign(m.tris.size(), 0);
  m.mirror.assign(m.tris.size(), 0);
  for (size_t t = 0; t < m.tris.size(); ++t) {
    m.wall[t] = kinds[t] == Face::Wall;
    m.mirror[t] = kinds[t] == Face::Wall || kinds[t] == Face::Front;
  }
  rtcCommitGeometry(geom);
  rtcAttachGeometry(m.scene, geom);
  rtcReleaseGeometry(geom);
}

void Tracer::commit(double rays) const {
  // Embree's high-quality build (spatial splits) costs about twice its medium one and 2-3
  // times its low one (morton codes), and pays back only over many rays a triangle: the single
  // star's 256² solid (561k triangles, 3.2M paths) traced 0.4 s faster with it than with the
  // medium build, and the default design's milling study (1-3M triangles, 65k paths) 0.5 s
  // slower than with the low one. The first use decides: high where the rays are at least as
  // many as the triangles. The scene's one geometry gets the same quality: Embree builds a
  // single geometry's tree at the geometry's own quality (medium unless set), so a low scene
  // alone still took the medium build: the default design's milled solid of 1.06M triangles
  // 0.40 s, 0.09 s with both low; the refined one of 3.1M, 1.16 -> 0.94 s.
  std::call_once(impl_->commit_once, [&] {
    const bool many = rays >= double(impl_->tris.size());
    const RTCBuildQuality quality = many ? RTC_BUILD_QUALITY_HIGH : RTC_BUILD_QUALITY_LOW;
    RTCGeometry geom = rtcGetGeometry(impl_->scene, 0);
    rtcSetGeometryBuildQuality(geom, quality);
    rtcCommitGeometry(geom);
    rtcSetSceneBuildQuality(impl_->scene, quality);
    rtcCommitScene(impl_->scene);
  });
}

Tracer::~Tracer() = default;

namespace {

inline void setRay(RTCRayHit& rh, const Vec3& o, const Vec3& d) {
  rh.ray.org_x = float(o.x);
  rh.ray.org_y = float(o.y);
  rh.ray.org_z = float(o.z);
  rh.ray.dir_x = float(d.x);
  rh.ray.dir_y = float(d.y);
  rh.ray.dir_z = float(d.z);
  rh.ray.tnear = 0.f;
  rh.ray.tfar = std::numeric_limits<float>::infinity();
  rh.ray.mask = 0xFFFFFFFFu;  // Debian's Embree is built with ray masks: -1 or rays miss
  rh.ray.flags = 0;
  rh.ray.time = 0.f;
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.primID = RTC_INVALID_GEOMETRY_ID;
}

/// Stratified points in the unit square: a jittered m x m grid when n = m^2, otherwise a
/// Latin hypercube (stratified in x and in y).
void stratified(int n, Rng& rng, std::vector<Vec2>& out) {
  out.resize(n);
  int m = static_cast<int>(std::lround(std::sqrt(double(n))));
  if (m * m == n) {
    for (int j = 0; j < m; ++j)
      for (int i = 0; i < m; ++i)
        out[j * m + i] = {(i + rng.uniform()) / m, (j + rng.uniform()) / m};
    return;
  }
  std::vector<int> perm(n);
  std::iota(perm.begin(), perm.end(), 0);
  for (int i = n - 1; i > 0; --i) std::swap(perm[i], perm[rng.below(i + 1)]);
  for (int i = 0; i < n; ++i) out[i] = {(i + rng.uniform()) / n, (perm[i] + rng.uniform()) / n};
}

}  // namespace

double Tracer::intersect(const Vec3& o, const Vec3& d, uint32_t* prim) const {
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  RTCRayHit rh;
  setRay(rh, o, d);
  commit(0);
  rtcIntersect1(impl_->scene, &ctx, &rh);
  if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return -1.0;
  if (prim) *prim = rh.hit.primID;
  return rh.ray.tfar;
}

void Tracer::hitsAlong(const Vec3& o, const Vec3& d, std::vector<double>& ts,
                       size_t max_hits) const {
  ts.clear();
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  RTCRayHit rh;
  double t0 = 0;
  commit(0);
  while (ts.size() < max_hits) {
    setRay(rh, o, d);
    rh.ray.tnear = float(t0);
    rtcIntersect1(impl_->scene, &ctx, &rh);
    if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return;
    const double t = rh.ray.tfar;
    ts.push_back(t);
    // Step past this surface by its rounding bound (relative to the ray's scale).
    t0 = t + 4 * impl_->err[rh.hit.primID] + 1e-6 * t;
  }
}

namespace {

/// One trace: the light's paths through the mesh from every aperture cell, split at every
/// interface, deposited on the receivers, summed in integer quanta.
class PathTracer {
 public:
  /// `vertical`: answers vertical rays, or null (Embree answers every ray).
  PathTracer(const TracerMesh& mesh, const VerticalHits* vertical, const Box3& bounds,
             const std::vector<Receiver>& receivers, const TraceOptions& opts)
      : m_(mesh), vertical_(vertical), receivers_(receivers), opts_(opts), nrec_(receivers.size()) {
    for (int a = 0; a < 3; ++a) {
      lo_[a] = float(bounds.lo[a]);  // exact: the bounds of float32 vertices
      hi_[a] = float(bounds.hi[a]);
    }
    for (const Receiver& r : receivers)
      if (!(r.z > bounds.hi.z))
        throw InputError("receiver '" + r.name + "' at z = " + std::to_string(r.z) +
                         " mm lies inside the mesh's bounding box (top at z = " +
                         std::to_string(bounds.hi.z) + " mm): its distance must be larger");
    wide_.resize(nrec_);
    for (size_t k = 0; k < nrec_; ++k) wide_[k] = receivers[k].widened(3.0);
    ncells_ = int64_t(opts.nx) * opts.ny;
    nrays_ = uint64_t(ncells_) * opts.rays_per_cell;
    CAUSTICA_CHECK(nrays_ > 0, "no rays to trace");
    q0_ = static_cast<Quanta>(kTotalQuanta / double(nrays_));
    CAUSTICA_CHECK(q0_ > 0, "too many rays for the flux quantum");
    qmin_ = static_cast<Quanta>(std::ceil(opts.min_flux * double(q0_)));
    qrr_ = static_cast<Quanta>(std::llround(opts.roulette * double(q0_)));
    // Start every ray on a plane just below the mesh, on the line through its aperture point.
    const double margin = std::max(1e-3, 1e-4 * std::max(1.0, bounds.magnitude()));
    mirror_ = opts.surface == Surface::Mirror;
    const Light& light = opts.light;
    // Exact where every beam is parallel: a directional light without a source size, up
    // through a refracting object along z, down onto a mirror (at a slant too, over the
    // rectangle: the rays then take back what taller facets shade).
    const bool parallel = light.kind == Light::Kind::Directional && !light.extended();
    const bool along_z = light.direction.x == 0 && light.direction.y == 0;
    exact_ = opts.direct == DirectLight::Exact && parallel &&
             (mirror_ ? light.direction.z < 0 && (along_z || !opts.aperture)
                      : along_z && light.direction.z > 0);
    slanted_ = exact_ && mirror_ && !along_z;
    light_ = light.direction;
    front_low_ = std::numeric_limits<double>::infinity();
    for (size_t t = 0; t < m_.tris.size(); ++t)
      if (m_.kind[t] == Face::Front)
        for (uint32_t v : m_.tris[t]) front_low_ = std::min(front_low_, double(m_.verts[v].z));
    if (exact_ && !opts.start_inside && !mirror_) {
      // The flat back face (outward normal -z) at normal incidence, as split() meets it.
      const Vec3 up{0, 0, 1}, nf{0, 0, -1};
      const auto t = refract(up, nf, 1.0, opts.ior);
      CAUSTICA_CHECK(t.has_value(), "normal incidence must refract");
      t_back_ = 1.0 - fresnelReflectance(-dot(up, nf), -dot(*t, nf), 1.0, opts.ior);
    }
    // A mirror is lit from above: the aperture is the plane through the top of the mesh.
    z_aperture_ = mirror_ ? bounds.hi.z : 0.0;
    z_start_ = mirror_ ? bounds.hi.z + margin : bounds.lo.z - margin;
    launch_ = {-0.5 * opts.width, -0.5 * opts.height, 0.5 * opts.width, 0.5 * opts.height};
    if (mirror_ && parallel && !along_z && light.direction.z < 0 && !opts.aperture) {
      // A slanted beam is wider than the object: every point of the front is lit unless the
      // object shades it. Over the rectangle alone, the rectangle taken on the aperture plane
      // (the mesh's top) would leave a strip of the front's edge towards the light unlit, as
      // wide as the light moves sideways on its way down to the front: a third of a cell at
      // 256^2 under the mirror example's 17 degrees. So the rectangle reaches as far towards
      // the light as the light moves down to the lowest front vertex; what it lets past the
      // front meets the object's sides (absorbed) or nothing.
      const double down = std::max(0.0, z_aperture_ - front_low_) / -light.direction.z;
      const double px = down * light.direction.x, py = down * light.direction.y;
      (px > 0 ? launch_.x0 : launch_.x1) -= px;
      (py > 0 ? launch_.y0 : launch_.y1) -= py;
    }
    // Elsewhere (a lamp's diverging beams, a slanted beam, a source with a size) each front
    // triangle's beam is almost a linear map of its aperture triangle: the control variate of
    // buildControl().
    control_ = opts.direct == DirectLight::Exact && !exact_ && !mirror_ && !opts.aperture;
    if (control_) buildControl();
  }

  TraceResult run() {
    // The exact direct light first: the rays ask which of its beams' shadows it took out.
    Accum total = emptyAccum();
    if (exact_) addExactDirect(total);
    tbb::enumerable_thread_specific<Accum> accums([this] { return emptyAccum(); });
    const int64_t grain = std::max<int64_t>(16, ncells_ / 512);
    std::atomic<int64_t> cells_done{0};
    std::mutex progress_mutex;
    tbb::parallel_for(tbb::blocked_range<int64_t>(0, ncells_, grain),
                      [&](const tbb::blocked_range<int64_t>& r) {
                        traceCells(accums.local(), r.begin(), r.end());
                        const int64_t done = cells_done += r.size();
                        if (opts_.progress) {
                          std::lock_guard<std::mutex> lock(progress_mutex);
                          opts_.progress(double(done) / double(ncells_));
                        }
                      });
    // Integer sums: the same totals in any order.
    for (const Accum& a : accums) add(total, a);
    if (control_) addControl(total);
    TraceResult res = result(total);
    res.direct_exact = exact_;
    res.exact_shadows = shadows_ != nullptr;
    res.direct_control = control_;
    return res;
  }

 private:
  Accum emptyAccum() const {
    Accum a;
    a.render.assign(nrec_, {});
    a.context.assign(nrec_, {});
    a.half.assign(nrec_, {});
    for (size_t k = 0; k < nrec_; ++k) {
      a.render[k].assign(size_t(receivers_[k].res_x) * receivers_[k].res_y, 0);
      a.half[k].assign(size_t(receivers_[k].res_x) * receivers_[k].res_y, 0);
      if (opts_.context) a.context[k].assign(size_t(receivers_[k].res_x) * receivers_[k].res_y, 0);
    }
    a.landed.assign(nrec_, 0);
    return a;
  }

  /// The paths of cells [c0, c1): stratified aperture points, seeded per cell.
  void traceCells(Accum& acc, int64_t c0, int64_t c1) const {
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    std::vector<Vec2> pts, source;
    const bool extended = opts_.light.extended();
    const double cw = launch_.cellWidth(opts_.nx), ch = launch_.cellHeight(opts_.ny);
    for (int64_t c = c0; c < c1; ++c) {
      const int ix = int(c % opts_.nx), iy = int(c / opts_.nx);
      Rng rng(opts_.seed, uint64_t(c));
      stratified(opts_.rays_per_cell, rng, pts);
      if (extended) {
        // Points on the source, stratified too, paired with the aperture points at random.
        stratified(opts_.rays_per_cell, rng, source);
        for (size_t i = source.size(); i-- > 1;) std::swap(source[i], source[rng.below(i + 1)]);
      }
      for (size_t si = 0; si < pts.size(); ++si) {
        const Vec2& s = pts[si];
        acc.odd = si % 2 == 1;
        acc.roulette = Rng(opts_.seed ^ 0x5eed0f5011e77eull, uint64_t(c) * pts.size() + si);
        // Aperture point on z = 0 (a mirror's: on the plane over its top); cell (0, 0) at
        // (-width/2, -height/2).
        const double x = launch_.x0 + (ix + s.x) * cw;
        const double y = launch_.y0 + (iy + s.y) * ch;
        const Light::Ray ray = extended ? opts_.light.sampleAt(x, y, source[si].x, source[si].y)
                                        : opts_.light.sampleAt(x, y, 0.5, 0.5);
        const Quanta q =
            ray.weight == 1.0 ? q0_ : static_cast<Quanta>(std::llround(double(q0_) * ray.weight));
        acc.sent += q;
        if (opts_.aperture && !opts_.aperture(x, y)) {
          acc.missed += q;
          continue;
        }
        if (control_) controlTakeBack(acc, x, y, extended ? stratumOf(source[si]) : 0);
        const bool in_glass = opts_.start_inside && !mirror_;
        const Vec3 d = in_glass ? directionInGlass(ray.direction, opts_.ior) : ray.direction;
        const double back = (z_start_ - z_aperture_) / d.z;
        const Vec3 o{x + back * d.x, y + back * d.y, z_start_};
        const Direct direct = !exact_ ? Direct::No : in_glass ? Direct::InGlass : Direct::Launched;
        tracePath(acc, ctx, {o, d, q, 0, in_glass, UINT32_MAX, direct});
      }
    }
  }

  /// Flux leaving the mesh towards +z: onto every receiver it crosses, into the images and the
  /// landed flux (either may be left out: the exact direct light, DirectLight::Exact).
  void deposit(Accum& acc, const Vec3& o, const Vec3& d, Quanta q, bool images = true,
               bool landed = true) const {
    for (size_t k = 0; k < nrec_; ++k) {
      const double s = (receivers_[k].z - o.z) / d.z;
      const double x = o.x + s * d.x, y = o.y + s * d.y;
      int col, row;
      if (receivers_[k].pixelOf(x, y, col, row)) {
        if (images) {
          acc.render[k][size_t(row) * receivers_[k].res_x + col] += q;
          if (acc.odd) acc.half[k][size_t(row) * receivers_[k].res_x + col] += q;
        }
        if (landed) acc.landed[k] += q;
      }
      if (!images) continue;
      if (opts_.context && wide_[k].pixelOf(x, y, col, row))
        acc.context[k][size_t(row) * wide_[k].res_x + col] += q;
    }
  }

  /// A branch that met nothing: where its flux went.
  void escape(Accum& acc, const Branch& b) const {
    if (b.inside)
      acc.lost += b.q;
    else if (b.depth == 0)
      acc.missed += b.q;
    else if (b.d.z > 0) {
      acc.forward += b.q;
      // The direct beam that met nothing: its light is in the exact image already.
      deposit(acc, b.o, b.d, b.q, b.direct != Direct::Leaving);
    } else {
      acc.reflected_back += b.q;
    }
  }

  /// Snell refraction and Fresnel reflection at the hit of `b` on triangle `prim`: the two
  /// branches go on the stack (total internal reflection: the reflected one only).
  void split(Accum& acc, const Branch& b, uint32_t prim, double u, double v) const {
    const auto& tri = m_.tris[prim];
    const Vec3 p = m_.verts[tri[0]] * (1 - u - v) + m_.verts[tri[1]] * u + m_.verts[tri[2]] * v;
    const Vec3& n = m_.normals[prim];
    const bool entering = dot(b.d, n) < 0;
    const Vec3 nf = entering ? n : -n;  // faces the incoming side
    const double n1 = entering ? 1.0 : opts_.ior, n2 = entering ? opts_.ior : 1.0;
    const auto t = refract(b.d, nf, n1, n2);
    double refl = 1.0;
    if (t) refl = fresnelReflectance(-dot(b.d, nf), -dot(*t, nf), n1, n2);
    const Quanta qt = t ? static_cast<Quanta>(std::llround(double(b.q) * (1.0 - refl))) : 0;
    const Quanta qr = b.q - qt;
    const double off = m_.err[prim];
    // The direct path goes on only through the back face and then out of a front triangle.
    Direct next = Direct::No;
    if (b.direct == Direct::Launched && m_.kind[prim] == Face::Back) next = Direct::InGlass;
    if (b.direct == Direct::InGlass && m_.kind[prim] == Face::Front) next = Direct::Leaving;
    auto push = [&](const Vec3& dir, Quanta q, bool same_side, bool inside, Direct direct) {
      if (q <= 0) return;
      if (q < qrr_) {  // goes on with probability q / qrr_, carrying qrr_
        if (acc.roulette.uniform() * double(qrr_) >= double(q)) {
          acc.roulette_net -= q;
          return;
        }
        acc.roulette_net += qrr_ - q;
        q = qrr_;
      } else if (q < qmin_) {
        acc.negligible += q;
        return;
      }
      const Vec3 o = p + nf * (same_side ? off : -off);
      acc.stack.push_back({o, normalize(dir), q, b.depth + 1, inside, prim, direct});
    };
    push(reflect(b.d, nf), qr, true, !entering, Direct::No);
    if (t) push(*t, qt, false, entering, next);
  }

  /// A mirror's front and walls reflect all of the light; its back and sides absorb it.
  void mirrorBounce(Accum& acc, RTCIntersectContext& ctx, const Branch& b, uint32_t prim, double u,
                    double v) const {
    const auto& tri = m_.tris[prim];
    const Vec3 p = m_.verts[tri[0]] * (1 - u - v) + m_.verts[tri[1]] * u + m_.verts[tri[2]] * v;
    if (slanted_ && b.direct == Direct::Launched) shadowTakeBack(acc, ctx, b.q, p, prim);
    if (!m_.mirror[prim]) {
      // A side met before anything else: light that falls beside the object (a slanted
      // beam's rays launched past the front's edge, launch_), not light the object took in.
      if (b.depth == 0 && m_.kind[prim] == Face::Side)
        acc.missed += b.q;
      else
        acc.absorbed += b.q;
      return;
    }
    const Vec3& n = m_.normals[prim];
    const Vec3 nf = dot(b.d, n) < 0 ? n : -n;  // faces the incoming side
    // The direct path: the light coming down, reflected once by the front.
    const Direct next =
        b.direct == Direct::Launched && m_.kind[prim] == Face::Front ? Direct::Leaving : Direct::No;
    acc.stack.push_back(
        {p + nf * m_.err[prim], normalize(reflect(b.d, nf)), b.q, b.depth + 1, false, prim, next});
  }

  /// A slanted light's ray met `prim` at p first; every front triangle further along its line
  /// (entered from above: the line lies in that triangle's projection along the light, which
  /// its exact beam counted) is shaded by what the ray met, so the landing its beam gave the
  /// ray is taken back. The line is followed through the solid until it is below the lowest
  /// front vertex.
  void shadowTakeBack(Accum& acc, RTCIntersectContext& ctx, Quanta q, Vec3 p, uint32_t prim) const {
    RTCRayHit rh;
    for (int crossed = 0; crossed < 64; ++crossed) {
      const double reach = (p.z - front_low_) / -light_.z;
      if (!(reach > 0)) return;
      const Vec3& n = m_.normals[prim];
      const Vec3 nf = dot(light_, n) < 0 ? n : -n;  // faces the light
      const Vec3 o = p - nf * m_.err[prim];         // just beyond the face met
      setRay(rh, o, light_);
      rh.ray.tfar = float(reach + 2 * m_.err[prim]);
      rtcIntersect1(m_.scene, &ctx, &rh);
      ++acc.segments;
      if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return;
      prim = rh.hit.primID;
      const auto& tri = m_.tris[prim];
      const double u = rh.hit.u, v = rh.hit.v;
      p = m_.verts[tri[0]] * (1 - u - v) + m_.verts[tri[1]] * u + m_.verts[tri[2]] * v;
      const Vec3& m = m_.normals[prim];
      if (m_.kind[prim] != Face::Front || !(dot(light_, m) < 0)) continue;
      const Vec3 d = normalize(reflect(light_, m));
      // Unless its exact beam left p out already: in the shadow of what it receives or of what
      // it reflects.
      if (shadows_ && (meetsAny(incoming_[prim], p, -light_) || meetsAny(occluders_[prim], p, d)))
        continue;
      if (d.z > 0) deposit(acc, p, d, -q, true, false);
    }
  }

  /// Whether the ray from o along d meets one of `occluders`.
  bool meetsAny(const std::vector<uint32_t>& occluders, const Vec3& o, const Vec3& d) const {
    for (uint32_t t : occluders)
      if (shadows_->meets(t, o, d)) return true;
    return false;
  }

  /// Whether the exact direct light already left out direct beam b (its origin in a shadow
  /// its front triangle's exactBeam took out): it meets one of the triangle's occluders.
  bool shadowTaken(const Branch& b) const {
    return shadows_ && meetsAny(occluders_[b.from_prim], b.o, b.d);
  }

  /// True when a ray from o along d certainly meets nothing: its origin (as Embree receives it,
  /// in float32) lies beyond a face of the mesh's bounding box and it runs away from that face.
  /// Light leaving the back face downwards is such a ray: about a quarter of a solid's segments.
  bool leavesBox(const Vec3& o, const Vec3& d) const {
    for (int a = 0; a < 3; ++a) {
      const float oa = float(o[a]);
      if ((oa < lo_[a] && d[a] <= 0) || (oa > hi_[a] && d[a] >= 0)) return true;
    }
    return false;
  }

  void tracePath(Accum& acc, RTCIntersectContext& ctx, const Branch& start) const {
    acc.stack.clear();
    acc.stack.push_back(start);
    RTCRayHit rh;
    while (!acc.stack.empty()) {
      const Branch b = acc.stack.back();
      acc.stack.pop_back();
      if (leavesBox(b.o, b.d)) {
        ++acc.culled;
        escape(acc, b);
        continue;
      }
      uint32_t prim;
      double u, v;
      if (!nextHit(acc, ctx, rh, b, prim, u, v)) {
        escape(acc, b);
        continue;
      }
      if (prim == b.from_prim) ++acc.self_hits;  // a planar triangle cannot be met twice
      if (m_.wall[prim]) acc.wall_hits += b.q;
      // A direct beam intercepted on its way: take back the landing the exact image gave it.
      if (b.direct == Direct::Leaving && b.d.z > 0 && !shadowTaken(b)) {
        deposit(acc, b.o, b.d, -b.q, true, false);
      }
      if (b.depth >= opts_.max_depth) {
        acc.trapped += b.q;
        continue;
      }
      if (mirror_)
        mirrorBounce(acc, ctx, b, prim, u, v);
      else if (opts_.black_sides && m_.kind[prim] == Face::Side)
        acc.absorbed += b.q;
      else
        split(acc, b, prim, u, v);
    }
  }

  /// The triangle branch b meets first and the hit's barycentrics; false when it meets none.
  /// A vertical branch asks VerticalHits (from its origin rounded to float32, as Embree would
  /// receive it), any other Embree.
  bool nextHit(Accum& acc, RTCIntersectContext& ctx, RTCRayHit& rh, const Branch& b, uint32_t& prim,
               double& u, double& v) const {
    if (vertical_ && b.d.x == 0 && b.d.y == 0) {
      ++acc.vertical;
      VerticalHits::Hit h;
      if (!vertical_->nearest(float(b.o.x), float(b.o.y), float(b.o.z), b.d.z > 0, h)) return false;
      prim = h.prim;
      u = h.u;
      v = h.v;
      return true;
    }
    setRay(rh, b.o, b.d);
    rtcIntersect1(m_.scene, &ctx, &rh);
    ++acc.segments;
    if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return false;
    prim = rh.hit.primID;
    u = rh.hit.u;
    v = rh.hit.v;
    return true;
  }

  void add(Accum& total, const Accum& a) const {
    for (size_t k = 0; k < nrec_; ++k) {
      for (size_t i = 0; i < a.render[k].size(); ++i) total.render[k][i] += a.render[k][i];
      for (size_t i = 0; i < a.half[k].size(); ++i) total.half[k][i] += a.half[k][i];
      for (size_t i = 0; i < a.context[k].size(); ++i) total.context[k][i] += a.context[k][i];
      total.landed[k] += a.landed[k];
    }
    total.sent += a.sent;
    total.missed += a.missed;
    total.reflected_back += a.reflected_back;
    total.forward += a.forward;
    total.trapped += a.trapped;
    total.negligible += a.negligible;
    total.lost += a.lost;
    total.absorbed += a.absorbed;
    total.wall_hits += a.wall_hits;
    total.roulette_net += a.roulette_net;
    total.exact_landed += a.exact_landed;
    total.segments += a.segments;
    total.culled += a.culled;
    total.vertical += a.vertical;
    total.self_hits += a.self_hits;
  }

  /// The exact direct light (DirectLight::Exact) of every front triangle, added to `total`:
  /// the triangle's share of the aperture's flux, through the back face's and its own Fresnel
  /// transmission (a mirror's: all of it, reflected), spread uniformly over the triangle its
  /// vertices land on. Integer quanta per pixel, so the sum is the same in any order.
  void addExactDirect(Accum& total) {
    if (opts_.exact_shadows) {
      // What walls and taller facets intercept, within a few cells: farther interceptions are
      // the rays' to take back.
      const double cell = std::max(opts_.width / opts_.nx, opts_.height / opts_.ny);
      shadows_ = std::make_unique<BeamShadows>(m_.verts, m_.tris, m_.kind, 4 * cell);
      occluders_.assign(m_.tris.size(), {});
      if (slanted_) incoming_.assign(m_.tris.size(), {});
    }
    tbb::enumerable_thread_specific<Accum> accums([this] { return emptyAccum(); });
    tbb::enumerable_thread_specific<BeamShadows::Scratch> scratches(
        [this] { return shadows_ ? shadows_->scratch() : BeamShadows::Scratch{}; });
    // Front triangles in plan order, row by row of the aperture's cells: neighbours in turn
    // look at the same walls.
    std::vector<std::pair<uint64_t, uint32_t>> order;
    const double cw = opts_.width / opts_.nx, ch = opts_.height / opts_.ny;
    for (size_t t = 0; t < m_.tris.size(); ++t) {
      if (m_.kind[t] != Face::Front) continue;
      const auto& tri = m_.tris[t];
      const Vec3 c = (m_.verts[tri[0]] + m_.verts[tri[1]] + m_.verts[tri[2]]) / 3.0;
      const auto col = uint64_t(std::clamp((c.x + 0.5 * opts_.width) / cw, 0.0, 1e9));
      const auto row = uint64_t(std::clamp((c.y + 0.5 * opts_.height) / ch, 0.0, 1e9));
      order.push_back({row << 32 | col, uint32_t(t)});
    }
    std::sort(order.begin(), order.end());
    tbb::parallel_for(tbb::blocked_range<size_t>(0, order.size(), 1024),
                      [&](const tbb::blocked_range<size_t>& r) {
                        Accum& acc = accums.local();
                        BeamShadows::Scratch& scratch = scratches.local();
                        for (size_t i = r.begin(); i < r.end(); ++i)
                          exactBeam(acc, scratch, order[i].second);
                      });
    for (const Accum& a : accums) add(total, a);
  }

  /// The control variate for the direct light where it is not exact (a lamp's diverging beams,
  /// a slanted beam, a source with a size; DirectLight::Exact asked for): a front triangle's
  /// direct light lands almost where a linear map of its aperture triangle sends it. The
  /// aperture triangle's corners are the back-face points whose central rays reach the
  /// triangle's corners; for each of a few strata of the source (one for a point or a parallel
  /// beam), the map sends them to where the rays from the stratum's centre through them land,
  /// and the beam carries a constant flux per ray, that of the central ray through the aperture
  /// triangle's centroid. Its images are exact (addControl: per stratum and receiver a triangle
  /// of uniform irradiance); every traced ray takes back the landing the map of its source
  /// sample's stratum gives its aperture point (controlTakeBack). The estimate is unbiased
  /// whatever the maps; its noise is what the rays do differently from them: the source sample
  /// within its stratum, the map's curvature across a pixel edge, Fresnel's and the source's
  /// variation across a triangle, reflections, and the rays that cross a wall inside the glass.
  struct ControlBeams {
    int side = 1, strata = 1;               ///< the source's strata: side x side of (u, v)
    std::vector<uint32_t> beam;             ///< per triangle: its beam, or kNoBeam
    std::vector<std::array<Vec2, 3>> apex;  ///< per beam: the aperture triangle
    std::vector<Quanta> q;                  ///< per beam: the flux of each of its rays
    /// Per beam, stratum and receiver: the corners' landings, pixel space.
    std::vector<Vec2> px;
    /// The list grid: `sub` x `sub` squares to an aperture cell, about one beam to a square
    /// (a milled solid has hundreds of front triangles to a cell, where each ray tested them
    /// all); per square, the beams whose aperture triangle's box overlaps it (CSR).
    int sub = 1, lx = 0, ly = 0;
    std::vector<uint32_t> first, list;
  };
  static constexpr uint32_t kNoBeam = ~uint32_t(0);
  /// At most this many source strata, and their landings in at most this many bytes.
  static constexpr int kMaxStrata = 256;
  static constexpr double kMaxControlBytes = 256.0 * (1 << 20);

  /// The source sample (u, v) at stratum k's centre.
  Vec2 stratumCentre(int k) const {
    const int m = ctrl_.side;
    return {(k % m + 0.5) / m, (k / m + 0.5) / m};
  }

  /// The stratum of source sample (u, v).
  int stratumOf(const Vec2& uv) const {
    const int m = ctrl_.side;
    return std::min(int(uv.x * m), m - 1) + m * std::min(int(uv.y * m), m - 1);
  }

  /// The point on the back face (z = 0) whose central ray, refracted into the glass, passes
  /// through v.
  Vec2 backPoint(const Vec3& v) const {
    Vec2 b{v.x, v.y};
    for (int it = 0; it < 64; ++it) {  // a contraction: the direction moves little with b
      const Vec3 t =
          directionInGlass(opts_.light.sampleAt(b.x, b.y, 0.5, 0.5).direction, opts_.ior);
      const Vec2 next{v.x - v.z * t.x / t.z, v.y - v.z * t.y / t.z};
      const bool done =
          std::abs(next.x - b.x) + std::abs(next.y - b.y) < 1e-12 * (1 + std::abs(v.z));
      b = next;
      if (done) break;
    }
    return b;
  }

  /// The flux a central ray through aperture point (x, y) carries out of front triangle t
  /// (outward normal n), as split() divides it; 0 where it reflects totally.
  double directFlux(double x, double y, const Vec3& n) const {
    const Light::Ray ray = opts_.light.sampleAt(x, y, 0.5, 0.5);
    double q = double(q0_) * ray.weight;
    const Vec3 back{0, 0, -1};  // faces the incoming side
    const auto t = refract(ray.direction, back, 1.0, opts_.ior);
    if (!t) return 0.0;
    if (!opts_.start_inside)
      q *= 1.0 - fresnelReflectance(-dot(ray.direction, back), -dot(*t, back), 1.0, opts_.ior);
    const Vec3 d = normalize(*t), nf = -n;
    const auto e = refract(d, nf, opts_.ior, 1.0);
    if (!e) return 0.0;
    return q * (1.0 - fresnelReflectance(-dot(d, nf), -dot(*e, nf), opts_.ior, 1.0));
  }

  /// Front triangle t's aperture triangle, from its vertices' back points (`back`, per mesh
  /// vertex); false where it is not on the aperture (its edge included: the rays sample the
  /// closed rectangle) or has no area.
  bool apexOf(uint32_t t, const std::vector<Vec2>& back, std::array<Vec2, 3>& a) const {
    const double slack = 1e-12 * (opts_.width + opts_.height);
    for (int i = 0; i < 3; ++i) {
      a[i] = back[m_.tris[t][i]];
      if (!(std::abs(a[i].x) <= 0.5 * opts_.width + slack &&
            std::abs(a[i].y) <= 0.5 * opts_.height + slack))
        return false;
    }
    return triangleArea(a[0], a[1], a[2]) > 1e-18;
  }

  /// Beam `b` (front triangle t, aperture triangle a): every stratum's corner landings on every
  /// receiver, the rays from the stratum's centre through the corners refracted by the back
  /// face and by t's plane; false where one reflects totally or turns away from the receivers.
  bool landings(uint32_t t, const std::array<Vec2, 3>& a, size_t b) {
    const Vec3& n = m_.normals[t];
    const Vec3& v0 = m_.verts[m_.tris[t][0]];
    for (int k = 0; k < ctrl_.strata; ++k) {
      const Vec2 uv = stratumCentre(k);
      for (int i = 0; i < 3; ++i) {
        const Vec3 o{a[i].x, a[i].y, 0.0};
        const Vec3 d =
            directionInGlass(opts_.light.sampleAt(o.x, o.y, uv.x, uv.y).direction, opts_.ior);
        if (!(dot(n, d) > 0)) return false;
        const Vec3 p = o + d * (dot(n, v0 - o) / dot(n, d));  // on t's plane
        const auto e = refract(d, -n, opts_.ior, 1.0);
        if (!e || !(e->z > 0)) return false;
        const Vec3 out = normalize(*e);
        for (size_t r = 0; r < nrec_; ++r) {
          const double s = (receivers_[r].z - p.z) / out.z;
          Vec2& px = ctrl_.px[((b * ctrl_.strata + k) * nrec_ + r) * 3 + i];
          receivers_[r].toPixel(p.x + s * out.x, p.y + s * out.y, px.x, px.y);
        }
      }
    }
    return true;
  }

  /// The aperture cells each beam's aperture triangle's box overlaps, in beam order (CSR).
  void cellLists() {
    ControlBeams& cb = ctrl_;
    size_t lit = 0;
    for (const Quanta q : cb.q) lit += q > 0;
    cb.sub = std::clamp(int(std::lround(std::sqrt(double(lit) / double(ncells_)))), 1, 64);
    cb.lx = opts_.nx * cb.sub;
    cb.ly = opts_.ny * cb.sub;
    auto range = [&](size_t b, int& i0, int& i1, int& j0, int& j1) {
      const std::array<Vec2, 3>& a = cb.apex[b];
      i0 = listColumn(std::min({a[0].x, a[1].x, a[2].x}));
      i1 = listColumn(std::max({a[0].x, a[1].x, a[2].x}));
      j0 = listRow(std::min({a[0].y, a[1].y, a[2].y}));
      j1 = listRow(std::max({a[0].y, a[1].y, a[2].y}));
    };
    cb.first.assign(size_t(cb.lx) * cb.ly + 1, 0);
    int i0, i1, j0, j1;
    for (size_t b = 0; b < cb.apex.size(); ++b) {
      if (cb.q[b] <= 0) continue;
      range(b, i0, i1, j0, j1);
      for (int j = j0; j <= j1; ++j)
        for (int i = i0; i <= i1; ++i) ++cb.first[size_t(j) * cb.lx + i + 1];
    }
    for (size_t c = 0; c + 1 < cb.first.size(); ++c) cb.first[c + 1] += cb.first[c];
    cb.list.resize(cb.first.back());
    std::vector<uint32_t> fill(cb.first.begin(), cb.first.end() - 1);
    for (size_t b = 0; b < cb.apex.size(); ++b) {
      if (cb.q[b] <= 0) continue;
      range(b, i0, i1, j0, j1);
      for (int j = j0; j <= j1; ++j)
        for (int i = i0; i <= i1; ++i) cb.list[fill[size_t(j) * cb.lx + i]++] = uint32_t(b);
    }
  }

  /// The list grid's column and row of aperture point (x, y) (monotone: a point inside a box
  /// falls in a square of the box's range).
  int listColumn(double x) const {
    const double w = opts_.width / ctrl_.lx;
    return std::clamp(int(std::floor((x + 0.5 * opts_.width) / w)), 0, ctrl_.lx - 1);
  }
  int listRow(double y) const {
    const double h = opts_.height / ctrl_.ly;
    return std::clamp(int(std::floor((y + 0.5 * opts_.height) / h)), 0, ctrl_.ly - 1);
  }

  void buildControl() {
    ControlBeams& cb = ctrl_;
    const size_t nt = m_.tris.size();
    cb.beam.assign(nt, kNoBeam);
    uint32_t beams = 0;
    for (size_t t = 0; t < nt; ++t)
      if (m_.kind[t] == Face::Front) cb.beam[t] = beams++;
    cb.side = 1;
    if (opts_.light.extended()) {
      const double room = kMaxControlBytes / (double(beams) * nrec_ * 3 * sizeof(Vec2));
      const double most = std::min({double(opts_.rays_per_cell), double(kMaxStrata), room});
      cb.side = std::max(1, int(std::floor(std::sqrt(most))));
    }
    cb.strata = cb.side * cb.side;
    cb.apex.resize(beams);
    cb.q.assign(beams, 0);
    cb.px.resize(size_t(beams) * cb.strata * nrec_ * 3);
    // Every front vertex's back point once (a vertex is the corner of about six triangles).
    std::vector<uint8_t> front(m_.verts.size(), 0);
    for (size_t t = 0; t < nt; ++t)
      if (cb.beam[t] != kNoBeam)
        for (uint32_t v : m_.tris[t]) front[v] = 1;
    std::vector<Vec2> back(m_.verts.size());
    tbb::parallel_for(tbb::blocked_range<size_t>(0, back.size(), 1024),
                      [&](const tbb::blocked_range<size_t>& r) {
                        for (size_t v = r.begin(); v < r.end(); ++v)
                          if (front[v]) back[v] = backPoint(m_.verts[v]);
                      });
    tbb::parallel_for(
        tbb::blocked_range<size_t>(0, nt, 256), [&](const tbb::blocked_range<size_t>& r) {
          for (size_t t = r.begin(); t < r.end(); ++t) {
            const uint32_t b = cb.beam[t];
            if (b == kNoBeam) continue;
            std::array<Vec2, 3>& a = cb.apex[b];
            if (!apexOf(uint32_t(t), back, a) || !landings(uint32_t(t), a, b)) continue;
            const Vec2 mid{(a[0].x + a[1].x + a[2].x) / 3, (a[0].y + a[1].y + a[2].y) / 3};
            cb.q[b] = static_cast<Quanta>(std::llround(directFlux(mid.x, mid.y, m_.normals[t])));
          }
        });
    cellLists();
  }

  /// Every control beam's exact images (per stratum, uniform over its corners' landings, a
  /// stratum's share of the flux), added to `total`.
  void addControl(Accum& total) const {
    const ControlBeams& cb = ctrl_;
    tbb::enumerable_thread_specific<Accum> accums([this] { return emptyAccum(); });
    const double cell_area = opts_.width / opts_.nx * (opts_.height / opts_.ny);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, cb.apex.size(), 1024),
                      [&](const tbb::blocked_range<size_t>& r) {
                        Accum& acc = accums.local();
                        for (size_t b = r.begin(); b < r.end(); ++b) {
                          if (cb.q[b] <= 0) continue;
                          const std::array<Vec2, 3>& a = cb.apex[b];
                          const double flux = triangleArea(a[0], a[1], a[2]) / cell_area *
                                              opts_.rays_per_cell * double(cb.q[b]) / cb.strata;
                          for (int k = 0; k < cb.strata; ++k)
                            for (size_t rc = 0; rc < nrec_; ++rc) {
                              const Vec2* p = &cb.px[((b * cb.strata + k) * nrec_ + rc) * 3];
                              spreadPixels(receivers_[rc], p[0], p[1], p[2], flux, acc.render[rc],
                                           &acc.half[rc], &acc.landed[rc]);
                            }
                        }
                      });
    for (const Accum& a : accums) add(total, a);
  }

  /// The control's share of a ray through aperture point (x, y) of cell `cell` from source
  /// stratum k, taken back: from every control beam whose aperture triangle holds the point,
  /// where the stratum's map sends it.
  void controlTakeBack(Accum& acc, double x, double y, int k) const {
    const ControlBeams& cb = ctrl_;
    const size_t square = size_t(listRow(y)) * cb.lx + listColumn(x);
    for (uint32_t j = cb.first[square]; j < cb.first[square + 1]; ++j) {
      const uint32_t b = cb.list[j];
      const std::array<Vec2, 3>& a = cb.apex[b];
      const double d =
          (a[1].x - a[0].x) * (a[2].y - a[0].y) - (a[2].x - a[0].x) * (a[1].y - a[0].y);
      const double l1 = ((x - a[0].x) * (a[2].y - a[0].y) - (a[2].x - a[0].x) * (y - a[0].y)) / d;
      const double l2 = ((a[1].x - a[0].x) * (y - a[0].y) - (x - a[0].x) * (a[1].y - a[0].y)) / d;
      const double l0 = 1.0 - l1 - l2;
      if (!(l0 >= 0 && l1 >= 0 && l2 >= 0)) continue;
      for (size_t r = 0; r < nrec_; ++r) {
        const Vec2* p = &cb.px[((size_t(b) * cb.strata + k) * nrec_ + r) * 3];
        const double col = l0 * p[0].x + l1 * p[1].x + l2 * p[2].x;
        const double row = l0 * p[0].y + l1 * p[1].y + l2 * p[2].y;
        if (!(col >= 0 && col < receivers_[r].res_x && row >= 0 && row < receivers_[r].res_y))
          continue;
        const size_t i = size_t(row) * receivers_[r].res_x + size_t(col);
        acc.render[r][i] -= cb.q[b];
        if (acc.odd) acc.half[r][i] -= cb.q[b];
        acc.landed[r] -= cb.q[b];
      }
    }
  }

  void exactBeam(Accum& acc, BeamShadows::Scratch& scratch, uint32_t t) {
    if (m_.kind[t] != Face::Front) return;
    const auto& tri = m_.tris[t];
    const Vec3 &a = m_.verts[tri[0]], &b = m_.verts[tri[1]], &c = m_.verts[tri[2]];
    const double area_xy = 0.5 * std::abs((b.x - a.x) * (c.y - a.y) - (c.x - a.x) * (b.y - a.y));
    const Vec3 centre = (a + b + c) / 3.0;
    if (!(area_xy > 0) || (opts_.aperture && !opts_.aperture(centre.x, centre.y))) return;
    Vec3 d;
    double trans = 1.0;
    if (mirror_) {
      // As mirrorBounce() meets it: the light coming down is reflected, all of it.
      const Vec3& n = m_.normals[t];
      if (!(dot(light_, n) < 0)) return;
      d = normalize(reflect(light_, n));
      if (slanted_) {
        if (d.z > 0) slantedBeam(acc, scratch, t, n, d);
        return;
      }
    } else {
      // As split() meets it: the vertical ray in the glass leaves through the triangle.
      const Vec3 up{0, 0, 1};
      const Vec3 nf = -m_.normals[t];
      if (!(dot(up, nf) < 0)) return;
      const auto e = refract(up, nf, opts_.ior, 1.0);
      if (!e) return;  // total internal reflection: no direct light
      d = normalize(*e);
      trans = 1.0 - fresnelReflectance(-dot(up, nf), -dot(*e, nf), opts_.ior, 1.0);
    }
    if (!(d.z > 0)) return;
    const double cell_area = opts_.width / opts_.nx * (opts_.height / opts_.ny);
    const double flux = area_xy / cell_area * opts_.rays_per_cell * double(q0_) * t_back_ * trans;
    for (size_t k = 0; k < nrec_; ++k) {
      spread(receivers_[k], a, b, c, d, flux, acc.render[k], &acc.half[k], &acc.exact_landed);
      if (opts_.context) spread(wide_[k], a, b, c, d, flux, acc.context[k], nullptr, nullptr);
    }
    // Less what the walls and taller facets intercept (the rays carry it on from there).
    if (shadows_ && shadows_->shadows(t, d, scratch, occluders_[t]))
      spreadPieces(acc, t, scratch.shadowed, d, -flux / area_xy);
  }

  /// Pieces of front triangle t's beam (plan polygons on its plane) leaving along d, `density`
  /// the flux per mm² of plan.
  void spreadPieces(Accum& acc, uint32_t t, const std::vector<BeamShadows::Piece>& pieces,
                    const Vec3& d, double density) const {
    const Vec3& a = m_.verts[m_.tris[t][0]];
    const Vec3& n = m_.normals[t];
    std::array<Vec3, BeamShadows::Piece::kMax> pts;
    std::array<Vec2, BeamShadows::Piece::kMax> px;
    for (const BeamShadows::Piece& piece : pieces) {
      double twice = 0;
      for (int i = 0; i < piece.n; ++i) {
        const BeamShadows::Point &p = piece.p[i], &q = piece.p[(i + 1) % piece.n];
        twice += p.x * q.y - q.x * p.y;
        pts[i] = {p.x, p.y, a.z - (n.x * (p.x - a.x) + n.y * (p.y - a.y)) / n.z};
      }
      const double flux = density * 0.5 * std::abs(twice);
      auto onto = [&](const Receiver& r, std::vector<Quanta>& img, std::vector<Quanta>* half,
                      Quanta* landed) {
        for (int i = 0; i < piece.n; ++i) {
          const double s = (r.z - pts[i].z) / d.z;
          r.toPixel(pts[i].x + s * d.x, pts[i].y + s * d.y, px[i].x, px[i].y);
        }
        // Most pieces are slivers along a wall that land inside one pixel: all of it there.
        const int col = int(std::floor(px[0].x)), row = int(std::floor(px[0].y));
        bool one = col >= 0 && col < r.res_x && row >= 0 && row < r.res_y;
        for (int i = 1; i < piece.n && one; ++i)
          one = int(std::floor(px[i].x)) == col && int(std::floor(px[i].y)) == row;
        if (one) {
          const auto q = static_cast<Quanta>(std::llround(flux));
          img[size_t(row) * r.res_x + col] += q;
          if (half) (*half)[size_t(row) * r.res_x + col] += q / 2;
          if (landed) *landed += q;
          return;
        }
        for (int i = 1; i + 1 < piece.n; ++i) {  // a fan, each triangle its plan's share
          const BeamShadows::Point &o = piece.p[0], &u = piece.p[i], &v = piece.p[i + 1];
          const double area = 0.5 * std::abs((u.x - o.x) * (v.y - o.y) - (v.x - o.x) * (u.y - o.y));
          spreadPixels(r, px[0], px[i], px[i + 1], density * area, img, half, landed);
        }
      };
      for (size_t k = 0; k < nrec_; ++k) {
        onto(receivers_[k], acc.render[k], &acc.half[k], &acc.exact_landed);
        if (opts_.context) onto(wide_[k], acc.context[k], nullptr, nullptr);
      }
    }
  }

  /// A mirror's beam off front triangle t under a slanted light: the aperture's rays that meet
  /// t's plane inside t are t projected along the light onto the aperture plane, clipped to
  /// the aperture's rectangle; that polygon, carried back onto t along the light, leaves along
  /// d. Less the walls' shadows on the light it receives and on the light it reflects, where
  /// the rectangle did not clip it (the rays take back what those leave: shadowTakeBack).
  void slantedBeam(Accum& acc, BeamShadows::Scratch& scratch, uint32_t t, const Vec3& n,
                   const Vec3& d) {
    const auto& tri = m_.tris[t];
    std::array<Vec2, 8> poly, next;
    int np = 3;
    for (int i = 0; i < 3; ++i) {
      const Vec3& v = m_.verts[tri[i]];
      const double s = (z_aperture_ - v.z) / light_.z;
      poly[i] = {v.x + s * light_.x, v.y + s * light_.y};
    }
    bool whole = true;
    for (int i = 0; i < 3; ++i)
      whole = whole && poly[i].x >= launch_.x0 && poly[i].x <= launch_.x1 &&
              poly[i].y >= launch_.y0 && poly[i].y <= launch_.y1;
    // Sutherland-Hodgman against the launch rectangle's four sides.
    for (int side = 0; side < 4 && np >= 3; ++side) {
      const int axis = side / 2;
      const double sign = side % 2 == 0 ? 1.0 : -1.0;
      const double bound = sign * (axis == 0 ? (sign > 0 ? launch_.x1 : launch_.x0)
                                             : (sign > 0 ? launch_.y1 : launch_.y0));
      auto inside = [&](const Vec2& q) { return sign * (axis == 0 ? q.x : q.y) <= bound; };
      int nn = 0;
      for (int i = 0; i < np; ++i) {
        const Vec2 &a = poly[i], &b = poly[(i + 1) % np];
        const bool ai = inside(a), bi = inside(b);
        if (ai != bi) {
          const double ca = axis == 0 ? a.x : a.y, cb = axis == 0 ? b.x : b.y;
          const double f = (sign * bound - ca) / (cb - ca);
          next[nn++] = {a.x + f * (b.x - a.x), a.y + f * (b.y - a.y)};
        }
        if (bi) next[nn++] = b;
      }
      poly = next;
      np = nn;
    }
    if (np < 3) return;
    double twice = 0;
    for (int i = 0; i < np; ++i)
      twice += poly[i].x * poly[(i + 1) % np].y - poly[(i + 1) % np].x * poly[i].y;
    const double area = 0.5 * std::abs(twice);
    if (!(area > 0)) return;
    const double cell_area = launch_.cellWidth(opts_.nx) * launch_.cellHeight(opts_.ny);
    const double flux = area / cell_area * opts_.rays_per_cell * double(q0_);
    // Back onto the triangle's plane along the light.
    const Vec3& a = m_.verts[tri[0]];
    std::array<Vec3, 8> pts;
    for (int i = 0; i < np; ++i) {
      const Vec3 P{poly[i].x, poly[i].y, z_aperture_};
      pts[i] = P + light_ * (dot(n, a - P) / dot(n, light_));
    }
    for (size_t k = 0; k < nrec_; ++k) {
      spreadPolygon(receivers_[k], pts.data(), np, d, flux, acc.render[k], &acc.half[k],
                    &acc.exact_landed);
      if (opts_.context)
        spreadPolygon(wide_[k], pts.data(), np, d, flux, acc.context[k], nullptr, nullptr);
    }
    if (!shadows_ || !whole) return;
    if (!shadows_->shadows(t, -light_, scratch, incoming_[t]) ||
        !shadows_->shadows(t, d, scratch, occluders_[t], true)) {
      incoming_[t].clear();
      occluders_[t].clear();
      return;
    }
    const Vec3 &va = m_.verts[tri[0]], &vb = m_.verts[tri[1]], &vc = m_.verts[tri[2]];
    const double plan =
        0.5 * std::abs((vb.x - va.x) * (vc.y - va.y) - (vc.x - va.x) * (vb.y - va.y));
    if (plan > 0) spreadPieces(acc, t, scratch.shadowed, d, -flux / plan);
  }

  /// `flux` leaving the convex polygon pts[0..n) along `d`, uniformly, over the pixels of
  /// receiver `r` it covers (fanned from its first corner).
  static void spreadPolygon(const Receiver& r, const Vec3* pts, int n, const Vec3& d, double flux,
                            std::vector<Quanta>& img, std::vector<Quanta>* half, Quanta* landed) {
    std::array<Vec2, 8> px;
    for (int i = 0; i < n; ++i) {
      const double s = (r.z - pts[i].z) / d.z;
      r.toPixel(pts[i].x + s * d.x, pts[i].y + s * d.y, px[i].x, px[i].y);
    }
    auto put = [&](int col, int row, Quanta q) {
      img[size_t(row) * r.res_x + col] += q;
      if (half) (*half)[size_t(row) * r.res_x + col] += q / 2;
      if (landed) *landed += q;
    };
    double total = 0;
    for (int i = 1; i + 1 < n; ++i) total += triangleArea(px[0], px[i], px[i + 1]);
    if (!(total > 1e-12)) {  // a beam focused to a line or a point
      double col = 0, row = 0;
      for (int i = 0; i < n; ++i) col += px[i].x / n, row += px[i].y / n;
      if (col >= 0 && col < r.res_x && row >= 0 && row < r.res_y)
        put(int(col), int(row), static_cast<Quanta>(std::llround(flux)));
      return;
    }
    for (int i = 1; i + 1 < n; ++i)
      pixelCoverage(px[0], px[i], px[i + 1], r.res_x, r.res_y, [&](int col, int row, double c) {
        put(col, row, static_cast<Quanta>(std::llround(flux * c / total)));
      });
  }

  /// `flux` leaving triangle (a, b, c) along `d`, over the pixels of receiver `r` it covers.
  static void spread(const Receiver& r, const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d,
                     double flux, std::vector<Quanta>& img, std::vector<Quanta>* half,
                     Quanta* landed) {
    auto land = [&](const Vec3& p) {
      const double s = (r.z - p.z) / d.z;
      Vec2 px;
      r.toPixel(p.x + s * d.x, p.y + s * d.y, px.x, px.y);
      return px;
    };
    spreadPixels(r, land(a), land(b), land(c), flux, img, half, landed);
  }

  /// `flux` spread uniformly over the pixel-space triangle (pa, pb, pc) of receiver `r`.
  static void spreadPixels(const Receiver& r, const Vec2& pa, const Vec2& pb, const Vec2& pc,
                           double flux, std::vector<Quanta>& img, std::vector<Quanta>* half,
                           Quanta* landed) {
    auto put = [&](int col, int row, Quanta q) {
      img[size_t(row) * r.res_x + col] += q;
      if (half) (*half)[size_t(row) * r.res_x + col] += q / 2;
      if (landed) *landed += q;
    };
    const double area = triangleArea(pa, pb, pc);
    if (!(area > 1e-12)) {  // a beam focused to a line or a point
      const double col = (pa.x + pb.x + pc.x) / 3, row = (pa.y + pb.y + pc.y) / 3;
      if (col >= 0 && col < r.res_x && row >= 0 && row < r.res_y)
        put(int(col), int(row), static_cast<Quanta>(std::llround(flux)));
      return;
    }
    pixelCoverage(pa, pb, pc, r.res_x, r.res_y, [&](int col, int row, double covered) {
      put(col, row, static_cast<Quanta>(std::llround(flux * covered / area)));
    });
  }

  /// Images and the flux budget as fractions of the flux sent. With the exact direct light, a
  /// pixel where the rays took back more than the exact image gave (noise, where intercepted
  /// beams crowd) could read below zero: light is not negative, so the images are clamped at
  /// zero (and each half within its image).
  TraceResult result(const Accum& total) const {
    const double qtot = double(total.sent);
    TraceResult res;
    for (size_t k = 0; k < nrec_; ++k) {
      Image img(receivers_[k].res_x, receivers_[k].res_y);
      Image half(receivers_[k].res_x, receivers_[k].res_y);
      for (size_t i = 0; i < img.pixels.size(); ++i) {
        const Quanta all = std::max<Quanta>(0, total.render[k][i]);
        img.pixels[i] = float(double(all) / qtot);
        half.pixels[i] = float(double(std::clamp<Quanta>(total.half[k][i], 0, all)) / qtot);
      }
      res.renders.push_back(std::move(img));
      res.half.push_back(std::move(half));
      if (opts_.context) {
        Image ctxi(wide_[k].res_x, wide_[k].res_y);
        for (size_t i = 0; i < ctxi.pixels.size(); ++i)
          ctxi.pixels[i] = float(double(std::max<Quanta>(0, total.context[k][i])) / qtot);
        res.context.push_back(std::move(ctxi));
      }
      res.budget.landed.push_back(double(total.landed[k]) / qtot);
    }
    FluxBudget& fb = res.budget;
    fb.incident = 1.0;
    fb.missed = double(total.missed) / qtot;
    fb.entered = double(total.sent - total.missed) / qtot;
    fb.reflected_back = double(total.reflected_back) / qtot;
    fb.forward = double(total.forward) / qtot;
    fb.trapped = double(total.trapped) / qtot;
    fb.negligible = double(total.negligible) / qtot;
    fb.lost_in_glass = double(total.lost) / qtot;
    fb.absorbed = double(total.absorbed) / qtot;
    fb.wall_hits = double(total.wall_hits) / qtot;
    fb.roulette = double(total.roulette_net) / qtot;
    res.direct_flux = double(total.exact_landed) / qtot;
    res.paths = nrays_;
    res.segments = total.segments;
    res.culled_segments = total.culled;
    res.vertical_segments = total.vertical;
    res.self_hits = total.self_hits;
    return res;
  }

  const TracerMesh& m_;
  const VerticalHits* vertical_;
  const std::vector<Receiver>& receivers_;
  const TraceOptions& opts_;
  size_t nrec_;
  std::vector<Receiver> wide_;
  int64_t ncells_ = 0;
  uint64_t nrays_ = 0;
  Quanta q0_ = 0, qmin_ = 0;
  Quanta qrr_ = 0;  ///< branches under this play roulette (TraceOptions::roulette; 0: none)
  double z_start_ = 0, z_aperture_ = 0;
  /// The rectangle the rays start over on the aperture plane, cell by cell of the object's
  /// grid (each launch cell its share of it): the object's, or wider under a slanted mirror.
  struct Launch {
    double x0, y0, x1, y1;
    double cellWidth(int nx) const { return (x1 - x0) / nx; }
    double cellHeight(int ny) const { return (y1 - y0) / ny; }
  } launch_{};
  bool mirror_ = false;
  bool slanted_ = false;  ///< a mirror's exact light under a slanted light (shadows taken back)
  Vec3 light_;            ///< the light's direction
  double front_low_ = 0;  ///< the lowest front vertex: below it a ray meets no front
  bool exact_ = false;    ///< the direct light is computed exactly (DirectLight::Exact applies)
  /// The exact direct light's shadows (a parallel beam along z; null elsewhere), and per
  /// triangle the triangles whose shadows its beam left out.
  std::unique_ptr<BeamShadows> shadows_;
  std::vector<std::vector<uint32_t>> occluders_;
  /// A slanted mirror's: per triangle, those whose shadows on the light it receives its beam
  /// left out.
  std::vector<std::vector<uint32_t>> incoming_;
  bool control_ = false;  ///< the direct light's control variate applies (buildControl)
  ControlBeams ctrl_;
  double t_back_ = 1.0;            ///< the back face's Fresnel transmission at normal incidence
  float lo_[3] = {}, hi_[3] = {};  ///< the mesh's bounding box, float32
};

}  // namespace

namespace {

double pathsOf(const TraceOptions& opts) { return double(opts.nx) * opts.ny * opts.rays_per_cell; }

}  // namespace

void Tracer::prepare(const TraceOptions& opts) const {
  commit(2 * pathsOf(opts));  // a path is two or three segments
}

TraceResult Tracer::trace(const std::vector<Receiver>& receivers, const TraceOptions& opts) const {
  const auto t0 = std::chrono::steady_clock::now();
  // The plan grid costs about what Embree spends on as many vertical rays as it holds
  // triangles, and a path starts with up to two of them: built where the paths are at least
  // half as many as the triangles (a milled solid's millions of triangles traced with a few
  // rays per design cell, for one, do without it).
  const double paths = pathsOf(opts);
  prepare(opts);
  const VerticalHits* vertical = nullptr;
  if (2 * paths >= double(impl_->tris.size())) {
    std::call_once(impl_->vertical_once, [&] {
      impl_->vertical = std::make_unique<VerticalHits>(impl_->verts, impl_->tris);
    });
    vertical = impl_->vertical.get();
  }
  TraceResult res = PathTracer(*impl_, vertical, bounds_, receivers, opts).run();
  res.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return res;
}

uint64_t rawEmbreeUpRays(const Tracer& tracer, double width, double height, int n_side) {
  std::atomic<uint64_t> hits{0};
  const double z0 = tracer.bounds().lo.z - 1.0;
  tracer.commit(double(n_side) * n_side);
  RTCScene scene = tracer.impl_->scene;
  tbb::parallel_for(tbb::blocked_range<int>(0, n_side), [&](const tbb::blocked_range<int>& r) {
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    RTCRayHit rh;
    uint64_t local = 0;
    for (int j = r.begin(); j < r.end(); ++j)
      for (int i = 0; i < n_side; ++i) {
        Vec3 o{-0.5 * width + (i + 0.5) * width / n_side,
               -0.5 * height + (j + 0.5) * height / n_side, z0};
        setRay(rh, o, {0, 0, 1});
        rtcIntersect1(scene, &ctx, &rh);
        local += rh.hit.geomID != RTC_INVALID_GEOMETRY_ID;
      }
    hits += local;
  });
  return hits;
}

}  // namespace caustica
