// The octree's dual structure by recursion over cells, faces and edges (Ju et al. 2002
// for Dual Contouring; Schaefer & Warren 2004 add the vertex recursion for the dual grid).
//
//   cell(n)      8 cell + 12 face + 6 edge (+ 1 vertex) on the children of n
//   face(a, b)   4 face + 4 edge (+ 1 vertex) on the children touching the shared face
//   edge(q[4])   2 edge (+ 1 vertex) on the children touching the shared edge; once all
//                four are leaves: visitor.leaf_edge(q, axis)
//   vertex(v[8]) the children touching the shared vertex until all eight are leaves:
//                visitor.dual_cell(v, position)
//
// A leaf stands for its own children (Octree::child returns it), so the recursion goes
// on past leaves of different sizes. Positions are grid-vertex indices.
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <vector>

#include "octomesh/octree.h"

namespace octomesh::detail {

using Node = Octree::Node;
using Quad = std::array<Node, 4>;
using Index3 = std::array<std::uint32_t, 3>;

/// Quadrants around an edge along axis a, counter-clockwise seen from +a: offsets on the
/// axes (a+1)%3 and (a+2)%3 (0: the cell lies below the edge line on that axis).
constexpr int quad_du[4] = {0, 1, 1, 0};
constexpr int quad_dv[4] = {0, 0, 1, 1};

/// Visitor: `void leaf_edge(const Quad&, int axis)` when `Visitor::edges` is true, and
/// `void dual_cell(const std::array<Node, 8>&, const Index3& vertex)` when
/// `Visitor::vertices` is true (corner c of the dual cell is the leaf on side c of the
/// vertex: x = bit 0, y = bit 1, z = bit 2). A visitor with `bool wanted(const Node&)`
/// restricts the recursion to what touches wanted nodes: a cell, face, edge or vertex
/// whose nodes are all unwanted is skipped, so only the dual edges and cells that have a
/// wanted leaf (a leaf is wanted where an ancestor of it is, for the recursion to
/// reach it) are visited.
template <class Visitor>
class DualTraversal {
  static constexpr bool partial = requires(Visitor& v, const Node& n) { v.wanted(n); };
  bool wanted(const Node& n) const {
    if constexpr (partial) return v_.wanted(n);
    return true;
  }

 public:
  DualTraversal(const Octree& t, Visitor& v) : t_(t), v_(v) {}

  void run() { cell(t_.root(), {0, 0, 0}, t_.size(t_.root())); }

  /// One call of the recursion (cell, face or edge), kept to be made later.
  struct Call {
    enum Kind : std::uint8_t { cell, face, edge } kind;
    std::uint8_t axis;       ///< face, edge
    Quad nodes;              ///< cell: nodes[0]; face: nodes[0] below nodes[1]; edge: all four
    Index3 origin;
    std::uint32_t size;
  };
  /// The calls that run() makes `depth` levels down its recursion, and the leaf edges it
  /// meets above them, in the order run() makes them: making them in that order (call)
  /// visits what run() visits, in its order, so they can be made in parallel, each with
  /// its own visitor, and their results joined in order. (Edges only: no vertex recursion.)
  std::vector<Call> calls(int depth) {
    static_assert(!Visitor::vertices, "calls() records no vertex recursion");
    std::vector<Call> out;
    record_ = &out;
    record_depth_ = depth;
    depth_ = 0;
    run();
    record_ = nullptr;
    return out;
  }
  void call(const Call& c) {
    switch (c.kind) {
      case Call::cell: cell(c.nodes[0], c.origin, c.size); break;
      case Call::face: face(c.nodes[0], c.nodes[1], c.axis, c.origin, c.size); break;
      case Call::edge: edge(c.nodes, c.axis, c.origin, c.size); break;
    }
  }

  /// The same, and the root's boundary too: the root is surrounded by 26 outside nodes of
  /// its size (see outside_node), so the dual cells also cover the space between the root's
  /// boundary and the centres of the leaves along it.
  void run_with_boundary() {
    const Node root = t_.root();
    const std::uint32_t s = t_.size(root);
    run();
    for (int a = 0; a < 3; ++a) {
      face(outside_node(a, -1), root, a, {0, 0, 0}, s);
      face(root, outside_node(a, 1), a, plus({0, 0, 0}, a, s), s);
    }
    for (int a = 0; a < 3; ++a) {
      const int u = (a + 1) % 3, v = (a + 2) % 3;
      for (int eu = 0; eu < 2; ++eu)
        for (int ev = 0; ev < 2; ++ev) {
          // The root edge along a at u = eu * s, v = ev * s: the root is in the quadrant
          // that lies above the edge line on the axes where it sits at 0.
          Quad q;
          for (int m = 0; m < 4; ++m) {
            const int ou = quad_du[m] - (1 - eu), ov = quad_dv[m] - (1 - ev);  // offsets -1, 0 from the root
            int d[3] = {0, 0, 0};
            d[u] = ou;
            d[v] = ov;
            q[m] = ou == 0 && ov == 0 ? root : outside_node(d[0], d[1], d[2]);
          }
          edge(q, a, plus(plus({0, 0, 0}, u, eu * s), v, ev * s), s);
        }
    }
    for (int k = 0; k < 8; ++k) {
      // The root corner k: the root lies on side 1 - bit of every axis of the star.
      std::array<Node, 8> star;
      for (int c = 0; c < 8; ++c) {
        int d[3];
        for (int a = 0; a < 3; ++a) d[a] = ((c >> a) & 1) - 1 + ((k >> a) & 1);  // -1, 0 or 1 from the root
        star[c] = d[0] == 0 && d[1] == 0 && d[2] == 0 ? root : outside_node(d[0], d[1], d[2]);
      }
      vertex(star, {s * (k & 1), s * ((k >> 1) & 1), s * (k >> 2)});
    }
  }

  /// The node of the root's size at offset (dx, dy, dz) in {-1, 0, 1} from the root:
  /// level 0, empty, with a non-zero code (the root's code is 0).
  static Node outside_node(int dx, int dy, int dz) {
    Node n;
    n.level = 0;
    n.index = Octree::empty;
    n.code = static_cast<std::uint64_t>(1 + (dx + 1) + 3 * (dy + 1) + 9 * (dz + 1));
    return n;
  }
  static Node outside_node(int axis, int side) {
    int d[3] = {0, 0, 0};
    d[axis] = side;
    return outside_node(d[0], d[1], d[2]);
  }
  static bool is_outside(const Node& n) { return n.level == 0 && n.code != 0; }
  /// The offset of an outside node from the root.
  static std::array<int, 3> outside_offset(const Node& n) {
    const int c = static_cast<int>(n.code) - 1;
    return {c % 3 - 1, (c / 3) % 3 - 1, c / 9 - 1};
  }

 private:
  static Index3 plus(Index3 p, int axis, std::uint32_t d) {
    p[axis] += d;
    return p;
  }

  /// While calls() records (callers test record_ first, so that a traversal that does not
  /// record builds no arguments): whether this call is kept instead of made.
  bool recorded(typename Call::Kind kind, const Quad& nodes, int axis, const Index3& o, std::uint32_t s,
                bool leaf_edge = false) {
    if (depth_ < record_depth_ && !leaf_edge) return false;
    record_->push_back({kind, static_cast<std::uint8_t>(axis), nodes, o, s});
    return true;
  }
  /// Counts the recursion's depth while calls() records.
  struct Deeper {
    explicit Deeper(int& d) : d_(d) { ++d_; }
    ~Deeper() { --d_; }
    int& d_;
  };

  void cell(const Node& n, const Index3& o, std::uint32_t s) {
    if (t_.is_leaf(n) || !wanted(n)) return;
    if (record_ && recorded(Call::cell, {n, n, n, n}, 0, o, s)) return;
    const Deeper deeper(depth_);
    const std::uint32_t h = s / 2;
    std::array<Node, 8> c;
    for (int k = 0; k < 8; ++k) c[k] = t_.child(n, k);
    for (int k = 0; k < 8; ++k) cell(c[k], {o[0] + h * (k & 1), o[1] + h * ((k >> 1) & 1), o[2] + h * (k >> 2)}, h);
    for (int a = 0; a < 3; ++a)
      for (int k = 0; k < 8; ++k)
        if (!((k >> a) & 1)) {
          const int up = k | (1 << a);
          face(c[k], c[up], a, {o[0] + h * (up & 1), o[1] + h * ((up >> 1) & 1), o[2] + h * (up >> 2)}, h);
        }
    for (int a = 0; a < 3; ++a) {
      const int u = (a + 1) % 3, v = (a + 2) % 3;
      for (int side = 0; side < 2; ++side) {
        Quad q;
        for (int m = 0; m < 4; ++m) q[m] = c[(side << a) | (quad_du[m] << u) | (quad_dv[m] << v)];
        edge(q, a, plus(plus(plus(o, a, side * h), u, h), v, h), h);
      }
    }
    if constexpr (Visitor::vertices) vertex(c, {o[0] + h, o[1] + h, o[2] + h});
  }

  /// n0 lies below n1 along axis a; the face has lowest vertex fo and side fs.
  void face(const Node& n0, const Node& n1, int a, const Index3& fo, std::uint32_t fs) {
    if ((t_.is_leaf(n0) && t_.is_leaf(n1)) || !(wanted(n0) || wanted(n1))) return;
    if (record_ && recorded(Call::face, {n0, n1, n1, n1}, a, fo, fs)) return;
    const Deeper deeper(depth_);
    const int u = (a + 1) % 3, v = (a + 2) % 3;
    const std::uint32_t h = fs / 2;
    for (int du = 0; du < 2; ++du)
      for (int dv = 0; dv < 2; ++dv)
        face(t_.child(n0, (1 << a) | (du << u) | (dv << v)), t_.child(n1, (du << u) | (dv << v)), a,
             plus(plus(fo, u, du * h), v, dv * h), h);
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
        edge(q, b, plus(plus(fo, b, s * h), c, h), h);
      }
    }
    if constexpr (Visitor::vertices) {
      std::array<Node, 8> star;
      for (int k = 0; k < 8; ++k) star[k] = t_.child((k >> a) & 1 ? n1 : n0, k ^ (1 << a));
      vertex(star, plus(plus(fo, u, h), v, h));
    }
  }

  /// Four nodes around an edge along a (quadrants as quad_du, quad_dv); the edge starts
  /// at grid vertex eo and is es long.
  void edge(const Quad& q, int a, const Index3& eo, std::uint32_t es) {
    if (!(wanted(q[0]) || wanted(q[1]) || wanted(q[2]) || wanted(q[3]))) return;
    const bool leaves = t_.is_leaf(q[0]) && t_.is_leaf(q[1]) && t_.is_leaf(q[2]) && t_.is_leaf(q[3]);
    if (record_ && recorded(Call::edge, q, a, eo, es, leaves)) return;
    if (leaves) {
      if constexpr (Visitor::edges) v_.leaf_edge(q, a);
      return;
    }
    const Deeper deeper(depth_);
    const int u = (a + 1) % 3, v = (a + 2) % 3;
    const std::uint32_t h = es / 2;
    for (int s = 0; s < 2; ++s) {
      Quad r;
      for (int m = 0; m < 4; ++m) r[m] = t_.child(q[m], (s << a) | ((1 - quad_du[m]) << u) | ((1 - quad_dv[m]) << v));
      edge(r, a, plus(eo, a, s * h), h);
    }
    if constexpr (Visitor::vertices) {
      std::array<Node, 8> star;
      for (int m = 0; m < 4; ++m)
        for (int s = 0; s < 2; ++s)
          star[(s << a) | (quad_du[m] << u) | (quad_dv[m] << v)] =
              t_.child(q[m], (s << a) | ((1 - quad_du[m]) << u) | ((1 - quad_dv[m]) << v));
      vertex(star, plus(eo, a, h));
    }
  }

  void vertex(const std::array<Node, 8>& star, const Index3& p) {
    if constexpr (partial)
      if (std::none_of(star.begin(), star.end(), [&](const Node& n) { return wanted(n); })) return;
    bool all_leaves = true;
    for (const Node& n : star) all_leaves = all_leaves && t_.is_leaf(n);
    if (all_leaves) {
      v_.dual_cell(star, p);
      return;
    }
    std::array<Node, 8> next;
    for (int k = 0; k < 8; ++k) next[k] = t_.child(star[k], k ^ 7);
    vertex(next, p);
  }

  const Octree& t_;
  Visitor& v_;
  std::vector<Call>* record_ = nullptr;
  int record_depth_ = 0, depth_ = 0;
};

}  // namespace octomesh::detail
