// Checks that a mesh reproduces an axis-aligned box exactly (for DC's sharp features).
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <set>
#include <vector>

#include "octomesh/mesh.h"
#include "octomesh/qef.h"

namespace octomesh::test {

inline double distance_to_box_surface(const Vec3& p, const Vec3& lo, const Vec3& hi) {
  const Vec3 c = p.cwiseMax(lo).cwiseMin(hi);
  if ((p - c).norm() > 0) return (p - c).norm();  // outside
  double d = 1e300;
  for (int a = 0; a < 3; ++a) d = std::min({d, p[a] - lo[a], hi[a] - p[a]});
  return d;
}

/// DC of a box: every vertex lies on the surface, every corner is a mesh vertex, and
/// every box edge is a polyline of mesh edges (its vertices on the edge, consecutive
/// ones joined by a mesh edge), so the sharp features are reproduced exactly.
inline void expect_sharp_box(const TriangleMesh& m, const Vec3& lo, const Vec3& hi) {
  const double tol = 1e-6 * (hi - lo).maxCoeff();
  for (std::size_t v = 0; v < m.vertex_count(); ++v) {
    const auto p = m.vertex(v);
    ASSERT_LT(distance_to_box_surface(Vec3(p[0], p[1], p[2]), lo, hi), tol) << "vertex " << v;
  }
  std::set<std::pair<std::uint32_t, std::uint32_t>> mesh_edges;
  for (std::size_t t = 0; t < m.triangle_count(); ++t)
    for (int c = 0; c < 3; ++c) {
      const std::uint32_t a = m.tri[3 * t + c], b = m.tri[3 * t + (c + 1) % 3];
      mesh_edges.insert({std::min(a, b), std::max(a, b)});
    }
  for (int axis = 0; axis < 3; ++axis)
    for (int e = 0; e < 4; ++e) {
      const int au = (axis + 1) % 3, av = (axis + 2) % 3;
      const double u = (e & 1) ? hi[au] : lo[au], w = (e & 2) ? hi[av] : lo[av];
      std::vector<std::pair<double, std::uint32_t>> along;
      for (std::size_t v = 0; v < m.vertex_count(); ++v) {
        const auto p = m.vertex(v);
        if (std::fabs(p[au] - u) < tol && std::fabs(p[av] - w) < tol)
          along.push_back({p[axis], static_cast<std::uint32_t>(v)});
      }
      std::sort(along.begin(), along.end());
      ASSERT_GE(along.size(), 2u);
      EXPECT_NEAR(along.front().first, lo[axis], tol);  // the corners
      EXPECT_NEAR(along.back().first, hi[axis], tol);
      for (std::size_t q = 1; q < along.size(); ++q) {
        const std::uint32_t a = along[q - 1].second, b = along[q].second;
        EXPECT_TRUE(mesh_edges.count({std::min(a, b), std::max(a, b)}))
            << "box edge " << axis << "/" << e << " broken between " << along[q - 1].first << " and " << along[q].first;
      }
    }
}


}  // namespace octomesh::test
