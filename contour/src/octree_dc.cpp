#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <iterator>
#include <stdexcept>
#include <string>
#include <type_traits>

#include "octomesh/contour.h"
#include "dual_traversal.h"
#include "quads.h"

namespace octomesh {
namespace {

using detail::Node;
using detail::Quad;

/// The edge as a cube edge of the cell in each quadrant: t1 + 2 t2 with t = 1 - offset.
constexpr int quad_local_edge[4] = {3, 2, 0, 1};

/// Emits a quad for every minimal octree edge with a sign change.
template <class Grid>
class OctreeContourer {
 public:
  static constexpr bool edges = true;
  static constexpr bool vertices = false;

  OctreeContourer(const Octree& t, const Grid& g, std::vector<std::array<std::uint32_t, 4>>& quads)
      : t_(t), g_(g), quads_(quads) {}

  void leaf_edge(const Quad& q, int a) { process_edge(q, a); }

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
    std::array<std::uint32_t, 4> v;
    for (int m = 0; m < 4; ++m) {
      std::uint32_t id = t_.first_vertex(q[m]);
      if (t_.vertex_count(q[m]) > 1) {  // a grid cell with several polygons
        const detail::McCase& mc = g_.dc_cell_case(t_.origin(q[m]), t_.corner_case(q[m]));
        id += static_cast<std::uint32_t>(mc.polygon_of_edge[a * 4 + quad_local_edge[m]]);
      }
      v[m] = id;
    }
    if (!in0) std::swap(v[1], v[3]);  // the surface faces -a
    quads_.push_back(v);
  }

  const Octree& t_;
  const Grid& g_;
  std::vector<std::array<std::uint32_t, 4>>& quads_;
};

/// Where a vertex goes when its triangles intersect others: the input's closest point to
/// its mass point (the mean of its crossings, inside its leaf), if that lies in the leaf's
/// box, else the mass point itself. When the surface is the input's offset at distance
/// `offset` (> 0), the offset's point instead: from the input's closest point out through
/// the mass point, `offset` from it.
Vec3 repair_place(const Octree& tree, const Frame& frame, const Scene& scene, std::uint32_t id, const Node& leaf,
                  double offset) {
  const Vec3 mass = tree.vertex_qefs()[id].mass_point();
  const Box box = node_box(frame, tree.origin(leaf), tree.size(leaf));
  Vec3 closest;
  if (offset > 0) {
    Vec3 on;
    if (scene.onto_offset(mass - scene.centre(), offset, offset + (box.hi - box.lo).norm(), on) &&
        box.contains(on + scene.centre()))
      return on + scene.centre();
    return mass;
  }
  if (scene.closest_within(mass - scene.centre(), (box.hi - box.lo).norm(), closest) &&
      box.contains(closest + scene.centre()))
    return closest + scene.centre();
  return mass;
}

}  // namespace

std::vector<std::uint32_t> nonmanifold_vertices(const TriangleMesh& m) {
  const std::size_t nv = m.vertex_count(), nt = m.triangle_count();
  std::vector<std::uint32_t> order(nv), weld(nv);
  for (std::uint32_t v = 0; v < nv; ++v) order[v] = v;
  auto pos = [&](std::uint32_t v) { return m.vertex(v); };
  tbb::parallel_sort(order.begin(), order.end(), [&](std::uint32_t a, std::uint32_t b) {
    const auto pa = pos(a), pb = pos(b);
    return pa != pb ? pa < pb : a < b;
  });
  for (std::size_t i = 0; i < nv; ++i)
    weld[order[i]] = i > 0 && pos(order[i]) == pos(order[i - 1]) ? weld[order[i - 1]] : order[i];
  std::vector<std::uint8_t> bad(nv, 0);
  std::vector<std::uint64_t> edges;
  edges.reserve(3 * nt);
  for (std::size_t t = 0; t < nt; ++t)
    for (int c = 0; c < 3; ++c) {
      std::uint64_t a = weld[m.tri[3 * t + c]], b = weld[m.tri[3 * t + (c + 1) % 3]];
      if (a == b) {
        bad[a] = 1;
        continue;
      }
      if (a > b) std::swap(a, b);
      edges.push_back(a << 32 | b);
    }
  tbb::parallel_sort(edges.begin(), edges.end());
  for (std::size_t i = 0; i < edges.size();) {
    std::size_t j = i;
    while (j < edges.size() && edges[j] == edges[i]) ++j;
    if (j - i != 2) bad[edges[i] >> 32] = bad[edges[i] & 0xFFFFFFFFu] = 1;
    i = j;
  }
  // Fans: the triangles around a welded vertex, joined across their shared edges.
  std::vector<std::uint32_t> first(nv + 1, 0), around;
  for (std::size_t t = 0; t < nt; ++t)
    for (int c = 0; c < 3; ++c) ++first[weld[m.tri[3 * t + c]] + 1];
  for (std::size_t v = 0; v < nv; ++v) first[v + 1] += first[v];
  around.resize(first[nv]);
  {
    std::vector<std::uint32_t> fill(first.begin(), first.end() - 1);
    for (std::size_t t = 0; t < nt; ++t)
      for (int c = 0; c < 3; ++c) around[fill[weld[m.tri[3 * t + c]]]++] = static_cast<std::uint32_t>(t);
  }
  tbb::parallel_for(std::size_t(0), nv, [&](std::size_t v) {
    if (bad[v] || first[v + 1] - first[v] < 3) return;
    // Link edges (the two other corners of each triangle); one cycle when they chain up.
    std::vector<std::pair<std::uint32_t, std::uint32_t>> link;
    for (std::uint32_t i = first[v]; i < first[v + 1]; ++i) {
      const std::uint32_t t = around[i];
      std::uint32_t o[2];
      int n = 0;
      for (int c = 0; c < 3; ++c)
        if (weld[m.tri[3 * t + c]] != v && n < 2) o[n++] = weld[m.tri[3 * t + c]];
      if (n == 2) link.push_back({o[0], o[1]});
    }
    // Walk from the first link edge; every edge reached means one fan.
    std::vector<std::uint8_t> used(link.size(), 0);
    std::uint32_t at = link[0].second, start = link[0].first;
    used[0] = 1;
    std::size_t reached = 1;
    for (bool moved = true; moved && at != start;) {
      moved = false;
      for (std::size_t e = 0; e < link.size(); ++e)
        if (!used[e] && (link[e].first == at || link[e].second == at)) {
          at = link[e].first == at ? link[e].second : link[e].first;
          used[e] = 1;
          ++reached;
          moved = true;
          break;
        }
    }
    if (reached != link.size()) bad[v] = 1;
  });
  std::vector<std::uint32_t> out;
  for (std::uint32_t v = 0; v < nv; ++v)
    if (bad[weld[v]]) out.push_back(v);
  return out;
}

namespace {

using Quads = std::vector<std::array<std::uint32_t, 4>>;

/// A quad's distinct corners (4: two triangles, 3: one, fewer: none).
int distinct_corners(const std::array<std::uint32_t, 4>& q) {
  int distinct = 4;
  for (int m = 0; m < 4; ++m) distinct -= q[m] == q[(m + 1) % 4];
  return distinct;
}

/// The subtrees a round of refinement replaced, by their roots' keys (Octree::key). A node
/// is touched when it is one of them, lies below one, or lies above one (so that the dual
/// recursion reaches what is below).
class Touched {
 public:
  explicit Touched(std::vector<std::uint64_t> keys) : keys_(std::move(keys)) {
    std::sort(keys_.begin(), keys_.end());
    keys_.erase(std::unique(keys_.begin(), keys_.end()), keys_.end());
    for (const std::uint64_t k : keys_) {
      const int level = static_cast<int>(k >> 58);
      min_level_ = std::min(min_level_, level);
      for (int l = 0; l <= level; ++l) above_.push_back(key_at(k, l));
    }
    std::sort(above_.begin(), above_.end());
    above_.erase(std::unique(above_.begin(), above_.end()), above_.end());
  }
  bool operator()(const Node& n) const {
    const std::uint64_t k = (std::uint64_t(n.level) << 58) | n.code;
    if (std::binary_search(above_.begin(), above_.end(), k)) return true;
    for (int l = n.level - 1; l >= min_level_; --l)
      if (std::binary_search(keys_.begin(), keys_.end(), key_at(k, l))) return true;
    return false;
  }

 private:
  /// The key of the ancestor of key k at level l (at most k's level).
  static std::uint64_t key_at(std::uint64_t k, int l) {
    const int level = static_cast<int>(k >> 58);
    const std::uint64_t code = k & ((std::uint64_t(1) << 58) - 1);
    return (std::uint64_t(l) << 58) | (code >> (3 * (level - l)));
  }
  std::vector<std::uint64_t> keys_, above_;
  int min_level_ = 64;
};

/// The quads of the minimal edges that have a touched leaf.
template <class Grid>
class PartialContourer : public OctreeContourer<Grid> {
 public:
  PartialContourer(const Octree& t, const Grid& g, Quads& quads, const Touched& touched)
      : OctreeContourer<Grid>(t, g, quads), touched_(touched) {}
  bool wanted(const Node& n) const { return touched_(n); }

 private:
  const Touched& touched_;
};

/// Every quad of the tree (one per minimal edge with a sign change, in the order of the
/// dual recursion).
template <class Grid>
Quads tree_quads(const Octree& tree, const Grid& grid) {
  using Traversal = detail::DualTraversal<OctreeContourer<Grid>>;
  Quads quads;
  OctreeContourer<Grid> visitor(tree, grid, quads);
  // The recursion's calls three levels down (and the leaf edges above them), made in
  // parallel and joined in order: the quads of run(), in its order.
  const std::vector<typename Traversal::Call> calls = Traversal(tree, visitor).calls(3);
  std::vector<Quads> parts(calls.size());
  tbb::parallel_for(std::size_t(0), calls.size(), [&](std::size_t i) {
    OctreeContourer<Grid> part(tree, grid, parts[i]);
    Traversal(tree, part).call(calls[i]);
  });
  std::size_t total = 0;
  for (const Quads& p : parts) total += p.size();
  quads.reserve(total);
  for (const Quads& p : parts) quads.insert(quads.end(), p.begin(), p.end());
  return quads;
}

/// The quads of `tree` after split_leaves(keys) made it from the tree whose leaves were
/// `before` (their first vertices before_first, and the vertex count last), from that
/// tree's quads: those of edges whose leaves all stay (renumbered), then those of the edges
/// that have a leaf under a key, found by a dual recursion that visits only what touches
/// the keys' subtrees. The same set of quads as tree_quads(tree, …), in another order.
template <class Grid>
Quads updated_quads(const Octree& tree, const Grid& grid, const std::vector<Node>& before,
                    const std::vector<std::uint32_t>& before_first, Quads quads, const std::vector<std::uint64_t>& keys) {
  const Touched touched(keys);
  // Old vertex ids -> new, for the leaves that stay; none for the touched ones.
  std::vector<std::uint32_t> to(before_first.back(), Octree::empty);
  const std::vector<Node> after = tree.leaves();
  std::size_t j = 0;
  for (std::size_t i = 0; i < before.size(); ++i) {
    const std::uint64_t k = tree.key(before[i]);
    while (j < after.size() && tree.key(after[j]) < k) ++j;
    if (j == after.size() || tree.key(after[j]) != k || touched(before[i])) continue;
    const std::uint32_t from = before_first[i], count = before_first[i + 1] - before_first[i];
    const std::uint32_t first = tree.first_vertex(after[j]);
    for (std::uint32_t v = 0; v < count; ++v) to[from + v] = first + v;
  }
  std::size_t kept = 0;
  for (auto& q : quads) {
    bool keep = true;
    for (std::uint32_t& v : q) keep = keep && (v = to[v]) != Octree::empty;
    if (keep) quads[kept++] = q;
  }
  quads.resize(kept);
  PartialContourer<Grid> visitor(tree, grid, quads, touched);
  detail::DualTraversal<PartialContourer<Grid>>(tree, visitor).run();
  return quads;
}

/// The input a contouring measures against, and its target cell: a long quad (a diagonal
/// over two cells) whose diagonals' midpoints lie more than a quarter cell apart in their
/// distance from the input is split along the nearer one, where that split does not fold.
/// The tangent planes alone chose the other on an edge that lies in a grid plane (a
/// regular tetrahedron's at N = 256: a quad between the corner and three vertices on or
/// beside the edge, split under it, 33 cells off, which the error rounds then split their
/// way out of in 88K triangles more).
/// Not for an offset's surface (DcRefineOptions::offset), which lies off the input.
struct NearerDiagonal {
  const Scene* input = nullptr;
  double cell = 0;
};

/// The mesh of a tree's quads: each split into two triangles (or one, where two of its
/// corners are one vertex), the vertices numbered in their order of first use.
/// (h: the grid's spacing, for the quads' split; `nearer`: see NearerDiagonal.)
TriangleMesh quads_mesh(const Octree& tree, const Quads& quads, double h, ContourStats* stats,
                        std::vector<std::uint32_t>* tree_vertex, std::vector<std::uint32_t>* quad_of_triangle = nullptr,
                        NearerDiagonal nearer = {}) {
  const std::vector<Vec3>& pos = tree.vertex_positions();
  const std::vector<Vec3>& nrm = tree.vertex_normals();
  std::vector<std::uint32_t> tri(6 * quads.size());
  std::vector<std::uint8_t> kind(quads.size());  // 2: quad, 1: triangle, 0: degenerate
  tbb::parallel_for(std::size_t(0), quads.size(), [&](std::size_t i) {
    const auto& q = quads[i];
    std::uint32_t* t = &tri[6 * i];
    // Two positions of one leaf: a triangle (cannot happen with distinct quadrants, kept for safety).
    const int distinct = distinct_corners(q);
    if (distinct == 4) {
      detail::split_quad(q.data(), pos, nrm, 1e-6 * h * h, t);
      kind[i] = 2;
      const double longest =
          nearer.input ? std::max((pos[q[0]] - pos[q[2]]).norm(), (pos[q[1]] - pos[q[3]]).norm()) : 0.0;
      if (longest > 2 * nearer.cell) {
        // The chosen diagonal's midpoint within a quarter cell of the input: the other
        // cannot be nearer by more (one quick query for most long quads).
        const Vec3 c = nearer.input->centre();
        const bool along02 = t[2] == q[2];
        const Vec3 chosen = along02 ? 0.5 * (pos[q[0]] + pos[q[2]]) : 0.5 * (pos[q[1]] + pos[q[3]]);
        const Vec3 other = along02 ? 0.5 * (pos[q[1]] + pos[q[3]]) : 0.5 * (pos[q[0]] + pos[q[2]]);
        if (!nearer.input->any_within(chosen - c, 0.25 * nearer.cell) &&
            nearer.input->distance_within(chosen - c, longest) - nearer.input->distance_within(other - c, longest) >
                0.25 * nearer.cell) {
          const Vec3* p[4] = {&pos[q[0]], &pos[q[1]], &pos[q[2]], &pos[q[3]]};
          const Vec3* n[4] = {&nrm[q[0]], &nrm[q[1]], &nrm[q[2]], &nrm[q[3]]};
          if (!detail::split_folds(p, n, true)[along02 ? 1 : 0]) detail::write_split(q.data(), !along02, t);
        }
      }
    } else if (distinct == 3) {
      int w = 0;
      for (int m = 0; m < 4; ++m)
        if (q[m] != q[(m + 3) % 4]) t[w++] = q[m];
      kind[i] = 1;
    }
  });
  // Keep the vertices the triangles use, in order of first use: deterministic.
  TriangleMesh mesh;
  if (tree_vertex) tree_vertex->clear();
  std::vector<std::uint32_t> remap(pos.size(), Octree::empty);
  if (quad_of_triangle) quad_of_triangle->clear();
  for (std::size_t i = 0; i < quads.size(); ++i)
    for (int k = 0; k < 3 * kind[i]; ++k) {
      if (quad_of_triangle && k % 3 == 0) quad_of_triangle->push_back(static_cast<std::uint32_t>(i));
      std::uint32_t& r = remap[tri[6 * i + k]];
      if (r == Octree::empty) {
        r = static_cast<std::uint32_t>(mesh.xyz.size() / 3);
        const Vec3& p = pos[tri[6 * i + k]];
        mesh.xyz.insert(mesh.xyz.end(), {p[0], p[1], p[2]});
        if (tree_vertex) tree_vertex->push_back(tri[6 * i + k]);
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

template <class Grid>
TriangleMesh contour_tree(const Octree& tree, const Grid& grid, ContourStats* stats,
                          std::vector<std::uint32_t>* tree_vertex, NearerDiagonal nearer = {}) {
  return quads_mesh(tree, tree_quads(tree, grid), grid.frame().min_spacing(), stats, tree_vertex, nullptr, nearer);
}

/// The regions of the two passes (RoundsSeed): nodes at `level`; -1: none.
class Regions {
 public:
  static constexpr std::uint64_t none = ~std::uint64_t(0);
  Regions(const Octree& tree, int level) : tree_(tree), level_(level) {}
  /// The region a leaf lies in (none for a leaf above the regions' level).
  std::uint64_t of(const Node& l) const {
    return l.level >= level_ ? l.code >> (3 * (l.level - level_)) : none;
  }
  /// Whether a leaf's box touches its region's boundary (or it lies in none).
  bool touches(const Node& l) const {
    if (l.level < level_) return true;
    const std::uint32_t region = 1u << (tree_.depth() - level_), s = tree_.size(l);
    const std::array<std::uint32_t, 3> o = tree_.origin(l);
    for (int a = 0; a < 3; ++a)
      if (o[a] % region == 0 || (o[a] + s) % region == 0) return true;
    return false;
  }
  /// Per quad: whether its four leaves lie in one region.
  std::vector<std::uint8_t> inside(const Quads& quads) const {
    std::vector<std::uint64_t> region(tree_.vertex_positions().size());
    tbb::parallel_for(std::size_t(0), region.size(),
                      [&](std::size_t id) { region[id] = of(tree_.leaf_of_vertex(static_cast<std::uint32_t>(id))); });
    std::vector<std::uint8_t> in(quads.size());
    tbb::parallel_for(std::size_t(0), quads.size(), [&](std::size_t i) {
      const auto& q = quads[i];
      in[i] = region[q[0]] != none && region[q[1]] == region[q[0]] && region[q[2]] == region[q[0]] &&
              region[q[3]] == region[q[0]];
    });
    return in;
  }
  /// The quads whose four leaves lie in one region.
  Quads within(const Quads& quads) const {
    const std::vector<std::uint8_t> in = inside(quads);
    Quads out;
    for (std::size_t i = 0; i < quads.size(); ++i)
      if (in[i]) out.push_back(quads[i]);
    return out;
  }
  /// Whether a point of a leaf (a vertex: in its leaf's box) lies on its region's boundary.
  bool on_boundary(const Frame& frame, const Node& l, const Vec3& p) const {
    if (l.level < level_) return true;
    const std::uint32_t region = 1u << (tree_.depth() - level_);
    std::array<std::uint32_t, 3> o = tree_.origin(l);
    for (int a = 0; a < 3; ++a) o[a] -= o[a] % region;
    const Box box = node_box(frame, o, region);
    const double eps = 1e-6 * frame.min_spacing();
    for (int a = 0; a < 3; ++a)
      if (std::abs(p[a] - box.lo[a]) <= eps || std::abs(p[a] - box.hi[a]) <= eps) return true;
    return false;
  }

 private:
  const Octree& tree_;
  int level_;
};

/// The triangles quads_mesh makes of `quads`.
std::size_t quads_triangles(const Quads& quads) {
  std::size_t n = 0;
  for (const auto& q : quads) {
    const int distinct = distinct_corners(q);
    n += distinct == 4 ? 2 : distinct == 3 ? 1 : 0;
  }
  return n;
}

/// The rounds (refined_dual_contour). With `regions` on and `seed_out`: the first pass
/// of RoundsSeed, on the regions' own quads; with `seed_in`: the second, on all of them.
template <class Grid>
TriangleMesh refine_tree(Octree& tree, const Grid& grid, const Scene& scene, const OctreeOptions& octree_options,
                         const DcRefineOptions& options, ContourStats* stats, DcRefineStats* refine,
                         int region_level = -1, const RoundsSeed* seed_in = nullptr, RoundsSeed* seed_out = nullptr) {
  DcRefineStats rs;
  std::vector<std::uint32_t> ids;
  const Regions regions(tree, region_level);
  const bool own = seed_out != nullptr;  // the first pass: each region's own triangles
  // The rounds update the quads where leaves split (a full contouring per round took a
  // third of the rounds' time on the pinion at N = 1024); the last tree is contoured in
  // full, for the canonical order.
  Quads quads = tree_quads(tree, grid);
  const double spacing = grid.frame().min_spacing();
  // The second pass runs its rounds on a band first: the quads with a leaf in `core`,
  // which starts as the leaves of what the first pass did not judge (quads across
  // regions, or with a vertex on a region's boundary) and grows by the leaves that
  // split or move and the leaves that share a quad with them. A core leaf's quads are
  // all in the band, so the manifold check is exact at its vertices, and every triangle
  // the band makes anew is tested against the band's. What lies beyond is then checked
  // once on the whole mesh (the band's triangles tested afresh against all, the first
  // pass's pairs carried over); the rounds go on on the whole mesh from there if that
  // finds anything. So a round's cost follows the band, not the tree.
  bool band = seed_in != nullptr && options.second_pass_band;
  bool verify = false;  // the round after the band's: its triangles are the fresh ones
  std::vector<std::uint64_t> core, band_hashes;  // sorted
  std::vector<std::uint8_t> in_core;  // per tree vertex: whether its leaf is in the core
  // Per tree vertex: whether its leaf's key is in `keys` (sorted).
  auto vertices_in = [&](const std::vector<std::uint64_t>& keys) {
    std::vector<std::uint8_t> in(tree.vertex_positions().size(), 0);
    for (const Node& l : tree.leaves())
      if (std::binary_search(keys.begin(), keys.end(), tree.key(l))) {
        const std::uint32_t f = tree.first_vertex(l), n = tree.vertex_count(l);
        std::fill(in.begin() + f, in.begin() + f + n, std::uint8_t(1));
      }
    return in;
  };
  // The leaves of the quads `take` accepts (by index), added to the core.
  auto add_to_core = [&](auto&& take) {
    std::vector<std::uint64_t> add;
    for (std::size_t i = 0; i < quads.size(); ++i)
      if (take(i))
        for (const std::uint32_t id : quads[i]) add.push_back(tree.key(tree.leaf_of_vertex(id)));
    std::sort(add.begin(), add.end());
    std::vector<std::uint64_t> merged;
    std::set_union(core.begin(), core.end(), add.begin(), add.end(), std::back_inserter(merged));
    merged.erase(std::unique(merged.begin(), merged.end()), merged.end());
    core = std::move(merged);
    in_core = vertices_in(core);
  };
  auto band_quads = [&] {
    Quads out;
    for (const auto& q : quads)
      if (in_core[q[0]] || in_core[q[1]] || in_core[q[2]] || in_core[q[3]]) out.push_back(q);
    return out;
  };
  if (band) {
    const std::vector<std::uint8_t> judged = regions.inside(quads);
    std::vector<std::uint8_t> fresh(quads.size());
    tbb::parallel_for(std::size_t(0), quads.size(), [&](std::size_t i) {
      bool f = !judged[i];
      for (int m = 0; m < 4 && !f; ++m)
        f = regions.on_boundary(grid.frame(), tree.leaf_of_vertex(quads[i][m]), tree.vertex_positions()[quads[i][m]]);
      fresh[i] = f;
    });
    add_to_core([&](std::size_t i) { return fresh[i] != 0; });
  }
  std::vector<std::uint32_t> quad_of;  // the second pass's first mesh: each triangle's quad
  Quads shown = band ? band_quads() : Quads();  // the band's quads, which its mesh is made of
  // The target cell, and its level: below it a tree built top-down refines only for
  // what its corners cannot see, and leaves there count as the grid's cells do.
  const int fine = std::max(0, octree_options.fine_levels);
  const double h = grid.frame().min_spacing() * double(1u << std::min(fine, 30));
  const int cell_level = std::max(0, tree.depth() - fine);
  const NearerDiagonal nearer{options.offset > 0 ? nullptr : &scene, h};
  TriangleMesh mesh = quads_mesh(tree, own ? regions.within(quads) : band ? shown : quads, spacing, stats, &ids,
                                 seed_in ? &quad_of : nullptr, nearer);
  bool updated = false;
  constexpr bool top_down = std::is_same_v<Grid, LazyHermite>;
  const Frame& frame = grid.frame();
  const double radius = options.max_error * h;
  const Vec3 centre = scene.centre();
  // Triangles found near the input, by their corner positions: a later round meets them
  // again wherever their leaves did not split.
  auto corners_hash = [&](const std::uint32_t* v) {
    std::uint64_t hash = 1469598103934665603ull;
    for (int c = 0; c < 3; ++c)
      for (int a = 0; a < 3; ++a) {
        std::uint64_t bits;
        std::memcpy(&bits, &mesh.xyz[3 * v[c] + a], 8);
        hash = (hash ^ bits) * 1099511628211ull;
        hash ^= hash >> 29;
      }
    return hash;
  };
  std::vector<std::uint64_t> near;  // sorted
  // Intersecting pairs of the last mesh, by their triangles' corner hashes: pairs of
  // triangles that are still there need no new test.
  std::vector<std::pair<std::uint64_t, std::size_t>> previous;  // (hash, index) of the last mesh's triangles, sorted
  std::vector<std::pair<std::uint64_t, std::uint64_t>> previous_pairs;
  if (seed_in) {
    near = seed_in->near;
    previous_pairs = seed_in->pairs;
  }
  const bool check_error = options.max_error > 0, check_pairs = bool(options.intersections);
  for (int round = 0; (check_error || check_pairs) && (round <= options.max_rounds || verify); ++round) {
    if (band) {
      rs.band_triangles = std::max(rs.band_triangles, mesh.triangle_count());
      ++rs.band_rounds;
    }
    if (options.tick) options.tick(std::min(round, options.max_rounds), options.max_rounds + 1);
    // The leaf of every output vertex, coarse or at the grid level.
    std::vector<Octree::Node> leaf(ids.size());
    tbb::parallel_for(std::size_t(0), ids.size(), [&](std::size_t v) { leaf[v] = tree.leaf_of_vertex(ids[v]); });
    const std::size_t nt = mesh.triangle_count();
    std::vector<std::uint8_t> far(nt, 0), checked(nt, 0);
    std::vector<std::uint64_t> hashes(nt, 0);
    tbb::parallel_for(std::size_t(0), nt, [&](std::size_t t) {
      const std::uint32_t* v = &mesh.tri[3 * t];
      if (check_pairs) hashes[t] = corners_hash(v);  // every triangle: the pairs are kept by hash
      // A top-down tree's leaves at the cell can split below it: its triangles there are
      // checked too.
      bool coarse = false;
      for (int c = 0; c < 3; ++c)
        coarse = coarse || (top_down ? leaf[v[c]].level < tree.depth() : leaf[v[c]].level + 1 < cell_level);
      if (!coarse || !check_error) return;  // leaves of one or two cells only: within a cell or so anyway
      Vec3 p[3];
      for (int c = 0; c < 3; ++c) p[c] = Vec3(mesh.xyz[3 * v[c]], mesh.xyz[3 * v[c] + 1], mesh.xyz[3 * v[c] + 2]) - centre;
      const double longest = std::max({(p[1] - p[0]).norm(), (p[2] - p[1]).norm(), (p[0] - p[2]).norm()});
      // Samples on a barycentric grid two cells apart (corners excluded: the vertices are
      // QEF points, on the surface by construction). Triangles under min_side cells are
      // not checked: every one found beyond half a cell on the CGAL models (fandisk,
      // anchor, pinion, couplingdown at N = 512) had a side of 8 cells or more.
      // A top-down tree's small triangles too, on a grid of thirds (centroid and six
      // points on its sides): leaves at the cell can split below it.
      if (!top_down && longest < options.min_side * h) return;
      const int n = std::clamp(static_cast<int>(std::ceil(longest / (2 * h))), top_down ? 3 : 1, options.max_samples_per_side);
      if (!check_pairs) hashes[t] = corners_hash(v);
      if (std::binary_search(near.begin(), near.end(), hashes[t])) return;
      checked[t] = 1;
      // The input triangle that was near the last sample is tried first: neighbouring
      // samples mostly lie over the same one.
      std::uint32_t last = Octree::empty;
      for (int i = 0; i <= n && !far[t]; ++i)
        for (int j = 0; i + j <= n; ++j) {
          if ((i == 0 && j == 0) || i == n || j == n) continue;
          const Vec3 x = p[0] + (p[1] - p[0]) * (double(i) / n) + (p[2] - p[0]) * (double(j) / n);
          if (last != Octree::empty &&
              (closest_point_on_triangle(x, scene.local_vertex(last, 0), scene.local_vertex(last, 1),
                                         scene.local_vertex(last, 2)) - x).squaredNorm() <= radius * radius)
            continue;
          if (!scene.any_within(x, radius, &last) && !(options.on_closure && options.on_closure(x))) {
            far[t] = 1;
            break;
          }
        }
    });
    {
      const std::size_t old_size = near.size();
      for (std::size_t t = 0; t < nt; ++t)
        if (checked[t] && !far[t]) near.push_back(hashes[t]);
      tbb::parallel_sort(near.begin() + static_cast<std::ptrdiff_t>(old_size), near.end());
      std::inplace_merge(near.begin(), near.begin() + static_cast<std::ptrdiff_t>(old_size), near.end());
    }
    std::vector<std::uint64_t> keys;
    std::size_t far_count = 0;
    for (std::size_t t = 0; t < nt; ++t) {
      rs.checked_triangles += checked[t];
      if (!far[t]) continue;
      ++far_count;
      for (int c = 0; c < 3; ++c) {
        const Octree::Node& l = leaf[mesh.tri[3 * t + c]];
        if (l.level < tree.depth()) keys.push_back(tree.key(l));
      }
    }
    rs.far_triangles = far_count;
    std::vector<std::uint32_t> to_move;  // tree vertex ids
    std::vector<std::uint64_t> deep;  // keys of leaves to split down to the grid level
    std::vector<std::uint32_t> to_centre;  // tree vertex ids of finest leaves
    // A top-down tree's finest leaf (below the cell) whose vertex must move and cannot
    // split: its vertex goes to the box's centre.
    auto centre_finest = [&](std::uint32_t v) {
      if (!top_down || fine == 0) return;
      const Box box = node_box(frame, tree.origin(leaf[v]), tree.size(leaf[v]));
      if (tree.vertex_positions()[ids[v]] != 0.5 * (box.lo + box.hi)) to_centre.push_back(ids[v]);
    };
    if (check_pairs) {
      // Test the triangles that are new since the last mesh; keep the pairs of old ones.
      std::vector<std::uint8_t> fresh(nt, 1);
      std::vector<std::uint8_t> judged;
      if (seed_in && round == 0) judged = regions.inside(band ? shown : quads);
      tbb::parallel_for(std::size_t(0), nt, [&](std::size_t t) {
        if (seed_in && round == 0) {
          // The second pass's first check: the regions' rounds judged the triangles of
          // quads within one region. Such a triangle lies in its region's box (its
          // vertices lie in their leaves' boxes), so it can meet another region's only
          // where a vertex of it lies on its region's boundary: those are tested again.
          const std::uint32_t* v = &mesh.tri[3 * t];
          bool kept = judged[quad_of[t]] != 0;
          for (int c = 0; c < 3 && kept; ++c) kept = !regions.on_boundary(frame, leaf[v[c]], tree.vertex_positions()[ids[v[c]]]);
          fresh[t] = !kept;
          return;
        }
        if (verify) {
          fresh[t] = std::binary_search(band_hashes.begin(), band_hashes.end(), hashes[t]);
          return;
        }
        const auto it = std::lower_bound(previous.begin(), previous.end(), std::pair<std::uint64_t, std::size_t>(hashes[t], 0));
        fresh[t] = it == previous.end() || it->first != hashes[t];
      });
      if (round == 0) {
        rs.triangles = band ? quads_triangles(quads) : nt;
        rs.fresh_triangles = static_cast<std::size_t>(std::count(fresh.begin(), fresh.end(), 1));
      }
      std::vector<std::pair<std::size_t, std::size_t>> pairs = options.intersections(mesh, fresh);
      if (own) {
        // A region's rounds see the pairs within it only.
        std::size_t kept = 0;
        for (const auto& [f, g] : pairs)
          if (regions.of(leaf[mesh.tri[3 * f]]) == regions.of(leaf[mesh.tri[3 * g]])) pairs[kept++] = {f, g};
        pairs.resize(kept);
      }
      std::vector<std::pair<std::uint64_t, std::size_t>> by_hash(nt);
      tbb::parallel_for(std::size_t(0), nt, [&](std::size_t t) { by_hash[t] = {hashes[t], t}; });
      tbb::parallel_sort(by_hash.begin(), by_hash.end());
      if (!previous_pairs.empty()) {
        auto find = [&](std::uint64_t hash) {
          auto it = std::lower_bound(by_hash.begin(), by_hash.end(), std::pair<std::uint64_t, std::size_t>(hash, 0));
          return it != by_hash.end() && it->first == hash ? it->second : nt;
        };
        for (const auto& [a, b] : previous_pairs) {
          const std::size_t f = find(a), g = find(b);
          if (f < nt && g < nt && !fresh[f] && !fresh[g]) pairs.push_back({std::min(f, g), std::max(f, g)});
        }
        std::sort(pairs.begin(), pairs.end());
      }
      previous = std::move(by_hash);
      previous_pairs.clear();
      for (const auto& [f, g] : pairs) previous_pairs.push_back({hashes[f], hashes[g]});
      rs.intersecting_pairs = pairs.size();
      if (round == 0) rs.first_pairs = pairs.size();
      auto movable = [&](std::uint32_t id, const Octree::Node& l) {
        return tree.vertex_positions()[id] != repair_place(tree, frame, scene, id, l, options.offset);
      };
      for (const auto& [f, g] : pairs) {
        // 1. A vertex of a leaf of one or two cells that its QEF put on the leaf's box
        //    (the minimiser lay outside): such vertices make most folds at sharp
        //    features; it moves inside the box (repair_place).
        bool moved = false;
        for (std::size_t t : {f, g})
          for (int c = 0; c < 3; ++c) {
            const std::uint32_t v = mesh.tri[3 * t + c], id = ids[v];
            const Octree::Node& l = leaf[v];
            if (l.level + 1 < cell_level || !movable(id, l)) continue;
            const Box box = node_box(frame, tree.origin(l), tree.size(l));
            const Vec3& p = tree.vertex_positions()[id];
            if ((p.array() <= box.lo.array()).any() || (p.array() >= box.hi.array()).any()) {
              to_move.push_back(id);
              moved = true;
            }
          }
        if (moved) continue;
        // 2. Otherwise the coarse leaves split (a big triangle between coarse vertices
        //    cuts through the finer ones beside it on a curved surface).
        bool coarse = false;
        for (std::size_t t : {f, g})
          for (int c = 0; c < 3; ++c) {
            const Octree::Node& l = leaf[mesh.tri[3 * t + c]];
            if (l.level < cell_level) {
              keys.push_back(tree.key(l));
              if (round >= options.split_to_grid_from_round) deep.push_back(tree.key(l));
              coarse = true;
            }
          }
        if (coarse) continue;
        // 3. Grid cells only: all six vertices move (repair_place).
        bool any_moved = false;
        for (std::size_t t : {f, g})
          for (int c = 0; c < 3; ++c) {
            const std::uint32_t v = mesh.tri[3 * t + c], id = ids[v];
            if (movable(id, leaf[v])) to_move.push_back(id), any_moved = true;
          }
        // 4. None can move: on a top-down tree, leaves below the cell (above the grid's
        //    finest level) split; vertices of leaves at the finest level, where nothing
        //    can split, go to their box's centre (a finest cell of a top-down tree is a
        //    sixteenth of the cell by default: the centre is within 0.06 cells of it).
        //    Where all the vertices around are at their cells' centres, the quads are
        //    faces of the dual grid, which do not cross.
        if (!any_moved)
          for (std::size_t t : {f, g})
            for (int c = 0; c < 3; ++c) {
              const std::uint32_t v = mesh.tri[3 * t + c];
              const Octree::Node& l = leaf[v];
              if (l.level < tree.depth())
                keys.push_back(tree.key(l));
              else
                centre_finest(v);
            }
      }
    }
    // Where the mesh welded by position is not a 2-manifold (two leaves' vertices on one
    // place, or a leaf whose vertex joins two sheets its corners did not tell apart), the
    // leaves there split.
    {
      std::vector<std::uint32_t> bad = nonmanifold_vertices(mesh);
      if (own) {
        // A region's own triangles end at its boundary: what is there the second pass sees.
        std::size_t kept = 0;
        for (const std::uint32_t v : bad)
          if (!regions.touches(leaf[v])) bad[kept++] = v;
        bad.resize(kept);
      }
      if (band) {
        // Beyond the core a vertex's fan may leave the band: the check on the whole mesh sees it.
        std::size_t kept = 0;
        for (const std::uint32_t v : bad)
          if (in_core[ids[v]]) bad[kept++] = v;
        bad.resize(kept);
      }
      rs.nonmanifold_vertices = bad.size();
      for (const std::uint32_t v : bad)
        if (top_down && leaf[v].level >= cell_level &&
            tree.vertex_positions()[ids[v]] != repair_place(tree, frame, scene, ids[v], leaf[v], options.offset)) {
          // Below the cell (a top-down tree's) the vertex moves first: the children of
          // such a leaf would mostly clamp their vertices to the same place again.
          to_move.push_back(ids[v]);
        } else if (leaf[v].level < tree.depth()) {
          keys.push_back(tree.key(leaf[v]));
        } else {
          centre_finest(v);  // two finest leaves' centres never coincide
        }
    }
    // The band done: the next round checks the whole mesh.
    auto leave_band = [&] {
      band = false;
      verify = true;
      band_hashes = hashes;
      std::sort(band_hashes.begin(), band_hashes.end());
      // The first pass's pairs left, with the band's (retested: its triangles are fresh).
      if (seed_in) previous_pairs.insert(previous_pairs.end(), seed_in->pairs.begin(), seed_in->pairs.end());
      mesh = quads_mesh(tree, quads, spacing, stats, &ids, nullptr, nearer);
    };
    verify = false;
    // The last round only checks (max_rounds rounds change the tree).
    if ((keys.empty() && to_move.empty() && to_centre.empty()) || round >= options.max_rounds) {
      if (band) {
        leave_band();
        continue;
      }
      break;
    }
    std::vector<std::uint64_t> changed;  // the band's: leaves moved or split
    if (band) {
      for (const std::uint32_t id : to_move) changed.push_back(tree.key(tree.leaf_of_vertex(id)));
      for (const std::uint32_t id : to_centre) changed.push_back(tree.key(tree.leaf_of_vertex(id)));
    }
    // Moves first: vertex ids change when leaves split (the places of kept leaves stay).
    std::sort(to_move.begin(), to_move.end());
    to_move.erase(std::unique(to_move.begin(), to_move.end()), to_move.end());
    for (const std::uint32_t id : to_move) tree.move_vertex(id, repair_place(tree, frame, scene, id, tree.leaf_of_vertex(id), options.offset));
    rs.moved_vertices += to_move.size();
    std::sort(to_centre.begin(), to_centre.end());
    to_centre.erase(std::unique(to_centre.begin(), to_centre.end()), to_centre.end());
    for (const std::uint32_t id : to_centre) {
      const Octree::Node l = tree.leaf_of_vertex(id);
      const Box box = node_box(frame, tree.origin(l), tree.size(l));
      tree.move_vertex(id, 0.5 * (box.lo + box.hi));
    }
    rs.moved_vertices += to_centre.size();
    std::size_t split = 0;
    if (!keys.empty()) {
      std::sort(keys.begin(), keys.end());
      keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
      std::sort(deep.begin(), deep.end());
      std::vector<std::uint8_t> levels(keys.size(), 1);
      for (std::size_t i = 0; i < keys.size(); ++i)
        if (std::binary_search(deep.begin(), deep.end(), keys[i]))
          // A top-down tree's children are decided afresh (most are leaves at once), and a
          // big leaf forced down to the cell makes a node per cell of its surface (fandisk
          // at N = 8192: 436 s of repair): at most three levels there.
          levels[i] = static_cast<std::uint8_t>(
              std::clamp(cell_level - static_cast<int>(keys[i] >> 58), 1, top_down ? 3 : 64));
      const std::vector<Node> before = tree.leaves();
      std::vector<std::uint32_t> before_first(before.size() + 1);
      for (std::size_t i = 0; i < before.size(); ++i) before_first[i] = tree.first_vertex(before[i]);
      before_first.back() = static_cast<std::uint32_t>(tree.vertex_positions().size());
      split = tree.split_leaves(grid, octree_options, keys, levels);
      if (split) {
        quads = updated_quads(tree, grid, before, before_first, std::move(quads), keys);
        // (The first pass checks its full updates as the rounds do: its own quads are a
        // filter of them.)
        updated = true;
        if (options.check_updates) {
          Quads full = tree_quads(tree, grid), mine = quads;
          std::sort(full.begin(), full.end());
          std::sort(mine.begin(), mine.end());
          if (mine != full)
            throw std::logic_error("refined_dual_contour: round " + std::to_string(round) + " updated " +
                                   std::to_string(mine.size()) + " quads where the tree has " +
                                   std::to_string(full.size()) + " (or other ones)");
        }
      }
    }
    if (split == 0 && to_move.empty() && to_centre.empty()) {
      if (band) {
        leave_band();
        continue;
      }
      break;
    }
    rs.split_leaves += split;
    ++rs.rounds;
    if (band) {
      if (split) {
        const Touched touched(keys);
        for (const Node& l : tree.leaves())
          if (touched(l)) changed.push_back(tree.key(l));
      }
      // The leaves moved or split, and those sharing a quad with them.
      std::sort(changed.begin(), changed.end());
      changed.erase(std::unique(changed.begin(), changed.end()), changed.end());
      const std::vector<std::uint8_t> in = vertices_in(changed);
      add_to_core([&](std::size_t i) {
        const auto& q = quads[i];
        return in[q[0]] || in[q[1]] || in[q[2]] || in[q[3]];
      });
      shown = band_quads();
    }
    mesh = quads_mesh(tree, own ? regions.within(quads) : band ? shown : quads, spacing, stats, &ids, nullptr, nearer);
  }
  if (own) {
    seed_out->near = std::move(near);
    seed_out->pairs = std::move(previous_pairs);
    seed_out->stats = rs;
    return {};
  }
  if (updated) mesh = contour_tree(tree, grid, stats, &ids, nearer);
  if (refine) *refine = rs;
  return mesh;
}

}  // namespace

TriangleMesh dual_contour(const Octree& tree, const HermiteGrid& grid, ContourStats* stats,
                          std::vector<std::uint32_t>* tree_vertex) {
  return contour_tree(tree, grid, stats, tree_vertex);
}

TriangleMesh dual_contour(const Octree& tree, const LazyHermite& grid, ContourStats* stats,
                          std::vector<std::uint32_t>* tree_vertex) {
  return contour_tree(tree, grid, stats, tree_vertex);
}

TriangleMesh refined_dual_contour(Octree& tree, const HermiteGrid& grid, const Scene& scene,
                                  const OctreeOptions& octree_options, const DcRefineOptions& options,
                                  ContourStats* stats, DcRefineStats* refine) {
  return refine_tree(tree, grid, scene, octree_options, options, stats, refine);
}

TriangleMesh refined_dual_contour(Octree& tree, const LazyHermite& grid, const Scene& scene,
                                  const OctreeOptions& octree_options, const DcRefineOptions& options,
                                  ContourStats* stats, DcRefineStats* refine) {
  return refine_tree(tree, grid, scene, octree_options, options, stats, refine);
}

void RoundsSeed::add(const RoundsSeed& other) {
  const std::size_t n = near.size();
  near.insert(near.end(), other.near.begin(), other.near.end());
  std::inplace_merge(near.begin(), near.begin() + static_cast<std::ptrdiff_t>(n), near.end());
  pairs.insert(pairs.end(), other.pairs.begin(), other.pairs.end());
  // One pass over all regions: its rounds are the most any region took.
  stats.rounds = std::max(stats.rounds, other.stats.rounds);
  stats.split_leaves += other.stats.split_leaves;
  stats.checked_triangles += other.stats.checked_triangles;
  stats.far_triangles += other.stats.far_triangles;
  stats.intersecting_pairs += other.stats.intersecting_pairs;
  stats.first_pairs += other.stats.first_pairs;
  stats.moved_vertices += other.stats.moved_vertices;
  stats.nonmanifold_vertices += other.stats.nonmanifold_vertices;
  stats.triangles += other.stats.triangles;
  stats.fresh_triangles += other.stats.fresh_triangles;
}

void region_rounds(Octree& tree, const LazyHermite& grid, const Scene& scene, const OctreeOptions& octree_options,
                   const DcRefineOptions& options, int region_level, RoundsSeed& seed) {
  seed = {};
  refine_tree(tree, grid, scene, octree_options, options, nullptr, nullptr, region_level, nullptr, &seed);
}

TriangleMesh refined_dual_contour(Octree& tree, const LazyHermite& grid, const Scene& scene,
                                  const OctreeOptions& octree_options, const DcRefineOptions& options,
                                  ContourStats* stats, DcRefineStats* refine, const RoundsSeed& seed, int region_level) {
  return refine_tree(tree, grid, scene, octree_options, options, stats, refine, region_level, &seed, nullptr);
}

}  // namespace octomesh
