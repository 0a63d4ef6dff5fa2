// Orientation of the input before sampling: each shell consistent with the majority of
// its faces, and the whole mesh facing outward.
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <array>
#include <numeric>

#include "octomesh/solid.h"

namespace octomesh {

std::size_t weld_positions(TriangleMesh& mesh) {
  const std::size_t nv = mesh.vertex_count();
  std::vector<std::uint32_t> order(nv);
  std::iota(order.begin(), order.end(), 0u);
  auto key = [&](std::uint32_t v) { return std::array{mesh.xyz[3 * v], mesh.xyz[3 * v + 1], mesh.xyz[3 * v + 2]}; };
  tbb::parallel_sort(order.begin(), order.end(), [&](std::uint32_t a, std::uint32_t b) {
    const auto ka = key(a), kb = key(b);
    return ka != kb ? ka < kb : a < b;
  });
  std::vector<std::uint32_t> first(nv);
  std::size_t welded = 0;
  for (std::size_t i = 0; i < nv; ++i) {
    const bool same = i > 0 && key(order[i]) == key(order[i - 1]);
    first[order[i]] = same ? first[order[i - 1]] : order[i];
    welded += same;
  }
  if (welded > 0)
    for (std::uint32_t& v : mesh.tri) v = first[v];
  return welded;
}

double signed_volume(const TriangleMesh& m) {
  // Sum of signed tetrahedra against the first vertex keeps the terms small.
  if (m.tri.empty()) return 0;
  const Vec3 o(m.xyz[0], m.xyz[1], m.xyz[2]);
  double v = 0;
  for (std::size_t t = 0; t < m.triangle_count(); ++t) {
    Vec3 p[3];
    for (int c = 0; c < 3; ++c) {
      const std::uint32_t k = m.tri[3 * t + c];
      p[c] = Vec3(m.xyz[3 * k], m.xyz[3 * k + 1], m.xyz[3 * k + 2]) - o;
    }
    v += p[0].dot(p[1].cross(p[2]));
  }
  return v / 6;
}

bool orient_outward(TriangleMesh& mesh) {
  if (signed_volume(mesh) >= 0) return false;
  for (std::size_t t = 0; t < mesh.triangle_count(); ++t) std::swap(mesh.tri[3 * t + 1], mesh.tri[3 * t + 2]);
  return true;
}

OrientStats orient_shells(TriangleMesh& mesh) {
  OrientStats stats;
  const std::size_t nt = mesh.triangle_count();
  if (nt == 0) return stats;
  // Half-edges grouped by their undirected edge: the faces around each edge. A counting
  // sort by the lower vertex, then each vertex's few half-edges by (upper vertex, face):
  // linear in the input, and parallel (1.3M triangles: 0.9 s with std::sort before).
  // A half-edge: its upper vertex, and its face with whether the face runs lo -> hi in
  // the lowest bit (8 bytes: 31 MB for 1.3M triangles, not 47).
  struct HalfEdge {
    std::uint32_t hi, face_forward;
    std::uint32_t face() const { return face_forward >> 1; }
    bool forward() const { return face_forward & 1; }
  };
  const std::size_t nv = mesh.vertex_count();
  std::vector<std::uint32_t> start(nv + 1, 0);
  for (std::size_t i = 0; i < 3 * nt; ++i) {
    const std::uint32_t a = mesh.tri[i], b = mesh.tri[i - i % 3 + (i + 1) % 3];
    ++start[std::min(a, b) + 1];
  }
  std::partial_sum(start.begin(), start.end(), start.begin());
  std::vector<HalfEdge> he(3 * nt);
  {
    std::vector<std::uint32_t> fill(start.begin(), start.end() - 1);
    for (std::uint32_t t = 0; t < nt; ++t)
      for (int c = 0; c < 3; ++c) {
        const std::uint32_t a = mesh.tri[3 * t + c], b = mesh.tri[3 * t + (c + 1) % 3];
        he[fill[std::min(a, b)]++] = {std::max(a, b), t << 1 | static_cast<std::uint32_t>(a < b)};
      }
  }
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, nv, 4096), [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t v = r.begin(); v != r.end(); ++v)
      std::sort(he.begin() + start[v], he.begin() + start[v + 1], [](const HalfEdge& x, const HalfEdge& y) {
        return x.hi != y.hi ? x.hi < y.hi : x.face_forward < y.face_forward;
      });
  });
  // Faces joined across manifold edges (exactly two faces): the neighbour, and whether
  // the two run the edge the same way (then one of them is flipped relative to the other),
  // in the lowest bit. At most three per face, sorted by the neighbour.
  auto other = [](std::uint32_t link) { return link >> 1; };
  auto same_direction = [](std::uint32_t link) { return (link & 1) != 0; };
  std::vector<std::array<std::uint32_t, 3>> around(nt);
  std::vector<std::uint8_t> count(nt, 0);
  for (std::size_t v = 0; v < nv; ++v)
    for (std::size_t a = start[v]; a < start[v + 1];) {
      std::size_t b = a + 1;
      while (b < start[v + 1] && he[b].hi == he[a].hi) ++b;
      stats.open_edges += (b - a) % 2;
      const std::uint32_t f = he[a].face(), g = b - a == 2 ? he[a + 1].face() : f;
      // A face has three edges, so a face's count cannot pass 3 unless an edge repeats
      // within it (a, b, a: dropped as degenerate by the readers).
      if (b - a == 2 && f != g && count[f] < 3 && count[g] < 3) {
        const std::uint32_t same = he[a].forward() == he[a + 1].forward();
        around[f][count[f]++] = g << 1 | same;
        around[g][count[g]++] = f << 1 | same;
      }
      a = b;
    }
  std::vector<HalfEdge>().swap(he);
  std::vector<std::uint32_t>().swap(start);
  tbb::parallel_for(std::size_t(0), nt, [&](std::size_t t) {
    std::sort(around[t].begin(), around[t].begin() + count[t],
              [&](std::uint32_t x, std::uint32_t y) { return other(x) < other(y); });
  });

  // Breadth-first over each shell from its lowest face: relative flip bits.
  constexpr std::uint8_t unseen = 2;
  std::vector<std::uint8_t> flip(nt, unseen);
  std::vector<std::uint32_t> queue;
  for (std::uint32_t seed = 0; seed < nt; ++seed) {
    if (flip[seed] != unseen) continue;
    ++stats.shells;
    queue.assign(1, seed);
    flip[seed] = 0;
    bool conflict = false;
    for (std::size_t q = 0; q < queue.size(); ++q) {
      const std::uint32_t f = queue[q];
      for (int k = 0; k < count[f]; ++k) {
        const std::uint32_t link = around[f][k], g = other(link);
        const std::uint8_t want = flip[f] ^ static_cast<std::uint8_t>(same_direction(link));
        if (flip[g] == unseen) {
          flip[g] = want;
          queue.push_back(g);
        } else if (flip[g] != want) {
          conflict = true;  // a Moebius-like shell: no consistent orientation exists
        }
      }
    }
    stats.shells_without_orientation += conflict;
    // Keep the orientation most of the shell's faces have; on a tie, the outward one.
    std::size_t ones = 0;
    for (std::uint32_t f : queue) ones += flip[f];
    bool flip_ones = 2 * ones < queue.size();
    if (2 * ones == queue.size()) {
      // The shell's volume with the zeros as they are and the ones reversed.
      const Vec3 o(mesh.xyz[3 * mesh.tri[3 * seed]], mesh.xyz[3 * mesh.tri[3 * seed] + 1],
                   mesh.xyz[3 * mesh.tri[3 * seed] + 2]);
      double volume = 0;
      for (std::uint32_t f : queue) {
        Vec3 p[3];
        for (int c = 0; c < 3; ++c) {
          const std::uint32_t k = mesh.tri[3 * f + c];
          p[c] = Vec3(mesh.xyz[3 * k], mesh.xyz[3 * k + 1], mesh.xyz[3 * k + 2]) - o;
        }
        volume += (flip[f] ? -1.0 : 1.0) * p[0].dot(p[1].cross(p[2]));
      }
      flip_ones = volume >= 0;  // the zeros as they are face outward
    }
    for (std::uint32_t f : queue)
      if (flip[f] == static_cast<std::uint8_t>(flip_ones)) {
        std::swap(mesh.tri[3 * f + 1], mesh.tri[3 * f + 2]);
        ++stats.faces_flipped;
      }
  }
  stats.reversed = orient_outward(mesh);
  return stats;
}

std::vector<Box> hole_boxes(const TriangleMesh& mesh, double margin) {
  struct Edge {
    std::uint32_t lo, hi;
    bool forward;  // the face runs lo -> hi
    bool operator<(const Edge& o) const { return lo != o.lo ? lo < o.lo : hi < o.hi; }
    bool same(const Edge& o) const { return lo == o.lo && hi == o.hi; }
  };
  std::vector<Edge> edges;
  edges.reserve(3 * mesh.triangle_count());
  for (std::size_t t = 0; t < mesh.triangle_count(); ++t)
    for (int c = 0; c < 3; ++c) {
      const std::uint32_t a = mesh.tri[3 * t + c], b = mesh.tri[3 * t + (c + 1) % 3];
      edges.push_back({std::min(a, b), std::max(a, b), a < b});
    }
  std::sort(edges.begin(), edges.end());
  // Boundary edges joined into loops by their shared vertices (union-find).
  std::vector<std::uint32_t> parent(mesh.vertex_count());
  std::iota(parent.begin(), parent.end(), 0u);
  auto find = [&](std::uint32_t v) {
    while (parent[v] != v) v = parent[v] = parent[parent[v]];
    return v;
  };
  auto point = [&](std::uint32_t v) {
    return Vec3(mesh.xyz[3 * v] - mesh.xyz[0], mesh.xyz[3 * v + 1] - mesh.xyz[1], mesh.xyz[3 * v + 2] - mesh.xyz[2]);
  };
  std::vector<std::uint32_t> on_boundary;
  std::vector<std::pair<std::uint32_t, std::uint32_t>> directed;  // boundary edges, as their face runs
  for (std::size_t a = 0; a < edges.size();) {
    std::size_t b = a + 1;
    while (b < edges.size() && edges[b].same(edges[a])) ++b;
    if ((b - a) % 2 == 1) {
      parent[find(edges[a].lo)] = find(edges[a].hi);
      on_boundary.insert(on_boundary.end(), {edges[a].lo, edges[a].hi});
      directed.push_back(edges[a].forward ? std::make_pair(edges[a].lo, edges[a].hi)
                                          : std::make_pair(edges[a].hi, edges[a].lo));
    }
    a = b;
  }
  // Each loop's vector area: a loop of none is a slit (the trace of a zero-area triangle
  // the reader dropped), which changes no winding number and is no hole.
  std::vector<std::pair<std::uint32_t, Vec3>> areas;
  for (const auto& [from, to] : directed) areas.push_back({find(from), point(from).cross(point(to))});
  std::sort(areas.begin(), areas.end(), [](const auto& x, const auto& y) { return x.first < y.first; });
  auto loop_area = [&](std::uint32_t root) {
    auto it = std::lower_bound(areas.begin(), areas.end(), root,
                               [](const auto& e, std::uint32_t r) { return e.first < r; });
    Vec3 sum = Vec3::Zero();
    for (; it != areas.end() && it->first == root; ++it) sum += it->second;
    return 0.5 * sum.norm();
  };
  std::sort(on_boundary.begin(), on_boundary.end());
  on_boundary.erase(std::unique(on_boundary.begin(), on_boundary.end()), on_boundary.end());
  std::vector<std::pair<std::uint32_t, Box>> loops;  // root, box
  for (std::uint32_t v : on_boundary) {
    const std::uint32_t r = find(v);
    const Vec3 p(mesh.xyz[3 * v], mesh.xyz[3 * v + 1], mesh.xyz[3 * v + 2]);
    loops.push_back({r, Box{p, p}});
  }
  std::sort(loops.begin(), loops.end(), [](const auto& x, const auto& y) { return x.first < y.first; });
  std::vector<Box> out;
  for (std::size_t a = 0; a < loops.size();) {
    Box box = loops[a].second;
    std::size_t b = a + 1;
    for (; b < loops.size() && loops[b].first == loops[a].first; ++b) {
      box.lo = box.lo.cwiseMin(loops[b].second.lo);
      box.hi = box.hi.cwiseMax(loops[b].second.hi);
    }
    const double size = (box.hi - box.lo).norm();
    if (loop_area(loops[a].first) <= 1e-9 * size * size) {
      a = b;
      continue;
    }
    const double grow = 0.25 * size + margin;
    box.lo.array() -= grow;
    box.hi.array() += grow;
    out.push_back(box);
    a = b;
  }
  return out;
}

}  // namespace octomesh
