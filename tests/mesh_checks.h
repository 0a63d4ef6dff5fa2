// Exact combinatorial checks of triangle meshes for the tests.
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <utility>
#include <vector>

#include "octomesh/mesh.h"

namespace octomesh::test {

struct Topology {
  std::size_t boundary_edges = 0;        ///< undirected edges used by one triangle
  std::size_t nonmanifold_edges = 0;     ///< undirected edges used by more than two
  std::size_t misoriented_edges = 0;     ///< directed edges used twice, or not matched by their reverse
  std::size_t nonmanifold_vertices = 0;  ///< vertices whose triangles form more than one fan
  std::size_t vertices = 0, edges = 0, faces = 0;
  long euler() const { return static_cast<long>(vertices) - static_cast<long>(edges) + static_cast<long>(faces); }
  bool closed_manifold() const {
    return boundary_edges == 0 && nonmanifold_edges == 0 && misoriented_edges == 0 && nonmanifold_vertices == 0;
  }
};

inline Topology topology(const TriangleMesh& m) {
  using Edge = std::pair<std::uint32_t, std::uint32_t>;
  Topology t;
  std::vector<Edge> directed;
  directed.reserve(m.tri.size());
  for (std::size_t f = 0; f < m.triangle_count(); ++f)
    for (int c = 0; c < 3; ++c) directed.push_back({m.tri[3 * f + c], m.tri[3 * f + (c + 1) % 3]});
  std::vector<Edge> sorted = directed;
  std::sort(sorted.begin(), sorted.end());
  auto count = [&](const Edge& e) {
    auto r = std::equal_range(sorted.begin(), sorted.end(), e);
    return static_cast<std::size_t>(r.second - r.first);
  };
  std::vector<Edge> undirected;
  undirected.reserve(sorted.size());
  for (std::size_t i = 0; i < sorted.size(); ++i) {
    const Edge& e = sorted[i];
    if (i > 0 && sorted[i - 1] == e) continue;
    if (count(e) != 1 || count({e.second, e.first}) != 1) ++t.misoriented_edges;
    undirected.push_back({std::min(e.first, e.second), std::max(e.first, e.second)});
  }
  std::sort(undirected.begin(), undirected.end());
  for (std::size_t i = 0; i < undirected.size();) {
    std::size_t j = i;
    while (j < undirected.size() && undirected[j] == undirected[i]) ++j;
    const Edge& e = undirected[i];
    const std::size_t n = count(e) + (e.first != e.second ? count({e.second, e.first}) : 0);
    if (n == 1) ++t.boundary_edges;
    if (n > 2) ++t.nonmanifold_edges;
    ++t.edges;
    i = j;
  }
  // Vertex manifoldness: the corners around a vertex, as (next, previous) pairs, must form one cycle (or one fan).
  std::vector<std::pair<std::uint32_t, Edge>> corners;
  corners.reserve(m.tri.size());
  for (std::size_t f = 0; f < m.triangle_count(); ++f)
    for (int c = 0; c < 3; ++c)
      corners.push_back({m.tri[3 * f + c], {m.tri[3 * f + (c + 1) % 3], m.tri[3 * f + (c + 2) % 3]}});
  std::sort(corners.begin(), corners.end());
  for (std::size_t i = 0; i < corners.size();) {
    std::size_t j = i;
    while (j < corners.size() && corners[j].first == corners[i].first) ++j;
    ++t.vertices;
    // Walk next -> previous links from the first corner; a single fan visits all.
    std::size_t steps = 0;
    std::uint32_t cur = corners[i].second.first;
    const std::uint32_t start = cur;
    do {
      auto it = std::lower_bound(corners.begin() + i, corners.begin() + j, cur,
                                 [](const auto& c, std::uint32_t v) { return c.second.first < v; });
      if (it == corners.begin() + j || it->second.first != cur) break;
      cur = it->second.second;
      ++steps;
    } while (cur != start && steps <= j - i);
    if (steps != j - i) ++t.nonmanifold_vertices;
    i = j;
  }
  t.faces = m.triangle_count();
  return t;
}

inline double volume(const TriangleMesh& m) {
  double v = 0;
  for (std::size_t f = 0; f < m.triangle_count(); ++f) {
    const auto a = m.vertex(m.tri[3 * f]), b = m.vertex(m.tri[3 * f + 1]), c = m.vertex(m.tri[3 * f + 2]);
    v += a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) + a[2] * (b[0] * c[1] - b[1] * c[0]);
  }
  return v / 6;
}

/// A closed, consistently oriented 2-manifold (vertex manifoldness too, unless told
/// otherwise) with the given Euler characteristic, enclosing the input's volume within
/// a relative tolerance.
inline void expect_closed_surface(const TriangleMesh& m, long euler, double input_volume, double volume_tolerance,
                                  bool check_vertices = true) {
  const Topology t = topology(m);
  EXPECT_EQ(t.boundary_edges, 0u);
  EXPECT_EQ(t.nonmanifold_edges, 0u);
  EXPECT_EQ(t.misoriented_edges, 0u);
  if (check_vertices) {
    EXPECT_EQ(t.nonmanifold_vertices, 0u);
  }
  EXPECT_EQ(t.euler(), euler);
  // Outward orientation: the enclosed volume is positive and close to the input's.
  EXPECT_NEAR(volume(m), input_volume, volume_tolerance * input_volume);
}

}  // namespace octomesh::test
