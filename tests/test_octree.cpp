#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <tbb/global_control.h>

#include "box_checks.h"
#include "mesh_checks.h"
#include "shapes.h"

using namespace octomesh;
using octomesh::test::make_box;

namespace {

/// The mesh as a sorted list of triangles given by their vertex positions, each rotated
/// to start at its smallest vertex (orientation kept): equal for equal meshes whatever
/// the vertex and triangle order.
std::vector<std::array<std::array<double, 3>, 3>> canonical(const TriangleMesh& m) {
  std::vector<std::array<std::array<double, 3>, 3>> out;
  for (std::size_t t = 0; t < m.triangle_count(); ++t) {
    std::array<std::array<double, 3>, 3> tri = {m.vertex(m.tri[3 * t]), m.vertex(m.tri[3 * t + 1]),
                                                m.vertex(m.tri[3 * t + 2])};
    const auto first = std::min_element(tri.begin(), tri.end()) - tri.begin();
    std::rotate(tri.begin(), tri.begin() + first, tri.end());
    out.push_back(tri);
  }
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace

TEST(Octree, FullRefinementReproducesUniformDualContouring) {
  for (const char* name : {"sphere.stl", "bracket.stl", "torus.stl"}) {
    const auto s = test::sample(test::model(name), FrameOptions{60, 0, 1});
    OctreeOptions all;
    all.min_depth = octree_depth(s.frame);  // every node above the grid level splits
    const Octree tree = build_octree(s.grid, all);
    const auto leaves = tree.leaves_per_level();
    for (int l = 0; l < tree.depth(); ++l) EXPECT_EQ(leaves[l], 0u) << name << " level " << l;
    const TriangleMesh adaptive = dual_contour(tree, s.grid);
    const TriangleMesh uniform = dual_contour(s.grid);
    EXPECT_EQ(adaptive.vertex_count(), uniform.vertex_count()) << name;
    EXPECT_EQ(canonical(adaptive), canonical(uniform)) << name;
  }
}

TEST(Octree, CubeMeshesWithAHandfulOfLeavesAndExactCorners) {
  // Depth 8: 256 cells per axis, the unit cube on 254 of them.
  const Vec3 lo(0, 0, 0), hi(1, 1, 1);
  const auto s = test::sample(make_box(lo, hi), FrameOptions{254, 0, 1});
  ASSERT_EQ(octree_depth(s.frame), 8);
  const Octree tree = build_octree(s.grid);
  std::size_t leaves = 0;
  for (std::size_t n : tree.leaves_per_level()) leaves += n;
  EXPECT_LE(leaves, 6u * 8u);  // a handful per face
  const TriangleMesh m = dual_contour(tree, s.grid);
  test::expect_sharp_box(m, lo, hi);
  EXPECT_TRUE(test::topology(m).closed_manifold());
  EXPECT_NEAR(test::volume(m), 1.0, 1e-9);
  EXPECT_LE(m.triangle_count(), 100u);
}

TEST(Octree, UnalignedBoxKeepsExactCornersAndEdges) {
  const Vec3 lo(0.0137, -0.4, 0.25), hi(1.29, 0.333, 0.9);
  const auto s = test::sample(make_box(lo, hi), FrameOptions{200, 0, 1});
  const TriangleMesh m = dual_contour(build_octree(s.grid), s.grid);
  test::expect_sharp_box(m, lo, hi);
  EXPECT_TRUE(test::topology(m).closed_manifold());
  EXPECT_NEAR(test::volume(m), (hi - lo).prod(), 1e-9);
  EXPECT_LT(m.triangle_count(), dual_contour(s.grid).triangle_count() / 50);
}

TEST(Octree, LargeFlatPlateStaysCoarseInItsInterior) {
  // A 4 x 4 x 0.1 plate at depth 9: its faces are planes, so their interior needs no
  // refinement; leaves at the grid level may only sit along the rims.
  const Vec3 lo(0.003, 0.007, 0.011), hi(4.003, 4.007, 0.111);
  const auto s = test::sample(make_box(lo, hi), FrameOptions{500, 0, 1});
  const Octree tree = build_octree(s.grid);
  const auto leaves = tree.leaves_per_level();
  std::size_t total = 0;
  for (std::size_t n : leaves) total += n;
  const std::size_t uniform_cells = 2 * 500 * 500;  // cells a uniform grid needs on the two big faces alone
  EXPECT_LT(total, uniform_cells / 50);
  const TriangleMesh m = dual_contour(tree, s.grid);
  EXPECT_TRUE(test::topology(m).closed_manifold());
  EXPECT_NEAR(test::volume(m), (hi - lo).prod(), 1e-9);
  // Some vertex of a coarse leaf (8 cells or more) lies on the top face's interior.
  const double h = s.frame.min_spacing();
  bool coarse_interior = false;
  for (std::size_t v = 0; v < m.vertex_count(); ++v) {
    const auto p = m.vertex(v);
    if (std::fabs(p[2] - hi[2]) < 1e-9 && p[0] > lo[0] + 16 * h && p[0] < hi[0] - 16 * h && p[1] > lo[1] + 16 * h &&
        p[1] < hi[1] - 16 * h)
      coarse_interior = true;
  }
  EXPECT_TRUE(coarse_interior);
}

struct OctreeCase {
  const char* file;
  int resolution;
  long euler;
  double max_fraction;  ///< of the uniform DC triangle count
};

class AdaptiveModels : public ::testing::TestWithParam<OctreeCase> {};

TEST_P(AdaptiveModels, ClosedTwoManifoldWithTheRightTopologyAndFarFewerTriangles) {
  const OctreeCase c = GetParam();
  const auto s = test::sample(test::model(c.file), FrameOptions{c.resolution, 0, 1});
  const TriangleMesh m = dual_contour(build_octree(s.grid), s.grid);
  test::expect_closed_surface(m, c.euler, signed_volume(s.mesh), 0.02);
  EXPECT_LE(m.triangle_count(), c.max_fraction * dual_contour(s.grid).triangle_count());
}

INSTANTIATE_TEST_SUITE_P(Models, AdaptiveModels,
                         ::testing::Values(OctreeCase{"cube.stl", 256, 2, 0.001}, OctreeCase{"sphere.stl", 256, 2, 0.05},
                                           OctreeCase{"torus.stl", 256, 0, 0.2}, OctreeCase{"torus.stl", 100, 0, 0.7},
                                           OctreeCase{"nested_spheres.stl", 256, 4, 0.1},
                                           OctreeCase{"nested_spheres.stl", 90, 4, 0.7},
                                           OctreeCase{"bracket.stl", 256, -4, 0.05}, OctreeCase{"rocket.stl", 256, 2, 0.3}),
                         [](const auto& info) {
                           std::string n = info.param.file;
                           return n.substr(0, n.find('.')) + "_" + std::to_string(info.param.resolution);
                         });

TEST(Octree, TopologySafetyAloneKeepsSheetsApart) {
  // With the geometric criteria switched off, only the topology test limits the merging:
  // the two close sheets of the hollow ball and the torus hole must survive.
  OctreeOptions loose;
  loose.angle = 180;
  loose.error = 1;
  loose.max_residual_cells = 1e9;
  for (const auto& [name, euler] : {std::pair<const char*, long>{"nested_spheres.stl", 4}, {"torus.stl", 0}}) {
    const auto s = test::sample(test::model(name), FrameOptions{128, 0, 1});
    const Octree tree = build_octree(s.grid, loose);
    const TriangleMesh m = dual_contour(tree, s.grid);
    const auto t = test::topology(m);
    EXPECT_TRUE(t.closed_manifold()) << name;
    EXPECT_EQ(t.euler(), euler) << name;
    // Refinement happened below the root levels: the sheets needed small cells.
    const auto leaves = tree.leaves_per_level();
    std::size_t deep = 0;
    for (int l = tree.depth() - 3; l <= tree.depth(); ++l) deep += leaves[l];
    EXPECT_GT(deep, 0u) << name;
  }
}

TEST(Octree, SameOutputForAnyThreadCount) {
  auto run = [](int threads) {
    tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
    const auto s = test::sample(test::model("bracket.stl"), FrameOptions{200, 0, 1});
    return dual_contour(build_octree(s.grid), s.grid);
  };
  const TriangleMesh one = run(1), two = run(2), eight = run(8);
  EXPECT_EQ(one.xyz, two.xyz);
  EXPECT_EQ(one.tri, two.tri);
  EXPECT_EQ(one.xyz, eight.xyz);
  EXPECT_EQ(one.tri, eight.tri);
}
