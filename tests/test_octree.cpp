#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <tbb/global_control.h>

#include "box_checks.h"
#include "octomesh/check.h"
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

namespace {

/// Largest distance from the mesh to the input, in cells: every triangle sampled on a
/// barycentric grid about half a cell apart (corners included).
double max_distance_cells(const TriangleMesh& m, const Scene& scene, double h) {
  double worst = 0;
  for (std::size_t t = 0; t < m.triangle_count(); ++t) {
    Vec3 p[3];
    for (int c = 0; c < 3; ++c) {
      const auto v = m.vertex(m.tri[3 * t + c]);
      p[c] = Vec3(v[0], v[1], v[2]) - scene.centre();
    }
    const double longest = std::max({(p[1] - p[0]).norm(), (p[2] - p[1]).norm(), (p[0] - p[2]).norm()});
    const int n = std::max(1, static_cast<int>(std::ceil(2 * longest / h)));
    for (int i = 0; i <= n; ++i)
      for (int j = 0; i + j <= n; ++j) {
        const Vec3 x = p[0] + (p[1] - p[0]) * (double(i) / n) + (p[2] - p[0]) * (double(j) / n);
        worst = std::max(worst, std::min(scene.distance_within(x, 20 * h), 20 * h));
      }
  }
  return worst / h;
}

}  // namespace

TEST(Octree, SplitLeavesGivesTheChildrenTheBuildJudgedAndKeepsTheRest) {
  const auto s = test::sample(test::model("bracket.stl"), FrameOptions{100, 0, 1});
  Octree tree = build_octree(s.grid);
  const TriangleMesh before = dual_contour(tree, s.grid);
  // The coarsest leaf, and a grid-level one (which cannot split).
  std::vector<Octree::Node> leaves = tree.leaves();
  const auto coarsest = *std::min_element(leaves.begin(), leaves.end(),
                                          [](const auto& a, const auto& b) { return a.level < b.level; });
  ASSERT_LT(coarsest.level + 1, tree.depth());
  const auto finest = *std::max_element(leaves.begin(), leaves.end(),
                                        [](const auto& a, const auto& b) { return a.level < b.level; });
  ASSERT_EQ(finest.level, tree.depth());
  std::vector<std::vector<Vec3>> old_vertices;  // per leaf, before the split
  for (const auto& l : leaves) {
    old_vertices.emplace_back();
    for (std::uint32_t v = 0; v < tree.vertex_count(l); ++v)
      old_vertices.back().push_back(tree.vertex_positions()[tree.first_vertex(l) + v]);
  }
  const std::size_t old_leaves = leaves.size();
  std::vector<std::uint64_t> keys{tree.key(coarsest), tree.key(finest)};
  std::sort(keys.begin(), keys.end());
  EXPECT_EQ(tree.split_leaves(s.grid, {}, keys), 1u);
  const std::vector<Octree::Node> after = tree.leaves();
  // The leaf is gone, its children (1 to 8 of them, every one holding surface) took its place.
  EXPECT_GT(after.size(), old_leaves);
  EXPECT_LE(after.size(), old_leaves + 7);
  std::size_t children = 0;
  for (const auto& l : after) {
    EXPECT_FALSE(l.level == coarsest.level && l.code == coarsest.code);
    if (l.level == coarsest.level + 1 && (l.code >> 3) == coarsest.code) {
      ++children;
      // A child's vertex lies in the child's box.
      const auto o = tree.origin(l);
      const Box box = node_box(s.frame, o, tree.size(l));
      EXPECT_TRUE(box.contains(tree.vertex_positions()[tree.first_vertex(l)], 1e-12));
    }
  }
  EXPECT_EQ(children, after.size() - old_leaves + 1);
  // Every other leaf kept its vertex.
  std::size_t kept = 0;
  for (std::size_t i = 0; i < leaves.size(); ++i) {
    const auto& l = leaves[i];
    if (l.level == coarsest.level && l.code == coarsest.code) continue;
    for (const auto& m : after)
      if (m.level == l.level && m.code == l.code) {
        ASSERT_EQ(tree.vertex_count(m), old_vertices[i].size());
        for (std::uint32_t v = 0; v < tree.vertex_count(m); ++v)
          EXPECT_EQ(tree.vertex_positions()[tree.first_vertex(m) + v], old_vertices[i][v]);
        ++kept;
      }
  }
  EXPECT_EQ(kept, old_leaves - 1);
  // Still a closed 2-manifold of the same topology.
  const TriangleMesh m = dual_contour(tree, s.grid);
  const auto t0 = test::topology(before), t1 = test::topology(m);
  EXPECT_TRUE(t1.closed_manifold());
  EXPECT_EQ(t1.euler(), t0.euler());
  EXPECT_GT(m.triangle_count(), before.triangle_count());
}

TEST(Octree, SplitLeavesDownToTheGridLevel) {
  // With a level count, the leaf splits and so do its children, down to the grid: every
  // leaf inside its box is then a grid cell, and the mesh stays closed and 2-manifold.
  const auto s = test::sample(test::model("bracket.stl"), FrameOptions{100, 0, 1});
  Octree tree = build_octree(s.grid);
  const TriangleMesh before = dual_contour(tree, s.grid);
  const std::vector<Octree::Node> leaves = tree.leaves();
  const auto coarsest = *std::min_element(leaves.begin(), leaves.end(),
                                          [](const auto& a, const auto& b) { return a.level < b.level; });
  ASSERT_LT(coarsest.level + 2, tree.depth());
  const auto lo = tree.origin(coarsest);
  const std::uint32_t size = tree.size(coarsest);
  const std::size_t grid_cells_inside_before = std::count_if(leaves.begin(), leaves.end(), [&](const auto& l) {
    const auto o = tree.origin(l);
    return l.level == tree.depth() && o[0] >= lo[0] && o[0] < lo[0] + size && o[1] >= lo[1] && o[1] < lo[1] + size &&
           o[2] >= lo[2] && o[2] < lo[2] + size;
  });
  EXPECT_EQ(grid_cells_inside_before, 0u);
  EXPECT_EQ(tree.split_leaves(s.grid, {}, {tree.key(coarsest)}, {static_cast<std::uint8_t>(tree.depth() - coarsest.level)}),
            1u);
  std::size_t inside = 0;
  for (const auto& l : tree.leaves()) {
    const auto o = tree.origin(l);
    if (o[0] < lo[0] || o[0] >= lo[0] + size || o[1] < lo[1] || o[1] >= lo[1] + size || o[2] < lo[2] ||
        o[2] >= lo[2] + size)
      continue;
    EXPECT_EQ(l.level, tree.depth());
    ++inside;
  }
  EXPECT_GT(inside, 1u);
  const TriangleMesh m = dual_contour(tree, s.grid);
  EXPECT_TRUE(test::topology(m).closed_manifold());
  EXPECT_EQ(test::topology(m).euler(), test::topology(before).euler());
}

TEST(Octree, RefinementBoundsTheDistanceToTheInput) {
  // The bracket at N = 256: without refinement a few big triangles cut across curved
  // rims by more than a cell; with it every sample of every triangle is within the bound
  // (the check samples every 2 cells, so a little beyond it between samples).
  const auto s = test::sample(test::model("bracket.stl"), FrameOptions{256, 0, 1});
  const double h = s.frame.min_spacing();
  Octree plain = build_octree(s.grid);
  const TriangleMesh unrefined = dual_contour(plain, s.grid);
  const double before = max_distance_cells(unrefined, *s.scene, h);
  EXPECT_GT(before, 0.9);
  Octree tree = build_octree(s.grid);
  DcRefineOptions ro;
  ro.max_error = 0.5;
  DcRefineStats rs;
  const TriangleMesh m = refined_dual_contour(tree, s.grid, *s.scene, {}, ro, nullptr, &rs);
  const double after = max_distance_cells(m, *s.scene, h);
  EXPECT_LE(after, 0.6);
  EXPECT_GT(rs.split_leaves, 0u);
  EXPECT_EQ(rs.far_triangles, 0u);
  const auto t = test::topology(m);
  EXPECT_TRUE(t.closed_manifold());
  EXPECT_EQ(t.euler(), test::topology(unrefined).euler());
  // A few more triangles, not many: the refinement is local.
  EXPECT_LE(m.triangle_count(), unrefined.triangle_count() * 12 / 10);
  std::printf("bracket N=256: max distance %.2f -> %.2f cells, %zu -> %zu triangles, %d rounds, %zu leaves split\n",
              before, after, unrefined.triangle_count(), m.triangle_count(), rs.rounds, rs.split_leaves);
  // Off: the tree's own mesh.
  Octree again = build_octree(s.grid);
  ro.max_error = 0;
  EXPECT_EQ(canonical(refined_dual_contour(again, s.grid, *s.scene, {}, ro)), canonical(unrefined));
}

TEST(Octree, RefinementRemovesSelfIntersections) {
  // Adaptive DC's triangles cross each other where a coarse leaf's big triangle passes
  // through finer ones on a curved surface (the rocket) and where QEF points clamped to
  // their cells fold the fans around sharp corners (the bracket). With the exact pair
  // test given, the refinement leaves none, the mesh stays closed, 2-manifold, of the
  // same topology and within a cell (a moved vertex cuts its sharp corner: 0.30 -> 0.70
  // cells on the bracket), with few more triangles.
  DcRefineOptions ro;
  ro.intersections = [](const TriangleMesh& m, const std::vector<std::uint8_t>& only) {
    return self_intersecting_pairs(m, &only);
  };
  for (const char* name : {"bracket.stl", "rocket.stl"}) {
    const auto s = test::sample(test::model(name), FrameOptions{256, 0, 1});
    const double h = s.frame.min_spacing();
    Octree plain = build_octree(s.grid);
    const TriangleMesh before = refined_dual_contour(plain, s.grid, *s.scene, {}, DcRefineOptions{});
    const auto pairs_before = self_intersecting_pairs(before);
    EXPECT_GT(pairs_before.size(), 50u) << name;
    // The quick test in doubles changes nothing on a real mesh of flat CAD faces either.
    EXPECT_EQ(pairs_before, self_intersecting_pairs(before, nullptr, false)) << name;
    Octree tree = build_octree(s.grid);
    DcRefineStats rs;
    const TriangleMesh m = refined_dual_contour(tree, s.grid, *s.scene, {}, ro, nullptr, &rs);
    EXPECT_EQ(self_intersecting_pairs(m, nullptr, false).size(), 0u) << name;
    EXPECT_EQ(rs.intersecting_pairs, 0u) << name;
    EXPECT_GT(rs.first_pairs, 0u) << name;
    const auto t = test::topology(m);
    EXPECT_TRUE(t.closed_manifold()) << name;
    EXPECT_EQ(t.euler(), test::topology(before).euler()) << name;
    const double far = max_distance_cells(m, *s.scene, h);
    EXPECT_LE(far, 0.8) << name;
    EXPECT_LE(m.triangle_count(), before.triangle_count() * 115 / 100) << name;
    std::printf("%s N=256: %zu -> 0 intersecting pairs, %zu -> %zu triangles, %d rounds, %zu leaves split, %zu vertices "
                "moved, max distance %.2f cells\n",
                name, pairs_before.size(), before.triangle_count(), m.triangle_count(), rs.rounds, rs.split_leaves,
                rs.moved_vertices, far);
  }
}
