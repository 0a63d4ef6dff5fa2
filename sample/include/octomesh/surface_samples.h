// Points on a mesh's triangles a given spacing apart: the input samples of the coverage
// check (mesher/) and of DMC's test for input its triangles pass by (contour/).
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "octomesh/mesh.h"
#include "octomesh/qef.h"

namespace octomesh::detail {

/// For each vertex, the first triangle that uses it (the triangle whose samples hold it).
std::vector<std::uint32_t> sample_owners(const TriangleMesh& m);

/// Samples of a triangle at most `spacing` apart: rows parallel to its longest side,
/// `spacing` apart across it, each sampled `spacing` apart. About area / spacing^2 +
/// perimeter / spacing points, also on long slivers. A corner is a sample of one triangle
/// only, the first that uses its vertex (`owner`, from sample_owners): on a dense input
/// most samples are corners, each shared by about six triangles. Absolute coordinates.
void triangle_samples(const TriangleMesh& m, std::size_t t, double spacing, const std::vector<std::uint32_t>& owner,
                      std::vector<Vec3>& out);

}  // namespace octomesh::detail
