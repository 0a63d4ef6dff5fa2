#include <tbb/parallel_for.h>

#include <cmath>

#include "grid_cells.h"
#include "octomesh/contour.h"

namespace octomesh {
namespace {

struct CellVertex {
  Vec3 p;
  Vec3 n;  // mean crossing normal (zero when there is no crossing)
};

/// Error of a diagonal: its midpoint against the tangent planes of the quad's four vertices.
double diagonal_error(const CellVertex* v[4], int a, int c) {
  const Vec3 m = 0.5 * (v[a]->p + v[c]->p);
  double e = 0;
  for (int q = 0; q < 4; ++q) {
    const double d = v[q]->n.dot(m - v[q]->p);
    e += d * d;
  }
  return e;
}

/// The largest corner cosine of a triangle: smaller is a better-shaped triangle.
double max_corner_cos(const Vec3& a, const Vec3& b, const Vec3& c) {
  auto cosine = [](const Vec3& o, const Vec3& p, const Vec3& q) {
    const Vec3 u = p - o, w = q - o;
    const double l = u.norm() * w.norm();
    return l > 0 ? u.dot(w) / l : 1.0;
  };
  return std::max({cosine(a, b, c), cosine(b, c, a), cosine(c, a, b)});
}

int corner_case(const HermiteGrid& grid, std::uint32_t i, std::uint32_t j, std::uint32_t k) {
  int s = 0;
  for (int c = 0; c < 8; ++c) s |= grid.inside(i + (c & 1), j + ((c >> 1) & 1), k + ((c >> 2) & 1)) << c;
  return s;
}

/// Adds the crossings of one cube edge of cell (i,j,k) to a QEF.
void accumulate_edge(const HermiteGrid& grid, std::uint32_t i, std::uint32_t j, std::uint32_t k, int edge, Qef& qef,
                     Vec3& nsum) {
  const int a = edge / 4, au = (a + 1) % 3, av = (a + 2) % 3;
  std::uint32_t p[3] = {i, j, k};
  p[au] += edge & 1;
  p[av] += (edge >> 1) & 1;
  for (const Crossing& x : grid.edge(a, p[0], p[1], p[2])) {
    const Vec3 n(x.n[0], x.n[1], x.n[2]);
    qef.add(grid.point(a, p[au], p[av], x), n);
    nsum += n;
  }
}

}  // namespace

TriangleMesh dual_contour(const HermiteGrid& grid, const ContourOptions& options, ContourStats* stats) {
  const std::vector<SignEdge> edges = grid.sign_edges();
  const std::vector<std::uint64_t> cells = detail::cells_of(edges);
  const Frame& frame = grid.frame();
  const auto& table = detail::mc_table();

  // Corner case of every cell, then one vertex per surface component.
  std::vector<std::uint8_t> cases(cells.size());
  std::vector<std::uint32_t> first(cells.size() + 1, 0);
  tbb::parallel_for(std::size_t(0), cells.size(), [&](std::size_t c) {
    cases[c] = static_cast<std::uint8_t>(
        corner_case(grid, detail::key_i(cells[c]), detail::key_j(cells[c]), detail::key_k(cells[c])));
    first[c + 1] = static_cast<std::uint32_t>(table[cases[c]].polygons.size());
  });
  for (std::size_t c = 0; c < cells.size(); ++c) first[c + 1] += first[c];

  std::vector<CellVertex> verts(first.back());
  std::vector<std::uint8_t> no_data(verts.size()), constrained(verts.size());
  tbb::parallel_for(std::size_t(0), cells.size(), [&](std::size_t c) {
    const std::uint32_t i = detail::key_i(cells[c]), j = detail::key_j(cells[c]), k = detail::key_k(cells[c]);
    const detail::McCase& mc = table[cases[c]];
    const Box box = frame.cell_box(i, j, k);
    for (std::size_t comp = 0; comp < mc.polygons.size(); ++comp) {
      Qef qef;
      Vec3 nsum = Vec3::Zero();
      if (mc.polygons.size() == 1) {
        grid.accumulate_cell(i, j, k, qef, nsum);  // every crossing, also pairs on one edge
      } else {
        for (std::uint8_t e : mc.polygons[comp]) accumulate_edge(grid, i, j, k, e, qef, nsum);
      }
      const QefSolution s = qef.solve(box, options.qef);
      CellVertex& v = verts[first[c] + comp];
      v.p = s.point;
      v.n = nsum.norm() > 0 ? Vec3(nsum.normalized()) : Vec3::Zero();
      no_data[first[c] + comp] = qef.empty();
      constrained[first[c] + comp] = s.on_boundary;
    }
  });

  TriangleMesh mesh;
  mesh.xyz.resize(3 * verts.size());
  for (std::size_t v = 0; v < verts.size(); ++v)
    for (int a = 0; a < 3; ++a) mesh.xyz[3 * v + a] = verts[v].p[a];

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
      const int comp = table[cases[c]].polygon_of_edge[se.axis * 4 + local[m]];
      q[m] = first[c] + static_cast<std::uint32_t>(comp);
    }
    if (!se.inside_first) std::swap(q[1], q[3]);  // the normal points to -axis
    const CellVertex* v[4] = {&verts[q[0]], &verts[q[1]], &verts[q[2]], &verts[q[3]]};
    const double e02 = diagonal_error(v, 0, 2), e13 = diagonal_error(v, 1, 3);
    bool split02;
    if (std::fabs(e02 - e13) > 1e-6 * h2) {
      split02 = e02 < e13;
    } else {
      const double a = std::max(max_corner_cos(v[0]->p, v[1]->p, v[2]->p), max_corner_cos(v[0]->p, v[2]->p, v[3]->p));
      const double b = std::max(max_corner_cos(v[0]->p, v[1]->p, v[3]->p), max_corner_cos(v[1]->p, v[2]->p, v[3]->p));
      split02 = a <= b;
    }
    std::uint32_t* t = &tri[6 * e];
    if (split02) {
      t[0] = q[0], t[1] = q[1], t[2] = q[2], t[3] = q[0], t[4] = q[2], t[5] = q[3];
    } else {
      t[0] = q[0], t[1] = q[1], t[2] = q[3], t[3] = q[1], t[4] = q[2], t[5] = q[3];
    }
    valid[e] = 1;
  });
  mesh.tri.reserve(tri.size());
  for (std::size_t e = 0; e < edges.size(); ++e)
    if (valid[e]) mesh.tri.insert(mesh.tri.end(), tri.begin() + 6 * e, tri.begin() + 6 * e + 6);

  if (stats) {
    stats->sign_edges = edges.size();
    stats->cells = cells.size();
    stats->split_cells = verts.size() - cells.size();
    stats->cells_without_data = 0;
    stats->constrained = 0;
    for (std::size_t v = 0; v < verts.size(); ++v) {
      stats->cells_without_data += no_data[v];
      stats->constrained += constrained[v];
    }
  }
  return mesh;
}

}  // namespace octomesh
