#include "collapse.h"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace octomesh::detail {

namespace {

Vec3 vertex_of(const TriangleMesh& m, std::uint32_t v) { return Vec3(m.xyz[3 * v], m.xyz[3 * v + 1], m.xyz[3 * v + 2]); }

}  // namespace

CollapseStats collapse_short_edges(TriangleMesh& mesh, double length, double bubble_size, double bubble_thickness) {
  CollapseStats st;
  const std::size_t nv = mesh.vertex_count(), nt = mesh.triangle_count();
  std::vector<std::array<std::uint32_t, 3>> tri(nt);
  for (std::size_t t = 0; t < nt; ++t) tri[t] = {mesh.tri[3 * t], mesh.tri[3 * t + 1], mesh.tri[3 * t + 2]};
  std::vector<std::vector<std::uint32_t>> around(nv);  // triangles per vertex (dead ones pruned lazily)
  for (std::size_t t = 0; t < nt; ++t)
    for (std::uint32_t v : tri[t]) around[v].push_back(static_cast<std::uint32_t>(t));
  std::vector<std::uint8_t> tri_alive(nt, 1), v_alive(nv, 1);

  auto live = [&](std::uint32_t v) -> std::vector<std::uint32_t>& {
    auto& a = around[v];
    a.erase(std::remove_if(a.begin(), a.end(), [&](std::uint32_t t) { return !tri_alive[t]; }), a.end());
    return a;
  };
  auto ring = [&](std::uint32_t v, std::vector<std::uint32_t>& out) {
    out.clear();
    for (std::uint32_t t : live(v))
      for (std::uint32_t w : tri[t])
        if (w != v) out.push_back(w);
    std::sort(out.begin(), out.end());
    out.erase(std::unique(out.begin(), out.end()), out.end());
  };

  std::vector<std::uint32_t> ru, rv, common, opposite, shared;
  for (int pass = 0; pass < 4; ++pass) {
    // Short edges, shortest first (ties by vertex ids: deterministic).
    std::vector<std::pair<double, std::pair<std::uint32_t, std::uint32_t>>> cand;
    for (std::size_t t = 0; t < nt; ++t) {
      if (!tri_alive[t]) continue;
      for (int k = 0; k < 3; ++k) {
        const std::uint32_t a = tri[t][k], b = tri[t][(k + 1) % 3];
        if (a > b) continue;  // each undirected edge once from one of its two triangles
        const double d = (vertex_of(mesh, a) - vertex_of(mesh, b)).norm();
        if (d <= length) cand.push_back({d, {a, b}});
      }
    }
    std::sort(cand.begin(), cand.end());
    std::size_t done = 0;
    for (const auto& [d, e] : cand) {
      const auto [u, v] = e;
      if (!v_alive[u] || !v_alive[v]) continue;
      shared.clear();
      opposite.clear();
      for (std::uint32_t t : live(u))
        if (tri[t][0] == v || tri[t][1] == v || tri[t][2] == v) {
          shared.push_back(t);
          for (std::uint32_t w : tri[t])
            if (w != u && w != v) opposite.push_back(w);
        }
      if (shared.size() != 2) continue;
      // Link condition: u and v have exactly the two opposite vertices as common neighbours,
      // so the collapse keeps the surface a 2-manifold; and never shrink a tetrahedron.
      ring(u, ru);
      ring(v, rv);
      if (ru.size() <= 3 && rv.size() <= 3) continue;
      common.clear();
      std::set_intersection(ru.begin(), ru.end(), rv.begin(), rv.end(), std::back_inserter(common));
      std::sort(opposite.begin(), opposite.end());
      if (common != opposite) continue;
      for (std::uint32_t t : shared) tri_alive[t] = 0;
      for (std::uint32_t t : live(v)) {
        for (std::uint32_t& w : tri[t])
          if (w == v) w = u;
        around[u].push_back(t);
      }
      around[v].clear();
      v_alive[v] = 0;
      ++done;
    }
    st.collapsed += done;
    if (done == 0) break;
  }

  // Closed components no bigger than the length: bubbles of nothing.
  std::vector<std::uint32_t> parent(nv);
  std::iota(parent.begin(), parent.end(), 0u);
  auto find = [&](std::uint32_t x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  for (std::size_t t = 0; t < nt; ++t)
    if (tri_alive[t]) {
      parent[find(tri[t][1])] = find(tri[t][0]);
      parent[find(tri[t][2])] = find(tri[t][0]);
    }
  std::vector<Box> extent(nv, Box{Vec3::Constant(INFINITY), Vec3::Constant(-INFINITY)});
  for (std::size_t t = 0; t < nt; ++t)
    if (tri_alive[t])
      for (std::uint32_t v : tri[t]) {
        Box& b = extent[find(v)];
        b.lo = b.lo.cwiseMin(vertex_of(mesh, v));
        b.hi = b.hi.cwiseMax(vertex_of(mesh, v));
      }
  // Area and enclosed volume per component (volume as the sum of signed tetrahedra to
  // the component's first corner, so it does not depend on where the origin is).
  std::vector<double> area(nv, 0), vol(nv, 0);
  for (std::size_t t = 0; t < nt; ++t)
    if (tri_alive[t]) {
      const std::uint32_t r = find(tri[t][0]);
      const Vec3 o = extent[r].lo;
      const Vec3 a = vertex_of(mesh, tri[t][0]) - o, b = vertex_of(mesh, tri[t][1]) - o, c = vertex_of(mesh, tri[t][2]) - o;
      area[r] += 0.5 * (b - a).cross(c - a).norm();
      vol[r] += a.dot(b.cross(c)) / 6;
    }
  std::vector<std::uint8_t> tiny(nv, 0);
  for (std::size_t v = 0; v < nv; ++v) {
    if (find(static_cast<std::uint32_t>(v)) != v || !(extent[v].lo[0] <= extent[v].hi[0])) continue;
    const double diag = (extent[v].hi - extent[v].lo).norm();
    const bool flat = diag <= bubble_size && 2 * std::fabs(vol[v]) <= bubble_thickness * area[v];
    if (diag <= length || flat) {
      tiny[v] = 1;
      ++st.tiny_components;
    }
  }

  // Rebuild, vertices in order of first use.
  TriangleMesh out;
  std::vector<std::uint32_t> remap(nv, 0xFFFFFFFFu);
  for (std::size_t t = 0; t < nt; ++t) {
    if (!tri_alive[t] || tiny[find(tri[t][0])]) continue;
    for (std::uint32_t v : tri[t]) {
      if (remap[v] == 0xFFFFFFFFu) {
        remap[v] = static_cast<std::uint32_t>(out.xyz.size() / 3);
        out.xyz.insert(out.xyz.end(), {mesh.xyz[3 * v], mesh.xyz[3 * v + 1], mesh.xyz[3 * v + 2]});
      }
      out.tri.push_back(remap[v]);
    }
  }
  mesh = std::move(out);
  return st;
}

}  // namespace octomesh::detail
