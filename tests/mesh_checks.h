// Exact combinatorial checks of triangle meshes for the tests.
#pragma once

#include <algorithm>
#include <cstdint>
#include <map>
#include <set>
#include <utility>
#include <vector>

#include "octomesh/mesh.h"

namespace octomesh::test {

struct Topology {
  std::size_t boundary_edges = 0;     ///< undirected edges used by one triangle
  std::size_t nonmanifold_edges = 0;  ///< undirected edges used by more than two
  std::size_t misoriented_edges = 0;  ///< directed edges used twice, or not matched by their reverse
  std::size_t nonmanifold_vertices = 0;  ///< vertices whose triangles form more than one fan
  std::size_t vertices = 0, edges = 0, faces = 0;
  long euler() const { return static_cast<long>(vertices) - static_cast<long>(edges) + static_cast<long>(faces); }
  bool closed_manifold() const {
    return boundary_edges == 0 && nonmanifold_edges == 0 && misoriented_edges == 0 && nonmanifold_vertices == 0;
  }
};

inline Topology topology(const TriangleMesh& m) {
  Topology t;
  std::map<std::pair<std::uint32_t, std::uint32_t>, int> directed;
  std::set<std::uint32_t> used;
  for (std::size_t f = 0; f < m.triangle_count(); ++f)
    for (int c = 0; c < 3; ++c) {
      const std::uint32_t a = m.tri[3 * f + c], b = m.tri[3 * f + (c + 1) % 3];
      ++directed[{a, b}];
      used.insert(a);
    }
  std::map<std::pair<std::uint32_t, std::uint32_t>, int> undirected;
  for (const auto& [e, n] : directed) {
    undirected[{std::min(e.first, e.second), std::max(e.first, e.second)}] += n;
    auto r = directed.find({e.second, e.first});
    if (n != 1 || r == directed.end() || r->second != 1) ++t.misoriented_edges;
  }
  for (const auto& [e, n] : undirected) {
    if (n == 1) ++t.boundary_edges;
    if (n > 2) ++t.nonmanifold_edges;
  }
  // Vertex manifoldness: the triangles around a vertex must form a single fan.
  std::vector<std::vector<std::pair<std::uint32_t, std::uint32_t>>> ring(m.vertex_count());
  for (std::size_t f = 0; f < m.triangle_count(); ++f)
    for (int c = 0; c < 3; ++c)
      ring[m.tri[3 * f + c]].push_back({m.tri[3 * f + (c + 1) % 3], m.tri[3 * f + (c + 2) % 3]});
  for (std::uint32_t v : used) {
    const auto& r = ring[v];
    std::map<std::uint32_t, std::uint32_t> next;
    for (const auto& [a, b] : r) next[a] = b;
    std::size_t steps = 0;
    std::uint32_t cur = r[0].first;
    do {
      auto it = next.find(cur);
      if (it == next.end()) break;
      cur = it->second;
      ++steps;
    } while (cur != r[0].first && steps <= r.size());
    if (steps != r.size()) ++t.nonmanifold_vertices;
  }
  t.vertices = used.size();
  t.edges = undirected.size();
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

}  // namespace octomesh::test
