// Whether the output covers the input: the places where the input lies farther from the
// output than a bound (parts thinner than a cell that the grid did not see, a wall the
// contouring lost). The pipeline reports them in the stats and the CLI on stderr, so
// nothing is lost silently.
#pragma once

#include <cstddef>
#include <functional>
#include <vector>

#include "octomesh/mesh.h"
#include "octomesh/octree.h"
#include "octomesh/progress.h"

namespace octomesh::detail {

struct LostPlace {
  Vec3 farthest = Vec3::Zero();  ///< the sample of the place farthest from the output
  double distance = 0;           ///< its distance (capped at Coverage::cap)
  std::size_t points = 0;        ///< lost samples in the place
  Box box;                       ///< bounds of the place's lost samples
};

struct Coverage {
  std::size_t points = 0;       ///< input samples checked
  std::size_t lost_points = 0;  ///< samples farther than the bound from the output
  /// Lost samples joined into places (samples within two spacings of each other), the
  /// farthest first.
  std::vector<LostPlace> places;
  double cap = 0;  ///< distances are measured up to this (a lost place at the cap may be farther)
};

/// The sum of the triangles' areas.
double surface_area(const TriangleMesh& mesh);

/// Samples the input (every vertex, and points `spacing` apart on every triangle) and
/// measures each sample's distance to the nearest output triangle facing its way (normals
/// with a non-negative dot product; Embree point queries on the output in double), so a
/// thin wall whose two sides the output fused is lost as much as one that vanished.
/// Deterministic; parallel over the input's triangles.
Coverage input_coverage(const TriangleMesh& input, const TriangleMesh& output, const Vec3& centre, double bound,
                        double spacing, const Tick& tick = {});

/// Keeps the triangles `keep(t)` accepts and the vertices they use, numbered in their
/// order of first use; returns how many triangles went.
std::size_t keep_triangles(TriangleMesh& mesh, const std::function<bool(std::size_t)>& keep);

/// What drop_fragments left out.
struct Fragments {
  std::size_t count = 0;      ///< components dropped
  std::size_t triangles = 0;  ///< their triangles
  double widest = 0;          ///< the longest side of the widest one's bounds
  double farthest = 0;        ///< the largest distance of one of their vertices from the rest
};

/// Drops the fragments of an output: components whose bounds are at most `widest` on
/// every side and whose every vertex lies within `within` of the rest of the output (the
/// components that are not that small), and the vertices left unused. They are the tips
/// of parts thinner than the finest cell, cut off where a grid corner fell inside them
/// (12 triangles round one corner, or a few more): CGAL's hand came out in 42 pieces at
/// N = 256, a wedge of 20 degrees in 57. Small parts of their own, farther than `within`
/// from the rest, stay. Deterministic (exact distances, Embree point queries in double);
/// parallel over the small components' vertices. No small component: the mesh is left as
/// it is, untouched.
Fragments drop_fragments(TriangleMesh& mesh, double widest, double within);

}  // namespace octomesh::detail
