#include "meshio/mesh_io.h"

#include <OpenMesh/Core/IO/MeshIO.hh>
#include <OpenMesh/Core/Mesh/PolyMesh_ArrayKernelT.hh>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <set>
#include <sstream>

#include "core/atomic_file.h"
#include "core/error.h"

namespace fs = std::filesystem;

namespace caustica {
namespace {

std::string lowerExtension(const std::string& path) {
  std::string ext = fs::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
  return ext;
}

std::string readAll(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError(path + ": cannot read the mesh file");
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void checkVertex(const std::string& path, const Vec3& v, size_t tri) {
  if (!isFinite(v))
    throw InputError(path + ": triangle " + std::to_string(tri) +
                     " has a vertex that is not finite (NaN or Inf)");
}

TriMesh readBinaryStl(const std::string& path, const std::string& data) {
  uint32_t n = 0;
  std::memcpy(&n, data.data() + 80, 4);
  const uint64_t expected = 84 + 50ull * n;
  if (data.size() != expected)
    throw InputError(path + ": binary STL header says " + std::to_string(n) +
                     " triangles (" + std::to_string(expected) + " bytes) but the file has " +
                     std::to_string(data.size()) + " bytes (truncated or wrong count)");
  if (n == 0) throw InputError(path + ": STL file has no triangles");
  TriMesh mesh;
  mesh.vertices.reserve(3ull * n);
  mesh.triangles.reserve(n);
  const char* p = data.data() + 84;
  for (uint32_t t = 0; t < n; ++t, p += 50) {
    float f[12];
    std::memcpy(f, p, sizeof f);
    for (int c = 0; c < 3; ++c) {
      Vec3 v{f[3 + 3 * c], f[4 + 3 * c], f[5 + 3 * c]};
      checkVertex(path, v, t);
      mesh.vertices.push_back(v);
    }
    mesh.triangles.push_back({3 * t, 3 * t + 1, 3 * t + 2});
  }
  return mesh;
}

TriMesh readAsciiStl(const std::string& path, const std::string& data) {
  std::istringstream in(data);
  std::string word;
  TriMesh mesh;
  size_t line_tri = 0;
  auto bad = [&](const std::string& what) -> InputError {
    return InputError(path + ": malformed ASCII STL near facet " + std::to_string(line_tri) +
                      ": " + what);
  };
  in >> word;  // "solid"
  std::string rest;
  std::getline(in, rest);
  std::vector<Vec3> loop;
  while (in >> word) {
    if (word == "facet") {
      std::getline(in, rest);  // normal nx ny nz: recomputed from the winding
      loop.clear();
    } else if (word == "outer") {
      in >> word;
      if (word != "loop") throw bad("expected 'outer loop'");
    } else if (word == "vertex") {
      std::string sx, sy, sz;
      if (!(in >> sx >> sy >> sz)) throw bad("a vertex needs three numbers");
      Vec3 v;
      try {
        size_t a, b, c;
        // STL stores float32: parse, then round as a binary STL would.
        v = {float(std::stod(sx, &a)), float(std::stod(sy, &b)), float(std::stod(sz, &c))};
        if (a != sx.size() || b != sy.size() || c != sz.size()) throw std::invalid_argument("");
      } catch (const std::exception&) {
        throw bad("vertex coordinates '" + sx + " " + sy + " " + sz + "' are not numbers");
      }
      checkVertex(path, v, line_tri);
      loop.push_back(v);
    } else if (word == "endloop") {
      if (loop.size() != 3) throw bad("a facet needs exactly 3 vertices, has " + std::to_string(loop.size()));
    } else if (word == "endfacet") {
      if (loop.size() != 3) throw bad("facet ended without 3 vertices");
      uint32_t b = uint32_t(mesh.vertices.size());
      mesh.vertices.insert(mesh.vertices.end(), loop.begin(), loop.end());
      mesh.triangles.push_back({b, b + 1, b + 2});
      loop.clear();
      ++line_tri;
    } else if (word == "endsolid") {
      break;
    } else {
      throw bad("unexpected '" + word.substr(0, 40) + "'");
    }
  }
  if (!loop.empty()) throw bad("file ends inside a facet (truncated)");
  if (mesh.triangles.empty()) throw InputError(path + ": STL file has no triangles");
  return mesh;
}

/// Wavefront OBJ, read by caustica itself: OpenMesh 9's OBJ reader aborts on malformed face
/// lines (found by fuzzing). Reads 'v' and 'f' statements (indices 'i', 'i/t', 'i//n', 'i/t/n',
/// negative = relative); other statements (vt, vn, g, o, s, usemtl, ...) are ignored.
TriMesh readObj(const std::string& path) {
  std::istringstream in(readAll(path));
  TriMesh mesh;
  std::string line;
  size_t line_no = 0;
  auto bad = [&](const std::string& what) {
    return InputError(path + ": line " + std::to_string(line_no) + ": " + what);
  };
  std::vector<uint32_t> face;
  while (std::getline(in, line)) {
    ++line_no;
    std::istringstream ls(line);
    std::string key;
    ls >> key;
    if (key == "v") {
      std::string sx, sy, sz;
      if (!(ls >> sx >> sy >> sz)) throw bad("a vertex needs three coordinates");
      Vec3 v;
      try {
        size_t a, b, c;
        v = {std::stod(sx, &a), std::stod(sy, &b), std::stod(sz, &c)};
        if (a != sx.size() || b != sy.size() || c != sz.size()) throw std::invalid_argument("");
      } catch (const std::exception&) {
        throw bad("vertex coordinates '" + sx.substr(0, 20) + " " + sy.substr(0, 20) + " " + sz.substr(0, 20) + "' are not numbers");
      }
      if (!isFinite(v)) throw bad("a vertex that is not finite (NaN or Inf)");
      mesh.vertices.push_back(v);
    } else if (key == "f") {
      face.clear();
      std::string tok;
      while (ls >> tok) {
        const std::string idx = tok.substr(0, tok.find('/'));
        long i = 0;
        try {
          size_t used;
          i = std::stol(idx, &used);
          if (used != idx.size()) throw std::invalid_argument("");
        } catch (const std::exception&) {
          throw bad("face index '" + tok.substr(0, 20) + "' is not an integer");
        }
        const long n = long(mesh.vertices.size());
        const long resolved = i > 0 ? i - 1 : n + i;
        if (i == 0 || resolved < 0 || resolved >= n)
          throw bad("face index " + std::to_string(i) + " names no vertex (" + std::to_string(n) + " so far)");
        face.push_back(uint32_t(resolved));
      }
      if (face.size() < 3) throw bad("a face needs at least 3 vertices");
      for (size_t k = 1; k + 1 < face.size(); ++k) mesh.triangles.push_back({face[0], face[k], face[k + 1]});
    }
  }
  if (mesh.triangles.empty()) throw InputError(path + ": OBJ file has no faces");
  return mesh;
}

/// Checks a PLY or OFF header before OpenMesh sees the file: OpenMesh 9's PLY reader loops
/// forever on an unknown header keyword (found by fuzzing), and both readers allocate whatever
/// counts a header claims. Element counts must fit in the file (at least 2 bytes each).
void preflightHeader(const std::string& path, const std::string& ext) {
  const std::string data = readAll(path);
  if (data.empty()) throw InputError(path + ": mesh file is empty (0 bytes)");
  std::istringstream in(data.substr(0, std::min<size_t>(data.size(), 1 << 16)));
  auto bad = [&](const std::string& what) { return InputError(path + ": malformed " + ext.substr(1) + " header: " + what); };
  double claimed = 0;
  std::string line;
  if (ext == ".ply") {
    // A strict subset of PLY: 'ply', a format line, elements each followed by their
    // properties, a vertex element with x, y, z and a face element with a list property.
    std::getline(in, line);
    if (line != "ply" && line != "ply\r") throw bad("first line must be 'ply'");
    std::getline(in, line);
    if (line.rfind("format ascii 1.0", 0) != 0 && line.rfind("format binary_little_endian 1.0", 0) != 0 &&
        line.rfind("format binary_big_endian 1.0", 0) != 0)
      throw bad("second line must be 'format ascii|binary_little_endian|binary_big_endian 1.0'");
    bool ended = false, face_list = false;
    std::string element;
    std::set<std::string> vertex_props, elements;
    while (std::getline(in, line)) {
      if (!line.empty() && line.back() == '\r') line.pop_back();
      std::istringstream ls(line);
      std::string key;
      ls >> key;
      if (key == "end_header") {
        ended = true;
        break;
      }
      if (key == "element") {
        double n = -1;
        ls >> element >> n;
        if (!ls || n < 0 || !elements.insert(element).second) throw bad("'" + line.substr(0, 60) + "'");
        claimed += n;
      } else if (key == "property") {
        if (element.empty()) throw bad("a property before any element");
        std::string type, name;
        ls >> type;
        if (type == "list") {
          std::string count_type, item_type;
          ls >> count_type >> item_type >> name;
          if (element == "face") face_list = true;
        } else {
          ls >> name;
        }
        if (!ls) throw bad("'" + line.substr(0, 60) + "'");
        if (element == "vertex") vertex_props.insert(name);
      } else if (key != "comment" && key != "obj_info" && !key.empty()) {
        throw bad("unknown keyword '" + key.substr(0, 40) + "'");
      }
    }
    if (!ended) throw bad("no 'end_header' in the first 64 KiB");
    if (!elements.count("vertex") || !vertex_props.count("x") || !vertex_props.count("y") || !vertex_props.count("z"))
      throw bad("needs a vertex element with x, y and z");
    if (!elements.count("face") || !face_list) throw bad("needs a face element with a list of vertex indices");
  } else {  // .off
    std::string magic;
    in >> magic;
    if (magic.find("OFF") == std::string::npos) throw bad("first word must be OFF");
    double nv = -1, nf = -1;
    in >> nv >> nf;
    if (!in || nv < 0 || nf < 0) throw bad("expected vertex and face counts");
    claimed = nv + nf;
  }
  if (claimed * 2 > double(data.size()))
    throw InputError(path + ": header claims " + std::to_string(size_t(claimed)) +
                     " elements but the file has only " + std::to_string(data.size()) + " bytes");
}

TriMesh readWithOpenMesh(const std::string& path) {
  using PolyMesh = OpenMesh::PolyMesh_ArrayKernelT<>;
  // OpenMesh reports on its own streams; caustica reports through its errors instead.
  static const bool quiet = [] {
    omerr().disable();
    omlog().disable();
    omout().disable();
    return true;
  }();
  (void)quiet;
  const std::string ext = lowerExtension(path);
  if (ext == ".ply" || ext == ".off") preflightHeader(path, ext);
  PolyMesh pm;
  OpenMesh::IO::Options opt;
  if (!OpenMesh::IO::read_mesh(pm, path, opt))
    throw InputError(path + ": OpenMesh cannot read this file as a mesh");
  TriMesh mesh;
  for (auto v : pm.vertices()) {
    auto p = pm.point(v);
    mesh.vertices.push_back({p[0], p[1], p[2]});
    checkVertex(path, mesh.vertices.back(), 0);
  }
  for (auto f : pm.faces()) {
    std::vector<uint32_t> ids;
    for (auto v : pm.fv_range(f)) ids.push_back(uint32_t(v.idx()));
    for (size_t i = 1; i + 1 < ids.size(); ++i) mesh.triangles.push_back({ids[0], ids[i], ids[i + 1]});
  }
  if (mesh.triangles.empty()) throw InputError(path + ": mesh has no faces");
  return mesh;
}

}  // namespace

TriMesh readMesh(const std::string& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw InputError(path + ": mesh file does not exist");
  if (fs::is_directory(path, ec)) throw InputError(path + ": is a folder, not a mesh file");
  const std::string ext = lowerExtension(path);
  TriMesh mesh;
  if (ext == ".stl") {
    const std::string data = readAll(path);
    if (data.empty()) throw InputError(path + ": mesh file is empty (0 bytes)");
    bool binary = data.size() >= 84;
    if (binary) {
      uint32_t n = 0;
      std::memcpy(&n, data.data() + 80, 4);
      const bool size_matches = data.size() == 84 + 50ull * n;
      const bool looks_ascii = data.compare(0, 5, "solid") == 0 &&
                               data.find("facet", 5) != std::string::npos && !size_matches;
      binary = !looks_ascii;
    } else if (data.compare(0, 5, "solid") != 0) {
      throw InputError(path + ": too short for a binary STL (" + std::to_string(data.size()) +
                       " bytes, at least 84) and not ASCII STL");
    }
    mesh = binary ? readBinaryStl(path, data) : readAsciiStl(path, data);
  } else if (ext == ".obj") {
    mesh = readObj(path);
  } else if (ext == ".ply" || ext == ".off") {
    mesh = readWithOpenMesh(path);
  } else {
    throw InputError(path + ": unknown mesh type '" + ext + "' (allowed: .stl, .obj, .ply, .off)");
  }
  weldExact(mesh);
  return mesh;
}

void writeStl(const std::string& path, const TriMesh& mesh, bool ascii) {
  CAUSTICA_CHECK(mesh.triangles.size() < UINT32_MAX, "too many triangles for STL");
  auto normal = [&](const std::array<uint32_t, 3>& t) {
    const Vec3 &a = mesh.vertices[t[0]], &b = mesh.vertices[t[1]], &c = mesh.vertices[t[2]];
    Vec3 n = cross(b - a, c - a);
    double l = length(n);
    return l > 0 ? n / l : Vec3{0, 0, 0};
  };
  writeFileAtomically(path, [&](std::ostream& out) {
    for (const auto& t : mesh.triangles)
      for (uint32_t v : t) CAUSTICA_CHECK(v < mesh.vertices.size(), "triangle names a missing vertex");
    if (ascii) {
      out << "solid caustica\n" << std::setprecision(9);
      for (const auto& t : mesh.triangles) {
        Vec3 n = normal(t);
        out << " facet normal " << float(n.x) << ' ' << float(n.y) << ' ' << float(n.z) << "\n  outer loop\n";
        for (uint32_t vi : t) {
          const Vec3& v = mesh.vertices[vi];
          out << "   vertex " << float(v.x) << ' ' << float(v.y) << ' ' << float(v.z) << '\n';
        }
        out << "  endloop\n endfacet\n";
      }
      out << "endsolid caustica\n";
      return;
    }
    char header[80] = {};
    std::snprintf(header, sizeof header, "caustica binary STL, units: mm");
    out.write(header, 80);
    uint32_t n = uint32_t(mesh.triangles.size());
    out.write(reinterpret_cast<const char*>(&n), 4);
    for (const auto& t : mesh.triangles) {
      Vec3 nn = normal(t);
      float rec[12] = {float(nn.x), float(nn.y), float(nn.z)};
      for (int c = 0; c < 3; ++c) {
        const Vec3& v = mesh.vertices[t[c]];
        rec[3 + 3 * c] = float(v.x);
        rec[4 + 3 * c] = float(v.y);
        rec[5 + 3 * c] = float(v.z);
      }
      out.write(reinterpret_cast<const char*>(rec), sizeof rec);
      const uint16_t attr = 0;
      out.write(reinterpret_cast<const char*>(&attr), 2);
    }
  });
}

}  // namespace caustica
