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

std::size_t split_nonmanifold(TriangleMesh& mesh) {
  const std::size_t nt = mesh.triangle_count();
  // Every triangle corner as (edge from it, triangle): edge a -> b where a is the corner.
  struct Side {
    std::uint32_t lo, hi;  // undirected edge
    std::uint32_t tri;
    int k;                 // the edge is tri's corners k -> k+1
  };
  std::vector<Side> sides;
  sides.reserve(3 * nt);
  for (std::size_t t = 0; t < nt; ++t)
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t a = mesh.tri[3 * t + k], b = mesh.tri[3 * t + (k + 1) % 3];
      sides.push_back({std::min(a, b), std::max(a, b), static_cast<std::uint32_t>(t), k});
    }
  std::sort(sides.begin(), sides.end(), [](const Side& x, const Side& y) {
    return x.lo < y.lo || (x.lo == y.lo && (x.hi < y.hi || (x.hi == y.hi && x.tri < y.tri)));
  });
  // across[3 t + k]: the triangle on the other side of tri t's edge k (none when unpaired).
  constexpr std::uint32_t none = 0xFFFFFFFFu;
  std::vector<std::uint32_t> across(3 * nt, none);
  std::vector<std::vector<std::uint32_t>> around(mesh.vertex_count());
  for (std::size_t t = 0; t < nt; ++t)
    for (int k = 0; k < 3; ++k) around[mesh.tri[3 * t + k]].push_back(static_cast<std::uint32_t>(t));
  std::vector<std::uint32_t> fan, label;
  // Labels the triangles around v by fan (joined through the paired edges at v); returns
  // the number of fans.
  auto fans_at = [&](std::uint32_t v) {
    const auto& ts = around[v];
    label.assign(ts.size(), none);
    std::uint32_t fans = 0;
    for (std::size_t s0 = 0; s0 < ts.size(); ++s0) {
      if (label[s0] != none) continue;
      label[s0] = fans;
      fan.assign(1, static_cast<std::uint32_t>(s0));
      while (!fan.empty()) {
        const std::uint32_t cur = fan.back();
        fan.pop_back();
        const std::uint32_t t = ts[cur];
        for (int k = 0; k < 3; ++k) {
          if (mesh.tri[3 * t + k] != v && mesh.tri[3 * t + (k + 1) % 3] != v) continue;  // an edge at v
          const std::uint32_t o = across[3 * t + k];
          if (o == none) continue;
          const auto it = std::find(ts.begin(), ts.end(), o);
          const std::size_t oi = static_cast<std::size_t>(it - ts.begin());
          if (it != ts.end() && label[oi] == none) {
            label[oi] = fans;
            fan.push_back(static_cast<std::uint32_t>(oi));
          }
        }
      }
      ++fans;
    }
    return fans;
  };
  for (std::size_t i = 0; i < sides.size();) {
    std::size_t j = i;
    while (j < sides.size() && sides[j].lo == sides[i].lo && sides[j].hi == sides[i].hi) ++j;
    if (j - i == 2) {
      across[3 * sides[i].tri + sides[i].k] = sides[i + 1].tri;
      across[3 * sides[i + 1].tri + sides[i + 1].k] = sides[i].tri;
    } else if (j - i > 2) {
      const Vec3 a = vertex_of(mesh, sides[i].lo), b = vertex_of(mesh, sides[i].hi);
      const Vec3 axis = (b - a).normalized();
      const Vec3 e1 = axis.unitOrthogonal(), e2 = axis.cross(e1);
      struct Around {
        double angle;
        int dir;  // +1: the triangle runs lo -> hi
        const Side* side;
      };
      std::vector<Around> ring;
      for (std::size_t q = i; q < j; ++q) {
        const Side& sd = sides[q];
        const std::uint32_t c = mesh.tri[3 * sd.tri + (sd.k + 2) % 3];
        const Vec3 w = vertex_of(mesh, c) - a;
        const bool forward = mesh.tri[3 * sd.tri + sd.k] == sd.lo;
        ring.push_back({std::atan2(w.dot(e2), w.dot(e1)), forward ? 1 : -1, &sd});
      }
      std::sort(ring.begin(), ring.end(), [](const Around& x, const Around& y) {
        return x.angle < y.angle || (x.angle == y.angle && x.side->tri < y.side->tri);
      });
      // A triangle running hi -> lo has the solid on its counter-clockwise side: it pairs
      // with the next triangle around the edge, which runs lo -> hi.
      const std::size_t n = ring.size();
      std::vector<std::uint8_t> paired(n, 0);
      auto pair = [&](std::size_t p, std::size_t q) {
        across[3 * ring[p].side->tri + ring[p].side->k] = ring[q].side->tri;
        across[3 * ring[q].side->tri + ring[q].side->k] = ring[p].side->tri;
        paired[p] = paired[q] = 1;
      };
      for (std::size_t q = 0; q < n; ++q)
        if (!paired[q] && !paired[(q + 1) % n] && ring[q].dir == -1 && ring[(q + 1) % n].dir == 1) pair(q, (q + 1) % n);
      // Folded geometry (orientations not alternating around the edge): pair what is left
      // in order, so the result is a 2-manifold whatever the positions.
      for (std::size_t q = 0; q < n; ++q)
        for (std::size_t r = 0; r < n && !paired[q] && ring[q].dir == -1; ++r)
          if (!paired[r] && ring[r].dir == 1) pair(q, r);
      // Two sheets that also meet elsewhere around the edge's end (one surface folding
      // back onto itself) separate only with the other pairing: the end's triangles must
      // fall into two fans.
      if (n == 4) {
        auto separated = [&] {
          fans_at(sides[i].lo);
          const auto& ts = around[sides[i].lo];
          std::uint32_t first = none;
          for (const Around& x : ring) {
            const std::uint32_t l = label[std::find(ts.begin(), ts.end(), x.side->tri) - ts.begin()];
            if (first == none) first = l;
            else if (l != first) return true;
          }
          return false;
        };
        if (!separated()) {
          std::size_t minus[2], plus[2], m = 0, p = 0;
          for (std::size_t q = 0; q < n; ++q) (ring[q].dir == -1 ? minus[m++] : plus[p++]) = q;
          if (m == 2 && p == 2) {
            const bool first = across[3 * ring[minus[0]].side->tri + ring[minus[0]].side->k] == ring[plus[0]].side->tri;
            std::fill(paired.begin(), paired.end(), 0);
            pair(minus[0], plus[first ? 1 : 0]);
            pair(minus[1], plus[first ? 0 : 1]);
          }
        }
      }
    }
    i = j;
  }
  // One vertex per fan (also where only vertices are shared: two fans by position).
  std::size_t copies = 0;
  for (std::uint32_t v = 0; v < around.size(); ++v) {
    const auto ts = around[v];
    if (ts.size() < 2) continue;
    const std::uint32_t fans = fans_at(v);
    for (std::uint32_t f = 1; f < fans; ++f) {
      const auto copy = static_cast<std::uint32_t>(mesh.vertex_count());
      const Vec3 p = vertex_of(mesh, v);
      mesh.xyz.insert(mesh.xyz.end(), {p[0], p[1], p[2]});
      ++copies;
      for (std::size_t q = 0; q < ts.size(); ++q)
        if (label[q] == f)
          for (int k = 0; k < 3; ++k)
            if (mesh.tri[3 * ts[q] + k] == v) mesh.tri[3 * ts[q] + k] = copy;
    }
  }
  return copies;
}

}  // namespace octomesh::detail
