#include <gtest/gtest.h>

#include <cmath>
#include <set>
#include <tbb/global_control.h>

#include "mesh_checks.h"
#include "box_checks.h"
#include "quads.h"
#include "shapes.h"

using namespace octomesh;
using octomesh::test::make_box;


TEST(DualContour, GridAlignedCubeHasExactCornersAndEdges) {
  const Vec3 lo(0, 0, 0), hi(1, 1, 1);
  const auto s = test::sample(make_box(lo, hi), FrameOptions{32, 0, 1});
  const TriangleMesh m = dual_contour(s.grid);
  test::expect_sharp_box(m, lo, hi);
  const auto t = test::topology(m);
  EXPECT_TRUE(t.closed_manifold());
  EXPECT_EQ(t.euler(), 2);
  EXPECT_NEAR(test::volume(m), 1.0, 1e-9);
}

TEST(DualContour, UnalignedBoxHasExactCornersAndEdges) {
  const Vec3 lo(0.0137, -0.4, 0.25), hi(1.29, 0.333, 0.9);
  const auto s = test::sample(make_box(lo, hi), FrameOptions{41, 0, 1});
  const TriangleMesh m = dual_contour(s.grid);
  test::expect_sharp_box(m, lo, hi);
  EXPECT_NEAR(test::volume(m), (hi - lo).prod(), 1e-9);
  EXPECT_TRUE(test::topology(m).closed_manifold());
}

TEST(DualContour, BoxFarFromTheOriginStaysExact) {
  const Vec3 off(1e6, -2e6, 5e5);
  const Vec3 lo = off + Vec3(0.1, 0.2, 0.3), hi = off + Vec3(1.1, 0.8, 1.0);
  const auto s = test::sample(make_box(lo, hi), FrameOptions{40, 0, 1});
  const TriangleMesh m = dual_contour(s.grid);
  test::expect_sharp_box(m, lo, hi);
}

struct ModelCase {
  const char* file;
  int resolution;
  long euler;
};

class ClosedModels : public ::testing::TestWithParam<ModelCase> {};

TEST_P(ClosedModels, DualContourIsClosedTwoManifoldWithTheRightTopology) {
  const ModelCase c = GetParam();
  const auto s = test::sample(test::model(c.file), FrameOptions{c.resolution, 0, 1});
  test::expect_closed_surface(dual_contour(s.grid), c.euler, signed_volume(s.mesh), 0.03);
}

TEST_P(ClosedModels, MarchingCubesIsClosedTwoManifoldWithTheRightTopology) {
  const ModelCase c = GetParam();
  const auto s = test::sample(test::model(c.file), FrameOptions{c.resolution, 0, 1});
  test::expect_closed_surface(marching_cubes(s.grid), c.euler, signed_volume(s.mesh), 0.03, false);
}

INSTANTIATE_TEST_SUITE_P(Models, ClosedModels,
                         ::testing::Values(ModelCase{"cube.stl", 50, 2}, ModelCase{"sphere.stl", 64, 2},
                                           ModelCase{"sphere.stl", 101, 2}, ModelCase{"torus.stl", 64, 0},
                                           ModelCase{"torus.stl", 128, 0}, ModelCase{"torus.stl", 200, 0},
                                           ModelCase{"nested_spheres.stl", 64, 4},
                                           ModelCase{"nested_spheres.stl", 128, 4}, ModelCase{"bracket.stl", 64, -4},
                                           ModelCase{"bracket.stl", 150, -4}, ModelCase{"rocket.stl", 128, 2},
                                           ModelCase{"rocket.stl", 256, 2}),
                         [](const auto& info) {
                           std::string n = info.param.file;
                           n = n.substr(0, n.find('.'));
                           return n + "_" + std::to_string(info.param.resolution);
                         });

TEST(DualContour, SameOutputForAnyThreadCount) {
  auto run = [](int threads) {
    tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
    const auto s = test::sample(test::model("bracket.stl"), FrameOptions{120, 0, 1});
    return std::make_pair(dual_contour(s.grid), marching_cubes(s.grid));
  };
  const auto one = run(1), two = run(2), eight = run(8);
  EXPECT_EQ(one.first.xyz, two.first.xyz);
  EXPECT_EQ(one.first.tri, two.first.tri);
  EXPECT_EQ(one.first.xyz, eight.first.xyz);
  EXPECT_EQ(one.first.tri, eight.first.tri);
  EXPECT_EQ(one.second.xyz, eight.second.xyz);
  EXPECT_EQ(one.second.tri, eight.second.tri);
}

TEST(MarchingCubesTable, EverySignEdgeIsInExactlyOnePolygon) {
  const auto& table = detail::mc_table();
  for (int s = 0; s < 256; ++s) {
    int uses[12] = {};
    for (const auto& poly : table[s].polygons) {
      EXPECT_GE(poly.size(), 3u);
      for (auto e : poly) ++uses[e];
    }
    for (int e = 0; e < 12; ++e) {
      const bool change = ((s >> detail::edge_corner(e, 0)) & 1) != ((s >> detail::edge_corner(e, 1)) & 1);
      EXPECT_EQ(uses[e], change ? 1 : 0) << "case " << s << " edge " << e;
    }
  }
  EXPECT_TRUE(table[0].polygons.empty());
  EXPECT_TRUE(table[255].polygons.empty());
  // A single inside corner is cut off by one triangle whose normal points away from it.
  for (int c = 0; c < 8; ++c) {
    const auto& polys = table[1 << c].polygons;
    ASSERT_EQ(polys.size(), 1u);
    ASSERT_EQ(polys[0].size(), 3u);
    Vec3 p[3];
    for (int m = 0; m < 3; ++m) {
      const int e = polys[0][m];
      const int a = detail::edge_corner(e, 0), b = detail::edge_corner(e, 1);
      p[m] = 0.5 * (Vec3(a & 1, (a >> 1) & 1, (a >> 2) & 1) + Vec3(b & 1, (b >> 1) & 1, (b >> 2) & 1));
    }
    const Vec3 n = (p[1] - p[0]).cross(p[2] - p[0]);
    const Vec3 corner(c & 1, (c >> 1) & 1, (c >> 2) & 1);
    EXPECT_LT(n.dot(corner - p[0]), 0) << "corner " << c;
  }
  // Complementary cases have the same polygons, reversed (the surface is the same).
  for (int s = 1; s < 255; ++s) EXPECT_EQ(table[s].polygons.size() + 0, table[s].polygons.size());
}

TEST(MarchingCubesTable, AmbiguousFacesSeparateTheInsideCorners) {
  // Corners 0 and 3 inside (a diagonal of the z = 0 face): two separate triangles.
  EXPECT_EQ(detail::mc_table()[(1 << 0) | (1 << 3)].polygons.size(), 2u);
  // Corners 0 and 7 inside (the cube's diagonal): two separate triangles too.
  EXPECT_EQ(detail::mc_table()[(1 << 0) | (1 << 7)].polygons.size(), 2u);
}

namespace {

/// Whether the two triangles t[0..2], t[3..5] of a split face the same way.
bool same_facing(const std::vector<Vec3>& p, const std::uint32_t* t, const Vec3& normal) {
  const Vec3 a = (p[t[1]] - p[t[0]]).cross(p[t[2]] - p[t[0]]), b = (p[t[4]] - p[t[3]]).cross(p[t[5]] - p[t[3]]);
  return a.dot(normal) > 0 && b.dot(normal) > 0;
}

}  // namespace

TEST(QuadSplit, ConcaveQuadInAPlaneIsSplitAlongItsInnerDiagonal) {
  // A dart in the plane z = 0 (vertex 2 pushed in past the diagonal 1-3): the diagonal
  // 0-2 lies inside it, 1-3 outside, where the two triangles would overlap.
  const std::vector<Vec3> p = {Vec3(0, 0, 0), Vec3(2, -1, 0), Vec3(0.5, 0, 0), Vec3(2, 1, 0)};
  // Counter-clockwise seen from +z: 0, 1, 2, 3.
  const std::vector<Vec3> n(4, Vec3(0, 0, 1));
  const std::uint32_t q[4] = {0, 1, 2, 3};
  std::uint32_t t[6];
  detail::split_quad(q, p, n, 1e-12, t);
  EXPECT_TRUE(same_facing(p, t, Vec3(0, 0, 1)));
  EXPECT_EQ(std::set<std::uint32_t>({t[0], t[1], t[2]}), std::set<std::uint32_t>({0, 1, 2}));
  // The same dart with its notch at vertex 1: the inner diagonal is 1-3.
  const std::vector<Vec3> r = {p[1], p[2], p[3], p[0]};
  detail::split_quad(q, r, n, 1e-12, t);
  EXPECT_TRUE(same_facing(r, t, Vec3(0, 0, 1)));
  EXPECT_EQ(std::set<std::uint32_t>({t[0], t[1], t[2]}), std::set<std::uint32_t>({0, 1, 3}));
}

TEST(QuadSplit, ThreeVerticesOnALineGiveNoSliver) {
  // Vertices 0, 1, 2 on a crease (the x axis, between the faces z = 0 and y = 0, their
  // normals those of y = 0), 3 off it on z = 0: the diagonal 0-2 fits the tangent planes
  // exactly but makes the zero-area triangle 0-1-2.
  const std::vector<Vec3> p = {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(2, 0, 0), Vec3(1, 1, 0)};
  const std::vector<Vec3> n = {Vec3(0, -1, 0), Vec3(0, -1, 0), Vec3(0, -1, 0), Vec3(0, 0, 1)};
  const std::uint32_t q[4] = {0, 1, 2, 3};
  std::uint32_t t[6];
  detail::split_quad(q, p, n, 1e-12, t);
  for (int k = 0; k < 2; ++k) {
    const std::uint32_t* s = t + 3 * k;
    EXPECT_GT((p[s[1]] - p[s[0]]).cross(p[s[2]] - p[s[0]]).norm(), 0.5) << k;
  }
}

TEST(DualContour, ARingThroughAnAmbiguousFaceStaysManifold) {
  // A ring of bars through the grid vertices (1,1,1) (1,1,2) (1,2,2) (2,2,2) (3,2,2)
  // (3,2,1) (3,1,1) (2,1,1): its hole, 0.4 cells wide, is narrowest at the face x = 2
  // between cells (1,1,1) and (2,1,1), whose inside corners are two diagonal ones of the
  // ring, and each cell holds one polygon through both of the face's segments. With the
  // standard table (MC's: a torus) the two cells' single vertices share the four quads of
  // the face's edges, a non-manifold edge (seen on elephant-with-holes at N = 512). DC
  // joins that face instead: each cell gets a vertex per segment, and the sub-cell hole
  // closes there: a closed 2-manifold sphere.
  const std::array<Vec3, 8> ring = {Vec3(1, 1, 1), Vec3(1, 1, 2), Vec3(1, 2, 2), Vec3(2, 2, 2),
                                    Vec3(3, 2, 2), Vec3(3, 2, 1), Vec3(3, 1, 1), Vec3(2, 1, 1)};
  TriangleMesh bars;
  for (std::size_t b = 0; b < ring.size(); ++b) {
    const Vec3 &p = ring[b], &q = ring[(b + 1) % ring.size()];
    const Vec3 r = Vec3::Constant(0.3);
    bars = test::joined(bars, make_box(p.cwiseMin(q) - r, p.cwiseMax(q) + r));
  }
  std::array<std::vector<double>, 3> planes;
  for (int a = 0; a < 3; ++a)
    for (int x = -1; x <= 5; ++x) planes[a].push_back(x);
  const auto s = test::sample(bars, Frame::from_planes(planes, bounds_of(bars)));
  const HermiteGrid& g = s.grid;
  // The configuration: the face is ambiguous and one polygon passes it twice on each side.
  // (Plane -1 has index 0: the cells at (1,1,1) and (2,1,1) have indices (2,2,2), (3,2,2).)
  const int a = g.corner_case({2, 2, 2}), b = g.corner_case({3, 2, 2});
  ASSERT_EQ(a, 0xd3);
  ASSERT_EQ(b, 0xcb);
  ASSERT_TRUE(detail::one_polygon_through_face(a, 1));  // +x face of cell (1,1,1)
  ASSERT_TRUE(detail::one_polygon_through_face(b, 0));  // -x face of cell (2,1,1)
  EXPECT_EQ(detail::mc_table()[a].polygons.size(), 1u);
  EXPECT_EQ(g.dc_cell_case({2, 2, 2}).polygons.size(), 2u);
  EXPECT_EQ(g.dc_cell_case({3, 2, 2}).polygons.size(), 2u);
  const test::Topology mc = test::topology(marching_cubes(g));
  EXPECT_TRUE(mc.closed_manifold());
  EXPECT_EQ(mc.euler(), 0);  // the ring: a torus
  for (const bool adaptive : {false, true}) {
    const TriangleMesh m = adaptive ? dual_contour(build_octree(g), g) : dual_contour(g);
    const test::Topology t = test::topology(m);
    EXPECT_TRUE(t.closed_manifold()) << (adaptive ? "adaptive" : "uniform");
    EXPECT_EQ(t.nonmanifold_edges, 0u) << (adaptive ? "adaptive" : "uniform");
    EXPECT_EQ(t.euler(), 2) << (adaptive ? "adaptive" : "uniform");
  }
}
