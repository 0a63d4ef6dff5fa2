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

/// Marching Cubes with the exact crossings of the grid edges.
TriangleMesh marching_cubes(const HermiteGrid& grid, ContourStats* stats = nullptr);

namespace detail {

/// Cube conventions: corner c has x = bit 0, y = bit 1, z = bit 2; edge e runs along
/// axis e / 4 from the corner whose other two coordinates are bit 0 and bit 1 of e % 4
/// (on axes (axis+1)%3 and (axis+2)%3).
int edge_corner(int edge, int end);

/// Our Marching Cubes table, generated from the case's corner signs: polygons as lists
/// of cube edges, counter-clockwise seen from outside (normals point out of the solid).
/// An ambiguous face (inside corners on one diagonal) separates its inside corners, a
/// rule that depends on the face alone, so neighbouring cubes always agree.
struct McCase {
  std::vector<std::vector<std::uint8_t>> polygons;
  std::array<std::int8_t, 12> polygon_of_edge;  ///< the polygon through each cube edge, -1 without sign change
};
const std::array<McCase, 256>& mc_table();

}  // namespace detail
}  // namespace octomesh
