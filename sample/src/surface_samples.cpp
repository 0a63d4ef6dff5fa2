#include "octomesh/surface_samples.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace octomesh::detail {
namespace {

Vec3 vertex(const TriangleMesh& m, std::uint32_t v) { return {m.xyz[3 * v], m.xyz[3 * v + 1], m.xyz[3 * v + 2]}; }

}  // namespace

std::vector<std::uint32_t> sample_owners(const TriangleMesh& m) {
  std::vector<std::uint32_t> owner(m.vertex_count(), std::numeric_limits<std::uint32_t>::max());
  for (std::size_t t = m.triangle_count(); t-- > 0;)
    for (int c = 0; c < 3; ++c) owner[m.tri[3 * t + c]] = static_cast<std::uint32_t>(t);
  return owner;
}

void triangle_samples(const TriangleMesh& m, std::size_t t, double spacing, const std::vector<std::uint32_t>& owner,
                      std::vector<Vec3>& out) {
  out.clear();
  Vec3 p[3] = {vertex(m, m.tri[3 * t]), vertex(m, m.tri[3 * t + 1]), vertex(m, m.tri[3 * t + 2])};
  int longest = 0;
  for (int e = 1; e < 3; ++e)
    if ((p[(e + 1) % 3] - p[e]).squaredNorm() > (p[(longest + 1) % 3] - p[longest]).squaredNorm()) longest = e;
  const Vec3 a = p[longest], b = p[(longest + 1) % 3], c = p[(longest + 2) % 3];
  bool own[3];
  for (int k = 0; k < 3; ++k) own[k] = owner[m.tri[3 * t + (longest + k) % 3]] == t;  // a, b, c
  const double side = (b - a).norm(), height = side > 0 ? (b - a).cross(c - a).norm() / side : 0;
  const int rows = std::max(1, static_cast<int>(std::ceil(height / spacing)));
  for (int r = 0; r <= rows; ++r) {
    const double t = double(r) / rows;
    const Vec3 from = a + (c - a) * t, to = b + (c - b) * t;
    if (r == rows) {
      if (own[2]) out.push_back(c);
      break;
    }
    const int k = std::max(1, static_cast<int>(std::ceil(side * (1 - t) / spacing)));
    for (int i = 0; i <= k; ++i) {
      if (r == 0 && ((i == 0 && !own[0]) || (i == k && !own[1]))) continue;
      out.push_back(from + (to - from) * (double(i) / k));
    }
  }
}

}  // namespace octomesh::detail
