// Cell and edge keys of the uniform grid, shared by the DC and MC contourers.
#pragma once

#include <tbb/parallel_sort.h>

#include <algorithm>
#include <cstdint>
#include <vector>

#include "octomesh/octree.h"

namespace octomesh::detail {

inline std::uint64_t cell_key(std::uint32_t i, std::uint32_t j, std::uint32_t k) {
  return std::uint64_t(i) | (std::uint64_t(j) << 21) | (std::uint64_t(k) << 42);
}
inline std::uint32_t key_i(std::uint64_t key) { return static_cast<std::uint32_t>(key & 0x1FFFFF); }
inline std::uint32_t key_j(std::uint64_t key) { return static_cast<std::uint32_t>((key >> 21) & 0x1FFFFF); }
inline std::uint32_t key_k(std::uint64_t key) { return static_cast<std::uint32_t>((key >> 42) & 0x1FFFFF); }

/// The four cells around a sign edge, counter-clockwise seen from +axis (the quad's
/// outward orientation when the lower vertex is inside). False at the domain border.
inline bool cells_around(const SignEdge& e, std::uint64_t out[4]) {
  const int u = (e.axis + 1) % 3, v = (e.axis + 2) % 3;
  const std::uint32_t p[3] = {e.i, e.j, e.k};
  if (p[u] == 0 || p[v] == 0) return false;
  static constexpr int du[4] = {1, 0, 0, 1}, dv[4] = {1, 1, 0, 0};
  for (int q = 0; q < 4; ++q) {
    std::uint32_t c[3] = {p[0], p[1], p[2]};
    c[u] -= du[q];
    c[v] -= dv[q];
    out[q] = cell_key(c[0], c[1], c[2]);
  }
  return true;
}

/// Sorted distinct keys of the cells around the sign edges.
inline std::vector<std::uint64_t> cells_of(const std::vector<SignEdge>& edges) {
  std::vector<std::uint64_t> keys;
  keys.reserve(4 * edges.size());
  std::uint64_t c[4];
  for (const SignEdge& e : edges)
    if (cells_around(e, c)) keys.insert(keys.end(), c, c + 4);
  tbb::parallel_sort(keys.begin(), keys.end());
  keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
  return keys;
}

inline std::uint32_t index_of(const std::vector<std::uint64_t>& sorted, std::uint64_t key) {
  return static_cast<std::uint32_t>(std::lower_bound(sorted.begin(), sorted.end(), key) - sorted.begin());
}

}  // namespace octomesh::detail
