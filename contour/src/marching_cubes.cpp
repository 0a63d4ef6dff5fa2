#include <tbb/parallel_for.h>

#include "grid_cells.h"
#include "octomesh/contour.h"
#include "octomesh/error.h"

namespace octomesh {

TriangleMesh marching_cubes(const HermiteGrid& grid, ContourStats* stats) {
  const std::vector<SignEdge> edges = grid.sign_edges();
  const std::vector<std::uint64_t> cells = detail::cells_of(edges);
  const Frame& frame = grid.frame();

  // One vertex per sign edge, at a crossing whose direction matches the sign change.
  TriangleMesh mesh;
  mesh.xyz.resize(3 * edges.size());
  std::array<std::vector<std::pair<std::uint64_t, std::uint32_t>>, 3> by_axis;
  for (std::size_t e = 0; e < edges.size(); ++e)
    by_axis[edges[e].axis].push_back({detail::cell_key(edges[e].i, edges[e].j, edges[e].k), static_cast<std::uint32_t>(e)});
  for (auto& v : by_axis) tbb::parallel_sort(v.begin(), v.end());
  tbb::parallel_for(std::size_t(0), edges.size(), [&](std::size_t e) {
    const SignEdge& s = edges[e];
    const int a = s.axis;
    const std::uint32_t p[3] = {s.i, s.j, s.k};
    Vec3 x = frame.vertex(s.i, s.j, s.k);
    const auto xs = grid.edge(a, s.i, s.j, s.k);
    const int want = s.inside_first ? -1 : 1;
    const Crossing* pick = nullptr;
    for (const Crossing& c : xs)
      if (!pick && c.sign == want) pick = &c;
    if (!pick && !xs.empty()) pick = &xs[0];
    if (pick) {
      x = grid.point(a, p[(a + 1) % 3], p[(a + 2) % 3], *pick);
    } else {
      x[a] = 0.5 * (frame.plane(a, p[a]) + frame.plane(a, p[a] + 1));
    }
    for (int c = 0; c < 3; ++c) mesh.xyz[3 * e + c] = x[c];
  });

  const auto& table = detail::mc_table();
  auto vertex_of = [&](std::uint32_t i, std::uint32_t j, std::uint32_t k, int edge) {
    const int a = edge / 4;
    std::uint32_t p[3] = {i, j, k};
    p[(a + 1) % 3] += edge & 1;
    p[(a + 2) % 3] += (edge >> 1) & 1;
    const auto& v = by_axis[a];
    const std::uint64_t key = detail::cell_key(p[0], p[1], p[2]);
    auto it = std::lower_bound(v.begin(), v.end(), std::make_pair(key, std::uint32_t(0)));
    // The cell's case comes from the same signs as the edges: every sign edge it names is
    // listed (else the signs and their edges disagree: never read past the list).
    if (it == v.end() || it->first != key) throw Error(ErrorKind::internal, "marching cubes: a cell's sign edge is not listed");
    return it->second;
  };
  auto case_of = [&](std::uint64_t key) {
    return grid.corner_case({detail::key_i(key), detail::key_j(key), detail::key_k(key)});
  };
  std::vector<std::uint32_t> count(cells.size() + 1);
  tbb::parallel_for(std::size_t(0), cells.size(), [&](std::size_t c) {
    std::uint32_t n = 0;
    for (const auto& poly : table[case_of(cells[c])].polygons) n += static_cast<std::uint32_t>(poly.size() - 2);
    count[c + 1] = n;
  });
  for (std::size_t c = 0; c < cells.size(); ++c) count[c + 1] += count[c];
  mesh.tri.resize(3ull * count.back());
  tbb::parallel_for(std::size_t(0), cells.size(), [&](std::size_t c) {
    const std::uint32_t i = detail::key_i(cells[c]), j = detail::key_j(cells[c]), k = detail::key_k(cells[c]);
    std::uint32_t* t = &mesh.tri[3ull * count[c]];
    for (const auto& poly : table[case_of(cells[c])].polygons) {
      const std::uint32_t v0 = vertex_of(i, j, k, poly[0]);
      std::uint32_t prev = vertex_of(i, j, k, poly[1]);
      for (std::size_t m = 2; m < poly.size(); ++m) {
        const std::uint32_t cur = vertex_of(i, j, k, poly[m]);
        *t++ = v0, *t++ = prev, *t++ = cur;
        prev = cur;
      }
    }
  });
  if (stats) {
    stats->sign_edges = edges.size();
    stats->cells = cells.size();
  }
  return mesh;
}

}  // namespace octomesh
