// Combinatorial and geometric checks of any triangle soup: the verdicts `octomesh check`
// reports (closed, 2-manifold, orientable, self-intersections, triangle quality).
#pragma once

#include <cstddef>
#include <cstdint>
#include <utility>
#include <vector>

#include "octomesh/mesh.h"

namespace octomesh {

struct CheckOptions {
  bool self_intersections = true;  ///< the costliest check; off skips it (reported as not run)
  int angle_bins = 18;             ///< histogram of every triangle angle over [0, 180) degrees
  std::size_t max_examples = 10;   ///< self-intersecting pairs listed, lowest face indices first
  /// Vertices at the same position are one vertex (as downstream tools weld them) before
  /// any verdict; false checks the index triples as they are.
  bool weld = true;
};

struct MeshCheck {
  std::size_t vertices = 0;          ///< distinct positions used by at least one triangle
  std::size_t isolated_vertices = 0; ///< in the file, used by no triangle
  std::size_t welded_vertices = 0;   ///< used vertices at the position of another (one vertex after welding)
  std::size_t triangles = 0;
  std::size_t edges = 0;             ///< undirected edges of the triangles with three distinct vertices
  std::size_t components = 0;        ///< connected by shared vertices
  std::size_t boundary_edges = 0;    ///< used by one triangle
  std::size_t nonmanifold_edges = 0; ///< used by more than two triangles
  /// Vertices whose triangles form more than one fan (a pinch), not counting vertices of
  /// non-manifold edges, which those already report.
  std::size_t nonmanifold_vertices = 0;
  std::size_t misoriented_edges = 0; ///< manifold edges both of whose triangles run the same way
  std::size_t degenerate_faces = 0;  ///< a repeated vertex or three collinear corners (exact predicate)
  std::size_t duplicate_faces = 0;   ///< the same three vertices as an earlier triangle
  bool closed = false;               ///< no boundary edge
  bool manifold = false;             ///< no non-manifold edge or vertex
  bool orientable = false;           ///< the triangles can be oriented consistently across manifold edges
  bool oriented = false;             ///< ... and they are
  long long euler = 0;               ///< V - E + F over the non-degenerate triangles
  int genus = -1;                    ///< total genus when closed, manifold and orientable, else -1

  bool self_intersections_checked = false;
  std::size_t self_intersecting_pairs = 0;  ///< pairs of triangles meeting other than at shared vertices and edges
  std::vector<std::pair<std::size_t, std::size_t>> intersecting_examples;

  double min_angle = 0, mean_angle = 0, max_angle = 0;  ///< degrees, over non-degenerate triangles
  std::vector<std::size_t> angle_histogram;             ///< counts of angles per bin of 180 / bins degrees
  std::vector<std::size_t> min_angle_histogram;         ///< counts of each triangle's smallest angle, same bins
};

/// Checks a triangle soup: vertices at one position are welded (CheckOptions::weld);
/// nothing is dropped or repaired. Counts and verdicts are those of the welded soup.
MeshCheck check_mesh(const TriangleMesh& mesh, const CheckOptions& options = {});

/// Every pair (f, g), f < g, of non-degenerate triangles that meet other than at the
/// vertices and edges they share (exact predicates), sorted. Degenerate triangles (a
/// repeated vertex, three collinear corners) take no part. With `only` (a flag per
/// triangle), just the pairs with at least one flagged triangle. Parallel. A quick test in
/// doubles first sets apart the pairs that certainly do not meet (it handles the nearly
/// coplanar neighbours of flat faces, where the exact predicates' filters fail);
/// `quick_reject = false` sends every pair to the exact test (for testing).
std::vector<std::pair<std::size_t, std::size_t>> self_intersecting_pairs(const TriangleMesh& mesh,
                                                                       const std::vector<std::uint8_t>* only = nullptr,
                                                                       bool quick_reject = true);

/// Whether three points lie on one line (exact predicate): a degenerate triangle.
bool collinear(const std::array<double, 3>& a, const std::array<double, 3>& b, const std::array<double, 3>& c);

}  // namespace octomesh
