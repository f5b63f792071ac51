#include "export/export.h"

#include <lib3mf/Model/COM/NMR_DLLInterfaces.h>
#include <tbb/parallel_for.h>

#include <OpenMesh/Core/IO/MeshIO.hh>
#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <exception>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "core/atomic_file.h"
#include "core/error.h"
#include "image/image.h"
#include "meshio/mesh_io.h"

namespace caustica {
namespace {

using namespace NMR;  // lib3mf 1.x's C-style API lives in namespace NMR
/// The mesh as OpenMesh's writers read one (OpenMesh::IO::BaseExporter), straight from its
/// arrays: building OpenMesh's own halfedge mesh first (a search of every vertex's outgoing
/// halfedges for each new face) took most of a PLY's time. Positions and faces only; OpenMesh
/// asks for nothing else where the options name nothing else.
class TriMeshExporter final : public OpenMesh::IO::BaseExporter {
 public:
  explicit TriMeshExporter(const TriMesh& m) : m_(m) {}

  OpenMesh::Vec3f point(OpenMesh::VertexHandle v) const override {
    const Vec3& p = m_.vertices[size_t(v.idx())];
    return {float(p.x), float(p.y), float(p.z)};
  }
  OpenMesh::Vec3d pointd(OpenMesh::VertexHandle v) const override {
    const OpenMesh::Vec3f p = point(v);
    return {p[0], p[1], p[2]};
  }
  bool is_point_double() const override { return false; }
  unsigned int get_vhandles(OpenMesh::FaceHandle f,
                            std::vector<OpenMesh::VertexHandle>& vs) const override {
    const auto& t = m_.triangles[size_t(f.idx())];
    vs.assign({OpenMesh::VertexHandle(int(t[0])), OpenMesh::VertexHandle(int(t[1])),
               OpenMesh::VertexHandle(int(t[2]))});
    return 3;
  }
  size_t n_vertices() const override { return m_.vertices.size(); }
  size_t n_faces() const override { return m_.triangles.size(); }
  size_t n_edges() const override { return 3 * m_.triangles.size() / 2; }
  bool is_triangle_mesh() const override { return true; }
  /// No custom properties: the writers look for them in a kernel.
  const OpenMesh::BaseKernel* kernel() override { return &no_properties_; }

  // What a mesh without normals, colours, texture coordinates or status holds.
  OpenMesh::Vec3f normal(OpenMesh::VertexHandle) const override { return {0, 0, 0}; }
  OpenMesh::Vec3d normald(OpenMesh::VertexHandle) const override { return {0, 0, 0}; }
  bool is_normal_double() const override { return false; }
  OpenMesh::Vec3uc color(OpenMesh::VertexHandle) const override { return {0, 0, 0}; }
  OpenMesh::Vec4uc colorA(OpenMesh::VertexHandle) const override { return {0, 0, 0, 0}; }
  OpenMesh::Vec3ui colori(OpenMesh::VertexHandle) const override { return {0, 0, 0}; }
  OpenMesh::Vec4ui colorAi(OpenMesh::VertexHandle) const override { return {0, 0, 0, 0}; }
  OpenMesh::Vec3f colorf(OpenMesh::VertexHandle) const override { return {0, 0, 0}; }
  OpenMesh::Vec4f colorAf(OpenMesh::VertexHandle) const override { return {0, 0, 0, 0}; }
  OpenMesh::Vec2f texcoord(OpenMesh::VertexHandle) const override { return {0, 0}; }
  OpenMesh::Vec2f texcoord(OpenMesh::HalfedgeHandle) const override { return {0, 0}; }
  OpenMesh::Attributes::StatusInfo status(OpenMesh::VertexHandle) const override { return {}; }
  OpenMesh::HalfedgeHandle getHeh(OpenMesh::FaceHandle, OpenMesh::VertexHandle) const override {
    return OpenMesh::HalfedgeHandle();
  }
  unsigned int get_face_texcoords(std::vector<OpenMesh::Vec2f>& t) const override {
    t.clear();
    return 0;
  }
  OpenMesh::Vec3f normal(OpenMesh::FaceHandle) const override { return {0, 0, 0}; }
  OpenMesh::Vec3d normald(OpenMesh::FaceHandle) const override { return {0, 0, 0}; }
  OpenMesh::Vec3uc color(OpenMesh::FaceHandle) const override { return {0, 0, 0}; }
  OpenMesh::Vec4uc colorA(OpenMesh::FaceHandle) const override { return {0, 0, 0, 0}; }
  OpenMesh::Vec3ui colori(OpenMesh::FaceHandle) const override { return {0, 0, 0}; }
  OpenMesh::Vec4ui colorAi(OpenMesh::FaceHandle) const override { return {0, 0, 0, 0}; }
  OpenMesh::Vec3f colorf(OpenMesh::FaceHandle) const override { return {0, 0, 0}; }
  OpenMesh::Vec4f colorAf(OpenMesh::FaceHandle) const override { return {0, 0, 0, 0}; }
  OpenMesh::Attributes::StatusInfo status(OpenMesh::FaceHandle) const override { return {}; }
  OpenMesh::Vec3uc color(OpenMesh::EdgeHandle) const override { return {0, 0, 0}; }
  OpenMesh::Vec4uc colorA(OpenMesh::EdgeHandle) const override { return {0, 0, 0, 0}; }
  OpenMesh::Vec3ui colori(OpenMesh::EdgeHandle) const override { return {0, 0, 0}; }
  OpenMesh::Vec4ui colorAi(OpenMesh::EdgeHandle) const override { return {0, 0, 0, 0}; }
  OpenMesh::Vec3f colorf(OpenMesh::EdgeHandle) const override { return {0, 0, 0}; }
  OpenMesh::Vec4f colorAf(OpenMesh::EdgeHandle) const override { return {0, 0, 0, 0}; }
  OpenMesh::Attributes::StatusInfo status(OpenMesh::EdgeHandle) const override { return {}; }
  int get_halfedge_id(OpenMesh::VertexHandle) override { return -1; }
  int get_halfedge_id(OpenMesh::FaceHandle) override { return -1; }
  int get_next_halfedge_id(OpenMesh::HalfedgeHandle) override { return -1; }
  int get_to_vertex_id(OpenMesh::HalfedgeHandle) override { return -1; }
  int get_face_id(OpenMesh::HalfedgeHandle) override { return -1; }
  OpenMesh::Attributes::StatusInfo status(OpenMesh::HalfedgeHandle) const override { return {}; }

 private:
  const TriMesh& m_;
  OpenMesh::BaseKernel no_properties_;
};

/// Writes `mesh` with OpenMesh's writer for `ext`, lets `edit` change the bytes (to state
/// units), then writes the result atomically.
void writeWithOpenMesh(const std::string& path, const std::string& ext, const TriMesh& mesh,
                       OpenMesh::IO::Options opt,
                       const std::function<std::string(std::string)>& edit) {
  static const bool quiet = [] {
    omerr().disable();
    omlog().disable();
    return true;
  }();
  (void)quiet;
  TriMeshExporter exporter(mesh);
  std::ostringstream bytes;
  if (!OpenMesh::IO::IOManager().write(bytes, ext, exporter, opt, 9))
    throw IoError(path + ": OpenMesh could not write the file");
  const std::string out = edit(std::move(bytes).str());
  writeFileAtomically(path,
                      [&](std::ostream& o) { o.write(out.data(), std::streamsize(out.size())); });
}

void check3mf(LIB3MFRESULT r, PLib3MFBase* obj, const std::string& what) {
  if (r == LIB3MF_OK) return;
  DWORD code = 0;
  LPCSTR msg = nullptr;
  if (obj) lib3mf_getlasterror(obj, &code, &msg);
  throw IoError(what + " (lib3mf error " + std::to_string(r) +
                (msg ? std::string(": ") + msg : "") + ")");
}

/// Releases a lib3mf object at scope exit.
struct Release {
  PLib3MFBase* p = nullptr;
  ~Release() {
    if (p) lib3mf_release(p);
  }
};

}  // namespace

void writeObj(const std::string& path, const TriMesh& mesh) {
  // Each coordinate as the shortest decimal that reads back as the same float32 (std::to_chars),
  // formatted in blocks on their own tasks and written in order: OpenMesh's stream writer took
  // 2.3 s for a 256² solid, ten times the other formats.
  constexpr size_t kBlock = 1 << 14;
  const size_t nv = mesh.vertices.size(), nt = mesh.triangles.size();
  const size_t vblocks = (nv + kBlock - 1) / kBlock, blocks = vblocks + (nt + kBlock - 1) / kBlock;
  std::vector<std::string> text(blocks);
  tbb::parallel_for(size_t(0), blocks, [&](size_t b) {
    std::string& out = text[b];
    char buf[64];
    auto put = [&](char* end) { out.append(buf, end); };
    if (b < vblocks) {
      out.reserve(40 * kBlock);
      for (size_t i = b * kBlock; i < std::min(nv, (b + 1) * kBlock); ++i) {
        char* p = buf;
        *p++ = 'v';
        for (int c = 0; c < 3; ++c) {
          *p++ = ' ';
          p = std::to_chars(p, buf + sizeof buf, float(mesh.vertices[i][c])).ptr;
        }
        *p++ = '\n';
        put(p);
      }
      return;
    }
    out.reserve(24 * kBlock);
    const size_t first = (b - vblocks) * kBlock;
    for (size_t i = first; i < std::min(nt, first + kBlock); ++i) {
      char* p = buf;
      *p++ = 'f';
      for (uint32_t v : mesh.triangles[i]) {
        CAUSTICA_CHECK(v < nv, "triangle names a missing vertex");
        *p++ = ' ';
        p = std::to_chars(p, buf + sizeof buf, v + 1).ptr;  // OBJ counts from 1
      }
      *p++ = '\n';
      put(p);
    }
  });
  writeFileAtomically(path, [&](std::ostream& o) {
    o << "# caustica caustic object, units: mm\n# " << nv << " vertices, " << nt << " faces\n";
    for (const std::string& t : text) o.write(t.data(), std::streamsize(t.size()));
  });
}

void writePly(const std::string& path, const TriMesh& mesh) {
  OpenMesh::IO::Options opt = OpenMesh::IO::Options::Binary | OpenMesh::IO::Options::LSB;
  writeWithOpenMesh(path, "ply", mesh, opt, [&](std::string s) {
    const size_t fmt = s.find('\n', s.find("format"));
    if (fmt == std::string::npos) throw IoError(path + ": OpenMesh wrote no PLY header");
    s.insert(fmt + 1, "comment caustica caustic object, units: mm\n");
    return s;
  });
}

/// The 3MF package as lib3mf writes it, kept in memory: lib3mf 1.8 throws from a destructor
/// (and so ends the process) when the file it writes to fails, on a full disk for one, so it
/// never sees the file: writeFileAtomically writes the bytes and reports a failure cleanly.
struct PackageBytes {
  std::string bytes;
  size_t at = 0;
  static unsigned int write(unsigned char* data, unsigned int n, void* self) {
    auto* p = static_cast<PackageBytes*>(self);
    if (p->at + n > p->bytes.size()) p->bytes.resize(p->at + n);
    std::memcpy(&p->bytes[p->at], data, n);
    p->at += n;
    return 0;
  }
  static unsigned int seek(unsigned long long to, void* self) {
    auto* p = static_cast<PackageBytes*>(self);
    if (to > p->bytes.size()) p->bytes.resize(size_t(to));
    p->at = size_t(to);
    return 0;
  }
};

void write3mf(const std::string& path, const TriMesh& mesh, const std::string& name) {
  Release model, obj, item, writer;
  PLib3MFModel* m = nullptr;
  check3mf(lib3mf_createmodel(&m), nullptr, path + ": cannot create a 3MF model");
  model.p = m;
  check3mf(lib3mf_model_setunit(m, MODELUNIT_MILLIMETER), m, path + ": cannot set the unit");
  PLib3MFModelMeshObject* mo = nullptr;
  check3mf(lib3mf_model_addmeshobject(m, &mo), m, path + ": cannot add a mesh");
  obj.p = mo;
  check3mf(lib3mf_object_setnameutf8(mo, name.c_str()), mo, path + ": cannot name the mesh");
  std::vector<MODELMESHVERTEX> verts(mesh.vertices.size());
  for (size_t i = 0; i < verts.size(); ++i)
    for (int c = 0; c < 3; ++c) verts[i].m_fPosition[c] = float(mesh.vertices[i][c]);
  std::vector<MODELMESHTRIANGLE> tris(mesh.triangles.size());
  for (size_t i = 0; i < tris.size(); ++i)
    for (int c = 0; c < 3; ++c) tris[i].m_nIndices[c] = mesh.triangles[i][c];
  check3mf(lib3mf_meshobject_setgeometry(mo, verts.data(), DWORD(verts.size()), tris.data(),
                                         DWORD(tris.size())),
           mo, path + ": cannot set the mesh geometry");
  PLib3MFModelBuildItem* bi = nullptr;
  check3mf(lib3mf_model_addbuilditem(m, mo, nullptr, &bi), m, path + ": cannot add the build item");
  item.p = bi;
  PLib3MFModelWriter* w = nullptr;
  check3mf(lib3mf_model_querywriter(m, "3mf", &w), m, path + ": no 3MF writer");
  writer.p = w;
  PackageBytes package;
  check3mf(lib3mf_writer_writetocallback(w, reinterpret_cast<void*>(&PackageBytes::write),
                                         reinterpret_cast<void*>(&PackageBytes::seek), &package),
           w, path + ": cannot write the 3MF package");
  writeFileAtomically(path, [&](std::ostream& o) {
    o.write(package.bytes.data(), std::streamsize(package.bytes.size()));
  });
}

TriMesh read3mf(const std::string& path) {
  Release model, reader, it;
  PLib3MFModel* m = nullptr;
  check3mf(lib3mf_createmodel(&m), nullptr, path + ": cannot create a 3MF model");
  model.p = m;
  PLib3MFModelReader* r = nullptr;
  check3mf(lib3mf_model_queryreader(m, "3mf", &r), m, path + ": no 3MF reader");
  reader.p = r;
  if (lib3mf_reader_readfromfileutf8(r, path.c_str()) != LIB3MF_OK)
    throw InputError(path + ": not a readable 3MF file");
  PLib3MFModelResourceIterator* iter = nullptr;
  check3mf(lib3mf_model_getmeshobjects(m, &iter), m, path + ": cannot list the meshes");
  it.p = iter;
  TriMesh out;
  BOOL more = false;
  while (lib3mf_resourceiterator_movenext(iter, &more) == LIB3MF_OK && more) {
    PLib3MFModelResource* res = nullptr;
    check3mf(lib3mf_resourceiterator_getcurrent(iter, &res), iter, path + ": cannot read a mesh");
    Release hold{res};
    DWORD nv = 0, nt = 0;
    lib3mf_meshobject_getvertexcount(res, &nv);
    lib3mf_meshobject_gettrianglecount(res, &nt);
    std::vector<MODELMESHVERTEX> verts(nv);
    std::vector<MODELMESHTRIANGLE> tris(nt);
    if (nv) lib3mf_meshobject_getvertices(res, verts.data(), nv, nullptr);
    if (nt) lib3mf_meshobject_gettriangleindices(res, tris.data(), nt, nullptr);
    const uint32_t base = uint32_t(out.vertices.size());
    for (const auto& v : verts)
      out.vertices.push_back({v.m_fPosition[0], v.m_fPosition[1], v.m_fPosition[2]});
    for (const auto& t : tris)
      out.triangles.push_back(
          {base + t.m_nIndices[0], base + t.m_nIndices[1], base + t.m_nIndices[2]});
  }
  if (out.triangles.empty()) throw InputError(path + ": 3MF file has no triangles");
  return out;
}

HeightmapInfo writeHeightmap(const std::string& base, const FacetField& f, int spc,
                             const std::function<bool(double, double)>& inside) {
  HeightmapInfo info;
  const double pitch = std::min(f.dx(), f.dy()) / spc;
  info.width = std::max(1, int(std::lround(f.width / pitch)));
  info.height = std::max(1, int(std::lround(f.height / pitch)));
  info.pixel_mm = pitch;
  Image z(info.width, info.height);
  std::vector<float> mask(size_t(info.width) * info.height, 1.f);
  info.z_min_mm = 1e300;
  info.z_max_mm = -1e300;
  for (int r = 0; r < info.height; ++r)
    for (int c = 0; c < info.width; ++c) {
      // Seen from above: column towards +x, row 0 at +y.
      const double x = -0.5 * f.width + (c + 0.5) * f.width / info.width;
      const double y = 0.5 * f.height - (r + 0.5) * f.height / info.height;
      const int i = std::clamp(int((x + 0.5 * f.width) / f.dx()), 0, f.nx - 1);
      const int j = std::clamp(int((y + 0.5 * f.height) / f.dy()), 0, f.ny - 1);
      if (inside && !inside(x, y)) {
        mask[size_t(r) * info.width + c] = 0.f;
        continue;  // z = 0: no material outside the outline
      }
      const double h = f.zAt(size_t(j) * f.nx + i, x, y);
      z.at(c, r) = float(h);
      info.z_min_mm = std::min(info.z_min_mm, h);
      info.z_max_mm = std::max(info.z_max_mm, h);
    }
  writeExr(base + ".exr", z);
  const double span = std::max(info.z_max_mm - info.z_min_mm, 1e-12);
  std::vector<float> grey(z.pixels.size());
  for (size_t k = 0; k < grey.size(); ++k)
    grey[k] = mask[k] > 0 ? float((z.pixels[k] - info.z_min_mm) / span) : 0.f;
  writePngGrey16(base + ".png", info.width, info.height, grey);
  if (inside) writePngGrey16(base + "_mask.png", info.width, info.height, mask);
  const nlohmann::json j = {
      {"units", "mm"},
      {"png", "16-bit grey: z = z_min_mm + value / 65535 * (z_max_mm - z_min_mm)"},
      {"exr", "float: z in mm"},
      {"mask", inside ? nlohmann::json(std::filesystem::path(base).filename().string() +
                                       "_mask.png: white where the object is "
                                       "(its outline); outside it the png and exr hold 0")
                      : nlohmann::json(nullptr)},
      {"z_min_mm", info.z_min_mm},
      {"z_max_mm", info.z_max_mm},
      {"pixel_mm", info.pixel_mm},
      {"size_px", {info.width, info.height}},
      {"size_mm", {f.width, f.height}},
      {"view", "from above (+z looking down): columns run towards +x, row 0 at +y"},
      {"origin",
       "pixel (0, 0) covers the corner x = -width/2, y = +height/2; z is the height above the flat "
       "back face"}};
  writeFileAtomically(base + ".json", [&](std::ostream& o) { o << j.dump(2) << '\n'; });
  return info;
}

const std::vector<MeshExporter>& meshExporters() {
  static const std::vector<MeshExporter> list = {
      {"stl", "stl", [](auto& p, auto& m, auto& o) { writeStl(p, m, o.ascii_stl); }},
      {"obj", "obj", [](auto& p, auto& m, auto&) { writeObj(p, m); }},
      {"ply", "ply", [](auto& p, auto& m, auto&) { writePly(p, m); }},
      {"3mf", "3mf", [](auto& p, auto& m, auto& o) { write3mf(p, m, o.name); }},
  };
  return list;
}

std::vector<ExportedFile> exportMesh(const std::string& dir, const std::string& stem,
                                     const TriMesh& mesh, const ExportOptions& opts) {
  const std::vector<MeshExporter>& list = meshExporters();
  std::vector<ExportedFile> files(list.size());
  std::vector<std::exception_ptr> failed(list.size());
  tbb::parallel_for(size_t(0), list.size(), [&](size_t i) {
    files[i] = {list[i].format, stem + "." + list[i].extension};
    try {
      list[i].write(dir + "/" + files[i].path, mesh, opts);
    } catch (...) {
      failed[i] = std::current_exception();
    }
  });
  // The first format's failure in the list's order (STL first), whichever failed first.
  for (const std::exception_ptr& e : failed)
    if (e) std::rethrow_exception(e);
  return files;
}

}  // namespace caustica
