// The octree over the grid frame (built from the sampled Hermite data) and its leaves'
// vertices.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <span>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "octomesh/qef.h"
#include "octomesh/sample.h"

namespace octomesh {

struct OctreeOptions {
  /// What a leaf's vertices stand for (the tree does not know who contours it).
  /// per_sheet: a vertex per sheet of surface in the leaf, so a coarse leaf must pass Ju's
  /// topology tests on the grid's corner signs and hold one sheet, and a grid cell gets
  /// one vertex per surface component (what Dual Contouring needs). per_leaf: one vertex
  /// for the whole leaf, whose QEF point must lie inside the leaf's box, and a leaf may
  /// also hold two opposite, each nearly planar sheets (a wall thinner than the leaf) with
  /// the point between them; the topology then comes from the vertices' inside/outside
  /// states (what Dual Marching Cubes needs).
  enum class LeafVertices { per_sheet, per_leaf } leaf_vertices = LeafVertices::per_sheet;
  int min_depth = 0;     ///< nodes above this level are always split
  double angle = 10;     ///< degrees: a node splits while its crossing normals diverge more than this ...
  double error = 1e-4;   ///< ... and its RMS QEF residual exceeds this fraction of the domain diagonal,
  /// or while the residual exceeds this many finest cells whatever its normals say
  /// (parallel but offset faces, such as a step, agree in normal but not in plane).
  double max_residual_cells = 0.25;
  QefOptions qef;
  /// Top-down build (LazyHermite): levels below the cell of the target resolution. The
  /// grid's cells are 2^fine_levels times finer than that cell; below it a node splits
  /// only where its corners cannot see the surface in it (an edge crossed twice or more,
  /// or input in the box and no sign change on its edges) or its topology is not safe for
  /// one vertex. max_residual_cells counts cells of the target resolution.
  int fine_levels = 0;
  /// Top-down, above the target cell: a node is a leaf when the plane of every input piece
  /// in its box passes within this distance (model units) of the leaf's vertex, its QEF
  /// minimiser. On a curved surface that is the sagitta of the pieces' tangent planes, on a
  /// small hole or step the feature's depth, on a crease or corner zero: the leaf's
  /// triangles stay near the input where one vertex can follow it, and a feature of any
  /// size splits the nodes around it. 0: max_residual_cells target cells. (angle, error
  /// and max_residual_cells are the bottom-up build's rule.) Bottom-up, when > 0 (an
  /// offset's Hermite data, exact on the offset): it replaces that rule; a node merges when
  /// every crossing's tangent plane in its closed box passes within this distance of the
  /// vertex it would have (after `place`).
  double tolerance = 0;
  /// Top-down: refining below the target cell for what the corners cannot see may add at
  /// most this many nodes per node at the target cell's level, counted per region (an
  /// eighth of the frame per axis, octree_brick_levels); a level that would exceed it (its
  /// nodes so far, and 8 for each such split) is not split there for that reason (whole
  /// walls thinner than a cell want a finer resolution or DMC; what is left out is
  /// reported as lost, see the coverage check).
  double fine_budget = 64;
  /// Keys (Octree::key) of nodes that must not be leaves, sorted: refinement asked for by
  /// a contouring method (Dual Marching Cubes splits leaves whose dual edges disagree
  /// with the surface).
  std::vector<std::uint64_t> split;
  /// Progress over the subtrees the build decides in parallel, and where a cancel stops it.
  Tick tick;
  /// Top-down: called before each level is decided with the bytes the tree and its lines
  /// would add if every candidate became a leaf (and the lines grew in proportion); it may
  /// throw to stop the build before the memory is taken (the pipeline's memory limit).
  std::function<void(double bytes)> memory_check;
  /// When given: where a leaf's vertex goes, from its QEF point and its leaf's box (an
  /// offset's vertices go onto the offset, which the QEF of its tangent planes overshoots on
  /// its round parts). Called in parallel, for every new leaf.
  std::function<Vec3(const Vec3& point, const Box& box)> place;
};

/// A linear octree over the grid frame in integer index space: level 0 is the root,
/// level depth() has the grid's cells (2^depth per axis cover the frame; cells beyond it
/// are empty). Nodes are stored per level as sorted Morton codes with flat arrays, so
/// the children of a node are contiguous; a node absent from its level is empty (no
/// crossing and no sign change inside). Leaves hold their corner case and vertices: one
/// vertex (their box-constrained QEF minimiser over every crossing inside) for coarse
/// leaves, one per surface component for grid-level leaves, as in uniform DC.
class Octree {
 public:
  static constexpr std::uint32_t empty = 0xFFFFFFFFu;
  struct Node {
    std::uint8_t level = 0;
    std::uint32_t index = empty;  ///< into the level's arrays; `empty` for an absent node
    std::uint64_t code = 0;       ///< Morton code of the node's position at its level
  };

  int depth() const { return depth_; }
  Node root() const;
  bool is_leaf(const Node& n) const { return n.index == empty || levels_[n.level].leaf[n.index]; }
  /// The child in octant o (x = bit 0, y = bit 1, z = bit 2); a leaf stands for its octants.
  Node child(const Node& n, int octant) const;
  /// Lowest grid vertex of the node and its size in grid cells.
  std::array<std::uint32_t, 3> origin(const Node& n) const;
  std::uint32_t size(const Node& n) const { return 1u << (depth_ - n.level); }
  /// 64-bit key: level in the top 6 bits, Morton code below.
  std::uint64_t key(const Node& n) const { return (std::uint64_t(n.level) << 58) | n.code; }

  /// Vertices of a leaf: first index and count (0 for empty leaves).
  std::uint32_t first_vertex(const Node& n) const { return n.index == empty ? 0 : levels_[n.level].first_vertex[n.index]; }
  std::uint32_t vertex_count(const Node& n) const {
    return n.index == empty ? 0 : levels_[n.level].first_vertex[n.index + 1] - levels_[n.level].first_vertex[n.index];
  }
  std::uint8_t corner_case(const Node& n) const { return n.index == empty ? 0 : levels_[n.level].corner_case[n.index]; }
  const std::vector<Vec3>& vertex_positions() const { return positions_; }
  const std::vector<Vec3>& vertex_normals() const { return normals_; }
  const std::vector<double>& vertex_errors() const { return errors_; }
  /// The QEF of each vertex: every crossing in its leaf's closed box (one component's
  /// crossings for grid-level leaves with several sheets).
  const std::vector<Qef>& vertex_qefs() const { return qefs_; }

  /// Every non-empty leaf, in the order of their vertices (level by level, Morton order).
  std::vector<Node> leaves() const;
  std::vector<std::size_t> leaves_per_level() const;
  std::size_t node_count() const;
  std::size_t memory_bytes() const;
  /// The leaf holding a vertex.
  Node leaf_of_vertex(std::uint32_t vertex) const;

  /// Replaces the given coarse leaves (keys) by their children, which the build had
  /// judged leaves on their own, and recomputes the vertices; grid-level leaves and keys
  /// that name no leaf are ignored. Returns how many leaves split. Ju's topology test
  /// held for each child, so the tree stays safe for Dual Contouring. With `levels`
  /// (one per key), a key's leaf splits that many levels down (its children split too,
  /// and theirs, ...; at most to the grid level).
  /// A tree built top-down decides the children afresh (they may split further or be
  /// empty), from the same Hermite data it was built from.
  template <class Source>
  std::size_t split_leaves(const Source& grid, const OctreeOptions& options, const std::vector<std::uint64_t>& keys,
                           const std::vector<std::uint8_t>& levels = {});
  /// Puts a vertex elsewhere (a contouring repair); the place stays while its leaf does.
  void move_vertex(std::uint32_t vertex, const Vec3& position) { positions_[vertex] = position; }
  /// Top-down build: nodes below the target cell, and where the fine budget stopped it.
  struct BuildStats {
    std::size_t target_nodes = 0;   ///< nodes at the target cell's level
    std::size_t fine_nodes = 0;     ///< nodes below it
    int stopped_level = -1;         ///< the shallowest level the budget stopped at in any region, or -1
    std::size_t stopped_regions = 0;  ///< regions (nodes at octree_brick_levels) where it stopped
    std::size_t stopped_nodes = 0;  ///< nodes there left unsplit (leaves, or dropped without a sign change)
    /// Grid-level (finest) leaves holding input their corners cannot see: one sign at every
    /// corner, or an edge crossed twice or more. A part thinner than the finest cell is
    /// there; the output may miss it, or hold it in pieces. Counted as decided, by the build
    /// and by split_leaves.
    std::size_t blind_cells = 0;
  };
  const BuildStats& build_stats() const { return build_stats_; }
  /// Top-down build: the input triangles with a piece in the leaves whose corners all
  /// agree though input is in them, where the fine budget stopped the split, sorted, each
  /// once. A solid part thinner than the finest cell the budget allows is there (every
  /// corner outside; or, every corner inside, a gap as thin: a slot, a crack, a small
  /// void), or a sharp edge passing between the corners, or faces inside the solid
  /// where solids overlap.
  const std::vector<std::uint32_t>& unresolved_triangles() const { return unresolved_triangles_; }
  /// Frees what split_leaves needs (every node the build decided on, below the leaves too).
  void release_decisions() { std::vector<Level>().swap(decided_); }

 private:
  friend Octree build_octree(const HermiteGrid&, const OctreeOptions&);
  friend Octree build_octree(const LazyHermite&, const OctreeOptions&);
  friend Octree grown_octree(const LazyHermite&, const OctreeOptions&);
  friend void finish_octree(Octree&, const LazyHermite&, const OctreeOptions&);
  friend std::vector<std::uint64_t> octree_bricks(const LazyHermite&, const OctreeOptions&, int);
  friend Octree build_octree_brick_tree(const LazyHermite&, const OctreeOptions&, int, std::uint64_t);
  friend std::string octree_brick_bytes(const Octree&, int, std::uint64_t, const BuildStats*,
                                        const std::vector<std::uint32_t>*);
  friend Octree join_octree_bricks(const LazyHermite&, const OctreeOptions&, int, std::vector<std::string>);
  /// The tree (pruned to the nodes under internal nodes) and its vertices, from decided_.
  template <class Source>
  void finish(const Source& grid, const OctreeOptions& options);
  struct Candidate {
    std::uint64_t code;
    std::uint8_t forced_until;  ///< the node splits (when it holds surface) while its level is below this
  };
  /// Top-down: decides the candidates of `level` and, level by level, the children of
  /// those that split, adding every non-empty node to decided_. Each candidate carries the
  /// input triangles that meet its box, split from its parent's (the BVH is asked only
  /// for the first level); the leaves' lists wait in leaf_triangles_ for finish().
  /// With `cut`, the loop stops at level cut_level and leaves that level's candidates (the
  /// nodes it would decide there, in code order) in *cut.
  void grow(const LazyHermite& grid, const OctreeOptions& options, int level, std::vector<Candidate> candidates,
            bool budget, int cut_level = -1, std::vector<Candidate>* cut = nullptr);
  /// The fine budget per region (a node at octree_brick_levels): nodes at the target
  /// cell's level and below it, and the level where it stopped (-1: not stopped), after
  /// which hidden splits there become leaves (in the repair rounds' splits too).
  struct Region {
    std::size_t target = 0, fine = 0;
    int stopped = -1;
  };
  std::map<std::uint64_t, Region> regions_;
  /// Per level: the leaves grow() decided and not yet finished, in code order, with the
  /// input triangles meeting their boxes (triangles[first[n]] … triangles[first[n + 1]]).
  struct LeafTriangles {
    std::vector<std::uint64_t> code;
    std::vector<std::size_t> first{0};
    std::vector<std::uint32_t> triangles;
  };
  std::vector<LeafTriangles> leaf_triangles_;
  std::vector<std::uint32_t> unresolved_triangles_;  // sorted, each once, when grow() returns
  void sort_unresolved();
  struct Level {
    UninitializedVector<std::uint64_t> code;
    std::vector<std::uint8_t> leaf;
    std::vector<std::uint8_t> corner_case;       // leaves only (0 for internal nodes)
    std::vector<std::uint32_t> first_vertex;     // size + 1, leaves only
    std::vector<std::uint32_t> first_child;      // internal nodes: index of the first child in the next level
    std::vector<std::uint8_t> child_mask;        // ... and a bit per octant that has a child
  };
  int depth_ = 0;
  std::vector<Level> levels_;
  std::vector<Level> decided_;  // every node of the build, code and leaf flag
  BuildStats build_stats_;
  std::vector<Vec3> positions_, normals_;
  std::vector<double> errors_;
  std::vector<Qef> qefs_;
};

/// Builds the octree bottom-up from the grid-level cells that hold crossings or sign
/// changes: a parent becomes a leaf when all its children are leaves, it is at or below
/// min_depth, its normals agree within the angle or its QEF fits within the error, and
/// its topology is safe for one vertex (Ju et al. 2002: one sheet by its corner signs,
/// and the signs at its edge midpoints, face centres and centre each agree with a
/// corner of that edge, face or cell). Parallel over nodes; deterministic.
Octree build_octree(const HermiteGrid& grid, const OctreeOptions& options = {});

/// Builds the octree top-down from the root, casting only the grid lines its decisions
/// need (LazyHermite). A node with no input in its box and one sign at its corners is
/// empty; otherwise it splits while: it is above min_depth; its corners cannot see the
/// surface in it (one sign at every corner, or an edge crossed twice or more); its
/// topology is not safe for one vertex (Ju et al. 2002, as build_octree tests it); or,
/// above the target cell (fine_levels up from the grid level), its input pieces' normals
/// diverge beyond the angle with a residual over the error, or the residual exceeds
/// max_residual_cells. Grid-level nodes are leaves. Parallel over the nodes of a level;
/// deterministic. Leaves' vertices fit the planes of the input pieces in their box.
Octree build_octree(const LazyHermite& grid, const OctreeOptions& options = {});
/// build_octree in two steps: the decisions (the nodes, and what unresolved_triangles()
/// says), then the leaves' vertices; between them a caller may look at the tree and
/// build it again instead (MeshOptions::thicken).
Octree grown_octree(const LazyHermite& grid, const OctreeOptions& options = {});
void finish_octree(Octree& tree, const LazyHermite& grid, const OctreeOptions& options = {});

// ---- Bricks: one top-down build spread over processes ----
//
// The top-down build decides each node from its own box (the input triangles that meet
// it, the grid lines through it) and from its parent's forced levels only, and its fine
// budget is counted per region (a node at octree_budget_level). So the nodes under a node
// of a level no deeper than that are decided in the same way whichever process decides
// them: a run cut there into bricks and joined again makes the tree build_octree makes.

/// The deepest level at which a top-down build may be cut into bricks: where its fine
/// budget's regions are, min(3, the target cell's level) (an eighth of the frame per axis).
int octree_brick_levels(const Frame& frame, const OctreeOptions& options);

/// The nodes at `level` (at most octree_brick_levels) that the top-down build decides
/// there and that may hold surface (input in their box, or corners of both signs), in
/// code order: the bricks. Throws std::invalid_argument for a level out of range.
std::vector<std::uint64_t> octree_bricks(const LazyHermite& grid, const OctreeOptions& options, int level);

/// The top-down build under one brick (a code octree_bricks gave for `level`), in two
/// steps: the brick's tree (its ancestors internal, nothing beside it), which may be
/// refined further (split_leaves, moved vertices), then its bytes for join_octree_bricks:
/// its nodes, its leaves' vertices and its build statistics as the tree is then, and with
/// `built` the build's counts as they were after the build (the blind cells as they are:
/// the rounds' splits count too), and its unresolved triangles (the triangle t of the
/// brick's scene as `triangle_ids[t]`, the run's numbering, where a brick samples a share).
/// octree_part_code: the brick code a part names; throws std::invalid_argument on bytes
/// that do not begin as a part.
std::uint64_t octree_part_code(const std::string& part);
Octree build_octree_brick_tree(const LazyHermite& grid, const OctreeOptions& options, int level, std::uint64_t code);
std::string octree_brick_bytes(const Octree& tree, int level, std::uint64_t code,
                               const Octree::BuildStats* built = nullptr,
                               const std::vector<std::uint32_t>* triangle_ids = nullptr);

/// The tree build_octree(grid, options) makes, from the parts octree_brick_bytes made for
/// every brick octree_bricks names (any order): the levels above the bricks are decided
/// again, the bricks' nodes and vertices taken as they are, the unresolved triangles those
/// of every part (each part's bytes freed once read). Throws std::invalid_argument when a
/// part is missing, repeated, malformed or of another level.
Octree join_octree_bricks(const LazyHermite& grid, const OctreeOptions& options, int level,
                          std::vector<std::string> parts);

/// The box of the node with lowest grid vertex o and side s cells; beyond the grid's
/// last plane it extends the last spacing.
Box node_box(const Frame& frame, const std::array<std::uint32_t, 3>& o, std::uint32_t s);

/// Smallest depth whose 2^depth cells per axis cover the frame.
int octree_depth(const Frame& frame);

}  // namespace octomesh
