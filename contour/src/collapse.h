// Removing the near-zero-length edges Dual Marching Cubes leaves where the surface passes
// through a dual vertex, without changing the topology of the surface.
#pragma once

#include <cstddef>

#include "octomesh/mesh.h"
#include "octomesh/qef.h"

namespace octomesh::detail {

struct CollapseStats {
  std::size_t collapsed = 0;        ///< edges collapsed
  std::size_t tiny_components = 0;  ///< closed components no bigger than the length, removed
};

/// Collapses every edge not longer than `length` whose collapse keeps a closed 2-manifold
/// a closed 2-manifold (the link condition: the two ends share exactly the two vertices
/// opposite the edge; tetrahedra are kept), shortest first; the surviving end keeps its
/// position. Then removes closed components whose bounding box diagonal is at most
/// `length`, and flat bubbles: components at most `bubble_size` across whose mean
/// thickness (twice the volume over the area) is at most `bubble_thickness`. Serial and
/// deterministic.
CollapseStats collapse_short_edges(TriangleMesh& mesh, double length, double bubble_size = 0,
                                   double bubble_thickness = 0);

/// Makes a closed, consistently oriented triangle mesh a 2-manifold where sheets touch: at
/// an edge with more than two triangles, the triangles are sorted around it and each one
/// facing the next across a solid wedge is paired with it; then every vertex whose
/// triangles form several fans (joined through paired or ordinary edges) gets one copy per
/// fan. Touching solids stay touching (same positions) but are separate sheets. Returns
/// the number of vertex copies made.
std::size_t split_nonmanifold(TriangleMesh& mesh);

}  // namespace octomesh::detail
