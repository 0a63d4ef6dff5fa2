// The triangle mesh every octomesh module exchanges: positions in doubles and
// indexed triangles. Used for the input soup and the output mesh alike.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <limits>
#include <cstdint>
#include <vector>

namespace octomesh {

struct TriangleMesh {
  std::vector<double> xyz;         ///< 3 coordinates per vertex
  std::vector<std::uint32_t> tri;  ///< 3 vertex indices per triangle, counter-clockwise seen from outside

  std::size_t vertex_count() const { return xyz.size() / 3; }
  std::size_t triangle_count() const { return tri.size() / 3; }
  std::array<double, 3> vertex(std::size_t v) const { return {xyz[3 * v], xyz[3 * v + 1], xyz[3 * v + 2]}; }
};

/// Hash of a triangle's three vertex indices (sort them first for an unordered key).
struct TriangleKeyHash {
  std::size_t operator()(const std::array<std::uint32_t, 3>& t) const {
    std::uint64_t h = t[0];
    h = h * 0x9E3779B97F4A7C15ull ^ t[1];
    h = h * 0x9E3779B97F4A7C15ull ^ t[2];
    return static_cast<std::size_t>(h ^ (h >> 29));
  }
};

/// Axis-aligned bounding box of the vertices used by triangles.
struct Bounds {
  std::array<double, 3> lo{0, 0, 0};
  std::array<double, 3> hi{0, 0, 0};
  double diagonal() const {
    return std::sqrt((hi[0] - lo[0]) * (hi[0] - lo[0]) + (hi[1] - lo[1]) * (hi[1] - lo[1]) +
                     (hi[2] - lo[2]) * (hi[2] - lo[2]));
  }
  double longest_side() const { return std::max({hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]}); }
};

/// Each vertex's component (triangles joined by shared vertices) as one vertex of it, the
/// same for all of its vertices (union-find; an unused vertex is its own).
inline std::vector<std::uint32_t> vertex_components(const TriangleMesh& mesh) {
  std::vector<std::uint32_t> parent(mesh.vertex_count());
  for (std::uint32_t v = 0; v < parent.size(); ++v) parent[v] = v;
  auto find = [&](std::uint32_t v) {
    while (parent[v] != v) v = parent[v] = parent[parent[v]];
    return v;
  };
  for (std::size_t t = 0; t < mesh.triangle_count(); ++t)
    for (int c = 1; c < 3; ++c) parent[find(mesh.tri[3 * t + c])] = find(mesh.tri[3 * t]);
  for (std::uint32_t v = 0; v < parent.size(); ++v) parent[v] = find(v);
  return parent;
}

inline Bounds bounds_of(const TriangleMesh& mesh) {
  if (mesh.tri.empty()) return Bounds{};
  constexpr double inf = std::numeric_limits<double>::infinity();
  Bounds b{{inf, inf, inf}, {-inf, -inf, -inf}};
  for (std::uint32_t v : mesh.tri)
    for (int a = 0; a < 3; ++a) {
      b.lo[a] = std::min(b.lo[a], mesh.xyz[3 * v + a]);
      b.hi[a] = std::max(b.hi[a], mesh.xyz[3 * v + a]);
    }
  return b;
}

}  // namespace octomesh
