// Splitting DC quads into triangles, shared by the uniform and the octree contourers.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <vector>

#include "octomesh/qef.h"

namespace octomesh::detail {

/// Error of the diagonal (a, c): its midpoint against the tangent planes of the quad's vertices.
inline double diagonal_error(const Vec3* p[4], const Vec3* n[4], int a, int c) {
  const Vec3 m = 0.5 * (*p[a] + *p[c]);
  double e = 0;
  for (int q = 0; q < 4; ++q) {
    const double d = n[q]->dot(m - *p[q]);
    e += d * d;
  }
  return e;
}

/// The largest corner cosine of a triangle: smaller is a better-shaped triangle.
inline double max_corner_cos(const Vec3& a, const Vec3& b, const Vec3& c) {
  auto cosine = [](const Vec3& o, const Vec3& p, const Vec3& q) {
    const Vec3 u = p - o, w = q - o;
    const double l = u.norm() * w.norm();
    return l > 0 ? u.dot(w) / l : 1.0;
  };
  return std::max({cosine(a, b, c), cosine(b, c, a), cosine(c, a, b)});
}

/// Whether each split of a quad (along (0, 2), along (1, 3)) folds: one of its triangles
/// faces against the quad's normals or against the other triangle (a concave quad split
/// along its outer diagonal: the triangles overlap, often in one plane on a flat CAD
/// face), or has almost no area next to a real one (three vertices on one feature line:
/// a sliver that touches its neighbours).
/// With `sharp` a split whose two triangles face more than 90 degrees apart (a ridge
/// sharper than a right angle) does not count as folding.
inline std::array<bool, 2> split_folds(const Vec3* p[4], const Vec3* n[4], bool sharp = false) {
  const Vec3 normal = *n[0] + *n[1] + *n[2] + *n[3];
  auto area2 = [&](int a, int b, int c) { return Vec3((*p[b] - *p[a]).cross(*p[c] - *p[a])); };
  const Vec3 t02[2] = {area2(0, 1, 2), area2(0, 2, 3)}, t13[2] = {area2(0, 1, 3), area2(1, 2, 3)};
  const double size = t02[0].norm() + t02[1].norm() + t13[0].norm() + t13[1].norm();
  auto folds = [&](const Vec3* t) {
    return t[0].dot(normal) <= 0 || t[1].dot(normal) <= 0 || (!sharp && t[0].dot(t[1]) <= 0) ||
           std::min(t[0].norm(), t[1].norm()) <= 1e-6 * size;
  };
  return {folds(t02), folds(t13)};
}

/// The quad q's two triangles into t[0..5]: along (0, 2) or along (1, 3).
inline void write_split(const std::uint32_t q[4], bool along02, std::uint32_t* t) {
  if (along02) {
    t[0] = q[0], t[1] = q[1], t[2] = q[2], t[3] = q[0], t[4] = q[2], t[5] = q[3];
  } else {
    t[0] = q[0], t[1] = q[1], t[2] = q[3], t[3] = q[1], t[4] = q[2], t[5] = q[3];
  }
}

/// Writes the quad q (counter-clockwise seen from outside) as two triangles into t[0..5],
/// split along the diagonal whose midpoint fits the vertices' tangent planes best, or, when
/// both fit alike (within tie, an area-like tolerance), along the one giving better angles.
inline void split_quad(const std::uint32_t q[4], const std::vector<Vec3>& pos, const std::vector<Vec3>& nrm, double tie,
                       std::uint32_t* t) {
  const Vec3* p[4] = {&pos[q[0]], &pos[q[1]], &pos[q[2]], &pos[q[3]]};
  const Vec3* n[4] = {&nrm[q[0]], &nrm[q[1]], &nrm[q[2]], &nrm[q[3]]};
  const double e02 = diagonal_error(p, n, 0, 2), e13 = diagonal_error(p, n, 1, 3);
  const auto [fold02, fold13] = split_folds(p, n);
  bool split02;
  if (fold02 != fold13) {
    split02 = fold13;
  } else if (std::fabs(e02 - e13) > tie) {
    split02 = e02 < e13;
  } else {
    const double a = std::max(max_corner_cos(*p[0], *p[1], *p[2]), max_corner_cos(*p[0], *p[2], *p[3]));
    const double b = std::max(max_corner_cos(*p[0], *p[1], *p[3]), max_corner_cos(*p[1], *p[2], *p[3]));
    split02 = a <= b;
  }
  write_split(q, split02, t);
}

}  // namespace octomesh::detail
