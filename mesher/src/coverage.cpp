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

Fragments drop_fragments(TriangleMesh& m, double widest, double within) {
  Fragments f;
  const std::size_t nv = m.vertex_count(), nt = m.triangle_count();
  if (nt == 0) return f;
  // The components, numbered in the order of their first triangles, and their bounds.
  const std::vector<std::uint32_t> root = vertex_components(m);
  constexpr std::uint32_t unset = std::numeric_limits<std::uint32_t>::max();
  std::vector<std::uint32_t> id(nv, unset);
  std::vector<Vec3> lo, hi;
  for (std::size_t t = 0; t < nt; ++t) {
    std::uint32_t& k = id[root[m.tri[3 * t]]];
    if (k == unset) {
      k = static_cast<std::uint32_t>(lo.size());
      lo.push_back(Vec3::Constant(std::numeric_limits<double>::infinity()));
      hi.push_back(-lo.back());
    }
    for (int c = 0; c < 3; ++c) {
      const Vec3 p = vertex(m, m.tri[3 * t + c]);
      lo[k] = lo[k].cwiseMin(p);
      hi[k] = hi[k].cwiseMax(p);
    }
  }
  const std::size_t nc = lo.size();
  std::vector<std::uint8_t> small(nc, 0);
  std::size_t smalls = 0;
  for (std::size_t k = 0; k < nc; ++k) smalls += small[k] = (hi[k] - lo[k]).maxCoeff() <= widest;
  if (smalls == 0 || smalls == nc) return f;
  // The rest, as a scene; each small component's farthest vertex from it.
  TriangleMesh rest;
  rest.xyz = m.xyz;
  for (std::size_t t = 0; t < nt; ++t)
    if (!small[id[root[m.tri[3 * t]]]]) rest.tri.insert(rest.tri.end(), m.tri.begin() + 3 * t, m.tri.begin() + 3 * t + 3);
  const Bounds b = bounds_of(rest);
  const Vec3 centre(0.5 * (b.lo[0] + b.hi[0]), 0.5 * (b.lo[1] + b.hi[1]), 0.5 * (b.lo[2] + b.hi[2]));
  const Scene scene(rest, centre);
  std::vector<std::uint32_t> probe;  // the small components' vertices
  std::vector<std::uint8_t> seen(nv, 0);
  for (std::size_t t = 0; t < nt; ++t)
    for (int c = 0; c < 3; ++c) {
      const std::uint32_t v = m.tri[3 * t + c];
      if (small[id[root[v]]] && !seen[v]) seen[v] = 1, probe.push_back(v);
    }
  std::vector<double> distance(probe.size());
  tbb::parallel_for(std::size_t(0), probe.size(), [&](std::size_t i) {
    distance[i] = scene.distance_within(vertex(m, probe[i]) - centre, within);
  });
  std::vector<double> farthest(nc, 0);
  for (std::size_t i = 0; i < probe.size(); ++i) {
    double& d = farthest[id[root[probe[i]]]];
    d = std::max(d, distance[i]);  // +infinity beyond `within`
  }
  std::vector<std::uint8_t> drop(nc, 0);
  for (std::size_t k = 0; k < nc; ++k)
    if (small[k] && farthest[k] <= within) {
      drop[k] = 1;
      ++f.count;
      f.widest = std::max(f.widest, (hi[k] - lo[k]).maxCoeff());
      f.farthest = std::max(f.farthest, farthest[k]);
    }
  if (f.count == 0) return f;
  f.triangles = keep_triangles(m, [&](std::size_t t) { return !drop[id[root[m.tri[3 * t]]]]; });
  return f;
}

std::size_t keep_triangles(TriangleMesh& m, const std::function<bool(std::size_t)>& keep) {
  constexpr std::uint32_t unset = std::numeric_limits<std::uint32_t>::max();
  std::vector<std::uint32_t> index(m.vertex_count(), unset);
  TriangleMesh kept;
  std::size_t gone = 0;
  for (std::size_t t = 0; t < m.triangle_count(); ++t) {
    if (!keep(t)) {
      ++gone;
      continue;
    }
    for (int c = 0; c < 3; ++c) {
      const std::uint32_t v = m.tri[3 * t + c];
      if (index[v] == unset) {
        index[v] = static_cast<std::uint32_t>(kept.vertex_count());
        kept.xyz.insert(kept.xyz.end(), m.xyz.begin() + 3 * v, m.xyz.begin() + 3 * v + 3);
      }
      kept.tri.push_back(index[v]);
    }
  }
  m = std::move(kept);
  return gone;
}

}  // namespace octomesh::detail
