#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <map>
#include <random>

#include "mesh_checks.h"
#include "octomesh/contour.h"
#include "shapes.h"

using namespace octomesh;

namespace {

/// The grid-index box of a node, outside nodes included (as signed coordinates).
std::array<std::int64_t, 6> index_box(const Octree& t, const Octree::Node& n) {
  const std::int64_t s = t.size(t.root());
  if (is_outside_node(n)) {
    const int c = static_cast<int>(n.code) - 1;
    const std::int64_t d[3] = {c % 3 - 1, (c / 3) % 3 - 1, c / 9 - 1};
    return {d[0] * s, d[1] * s, d[2] * s, (d[0] + 1) * s, (d[1] + 1) * s, (d[2] + 1) * s};
  }
  const auto o = t.origin(n);
  const std::int64_t z = t.size(n);
  return {o[0], o[1], o[2], o[0] + z, o[1] + z, o[2] + z};
}

Octree dmc_tree(const test::Sampled& s, int min_depth = 0) {
  OctreeOptions o;
  o.contouring = OctreeOptions::Contouring::dmc;
  o.min_depth = min_depth;
  return build_octree(s.grid, o);
}

}  // namespace

TEST(DualGrid, EveryCellCornerIsOnItsSideOfTheVertexAndEveryVertexIsOneCell) {
  const auto s = test::sample(test::model("bracket.stl"), FrameOptions{60, 0, 1});
  const Octree tree = dmc_tree(s);
  const auto cells = dual_cells(tree);
  ASSERT_GT(cells.size(), 100u);
  std::vector<std::array<std::uint32_t, 3>> vertices;
  for (const DualCell& c : cells) {
    vertices.push_back(c.vertex);
    for (int k = 0; k < 8; ++k) {
      const auto b = index_box(tree, c.corners[k]);
      for (int a = 0; a < 3; ++a) {
        const std::int64_t v = c.vertex[a];
        const bool upper = (k >> a) & 1;
        const bool spans = b[a] < v && v < b[a + 3];
        // The node touches the vertex from its side, or spans it and is also the corner across.
        if (spans) {
          EXPECT_EQ(tree.key(c.corners[k]), tree.key(c.corners[k ^ (1 << a)]));
        } else {
          EXPECT_EQ(upper ? b[a] : b[a + 3], v) << "corner " << k << " axis " << a;
        }
      }
    }
  }
  std::sort(vertices.begin(), vertices.end());
  EXPECT_EQ(std::adjacent_find(vertices.begin(), vertices.end()), vertices.end()) << "an octree vertex seen twice";
}

TEST(DualGrid, FacesOfNonDegenerateCellsAreSharedByExactlyTwoCells) {
  const auto s = test::sample(test::model("sphere.stl"), FrameOptions{50, 0, 1});
  const Octree tree = dmc_tree(s);
  std::map<std::array<std::uint64_t, 4>, int> faces;
  for (const DualCell& c : dual_cells(tree))
    for (int a = 0; a < 3; ++a)
      for (int side = 0; side < 2; ++side) {
        std::array<std::uint64_t, 4> f;
        int m = 0;
        for (int k = 0; k < 8; ++k)
          if (((k >> a) & 1) == side) f[m++] = tree.key(c.corners[k]);
        std::sort(f.begin(), f.end());
        if (std::adjacent_find(f.begin(), f.end()) != f.end()) continue;  // a degenerate face
        ++faces[f];
      }
  std::size_t once = 0, twice = 0, more = 0;
  for (const auto& [f, n] : faces) (n == 1 ? once : n == 2 ? twice : more)++;
  EXPECT_EQ(more, 0u);
  EXPECT_GT(twice, 1000u);
  std::printf("faces once %zu twice %zu more %zu\n", once, twice, more);
}
