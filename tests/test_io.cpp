#include <gtest/gtest.h>

#include <cstring>

#include "octomesh/io.h"
#include "mesh_checks.h"
#include "shapes.h"
#include "test_support.h"

using octomesh::InputError;
using octomesh::read_mesh;
using octomesh::TriangleMesh;
using octomesh::test::TempDir;

namespace {

const char* ascii_tetra =
    "solid tetra\n"
    " facet normal 0 0 -1\n  outer loop\n   vertex 0 0 0\n   vertex 0 1 0\n   vertex 1 0 0\n  endloop\n endfacet\n"
    " facet normal 0 -1 0\n  outer loop\n   vertex 0 0 0\n   vertex 1 0 0\n   vertex 0 0 1\n  endloop\n endfacet\n"
    " facet normal -1 0 0\n  outer loop\n   vertex 0 0 0\n   vertex 0 0 1\n   vertex 0 1 0\n  endloop\n endfacet\n"
    " facet normal 1 1 1\n  outer loop\n   vertex 1 0 0\n   vertex 0 1 0\n   vertex 0 0 1\n  endloop\n endfacet\n"
    "endsolid tetra\n";

std::string binary_stl(const std::string& header, const std::vector<float>& tri_xyz, int declared = -1) {
  std::string s(80, '\0');
  std::memcpy(s.data(), header.data(), std::min<std::size_t>(80, header.size()));
  const std::uint32_t n = declared >= 0 ? static_cast<std::uint32_t>(declared) : static_cast<std::uint32_t>(tri_xyz.size() / 9);
  s.append(reinterpret_cast<const char*>(&n), 4);
  for (std::size_t t = 0; t < tri_xyz.size() / 9; ++t) {
    float rec[12] = {};
    std::memcpy(rec + 3, &tri_xyz[9 * t], 36);
    s.append(reinterpret_cast<const char*>(rec), 48);
    s.append(2, '\0');
  }
  return s;
}

const std::vector<float> tetra_xyz = {0, 0, 0, 0, 1, 0, 1, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1,
                                      0, 0, 0, 0, 0, 1, 0, 1, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1};

/// Expects read_mesh to throw an InputError with the given line whose message contains `part`.
void expect_error(const std::filesystem::path& p, std::size_t line, const std::string& part) {
  try {
    read_mesh(p);
    FAIL() << "no error for " << p;
  } catch (const InputError& e) {
    EXPECT_EQ(e.line(), line) << e.what();
    EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(p.filename().string()), std::string::npos) << e.what();
  }
}

}  // namespace

TEST(ReadStl, AsciiWeldsVertices) {
  TempDir d;
  const auto r = read_mesh(d.file("t.stl", ascii_tetra));
  EXPECT_EQ(r.mesh.triangle_count(), 4u);
  EXPECT_EQ(r.mesh.vertex_count(), 4u);
  EXPECT_EQ(r.stats.vertices_welded, 8u);
}

TEST(ReadStl, BinaryWhoseHeaderStartsWithSolid) {
  TempDir d;
  const auto r = read_mesh(d.file("b.stl", binary_stl("solid but binary", tetra_xyz)));
  EXPECT_EQ(r.mesh.triangle_count(), 4u);
  EXPECT_EQ(r.mesh.vertex_count(), 4u);
}

TEST(ReadStl, Errors) {
  TempDir d;
  std::string truncated = binary_stl("bin", tetra_xyz);
  truncated.resize(truncated.size() - 20);
  expect_error(d.file("trunc.stl", truncated), 0, "truncated");
  expect_error(d.file("empty.stl", ""), 0, "empty");
  expect_error(d.file("nothing.stl", "solid x\nendsolid x\n"), 0, "no triangles");
  std::string four = ascii_tetra;
  four.insert(four.find("   vertex 1 0 0\n  endloop"), "   vertex 1 1 1\n");
  expect_error(d.file("four.stl", four), 7, "more than three vertices");
  std::string word = ascii_tetra;
  word.replace(word.find("vertex 0 1 0"), 12, "vertex 0 abc 0");
  expect_error(d.file("word.stl", word), 5, "'abc'");
  std::string nan = ascii_tetra;
  nan.replace(nan.find("vertex 0 1 0"), 12, "vertex 0 nan 0");
  expect_error(d.file("nan.stl", nan), 5, "not finite");
  std::string big = ascii_tetra;
  big.replace(big.find("vertex 0 1 0"), 12, "vertex 0 1e300 0");
  expect_error(d.file("big.stl", big), 5, "out of range");
  std::string inf = binary_stl("b", tetra_xyz);
  const float infinity = std::numeric_limits<float>::infinity();
  std::memcpy(&inf[84 + 12], &infinity, 4);
  expect_error(d.file("inf.stl", inf), 0, "not finite");
  expect_error(d.file("huge.stl", binary_stl("b", tetra_xyz, 40'000'000)), 0, "declares 40000000");
}

TEST(ReadObj, PolygonsAndNegativeIndices) {
  TempDir d;
  // A unit cube: six quads, the last three with negative (relative) indices.
  const std::string obj =
      "# cube\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\nvn 0 0 1\n"
      "f 1 4 3 2\nf 5/1 6/1 7/1 8/1\nf 1//1 2//1 6//1 5//1\n"
      "f -5 -6 -2 -1\nf -7 -3 -2 -6\nf -8 -4 -1 -5\n";
  const auto r = read_mesh(d.file("c.obj", obj));
  EXPECT_EQ(r.stats.faces_read, 6u);
  EXPECT_EQ(r.mesh.triangle_count(), 12u);
  EXPECT_EQ(r.mesh.vertex_count(), 8u);
}

TEST(ReadObj, Errors) {
  TempDir d;
  expect_error(d.file("range.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n"), 4, "out of range");
  expect_error(d.file("zero.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n"), 4, "index 0");
  expect_error(d.file("neg.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -1 -2 -4\n"), 4, "before the first vertex");
  expect_error(d.file("text.obj", "v 0 0 0\nv 1 x 0\n"), 2, "'x'");
  expect_error(d.file("inf.obj", "v 0 0 0\nv 1 inf 0\n"), 2, "not finite");
  expect_error(d.file("two.obj", "v 0 0 0\nv 1 0 0\nf 1 2\n"), 3, "at least 3");
  expect_error(d.file("none.obj", "v 0 0 0\n"), 0, "no triangles");
}

TEST(ReadOff, QuadsAndErrors) {
  TempDir d;
  const auto r = read_mesh(d.file("q.off", "OFF\n# comment\n4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n"));
  EXPECT_EQ(r.mesh.triangle_count(), 2u);
  expect_error(d.file("neg.off", "OFF\n-4 1 0\n"), 2, "negative");
  expect_error(d.file("range.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n"), 6, "out of range");
  expect_error(d.file("short.off", "OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"), 7, "after 1 of 2 faces");
  expect_error(d.file("huge.off", "OFF\n3 2000000000 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"), 2, "more than a file");
  expect_error(d.file("head.off", "OFX\n3 1 0\n"), 1, "'OFF' header");
  expect_error(d.file("nan.off", "OFF\n3 1 0\n0 0 0\n1 nan 0\n0 1 0\n3 0 1 2\n"), 4, "not finite");
}

namespace {

std::string ply_header(const std::string& format, int nv, int nf, const std::string& vtype = "float") {
  return "ply\nformat " + format + " 1.0\ncomment test\nelement vertex " + std::to_string(nv) + "\nproperty " + vtype +
         " x\nproperty " + vtype + " y\nproperty " + vtype + " z\nproperty uchar red\nelement face " +
         std::to_string(nf) + "\nproperty list uchar int vertex_indices\nend_header\n";
}

template <class T>
void put(std::string& s, T v, bool big) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof v);
  if (big) std::reverse(b, b + sizeof v);
  s.append(b, sizeof v);
}

std::string binary_ply(bool big) {
  std::string s = ply_header(big ? "binary_big_endian" : "binary_little_endian", 4, 2);
  const float xyz[12] = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0};
  for (int v = 0; v < 4; ++v) {
    for (int a = 0; a < 3; ++a) put(s, xyz[3 * v + a], big);
    put<std::uint8_t>(s, 200, big);
  }
  put<std::uint8_t>(s, 3, big);
  for (int i : {0, 1, 2}) put<std::int32_t>(s, i, big);
  put<std::uint8_t>(s, 3, big);
  for (int i : {0, 2, 3}) put<std::int32_t>(s, i, big);
  return s;
}

}  // namespace

TEST(ReadPly, AsciiAndBothBinaryByteOrders) {
  TempDir d;
  const std::string ascii =
      ply_header("ascii", 4, 1) + "0 0 0 1\n1 0 0 1\n1 1 0 1\n0 1 0 1\n4 0 1 2 3\n";
  for (const auto& [name, content] : {std::pair<std::string, std::string>{"a.ply", ascii},
                                      {"le.ply", binary_ply(false)},
                                      {"be.ply", binary_ply(true)}}) {
    const auto r = read_mesh(d.file(name, content));
    EXPECT_EQ(r.mesh.triangle_count(), 2u) << name;
    EXPECT_EQ(r.mesh.vertex_count(), 4u) << name;
    EXPECT_EQ(r.mesh.xyz[3 * 2 + 1], 1.0) << name;
  }
}

TEST(ReadPly, Errors) {
  TempDir d;
  expect_error(d.file("count.ply", ply_header("ascii", 4, 2) + "0 0 0 1\n1 0 0 1\n1 1 0 1\n0 1 0 1\n3 0 1 2\n"),
               17, "file ends inside face 1");
  expect_error(d.file("extra.ply", ply_header("ascii", 3, 1) + "0 0 0 1\n1 0 0 1\n1 1 0 1\n3 0 1 2\n3 0 1 2\n"), 16,
               "unexpected data");
  expect_error(d.file("type.ply", ply_header("ascii", 3, 1, "float128")), 5, "unknown property type 'float128'");
  expect_error(d.file("range.ply", ply_header("ascii", 3, 1) + "0 0 0 1\n1 0 0 1\n1 1 0 1\n3 0 1 7\n"), 15,
               "out of range");
  std::string big = binary_ply(false);
  big.replace(big.find("vertex 4"), 8, "vertex 2000000000");
  expect_error(d.file("huge.ply", big), 4, "more than the remaining");
  std::string cut = binary_ply(true);
  cut.resize(cut.size() - 6);
  expect_error(d.file("cut.ply", cut), 0, "ends inside face 1");
  expect_error(d.file("fmt.ply", "ply\nformat binary_middle_endian 1.0\nend_header\n"), 2, "unknown PLY format");
}

TEST(Read, DropsAndCountsDegenerateAndDuplicateTriangles) {
  TempDir d;
  const std::string off =
      "OFF\n5 6 0\n0 0 0\n1 0 0\n0 1 0\n2 0 0\n0 0 1\n"
      "3 0 1 2\n3 1 2 0\n3 0 1 3\n3 0 0 4\n3 0 2 4\n3 4 2 0\n";  // dup, collinear, repeated, ok, dup (reversed)
  const auto r = read_mesh(d.file("dirty.off", off));
  EXPECT_EQ(r.stats.triangles_read, 6u);
  EXPECT_EQ(r.stats.degenerate_dropped, 2u);
  EXPECT_EQ(r.stats.duplicates_dropped, 2u);
  EXPECT_EQ(r.mesh.triangle_count(), 2u);
  EXPECT_EQ(r.mesh.vertex_count(), 4u);  // vertex 3 is no longer used
}

// A closed box with caps (zero-area triangles of three distinct corners) along one edge:
// each is removed and its neighbour across the long edge split at the middle corner, so
// the surface stays closed and 2-manifold (dropped alone, they left slits).
TEST(Clean, CapsInAClosedSurfaceAreResolvedNotLeftAsSlits) {
  using namespace octomesh;
  for (const int points : {1, 2, 3}) {
    TriangleMesh m = test::make_box({0, 0, 0}, {1, 1, 1});
    // Triangle (0, 4, 6): its edge 0 -> 4 gets `points` corners c1 ... on it, the caps on the
    // other side between it and the triangle across it (4 -> 0).
    m.tri.erase(m.tri.begin(), m.tri.begin() + 3);
    std::vector<std::uint32_t> edge{0};
    for (int k = 1; k <= points; ++k) {
      const double f = double(k) / (points + 1);
      edge.push_back(static_cast<std::uint32_t>(m.vertex_count()));
      m.xyz.insert(m.xyz.end(), {0.0, 0.0, f});  // vertex 0 is (0,0,0), vertex 4 is (0,0,1)
    }
    edge.push_back(4);
    for (std::size_t k = 0; k + 1 < edge.size(); ++k) m.tri.insert(m.tri.end(), {edge[k], edge[k + 1], 6u});
    // The fan of caps from corner 0: (0, 4, c_last), (0, c_last, c_last-1), ...
    for (std::size_t k = edge.size() - 1; k >= 2; --k) m.tri.insert(m.tri.end(), {0u, edge[k], edge[k - 1]});
    ASSERT_TRUE(test::topology(m).closed_manifold()) << points;  // by index, caps and all
    ReadStats stats;
    std::vector<std::uint32_t> kept;
    const std::size_t before = m.triangle_count();
    detail::clean_triangles(m, stats, &kept);
    EXPECT_EQ(stats.degenerate_dropped, std::size_t(points)) << points;
    EXPECT_EQ(stats.caps_resolved, std::size_t(points)) << points;
    EXPECT_EQ(m.triangle_count(), before) << points;  // each cap gone, one triangle more for it
    EXPECT_EQ(kept.size(), m.triangle_count());
    const test::Topology t = test::topology(m);
    EXPECT_TRUE(t.closed_manifold()) << points;
    EXPECT_EQ(t.euler(), 2) << points;
    double area = 0;
    for (std::size_t f = 0; f < m.triangle_count(); ++f) {
      const Vec3 a(&m.xyz[3 * m.tri[3 * f]]), b(&m.xyz[3 * m.tri[3 * f + 1]]), c(&m.xyz[3 * m.tri[3 * f + 2]]);
      const double ar = 0.5 * (b - a).cross(c - a).norm();
      EXPECT_GT(ar, 1e-3) << points;
      area += ar;
    }
    EXPECT_NEAR(area, 6.0, 1e-12) << points;
  }
}

TEST(Read, UnknownExtensionAndMissingFile) {
  TempDir d;
  expect_error(d.file("x.xyz", "1 2 3\n"), 0, "unknown mesh format");
  expect_error(d / "missing.stl", 0, "no such file");
}

TEST(Write, EveryFormatReadsBack) {
  TempDir d;
  const auto in = read_mesh(d.file("t.stl", ascii_tetra)).mesh;
  for (const char* name : {"o.obj", "o.off", "o.ply", "o.stl"}) {
    octomesh::write_mesh(d / name, in);
    const auto back = read_mesh(d / name).mesh;
    ASSERT_EQ(back.triangle_count(), in.triangle_count()) << name;
    ASSERT_EQ(back.vertex_count(), in.vertex_count()) << name;
    for (std::size_t t = 0; t < in.tri.size(); ++t)
      for (int a = 0; a < 3; ++a)
        EXPECT_EQ(back.xyz[3 * back.tri[t] + a], in.xyz[3 * in.tri[t] + a]) << name;
  }
  // Nothing but the four outputs and the input is left in the folder (no temporaries).
  EXPECT_EQ(std::distance(std::filesystem::directory_iterator(d.path()), {}), 5);
}

TEST(Write, TextAndPlyKeepDoublesExactly) {
  // Coordinates a float cannot hold: OBJ, OFF and PLY give them back bit for bit (a DC
  // mesh free of self-intersections stays so); STL holds floats only.
  TempDir d;
  TriangleMesh in;
  in.xyz = {0.1 + 1e-12, -2.0 / 3, 1e-20, 1.0 / 3, 7e5 + 1e-9, -0.3, 1 + 1e-15, 2, 3};
  in.tri = {0, 1, 2};
  for (const char* name : {"o.obj", "o.off", "o.ply"}) {
    octomesh::write_mesh(d / name, in);
    const auto back = read_mesh(d / name, octomesh::ReadOptions{.keep_all = true}).mesh;
    EXPECT_EQ(back.xyz, in.xyz) << name;
  }
  octomesh::write_mesh(d / "o.stl", in);
  const auto back = read_mesh(d / "o.stl", octomesh::ReadOptions{.keep_all = true}).mesh;
  ASSERT_EQ(back.xyz.size(), in.xyz.size());
  EXPECT_EQ(back.xyz[0], static_cast<double>(static_cast<float>(in.xyz[0])));
}

TEST(Write, FailureLeavesTheTargetAndNoTemporary) {
  TempDir d;
  const auto in = read_mesh(d.file("t.stl", ascii_tetra)).mesh;
  EXPECT_THROW(octomesh::write_mesh(d / "no-such-dir" / "o.obj", in), octomesh::OutputError);
  EXPECT_THROW(octomesh::write_mesh(d / "o.xyz", in), octomesh::OutputError);
  EXPECT_EQ(std::distance(std::filesystem::directory_iterator(d.path()), {}), 1);
}

TEST(Read, FuzzRegressions) {
  // Inputs the fuzzers (scripts/fuzz) once crashed or stalled on, kept in tests/data/fuzz:
  // each must read or fail with an InputError, quickly and without a sanitizer report.
  const std::filesystem::path dir = std::filesystem::path(OCTOMESH_SOURCE_DIR) / "tests/data/fuzz";
  std::size_t files = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    if (entry.path().extension() == ".md") continue;
    ++files;
    try {
      const auto r = read_mesh(entry.path());
      for (std::uint32_t v : r.mesh.tri) EXPECT_LT(v, r.mesh.vertex_count()) << entry.path();
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(entry.path().filename().string()), std::string::npos) << e.what();
    }
  }
  EXPECT_GE(files, 1u);
}
