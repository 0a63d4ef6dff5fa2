#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <cmath>

#include "octomesh/octree.h"

namespace octomesh {
namespace {

std::uint64_t spread3(std::uint32_t v) {
  std::uint64_t x = v & 0x1FFFFF;
  x = (x | x << 32) & 0x1F00000000FFFFull;
  x = (x | x << 16) & 0x1F0000FF0000FFull;
  x = (x | x << 8) & 0x100F00F00F00F00Full;
  x = (x | x << 4) & 0x10C30C30C30C30C3ull;
  x = (x | x << 2) & 0x1249249249249249ull;
  return x;
}

std::uint32_t compact3(std::uint64_t x) {
  x &= 0x1249249249249249ull;
  x = (x ^ (x >> 2)) & 0x10C30C30C30C30C3ull;
  x = (x ^ (x >> 4)) & 0x100F00F00F00F00Full;
  x = (x ^ (x >> 8)) & 0x1F0000FF0000FFull;
  x = (x ^ (x >> 16)) & 0x1F00000000FFFFull;
  x = (x ^ (x >> 32)) & 0x1FFFFF;
  return static_cast<std::uint32_t>(x);
}

std::uint64_t morton(std::uint32_t i, std::uint32_t j, std::uint32_t k) {
  return spread3(i) | (spread3(j) << 1) | (spread3(k) << 2);
}

std::array<std::uint32_t, 3> demorton(std::uint64_t c) { return {compact3(c), compact3(c >> 1), compact3(c >> 2)}; }

/// A cone of directions: every normal seen lies within `half` of `axis`.
struct Cone {
  Vec3 axis = Vec3::Zero();
  double half = -1;  // < 0: no normal yet
  void add(const Cone& o) {
    if (o.half < 0) return;
    if (half < 0) {
      *this = o;
      return;
    }
    const double phi = std::acos(std::clamp(axis.dot(o.axis), -1.0, 1.0));
    if (phi + o.half <= half) return;
    if (phi + half <= o.half) {
      *this = o;
      return;
    }
    const double h = 0.5 * (phi + half + o.half);
    if (h >= M_PI || phi > M_PI - 1e-9) {
      half = M_PI;
      return;
    }
    // Rotate the axis toward o.axis by h - half, in the plane of the two axes.
    const double t = h - half;
    const Vec3 perp = (o.axis - axis * axis.dot(o.axis)).normalized();
    axis = (axis * std::cos(t) + perp * std::sin(t)).normalized();
    half = h;
  }
};

/// The vertex a coarse leaf gets, computed when the merge is decided.
struct CoarseVertex {
  Vec3 point = Vec3::Zero();
  Vec3 normal = Vec3::Zero();
  double error = 0;
};

/// A face whose inside corners lie on one diagonal: its neighbour sees two separate
/// segments there, which one vertex would pinch together.
bool has_ambiguous_face(int cc) { return detail::ambiguous_faces(cc) != 0; }

/// Ju et al. 2002: one vertex can replace the node's children without changing the
/// topology when its corner signs give a single sheet and the signs at the middle of
/// every edge, face and of the cell agree with at least one of that element's corners.
bool topology_safe(const HermiteGrid& g, const std::array<std::uint32_t, 3>& o, std::uint32_t s, int cc) {
  if (detail::mc_table()[cc].polygons.size() > 1) return false;
  if (has_ambiguous_face(cc)) return false;
  const std::uint32_t h = s / 2;
  auto sign = [&](int c) { return ((cc >> c) & 1) != 0; };
  auto at = [&](std::uint32_t di, std::uint32_t dj, std::uint32_t dk) {
    return g.inside_or_outer(o[0] + di, o[1] + dj, o[2] + dk);
  };
  for (int e = 0; e < 12; ++e) {
    const int c0 = detail::edge_corner(e, 0), c1 = detail::edge_corner(e, 1);
    if (sign(c0) != sign(c1)) continue;
    const int axis = e / 4;
    std::uint32_t d[3] = {s * (c0 & 1), s * ((c0 >> 1) & 1), s * ((c0 >> 2) & 1)};
    d[axis] = h;
    if (at(d[0], d[1], d[2]) != sign(c0)) return false;
  }
  for (int axis = 0; axis < 3; ++axis)
    for (int side = 0; side < 2; ++side) {
      bool all_in = true, all_out = true;
      for (int c = 0; c < 8; ++c)
        if (((c >> axis) & 1) == side) (sign(c) ? all_out : all_in) = false;
      if (!all_in && !all_out) continue;
      std::uint32_t d[3] = {h, h, h};
      d[axis] = side * s;
      if (at(d[0], d[1], d[2]) != all_in) return false;
    }
  if (cc == 0 || cc == 255)
    if (at(h, h, h) != (cc == 255)) return false;
  return true;
}

/// Dual Marching Cubes leaves: the normals lie within `max_half` of one axis or of its
/// opposite, both directions occur, and each of the two sheets fits a plane within
/// `max_rms` (a wall thinner than the node, or the two sides of a slot).
bool two_sheets(const std::vector<std::pair<Vec3, Vec3>>& seen, const Box& box, double max_half, double max_rms,
                const QefOptions& qo) {
  if (seen.empty()) return false;
  const Vec3 ref = seen.front().second;
  Cone folded;
  Qef side[2];
  for (const auto& [x, n] : seen) {
    const bool back = n.dot(ref) < 0;
    folded.add(Cone{back ? Vec3(-n) : n, 0});
    side[back].add(x, n);
  }
  if (folded.half > max_half || side[0].empty() || side[1].empty()) return false;
  for (const Qef& q : side)
    if (std::sqrt(q.solve(box, qo).error / q.count()) > max_rms) return false;
  // Both sheets run through the node (a wall or a slot), spanning at least 3/4 of it on two
  // axes: a second sheet that only clips a corner would put the vertex where it stands
  // for neither.
  for (int g = 0; g < 2; ++g) {
    Box e{Vec3::Constant(INFINITY), Vec3::Constant(-INFINITY)};
    for (const auto& [x, n] : seen)
      if ((n.dot(ref) < 0) == (g == 1)) e.lo = e.lo.cwiseMin(x), e.hi = e.hi.cwiseMax(x);
    int spanned = 0;
    for (int a = 0; a < 3; ++a) spanned += e.hi[a] - e.lo[a] >= 0.75 * (box.hi[a] - box.lo[a]);
    if (spanned < 2) return false;
  }
  return true;
}

}  // namespace

Box node_box(const Frame& f, const std::array<std::uint32_t, 3>& o, std::uint32_t s) {
  // Boxes of nodes that reach beyond the grid extend its last spacing.
  auto coord = [&](int a, std::uint32_t i) {
    const std::uint32_t n = f.cells(a);
    if (i <= n) return f.plane(a, i);
    return f.plane(a, n) + (f.plane(a, n) - f.plane(a, n - 1)) * (i - n);
  };
  return {Vec3(coord(0, o[0]), coord(1, o[1]), coord(2, o[2])),
          Vec3(coord(0, o[0] + s), coord(1, o[1] + s), coord(2, o[2] + s))};
}

int octree_depth(const Frame& frame) {
  const std::uint32_t n = std::max({frame.cells(0), frame.cells(1), frame.cells(2)});
  int d = 0;
  while ((1u << d) < n) ++d;
  return std::max(d, 1);
}

Octree::Node Octree::root() const {
  Node n;
  n.level = 0;
  n.code = 0;
  n.index = levels_.empty() || levels_[0].code.empty() ? empty : 0;
  return n;
}

Octree::Node Octree::child(const Node& n, int octant) const {
  if (is_leaf(n)) return n;
  Node c;
  c.level = static_cast<std::uint8_t>(n.level + 1);
  c.code = (n.code << 3) | static_cast<std::uint64_t>(octant);
  const auto& codes = levels_[c.level].code;
  auto it = std::lower_bound(codes.begin(), codes.end(), c.code);
  c.index = (it != codes.end() && *it == c.code) ? static_cast<std::uint32_t>(it - codes.begin()) : empty;
  return c;
}

std::array<std::uint32_t, 3> Octree::origin(const Node& n) const {
  auto o = demorton(n.code);
  const int shift = depth_ - n.level;
  for (auto& v : o) v <<= shift;
  return o;
}

std::vector<Octree::Node> Octree::leaves() const {
  std::vector<Node> out;
  for (std::size_t l = 0; l < levels_.size(); ++l)
    for (std::size_t n = 0; n < levels_[l].code.size(); ++n)
      if (levels_[l].leaf[n]) out.push_back({static_cast<std::uint8_t>(l), static_cast<std::uint32_t>(n), levels_[l].code[n]});
  return out;
}

std::vector<std::size_t> Octree::leaves_per_level() const {
  std::vector<std::size_t> out(levels_.size());
  for (std::size_t l = 0; l < levels_.size(); ++l)
    out[l] = static_cast<std::size_t>(std::count(levels_[l].leaf.begin(), levels_[l].leaf.end(), 1));
  return out;
}

std::size_t Octree::node_count() const {
  std::size_t n = 0;
  for (const auto& l : levels_) n += l.code.size();
  return n;
}

std::size_t Octree::memory_bytes() const {
  std::size_t b = (positions_.capacity() + normals_.capacity()) * sizeof(Vec3) + errors_.capacity() * sizeof(double) +
                  qefs_.capacity() * sizeof(Qef);
  for (const auto& l : levels_)
    b += l.code.capacity() * 8 + l.leaf.capacity() + l.corner_case.capacity() + l.first_vertex.capacity() * 4;
  return b;
}

Octree build_octree(const HermiteGrid& grid, const OctreeOptions& options) {
  const Frame& frame = grid.frame();
  Octree tree;
  const int D = octree_depth(frame);
  tree.depth_ = D;
  tree.levels_.resize(D + 1);
  const double tol = options.error * frame.domain().diagonal();
  const double max_half = 0.5 * options.angle * M_PI / 180;
  const double max_rms = options.max_residual_cells * frame.min_spacing();
  const bool dmc = options.contouring == OctreeOptions::Contouring::dmc;

  // Grid-level cells: the four around every edge with a sign change or a crossing.
  std::vector<std::uint64_t> codes;
  // Cells around a sign change without a crossing (where the winding number closes a
  // hole, or a vote decided): no Hermite data tells a coarse leaf where the surface is
  // there, so they stay at the grid level.
  std::vector<std::uint64_t> no_data;
  auto cells_of = [](const SignEdge& e, std::vector<std::uint64_t>& out) {
    const int u = (e.axis + 1) % 3, v = (e.axis + 2) % 3;
    const std::uint32_t p[3] = {e.i, e.j, e.k};
    for (std::uint32_t du = 0; du < 2; ++du)
      for (std::uint32_t dv = 0; dv < 2; ++dv) {
        std::uint32_t c[3] = {p[0], p[1], p[2]};
        if ((du && c[u] == 0) || (dv && c[v] == 0)) continue;
        c[u] -= du;
        c[v] -= dv;
        out.push_back(morton(c[0], c[1], c[2]));
      }
  };
  {
    std::vector<SignEdge> edges = grid.sign_edges();
    for (const SignEdge& e : edges)
      if (grid.edge(e.axis, e.i, e.j, e.k).empty()) cells_of(e, no_data);
    std::sort(no_data.begin(), no_data.end());
    no_data.erase(std::unique(no_data.begin(), no_data.end()), no_data.end());
    const std::vector<SignEdge> cross = grid.crossing_edges();
    edges.insert(edges.end(), cross.begin(), cross.end());
    codes.reserve(4 * edges.size());
    for (const SignEdge& e : edges) cells_of(e, codes);
    tbb::parallel_sort(codes.begin(), codes.end());
    codes.erase(std::unique(codes.begin(), codes.end()), codes.end());
  }
  tree.levels_[D].code = codes;
  tree.levels_[D].leaf.assign(codes.size(), 1);
  // A grid cell whose corners describe several sheets (or a face two sheets touch)
  // cannot merge into one vertex.
  std::vector<std::uint8_t> mergeable(codes.size());
  tbb::parallel_for(std::size_t(0), codes.size(), [&](std::size_t n) {
    const int cc = grid.corner_case(demorton(codes[n]));
    mergeable[n] = (dmc || (detail::mc_table()[cc].polygons.size() <= 1 && !has_ambiguous_face(cc))) &&
                   !std::binary_search(no_data.begin(), no_data.end(), codes[n]);
  });

  // Merge level by level toward the root. A candidate is judged by the same crossings
  // its vertex will fit: every crossing in its closed box.
  // The vertices of coarse leaves, per level, sorted by Morton code.
  std::vector<std::vector<std::pair<std::uint64_t, CoarseVertex>>> coarse(D + 1);
  for (int L = D - 1; L >= 0; --L) {
    const auto& child_codes = tree.levels_[L + 1].code;
    const auto& child_leaf = tree.levels_[L + 1].leaf;
    std::vector<std::size_t> group;  // first child of each parent
    for (std::size_t n = 0; n < child_codes.size(); ++n)
      if (n == 0 || (child_codes[n] >> 3) != (child_codes[n - 1] >> 3)) group.push_back(n);
    group.push_back(child_codes.size());
    const std::size_t np = group.size() - 1;
    std::vector<std::uint64_t> parent_codes(np);
    std::vector<std::uint8_t> parent_leaf(np);
    std::vector<CoarseVertex> candidate(np);
    const std::uint32_t s = 1u << (D - L);
    tbb::enumerable_thread_specific<std::vector<std::pair<Vec3, Vec3>>> crossings;
    tbb::parallel_for(std::size_t(0), np, [&](std::size_t p) {
      parent_codes[p] = child_codes[group[p]] >> 3;
      bool leaf = L >= options.min_depth;
      for (std::size_t c = group[p]; c < group[p + 1] && leaf; ++c) leaf = child_leaf[c] && mergeable[c];
      if (!leaf) return;
      if (!options.split.empty() &&
          std::binary_search(options.split.begin(), options.split.end(), (std::uint64_t(L) << 58) | parent_codes[p]))
        return;
      const auto o = demorton(parent_codes[p]);
      const std::array<std::uint32_t, 3> origin{o[0] * s, o[1] * s, o[2] * s};
      const bool safe = topology_safe(grid, origin, s, grid.corner_case(origin, s));
      if (!dmc && !safe) return;
      Qef qef;
      Cone cone;
      Vec3 nsum = Vec3::Zero();
      std::vector<std::pair<Vec3, Vec3>>& seen = crossings.local();
      seen.clear();
      grid.for_each_crossing(origin, {origin[0] + s, origin[1] + s, origin[2] + s}, [&](const Vec3& x, const Vec3& n) {
        qef.add(x, n);
        cone.add(Cone{n, 0});
        nsum += n;
        if (dmc) seen.push_back({x, n});
      });
      CoarseVertex& cv = candidate[p];
      const Box box = node_box(frame, origin, s);
      const QefSolution sol = qef.solve(box, options.qef);
      const double rms = qef.empty() ? 0 : std::sqrt(sol.error / qef.count());
      // For DMC the vertex stands for the whole leaf: a sheet that only clips the node (its
      // fit leaves the box) would give the leaf's air the surface's state and bridge its
      // neighbours through it.
      const bool one_sheet = safe && !((cone.half > max_half && rms > tol) || rms > max_rms) &&
                             !(dmc && sol.on_boundary);
      if (!one_sheet && !(dmc && two_sheets(seen, box, max_half, max_rms, options.qef))) return;
      cv.point = sol.point;
      cv.normal = nsum.norm() > 0 ? Vec3(nsum.normalized()) : Vec3::Zero();
      cv.error = sol.error;
      parent_leaf[p] = 1;
    });
    for (std::size_t p = 0; p < np; ++p)
      if (parent_leaf[p]) coarse[L].push_back({parent_codes[p], candidate[p]});
    auto& lvl = tree.levels_[L];
    lvl.code = std::move(parent_codes);
    lvl.leaf = std::move(parent_leaf);
    mergeable.assign(np, 1);
  }

  // Keep only the nodes under internal nodes: walk down from the root.
  for (int L = 1; L <= D; ++L) {
    const auto& up = tree.levels_[L - 1];
    auto& lvl = tree.levels_[L];
    std::size_t out = 0, p = 0;
    for (std::size_t n = 0; n < lvl.code.size(); ++n) {
      const std::uint64_t pc = lvl.code[n] >> 3;
      while (p < up.code.size() && up.code[p] < pc) ++p;
      if (p < up.code.size() && up.code[p] == pc && !up.leaf[p]) {
        lvl.code[out] = lvl.code[n];
        lvl.leaf[out] = lvl.leaf[n];
        ++out;
      }
    }
    lvl.code.resize(out);
    lvl.leaf.resize(out);
  }

  // Leaf vertices: per surface component at the grid level, one per coarse leaf.
  const auto& table = detail::mc_table();
  for (int L = 0; L <= D; ++L) {
    auto& lvl = tree.levels_[L];
    const std::uint32_t s = 1u << (D - L);
    lvl.corner_case.assign(lvl.code.size(), 0);
    lvl.first_vertex.assign(lvl.code.size() + 1, 0);
    tbb::parallel_for(std::size_t(0), lvl.code.size(), [&](std::size_t n) {
      if (!lvl.leaf[n]) return;
      const auto o = demorton(lvl.code[n]);
      const std::array<std::uint32_t, 3> origin{o[0] * s, o[1] * s, o[2] * s};
      lvl.corner_case[n] = static_cast<std::uint8_t>(grid.corner_case(origin, s));
      lvl.first_vertex[n + 1] = L == D && !dmc ? std::max<std::uint32_t>(1, static_cast<std::uint32_t>(
                                                                        table[lvl.corner_case[n]].polygons.size()))
                                       : 1;
    });
  }
  // Counts sit at first_vertex[n + 1]; turn them into offsets over all levels.
  std::uint32_t total = 0;
  for (auto& lvl : tree.levels_) {
    for (std::size_t n = 0; n < lvl.code.size(); ++n) {
      const std::uint32_t count = lvl.first_vertex[n + 1];
      lvl.first_vertex[n] = total;
      total += count;
    }
    lvl.first_vertex.back() = total;
  }
  tree.positions_.assign(total, Vec3::Zero());
  tree.normals_.assign(total, Vec3::Zero());
  tree.errors_.assign(total, 0);
  tree.qefs_.assign(total, Qef());
  for (int L = 0; L <= D; ++L) {
    auto& lvl = tree.levels_[L];
    const std::uint32_t s = 1u << (D - L);
    tbb::parallel_for(std::size_t(0), lvl.code.size(), [&](std::size_t n) {
      if (!lvl.leaf[n]) return;
      const std::uint32_t first = lvl.first_vertex[n];
      const auto o = demorton(lvl.code[n]);
      const std::array<std::uint32_t, 3> origin{o[0] * s, o[1] * s, o[2] * s};
      if (L < D) {
        const auto& cl = coarse[L];
        const auto it = std::lower_bound(cl.begin(), cl.end(), lvl.code[n],
                                         [](const auto& e, std::uint64_t c) { return e.first < c; });
        tree.positions_[first] = it->second.point;
        tree.normals_[first] = it->second.normal;
        tree.errors_[first] = it->second.error;
        Vec3 nsum = Vec3::Zero();
        grid.accumulate_box(origin, {origin[0] + s, origin[1] + s, origin[2] + s}, tree.qefs_[first], nsum);
        return;
      }
      const Box box = node_box(frame, origin, s);
      const detail::McCase& mc = table[lvl.corner_case[n]];
      const std::size_t comps = mc.polygons.size() > 1 && !dmc ? mc.polygons.size() : 1;
      for (std::size_t comp = 0; comp < comps; ++comp) {
        Qef qef;
        Vec3 nsum = Vec3::Zero();
        if (comps == 1) {
          grid.accumulate_box(origin, {origin[0] + s, origin[1] + s, origin[2] + s}, qef, nsum);
        } else {
          for (std::uint8_t e : mc.polygons[comp]) grid.accumulate_cube_edge(origin, e, qef, nsum);
        }
        const QefSolution sol = qef.solve(box, options.qef);
        tree.positions_[first + comp] = sol.point;
        tree.normals_[first + comp] = nsum.norm() > 0 ? Vec3(nsum.normalized()) : Vec3::Zero();
        tree.errors_[first + comp] = sol.error;
        tree.qefs_[first + comp] = qef;
      }
    });
  }
  return tree;
}

}  // namespace octomesh
