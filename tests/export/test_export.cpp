// Every export re-reads to the same mesh (same float32 vertices, same triangles), states mm,
// and the heightmap's scale reproduces the surface.
#include <gtest/gtest.h>

#include <OpenMesh/Core/IO/MeshIO.hh>
#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "core/error.h"
#include "core/rng.h"
#include "export/export.h"
#include "export/step.h"
#include "geometry/planar_regions.h"
#include "geometry/solid.h"
#include "image/image.h"
#include "meshio/mesh_io.h"
#include "test_util.h"

namespace caustica {
namespace {

using testing::TempDir;

TriMesh sampleSolid(FacetField* out = nullptr) {
  FacetField f;
  f.nx = 5;
  f.ny = 4;
  f.width = 10;
  f.height = 8;
  Rng rng(4);
  for (size_t c = 0; c < f.cells(); ++c) {
    f.z0.push_back(4 + rng.uniform());
    f.a.push_back(0.4 * rng.uniform() - 0.2);
    f.b.push_back(0.4 * rng.uniform() - 0.2);
  }
  if (out) *out = f;
  TriMesh m = buildSolid(f);
  roundToFloat(m);
  weldExact(m);
  return m;
}

/// Same triangles over the same vertices: exactly, or within `tol_mm` (lib3mf 1.8 writes six
/// decimals: coordinates come back within 1e-6 mm, a nanometre).
void expectSame(const TriMesh& a, const TriMesh& b, const std::string& what, double tol_mm = 0) {
  ASSERT_EQ(a.vertices.size(), b.vertices.size()) << what;
  ASSERT_EQ(a.triangles.size(), b.triangles.size()) << what;
  for (size_t t = 0; t < a.triangles.size(); ++t)
    for (int c = 0; c < 3; ++c) {
      const Vec3 &p = a.vertices[a.triangles[t][c]], &q = b.vertices[b.triangles[t][c]];
      for (int k = 0; k < 3; ++k)
        ASSERT_LE(std::abs(p[k] - q[k]), tol_mm) << what << " triangle " << t;
    }
}

std::string slurp(const std::string& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), {});
}

TEST(Export, EveryFormatReReadsToTheSameMesh) {
  TempDir dir;
  const TriMesh m = sampleSolid();
  writeStl(dir.file("b.stl"), m, false);
  writeStl(dir.file("a.stl"), m, true);
  writeObj(dir.file("m.obj"), m);
  writePly(dir.file("m.ply"), m);
  write3mf(dir.file("m.3mf"), m, "caustic");
  expectSame(m, readMesh(dir.file("b.stl")), "binary STL");
  expectSame(m, readMesh(dir.file("a.stl")), "ASCII STL");
  TriMesh obj = readMesh(dir.file("m.obj"));  // decimal text, read as double: round like the rest
  roundToFloat(obj);
  expectSame(m, obj, "OBJ");
  expectSame(m, readMesh(dir.file("m.ply")), "PLY");
  TriMesh t = read3mf(dir.file("m.3mf"));
  weldExact(t);
  expectSame(m, t, "3MF", 1e-6);
  EXPECT_NE(slurp(dir.file("m.obj")).find("units: mm"), std::string::npos);
  EXPECT_NE(slurp(dir.file("m.ply")).find("comment caustica caustic object, units: mm"),
            std::string::npos);
  EXPECT_NE(slurp(dir.file("b.stl")).find("units: mm"), std::string::npos);
}

// writePly hands OpenMesh's PLY writer the mesh's own arrays: the file is, byte for byte but
// for the units comment, what the writer makes of OpenMesh's own halfedge mesh built from the
// same triangles (the way writePly went before).
TEST(Export, PlyIsWhatOpenMeshWritesOfItsOwnMesh) {
  TempDir dir;
  const TriMesh m = sampleSolid();
  writePly(dir.file("m.ply"), m);
  std::string ours = slurp(dir.file("m.ply"));
  const std::string comment = "comment caustica caustic object, units: mm\n";
  const size_t at = ours.find(comment);
  ASSERT_NE(at, std::string::npos);
  ours.erase(at, comment.size());
  using OMesh = OpenMesh::TriMesh_ArrayKernelT<>;
  OMesh om;
  std::vector<OMesh::VertexHandle> vh;
  for (const Vec3& v : m.vertices)
    vh.push_back(om.add_vertex(OMesh::Point(float(v.x), float(v.y), float(v.z))));
  for (const auto& t : m.triangles)
    ASSERT_TRUE(om.add_face(vh[t[0]], vh[t[1]], vh[t[2]]).is_valid());
  std::ostringstream theirs;
  ASSERT_TRUE(OpenMesh::IO::write_mesh(
      om, theirs, "ply", OpenMesh::IO::Options::Binary | OpenMesh::IO::Options::LSB, 9));
  EXPECT_EQ(ours, theirs.str());
}

// writeStep's face-by-face check says what OCCT's analyser of the whole solid says: valid on
// the B-reps of random solids, invalid on each of them with a face missing (not closed), a
// face turned over (badly oriented) or a vertex moved off its edges (a geometric fault).
TEST(Step, FaceByFaceCheckAgreesWithTheAnalyser) {
  for (uint64_t seed = 1; seed <= 6; ++seed) {
    FacetField f;
    f.nx = 4 + int(seed % 3);
    f.ny = 3 + int(seed % 2);
    f.width = 12;
    f.height = 9;
    Rng rng(seed);
    for (size_t c = 0; c < f.cells(); ++c) {
      f.z0.push_back(3 + 2 * rng.uniform());
      f.a.push_back(0.6 * rng.uniform() - 0.3);
      f.b.push_back(0.6 * rng.uniform() - 0.3);
    }
    TriMesh m = buildSolid(f);
    roundToFloat(m);
    weldExact(m);
    const std::vector<PlanarRegion> regions = planarRegions(m);
    for (const BrepFault fault : {BrepFault::None, BrepFault::MissingFace, BrepFault::ReversedFace,
                                  BrepFault::MovedVertex}) {
      const BrepChecks c = compareBrepChecks(m, regions, fault);
      const bool valid = fault == BrepFault::None;
      EXPECT_EQ(c.analyser, valid) << "seed " << seed << " fault " << int(fault);
      EXPECT_EQ(c.face_by_face, valid) << "seed " << seed << " fault " << int(fault);
    }
  }
}

TEST(Export, HeightmapScaleReproducesTheSurface) {
  TempDir dir;
  FacetField f;
  sampleSolid(&f);
  const HeightmapInfo info = writeHeightmap(dir.file("hm"), f, 4);
  EXPECT_EQ(info.width, 20);
  EXPECT_EQ(info.height, 16);
  const Image png = loadLuminance(dir.file("hm.png"));  // 16-bit: read as stored
  const Image exr = loadLuminance(dir.file("hm.exr"));
  std::ifstream js(dir.file("hm.json"));
  const auto j = nlohmann::json::parse(js);
  EXPECT_EQ(j["units"], "mm");
  const double zmin = j["z_min_mm"], zmax = j["z_max_mm"];
  for (int r = 0; r < info.height; ++r)
    for (int c = 0; c < info.width; ++c) {
      const double from_png = zmin + png.at(c, r) * (zmax - zmin);
      EXPECT_NEAR(from_png, exr.at(c, r), (zmax - zmin) / 65535.0 + 1e-6);
    }
  // Row 0 is at +y, column 0 at -x: pixel (0, 0) samples the cell at the top-left seen from above.
  const double x = -0.5 * f.width + 0.5 * info.pixel_mm, y = 0.5 * f.height - 0.5 * info.pixel_mm;
  EXPECT_NEAR(exr.at(0, 0), f.zAt(size_t(f.ny - 1) * f.nx, x, y), 1e-5);
}

TEST(Export, UnwritableFolderIsAnIoError) {
  const TriMesh m = sampleSolid();
  EXPECT_THROW(writeObj("/proc/nonexistent/m.obj", m), IoError);
  EXPECT_THROW(write3mf("/proc/nonexistent/m.3mf", m, "x"), IoError);
}

/// A random facet field closed into a solid, as the design writes it (regions re-cut).
TriMesh randomSolid(uint64_t seed, int nx, int ny) {
  Rng rng(seed, 5);
  FacetField f;
  f.nx = nx;
  f.ny = ny;
  f.width = 5 + 30 * rng.uniform();
  f.height = 5 + 30 * rng.uniform();
  const double slope = std::tan((5 + 30 * rng.uniform()) * M_PI / 180);
  for (size_t c = 0; c < f.cells(); ++c) {
    f.z0.push_back(1 + slope * (f.dx() + f.dy()) + 2 * rng.uniform());
    f.a.push_back(slope * (2 * rng.uniform() - 1));
    f.b.push_back(slope * (2 * rng.uniform() - 1));
  }
  ObjectSpec o;
  o.nx = nx;
  o.ny = ny;
  o.width = f.width;
  o.height = f.height;
  MeshCheck check;
  return outlinedSolid(f, o, nullptr, check);
}

// A slab is six planar faces: the top's triangles are one region, and OCCT reads one solid of
// the slab's volume back.
TEST(Step, SlabIsOneSolidOfSixFaces) {
  TempDir dir;
  FacetField f;
  f.nx = 4;
  f.ny = 3;
  f.width = 10;
  f.height = 20;
  f.z0.assign(f.cells(), 3.0);
  f.a.assign(f.cells(), 0.0);
  f.b.assign(f.cells(), 0.0);
  TriMesh m = buildSolid(f);
  roundToFloat(m);
  weldExact(m);
  const std::vector<PlanarRegion> regions = planarRegions(m);
  EXPECT_EQ(regions.size(), 6u);
  const StepSummary w = writeStep(dir.file("slab.step"), m, regions, "slab");
  EXPECT_TRUE(w.valid);
  const StepSummary r = readStep(dir.file("slab.step"));
  EXPECT_EQ(r.solids, 1u);
  EXPECT_EQ(r.shells, 1u);
  EXPECT_EQ(r.faces, 6u);
  EXPECT_TRUE(r.valid);
  EXPECT_NEAR(r.volume_mm3, 600.0, 1e-6);
  // The unit is the millimetre, and the product carries the name.
  const std::string text = slurp(dir.file("slab.step"));
  EXPECT_NE(text.find("SI_UNIT(.MILLI.,.METRE.)"), std::string::npos);
  EXPECT_NE(text.find("'slab'"), std::string::npos);
  EXPECT_NE(text.find("AUTOMOTIVE_DESIGN"), std::string::npos);  // AP214's schema
}

// Property: random faceted solids (walls, crossings, notches) give one valid solid, one face
// per planar region, whose volume is the mesh's.
TEST(Step, RandomSolidsReadBackAsOneSolidOfTheMeshVolume) {
  TempDir dir;
  for (uint64_t seed = 0; seed < 25; ++seed) {
    const TriMesh m = randomSolid(seed, 1 + int(seed % 7), 1 + int(seed % 5));
    const std::vector<PlanarRegion> regions = planarRegions(m);
    const std::string id = std::to_string(seed);
    const std::string path = dir.file("s" + id + ".step"), what = "seed " + id;
    const StepSummary w = writeStep(path, m, regions, "random");
    const StepSummary r = readStep(path);
    EXPECT_TRUE(w.valid) << what;
    EXPECT_TRUE(r.valid) << what;
    EXPECT_EQ(r.solids, 1u) << what;
    EXPECT_EQ(r.faces, regions.size()) << what;
    EXPECT_NEAR(r.volume_mm3, signedVolume(m), 1e-6 * signedVolume(m)) << what;
    if (::testing::Test::HasFailure()) break;
  }
}

TEST(Step, UnreadableFileIsAnInputError) {
  TempDir dir;
  std::ofstream(dir.file("bad.step")) << "ISO-10303-21;\nnot a step file\n";
  EXPECT_THROW(readStep(dir.file("bad.step")), InputError);
  EXPECT_THROW(readStep(dir.file("missing.step")), std::exception);
}

TEST(Step, UnwritableFolderIsAnIoErrorAndLeavesNothing) {
  const TriMesh m = randomSolid(3, 3, 3);
  EXPECT_THROW(writeStep("/nonexistent-folder/o.step", m, planarRegions(m), "x"), IoError);
}

}  // namespace
}  // namespace caustica
