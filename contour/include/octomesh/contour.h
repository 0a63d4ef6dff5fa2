// Contouring of the sampled Hermite data into triangle meshes.
//
//   dual_contour    one vertex per surface component of a cell (the box-constrained
//                   QEF minimiser of its crossings), one quad per sign-changing grid
//                   edge, split along the better diagonal. A cell whose corner signs
//                   describe two sheets (Marching Cubes with our consistent ambiguity
//                   rule) gets one vertex per sheet, so the sheets do not fuse into a
//                   non-manifold edge.
//   marching_cubes  the baseline: MC on the same grid with the ray-cast crossings.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <utility>
#include <vector>

#include "octomesh/mesh.h"
#include "octomesh/octree.h"
#include "octomesh/qef.h"

namespace octomesh {

struct ContourOptions {
  QefOptions qef;
};

struct ContourStats {
  std::size_t sign_edges = 0;       ///< grid edges with a sign change
  std::size_t cells = 0;            ///< cells that carry a vertex (DC) or polygons (MC)
  std::size_t split_cells = 0;      ///< DC cells with more than one surface component
  std::size_t cells_without_data = 0;  ///< DC cells with a sign change but no crossing (vertex at the centre)
  std::size_t constrained = 0;      ///< DC vertices whose QEF minimiser left the cell
};

/// Uniform Dual Contouring. Output is indexed, oriented outward, and closed where the
/// sign field is (always, since it is defined on the whole padded grid).
TriangleMesh dual_contour(const HermiteGrid& grid, const ContourOptions& options = {}, ContourStats* stats = nullptr);

/// Adaptive Dual Contouring on an octree (Ju et al. 2002): cellProc, faceProc and edgeProc
/// down to the leaves, and a quad per minimal edge with a sign change (the smallest of
/// the four leaves around an edge decides its sign change and orientation). Crack-free
/// without balancing the tree. With every leaf at the grid level it gives the uniform
/// dual_contour mesh.
/// `tree_vertex`, when given, receives the tree's vertex index of each output vertex.
TriangleMesh dual_contour(const Octree& tree, const HermiteGrid& grid, ContourStats* stats = nullptr,
                          std::vector<std::uint32_t>* tree_vertex = nullptr);
/// The same on a tree built top-down, with its signs and crossings.
TriangleMesh dual_contour(const Octree& tree, const LazyHermite& grid, ContourStats* stats = nullptr,
                          std::vector<std::uint32_t>* tree_vertex = nullptr);

/// The pairs of triangles of a mesh that meet other than at what they share, of those with
/// at least one flagged triangle (verify/'s exact test, handed in: CGAL stays there).
using IntersectionTest =
    std::function<std::vector<std::pair<std::size_t, std::size_t>>(const TriangleMesh&, const std::vector<std::uint8_t>&)>;

struct DcRefineOptions {
  /// In finest cells: a coarse leaf splits while a triangle at its vertex lies farther
  /// than this from the input somewhere (sampled about a cell apart); 0 turns it off.
  double max_error = 0.5;
  int max_rounds = 8;
  int max_samples_per_side = 8;  ///< samples along a triangle's longest side, at most
  double min_side = 4;            ///< finest cells: shorter triangles are not checked
  /// When given: the pairs of triangles of a mesh that intersect, of those with at least
  /// one flagged triangle (verify/'s exact test). Each round then also removes the
  /// intersections: per pair, vertices of leaves of one or two cells that sit on their
  /// leaf's box move inside it (to the input point nearest their mass point, or the mass
  /// point); failing that, the coarse leaves at the six vertices split; failing that (grid
  /// cells only), all six vertices move so. Rounds go on until no pair is left, nothing
  /// more can change or max_rounds is reached.
  IntersectionTest intersections;
  /// From this round on, a coarse leaf at an intersection splits down to the grid level,
  /// not one level: splitting makes new pairs with the leaves around, and one level at a
  /// time still left pairs on the pinion at N = 256 after 8 rounds (this way: 5 rounds,
  /// none left).
  int split_to_grid_from_round = 2;
  /// Called once per round (done = rounds so far, total = max_rounds + 1), where a cancel
  /// stops the refinement.
  Tick tick;
  /// Open input: whether a point (local coordinates, as the scene's) lies on the surface
  /// that closes a hole (the winding number about 1/2 there). Such a point is far from
  /// the input by nature and does not count against max_error.
  std::function<bool(const Vec3&)> on_closure;
  /// > 0: the surface contoured is the input's offset at this distance (absolute), not the
  /// input: a vertex moved to remove an intersection goes to the offset's point nearest
  /// its mass point (from the input's closest point, out through the mass point to this
  /// distance), not onto the input.
  double offset = 0;
  /// Each round updates the quads of the minimal edges only where leaves split (and
  /// contours the last tree in full); with this set, it also contours every round in full
  /// and throws std::logic_error where the two differ (for tests).
  bool check_updates = false;
  /// The second pass of the rounds per region (RoundsSeed) runs on the band around what
  /// the first did not judge, then checks the whole mesh once (refine_tree); off: every
  /// round on the whole mesh (for tests: both give closed, 2-manifold meshes).
  bool second_pass_band = true;
};
struct DcRefineStats {
  int rounds = 0;                     ///< rounds that split leaves
  std::size_t split_leaves = 0;       ///< coarse leaves replaced by their children
  std::size_t checked_triangles = 0;  ///< triangle checks, over all rounds (those at a coarse vertex)
  std::size_t far_triangles = 0;      ///< triangles beyond max_error at the last check
  std::size_t intersecting_pairs = 0; ///< at the last check (with `intersections`)
  std::size_t first_pairs = 0;        ///< ... at the first check
  std::size_t moved_vertices = 0;     ///< vertices moved inside their leaves, over all rounds
  std::size_t nonmanifold_vertices = 0;  ///< at the last check: vertices where the welded mesh is not a 2-manifold
  std::size_t triangles = 0;          ///< of the mesh at the first check
  std::size_t fresh_triangles = 0;    ///< of those, tested for pairs at the first check (the rest judged before)
  /// The second pass per region (RoundsSeed): the largest mesh of its band, and the
  /// checks made on the band before the one on the whole mesh.
  std::size_t band_triangles = 0;
  int band_rounds = 0;
};
/// Adaptive Dual Contouring whose error is bounded: contours the tree, then, round after
/// round, splits the coarse leaves at the vertices of every triangle that strays farther
/// than max_error from the input (a QEF vertex sits on the surface, but a big triangle
/// between vertices can cut across a curved boundary: up to 4.6 cells on fandisk at
/// N = 256) and contours again. The tree must come from build_octree with the same options.
TriangleMesh refined_dual_contour(Octree& tree, const HermiteGrid& grid, const Scene& scene,
                                  const OctreeOptions& octree_options, const DcRefineOptions& options = {},
                                  ContourStats* stats = nullptr, DcRefineStats* refine = nullptr);
/// The same on a tree built top-down (build_octree on a LazyHermite); the cell that
/// max_error and the rules count in is the target cell (OctreeOptions::fine_levels).
/// Each round also splits the leaves where the mesh welded by position is not a
/// 2-manifold (as the bottom-up tree's rounds do).
TriangleMesh refined_dual_contour(Octree& tree, const LazyHermite& grid, const Scene& scene,
                                  const OctreeOptions& octree_options, const DcRefineOptions& options = {},
                                  ContourStats* stats = nullptr, DcRefineStats* refine = nullptr);

/// The rounds in two passes, so that a run in bricks does most of them in its bricks (the
/// octree's regions, its nodes at `region_level`, lie whole in one brick):
/// 1. region_rounds: the rounds on each region's own triangles (the quads whose four
///    leaves lie in one region), each region's decisions from its triangles only (pairs
///    within a region, manifold checks away from its boundary), all regions at once;
///    what they leave (the triangles found near the input, the pairs left) in RoundsSeed;
/// 2. refined_dual_contour with that seed: the rounds on the whole tree, where only the
///    triangles a region's rounds did not judge are checked afresh: those of quads across
///    regions and those with a vertex on a region's boundary (a triangle lies in its
///    leaves' boxes, so two regions' triangles can meet only on a boundary, at a vertex).
/// Both passes make the same decisions for a region wherever it is meshed, so a brick
/// runs pass 1 on its own regions and the stitch pass 2.
struct RoundsSeed {
  std::vector<std::uint64_t> near;                           ///< sorted: triangles within max_error, by corner hash
  std::vector<std::pair<std::uint64_t, std::uint64_t>> pairs; ///< pairs left, by corner hashes
  DcRefineStats stats;                                       ///< the regions' rounds
  /// Adds another part's (bricks hold disjoint regions).
  void add(const RoundsSeed& other);
};
void region_rounds(Octree& tree, const LazyHermite& grid, const Scene& scene, const OctreeOptions& octree_options,
                   const DcRefineOptions& options, int region_level, RoundsSeed& seed);
TriangleMesh refined_dual_contour(Octree& tree, const LazyHermite& grid, const Scene& scene,
                                  const OctreeOptions& octree_options, const DcRefineOptions& options,
                                  ContourStats* stats, DcRefineStats* refine, const RoundsSeed& seed, int region_level);

/// Vertices where the mesh, welded by position, is not a closed 2-manifold: ends of edges
/// that do not have exactly two triangles, and vertices whose triangles form more than
/// one fan (every vertex at such a place, whatever its index).
std::vector<std::uint32_t> nonmanifold_vertices(const TriangleMesh& m);

struct RepairOptions {
  IntersectionTest intersections;  ///< without it, only the split, the separation and the bubbles below
  /// Exact: whether three points lie on a line (verify/'s test; without it, a zero cross
  /// product in doubles).
  std::function<bool(const Vec3&, const Vec3&, const Vec3&)> collinear;
  double max_move = 0;  ///< absolute: no operation moves a vertex farther (0: no limit)
  /// Whether the surface may pass through a point (close enough to the input): every
  /// triangle an operation makes is tested at its centroid and edge midpoints.
  std::function<bool(const Vec3&)> near;
  int max_rounds = 16;
  /// Copies of a vertex where sheets touched move this fraction of the way to the mean of
  /// their own neighbours.
  double separation = 0.01;
  /// Absolute: closed components at most bubble_size across and at most bubble_thickness
  /// thick on average (twice the volume over the area) are removed after the separation
  /// (0: none).
  double bubble_size = 0, bubble_thickness = 0;
};
struct RepairStats {
  std::size_t split_vertices = 0;    ///< vertex copies where sheets touched (an edge of 3+ triangles, a vertex of 2+ fans)
  std::size_t separated = 0;         ///< vertices at a position shared with another, moved apart
  std::size_t bubbles = 0;           ///< flat bubbles removed after that
  std::size_t first_pairs = 0;       ///< intersecting pairs before the repair
  std::size_t first_degenerate = 0;  ///< degenerate triangles before it
  std::size_t pairs = 0;             ///< intersecting pairs left
  std::size_t degenerate = 0;        ///< degenerate triangles left
  std::size_t collapses = 0, flips = 0, moves = 0;
  int rounds = 0;
};
/// Makes a closed, oriented surface what a user's tools check: splits the vertices and
/// edges where sheets touch, moves every vertex that shares its position with another a
/// little way into its own fan (so it is the same 2-manifold welded by position), removes
/// flat bubbles, then removes intersecting pairs and degenerate
/// triangles round after round by local operations: an edge of a defect collapsed onto one
/// of its ends (the link condition kept) or flipped, else a vertex of it moved towards the
/// mean of its neighbours; each kept only when its triangles are non-degenerate, pass the
/// near test and meet fewer triangles around them than before (the exact test). In a
/// round after one that changed nothing, a collapse may also keep that count (it removes
/// two triangles, so this ends): some folds come undone only by two operations together.
/// The pairs never increase. No vertex moves farther than max_move. Serial, deterministic.
void repair_surface(TriangleMesh& mesh, const RepairOptions& options, RepairStats* stats = nullptr);

struct DmcOptions {
  /// Fractions of the finest spacing. A dual vertex within `near` of the input lies on the
  /// surface and counts as inside (the solid is closed), so the QEF points of the leaves
  /// the surface crosses are classified alike whichever side rounding puts them on.
  double near = 0.3;
  /// A crossing this close to a dual vertex is placed on it (sharp features survive), and
  /// mesh edges this short are collapsed where that keeps the surface a 2-manifold.
  double snap = 0.01;
  /// Rounds of refinement by build_dmc_octree.
  int max_rounds = 12;
  /// build_dmc_octree also splits the leaves of dual cells with a triangle farther than
  /// this from the input (finest cells; 0: off).
  double max_error = 0.5;
  /// build_dmc_octree keeps leaves at most this many finest cells wide (a power of two; 0:
  /// no limit). Bigger leaves let a dual vertex on the surface stand for too much air or
  /// solid: at 4, DMC's topology was right on every model in models/ and fandisk at N = 256;
  /// at 8 or more the rocket, the bracket and fandisk got handles (bench/RESULTS.md).
  int max_leaf_cells = 4;
  /// With repair.intersections: the surface is repaired (repair_surface) at the end, its
  /// moves bounded by max_error; without, only welded, split where sheets touch and the
  /// copies moved apart.
  RepairOptions repair;
  /// build_dmc_octree: called once per refinement round (done = rounds so far, total =
  /// max_rounds + 1), where a cancel stops it.
  Tick tick;
};

struct DmcStats {
  std::size_t dual_cells = 0;        ///< dual cells with corners both inside and outside
  std::size_t dual_vertices = 0;     ///< distinct dual vertices of those cells
  std::size_t on_surface = 0;        ///< of which on the input (within the near distance) and inside
  std::size_t flipped = 0;           ///< vertices on the input that took the state of all their neighbours
  std::size_t dual_edges = 0;        ///< dual edges with a sign change (one crossing each)
  std::size_t snapped = 0;           ///< crossings that are a dual vertex
  std::size_t unresolved = 0;        ///< sign-changing dual edges whose segment showed no matching crossing
  std::size_t degenerate_dropped = 0;  ///< triangles with a repeated vertex (degenerate dual cells, snapping)
  std::size_t forced_diagonals = 0;    ///< polygons with no fan avoiding a diagonal on a cell face
  std::size_t collapsed_edges = 0;     ///< edges within the snap distance collapsed (link condition kept)
  std::size_t tiny_components = 0;     ///< closed components within the snap distance, removed
  std::size_t split_vertices = 0;      ///< vertex copies keeping touching sheets apart (2-manifold)
  std::size_t joined_vertices = 0;     ///< dual vertices on the input (creases) the polygons passed by, joined to the surface
  std::size_t join_skipped = 0;        ///< joins left out because their triangles met others
  int refinement_rounds = 0;           ///< build_dmc_octree: rounds that split conflicting leaves
  std::size_t conflicting_edges = 0;   ///< build_dmc_octree: dual edges still inconsistent at the end
  std::size_t far_cells = 0;           ///< dual cells with a triangle farther than max_error (last round)
  std::size_t uncovered_nodes = 0;     ///< nodes split for input the triangles passed farther than that from (last round)
  RepairStats repair;                  ///< the repair at the end
};

/// A cell of the octree's dual grid: corner c is the leaf on side c of the octree vertex
/// (x = bit 0, y = bit 1, z = bit 2); a leaf on several sides is repeated.
struct DualCell {
  std::array<Octree::Node, 8> corners;
  std::array<std::uint32_t, 3> vertex;  ///< the octree vertex, as a grid-vertex index
};

/// Every cell of the dual grid (Schaefer & Warren's nodeProc / faceProc / edgeProc /
/// vertProc recursion), in traversal order, including the root's boundary vertices: there
/// the root is surrounded by empty nodes of its size, given as level 0 with a non-zero
/// code (see is_outside_node). For tests and inspection: the mesher does not keep them.
std::vector<DualCell> dual_cells(const Octree& tree);
/// A node beyond the root in a DualCell.
inline bool is_outside_node(const Octree::Node& n) { return n.level == 0 && n.code != 0; }

/// The leaves to split so that the dual grid samples the solid faithfully: for every dual
/// edge whose segment the surface crosses other than its ends' states say (crossing twice
/// between two inside vertices: a bridge through air that would give the surface a handle),
/// the coarser of its two leaves (keys as Octree::key; grid cells cannot split).
std::vector<std::uint64_t> dmc_conflicts(const Octree& tree, const HermiteGrid& grid, const Scene& scene,
                                         const DmcOptions& options = {}, std::size_t* conflicting_edges = nullptr);

/// The octree for Dual Marching Cubes: build_octree in its dmc mode, then, round after
/// round, the leaves dmc_conflicts names are split (OctreeOptions::split), and so are the
/// coarsest leaves of the dual cells with a triangle farther than DmcOptions::max_error
/// from the input, until none is left or max_rounds is reached. The straying cells stop
/// splitting once two rounds in a row leave no fewer of them than the best round so far
/// (the splits then move a tail of them about instead of removing it); the conflicts,
/// which decide the topology, go on.
Octree build_dmc_octree(const HermiteGrid& grid, const Scene& scene, OctreeOptions options,
                        const DmcOptions& dmc = {}, DmcStats* stats = nullptr);
/// The same on a tree built top-down (build_octree on a LazyHermite): each round builds it
/// again from the root with the leaves to split, casting only the lines the nodes ask for.
Octree build_dmc_octree(const LazyHermite& grid, const Scene& scene, OctreeOptions options,
                        const DmcOptions& dmc = {}, DmcStats* stats = nullptr);

/// Dual Marching Cubes (Schaefer & Warren 2004) on an octree built with
/// OctreeOptions::LeafVertices::per_leaf. Dual vertices are the leaves' QEF points (node centres
/// for empty nodes), inside or outside by a segment ray to a grid vertex of their leaf
/// (or on the input within the snap distance: inside); Marching Cubes with our table on
/// every dual cell, the crossing on each dual edge found by a segment ray between its two
/// dual vertices and shared by every cell on that edge.
/// Dual vertices on the input that the polygons pass by (a crease whose faces' vertices
/// count as the same side) join the surface: the triangle, edge or vertex nearest to them
/// is split or moved onto them, so sharp edges are kept. Thin walls survive: a leaf cut by
/// both sides of a wall has its vertex inside the wall. Parallel and deterministic.
TriangleMesh dual_marching_cubes(const Octree& tree, const HermiteGrid& grid, const Scene& scene,
                                 const DmcOptions& options = {}, DmcStats* stats = nullptr);
TriangleMesh dual_marching_cubes(const Octree& tree, const LazyHermite& grid, const Scene& scene,
                                 const DmcOptions& options = {}, DmcStats* stats = nullptr);

namespace detail {
/// Writes the polygon loop[0..n) (vertex ids, in order, on the cube edges edges[0..n)) as
/// a fan of triangles at out and returns the end: repeated consecutive vertices are one,
/// a vertex visited twice splits the loop into two loops (a pinched polygon of a
/// degenerate dual cell), and the fan's apex is chosen so that no diagonal joins two
/// crossings on one cube face (counted in *forced when no apex can). Overwrites its input.
std::uint32_t* triangulate_pinched(std::uint32_t* loop, std::uint8_t* edges, std::size_t n, std::uint32_t* out,
                                   std::size_t* forced = nullptr);
}  // namespace detail

/// Marching Cubes with the exact crossings of the grid edges.
TriangleMesh marching_cubes(const HermiteGrid& grid, ContourStats* stats = nullptr);

}  // namespace octomesh
