#include <tbb/parallel_for.h>

#include <array>

#include "grid_cells.h"
#include "quads.h"
#include "octomesh/contour.h"

namespace octomesh {

TriangleMesh dual_contour(const HermiteGrid& grid, const ContourOptions& options, ContourStats* stats) {
  const std::vector<SignEdge> edges = grid.sign_edges();
  const std::vector<std::uint64_t> cells = detail::cells_of(edges);
  const Frame& frame = grid.frame();
  // MC case of every cell, then one vertex per surface component.
  std::vector<const detail::McCase*> cases(cells.size());
  std::vector<std::uint32_t> first(cells.size() + 1, 0);
  tbb::parallel_for(std::size_t(0), cells.size(), [&](std::size_t c) {
    cases[c] = &grid.dc_cell_case({detail::key_i(cells[c]), detail::key_j(cells[c]), detail::key_k(cells[c])});
    first[c + 1] = static_cast<std::uint32_t>(cases[c]->polygons.size());
  });
  for (std::size_t c = 0; c < cells.size(); ++c) first[c + 1] += first[c];

  std::vector<Vec3> pos(first.back()), nrm(first.back());
  std::vector<std::uint8_t> no_data(pos.size()), constrained(pos.size());
  tbb::parallel_for(std::size_t(0), cells.size(), [&](std::size_t c) {
    const std::uint32_t i = detail::key_i(cells[c]), j = detail::key_j(cells[c]), k = detail::key_k(cells[c]);
    const detail::McCase& mc = *cases[c];
    const Box box = frame.cell_box(i, j, k);
    for (std::size_t comp = 0; comp < mc.polygons.size(); ++comp) {
      Qef qef;
      Vec3 nsum = Vec3::Zero();
      if (mc.polygons.size() == 1) {
        grid.accumulate_cell(i, j, k, qef, nsum);  // every crossing, also pairs on one edge
      } else {
        for (std::uint8_t e : mc.polygons[comp]) grid.accumulate_cube_edge({i, j, k}, e, qef, nsum);
      }
      const QefSolution s = qef.solve(box, options.qef);
      pos[first[c] + comp] = s.point;
      nrm[first[c] + comp] = nsum.norm() > 0 ? Vec3(nsum.normalized()) : Vec3::Zero();
      no_data[first[c] + comp] = qef.empty();
      constrained[first[c] + comp] = s.on_boundary;
    }
  });

  TriangleMesh mesh;
  mesh.xyz.resize(3 * pos.size());
  for (std::size_t v = 0; v < pos.size(); ++v)
    for (int a = 0; a < 3; ++a) mesh.xyz[3 * v + a] = pos[v][a];

  // Two triangles per sign edge, written at fixed positions: the same output for any thread count.
  std::vector<std::uint32_t> tri(6 * edges.size());
  std::vector<std::uint8_t> valid(edges.size());
  const double h2 = frame.min_spacing() * frame.min_spacing();
  tbb::parallel_for(std::size_t(0), edges.size(), [&](std::size_t e) {
    std::uint64_t keys[4];
    const SignEdge& se = edges[e];
    if (!detail::cells_around(se, keys)) return;
    // The sign edge seen from each of the four cells: offsets (1,1), (0,1), (0,0), (1,0)
    // on the transverse axes, as cells_around orders them.
    static constexpr int local[4] = {1 + 2, 0 + 2, 0, 1};
    std::uint32_t q[4];
    for (int m = 0; m < 4; ++m) {
      const std::uint32_t c = detail::index_of(cells, keys[m]);
      const int comp = cases[c]->polygon_of_edge[se.axis * 4 + local[m]];
      q[m] = first[c] + static_cast<std::uint32_t>(comp);
    }
    if (!se.inside_first) std::swap(q[1], q[3]);  // the normal points to -axis
    detail::split_quad(q, pos, nrm, 1e-6 * h2, &tri[6 * e]);
    valid[e] = 1;
  });
  mesh.tri.reserve(tri.size());
  for (std::size_t e = 0; e < edges.size(); ++e)
    if (valid[e]) mesh.tri.insert(mesh.tri.end(), tri.begin() + 6 * e, tri.begin() + 6 * e + 6);

  if (stats) {
    stats->sign_edges = edges.size();
    stats->cells = cells.size();
    stats->split_cells = pos.size() - cells.size();
    stats->cells_without_data = 0;
    stats->constrained = 0;
    for (std::size_t v = 0; v < pos.size(); ++v) {
      stats->cells_without_data += no_data[v];
      stats->constrained += constrained[v];
    }
  }
  return mesh;
}

}  // namespace octomesh
