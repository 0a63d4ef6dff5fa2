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
TriangleMesh dual_contour(const Octree& tree, const HermiteGrid& grid, ContourStats* stats = nullptr);

/// Marching Cubes with the exact crossings of the grid edges.
TriangleMesh marching_cubes(const HermiteGrid& grid, ContourStats* stats = nullptr);

}  // namespace octomesh
