#include "meshio/mesh_io.h"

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

/// A count from a file header, for messages (it may be far beyond any integer type).
std::string countText(double n) {
  std::ostringstream os;
  os << std::setprecision(n < 1e15 ? 15 : 3) << n;
  return os.str();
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
    throw InputError(path + ": binary STL header says " + std::to_string(n) + " triangles (" +
                     std::to_string(expected) + " bytes) but the file has " +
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
    return InputError(path + ": malformed ASCII STL near facet " + std::to_string(line_tri) + ": " +
                      what);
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
      if (loop.size() != 3)
        throw bad("a facet needs exactly 3 vertices, has " + std::to_string(loop.size()));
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
        throw bad("vertex coordinates '" + sx.substr(0, 20) + " " + sy.substr(0, 20) + " " +
                  sz.substr(0, 20) + "' are not numbers");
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
          throw bad("face index " + std::to_string(i) + " names no vertex (" + std::to_string(n) +
                    " so far)");
        face.push_back(uint32_t(resolved));
      }
      if (face.size() < 3) throw bad("a face needs at least 3 vertices");
      for (size_t k = 1; k + 1 < face.size(); ++k)
        mesh.triangles.push_back({face[0], face[k], face[k + 1]});
    }
  }
  if (mesh.triangles.empty()) throw InputError(path + ": OBJ file has no faces");
  return mesh;
}

/// OFF, read by caustica itself: OpenMesh 9's OFF reader never returns on some truncated files
/// (found by fuzzing). "OFF", then counts "nv nf ne", nv vertices, nf faces "n i0 ... i(n-1)".
TriMesh readOff(const std::string& path) {
  const std::string data = readAll(path);
  // Comments run from '#' to the end of the line.
  std::string text;
  text.reserve(data.size());
  bool comment = false;
  for (char ch : data) {
    if (ch == '#') comment = true;
    if (ch == '\n') comment = false;
    text.push_back(comment ? ' ' : ch);
  }
  std::istringstream in(text);
  auto bad = [&](const std::string& what) { return InputError(path + ": malformed OFF: " + what); };
  std::string magic;
  in >> magic;
  if (magic != "OFF") throw bad("first word must be OFF");
  double nv = -1, nf = -1, ne = -1;
  in >> nv >> nf >> ne;
  if (!in || nv < 0 || nf < 0 || nv != std::floor(nv) || nf != std::floor(nf))
    throw bad("expected vertex, face and edge counts");
  if ((nv + nf) * 2 > double(data.size()))
    throw InputError(path + ": header claims " + countText(nv + nf) +
                     " elements but the file has only " + std::to_string(data.size()) + " bytes");
  TriMesh mesh;
  for (size_t i = 0; i < size_t(nv); ++i) {
    Vec3 v;
    if (!(in >> v.x >> v.y >> v.z))
      throw bad("vertex " + std::to_string(i) + " is missing or not numbers");
    checkVertex(path, v, 0);
    mesh.vertices.push_back(v);
  }
  std::vector<uint32_t> face;
  for (size_t f = 0; f < size_t(nf); ++f) {
    long n = 0;
    if (!(in >> n) || n < 3 || n > 1000000)
      throw bad("face " + std::to_string(f) + " needs a vertex count of at least 3");
    face.clear();
    for (long k = 0; k < n; ++k) {
      long i = -1;
      if (!(in >> i) || i < 0 || i >= long(nv))
        throw bad("face " + std::to_string(f) + " names a missing vertex");
      face.push_back(uint32_t(i));
    }
    std::string rest;
    std::getline(in, rest);  // optional colour
    for (size_t k = 1; k + 1 < face.size(); ++k)
      mesh.triangles.push_back({face[0], face[k], face[k + 1]});
  }
  if (mesh.triangles.empty()) throw InputError(path + ": mesh has no faces");
  return mesh;
}

struct PlyProperty {
  std::string name, type, count_type;  // count_type set for lists
};

struct PlyElement {
  std::string name;
  double count = 0;
  std::vector<PlyProperty> props;
};

struct PlyHeader {
  std::string format;
  std::vector<PlyElement> elements;
  double claimed = 0;  ///< elements in all, as the header says
};

InputError malformedPly(const std::string& path, const std::string& what) {
  return InputError(path + ": malformed PLY: " + what);
}

PlyHeader parsePlyHeader(const std::string& path, const std::string& text) {
  static const std::set<std::string> kTypes = {
      "char", "uchar", "short", "ushort", "int",   "uint",   "float",   "double",
      "int8", "uint8", "int16", "uint16", "int32", "uint32", "float32", "float64"};
  PlyHeader h;
  std::istringstream header(text);
  std::string line;
  std::getline(header, line);
  while (std::getline(header, line)) {
    std::istringstream ls(line);
    std::string key;
    ls >> key;
    if (key == "format") {
      std::string version;
      ls >> h.format >> version;
      if (h.format != "ascii" && h.format != "binary_little_endian" &&
          h.format != "binary_big_endian")
        throw malformedPly(path, "unknown format '" + h.format.substr(0, 30) + "'");
    } else if (key == "element") {
      PlyElement e;
      ls >> e.name >> e.count;
      if (!ls || e.count < 0 || e.count != std::floor(e.count))
        throw malformedPly(path, "'" + line.substr(0, 60) + "'");
      h.claimed += e.count;
      h.elements.push_back(e);
    } else if (key == "property") {
      if (h.elements.empty()) throw malformedPly(path, "a property before any element");
      PlyProperty p;
      ls >> p.type;
      if (p.type == "list") {
        ls >> p.count_type >> p.type;
        if (!kTypes.count(p.count_type))
          throw malformedPly(path, "unknown type '" + p.count_type.substr(0, 20) + "'");
      }
      ls >> p.name;
      if (!ls || !kTypes.count(p.type)) throw malformedPly(path, "'" + line.substr(0, 60) + "'");
      h.elements.back().props.push_back(p);
    } else if (key != "comment" && key != "obj_info" && !key.empty()) {
      throw malformedPly(path, "unknown keyword '" + key.substr(0, 40) + "'");
    }
  }
  if (h.format.empty()) throw malformedPly(path, "no format line");
  return h;
}

/// The values of a PLY body one by one, in its format (text, or binary in either byte order).
class PlyValues {
 public:
  PlyValues(const std::string& path, const std::string& data, size_t body,
            const std::string& format)
      : path_(path),
        data_(data),
        pos_(body),
        ascii_(format == "ascii"),
        swap_(format == "binary_big_endian"),
        text_(ascii_ ? data.substr(body) : std::string()) {}

  double next(const std::string& t) {
    if (ascii_) {
      double v;
      if (!(text_ >> v)) throw malformedPly(path_, "data ends early or is not numbers");
      return v;
    }
    const size_t n = sizeOf(t);
    if (pos_ + n > data_.size()) throw malformedPly(path_, "data ends early (truncated)");
    unsigned char b[8];
    std::memcpy(b, data_.data() + pos_, n);
    pos_ += n;
    if (swap_) std::reverse(b, b + n);
    if (t == "char" || t == "int8") return double(int8_t(b[0]));
    if (t == "uchar" || t == "uint8") return double(b[0]);
    if (t == "short" || t == "int16") return as<int16_t>(b);
    if (t == "ushort" || t == "uint16") return as<uint16_t>(b);
    if (t == "int" || t == "int32") return as<int32_t>(b);
    if (t == "uint" || t == "uint32") return as<uint32_t>(b);
    if (t == "float" || t == "float32") return as<float>(b);
    return as<double>(b);
  }

 private:
  static size_t sizeOf(const std::string& t) {
    if (t == "char" || t == "uchar" || t == "int8" || t == "uint8") return 1;
    if (t == "short" || t == "ushort" || t == "int16" || t == "uint16") return 2;
    if (t == "double" || t == "float64") return 8;
    return 4;
  }
  template <class T>
  static double as(const unsigned char* b) {
    T v;
    std::memcpy(&v, b, sizeof v);
    return double(v);
  }

  const std::string& path_;
  const std::string& data_;
  size_t pos_;
  bool ascii_, swap_;
  std::istringstream text_;
};

/// Reads one element's items: vertices (x, y, z) and faces (their index list, fanned into
/// triangles) go into `mesh`; everything else is read past.
void readPlyElement(const std::string& path, const PlyElement& e, PlyValues& values,
                    TriMesh& mesh) {
  const bool is_vertex = e.name == "vertex", is_face = e.name == "face";
  int ix = -1, iy = -1, iz = -1, ilist = -1;
  for (size_t k = 0; k < e.props.size(); ++k) {
    const PlyProperty& p = e.props[k];
    if (is_vertex && p.count_type.empty()) {
      if (p.name == "x") ix = int(k);
      if (p.name == "y") iy = int(k);
      if (p.name == "z") iz = int(k);
    }
    if (is_face && !p.count_type.empty() &&
        (p.name == "vertex_indices" || p.name == "vertex_index"))
      ilist = int(k);
  }
  if (is_vertex && (ix < 0 || iy < 0 || iz < 0))
    throw malformedPly(path, "the vertex element needs x, y and z");
  if (is_face && ilist < 0)
    throw malformedPly(path, "the face element needs a vertex_indices list");
  std::vector<uint32_t> face;
  for (size_t item = 0; item < size_t(e.count); ++item) {
    Vec3 v;
    for (size_t k = 0; k < e.props.size(); ++k) {
      const PlyProperty& p = e.props[k];
      if (p.count_type.empty()) {
        const double val = values.next(p.type);
        if (int(k) == ix) v.x = val;
        if (int(k) == iy) v.y = val;
        if (int(k) == iz) v.z = val;
        continue;
      }
      const double n = values.next(p.count_type);
      if (n < 0 || n > 1e6 || n != std::floor(n))
        throw malformedPly(path, "a list length of " + std::to_string(n));
      face.clear();
      for (size_t m = 0; m < size_t(n); ++m) {
        const double idx = values.next(p.type);
        if (int(k) != ilist) continue;
        if (idx < 0 || idx >= double(mesh.vertices.size()) || idx != std::floor(idx))
          throw malformedPly(path, "face " + std::to_string(item) + " names a missing vertex");
        face.push_back(uint32_t(idx));
      }
      if (int(k) != ilist) continue;
      if (face.size() < 3)
        throw malformedPly(path, "face " + std::to_string(item) + " has fewer than 3 vertices");
      for (size_t m = 1; m + 1 < face.size(); ++m)
        mesh.triangles.push_back({face[0], face[m], face[m + 1]});
    }
    if (is_vertex) {
      checkVertex(path, v, 0);
      mesh.vertices.push_back(v);
    }
  }
}

/// PLY (ASCII and binary, either byte order), read by caustica itself: OpenMesh 9's PLY reader
/// loops forever on some malformed headers (found by fuzzing). Reads the vertex element's
/// x, y, z and the face element's vertex index list; other elements and properties are skipped.
TriMesh readPly(const std::string& path) {
  const std::string data = readAll(path);
  const size_t end = data.find("end_header");
  if (data.rfind("ply", 0) != 0 || end == std::string::npos)
    throw malformedPly(path, "needs 'ply' first and an 'end_header'");
  size_t body = data.find('\n', end);
  if (body == std::string::npos) throw malformedPly(path, "nothing after end_header");
  ++body;
  const PlyHeader h = parsePlyHeader(path, data.substr(0, end));
  if (h.claimed > double(data.size() - body) + 1)
    throw InputError(path + ": header claims " + countText(h.claimed) +
                     " elements but the file has only " + std::to_string(data.size()) + " bytes");
  PlyValues values(path, data, body, h.format);
  TriMesh mesh;
  bool have_vertices = false, have_faces = false;
  for (const PlyElement& e : h.elements) {
    readPlyElement(path, e, values, mesh);
    have_vertices |= e.name == "vertex";
    have_faces |= e.name == "face";
  }
  if (!have_vertices || !have_faces) throw malformedPly(path, "needs a vertex and a face element");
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
  } else if (ext == ".ply") {
    mesh = readPly(path);
  } else if (ext == ".off") {
    mesh = readOff(path);
  } else {
    throw InputError(path + ": unknown mesh type '" + ext + "' (allowed: .stl, .obj, .ply, .off)");
  }
  weldExact(mesh);
  return mesh;
}

bool binaryStlHolds(const std::string& path, const TriMesh& mesh) {
  const std::string data = readAll(path);
  uint32_t n = 0;
  if (data.size() < 84) return false;
  std::memcpy(&n, data.data() + 80, 4);
  if (n != mesh.triangles.size() || data.size() != 84 + 50ull * n) return false;
  const char* p = data.data() + 84;
  for (uint32_t t = 0; t < n; ++t, p += 50) {
    float f[12];
    std::memcpy(f, p, sizeof f);
    for (int c = 0; c < 3; ++c) {
      const uint32_t vi = mesh.triangles[t][c];
      if (vi >= mesh.vertices.size()) return false;
      const Vec3& v = mesh.vertices[vi];
      if (double(f[3 + 3 * c]) != v.x || double(f[4 + 3 * c]) != v.y || double(f[5 + 3 * c]) != v.z)
        return false;
    }
  }
  return true;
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
      for (uint32_t v : t)
        CAUSTICA_CHECK(v < mesh.vertices.size(), "triangle names a missing vertex");
    if (ascii) {
      out << "solid caustica\n" << std::setprecision(9);
      for (const auto& t : mesh.triangles) {
        Vec3 n = normal(t);
        out << " facet normal " << float(n.x) << ' ' << float(n.y) << ' ' << float(n.z)
            << "\n  outer loop\n";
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
