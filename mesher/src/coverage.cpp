#include "coverage.h"

#include "octomesh/surface_samples.h"

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <numeric>
#include <unordered_map>

namespace octomesh::detail {
namespace {

Vec3 vertex(const TriangleMesh& m, std::uint32_t v) { return {m.xyz[3 * v], m.xyz[3 * v + 1], m.xyz[3 * v + 2]}; }

struct Parent {
  std::vector<std::size_t> p;
  std::size_t find(std::size_t x) {
    while (p[x] != x) x = p[x] = p[p[x]];
    return x;
  }
  void join(std::size_t a, std::size_t b) {
    a = find(a), b = find(b);
    if (a != b) p[std::max(a, b)] = std::min(a, b);
  }
};

}  // namespace

double surface_area(const TriangleMesh& m) {
  double area = 0;
  for (std::size_t t = 0; t < m.triangle_count(); ++t) {
    const Vec3 a = vertex(m, m.tri[3 * t]);
    area += 0.5 * (vertex(m, m.tri[3 * t + 1]) - a).cross(vertex(m, m.tri[3 * t + 2]) - a).norm();
  }
  return area;
}

Coverage input_coverage(const TriangleMesh& input, const TriangleMesh& output, const Vec3& centre, double bound,
                        double spacing, const Tick& tick) {
  Coverage cov;
  cov.cap = 16 * bound;
  if (output.tri.empty() || input.tri.empty()) return cov;
  const Scene out(output, centre);
  const std::size_t nt = input.triangle_count();
  const std::vector<std::uint32_t> owner = sample_owners(input);
  // Each block of triangles: its samples' count, and its lost samples (where, how far), in
  // the order of its triangles and their samples; the blocks then joined in order.
  struct Lost {
    Vec3 where;
    float distance;
  };
  const std::size_t block = 1024, nblocks = (nt + block - 1) / block;
  std::vector<std::size_t> counts(nblocks, 0);
  std::vector<std::vector<Lost>> lost_in(nblocks);
  std::atomic<std::size_t> blocks{0};
  tbb::parallel_for(std::size_t(0), nblocks, [&](std::size_t b) {
    std::vector<Vec3> pts;
    std::uint32_t last = Scene::none;
    for (std::size_t t = b * block; t < std::min(nt, (b + 1) * block); ++t) {
      triangle_samples(input, t, spacing, owner, pts);
      counts[b] += pts.size();
      const Vec3 a = vertex(input, input.tri[3 * t]);
      const Vec3 n = (vertex(input, input.tri[3 * t + 1]) - a).cross(vertex(input, input.tri[3 * t + 2]) - a).normalized();
      for (std::size_t i = 0; i < pts.size(); ++i) {
        // Covered by a sheet of the output facing the same way: a wall whose two sides the
        // output fused into one (a lost cavity) counts as lost too. The output triangle
        // that covered the last sample is tried first: neighbouring samples mostly lie
        // under the same one (the same answer, without the BVH).
        const Vec3 p = pts[i] - centre;
        if (last != Scene::none && out.normal(last).dot(n) >= 0 &&
            (closest_point_on_triangle(p, out.local_vertex(last, 0), out.local_vertex(last, 1),
                                       out.local_vertex(last, 2)) - p).squaredNorm() <= bound * bound)
          continue;
        if (out.any_facing_within(p, bound, n, &last)) continue;
        last = Scene::none;
        const auto d = static_cast<float>(std::min(out.distance_facing(p, cov.cap, n), cov.cap));
        if (d > 0) lost_in[b].push_back({pts[i], d});
      }
    }
    if (tick) tick(++blocks, nblocks);
  });
  // The lost samples, joined into places through the cells of a grid two spacings wide.
  std::vector<Lost> lost;
  for (std::size_t b = 0; b < nblocks; ++b) {
    cov.points += counts[b];
    lost.insert(lost.end(), lost_in[b].begin(), lost_in[b].end());
  }
  cov.lost_points = lost.size();
  if (lost.empty()) return cov;
  const double cell = 2 * spacing;
  auto key = [&](const Vec3& p, int dx, int dy, int dz) {
    const auto q = [&](int a, int d) { return static_cast<std::int64_t>(std::floor((p[a] - centre[a]) / cell)) + d; };
    return (q(0, dx) & 0x1FFFFF) | (q(1, dy) & 0x1FFFFF) << 21 | (q(2, dz) & 0x1FFFFF) << 42;
  };
  std::unordered_map<std::int64_t, std::size_t> cell_of;  // a cell's first lost sample
  Parent sets{std::vector<std::size_t>(lost.size())};
  std::iota(sets.p.begin(), sets.p.end(), std::size_t(0));
  for (std::size_t i = 0; i < lost.size(); ++i) {
    const auto [it, fresh] = cell_of.emplace(key(lost[i].where, 0, 0, 0), i);
    if (!fresh) sets.join(i, it->second);
  }
  for (std::size_t i = 0; i < lost.size(); ++i)
    for (int dz = -1; dz <= 1; ++dz)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const auto it = cell_of.find(key(lost[i].where, dx, dy, dz));
          if (it != cell_of.end()) sets.join(i, it->second);
        }
  std::unordered_map<std::size_t, std::size_t> place_of;  // set root -> place
  for (std::size_t i = 0; i < lost.size(); ++i) {
    const auto [it, fresh] = place_of.emplace(sets.find(i), cov.places.size());
    if (fresh) cov.places.push_back({lost[i].where, 0, 0, {lost[i].where, lost[i].where}});
    LostPlace& pl = cov.places[it->second];
    ++pl.points;
    pl.box.lo = pl.box.lo.cwiseMin(lost[i].where);
    pl.box.hi = pl.box.hi.cwiseMax(lost[i].where);
    if (lost[i].distance > pl.distance) pl.distance = lost[i].distance, pl.farthest = lost[i].where;
  }
  std::stable_sort(cov.places.begin(), cov.places.end(),
                   [](const LostPlace& a, const LostPlace& b) { return a.distance > b.distance; });
  return cov;
}

}  // namespace octomesh::detail
