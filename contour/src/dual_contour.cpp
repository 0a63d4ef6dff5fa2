#include <tbb/parallel_for.h>

#include <cmath>

#include "grid_cells.h"
#include "octomesh/contour.h"

namespace octomesh {
namespace {

struct CellVertex {
  Vec3 p;
  Vec3 n;  // mean crossing normal (zero when the cell has no crossing)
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

double min_angle_cos(const Vec3& a, const Vec3& b, const Vec3& c) {
  // The largest cosine over the triangle's corners: smaller is a better triangle.
  auto cosine = [](const Vec3& o, const Vec3& p, const Vec3& q) {
    const Vec3 u = p - o, w = q - o;
    const double l = u.norm() * w.norm();
    return l > 0 ? u.dot(w) / l : 1.0;
  };
  return std::max({cosine(a, b, c), cosine(b, c, a), cosine(c, a, b)});
}

}  // namespace

TriangleMesh dual_contour(const HermiteGrid& grid, const ContourOptions& options, ContourStats* stats) {
  const std::vector<SignEdge> edges = grid.sign_edges();
  const std::vector<std::uint64_t> cells = detail::cells_of(edges);
  const Frame& frame = grid.frame();

  std::vector<CellVertex> verts(cells.size());
  std::vector<std::uint8_t> no_data(cells.size()), constrained(cells.size());
  tbb::parallel_for(std::size_t(0), cells.size(), [&](std::size_t c) {
    const std::uint32_t i = detail::key_i(cells[c]), j = detail::key_j(cells[c]), k = detail::key_k(cells[c]);
    Qef qef;
    Vec3 nsum = Vec3::Zero();
    grid.accumulate_cell(i, j, k, qef, nsum);
    const Box box = frame.cell_box(i, j, k);
    const QefSolution s = qef.solve(box, options.qef);
    verts[c].p = s.point;
    verts[c].n = nsum.norm() > 0 ? Vec3(nsum.normalized()) : Vec3::Zero();
    no_data[c] = qef.empty();
    constrained[c] = s.on_boundary;
  });

  TriangleMesh mesh;
  mesh.xyz.resize(3 * cells.size());
  for (std::size_t c = 0; c < cells.size(); ++c)
    for (int a = 0; a < 3; ++a) mesh.xyz[3 * c + a] = verts[c].p[a];

  // Two triangles per sign edge, written at fixed positions: the same output for any thread count.
  std::vector<std::uint32_t> tri(6 * edges.size());
  std::vector<std::uint8_t> valid(edges.size());
  const double h2 = frame.min_spacing() * frame.min_spacing();
  tbb::parallel_for(std::size_t(0), edges.size(), [&](std::size_t e) {
    std::uint64_t keys[4];
    if (!detail::cells_around(edges[e], keys)) return;
    std::uint32_t q[4];
    for (int m = 0; m < 4; ++m) q[m] = detail::index_of(cells, keys[m]);
    if (!edges[e].inside_first) std::swap(q[1], q[3]);  // the normal points to -axis
    const CellVertex* v[4] = {&verts[q[0]], &verts[q[1]], &verts[q[2]], &verts[q[3]]};
    const double e02 = diagonal_error(v, 0, 2), e13 = diagonal_error(v, 1, 3);
    bool split02;
    if (std::fabs(e02 - e13) > 1e-6 * h2) {
      split02 = e02 < e13;
    } else {
      const double a = std::max(min_angle_cos(v[0]->p, v[1]->p, v[2]->p), min_angle_cos(v[0]->p, v[2]->p, v[3]->p));
      const double b = std::max(min_angle_cos(v[0]->p, v[1]->p, v[3]->p), min_angle_cos(v[1]->p, v[2]->p, v[3]->p));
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
    stats->cells_without_data = 0;
    stats->constrained = 0;
    for (std::size_t c = 0; c < cells.size(); ++c) {
      stats->cells_without_data += no_data[c];
      stats->constrained += constrained[c];
    }
  }
  return mesh;
}

}  // namespace octomesh
