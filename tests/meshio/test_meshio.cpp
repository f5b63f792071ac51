// Mesh files: STL round trips and the errors for broken files.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <map>

#include "core/error.h"
#include "core/rng.h"
#include "meshio/mesh_io.h"
#include "test_util.h"

namespace caustica {
namespace {

using testing::makeBox;
using testing::TempDir;

void expectSameMesh(const TriMesh& a, const TriMesh& b) {
  ASSERT_EQ(a.triangles.size(), b.triangles.size());
  ASSERT_EQ(a.vertices.size(), b.vertices.size());
  for (size_t t = 0; t < a.triangles.size(); ++t)
    for (int c = 0; c < 3; ++c) {
      const Vec3 &p = a.vertices[a.triangles[t][c]], &q = b.vertices[b.triangles[t][c]];
      EXPECT_EQ(p, q);  // float32 values survive both encodings exactly
    }
}

TEST(MeshIo, BinaryAndAsciiStlRoundTrip) {
  TempDir dir;
  TriMesh box = makeBox(10.5, 3.25, 2.125, 0.1);
  roundToFloat(box);
  for (bool ascii : {false, true}) {
    const std::string p = dir.file(ascii ? "a.stl" : "b.stl");
    writeStl(p, box, ascii);
    const TriMesh back = readMesh(p);
    expectSameMesh(box, back);
    EXPECT_EQ(signedVolume(back), signedVolume(box));
  }
}

TEST(MeshIo, BinaryStlHoldsExactlyTheMeshWritten) {
  TempDir dir;
  TriMesh box = makeBox(10.5, 3.25, 2.125, 0.1);
  roundToFloat(box);
  const std::string bin = dir.file("b.stl"), text = dir.file("a.stl");
  writeStl(bin, box);
  writeStl(text, box, true);
  EXPECT_TRUE(binaryStlHolds(bin, box));
  EXPECT_FALSE(binaryStlHolds(text, box));  // ASCII: read it instead
  TriMesh moved = box;
  moved.vertices[3].z += 1e-3;
  EXPECT_FALSE(binaryStlHolds(bin, moved));
  TriMesh fewer = box;
  fewer.triangles.pop_back();
  EXPECT_FALSE(binaryStlHolds(bin, fewer));
  TriMesh turned = box;
  std::swap(turned.triangles[0][1], turned.triangles[0][2]);
  EXPECT_FALSE(binaryStlHolds(bin, turned));
  EXPECT_THROW(binaryStlHolds(dir.file("missing.stl"), box), IoError);
}

TEST(MeshIo, BrokenStlIsABadInput) {
  TempDir dir;
  writeStl(dir.file("ok.stl"), makeBox(1, 1, 1));
  std::string data;
  {
    std::ifstream in(dir.file("ok.stl"), std::ios::binary);
    data.assign(std::istreambuf_iterator<char>(in), {});
  }
  {  // truncated
    std::ofstream(dir.file("trunc.stl"), std::ios::binary) << data.substr(0, data.size() - 7);
  }
  EXPECT_THROW(readMesh(dir.file("trunc.stl")), InputError);
  {  // a wrong triangle count
    std::string bad = data;
    bad[80] = 99;
    std::ofstream(dir.file("count.stl"), std::ios::binary) << bad;
  }
  EXPECT_THROW(readMesh(dir.file("count.stl")), InputError);
  {  // NaN vertex
    std::string bad = data;
    const float nan = NAN;
    std::memcpy(&bad[84 + 12], &nan, 4);
    std::ofstream(dir.file("nan.stl"), std::ios::binary) << bad;
  }
  EXPECT_THROW(readMesh(dir.file("nan.stl")), InputError);
  {
    std::ofstream(dir.file("garbage.stl"))
        << "solid x\n facet normal 0 0 1\n outer loop\n vertex 1 2 banana\n";
  }
  EXPECT_THROW(readMesh(dir.file("garbage.stl")), InputError);
  { std::ofstream(dir.file("empty.stl")); }
  EXPECT_THROW(readMesh(dir.file("empty.stl")), InputError);
  EXPECT_THROW(readMesh(dir.file("none.stl")), InputError);
  { std::ofstream(dir.file("x.xyz")) << "1 2 3"; }
  EXPECT_THROW(readMesh(dir.file("x.xyz")), InputError);
}

// Regression from fuzz_mesh: OpenMesh's OBJ reader aborted (assert) on this face line.
TEST(MeshIo, MalformedObjIsABadInput) {
  TempDir dir;
  for (const char* text :
       {"v 0 0 0\nv 1 1 0\nv 0 0 0\nf /1 2 3\n", "v 0 0 0\nf 1 2 3\n",
        "v 0 0 nan\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "v 0 0\n", "f 1 2\n", "# nothing\n"}) {
    { std::ofstream(dir.file("bad.obj")) << text; }
    EXPECT_THROW(readMesh(dir.file("bad.obj")), InputError) << text;
  }
  {
    std::ofstream(dir.file("rel.obj"))
        << "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf -3//1 -2//1 -1//1\n";
  }
  EXPECT_EQ(readMesh(dir.file("rel.obj")).triangles.size(), 1u);
}

TEST(MeshIo, ObjQuadIsTriangulated) {
  TempDir dir;
  {
    std::ofstream o(dir.file("quad.obj"));
    o << "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n";
  }
  const TriMesh m = readMesh(dir.file("quad.obj"));
  EXPECT_EQ(m.triangles.size(), 2u);
  EXPECT_EQ(m.vertices.size(), 4u);
}

// Regressions from fuzz_mesh: OpenMesh 9's PLY reader never returned on these headers.
TEST(MeshIo, PlyHeadersThatHungOpenMeshAreBadInputs) {
  TempDir dir;
  const char* headers[] = {
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\x01\x02\n0 0\n",
      "ply\nformat ascii 1.0\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n",
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nend_header\n0\n1\n2\n",
  };
  for (const char* h : headers) {
    { std::ofstream(dir.file("h.ply"), std::ios::binary) << h; }
    EXPECT_THROW(readMesh(dir.file("h.ply")), InputError) << h;
  }
  {
    std::ofstream(dir.file("ok.ply"))
        << "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
           "property float z\nelement face 1\nproperty list uchar int vertex_indices\n"
           "end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
  }
  EXPECT_EQ(readMesh(dir.file("ok.ply")).triangles.size(), 1u);
}

// Regression from fuzz_mesh (UBSan): a count beyond any integer type in an OFF header.
TEST(MeshIo, AstronomicalHeaderCountsAreBadInputs) {
  TempDir dir;
  { std::ofstream(dir.file("big.off")) << "OFF\n4" << std::string(120, '2') << " 1 0\n0 0 0\n"; }
  EXPECT_THROW(readMesh(dir.file("big.off")), InputError);
  {
    std::ofstream(dir.file("big.ply"))
        << "ply\nformat ascii 1.0\nelement vertex 1e300\nproperty float x\nend_header\n";
  }
  EXPECT_THROW(readMesh(dir.file("big.ply")), InputError);
}

TEST(MeshIo, FailedWriteLeavesNoFileAndKeepsTheOldOne) {
  TempDir dir;
  const std::string p = dir.file("keep.stl");
  writeStl(p, makeBox(1, 1, 1));
  const auto before = std::filesystem::file_size(p);
  TriMesh bad = makeBox(2, 2, 2);
  bad.triangles.push_back({0, 1, 99});  // the writer trips on the missing vertex
  EXPECT_ANY_THROW(writeStl(p, bad));
  EXPECT_EQ(std::filesystem::file_size(p), before);
  size_t files = 0;
  for (auto& e : std::filesystem::directory_iterator(dir.path())) files += e.is_regular_file();
  EXPECT_EQ(files, 1u);  // no temporary left behind
}

// weldExact against the plainest welding: one pass over the triangles, a point's index the
// number of distinct points met before it (a map by value). Random soups drawn from a few
// points, with -0.0 beside 0.0, NaN coordinates (each NaN vertex its own point), and vertices
// no triangle uses.
TEST(MeshIo, WeldExactMatchesAPlainWelding) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (int trial = 0; trial < 100; ++trial) {
    Rng r(uint64_t(trial), 31);
    std::vector<Vec3> pool;
    const int distinct = 1 + int(r.below(40));
    for (int i = 0; i < distinct; ++i)
      pool.push_back({double(r.below(4)) - 1.5, double(r.below(3)), r.uniform()});
    pool.push_back({0.0, 1.0, 2.0});
    pool.push_back({-0.0, 1.0, 2.0});
    pool.push_back({nan, 1.0, 2.0});
    TriMesh m;
    const int nv = 1 + int(r.below(300));
    for (int i = 0; i < nv; ++i) m.vertices.push_back(pool[r.below(uint32_t(pool.size()))]);
    const int nt = int(r.below(200));
    for (int t = 0; t < nt; ++t)
      m.triangles.push_back({uint32_t(r.below(uint32_t(nv))), uint32_t(r.below(uint32_t(nv))),
                             uint32_t(r.below(uint32_t(nv)))});
    // The reference.
    std::map<std::array<double, 3>, uint32_t> seen;
    std::vector<Vec3> points;
    std::vector<std::array<uint32_t, 3>> tris;
    for (const auto& t : m.triangles) {
      std::array<uint32_t, 3> out;
      for (int c = 0; c < 3; ++c) {
        const Vec3& v = m.vertices[t[c]];
        const std::array<double, 3> key = {v.x + 0.0, v.y + 0.0, v.z + 0.0};
        const bool has_nan = std::isnan(key[0]) || std::isnan(key[1]) || std::isnan(key[2]);
        auto it = has_nan ? seen.end() : seen.find(key);
        if (it == seen.end()) {
          const uint32_t id = uint32_t(points.size());
          if (!has_nan) seen[key] = id;
          points.push_back({key[0], key[1], key[2]});
          out[c] = id;
        } else {
          out[c] = it->second;
        }
      }
      tris.push_back(out);
    }
    // A NaN vertex used twice is one vertex of the input, so the same one; the reference gives
    // it a new index at every use: compare the NaN-free trials exactly, the others by shape.
    TriMesh w = m;
    weldExact(w);
    ASSERT_EQ(w.triangles.size(), tris.size()) << trial;
    for (size_t t = 0; t < tris.size(); ++t)
      for (int c = 0; c < 3; ++c) {
        const Vec3 &p = w.vertices[w.triangles[t][c]], &q = points[tris[t][c]];
        EXPECT_TRUE((p.x == q.x || (std::isnan(p.x) && std::isnan(q.x))) && p.y == q.y &&
                    p.z == q.z)
            << trial;
        EXPECT_FALSE(std::signbit(p.x) && p.x == 0) << "-0.0 kept, trial " << trial;
      }
    bool any_nan = false;
    for (const Vec3& p : points) any_nan = any_nan || std::isnan(p.x);
    if (!any_nan) {
      EXPECT_EQ(w.vertices.size(), points.size()) << trial;
      for (size_t t = 0; t < tris.size(); ++t) EXPECT_EQ(w.triangles[t], tris[t]) << trial;
    }
  }
}

}  // namespace
}  // namespace caustica
