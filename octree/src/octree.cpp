#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <atomic>
#include <functional>
#include <map>
#include <type_traits>
#include <cmath>

#include <Eigen/Eigenvalues>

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

/// A face whose inside corners lie on one diagonal: its neighbour sees two separate
/// segments there, which one vertex would pinch together.
bool has_ambiguous_face(int cc) { return detail::ambiguous_faces(cc) != 0; }

/// Whether a node's edge is crossed twice or more where finer corners can tell: its
/// crossings less a run of an even number of them within the perturbation of one of its
/// ends (a part's tip or face lying on a plane of the grid, cut off by the perturbation:
/// a sliver no corner sees, at any level, and whose crossings the edge of every child
/// there holds again, so no split shows it).
bool crossed_twice(const LazyHermite& g, int a, const std::array<std::uint32_t, 3>& q, std::uint32_t s) {
  std::span<const Crossing> on = g.segment(a, q, s);
  if (on.size() < 2) return false;
  const Frame& f = g.frame();
  const double d = f.perturbation();
  // The segment holds t in (lo + d, hi + d]: the runs in (lo + d, lo + 3d] and (hi - d, hi + d].
  const double lo = f.plane(a, q[a]), hi = f.plane(a, std::min(q[a] + s, f.cells(a)));
  std::size_t first = 0, last = on.size();
  while (first < last && on[first].t <= lo + 3 * d) ++first;
  if (first % 2) --first;
  while (last > first && on[last - 1].t > hi - d) --last;
  if ((on.size() - last) % 2) ++last;
  return last - first >= 2;
}

/// The input's corners within `margin` of a face of a node's box, in it or beside it (a
/// corner on a grid plane): the vertices of its triangles whose
/// faces there (in the node's list, unweighted normals) face all three ways, the least
/// eigenvalue of their normals' mean outer product at least 0.05 (a cube's corner 1/3; a
/// sharp edge's points 0; a scan's noise of 10 degrees under 0.02). At most `most`.
void corners_in(const LazyHermite& g, const Box& box, double margin, std::span<const std::uint32_t> triangles,
                std::vector<Vec3>& out, std::size_t most = 8) {
  out.clear();
  const Scene& scene = g.scene();
  const Box local{box.lo - scene.centre(), box.hi - scene.centre()};
  for (const std::uint32_t t : triangles)
    for (int c = 0; c < 3; ++c) {
      const Vec3 p = scene.local_vertex(t, c);
      if ((p.array() < local.lo.array() - margin).any() || (p.array() > local.hi.array() + margin).any()) continue;
      // Within the margin of a face of the box: a corner further in has all its faces'
      // pieces in the box, whose QEF holds it.
      if (!((p - local.lo).cwiseAbs().minCoeff() <= margin || (p - local.hi).cwiseAbs().minCoeff() <= margin)) continue;
      if (std::find(out.begin(), out.end(), p + scene.centre()) != out.end()) continue;
      const std::uint32_t index = scene.mesh().tri[3 * t + c];
      Eigen::Matrix3d m = Eigen::Matrix3d::Zero();
      int k = 0;
      Vec3 first = Vec3::Zero();
      bool spread = false;  // a normal more than 18 degrees from the first (else at most 0.048)
      for (const std::uint32_t u : triangles)
        for (int d = 0; d < 3; ++d)
          if (scene.mesh().tri[3 * u + d] == index) {
            const Vec3 n = scene.normal(u);
            if (!(n.allFinite() && n.squaredNorm() > 0.5)) continue;
            if (k == 0) first = n;
            spread = spread || n.dot(first) < 0.951;
            m += n * n.transpose(), ++k;
          }
      if (k < 3 || !spread) continue;
      const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(m / k, Eigen::EigenvaluesOnly);
      if (es.eigenvalues()[0] >= 0.05) {
        out.push_back(p + scene.centre());
        if (out.size() >= most) return;
      }
    }
}

/// Ju et al. 2002: one vertex can replace the node's children without changing the
/// topology when its corner signs give a single sheet and the signs at the middle of
/// every edge, face and of the cell agree with at least one of that element's corners.
template <class Source>
bool topology_safe(const Source& g, const std::array<std::uint32_t, 3>& o, std::uint32_t s, int cc) {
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
  // Children are contiguous in the next level, in octant order (finish() records where).
  const Level& up = levels_[n.level];
  const unsigned mask = up.child_mask[n.index];
  c.index = (mask >> octant) & 1u
                ? up.first_child[n.index] + static_cast<std::uint32_t>(__builtin_popcount(mask & ((1u << octant) - 1)))
                : empty;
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
    b += l.code.capacity() * 8 + l.leaf.capacity() + l.corner_case.capacity() + l.first_vertex.capacity() * 4 +
         l.first_child.capacity() * 4 + l.child_mask.capacity();
  for (const auto& l : decided_) b += l.code.capacity() * 8 + l.leaf.capacity();
  for (const auto& l : leaf_triangles_) b += l.code.capacity() * 8 + l.first.capacity() * 8 + l.triangles.capacity() * 4;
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
  const bool per_leaf = options.leaf_vertices == OctreeOptions::LeafVertices::per_leaf;

  // Grid-level cells: the four around every edge with a sign change or a crossing. A cell
  // is mergeable unless its corners describe several sheets (or a face two sheets touch)
  // or it lies around a sign change without a crossing (where the winding number closes a
  // hole, or a vote decided): no Hermite data tells a coarse leaf where the surface is
  // there. Keys: Morton code << 1 | mergeable.
  UninitializedVector<std::uint64_t> keys;
  {
    const std::vector<std::vector<std::uint64_t>> slabs = grid.surface_cells();
    std::vector<std::size_t> offset(slabs.size() + 1, 0);
    for (std::size_t k = 0; k < slabs.size(); ++k) offset[k + 1] = offset[k] + slabs[k].size();
    keys.resize(offset.back());
    tbb::parallel_for(std::size_t(0), slabs.size(), [&](std::size_t k) {
      for (std::size_t n = 0; n < slabs[k].size(); ++n) {
        const std::uint64_t c = slabs[k][n];
        const auto i = static_cast<std::uint32_t>((c >> 1) & 0x3FFFFF), j = static_cast<std::uint32_t>(c >> 23);
        const int cc = grid.corner_case({i, j, static_cast<std::uint32_t>(k)});
        const bool mergeable =
            (per_leaf || (detail::mc_table()[cc].polygons.size() <= 1 && !has_ambiguous_face(cc))) && !(c & 1);
        keys[offset[k] + n] = morton(i, j, static_cast<std::uint32_t>(k)) << 1 | std::uint64_t(mergeable);
      }
    });
  }
  tbb::parallel_sort(keys.begin(), keys.end());
  std::vector<std::uint8_t> mergeable(keys.size());
  tbb::parallel_for(std::size_t(0), keys.size(), [&](std::size_t n) {
    mergeable[n] = keys[n] & 1;
    keys[n] >>= 1;
  });
  tree.levels_[D].code = std::move(keys);  // in place: no second array of the finest level
  tree.levels_[D].leaf.assign(tree.levels_[D].code.size(), 1);

  // Every level's nodes: the parents of the level below, with the range of their children.
  std::vector<std::vector<std::uint32_t>> first_child(D);
  for (int L = D - 1; L >= 0; --L) {
    const auto& below = tree.levels_[L + 1].code;
    auto& codes = tree.levels_[L].code;
    auto& first = first_child[L];
    for (std::size_t n = 0; n < below.size(); ++n)
      if (n == 0 || (below[n] >> 3) != (below[n - 1] >> 3)) {
        codes.push_back(below[n] >> 3);
        first.push_back(static_cast<std::uint32_t>(n));
      }
    first.push_back(static_cast<std::uint32_t>(below.size()));
    tree.levels_[L].leaf.assign(codes.size(), 0);
  }

  // Merge toward the root. A candidate is judged by the same crossings its vertex will
  // fit: every crossing on a grid edge in its closed box. Those are the crossings of its
  // half-open box [o, o + s)^3 (edges starting there: the sum over its children, each
  // grid edge owned by the cell at its start) and of the edges on its three upper faces.
  struct Summary {
    Qef qef;
    Cone cone;
    Vec3 nsum = Vec3::Zero();
    bool leaf = false;  // a leaf that may merge into its parent
    void add(const Vec3& x, const Vec3& n) {
      qef.add(x, n);
      cone.add(Cone{n, 0});
      nsum += n;
    }
    void add(const Summary& o) {
      qef.merge(o.qef);
      cone.add(o.cone);
      nsum += o.nsum;
    }
  };
  const double d = frame.perturbation();
  // Calls f(point, normal) for the crossings on the grid edges of the closed box of
  // vertices o..o+s that lie on its three upper faces.
  auto for_each_rim_crossing = [&](const std::array<std::uint32_t, 3>& o, std::uint32_t s, auto&& f) {
    for (int axis = 0; axis < 3; ++axis) {
      const int au = (axis + 1) % 3, av = (axis + 2) % 3;
      if (o[axis] >= frame.cells(axis)) continue;
      const double from = frame.plane(axis, o[axis]) + d;
      const double to = frame.plane(axis, std::min(o[axis] + s, frame.cells(axis))) + d;
      const std::uint32_t u_end = std::min(o[au] + s, frame.plane_count(au) - 1);
      const std::uint32_t v_end = std::min(o[av] + s, frame.plane_count(av) - 1);
      for (std::uint32_t v = o[av]; v <= v_end; ++v) {
        const bool whole_row = v == o[av] + s;
        for (std::uint32_t u = whole_row ? o[au] : o[au] + s; u <= u_end; ++u) {
          const std::span<const Crossing> all = grid.line(axis, u, v);
          if (all.empty() || all.back().t <= from) continue;
          const auto first = std::upper_bound(all.begin(), all.end(), from,
                                              [](double x, const Crossing& c) { return x < c.t; });
          for (auto c = first; c != all.end() && c->t <= to; ++c)
            f(grid.point(axis, u, v, *c), Vec3(c->n[0], c->n[1], c->n[2]));
        }
      }
    }
  };
  // A grid cell: the crossings on the three edges from its lowest vertex.
  auto cell_summary = [&](std::size_t n) {
    Summary sum;
    sum.leaf = mergeable[n] != 0;
    if (!sum.leaf) return sum;
    const auto p = demorton(tree.levels_[D].code[n]);
    for (int axis = 0; axis < 3; ++axis) {
      const int au = (axis + 1) % 3, av = (axis + 2) % 3;
      if (p[axis] >= frame.cells(axis) || p[au] >= frame.plane_count(au) || p[av] >= frame.plane_count(av)) continue;
      for (const Crossing& c : grid.edge(axis, p[0], p[1], p[2]))
        sum.add(grid.point(axis, p[au], p[av], c), Vec3(c.n[0], c.n[1], c.n[2]));
    }
    return sum;
  };
  // Decides whether node n of level L (children all mergeable leaves, their half-open sums
  // in `sum`) is a leaf; returns its own half-open summary.
  auto decide = [&](int L, std::size_t n, Summary sum, std::vector<std::pair<Vec3, Vec3>>& seen) {
    sum.leaf = false;
    const std::uint64_t code = tree.levels_[L].code[n];
    if (L < options.min_depth) return sum;
    if (!options.split.empty() &&
        std::binary_search(options.split.begin(), options.split.end(), (std::uint64_t(L) << 58) | code))
      return sum;
    const std::uint32_t s = 1u << (D - L);
    const auto o = demorton(code);
    const std::array<std::uint32_t, 3> origin{o[0] * s, o[1] * s, o[2] * s};
    const bool safe = topology_safe(grid, origin, s, grid.corner_case(origin, s));
    if (!per_leaf && !safe) return sum;
    Summary closed = sum;
    for_each_rim_crossing(origin, s, [&](const Vec3& x, const Vec3& nn) { closed.add(x, nn); });
    const Box box = node_box(frame, origin, s);
    const QefSolution sol = closed.qef.solve(box, options.qef);
    const double rms = closed.qef.empty() ? 0 : std::sqrt(sol.error / closed.qef.count());
    // With a vertex per leaf it stands for the whole leaf: a sheet that only clips the node (its
    // fit leaves the box) would give the leaf's air the surface's state and bridge its
    // neighbours through it.
    bool fits = !((closed.cone.half > max_half && rms > tol) || rms > max_rms);
    if (options.tolerance > 0 && safe) {
      // The tolerance rule (an offset's): every crossing's tangent plane within the
      // tolerance of the vertex the leaf will have.
      const Vec3 v = options.place ? options.place(sol.point, box) : sol.point;
      fits = true;
      grid.for_each_crossing(origin, {origin[0] + s, origin[1] + s, origin[2] + s}, [&](const Vec3& x, const Vec3& nn) {
        fits = fits && std::abs(nn.dot(v - x)) <= options.tolerance;
      });
    }
    const bool one_sheet = safe && fits && !(per_leaf && sol.on_boundary);
    if (!one_sheet) {
      if (!per_leaf) return sum;
      seen.clear();
      grid.for_each_crossing(origin, {origin[0] + s, origin[1] + s, origin[2] + s},
                             [&](const Vec3& x, const Vec3& nn) { seen.push_back({x, nn}); });
      if (!two_sheets(seen, box, max_half, max_rms, options.qef)) return sum;
    }
    tree.levels_[L].leaf[n] = 1;
    sum.leaf = true;
    return sum;
  };
  // Below level `top`, each node's subtree is decided depth first by one task; above it,
  // level by level from the stored summaries.
  int top = 0;
  while (top < D && tree.levels_[top].code.size() < 256) ++top;
  std::function<Summary(int, std::size_t, std::vector<std::pair<Vec3, Vec3>>&)> visit =
      [&](int L, std::size_t n, std::vector<std::pair<Vec3, Vec3>>& seen) -> Summary {
    if (L == D) return cell_summary(n);
    Summary sum;
    bool all = true;
    for (std::uint32_t c = first_child[L][n]; c < first_child[L][n + 1]; ++c) {
      const Summary child = visit(L + 1, c, seen);
      all = all && child.leaf;
      if (all) sum.add(child);
    }
    if (!all) return Summary{};
    return decide(L, n, std::move(sum), seen);
  };
  std::vector<Summary> above(tree.levels_[top].code.size());
  tbb::enumerable_thread_specific<std::vector<std::pair<Vec3, Vec3>>> crossings;
  std::atomic<std::size_t> subtrees{0};
  tbb::parallel_for(std::size_t(0), above.size(), [&](std::size_t n) {
    above[n] = visit(top, n, crossings.local());
    if (options.tick) options.tick(++subtrees, above.size());
  });
  for (int L = top - 1; L >= 0; --L) {
    std::vector<Summary> level(tree.levels_[L].code.size());
    for (std::size_t n = 0; n < level.size(); ++n) {
      bool all = true;
      for (std::uint32_t c = first_child[L][n]; c < first_child[L][n + 1] && all; ++c) {
        all = above[c].leaf;
        if (all) level[n].add(above[c]);
      }
      level[n] = all ? decide(L, n, std::move(level[n]), crossings.local()) : Summary{};
    }
    above = std::move(level);
  }
  std::vector<std::uint8_t>().swap(mergeable);

  tree.decided_ = std::move(tree.levels_);
  tree.finish(grid, options);
  return tree;
}

template <class Source>
void Octree::finish(const Source& grid, const OctreeOptions& options) {
  const Frame& frame = grid.frame();
  const int D = depth_;
  const bool per_leaf = options.leaf_vertices == OctreeOptions::LeafVertices::per_leaf;
  // The previous tree's vertices (split_leaves): its leaves that stay keep them.
  std::vector<Level> old_levels = std::move(levels_);
  std::vector<Vec3> old_positions = std::move(positions_), old_normals = std::move(normals_);
  std::vector<double> old_errors = std::move(errors_);
  std::vector<Qef> old_qefs = std::move(qefs_);
  // Keep only the nodes under internal nodes: walk down from the root.
  levels_.assign(D + 1, Level{});
  levels_[0].code = decided_[0].code;
  levels_[0].leaf = decided_[0].leaf;
  for (int L = 1; L <= D; ++L) {
    const auto& up = levels_[L - 1];
    const auto& all = decided_[L];
    auto& lvl = levels_[L];
    std::size_t p = 0;
    for (std::size_t n = 0; n < all.code.size(); ++n) {
      const std::uint64_t pc = all.code[n] >> 3;
      while (p < up.code.size() && up.code[p] < pc) ++p;
      if (p < up.code.size() && up.code[p] == pc && !up.leaf[p]) {
        lvl.code.push_back(all.code[n]);
        lvl.leaf.push_back(all.leaf[n]);
      }
    }
  }
  // Where the children of each internal node start in the next level, and which exist.
  for (int L = 0; L < D; ++L) {
    auto& up = levels_[L];
    const auto& below = levels_[L + 1].code;
    up.first_child.assign(up.code.size(), 0);
    up.child_mask.assign(up.code.size(), 0);
    std::size_t c = 0;
    for (std::size_t n = 0; n < up.code.size(); ++n) {
      while (c < below.size() && (below[c] >> 3) < up.code[n]) ++c;
      up.first_child[n] = static_cast<std::uint32_t>(c);
      for (; c < below.size() && (below[c] >> 3) == up.code[n]; ++c) up.child_mask[n] |= std::uint8_t(1u << (below[c] & 7));
    }
  }
  // Leaf vertices: per surface component at the grid level, one per coarse leaf.
  // Leaves the previous tree had too (split_leaves) keep their corner case and vertices.
  const auto& table = detail::mc_table();
  std::vector<std::vector<std::uint32_t>> kept(D + 1);  // per level: the leaf's index in the old tree, or empty
  for (int L = 0; L <= D; ++L) {
    auto& lvl = levels_[L];
    const std::uint32_t s = 1u << (D - L);
    lvl.corner_case.assign(lvl.code.size(), 0);
    lvl.first_vertex.assign(lvl.code.size() + 1, 0);
    kept[L].assign(lvl.code.size(), empty);
    tbb::parallel_for(std::size_t(0), lvl.code.size(), [&](std::size_t n) {
      if (!lvl.leaf[n]) return;
      if (static_cast<std::size_t>(L) < old_levels.size()) {
        const Level& was = old_levels[L];
        const auto it = std::lower_bound(was.code.begin(), was.code.end(), lvl.code[n]);
        const auto m = static_cast<std::size_t>(it - was.code.begin());
        if (it != was.code.end() && *it == lvl.code[n] && was.leaf[m]) {
          kept[L][n] = static_cast<std::uint32_t>(m);
          lvl.corner_case[n] = was.corner_case[m];
          lvl.first_vertex[n + 1] = was.first_vertex[m + 1] - was.first_vertex[m];
          return;
        }
      }
      const auto o = demorton(lvl.code[n]);
      const std::array<std::uint32_t, 3> origin{o[0] * s, o[1] * s, o[2] * s};
      lvl.corner_case[n] = static_cast<std::uint8_t>(grid.corner_case(origin, s));
      const bool per_polygon = L == D && !per_leaf;  // grid cells: a vertex per polygon
      const std::size_t polygons = per_polygon ? grid.dc_cell_case(origin, lvl.corner_case[n]).polygons.size() : 1;
      lvl.first_vertex[n + 1] = static_cast<std::uint32_t>(std::max<std::size_t>(1, polygons));
    });
  }
  // Counts sit at first_vertex[n + 1]; turn them into offsets over all levels.
  std::uint32_t total = 0;
  for (auto& lvl : levels_) {
    for (std::size_t n = 0; n < lvl.code.size(); ++n) {
      const std::uint32_t count = lvl.first_vertex[n + 1];
      lvl.first_vertex[n] = total;
      total += count;
    }
    lvl.first_vertex.back() = total;
  }
  positions_.assign(total, Vec3::Zero());
  normals_.assign(total, Vec3::Zero());
  errors_.assign(total, 0);
  qefs_.assign(total, Qef());
  // The new leaves' triangle lists from grow() (top-down), by code: several grow() calls
  // (split_leaves) may have added to a level.
  std::vector<std::vector<std::uint32_t>> by_code(leaf_triangles_.size());
  for (std::size_t L = 0; L < leaf_triangles_.size(); ++L) {
    const auto& lt = leaf_triangles_[L];
    by_code[L].resize(lt.code.size());
    for (std::uint32_t i = 0; i < by_code[L].size(); ++i) by_code[L][i] = i;
    std::stable_sort(by_code[L].begin(), by_code[L].end(), [&](std::uint32_t a, std::uint32_t b) { return lt.code[a] < lt.code[b]; });
  }
  auto listed = [&](int L, std::uint64_t code, std::span<const std::uint32_t>& out) {
    if (static_cast<std::size_t>(L) >= by_code.size()) return false;
    const auto& lt = leaf_triangles_[L];
    const auto& idx = by_code[L];
    const auto it = std::lower_bound(idx.begin(), idx.end(), code, [&](std::uint32_t i, std::uint64_t c) { return lt.code[i] < c; });
    if (it == idx.end() || lt.code[*it] != code) return false;
    out = std::span<const std::uint32_t>(lt.triangles.data() + lt.first[*it], lt.first[*it + 1] - lt.first[*it]);
    return true;
  };
  for (int L = 0; L <= D; ++L) {
    auto& lvl = levels_[L];
    const std::uint32_t s = 1u << (D - L);
    tbb::parallel_for(std::size_t(0), lvl.code.size(), [&](std::size_t n) {
      if (!lvl.leaf[n]) return;
      const std::uint32_t first = lvl.first_vertex[n];
      if (kept[L][n] != empty) {
        const Level& was = old_levels[L];
        const std::uint32_t m = kept[L][n];
        for (std::uint32_t v = was.first_vertex[m], w = first; v < was.first_vertex[m + 1]; ++v, ++w) {
          positions_[w] = old_positions[v];
          normals_[w] = old_normals[v];
          errors_[w] = old_errors[v];
          qefs_[w] = old_qefs[v];
        }
        return;
      }
      const auto o = demorton(lvl.code[n]);
      const std::array<std::uint32_t, 3> origin{o[0] * s, o[1] * s, o[2] * s};
      const Box box = node_box(frame, origin, s);
      const detail::McCase& mc =
          L == D && !per_leaf ? grid.dc_cell_case(origin, lvl.corner_case[n]) : table[lvl.corner_case[n]];
      const std::size_t comps = mc.polygons.size() > 1 && !per_leaf ? mc.polygons.size() : 1;
      for (std::size_t comp = 0; comp < comps; ++comp) {
        Qef qef;
        Vec3 nsum = Vec3::Zero();
        if (comps == 1) {
          std::span<const std::uint32_t> triangles;
          if constexpr (std::is_same_v<Source, LazyHermite>) {
            if (listed(L, lvl.code[n], triangles))
              grid.accumulate_leaf(origin, s, triangles, qef, nsum);
            else
              grid.accumulate_leaf(origin, s, qef, nsum);
          } else {
            grid.accumulate_leaf(origin, s, qef, nsum);
          }
        } else {
          for (std::uint8_t e : mc.polygons[comp]) grid.accumulate_cube_edge(origin, e, qef, nsum);
        }
        const QefSolution sol = qef.solve(box, options.qef);
        positions_[first + comp] = options.place ? options.place(sol.point, box) : sol.point;
        normals_[first + comp] = nsum.norm() > 0 ? Vec3(nsum.normalized()) : Vec3::Zero();
        errors_[first + comp] = sol.error;
        qefs_[first + comp] = qef;
      }
    });
  }
  leaf_triangles_.assign(leaf_triangles_.size(), LeafTriangles{});
}

template <class Source>
std::size_t Octree::split_leaves(const Source& grid, const OctreeOptions& options,
                                 const std::vector<std::uint64_t>& keys, const std::vector<std::uint8_t>& levels) {
  constexpr std::uint64_t code_bits = (std::uint64_t(1) << 58) - 1;
  std::size_t split = 0;
  if constexpr (std::is_same_v<Source, LazyHermite>) {
    // Top-down: the named leaves become internal and their children are decided afresh,
    // forced to split `levels` levels down.
    std::vector<std::vector<Candidate>> per_level(decided_.size());
    for (std::size_t i = 0; i < keys.size(); ++i) {
      const auto L = static_cast<std::size_t>(keys[i] >> 58);
      const std::uint64_t code = keys[i] & code_bits;
      if (L + 1 >= decided_.size()) continue;
      auto& codes = decided_[L].code;
      const auto it = std::lower_bound(codes.begin(), codes.end(), code);
      if (it == codes.end() || *it != code || !decided_[L].leaf[it - codes.begin()]) continue;
      decided_[L].leaf[it - codes.begin()] = 0;
      ++split;
      const int deep = levels.empty() ? 1 : std::max<int>(1, levels[i]);
      for (std::uint64_t o = 0; o < 8; ++o)
        per_level[L + 1].push_back({code << 3 | o, static_cast<std::uint8_t>(std::min<std::size_t>(L + deep, 255))});
    }
    for (std::size_t L = 0; L < per_level.size(); ++L)
      if (!per_level[L].empty()) grow(grid, options, static_cast<int>(L), std::move(per_level[L]), false);
    if (split) finish(grid, options);
    return split;
  }
  std::vector<std::uint64_t> now, next;
  for (std::size_t i = 0; i < keys.size(); ++i) {
    const auto L0 = static_cast<std::size_t>(keys[i] >> 58);
    now.assign(1, keys[i] & code_bits);
    const int deep = levels.empty() ? 1 : std::max<int>(1, levels[i]);
    for (std::size_t L = L0; L < L0 + deep && L + 1 < decided_.size() && !now.empty(); ++L) {
      next.clear();
      for (const std::uint64_t code : now) {
        const auto& codes = decided_[L].code;
        const auto it = std::lower_bound(codes.begin(), codes.end(), code);
        if (it == codes.end() || *it != code) continue;
        std::uint8_t& leaf = decided_[L].leaf[it - codes.begin()];
        // Only the named leaf counts; below it, the children it had.
        if (L == L0 && !leaf) break;
        split += L == L0;
        leaf = 0;
        for (std::uint64_t o = 0; o < 8; ++o) next.push_back(code << 3 | o);
      }
      now.swap(next);
    }
  }
  if (split) finish(grid, options);
  return split;
}

Octree::Node Octree::leaf_of_vertex(std::uint32_t vertex) const {
  for (std::size_t L = 0; L < levels_.size(); ++L) {
    const auto& fv = levels_[L].first_vertex;
    if (fv.empty() || vertex >= fv.back() || vertex < fv.front()) continue;
    const auto n = static_cast<std::uint32_t>(std::upper_bound(fv.begin(), fv.end(), vertex) - fv.begin() - 1);
    return {static_cast<std::uint8_t>(L), n, levels_[L].code[n]};
  }
  return {};
}

void Octree::grow(const LazyHermite& grid, const OctreeOptions& options, int level, std::vector<Candidate> candidates,
                  bool budget, int cut_level, std::vector<Candidate>* cut) {
  const Frame& frame = grid.frame();
  const int D = depth_;
  const int target = std::max(0, D - options.fine_levels);  // the level of the target cell
  const int budget_level = octree_brick_levels(frame, options);
  const double cell = frame.min_spacing() * double(1u << std::min(options.fine_levels, 30));
  const double tol = options.tolerance > 0 ? options.tolerance : options.max_residual_cells * cell;
  // hidden: splits only for surface its corners cannot see (budgeted below the target).
  enum State : std::uint8_t { absent, leaf, split, hidden };
  struct Scratch {
    std::vector<SurfacePiece> pieces;
    std::vector<Vec3> corners;
  };
  tbb::enumerable_thread_specific<Scratch> scratch;
  // The candidates' triangle lists: candidate n's are pool[first[n]] … pool[first[n + 1]].
  std::vector<std::uint32_t> pool;
  std::vector<std::size_t> first;
  {
    std::vector<std::vector<std::uint32_t>> lists(candidates.size());
    tbb::parallel_for(std::size_t(0), candidates.size(), [&](std::size_t n) {
      const std::uint32_t s = 1u << (D - level);
      const auto p = demorton(candidates[n].code);
      grid.meeting({p[0] * s, p[1] * s, p[2] * s}, s, lists[n]);
    });
    first.assign(1, 0);
    for (const auto& l : lists) first.push_back(first.back() + l.size());
    pool.reserve(first.back());
    for (const auto& l : lists) pool.insert(pool.end(), l.begin(), l.end());
  }
  std::atomic<std::size_t> blind{0};  // grid-level leaves whose corners cannot see the input in them
  // Per candidate: 1, input its corners cannot see (they all agree); 2, so left a leaf by
  // the fine budget (it cannot show it).
  std::vector<std::uint8_t> unresolved;
  // An input corner in the box (or within twice the perturbation of it: one on a grid
  // vertex lies in none of the boxes around it) that every piece's plane passes within the
  // tolerance of, farther than the tolerance from the vertex v: the pieces' QEF has too
  // low a rank to hold the corner (the leaves around a corner on a grid vertex each hold
  // some of its faces: a pyramid's apex was 0.65 cells off), and its vertex went to the
  // mass point instead.
  const double corner_margin = 2 * frame.perturbation();
  // Whether a piece's plane passes farther than the tolerance from x.
  auto off_plane = [&](const SurfacePiece& piece, const Vec3& x) { return std::abs(piece.normal.dot(x - piece.centroid)) > tol; };
  // The vertex the pieces' QEF gives in the box.
  auto pieces_vertex = [&](const std::vector<SurfacePiece>& pieces, const Box& box) {
    Qef qef;
    Vec3 normal_sum = Vec3::Zero();
    LazyHermite::add_pieces(pieces, box, qef, normal_sum);
    return qef.solve(box, options.qef).point;
  };
  auto cuts_corner = [&](const Vec3& v, const std::vector<SurfacePiece>& pieces, const std::vector<Vec3>& corners) {
    return std::any_of(corners.begin(), corners.end(), [&](const Vec3& p) {
      return (p - v).norm() > tol &&
             std::none_of(pieces.begin(), pieces.end(), [&](const SurfacePiece& piece) { return off_plane(piece, p); });
    });
  };
  auto decide = [&](int L, std::size_t n, const Candidate& c) -> State {
    Scratch& sc = scratch.local();
    const std::uint32_t s = 1u << (D - L);
    const auto p = demorton(c.code);
    const std::array<std::uint32_t, 3> o{p[0] * s, p[1] * s, p[2] * s};
    const std::span<const std::uint32_t> triangles(pool.data() + first[n], first[n + 1] - first[n]);
    const int cc = grid.corner_case(o, s);
    if (cc == 0 || cc == 255) {
      // One sign at every corner: empty unless input reaches into the box (a part its
      // corners cannot see: a thin wall, a blade, a small part), which splits it.
      if (grid.thickened(o, s)) {
        // Near a thickening or a carving, whose surface lies off the input: the input's
        // triangles in the box no longer say whether surface passes through it (it may
        // pass through its faces between its corners, where finer leaves beside it need
        // its vertex), so the node splits down to the target cell and is a leaf there,
        // unless the input is in it and the slab (every corner outside, near a
        // thickening) or the carved gap (every corner inside, near a carving) may pass
        // through it unseen: hidden. Input inside a slab or a carved gap is no surface.
        if (L < target) return split;
        if ((cc == 255 && !grid.near_carving(o, s)) || (cc == 0 && !grid.near_thickening(o, s)) ||
            !grid.holds_input(o, s, triangles))
          return leaf;
      } else if (!grid.holds_input(o, s, triangles)) {
        return absent;
      }
      // A part every corner sees outside (a solid thinner than the node), or a gap every
      // corner sees inside: unresolved where the fine budget stops it
      // (Octree::unresolved_triangles). At the finest level it is not: a sharp edge or a
      // tip passes there (a sixteenth of a cell at most lost).
      unresolved[n] = 1;
      if (L < D) return hidden;
      blind.fetch_add(1, std::memory_order_relaxed);
      return leaf;
    }
    if (L >= D) {
      if (detail::each_edge(o, s, [&](int a, const std::array<std::uint32_t, 3>& q) { return grid.segment(a, q, s).size() >= 2; }))
        blind.fetch_add(1, std::memory_order_relaxed);
      return leaf;
    }
    if (L < c.forced_until || L < options.min_depth) return split;
    if (!options.split.empty() &&
        std::binary_search(options.split.begin(), options.split.end(), (std::uint64_t(L) << 58) | c.code))
      return split;
    // An edge crossed twice or more: its ends' signs do not show the surface there.
    if (detail::each_edge(o, s, [&](int a, const std::array<std::uint32_t, 3>& q) { return crossed_twice(grid, a, q, s); }))
      return topology_safe(grid, o, s, cc) ? hidden : split;
    if (!topology_safe(grid, o, s, cc)) return split;
    constexpr std::size_t kept_pieces = 4096;
    if (L >= target) {
      if (triangles.size() <= kept_pieces && !grid.thickened(o, s)) {
        const Box box = grid.box(o, s);
        corners_in(grid, box, corner_margin, triangles, sc.corners);
        if (!sc.corners.empty()) {
          grid.pieces(o, s, triangles, sc.pieces);
          if (!sc.pieces.empty() && cuts_corner(pieces_vertex(sc.pieces, box), sc.pieces, sc.corners)) return split;
        }
      }
      return leaf;
    }
    // A thickening's surface is seen by its crossings, at the target cell.
    if (grid.thickened(o, s)) return split;
    // Above the target cell: the input's pieces in the box must fit one vertex.
    if (grid.winding()) {
      // Open input: a hole's rim (input pieces and the surface that closes the hole)
      // splits down to the target cell, where the closure's crossings are as good as at
      // the grid's.
      grid.pieces(o, s, triangles, sc.pieces);
      if (sc.pieces.empty()) return leaf;
      if (grid.holds_rim(o, s, sc.pieces) || grid.holds_closure(o, s)) return split;
    }
    // The pieces fit a QEF, then are measured against its vertex. A short list's pieces
    // are kept for that; a long one's (near the root: the whole input) are found again
    // rather than stored, stopping at the first that is too far.
    const Box box = grid.box(o, s);
    const bool keep = triangles.size() <= kept_pieces;
    if (keep && !grid.winding()) grid.pieces(o, s, triangles, sc.pieces);
    if (keep) {
      if (sc.pieces.empty()) return leaf;
      const Vec3 v = pieces_vertex(sc.pieces, box);
      for (const SurfacePiece& piece : sc.pieces)
        if (off_plane(piece, v)) return split;
      corners_in(grid, box, corner_margin, triangles, sc.corners);
      return cuts_corner(v, sc.pieces, sc.corners) ? split : leaf;
    }
    Qef qef;
    Vec3 normal_sum = Vec3::Zero();
    bool far = false;
    bool any = false;
    grid.each_piece(o, s, triangles, [&](const SurfacePiece& piece) {
      LazyHermite::add_piece(piece, box, qef, normal_sum);
      any = true;
      return false;
    });
    if (!any) return leaf;
    const Vec3 v = qef.solve(box, options.qef).point;
    grid.each_piece(o, s, triangles,
                    [&](const SurfacePiece& piece) { return far = off_plane(piece, v); });
    return far ? split : leaf;
  };
  if (decided_.size() < static_cast<std::size_t>(D + 1)) decided_.resize(D + 1);
  if (leaf_triangles_.size() < static_cast<std::size_t>(D + 1)) leaf_triangles_.resize(D + 1);
  for (int L = level; L <= D && !candidates.empty(); ++L) {
    if (cut && L == cut_level) {
      // The bricks: this level's candidates, kept where they may hold surface.
      for (std::size_t n = 0; n < candidates.size(); ++n) {
        const std::uint32_t s = 1u << (D - L);
        const auto p = demorton(candidates[n].code);
        const int cc = grid.corner_case({p[0] * s, p[1] * s, p[2] * s}, s);
        if (first[n + 1] > first[n] || (cc != 0 && cc != 255)) cut->push_back(candidates[n]);
      }
      sort_unresolved();
      return;
    }
    if (options.memory_check) {
      // Before the level: each candidate a leaf (its codes, its vertex, QEF and the arrays
      // finish() gives it, then the output's share), the lines in proportion to the nodes.
      std::size_t nodes = 0;
      for (const Level& l : decided_) nodes += l.code.size();
      constexpr double leaf_bytes = sizeof(Qef) + 2 * sizeof(Vec3) + sizeof(double) + 32 + 120;
      const double more = static_cast<double>(candidates.size());
      // The triangle lists: this level's, as many for the next (and a mask byte each).
      options.memory_check(more * leaf_bytes +
                           static_cast<double>(grid.memory_bytes()) * more / static_cast<double>(std::max<std::size_t>(nodes, 1)) +
                           static_cast<double>(pool.size()) * (2 * sizeof(std::uint32_t) + 1));
    }
    std::vector<std::uint8_t> state(candidates.size());
    unresolved.assign(candidates.size(), 0);
    tbb::parallel_for(std::size_t(0), candidates.size(), [&](std::size_t n) { state[n] = decide(L, n, candidates[n]); });
    build_stats_.blind_cells += blind.exchange(0);
    if (L >= target) {
      // The budget per region (a node at budget_level): its nodes at the target level and
      // below, against its hidden splits at this level (8 children each). Each region's
      // decision is its own, so a build cut into bricks no deeper than that level decides
      // as one process does. Candidates come in code order: a region's are contiguous.
      const int shift = 3 * (L - budget_level);
      for (std::size_t n = 0; n < state.size();) {
        const std::uint64_t region = candidates[n].code >> shift;
        std::size_t end = n, kept = 0, hidden_splits = 0;
        for (; end < state.size() && candidates[end].code >> shift == region; ++end) {
          kept += state[end] != absent;
          hidden_splits += state[end] == hidden;
        }
        Region& r = regions_[region];
        if (L == target) r.target += kept, build_stats_.target_nodes += kept;
        else r.fine += kept, build_stats_.fine_nodes += kept;
        if (budget && hidden_splits > 0 && r.stopped < 0 &&
            static_cast<double>(r.fine + 8 * hidden_splits) > options.fine_budget * static_cast<double>(r.target)) {
          r.stopped = L;
          ++build_stats_.stopped_regions;
          if (build_stats_.stopped_level < 0 || L < build_stats_.stopped_level) build_stats_.stopped_level = L;
        }
        // Over the budget (at this level or above): not split for what the corners cannot
        // see; the node is a leaf with one vertex (the part its corners cannot see is
        // lost, and reported as such by the coverage check). Also a node whose corners
        // agree: it holds input, and finer leaves beside it can have sign changes on edges
        // along its faces, whose quads need its vertex (dropped, it left holes: a plate a
        // tenth of a cell thick came out open). Below, only what one vertex per leaf needs
        // splits.
        if (r.stopped >= 0 && L >= r.stopped)
          for (std::size_t k = n; k < end; ++k)
            if (state[k] == hidden) {
              state[k] = leaf;
              unresolved[k] = unresolved[k] == 1 ? 2 : 0;
              ++build_stats_.stopped_nodes;
            }
        n = end;
      }
    }
    for (std::uint8_t& st : state)
      if (st == hidden) st = split;
    std::vector<Candidate> next;
    Level& lvl = decided_[L];
    std::vector<std::pair<std::uint64_t, std::uint8_t>> added;
    LeafTriangles& leaf_lists = leaf_triangles_[L];
    for (std::size_t n = 0; n < candidates.size(); ++n) {
      if (state[n] == absent) continue;
      added.push_back({candidates[n].code, state[n] == leaf});
      if (state[n] == split)
        for (std::uint64_t oct = 0; oct < 8; ++oct) next.push_back({candidates[n].code << 3 | oct, candidates[n].forced_until});
      if (state[n] == leaf) {
        leaf_lists.code.push_back(candidates[n].code);
        leaf_lists.triangles.insert(leaf_lists.triangles.end(), pool.begin() + first[n], pool.begin() + first[n + 1]);
        leaf_lists.first.push_back(leaf_lists.triangles.size());
        if (budget && unresolved[n] == 2) {
          // The triangles with a piece in the box (the list holds those whose bounds meet it).
          const std::uint32_t s = 1u << (D - L);
          const auto p = demorton(candidates[n].code);
          const Box b = grid.box({p[0] * s, p[1] * s, p[2] * s}, s);
          const Vec3 lo = b.lo - frame.centre(), hi = b.hi - frame.centre();
          SurfacePiece piece;
          for (std::size_t i = first[n]; i < first[n + 1]; ++i)
            if (grid.piece_of(pool[i], lo, hi, piece)) unresolved_triangles_.push_back(pool[i]);
        }
      }
    }
    // The children's triangle lists, split from their parents': one mask byte per
    // (parent, triangle), counted per child, then filled in the children's order.
    if (L < D && !next.empty()) {
      const std::uint32_t s = 1u << (D - L);
      std::vector<std::uint8_t> masks(pool.size());
      std::vector<std::size_t> parents;  // the split candidates, in order
      for (std::size_t n = 0; n < candidates.size(); ++n)
        if (state[n] == split) parents.push_back(n);
      std::vector<std::size_t> count(8 * parents.size() + 1, 0);
      tbb::parallel_for(std::size_t(0), parents.size(), [&](std::size_t k) {
        const std::size_t n = parents[k];
        const auto p = demorton(candidates[n].code);
        const std::span<const std::uint32_t> triangles(pool.data() + first[n], first[n + 1] - first[n]);
        grid.child_masks({p[0] * s, p[1] * s, p[2] * s}, s, triangles, masks.data() + first[n]);
        for (std::size_t i = first[n]; i < first[n + 1]; ++i)
          for (int c = 0; c < 8; ++c) count[8 * k + c + 1] += (masks[i] >> c) & 1;
      });
      for (std::size_t i = 1; i < count.size(); ++i) count[i] += count[i - 1];
      std::vector<std::uint32_t> next_pool(count.back());
      tbb::parallel_for(std::size_t(0), parents.size(), [&](std::size_t k) {
        const std::size_t n = parents[k];
        std::array<std::size_t, 8> at;
        for (int c = 0; c < 8; ++c) at[c] = count[8 * k + c];
        for (std::size_t i = first[n]; i < first[n + 1]; ++i)
          for (int c = 0; c < 8; ++c)
            if ((masks[i] >> c) & 1) next_pool[at[c]++] = pool[i];
      });
      pool = std::move(next_pool);
      first.assign(count.begin(), count.end());
    }
    // Into the level's sorted arrays (candidates come in code order).
    if (!added.empty()) {
      std::vector<std::pair<std::uint64_t, std::uint8_t>> all;
      all.reserve(lvl.code.size() + added.size());
      for (std::size_t n = 0; n < lvl.code.size(); ++n) all.push_back({lvl.code[n], lvl.leaf[n]});
      const auto mid = static_cast<std::ptrdiff_t>(all.size());
      all.insert(all.end(), added.begin(), added.end());
      std::sort(all.begin() + mid, all.end());
      std::inplace_merge(all.begin(), all.begin() + mid, all.end());
      lvl.code.resize(all.size());
      lvl.leaf.resize(all.size());
      for (std::size_t n = 0; n < all.size(); ++n) lvl.code[n] = all[n].first, lvl.leaf[n] = all[n].second;
    }
    candidates = std::move(next);
    // Progress of the build only (split_leaves runs within the contouring's rounds).
    if (budget && options.tick) options.tick(static_cast<std::size_t>(L + 1), static_cast<std::size_t>(D + 1));
  }
  sort_unresolved();
}

void Octree::sort_unresolved() {
  std::sort(unresolved_triangles_.begin(), unresolved_triangles_.end());
  unresolved_triangles_.erase(std::unique(unresolved_triangles_.begin(), unresolved_triangles_.end()),
                              unresolved_triangles_.end());
}

Octree grown_octree(const LazyHermite& grid, const OctreeOptions& options) {
  Octree tree;
  tree.depth_ = octree_depth(grid.frame());
  tree.decided_.resize(tree.depth_ + 1);
  tree.grow(grid, options, 0, {{0, 0}}, true);
  return tree;
}

void finish_octree(Octree& tree, const LazyHermite& grid, const OctreeOptions& options) { tree.finish(grid, options); }

Octree build_octree(const LazyHermite& grid, const OctreeOptions& options) {
  Octree tree = grown_octree(grid, options);
  finish_octree(tree, grid, options);
  return tree;
}

template void Octree::finish<HermiteGrid>(const HermiteGrid&, const OctreeOptions&);
template void Octree::finish<LazyHermite>(const LazyHermite&, const OctreeOptions&);
template std::size_t Octree::split_leaves<HermiteGrid>(const HermiteGrid&, const OctreeOptions&,
                                                       const std::vector<std::uint64_t>&,
                                                       const std::vector<std::uint8_t>&);
template std::size_t Octree::split_leaves<LazyHermite>(const LazyHermite&, const OctreeOptions&,
                                                       const std::vector<std::uint64_t>&,
                                                       const std::vector<std::uint8_t>&);

}  // namespace octomesh
