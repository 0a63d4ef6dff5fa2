// Dual Marching Cubes (Schaefer & Warren 2004): Marching Cubes on the cells of the
// octree's dual grid, whose corners are the leaves' QEF points.
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>
#include <type_traits>
#include <unordered_map>
#include <unordered_set>

#include "collapse.h"
#include "dual_traversal.h"
#include "octomesh/contour.h"
#include "octomesh/solid.h"
#include "octomesh/surface_samples.h"

namespace octomesh {
namespace {

using detail::Index3;
using detail::Node;

/// Dual vertex ids during the traversal: a non-empty leaf is its vertex index in the
/// octree; an empty node is its key with this bit set.
constexpr std::uint64_t empty_tag = 1ull << 63;
constexpr std::uint32_t none = 0xFFFFFFFFu;

enum State : std::uint8_t { outside = 0, inside = 1, on_surface = 2 };

struct AllCells;
/// For the traversal's static helpers (nodes beyond the root), whatever it visits.
using Traversal = detail::DualTraversal<AllCells>;

/// Collects the dual cells with corners both inside and outside (or, for the conflict
/// check, every cell with a non-empty leaf among its corners).
template <class Grid>
struct CellCollector {
  static constexpr bool edges = false;
  static constexpr bool vertices = true;

  const Octree& tree;
  const Grid& grid;
  const std::vector<std::uint8_t>& leaf_state;  // by octree vertex index
  bool with_leaf;  // keep cells with a non-empty leaf instead of mixed cells
  std::vector<std::array<std::uint64_t, 8>> cells;

  void dual_cell(const std::array<Node, 8>& star, const Index3&) {
    std::array<std::uint64_t, 8> ids;
    int in = 0, leaves = 0;
    for (int c = 0; c < 8; ++c) {
      const Node& n = star[c];
      if (n.index != Octree::empty) {
        ids[c] = tree.first_vertex(n);
        in += leaf_state[ids[c]] != outside;
        ++leaves;
      } else {
        ids[c] = empty_tag | tree.key(n);
        if (!Traversal::is_outside(n)) {  // nodes beyond the root are outside
          const Index3 o = tree.origin(n);
          in += grid.inside_or_outer(o[0], o[1], o[2]);
        }
      }
    }
    if (with_leaf ? leaves > 0 : (in != 0 && in != 8)) cells.push_back(ids);
  }
};

struct AllCells {
  static constexpr bool edges = false;
  static constexpr bool vertices = true;
  std::vector<DualCell> cells;
  void dual_cell(const std::array<Node, 8>& star, const Index3& p) { cells.push_back({star, p}); }
};

/// Segment rays through the scene, with their working memory.
class Segments {
 public:
  Segments(const Scene& scene, double merge) : scene_(scene), merge_(merge) {}

  /// The crossings of the segment from a to b (absolute coordinates), extended by
  /// `reach` (a length) beyond both ends; t is 0 at a and 1 at b.
  const std::vector<detail::RayCrossing>& crossings(const Vec3& a, const Vec3& b, double reach) {
    const Vec3 d = b - a;
    const double len = d.norm();
    const double eta = len > 0 ? reach / len : 0;
    const Vec3 from = a - eta * d - scene_.centre(), to = b + eta * d - scene_.centre();
    raw_.clear();
    out_.clear();
    scene_.segment_hits(from, to, 0, 1, raw_);
    const double scale = 1 + 2 * eta;
    detail::merge_hits(scene_, from, to - from, raw_, len > 0 ? merge_ / (len * scale) : 0, scratch_, out_);
    for (auto& c : out_) c.t = -eta + c.t * scale;
    return out_;
  }

 private:
  const Scene& scene_;
  double merge_;
  std::vector<RawHit> raw_;
  std::vector<detail::RayHit> scratch_;
  std::vector<detail::RayCrossing> out_;
};

}  // namespace

namespace detail {

namespace {

/// Whether two cube edges lie on a common face of the cube.
bool share_face(int e1, int e2) {
  auto faces = [](int e) {
    const int a = e / 4, u = (a + 1) % 3, v = (a + 2) % 3;
    return std::array<int, 2>{2 * u + (e & 1), 2 * v + ((e >> 1) & 1)};
  };
  const auto f1 = faces(e1), f2 = faces(e2);
  return f1[0] == f2[0] || f1[0] == f2[1] || f1[1] == f2[0] || f1[1] == f2[1];
}

}  // namespace

std::uint32_t* triangulate_pinched(std::uint32_t* loop, std::uint8_t* edges, std::size_t n, std::uint32_t* out,
                                   std::size_t* forced) {
  // Drop repeats of the previous vertex (around the loop), then split off the sub-loop
  // between the two visits of any vertex seen twice: a pinched polygon is two polygons.
  std::size_t m = 0;
  for (std::size_t i = 0; i < n; ++i)
    if (m == 0 || loop[m - 1] != loop[i]) loop[m] = loop[i], edges[m++] = edges[i];
  while (m > 1 && loop[m - 1] == loop[0]) --m;
  for (std::size_t i = 0; i < m; ++i)
    for (std::size_t j = i + 1; j < m; ++j)
      if (loop[i] == loop[j]) {
        out = triangulate_pinched(loop + i, edges + i, j - i, out, forced);
        // The rest: loop[0..i] then loop[j+1..m).
        std::copy(loop + j + 1, loop + m, loop + i + 1);
        std::copy(edges + j + 1, edges + m, edges + i + 1);
        return triangulate_pinched(loop, edges, m - (j - i), out, forced);
      }
  if (m < 3) return out;
  // A fan whose diagonals never join two crossings on one face of the cell: a polygon
  // through both segments of an ambiguous face would otherwise share a diagonal with the
  // polygon of the cell across that face.
  std::size_t apex = 0;
  bool found = false;
  for (std::size_t a = 0; a < m && !found; ++a) {
    bool ok = true;
    for (std::size_t k = 2; k + 1 < m && ok; ++k) ok = !share_face(edges[a], edges[(a + k) % m]);
    if (ok) apex = a, found = true;
  }
  if (!found && forced) ++*forced;
  for (std::size_t k = 2; k < m; ++k)
    *out++ = loop[apex], *out++ = loop[(apex + k - 1) % m], *out++ = loop[(apex + k) % m];
  return out;
}

}  // namespace detail

std::vector<DualCell> dual_cells(const Octree& tree) {
  AllCells all;
  detail::DualTraversal<AllCells>(tree, all).run_with_boundary();
  return std::move(all.cells);
}

namespace {

/// The dual vertices of an octree: positions and inside/outside states, and the dual
/// cells as corner indices into them. Grid: HermiteGrid (every line cast) or LazyHermite
/// (a top-down tree's lines, cast as asked).
template <class Grid>
class DualField {
 public:
  DualField(const Octree& tree, const Grid& grid, const Scene& scene, const DmcOptions& options)
      : tree_(tree),
        grid_(grid),
        scene_(scene),
        frame_(grid.frame()),
        near_(options.near * frame_.min_spacing()),
        snap_(options.snap * frame_.min_spacing()),
        segments_(std::cref(scene), 0.25 * frame_.perturbation()) {
    classify_leaves(scene);
  }

  /// Collects the cells (mixed ones, or all with a non-empty leaf) and numbers the empty
  /// nodes among their corners after the octree's vertices.
  void collect(bool with_leaf) {
    CellCollector<Grid> collector{tree_, grid_, state, with_leaf, {}};
    detail::DualTraversal<CellCollector<Grid>>(tree_, collector).run_with_boundary();
    resolve(collector.cells);
  }

  Segments& segments() { return segments_.local(); }
  const Scene& scene() const { return scene_; }
  double near() const { return near_; }
  /// Distance to the input when within the near distance, +infinity otherwise.
  double distance(const Vec3& p) const { return distance_within(p, near_); }
  /// Distance to the input when within r, +infinity otherwise.
  double distance_within(const Vec3& p, double r) const { return scene_.distance_within(p - scene_.centre(), r); }

  /// The normal of the input triangle nearest to p within r (zero when none is).
  Vec3 input_normal(const Vec3& p, double r) const {
    const std::uint32_t t = scene_.nearest_index(p - scene_.centre(), r);
    return t == Scene::none ? Vec3::Zero() : scene_.normal(t);
  }

  std::vector<Node> leaves;  // by octree vertex index (one vertex per leaf)
  std::vector<Vec3> pos;
  std::vector<std::uint8_t> state;
  std::vector<std::array<std::uint32_t, 8>> corners;
  std::vector<std::uint8_t> near_surface;  // leaves whose vertex lies on the surface (either state fits)

  /// Whether a point is in the solid: the winding number along a segment ray from the
  /// nearest grid vertex, whose state the sampling knows; points on the input count in.
  bool inside_point(const Vec3& p) {
    if (scene_.distance_within(p - scene_.centre(), snap_) <= snap_) return true;
    Index3 g;
    for (int a = 0; a < 3; ++a) {
      const auto& planes = frame_.planes(a);
      auto it = std::lower_bound(planes.begin(), planes.end(), p[a]);
      std::size_t i = std::min<std::size_t>(it - planes.begin(), planes.size() - 1);
      if (i > 0 && p[a] - planes[i - 1] < planes[i] - p[a]) --i;
      g[a] = static_cast<std::uint32_t>(i);
    }
    return winding_from(p, g) >= 1;
  }

  /// A vertex on the surface whose every dual neighbour has the other state would make a
  /// flat bubble around itself: it takes its neighbours' state. Returns how many did;
  /// collect again after.
  std::size_t flip_isolated() {
    const std::size_t nv = leaves.size();
    std::vector<std::uint32_t> same(nv, 0), other(nv, 0);
    for (const auto& c : corners)
      for (int e = 0; e < 12; ++e) {
        const std::uint32_t a = c[detail::edge_corner(e, 0)], b = c[detail::edge_corner(e, 1)];
        if (a == b) continue;
        const bool eq = (state[a] != outside) == (state[b] != outside);
        if (a < nv) ++(eq ? same : other)[a];
        if (b < nv) ++(eq ? same : other)[b];
      }
    std::size_t flipped = 0;
    for (std::size_t v = 0; v < nv; ++v)
      if (near_surface[v] && same[v] == 0 && other[v] > 0) {
        state[v] = state[v] == outside ? on_surface : outside;
        ++flipped;
      }
    return flipped;
  }

 private:
  // Dual vertices of the non-empty leaves: their QEF points, classified by a segment ray
  // to the nearest grid vertex of the leaf, whose state the sampling knows.
  void classify_leaves(const Scene& scene) {
    leaves = tree_.leaves();
    pos = tree_.vertex_positions();
    state.assign(pos.size(), outside);
    near_surface.assign(pos.size(), 0);
    if (leaves.size() != pos.size()) throw std::logic_error("dual marching cubes needs one vertex per octree leaf");
    tbb::parallel_for(std::size_t(0), leaves.size(), [&](std::size_t v) {
      const Node& n = leaves[v];
      const Vec3& p = pos[v];
      const Index3 o = tree_.origin(n);
      const std::uint32_t s = tree_.size(n);
      const double d = scene.distance_within(p - scene.centre(), near_);
      if (d <= near_ && (s == 1 || !opposite_sheets(o, s))) {
        // On the surface. A grid cell is with the solid (closed, so walls and shells one
        // cell thin survive); a coarse leaf with one sheet through it is on the side most
        // of it is on, by its grid vertices (corners, edge, face and cell midpoints; ties
        // inside), so a sliver of surface in its corner does not make its air solid.
        state[v] = s == 1 || on_crease(v, o, s) || majority_inside(o, s) ? on_surface : outside;
        near_surface[v] = 1;
        return;
      }
      if (d <= snap_) {  // on a crease between opposite sheets (a fin's edge): with the solid
        state[v] = on_surface;
        near_surface[v] = 1;
        return;
      }
      if (const WindingNumber* w = grid_.winding()) {  // open input: the rule itself
        state[v] = (*w)(p - frame_.centre()) >= 0.5 ? inside : outside;
        return;
      }
      Index3 best{};
      double best_d2 = std::numeric_limits<double>::infinity();
      for (int c = 0; c < 8; ++c) {
        const Index3 q{o[0] + s * (c & 1), o[1] + s * ((c >> 1) & 1), o[2] + s * (c >> 2)};
        if (q[0] >= frame_.plane_count(0) || q[1] >= frame_.plane_count(1) || q[2] >= frame_.plane_count(2)) continue;
        const double d2 = (frame_.vertex(q[0], q[1], q[2]) - p).squaredNorm();
        if (d2 < best_d2) best_d2 = d2, best = q;
      }
      state[v] = winding_from(p, best) >= 1 ? inside : outside;
    });
  }

  /// The winding number at p from that of grid vertex g and the crossings between them.
  int winding_from(const Vec3& p, const Index3& g) {
    const Vec3 shift = Vec3::Constant(frame_.perturbation());  // grid vertices are perturbed by +delta
    int winding = grid_.inside(g[0], g[1], g[2]) ? 1 : 0;
    for (const auto& c : segments_.local().crossings(p, frame_.vertex(g[0], g[1], g[2]) + shift, 0))
      winding -= c.sign;  // entering on the way to the grid vertex: the vertex is one deeper
    return winding;
  }

  /// Calls f(normal) for the surface in the leaf's closed box: the crossings on its grid
  /// edges (every line is cast), or the pieces of the input triangles in it (a top-down
  /// tree: its coarse leaves' boxes hold lines nobody cast, and the pieces are exact).
  template <class F>
  void for_each_normal(const Index3& o, std::uint32_t s, F&& f) const {
    if constexpr (std::is_same_v<Grid, LazyHermite>) {
      thread_local std::vector<SurfacePiece> pieces;
      thread_local std::vector<std::uint32_t> scratch;
      grid_.pieces(o, s, pieces, scratch);
      for (const SurfacePiece& piece : pieces) f(piece.normal);
    } else {
      grid_.for_each_crossing(o, {o[0] + s, o[1] + s, o[2] + s}, [&](const Vec3&, const Vec3& n) { f(n); });
    }
  }

  /// Whether the surface in the leaf's closed box faces opposite ways (a wall or a slot
  /// thinner than the leaf, or a fin), so its QEF point lies between two sheets.
  bool opposite_sheets(const Index3& o, std::uint32_t s) const {
    bool first = true, opposite = false;
    Vec3 ref = Vec3::Zero();
    for_each_normal(o, s, [&](const Vec3& n) {
      if (first) ref = n, first = false;
      opposite = opposite || n.dot(ref) < -0.5;
    });
    return opposite;
  }

  /// Whether the leaf holds a sharp feature: some normal in it is more than 20 degrees
  /// from their mean (a smooth leaf's stay within the octree's angle).
  bool on_crease(std::uint32_t v, const Index3& o, std::uint32_t s) const {
    const Vec3& mean = tree_.vertex_normals()[v];
    bool crease = false;
    for_each_normal(o, s, [&](const Vec3& n) { crease = crease || n.dot(mean) < std::cos(20 * M_PI / 180); });
    return crease;
  }

  bool majority_inside(const Index3& o, std::uint32_t s) const {
    const std::uint32_t step = s >= 2 ? s / 2 : s;
    int in = 0, all = 0;
    for (std::uint32_t k = 0; k <= s; k += step)
      for (std::uint32_t j = 0; j <= s; j += step)
        for (std::uint32_t i = 0; i <= s; i += step) {
          in += grid_.inside_or_outer(o[0] + i, o[1] + j, o[2] + k);
          ++all;
        }
    return 2 * in >= all;
  }

  void resolve(std::vector<std::array<std::uint64_t, 8>>& cells) {
    // Empty nodes: their centres, numbered after the octree's vertices.
    const std::size_t nv = leaves.size();
    pos.resize(nv);
    state.resize(nv);
    std::vector<std::uint64_t> empties;
    for (const auto& c : cells)
      for (std::uint64_t id : c)
        if (id & empty_tag) empties.push_back(id);
    tbb::parallel_sort(empties.begin(), empties.end());
    empties.erase(std::unique(empties.begin(), empties.end()), empties.end());
    pos.resize(nv + empties.size());
    state.resize(pos.size());
    tbb::parallel_for(std::size_t(0), empties.size(), [&](std::size_t e) {
      const std::uint64_t key = empties[e] & ~empty_tag;
      Node n;
      n.level = static_cast<std::uint8_t>(key >> 58);
      n.code = key & ((1ull << 58) - 1);
      if (Traversal::is_outside(n)) {  // beyond the root: its centre, outside
        const auto d = Traversal::outside_offset(n);
        const double s = tree_.size(tree_.root());
        for (int a = 0; a < 3; ++a) {
          const double i = (d[a] + 0.5) * s, last = frame_.cells(a);
          const double h0 = frame_.plane(a, 1) - frame_.plane(a, 0);
          const double h1 = frame_.plane(a, frame_.cells(a)) - frame_.plane(a, frame_.cells(a) - 1);
          pos[nv + e][a] = i < 0 ? frame_.plane(a, 0) + i * h0 : frame_.plane(a, frame_.cells(a)) + (i - last) * h1;
        }
        state[nv + e] = outside;
        return;
      }
      const Index3 o = tree_.origin(n);
      const Box b = node_box(frame_, o, tree_.size(n));
      pos[nv + e] = 0.5 * (b.lo + b.hi);
      state[nv + e] = grid_.inside_or_outer(o[0], o[1], o[2]) ? inside : outside;
    });
    // Corner ids as dual vertex indices.
    corners.assign(cells.size(), {});
    tbb::parallel_for(std::size_t(0), cells.size(), [&](std::size_t c) {
      for (int k = 0; k < 8; ++k) {
        const std::uint64_t id = cells[c][k];
        corners[c][k] = (id & empty_tag) ? static_cast<std::uint32_t>(nv + (std::lower_bound(empties.begin(),
                                                                                            empties.end(), id) -
                                                                           empties.begin()))
                                         : static_cast<std::uint32_t>(id);
      }
    });
    std::vector<std::array<std::uint64_t, 8>>().swap(cells);
  }

  const Octree& tree_;
  const Grid& grid_;
  const Scene& scene_;
  const Frame& frame_;
  double near_, snap_;
  tbb::enumerable_thread_specific<Segments> segments_;
};

std::uint64_t edge_key(std::uint32_t a, std::uint32_t b) {
  return a < b ? (std::uint64_t(a) << 32 | b) : (std::uint64_t(b) << 32 | a);
}

/// dmc_conflicts on a tree's dual field (its leaves' states are left as they are).
template <class Grid>
std::vector<std::uint64_t> conflicts_in(DualField<Grid>& field, const Octree& tree, std::size_t* conflicting_edges) {
  field.collect(true);
  // Every edge of those cells between two distinct dual vertices, one a leaf's, and every
  // face and body diagonal whose ends agree (the surface must not bulge into a cell whose
  // corners all say the same, between its edges).
  std::vector<std::uint64_t> edges;
  const std::size_t nv = field.leaves.size();
  for (const auto& c : field.corners)
    for (int i = 0; i < 8; ++i)
      for (int j = i + 1; j < 8; ++j) {
        const std::uint32_t a = c[i], b = c[j];
        if (a == b || (a >= nv && b >= nv)) continue;
        const bool edge = std::has_single_bit(static_cast<unsigned>(i ^ j));
        if (edge || (field.state[a] != outside) == (field.state[b] != outside)) edges.push_back(edge_key(a, b));
      }
  tbb::parallel_sort(edges.begin(), edges.end());
  edges.erase(std::unique(edges.begin(), edges.end()), edges.end());
  // An edge is consistent when its segment is where the MC surface will say: in its first
  // end's state up to the first crossing into the second end's state, in that state after.
  // Any other stretch of the segment (the segment leaves the solid between two inside
  // ends: a bridge through air; or pierces a wall between two outside ends) is a conflict
  // when it reaches deeper than the near distance from the input.
  std::vector<std::uint8_t> bad(edges.size(), 0);
  const double near = field.near();
  tbb::parallel_for(std::size_t(0), edges.size(), [&](std::size_t i) {
    const auto a = static_cast<std::uint32_t>(edges[i] >> 32), b = static_cast<std::uint32_t>(edges[i]);
    const Vec3 &pa = field.pos[a], &pb = field.pos[b];
    if (pa == pb) return;
    const bool in_a = field.state[a] != outside, in_b = field.state[b] != outside;
    const auto& xs = field.segments().crossings(pa, pb, 0);
    bool st = in_a, switched = in_a == in_b;
    double from = 0;
    for (std::size_t k = 0; k <= xs.size() && !bad[i]; ++k) {
      const double to = k < xs.size() ? std::clamp(xs[k].t, 0.0, 1.0) : 1.0;
      const bool expected = switched ? in_b : in_a;
      if (st != expected && to > from) {
        const Vec3 mid = pa + 0.5 * (from + to) * (pb - pa);
        if (!(field.distance(mid) <= near)) bad[i] = 1;
      }
      if (k == xs.size()) break;
      const bool next = xs[k].sign > 0;
      if (next != st && next == in_b) switched = true;
      st = next;
      from = to;
    }
  });
  std::vector<std::uint64_t> split;
  std::size_t nbad = 0;
  for (std::size_t i = 0; i < edges.size(); ++i) {
    if (!bad[i]) continue;
    ++nbad;
    const auto a = static_cast<std::uint32_t>(edges[i] >> 32), b = static_cast<std::uint32_t>(edges[i]);
    // Split the coarser leaf of the two (both when they are alike); grid cells cannot split.
    const int la = a < nv ? field.leaves[a].level : 255, lb = b < nv ? field.leaves[b].level : 255;
    const int lo = std::min(la, lb);
    if (lo >= tree.depth()) continue;
    if (la == lo) split.push_back(tree.key(field.leaves[a]));
    if (lb == lo) split.push_back(tree.key(field.leaves[b]));
  }
  std::sort(split.begin(), split.end());
  split.erase(std::unique(split.begin(), split.end()), split.end());
  if (conflicting_edges) *conflicting_edges = nbad;
  return split;
}

template <class Grid>
TriangleMesh contour_dmc(DualField<Grid>& field, const Octree& tree, const Grid& grid, const DmcOptions& options,
                         DmcStats* stats, std::vector<std::uint64_t>* far, std::vector<std::uint64_t>* uncovered);

}  // namespace

std::vector<std::uint64_t> dmc_conflicts(const Octree& tree, const HermiteGrid& grid, const Scene& scene,
                                         const DmcOptions& options, std::size_t* conflicting_edges) {
  DualField<HermiteGrid> field(tree, grid, scene, options);
  return conflicts_in(field, tree, conflicting_edges);
}

namespace {

template <class Grid>
Octree build_dmc_tree(const Grid& grid, const Scene& scene, OctreeOptions options, const DmcOptions& dmc,
                      DmcStats* stats) {
  options.leaf_vertices = OctreeOptions::LeafVertices::per_leaf;
  if (dmc.max_leaf_cells > 0) {
    int levels = 0;
    while ((2 << levels) <= dmc.max_leaf_cells) ++levels;  // floor(log2)
    options.min_depth = std::max(options.min_depth, octree_depth(grid.frame()) - levels);
  }
  std::vector<std::uint64_t> split = options.split;
  int round = 0;
  // The builds of every round report as the round they are in (and stop there when cancelled).
  if (dmc.tick) options.tick = [&](std::size_t, std::size_t) { dmc.tick(round, dmc.max_rounds + 1); };
  std::size_t best = std::numeric_limits<std::size_t>::max();
  int idle = 0;  // rounds since the straying cells last fell below the best
  bool uncovered_left = false;
  for (;; ++round) {
    if (dmc.tick) dmc.tick(round, dmc.max_rounds + 1);
    options.split = split;
    Octree tree = build_octree(grid, options);
    std::size_t bad = 0;
    // One dual field for both checks: the leaves' states cost a distance query and
    // segment rays each.
    DualField<Grid> field(tree, grid, scene, dmc);
    std::vector<std::uint64_t> more = conflicts_in(field, tree, &bad);
    // Cells that stray from the input split while that lowers their count: once two rounds
    // in a row leave no fewer than the best round so far, what is left is a tail that
    // splitting moves about rather than removes (splits make new leaves and new places to
    // stray), and only the conflicts, which decide the topology, still split.
    // Input the triangles leave uncovered splits until none is left (its nodes go down to
    // leaves of 4 cells at once, so this ends).
    if (dmc.max_error > 0 && (idle < 2 || uncovered_left)) {
      DmcStats contoured;
      std::vector<std::uint64_t> far, uncovered;
      contour_dmc(field, tree, grid, dmc, &contoured, &far, &uncovered);
      if (stats) stats->far_cells = contoured.far_cells, stats->uncovered_nodes = uncovered.size();
      if (idle < 2) {
        if (contoured.far_cells < best) best = contoured.far_cells, idle = 0;
        else ++idle;
      }
      if (idle >= 2) far.clear();
      // Nodes already split stay in the list; only new ones count as left.
      std::vector<std::uint64_t> fresh;
      std::set_difference(uncovered.begin(), uncovered.end(), split.begin(), split.end(), std::back_inserter(fresh));
      uncovered_left = !fresh.empty();
      std::vector<std::uint64_t> both, all;
      std::set_union(more.begin(), more.end(), far.begin(), far.end(), std::back_inserter(both));
      std::set_union(both.begin(), both.end(), fresh.begin(), fresh.end(), std::back_inserter(all));
      more = std::move(all);
    }
    if (stats) {
      stats->refinement_rounds = round;
      stats->conflicting_edges = bad;
    }
    if (more.empty() || round >= dmc.max_rounds) return tree;
    std::vector<std::uint64_t> merged;
    std::set_union(split.begin(), split.end(), more.begin(), more.end(), std::back_inserter(merged));
    split = std::move(merged);
  }
}

}  // namespace

Octree build_dmc_octree(const HermiteGrid& grid, const Scene& scene, OctreeOptions options, const DmcOptions& dmc,
                        DmcStats* stats) {
  return build_dmc_tree(grid, scene, std::move(options), dmc, stats);
}

Octree build_dmc_octree(const LazyHermite& grid, const Scene& scene, OctreeOptions options, const DmcOptions& dmc,
                        DmcStats* stats) {
  return build_dmc_tree(grid, scene, std::move(options), dmc, stats);
}

namespace {

/// Dual vertices on the input that the surface passes by: a crease's vertex whose every
/// dual neighbour along an edge is on the same side (its faces' vertices are on the surface
/// too), where the marching-cubes polygons cut straight from one face's vertex to the
/// other's, a chamfer up to a cell wide along the crease. Each point of `points` farther
/// than `gap` from the triangles within `radius[i]` that face the way of `normals[i]`
/// (the input's there; not a sheet across a thin wall) joins the surface where it is
/// nearest to it, by the first of these that keeps every changed triangle's normal on
/// the side of the one it came from and a twentieth of its area at least: the nearest triangle split in three at
/// the point, or its nearest edge split (both triangles of the edge in two), or its
/// nearest vertex moved onto the point. The surface stays a 2-manifold with its
/// orientation. Serial, in the order of the points. Returns the points joined.
/// `scene` is over the mesh as it is when called (its triangles, searched by index), and
/// points with `left_out[i]` set are not joined (those already on it, and those left out
/// by the caller); owner receives, for each triangle, the point whose joining changed it
/// last (-1: none), origin the triangle of the mesh before that it came from.
std::size_t insert_passed_points(TriangleMesh& mesh, const Scene& scene, const std::vector<Vec3>& points,
                                 const std::vector<Vec3>& normals, const std::vector<double>& radius, double gap,
                                 const std::vector<std::uint8_t>& left_out, std::vector<std::int32_t>& owner,
                                 std::vector<std::uint32_t>& origin) {
  owner.assign(mesh.tri.size() / 3, -1);
  origin.resize(mesh.tri.size() / 3);
  for (std::size_t t = 0; t < origin.size(); ++t) origin[t] = static_cast<std::uint32_t>(t);
  std::int32_t current = -1;
  std::unordered_map<std::uint64_t, std::uint32_t> by_edge;  // directed edge -> triangle
  std::unordered_set<std::uint64_t> shared;                  // directed edges of two triangles or more
  auto key = [](std::uint32_t a, std::uint32_t b) { return (std::uint64_t(a) << 32) | b; };
  auto tri_size = [&] { return static_cast<std::uint32_t>(mesh.tri.size() / 3); };
  std::vector<std::vector<std::uint32_t>> at(mesh.xyz.size() / 3);  // triangles at each vertex
  for (std::uint32_t t = 0; t < tri_size(); ++t)
    for (int k = 0; k < 3; ++k) {
      const std::uint64_t e = key(mesh.tri[3 * t + k], mesh.tri[3 * t + (k + 1) % 3]);
      if (!by_edge.emplace(e, t).second) shared.insert(e);
      at[mesh.tri[3 * t + k]].push_back(t);
    }
  std::vector<std::uint32_t> child(tri_size(), none);  // the triangles split off from each one
  auto vertex = [&](std::uint32_t v) { return Vec3(mesh.xyz[3 * v], mesh.xyz[3 * v + 1], mesh.xyz[3 * v + 2]); };
  auto normal = [&](const Vec3& a, const Vec3& b, const Vec3& c) { return Vec3((b - a).cross(c - a)); };
  auto corner = [&](std::uint32_t t, int k) { return mesh.tri[3 * t + k]; };
  // Whether a triangle (q, r, s) made from one with normal n keeps its side and is no
  // sliver: a twentieth of the area at least (a point near an edge goes onto the edge).
  auto keeps = [&](const Vec3& q, const Vec3& r, const Vec3& s, const Vec3& n) {
    const Vec3 m = normal(q, r, s);
    return m.dot(n) > 0 && m.squaredNorm() >= 0.0025 * n.squaredNorm();
  };
  auto set_tri = [&](std::uint32_t t, std::uint32_t a, std::uint32_t b, std::uint32_t c) {
    for (int k = 0; k < 3; ++k) by_edge.erase(key(corner(t, k), corner(t, (k + 1) % 3)));
    for (int k = 0; k < 3; ++k) {
      auto& v = at[corner(t, k)];
      if (const auto it = std::find(v.begin(), v.end(), t); it != v.end()) v.erase(it);
    }
    mesh.tri[3 * t] = a, mesh.tri[3 * t + 1] = b, mesh.tri[3 * t + 2] = c;
    owner[t] = current;
    by_edge[key(a, b)] = t, by_edge[key(b, c)] = t, by_edge[key(c, a)] = t;
    at[a].push_back(t), at[b].push_back(t), at[c].push_back(t);
  };
  auto add_tri = [&](std::uint32_t from, std::uint32_t a, std::uint32_t b, std::uint32_t c) {
    const std::uint32_t n = tri_size();
    mesh.tri.insert(mesh.tri.end(), {a, b, c});
    owner.push_back(current);
    origin.push_back(origin[from]);
    by_edge[key(a, b)] = n, by_edge[key(b, c)] = n, by_edge[key(c, a)] = n;
    at[a].push_back(n), at[b].push_back(n), at[c].push_back(n);
    child.push_back(child[from]);
    child[from] = n;
  };
  auto add_vertex = [&](const Vec3& p) {
    mesh.xyz.insert(mesh.xyz.end(), {p[0], p[1], p[2]});
    at.emplace_back();
    return static_cast<std::uint32_t>(at.size() - 1);
  };
  auto third = [&](std::uint32_t t, std::uint32_t a, std::uint32_t b) {
    for (int k = 0; k < 3; ++k)
      if (corner(t, k) != a && corner(t, k) != b) return corner(t, k);
    return none;
  };
  // The edge (a, b) of triangle t1 split at p, with its twin; false when it cannot be.
  auto split_edge = [&](std::uint32_t a, std::uint32_t b, const Vec3& p) {
    if (shared.count(key(a, b)) || shared.count(key(b, a))) return false;
    const auto i1 = by_edge.find(key(a, b)), i2 = by_edge.find(key(b, a));
    if (i1 == by_edge.end() || i2 == by_edge.end()) return false;
    const std::uint32_t t1 = i1->second, t2 = i2->second, x = third(t1, a, b), y = third(t2, a, b);
    if (x == none || y == none || x == y) return false;
    const Vec3 pa = vertex(a), pb = vertex(b), px = vertex(x), py = vertex(y);
    const Vec3 n1 = normal(pa, pb, px), n2 = normal(pb, pa, py);
    if (!keeps(pa, p, px, n1) || !keeps(p, pb, px, n1) || !keeps(pb, p, py, n2) || !keeps(p, pa, py, n2)) return false;
    const std::uint32_t w = add_vertex(p);
    set_tri(t1, a, w, x), add_tri(t1, w, b, x);
    set_tri(t2, b, w, y), add_tri(t2, w, a, y);
    return true;
  };
  auto split_tri = [&](std::uint32_t t, const Vec3& p) {
    const std::uint32_t a = corner(t, 0), b = corner(t, 1), c = corner(t, 2);
    const Vec3 pa = vertex(a), pb = vertex(b), pc = vertex(c), n = normal(pa, pb, pc);
    if (!keeps(pa, pb, p, n) || !keeps(pb, pc, p, n) || !keeps(pc, pa, p, n)) return false;
    const std::uint32_t w = add_vertex(p);
    set_tri(t, a, b, w), add_tri(t, b, c, w), add_tri(t, c, a, w);
    return true;
  };
  auto move_vertex = [&](std::uint32_t v, const Vec3& p) {
    for (std::uint32_t t : at[v]) {
      Vec3 q[3];
      for (int k = 0; k < 3; ++k) q[k] = vertex(corner(t, k));
      const Vec3 n = normal(q[0], q[1], q[2]);
      for (int k = 0; k < 3; ++k)
        if (corner(t, k) == v) q[k] = p;
      if (!keeps(q[0], q[1], q[2], n)) return false;
    }
    for (int a = 0; a < 3; ++a) mesh.xyz[3 * v + a] = p[a];
    for (std::uint32_t t : at[v]) owner[t] = current;
    return true;
  };
  std::size_t joined = 0;
  std::vector<std::uint32_t> near, tris;
  struct Option {
    double d;
    std::uint32_t t;
    int kind;  // 0 inside the triangle, 1 on edge (a, b), 2 at vertex a
    std::uint32_t a, b;
  };
  std::vector<Option> options;
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (left_out[i]) continue;
    const Vec3& p = points[i];
    current = static_cast<std::int32_t>(i);
    near.clear();
    tris.clear();
    scene.triangles_near(p - scene.centre(), radius[i], near);
    for (std::uint32_t t : near)
      for (std::uint32_t u = t; u != none; u = child[u])
        if (normal(vertex(corner(u, 0)), vertex(corner(u, 1)), vertex(corner(u, 2))).dot(normals[i]) > 0) tris.push_back(u);
    options.clear();
    double dmin = std::numeric_limits<double>::infinity();
    for (std::uint32_t t : tris) {
      const std::uint32_t id[3] = {corner(t, 0), corner(t, 1), corner(t, 2)};
      const Vec3 q[3] = {vertex(id[0]), vertex(id[1]), vertex(id[2])};
      const Vec3 x = closest_point_on_triangle(p, q[0], q[1], q[2]);
      const double d = (x - p).norm();
      if (d > radius[i]) continue;  // the BVH's answer is a superset: the same triangles whatever its shape
      dmin = std::min(dmin, d);
      // Where the nearest point is: a corner, an edge or the inside.
      int kind = 0;
      std::uint32_t a = none, b = none;
      const double eps = 1e-9 * (q[1] - q[0]).norm();
      for (int k = 0; k < 3 && kind == 0; ++k)
        if ((x - q[k]).norm() <= eps) kind = 2, a = id[k];
      for (int k = 0; k < 3 && kind == 0; ++k) {
        const Vec3 e = q[(k + 1) % 3] - q[k];
        if ((x - q[k]).cross(e).norm() <= eps * e.norm()) kind = 1, a = id[k], b = id[(k + 1) % 3];
      }
      options.push_back({d, t, kind, a, b});
    }
    if (!(dmin > gap)) continue;
    std::sort(options.begin(), options.end(), [](const Option& x, const Option& y) {
      return x.d != y.d ? x.d < y.d : (x.t != y.t ? x.t < y.t : x.kind < y.kind);
    });
    for (std::size_t k = 0; k < options.size() && k < 4; ++k) {
      const Option& o = options[k];
      const bool done = o.kind == 0 ? split_tri(o.t, p) : o.kind == 1 ? split_edge(o.a, o.b, p) : move_vertex(o.a, p);
      if (done) {
        ++joined;
        break;
      }
    }
  }
  return joined;
}

/// The leaf whose box holds p (a coarse leaf stands for its octants), and in g the grid
/// cell that holds it.
Node leaf_at(const Octree& tree, const Frame& frame, const Vec3& p, Index3& g) {
  for (int a = 0; a < 3; ++a) {
    const auto& planes = frame.planes(a);
    const std::size_t i = static_cast<std::size_t>(std::upper_bound(planes.begin(), planes.end(), p[a]) - planes.begin());
    g[a] = static_cast<std::uint32_t>(std::clamp<std::size_t>(i, 1, frame.cells(a)) - 1);
  }
  Node n = tree.root();
  const int D = tree.depth();
  while (!tree.is_leaf(n)) {
    // The octant of the child holding cell g: bit (D - level - 1) of its index on each axis.
    int octant = 0;
    for (int a = 0; a < 3; ++a)
      if ((g[a] >> (D - n.level - 1)) & 1u) octant |= 1 << a;
    n = tree.child(n, octant);
  }
  return n;
}

/// Keys of the nodes to split for the input samples (detail::triangle_samples a cell
/// apart, as the coverage check's) with no triangle of the soup (positions `xyz`,
/// triangles `tri`, `none` entries skipped) facing their way within `tol`, in leaves
/// wider than 4 cells: that leaf, and below it the nodes holding the sample down to leaves of
/// 4 cells (a leaf far too coarse for the surface there gets there in one round, not one
/// level a round). Sorted, unique.
std::vector<std::uint64_t> uncovered_leaves(const Scene& input, const Octree& tree, const Frame& frame,
                                            const std::vector<Vec3>& xyz, const std::vector<std::uint32_t>& tri,
                                            double tol) {
  std::vector<std::uint64_t> keys;
  // Only leaves wider than 4 cells are looked at: finer ones are the far test's.
  const int D = tree.depth();
  const std::vector<std::size_t> per_level = tree.leaves_per_level();
  bool coarse = false;
  for (int l = 0; l <= D - 3 && l < static_cast<int>(per_level.size()); ++l) coarse = coarse || per_level[l] > 0;
  if (!coarse) return keys;
  TriangleMesh soup;
  soup.xyz.reserve(3 * xyz.size());
  for (const Vec3& p : xyz) soup.xyz.insert(soup.xyz.end(), {p[0], p[1], p[2]});
  for (std::size_t f = 0; 3 * f < tri.size(); ++f)
    if (tri[3 * f] != none) soup.tri.insert(soup.tri.end(), {tri[3 * f], tri[3 * f + 1], tri[3 * f + 2]});
  if (soup.tri.empty()) return keys;
  const Scene out(soup, input.centre());
  const TriangleMesh& in = input.mesh();
  const std::vector<std::uint32_t> owner = detail::sample_owners(in);
  struct Local {
    std::vector<Vec3> samples;
    std::vector<std::uint64_t> keys;
  };
  tbb::enumerable_thread_specific<Local> found;
  tbb::parallel_for(std::size_t(0), in.triangle_count(), [&](std::size_t t) {
    const Vec3 n = input.normal(static_cast<std::uint32_t>(t));
    if (!(n.squaredNorm() > 0)) return;
    Local& local = found.local();
    detail::triangle_samples(in, t, frame.min_spacing(), owner, local.samples);
    for (const Vec3& p : local.samples) {
      Index3 g;
      const Node leaf = leaf_at(tree, frame, p, g);
      if (leaf.index == Octree::empty || leaf.level > D - 3) continue;
      if (out.any_facing_within(p - input.centre(), tol, n)) continue;
      std::uint64_t code = leaf.code;
      for (int l = leaf.level;; ++l) {
        local.keys.push_back((std::uint64_t(l) << 58) | code);
        if (l + 1 > D - 3) break;
        int octant = 0;
        for (int a = 0; a < 3; ++a)
          if ((g[a] >> (D - l - 1)) & 1u) octant |= 1 << a;
        code = code << 3 | static_cast<std::uint64_t>(octant);
      }
    }
  });
  for (const auto& f : found) keys.insert(keys.end(), f.keys.begin(), f.keys.end());
  std::sort(keys.begin(), keys.end());
  keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
  return keys;
}

/// Dual Marching Cubes on a tree's dual field; with `far`, only the leaves to split for
/// the triangles that stray farther than options.max_error from the input (keys as
/// Octree::key; sorted, unique; stats->far_cells) and, in `uncovered`, the nodes to split
/// for the input they pass farther than that from (uncovered_leaves), and an empty mesh.
template <class Grid>
TriangleMesh contour_dmc(DualField<Grid>& field, const Octree& tree, const Grid& grid, const DmcOptions& options,
                         DmcStats* stats, std::vector<std::uint64_t>* far, std::vector<std::uint64_t>* uncovered) {
  const double h = grid.frame().min_spacing();
  const double snap = options.snap * h;
  field.collect(false);
  const std::size_t flipped = field.flip_isolated();
  if (flipped) field.collect(false);
  const std::vector<Vec3>& pos = field.pos;
  const std::vector<std::uint8_t>& state = field.state;
  const std::vector<std::array<std::uint32_t, 8>>& corners = field.corners;
  auto signs_of = [&](const std::array<std::uint32_t, 8>& c) {
    int cc = 0;
    for (int k = 0; k < 8; ++k) cc |= (state[c[k]] != outside) << k;
    return cc;
  };
  // Ambiguous faces are decided by the geometry: their inside corners are joined when the
  // face's centre is in the solid (a wall between two outside corners stays closed, a gap
  // between two inside ones stays open). The centre depends on the face alone, so the
  // two cells that share it decide alike.
  std::vector<std::uint8_t> join(corners.size(), 0);
  tbb::parallel_for(std::size_t(0), corners.size(), [&](std::size_t c) {
    const int amb = detail::ambiguous_faces(signs_of(corners[c]));
    for (int f = 0; f < 6; ++f) {
      if (!((amb >> f) & 1)) continue;
      const int axis = f / 2, side = f % 2;
      std::array<std::uint32_t, 4> face;
      int m = 0;
      for (int k = 0; k < 8; ++k)
        if (((k >> axis) & 1) == side) face[m++] = corners[c][k];
      std::sort(face.begin(), face.end());  // the same sum, bit for bit, in both cells
      Vec3 centre = Vec3::Zero();
      for (std::uint32_t v : face) centre += 0.25 * pos[v];
      if (field.inside_point(centre)) join[c] |= static_cast<std::uint8_t>(1 << f);
    }
  });
  auto case_of = [&](std::size_t c) -> const detail::McCase& { return detail::mc_case(signs_of(corners[c]), join[c]); };
  auto cube_edge_key = [&](const std::array<std::uint32_t, 8>& c, int e) {
    return edge_key(c[detail::edge_corner(e, 0)], c[detail::edge_corner(e, 1)]);
  };
  // Every sign-changing dual edge, once: the pair of its dual vertices.
  std::vector<std::size_t> first(corners.size() + 1, 0);
  tbb::parallel_for(std::size_t(0), corners.size(), [&](std::size_t c) {
    std::size_t n = 0;
    for (const auto& poly : case_of(c).polygons) n += poly.size();
    first[c + 1] = n;
  });
  for (std::size_t c = 0; c < corners.size(); ++c) first[c + 1] += first[c];
  std::vector<std::uint64_t> edges(first.back());
  tbb::parallel_for(std::size_t(0), corners.size(), [&](std::size_t c) {
    std::size_t w = first[c];
    for (const auto& poly : case_of(c).polygons)
      for (std::uint8_t e : poly) edges[w++] = cube_edge_key(corners[c], e);
  });
  tbb::parallel_sort(edges.begin(), edges.end());
  edges.erase(std::unique(edges.begin(), edges.end()), edges.end());

  // The crossing of each dual edge: where a segment ray from its inside end to its outside
  // end first reaches the outside end's state; a dual vertex when within the snap distance.
  std::vector<Vec3> crossing(edges.size());
  std::vector<std::uint8_t> edge_kind(edges.size());  // 0 crossing, 1 snapped, 2 unresolved
  tbb::parallel_for(std::size_t(0), edges.size(), [&](std::size_t i) {
    const auto a = static_cast<std::uint32_t>(edges[i] >> 32), b = static_cast<std::uint32_t>(edges[i]);
    const Vec3 &pa = pos[a], &pb = pos[b];
    const bool in_a = state[a] != outside, in_b = state[b] != outside;
    const double len = (pb - pa).norm();
    double t = -1;
    bool st = in_a;
    for (const auto& c : field.segments().crossings(pa, pb, snap)) {
      const bool next = c.sign > 0;
      if (next == st) continue;
      st = next;
      if (st == in_b) {
        t = std::clamp(c.t, 0.0, 1.0);
        break;
      }
    }
    const WindingNumber* winding = grid.winding();
    if (t < 0 && winding != nullptr) {
      // No triangle between the ends: where the winding number closes a hole (1/2).
      const Vec3 shift = -grid.frame().centre();
      if (((*winding)(pa + shift) >= 0.5) == in_a && ((*winding)(pb + shift) >= 0.5) == in_b)
        t = winding->half_crossing(pa, pb, in_a, shift);
    }
    if (t < 0) {  // no crossing seen: at an end on the surface (rays grazing it there miss it), else unknown
      auto on_input = [&](std::uint32_t v) {
        return state[v] == on_surface || (v < field.leaves.size() && field.near_surface[v]);
      };
      t = on_input(a) ? 0 : (on_input(b) ? 1 : 0.5);
      if (t == 0.5) edge_kind[i] = 2;
    }
    // Where the surface passes within the snap distance of a dual vertex, the crossing is
    // that vertex (a feature point): the short edges this leaves are collapsed below.
    if (t * len <= snap) {
      crossing[i] = pa;
      edge_kind[i] = std::max<std::uint8_t>(edge_kind[i], 1);
    } else if ((1 - t) * len <= snap) {
      crossing[i] = pb;
      edge_kind[i] = std::max<std::uint8_t>(edge_kind[i], 1);
    } else {
      crossing[i] = pa + t * (pb - pa);
    }
  });
  auto vertex_of = [&](const std::array<std::uint32_t, 8>& c, int e) {
    const std::uint64_t k = cube_edge_key(c, e);
    return static_cast<std::uint32_t>(std::lower_bound(edges.begin(), edges.end(), k) - edges.begin());
  };

  // Triangles: a fan per polygon; a triangle with a repeated vertex (a degenerate cell,
  // or crossings snapped to one dual vertex) has no area and is dropped.
  std::vector<std::size_t> tri_first(corners.size() + 1, 0);
  tbb::parallel_for(std::size_t(0), corners.size(), [&](std::size_t c) {
    std::size_t n = 0;
    for (const auto& poly : case_of(c).polygons) n += poly.size() - 2;
    tri_first[c + 1] = n;
  });
  for (std::size_t c = 0; c < corners.size(); ++c) tri_first[c + 1] += tri_first[c];
  std::vector<std::uint32_t> tri(3 * tri_first.back(), none);
  tbb::enumerable_thread_specific<std::size_t> forced(0);
  tbb::parallel_for(std::size_t(0), corners.size(), [&](std::size_t c) {
    std::uint32_t* t = &tri[3 * tri_first[c]];
    std::uint32_t loop[12];
    std::uint8_t loop_edges[12];
    std::size_t& f = forced.local();
    for (const auto& poly : case_of(c).polygons) {
      std::size_t n = 0;
      for (std::uint8_t e : poly) loop_edges[n] = e, loop[n++] = vertex_of(corners[c], e);
      t = detail::triangulate_pinched(loop, loop_edges, n, t, &f);
    }
  });

  // Triangles that stray from the input: a coarse leaf's vertex stands for too much of
  // it (a concave corner cut across the air between a fin and the body, a flat fold of
  // two triangles between the same vertices). Tested at the centroid and the edge
  // midpoints, before the short edges are collapsed; their cells' coarsest leaves split.
  if (far) {
    std::size_t far_cells = 0;
    const double tol = options.max_error * h;
    const std::size_t nv = field.leaves.size();
    std::vector<std::uint8_t> bad(corners.size(), 0);
    tbb::parallel_for(std::size_t(0), corners.size(), [&](std::size_t c) {
      for (std::size_t f = tri_first[c]; f < tri_first[c + 1] && !bad[c]; ++f) {
        if (tri[3 * f] == none) continue;
        const Vec3 &a = crossing[tri[3 * f]], &b = crossing[tri[3 * f + 1]], &d = crossing[tri[3 * f + 2]];
        for (const Vec3& q : {Vec3((a + b + d) / 3), Vec3(0.5 * (a + b)), Vec3(0.5 * (b + d)), Vec3(0.5 * (d + a))})
          if (!(field.distance_within(q, tol) <= tol)) {
            bad[c] = 1;
            break;
          }
      }
    });
    for (std::size_t c = 0; c < corners.size(); ++c) {
      if (!bad[c]) continue;
      ++far_cells;
      int lo = tree.depth();
      for (std::uint32_t v : corners[c])
        if (v < nv) lo = std::min<int>(lo, field.leaves[v].level);
      if (lo >= tree.depth()) continue;  // grid cells cannot split
      for (std::uint32_t v : corners[c])
        if (v < nv && field.leaves[v].level == lo) far->push_back(tree.key(field.leaves[v]));
    }
    // And the other way: input the triangles pass farther than that from (a face the
    // polygons of a coarse dual cell cut across or left out), sampled a cell apart on
    // every input triangle; the leaf holding such a sample splits.
    if (uncovered) *uncovered = uncovered_leaves(field.scene(), tree, grid.frame(), crossing, tri, tol);
    std::sort(far->begin(), far->end());
    far->erase(std::unique(far->begin(), far->end()), far->end());
    if (stats) stats->far_cells = far_cells;
    return {};
  }

  // The surface, one vertex per sign-changing dual edge, then without its short edges.
  TriangleMesh mesh;
  mesh.xyz.resize(3 * crossing.size());
  for (std::size_t i = 0; i < crossing.size(); ++i)
    for (int a = 0; a < 3; ++a) mesh.xyz[3 * i + a] = crossing[i][a];
  std::size_t dropped = 0;
  mesh.tri.reserve(tri.size());
  for (std::size_t f = 0; f < tri.size() / 3; ++f) {
    if (tri[3 * f] == none) {
      ++dropped;
      continue;
    }
    mesh.tri.insert(mesh.tri.end(), {tri[3 * f], tri[3 * f + 1], tri[3 * f + 2]});
  }
  // Dual vertices on the input that the polygons of their cells pass by (a crease whose
  // faces' vertices are on the surface too) join the surface (insert_passed_points).
  std::size_t joined = 0, join_skipped = 0;
  {
    const std::size_t nv = field.leaves.size();
    const double on = 0.05 * h, gap = 0.1 * h;
    std::vector<Vec3> points, normals;
    std::vector<double> radius;
    for (std::size_t v = 0; v < nv; ++v) {
      if (!field.near_surface[v] || !(field.distance_within(pos[v], on) <= on)) continue;
      const Vec3 n = field.input_normal(pos[v], on);
      if (n.isZero()) continue;
      points.push_back(pos[v]);
      normals.push_back(n);
      radius.push_back(std::max(2.0, 1.5 * tree.size(field.leaves[v])) * h);
    }
    // A join whose triangles meet others they did not meet before (a point pulled through
    // a sheet nearby, by the exact test when the repair has it) is left out and the joins
    // made again, once; the repair takes what is left.
    // Most points are on the surface already (within gap of a triangle facing their way):
    // found in parallel, once for both passes, before the serial joins.
    const TriangleMesh before = mesh;
    const Bounds box = bounds_of(before);
    const Scene scene(before, Vec3(0.5 * (box.lo[0] + box.hi[0]), 0.5 * (box.lo[1] + box.hi[1]),
                                   0.5 * (box.lo[2] + box.hi[2])));
    std::vector<std::uint8_t> skip(points.size(), 0);
    tbb::parallel_for(std::size_t(0), points.size(), [&](std::size_t i) {
      skip[i] = scene.any_facing_within(points[i] - scene.centre(), gap, normals[i]);
    });
    for (int pass = 0;; ++pass) {
      TriangleMesh m = before;
      std::vector<std::int32_t> owner;
      std::vector<std::uint32_t> origin;
      joined = insert_passed_points(m, scene, points, normals, radius, gap, skip, owner, origin);
      bool again = false;
      if (options.repair.intersections && joined > 0 && pass == 0) {
        // New pairs only: the mesh before has pairs of its own, which the repair takes.
        std::vector<std::uint8_t> flag(owner.size()), flag_before(before.triangle_count(), 0);
        for (std::size_t t = 0; t < owner.size(); ++t)
          if (owner[t] >= 0) flag[t] = 1, flag_before[origin[t]] = 1;
        std::unordered_set<std::uint64_t> old_pairs;
        for (const auto& [i, j] : options.repair.intersections(before, flag_before))
          old_pairs.insert((std::uint64_t(std::min(i, j)) << 32) | std::max(i, j));
        for (const auto& [i, j] : options.repair.intersections(m, flag)) {
          const std::size_t oi = origin[i], oj = origin[j];
          if (oi == oj || old_pairs.count((std::uint64_t(std::min(oi, oj)) << 32) | std::max(oi, oj))) continue;
          for (const std::size_t t : {i, j})
            if (owner[t] >= 0 && !skip[owner[t]]) skip[owner[t]] = 1, again = true, ++join_skipped;
        }
      }
      if (!again) {
        mesh = std::move(m);
        break;
      }
    }
  }
  // Flat bubbles a few cells across are what is left where samples on the surface ended
  // up on either side of it; nothing thinner than the near distance is resolved anyway.
  detail::CollapseStats cs =
      detail::collapse_short_edges(mesh, std::max(snap, 1e-9 * h), 8 * h, options.near * h);
  // Degenerate dual cells whose faces share two edges can make two sheets share an edge:
  // keep them apart as touching sheets, and drop what comes off as a flat bubble.
  const std::size_t split = detail::split_nonmanifold(mesh);
  if (split) cs.tiny_components += detail::collapse_short_edges(mesh, 0, 8 * h, options.near * h).tiny_components;
  // As a user's tools see it: welded by position, no touching sheets, no intersecting pair.
  RepairOptions ro = options.repair;
  // Operations keep the surface within half a cell of the input, at the sampled points of
  // the triangles they make.
  const double tol = 0.5 * h;
  if (!ro.near) ro.near = [&field, tol](const Vec3& q) { return field.distance_within(q, tol) <= tol; };
  if (ro.bubble_size <= 0) ro.bubble_size = 8 * h, ro.bubble_thickness = options.near * h;
  RepairStats rs;
  repair_surface(mesh, ro, &rs);
  if (stats) {
    stats->dual_vertices = stats->on_surface = stats->snapped = stats->unresolved = 0;
    stats->dual_cells = corners.size();
    std::vector<std::uint8_t> used(pos.size(), 0);
    for (const auto& c : corners)
      for (std::uint32_t v : c) used[v] = 1;
    for (std::size_t v = 0; v < pos.size(); ++v) {
      stats->dual_vertices += used[v];
      stats->on_surface += used[v] && state[v] == on_surface;
    }
    stats->dual_edges = edges.size();
    for (std::uint8_t k : edge_kind) {
      stats->snapped += k >= 1 && k != 2;
      stats->unresolved += k == 2;
    }
    stats->degenerate_dropped = dropped;
    stats->flipped = flipped;
    stats->collapsed_edges = cs.collapsed;
    stats->split_vertices = split;
    stats->joined_vertices = joined;
    stats->join_skipped = join_skipped;
    stats->tiny_components = cs.tiny_components;
    stats->forced_diagonals = forced.combine(std::plus<>());
    stats->repair = rs;
  }
  return mesh;
}

}  // namespace

TriangleMesh dual_marching_cubes(const Octree& tree, const HermiteGrid& grid, const Scene& scene,
                                 const DmcOptions& options, DmcStats* stats) {
  DualField<HermiteGrid> field(tree, grid, scene, options);
  return contour_dmc(field, tree, grid, options, stats, nullptr, nullptr);
}

TriangleMesh dual_marching_cubes(const Octree& tree, const LazyHermite& grid, const Scene& scene,
                                 const DmcOptions& options, DmcStats* stats) {
  DualField<LazyHermite> field(tree, grid, scene, options);
  return contour_dmc(field, tree, grid, options, stats, nullptr, nullptr);
}

}  // namespace octomesh
