// The octree over the grid frame (built from the sampled Hermite data) and its leaves'
// vertices.
#pragma once

#include <array>
#include <cstdint>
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
  /// What the leaves are for. Dual Contouring: a coarse leaf must pass Ju's topology tests
  /// on the grid's corner signs, and a grid cell gets one vertex per surface component.
  /// Dual Marching Cubes: one vertex per leaf, and a leaf may also hold two opposite,
  /// each nearly planar sheets (a wall thinner than the leaf), whose QEF point lies between
  /// them; the topology comes from the dual vertices' inside/outside states instead.
  enum class Contouring { dc, dmc } contouring = Contouring::dc;
  int min_depth = 0;     ///< nodes above this level are always split
  double angle = 10;     ///< degrees: a node splits while its crossing normals diverge more than this ...
  double error = 1e-4;   ///< ... and its RMS QEF residual exceeds this fraction of the domain diagonal,
  /// or while the residual exceeds this many finest cells whatever its normals say
  /// (parallel but offset faces, such as a step, agree in normal but not in plane).
  double max_residual_cells = 0.25;
  QefOptions qef;
  /// Keys (Octree::key) of nodes that must not be leaves, sorted: refinement asked for by
  /// a contouring method (Dual Marching Cubes splits leaves whose dual edges disagree
  /// with the surface).
  std::vector<std::uint64_t> split;
  /// Progress over the subtrees the build decides in parallel, and where a cancel stops it.
  Tick tick;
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
  std::size_t split_leaves(const HermiteGrid& grid, const OctreeOptions& options, const std::vector<std::uint64_t>& keys,
                           const std::vector<std::uint8_t>& levels = {});
  /// Puts a vertex elsewhere (a contouring repair); the place stays while its leaf does.
  void move_vertex(std::uint32_t vertex, const Vec3& position) { positions_[vertex] = position; }
  /// Frees what split_leaves needs (every node the build decided on, below the leaves too).
  void release_decisions() { std::vector<Level>().swap(decided_); }

 private:
  friend Octree build_octree(const HermiteGrid&, const OctreeOptions&);
  /// The tree (pruned to the nodes under internal nodes) and its vertices, from decided_.
  void finish(const HermiteGrid& grid, const OctreeOptions& options);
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

/// The box of the node with lowest grid vertex o and side s cells; beyond the grid's
/// last plane it extends the last spacing.
Box node_box(const Frame& frame, const std::array<std::uint32_t, 3>& o, std::uint32_t s);

/// Smallest depth whose 2^depth cells per axis cover the frame.
int octree_depth(const Frame& frame);

}  // namespace octomesh
