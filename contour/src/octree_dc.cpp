#include <tbb/parallel_for.h>

#include <array>

#include "octomesh/contour.h"
#include "quads.h"

namespace octomesh {
namespace {

using Node = Octree::Node;
using Quad = std::array<Node, 4>;

/// Quadrants around an edge along axis a, counter-clockwise seen from +a: offsets on the
/// axes (a+1)%3 and (a+2)%3 (0: the cell lies below the edge line on that axis).
constexpr int quad_du[4] = {0, 1, 1, 0};
constexpr int quad_dv[4] = {0, 0, 1, 1};
/// The edge as a cube edge of the cell in each quadrant: t1 + 2 t2 with t = 1 - offset.
constexpr int quad_local_edge[4] = {3, 2, 0, 1};

class OctreeContourer {
 public:
  OctreeContourer(const Octree& t, const HermiteGrid& g, std::vector<std::array<std::uint32_t, 4>>& quads)
      : t_(t), g_(g), quads_(quads) {}

  void cell(const Node& n) {
    if (t_.is_leaf(n)) return;
    Node c[8];
    for (int o = 0; o < 8; ++o) c[o] = t_.child(n, o);
    for (int o = 0; o < 8; ++o) cell(c[o]);
    for (int a = 0; a < 3; ++a)
      for (int o = 0; o < 8; ++o)
        if (!((o >> a) & 1)) face(c[o], c[o | (1 << a)], a);
    for (int a = 0; a < 3; ++a) {
      const int u = (a + 1) % 3, v = (a + 2) % 3;
      for (int s = 0; s < 2; ++s) {
        Quad q;
        for (int m = 0; m < 4; ++m) q[m] = c[(s << a) | (quad_du[m] << u) | (quad_dv[m] << v)];
        edge(q, a);
      }
    }
  }

  /// n0 lies below n1 along axis a.
  void face(const Node& n0, const Node& n1, int a) {
    if (t_.is_leaf(n0) && t_.is_leaf(n1)) return;
    const int u = (a + 1) % 3, v = (a + 2) % 3;
    for (int du = 0; du < 2; ++du)
      for (int dv = 0; dv < 2; ++dv)
        face(t_.child(n0, (1 << a) | (du << u) | (dv << v)), t_.child(n1, (du << u) | (dv << v)), a);
    // The two edges along b in the face's plane, split in halves along b.
    for (int b : {u, v}) {
      const int bu = (b + 1) % 3;
      const int c = 3 - a - b;
      for (int s = 0; s < 2; ++s) {
        Quad q;
        for (int m = 0; m < 4; ++m) {
          const int side_a = bu == a ? quad_du[m] : quad_dv[m];
          const int side_c = bu == a ? quad_dv[m] : quad_du[m];
          const Node& from = side_a ? n1 : n0;
          q[m] = t_.child(from, ((1 - side_a) << a) | (side_c << c) | (s << b));
        }
        edge(q, b);
      }
    }
  }

  void edge(const Quad& q, int a) {
    if (t_.is_leaf(q[0]) && t_.is_leaf(q[1]) && t_.is_leaf(q[2]) && t_.is_leaf(q[3])) {
      process_edge(q, a);
      return;
    }
    const int u = (a + 1) % 3, v = (a + 2) % 3;
    for (int s = 0; s < 2; ++s) {
      Quad r;
      for (int m = 0; m < 4; ++m) r[m] = t_.child(q[m], (s << a) | ((1 - quad_du[m]) << u) | ((1 - quad_dv[m]) << v));
      edge(r, a);
    }
  }

 private:
  void process_edge(const Quad& q, int a) {
    int smallest = 0;
    for (int m = 0; m < 4; ++m) {
      if (q[m].index == Octree::empty) return;
      if (q[m].level > q[smallest].level) smallest = m;
    }
    // The minimal edge is an edge of the smallest leaf: the signs at its ends decide.
    const int local = a * 4 + quad_local_edge[smallest];
    const std::array<std::uint32_t, 3> o = t_.origin(q[smallest]);
    const std::uint32_t s = t_.size(q[smallest]);
    const int c0 = detail::edge_corner(local, 0);
    const std::uint32_t p0[3] = {o[0] + s * (c0 & 1), o[1] + s * ((c0 >> 1) & 1), o[2] + s * ((c0 >> 2) & 1)};
    const bool in0 = g_.inside_or_outer(p0[0], p0[1], p0[2]);
    const bool in1 = g_.inside_or_outer(p0[0] + (a == 0) * s, p0[1] + (a == 1) * s, p0[2] + (a == 2) * s);
    if (in0 == in1) return;
    const auto& table = detail::mc_table();
    std::array<std::uint32_t, 4> v;
    for (int m = 0; m < 4; ++m) {
      std::uint32_t id = t_.first_vertex(q[m]);
      if (t_.vertex_count(q[m]) > 1)
        id += static_cast<std::uint32_t>(table[t_.corner_case(q[m])].polygon_of_edge[a * 4 + quad_local_edge[m]]);
      v[m] = id;
    }
    if (!in0) std::swap(v[1], v[3]);  // the surface faces -a
    quads_.push_back(v);
  }

  const Octree& t_;
  const HermiteGrid& g_;
  std::vector<std::array<std::uint32_t, 4>>& quads_;
};

}  // namespace

TriangleMesh dual_contour(const Octree& tree, const HermiteGrid& grid, ContourStats* stats) {
  std::vector<std::array<std::uint32_t, 4>> quads;
  OctreeContourer(tree, grid, quads).cell(tree.root());

  const std::vector<Vec3>& pos = tree.vertex_positions();
  const std::vector<Vec3>& nrm = tree.vertex_normals();
  const double h = grid.frame().min_spacing();
  std::vector<std::uint32_t> tri(6 * quads.size());
  std::vector<std::uint8_t> kind(quads.size());  // 2: quad, 1: triangle, 0: degenerate
  tbb::parallel_for(std::size_t(0), quads.size(), [&](std::size_t i) {
    const auto& q = quads[i];
    std::uint32_t* t = &tri[6 * i];
    // Two positions of one leaf: a triangle (cannot happen with distinct quadrants, kept for safety).
    int distinct = 4;
    for (int m = 0; m < 4; ++m) distinct -= q[m] == q[(m + 1) % 4];
    if (distinct == 4) {
      detail::split_quad(q.data(), pos, nrm, 1e-6 * h * h, t);
      kind[i] = 2;
    } else if (distinct == 3) {
      int w = 0;
      for (int m = 0; m < 4; ++m)
        if (q[m] != q[(m + 3) % 4]) t[w++] = q[m];
      kind[i] = 1;
    }
  });
  // Keep the vertices the triangles use, in order of first use: deterministic.
  TriangleMesh mesh;
  std::vector<std::uint32_t> remap(pos.size(), Octree::empty);
  for (std::size_t i = 0; i < quads.size(); ++i)
    for (int k = 0; k < 3 * kind[i]; ++k) {
      std::uint32_t& r = remap[tri[6 * i + k]];
      if (r == Octree::empty) {
        r = static_cast<std::uint32_t>(mesh.xyz.size() / 3);
        const Vec3& p = pos[tri[6 * i + k]];
        mesh.xyz.insert(mesh.xyz.end(), {p[0], p[1], p[2]});
      }
      mesh.tri.push_back(r);
    }
  if (stats) {
    stats->sign_edges = quads.size();
    stats->cells = 0;
    for (std::size_t c : tree.leaves_per_level()) stats->cells += c;
  }
  return mesh;
}

}  // namespace octomesh
