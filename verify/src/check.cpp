// Checks of a triangle soup. The combinatorics (edges, fans, components, orientation) are
// sorting and union-find over the index triples; the geometric predicates (collinear
// corners, triangle pairs that intersect) are CGAL's exact ones, with the pairs to test
// found by CGAL's box intersection.
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/box_intersection_d.h>
#include <CGAL/intersections.h>
#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numeric>
#include <unordered_set>

#include "octomesh/check.h"

namespace octomesh {
namespace {

using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = K::Point_3;

class UnionFind {
 public:
  explicit UnionFind(std::size_t n) : parent_(n) { std::iota(parent_.begin(), parent_.end(), std::size_t{0}); }
  std::size_t find(std::size_t x) {
    while (parent_[x] != x) x = parent_[x] = parent_[parent_[x]];
    return x;
  }
  void join(std::size_t a, std::size_t b) {
    a = find(a);
    b = find(b);
    if (a != b) parent_[std::max(a, b)] = std::min(a, b);
  }

 private:
  std::vector<std::size_t> parent_;
};

struct EdgeUse {
  std::uint32_t lo, hi;  // vertices, lo < hi
  std::uint32_t face;
  std::uint8_t corner;   // the edge runs from corner c to corner c + 1 of its face
  bool forward;          // ... and that is lo -> hi
  bool operator<(const EdgeUse& o) const {
    return lo != o.lo ? lo < o.lo : hi != o.hi ? hi < o.hi : face < o.face;
  }
};


/// Do two triangles that share the vertices listed in `shared` (0, 1 or 2 of them) meet
/// anywhere else? Shared vertices come first in both corner arrays.
bool intersect_beyond_shared(const std::array<Point, 3>& a, const std::array<Point, 3>& b, int shared) {
  if (shared == 0) return CGAL::do_intersect(K::Triangle_3(a[0], a[1], a[2]), K::Triangle_3(b[0], b[1], b[2]));
  if (shared == 1) {
    // Beyond the common vertex, the triangles meet only if the edge of one opposite the
    // common vertex meets the other (planes through a common point meet in a line).
    return CGAL::do_intersect(K::Segment_3(a[1], a[2]), K::Triangle_3(b[0], b[1], b[2])) ||
           CGAL::do_intersect(K::Segment_3(b[1], b[2]), K::Triangle_3(a[0], a[1], a[2]));
  }
  // A common edge: they overlap only when coplanar with the third corners on the same side.
  return CGAL::coplanar(a[0], a[1], a[2], b[2]) && CGAL::coplanar_orientation(a[0], a[1], a[2], b[2]) == CGAL::POSITIVE;
}

/// A quick, conservative answer to intersect_beyond_shared: true only when the triangles
/// (vertex indices; shared vertices have the same index) certainly meet nowhere beyond
/// their shared vertices; false means "ask the exact test". Neighbouring triangles of a
/// mesh on a flat face are coplanar up to rounding, where the exact predicates' filters
/// fail and fall back to exact arithmetic; this handles them in doubles.
/// Both are projected along the axis closest to a's normal (no axis lies in a's plane, so
/// a common point beyond the shared ones would project to one too), and an edge line of
/// either projection must have the rest of its own triangle strictly on one side and the
/// other triangle's corners strictly on the other side (those on the line: shared ones).
bool surely_apart(const double* xyz, const std::array<std::uint32_t, 3>& a, const std::array<std::uint32_t, 3>& b) {
  double p[6][3];  // a's corners, then b's, relative to a's first
  const std::uint32_t ids[6] = {a[0], a[1], a[2], b[0], b[1], b[2]};
  for (int i = 0; i < 6; ++i)
    for (int k = 0; k < 3; ++k) p[i][k] = xyz[3 * ids[i] + k] - xyz[3 * a[0] + k];
  double n[3];
  for (int k = 0; k < 3; ++k) {
    const int u = (k + 1) % 3, v = (k + 2) % 3;
    n[k] = p[1][u] * p[2][v] - p[1][v] * p[2][u];
  }
  int drop = 0;
  for (int k = 1; k < 3; ++k)
    if (std::abs(n[k]) > std::abs(n[drop])) drop = k;
  const int u = (drop + 1) % 3, v = (drop + 2) % 3;
  double q[6][2], size = 0;
  for (int i = 0; i < 6; ++i) {
    q[i][0] = p[i][u];
    q[i][1] = p[i][v];
    size = std::max({size, std::abs(q[i][0]), std::abs(q[i][1])});
  }
  // Far above the rounding of these differences and products (about 20 eps size^2).
  const double margin = 1e-11 * size * size;
  auto side = [&](int o, int e, int x) {
    return (q[e][0] - q[o][0]) * (q[x][1] - q[o][1]) - (q[e][1] - q[o][1]) * (q[x][0] - q[o][0]);
  };
  if (std::abs(side(0, 1, 2)) <= margin) return false;  // a's projection nearly degenerate
  // Corner i of b is corner i of a for i < shared.
  auto same = [&](int i, int j) { return ids[i] == ids[j]; };
  for (int t = 0; t < 2; ++t)
    for (int c = 0; c < 3; ++c) {
      const int o = 3 * t + c, e = 3 * t + (c + 1) % 3;
      double own = 0;  // the sign of its own triangle's third corner
      bool ok = true;
      for (int x = 0; x < 6 && ok; ++x) {
        if (same(x, o) || same(x, e)) continue;
        const double f = side(o, e, x);
        const bool mine = x / 3 == t;
        if (std::abs(f) <= margin) ok = false;
        else if (mine && own == 0) own = f;
        else if (mine) ok = (f > 0) == (own > 0);
      }
      if (!ok || own == 0) continue;
      for (int x = 0; x < 6 && ok; ++x) {
        if (same(x, o) || same(x, e) || x / 3 == t) continue;
        // A corner of the other triangle that is one of this triangle's own (shared)
        // lies on its side, not across.
        bool own_corner = false;
        for (int y = 3 * t; y < 3 * t + 3; ++y) own_corner = own_corner || same(x, y);
        ok = !own_corner && (side(o, e, x) > 0) != (own > 0);
      }
      if (ok) return true;
    }
  return false;
}

/// A triangle's bounding box; its handle points at the triangle's first index in the
/// mesh, which is also its id (no shared counter: boxes are made in parallel).
using Box = CGAL::Box_intersection_d::Box_with_handle_d<double, 3, const std::uint32_t*,
                                                        CGAL::Box_intersection_d::ID_FROM_HANDLE>;
/// Ranges this small are scanned instead of split further by CGAL's segment tree: the
/// default (10) took 2.5 times as long on 50K-triangle meshes (0.094 s, 0.037 at 1000).
constexpr std::ptrdiff_t cutoff = 1000;

/// Calls `test` on every pair of overlapping boxes. A large set is halved at the median
/// centre along its longest extent: the boxes wholly below it together with those across
/// it, and the boxes wholly above it with their pairs across, go in parallel (CGAL's own
/// parallel mode copies every range four times and was slower on two cores).
template <class Test>
void self_pairs(std::vector<Box> boxes, const Test& test) {
  constexpr std::size_t serial = 16384;
  if (boxes.size() >= serial) {
    double lo[3], hi[3];
    for (int k = 0; k < 3; ++k) {
      lo[k] = std::numeric_limits<double>::infinity();
      hi[k] = -lo[k];
    }
    for (const Box& b : boxes)
      for (int k = 0; k < 3; ++k) {
        lo[k] = std::min(lo[k], b.min_coord(k) + b.max_coord(k));
        hi[k] = std::max(hi[k], b.min_coord(k) + b.max_coord(k));
      }
    int k = 0;
    for (int d = 1; d < 3; ++d)
      if (hi[d] - lo[d] > hi[k] - lo[k]) k = d;
    std::vector<double> centre(boxes.size());
    for (std::size_t i = 0; i < boxes.size(); ++i) centre[i] = 0.5 * (boxes[i].min_coord(k) + boxes[i].max_coord(k));
    std::nth_element(centre.begin(), centre.begin() + centre.size() / 2, centre.end());
    const double split = centre[centre.size() / 2];
    std::vector<Box> low, high, across;
    for (const Box& b : boxes) (b.max_coord(k) < split ? low : b.min_coord(k) > split ? high : across).push_back(b);
    if (4 * across.size() < boxes.size() && !low.empty() && !high.empty()) {
      std::vector<Box>().swap(boxes);
      low.insert(low.end(), across.begin(), across.end());
      tbb::parallel_invoke([&] { self_pairs(std::move(low), test); },
                           [&] {
                             CGAL::box_intersection_d(high.begin(), high.end(), across.begin(), across.end(), test, cutoff);
                             self_pairs(std::move(high), test);
                           });
      return;
    }
  }
  CGAL::box_self_intersection_d(boxes.begin(), boxes.end(), test, cutoff);
}

/// The bounding box of triangle f.
Box triangle_box(const TriangleMesh& m, std::size_t f) {
  double lo[3], hi[3];
  for (int a = 0; a < 3; ++a) {
    lo[a] = hi[a] = m.xyz[3 * m.tri[3 * f] + a];
    for (int c = 1; c < 3; ++c) {
      lo[a] = std::min(lo[a], m.xyz[3 * m.tri[3 * f + c] + a]);
      hi[a] = std::max(hi[a], m.xyz[3 * m.tri[3 * f + c] + a]);
    }
  }
  return Box(lo, hi, &m.tri[3 * f]);
}

/// The boxes of the triangles `take` accepts that may overlap a box of `near`: those
/// touching a bucket that a box of `near` touches (hashed buckets about twice the size of
/// `near`'s median box). Only these boxes are made: on a big mesh with few boxes near,
/// writing a box per triangle cost more than the test.
template <class Take>
std::vector<Box> boxes_near(const std::vector<Box>& near, const TriangleMesh& m, const Take& take) {
  std::vector<Box> out;
  if (near.empty()) return out;
  std::vector<double> extent(near.size());
  double lo[3];
  for (int k = 0; k < 3; ++k) lo[k] = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < near.size(); ++i) {
    double e = 0;
    for (int k = 0; k < 3; ++k) {
      e = std::max(e, near[i].max_coord(k) - near[i].min_coord(k));
      lo[k] = std::min(lo[k], near[i].min_coord(k));
    }
    extent[i] = e;
  }
  std::nth_element(extent.begin(), extent.begin() + extent.size() / 2, extent.end());
  double step = 2 * extent[extent.size() / 2];
  for (int k = 0; k < 3; ++k) step = std::max(step, 1e-9 * std::abs(lo[k]));
  if (!(step > 0)) step = 1;
  // Bucket coordinates from lo, clamped into 21 bits each (the first bucket takes all below).
  auto bucket = [&](double x, int k) {
    return static_cast<std::uint64_t>(std::clamp(std::floor((x - lo[k]) / step), -1.0, double((1 << 21) - 2)) + 1);
  };
  auto for_buckets = [&](const Box& b, auto&& f) {
    for (std::uint64_t z = bucket(b.min_coord(2), 2); z <= bucket(b.max_coord(2), 2); ++z)
      for (std::uint64_t y = bucket(b.min_coord(1), 1); y <= bucket(b.max_coord(1), 1); ++y)
        for (std::uint64_t x = bucket(b.min_coord(0), 0); x <= bucket(b.max_coord(0), 0); ++x)
          if (f((z << 42) | (y << 21) | x)) return true;
    return false;
  };
  // A box over many buckets (sizes on an adaptive mesh span orders of magnitude) is not
  // walked bucket by bucket: a large box of `near` turns the filter off, a large box of
  // the rest is kept as it is (box_intersection_d then tests it like any other).
  constexpr double many = 512;
  auto buckets = [&](const Box& b) {
    double n = 1;
    for (int k = 0; k < 3; ++k) n *= double(bucket(b.max_coord(k), k) - bucket(b.min_coord(k), k) + 1);
    return n;
  };
  bool filter = true;
  for (const Box& b : near) filter = filter && buckets(b) <= many;
  std::unordered_set<std::uint64_t> marked;
  if (filter)
    for (const Box& b : near) for_buckets(b, [&](std::uint64_t key) { return marked.insert(key), false; });
  tbb::enumerable_thread_specific<std::vector<Box>> parts;
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, m.triangle_count()), [&](const tbb::blocked_range<std::size_t>& r) {
    auto& part = parts.local();
    for (std::size_t f = r.begin(); f < r.end(); ++f) {
      if (!take(f)) continue;
      const Box b = triangle_box(m, f);
      if (!filter || buckets(b) > many || for_buckets(b, [&](std::uint64_t key) { return marked.count(key) > 0; }))
        part.push_back(b);
    }
  });
  for (const auto& part : parts) out.insert(out.end(), part.begin(), part.end());
  return out;
}

/// Pairs of non-degenerate triangles that meet beyond their shared vertices and edges;
/// with `only`, just the pairs with at least one flagged triangle. Parallel (TBB), sorted.
/// `degenerate(f)`: whether triangle f takes no part.
template <class Degenerate>
std::vector<std::pair<std::size_t, std::size_t>> intersecting_pairs(const TriangleMesh& m, const Degenerate& degenerate,
                                                                  const std::vector<std::uint8_t>* only,
                                                                  bool quick_reject = true) {
  std::vector<Box> flagged;
  flagged.reserve(only ? static_cast<std::size_t>(std::count(only->begin(), only->end(), 1)) : m.triangle_count());
  for (std::size_t f = 0; f < m.triangle_count(); ++f)
    if ((!only || (*only)[f]) && !degenerate(f)) flagged.push_back(triangle_box(m, f));
  std::vector<Box> rest;
  // (Every triangle flagged: no rest, and no buckets to make for it.)
  if (only && std::find(only->begin(), only->end(), 0) != only->end())
    rest = boxes_near(flagged, m, [&](std::size_t f) { return !(*only)[f] && !degenerate(f); });
  auto point = [&](std::uint32_t v) { return Point(m.xyz[3 * v], m.xyz[3 * v + 1], m.xyz[3 * v + 2]); };
  tbb::enumerable_thread_specific<std::vector<std::pair<std::size_t, std::size_t>>> found;
  auto test = [&](const Box& x, const Box& y) {
    const auto index = [&](const Box& b) { return static_cast<std::size_t>(b.handle() - m.tri.data()) / 3; };
    const std::size_t f = std::min(index(x), index(y)), g = std::max(index(x), index(y));
    const std::uint32_t* tf = &m.tri[3 * f];
    const std::uint32_t* tg = &m.tri[3 * g];
    // Order the corners so the shared vertices come first, in the same order in both.
    std::array<std::uint32_t, 3> a{}, b{};
    int shared = 0;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j)
        if (tf[i] == tg[j]) {
          a[shared] = tf[i];
          b[shared] = tg[j];
          ++shared;
        }
    if (shared == 3) {  // the same triangle twice: they overlap everywhere
      found.local().push_back({f, g});
      return;
    }
    int ka = shared, kb = shared;
    for (int i = 0; i < 3; ++i) {
      if (std::find(a.begin(), a.begin() + shared, tf[i]) == a.begin() + shared) a[ka++] = tf[i];
      if (std::find(b.begin(), b.begin() + shared, tg[i]) == b.begin() + shared) b[kb++] = tg[i];
    }
    if (quick_reject && surely_apart(m.xyz.data(), a, b)) return;
    const std::array<Point, 3> pa{point(a[0]), point(a[1]), point(a[2])};
    const std::array<Point, 3> pb{point(b[0]), point(b[1]), point(b[2])};
    if (intersect_beyond_shared(pa, pb, shared)) found.local().push_back({f, g});
  };
  if (!rest.empty() && !flagged.empty()) {
    CGAL::box_intersection_d(flagged.begin(), flagged.end(), rest.begin(), rest.end(), test, cutoff);
  }
  self_pairs(std::move(flagged), test);
  std::vector<std::pair<std::size_t, std::size_t>> all;
  for (const auto& part : found) all.insert(all.end(), part.begin(), part.end());
  std::sort(all.begin(), all.end());
  all.erase(std::unique(all.begin(), all.end()), all.end());
  return all;
}

}  // namespace

std::vector<std::pair<std::size_t, std::size_t>> self_intersecting_pairs(const TriangleMesh& m,
                                                                       const std::vector<std::uint8_t>* only,
                                                                       bool quick_reject) {
  auto point = [&](std::uint32_t v) { return Point(m.xyz[3 * v], m.xyz[3 * v + 1], m.xyz[3 * v + 2]); };
  // Asked only of the triangles that take part (with `only`, those flagged or near them).
  auto degenerate = [&](std::size_t f) {
    const std::uint32_t a = m.tri[3 * f], b = m.tri[3 * f + 1], c = m.tri[3 * f + 2];
    return a == b || b == c || a == c || CGAL::collinear(point(a), point(b), point(c));
  };
  return intersecting_pairs(m, degenerate, only, quick_reject);
}

bool collinear(const std::array<double, 3>& a, const std::array<double, 3>& b, const std::array<double, 3>& c) {
  return CGAL::collinear(Point(a[0], a[1], a[2]), Point(b[0], b[1], b[2]), Point(c[0], c[1], c[2]));
}

namespace {

/// The soup with every vertex index replaced by the lowest index at the same position.
TriangleMesh welded_by_position(const TriangleMesh& in) {
  const std::size_t nv = in.vertex_count();
  std::vector<std::uint32_t> order(nv);
  std::iota(order.begin(), order.end(), 0u);
  auto at = [&](std::uint32_t v) { return std::array<double, 3>{in.xyz[3 * v], in.xyz[3 * v + 1], in.xyz[3 * v + 2]}; };
  std::sort(order.begin(), order.end(), [&](std::uint32_t a, std::uint32_t b) {
    const auto pa = at(a), pb = at(b);
    return pa != pb ? pa < pb : a < b;
  });
  std::vector<std::uint32_t> canonical(nv);
  for (std::size_t i = 0; i < nv; ++i)
    canonical[order[i]] = i > 0 && at(order[i]) == at(order[i - 1]) ? canonical[order[i - 1]] : order[i];
  TriangleMesh out;
  out.xyz = in.xyz;
  out.tri.resize(in.tri.size());
  for (std::size_t i = 0; i < in.tri.size(); ++i) out.tri[i] = canonical[in.tri[i]];
  return out;
}

}  // namespace

MeshCheck check_mesh(const TriangleMesh& input, const CheckOptions& options) {
  MeshCheck r;
  std::vector<char> input_used(input.vertex_count(), 0);
  for (std::uint32_t v : input.tri) input_used[v] = 1;
  const std::size_t input_vertices = static_cast<std::size_t>(std::count(input_used.begin(), input_used.end(), 1));
  // Vertices at one position are one vertex, as every downstream tool sees them.
  const TriangleMesh welded = options.weld ? welded_by_position(input) : TriangleMesh{};
  const TriangleMesh& m = options.weld ? welded : input;
  const std::size_t nf = m.triangle_count(), nv = m.vertex_count();
  r.triangles = nf;
  auto point = [&](std::uint32_t v) { return Point(m.xyz[3 * v], m.xyz[3 * v + 1], m.xyz[3 * v + 2]); };

  // Degenerate and duplicate triangles. Only those with three distinct vertices take part
  // in the combinatorics; collinear ones are faces all the same.
  std::vector<char> repeated(nf, 0), degenerate(nf, 0);
  std::unordered_set<std::array<std::uint32_t, 3>, TriangleKeyHash> seen;
  seen.reserve(nf);
  for (std::size_t f = 0; f < nf; ++f) {
    const std::uint32_t a = m.tri[3 * f], b = m.tri[3 * f + 1], c = m.tri[3 * f + 2];
    repeated[f] = a == b || b == c || a == c;
    degenerate[f] = repeated[f] || CGAL::collinear(point(a), point(b), point(c));
    r.degenerate_faces += degenerate[f];
    std::array<std::uint32_t, 3> key{a, b, c};
    std::sort(key.begin(), key.end());
    if (!seen.insert(key).second) ++r.duplicate_faces;
  }
  seen = {};

  std::vector<char> used(nv, 0);
  for (std::uint32_t v : m.tri) used[v] = 1;
  r.vertices = static_cast<std::size_t>(std::count(used.begin(), used.end(), 1));
  r.isolated_vertices = nv - input_vertices;
  r.welded_vertices = input_vertices - r.vertices;

  // Edges: every use by a triangle, sorted so the uses of one edge are adjacent.
  std::vector<EdgeUse> uses;
  uses.reserve(3 * nf);
  std::size_t faces = 0;
  for (std::size_t f = 0; f < nf; ++f) {
    if (repeated[f]) continue;
    ++faces;
    for (int c = 0; c < 3; ++c) {
      const std::uint32_t u = m.tri[3 * f + c], v = m.tri[3 * f + (c + 1) % 3];
      uses.push_back({std::min(u, v), std::max(u, v), static_cast<std::uint32_t>(f), static_cast<std::uint8_t>(c), u < v});
    }
  }
  std::sort(uses.begin(), uses.end());

  UnionFind vertex_sets(nv), corner_fans(3 * nf);
  // Orientation: face f's sign relative to its root is parity[f]; union-find with parity.
  std::vector<std::uint32_t> face_parent(nf);
  std::iota(face_parent.begin(), face_parent.end(), 0u);
  std::vector<std::uint8_t> parity(nf, 0);
  auto find_face = [&](std::uint32_t f) {
    std::uint8_t p = 0;
    std::uint32_t x = f;
    while (face_parent[x] != x) {
      p ^= parity[x];
      x = face_parent[x];
    }
    // Compress the path, keeping each node's parity relative to the root.
    std::uint32_t y = f;
    std::uint8_t py = p;
    while (face_parent[y] != y) {
      const std::uint32_t next = face_parent[y];
      const std::uint8_t pn = py ^ parity[y];
      face_parent[y] = x;
      parity[y] = py;
      y = next;
      py = pn;
    }
    return std::pair{x, p};
  };
  r.orientable = true;
  std::vector<char> on_nonmanifold_edge(nv, 0);
  for (std::size_t i = 0; i < uses.size();) {
    std::size_t j = i;
    while (j < uses.size() && uses[j].lo == uses[i].lo && uses[j].hi == uses[i].hi) ++j;
    const std::size_t n = j - i;
    ++r.edges;
    vertex_sets.join(uses[i].lo, uses[i].hi);
    if (n == 1) ++r.boundary_edges;
    if (n > 2) {
      ++r.nonmanifold_edges;
      on_nonmanifold_edge[uses[i].lo] = on_nonmanifold_edge[uses[i].hi] = 1;
    }
    if (n == 2) {
      const EdgeUse& e = uses[i];
      const EdgeUse& g = uses[i + 1];
      // Join the corners at each end of the edge into one fan.
      const std::size_t e_from = 3 * e.face + e.corner, e_to = 3 * e.face + (e.corner + 1) % 3;
      const std::size_t g_from = 3 * g.face + g.corner, g_to = 3 * g.face + (g.corner + 1) % 3;
      if (e.forward != g.forward) {  // opposite directions: e's start is g's end
        corner_fans.join(e_from, g_to);
        corner_fans.join(e_to, g_from);
      } else {
        ++r.misoriented_edges;
        corner_fans.join(e_from, g_from);
        corner_fans.join(e_to, g_to);
      }
      // Consistent orientation asks for opposite directions: same direction flips one face.
      const std::uint8_t want = e.forward == g.forward ? 1 : 0;
      auto [re, pe] = find_face(e.face);
      auto [rg, pg] = find_face(g.face);
      if (re == rg) {
        if ((pe ^ pg) != want) r.orientable = false;
      } else {
        face_parent[std::max(re, rg)] = std::min(re, rg);
        parity[std::max(re, rg)] = pe ^ pg ^ want;
      }
    }
    i = j;
  }

  // Pinched vertices: the corners at a vertex form more than one fan.
  std::vector<std::pair<std::uint32_t, std::size_t>> fans;
  fans.reserve(3 * faces);
  for (std::size_t f = 0; f < nf; ++f)
    if (!repeated[f])
      for (int c = 0; c < 3; ++c) fans.push_back({m.tri[3 * f + c], corner_fans.find(3 * f + c)});
  std::sort(fans.begin(), fans.end());
  fans.erase(std::unique(fans.begin(), fans.end()), fans.end());
  for (std::size_t i = 0; i < fans.size();) {
    std::size_t j = i;
    while (j < fans.size() && fans[j].first == fans[i].first) ++j;
    if (j - i > 1 && !on_nonmanifold_edge[fans[i].first]) ++r.nonmanifold_vertices;
    i = j;
  }

  for (std::uint32_t v = 0; v < nv; ++v)
    if (used[v] && vertex_sets.find(v) == v) ++r.components;
  r.closed = r.boundary_edges == 0;
  r.manifold = r.nonmanifold_edges == 0 && r.nonmanifold_vertices == 0;
  r.oriented = r.orientable && r.misoriented_edges == 0;
  r.euler = static_cast<long long>(r.vertices) - static_cast<long long>(r.edges) + static_cast<long long>(faces);
  if (r.closed && r.manifold && r.orientable) r.genus = static_cast<int>(static_cast<long long>(r.components) - r.euler / 2);

  // Triangle angles.
  const int bins = std::max(1, options.angle_bins);
  r.angle_histogram.assign(bins, 0);
  r.min_angle_histogram.assign(bins, 0);
  double sum = 0;
  std::size_t counted = 0;
  r.min_angle = 180;
  for (std::size_t f = 0; f < nf; ++f) {
    if (degenerate[f]) continue;
    std::array<double, 3> angle{};
    for (int c = 0; c < 3; ++c) {
      const auto p = m.vertex(m.tri[3 * f + c]), q = m.vertex(m.tri[3 * f + (c + 1) % 3]),
                 s = m.vertex(m.tri[3 * f + (c + 2) % 3]);
      const double u[3] = {q[0] - p[0], q[1] - p[1], q[2] - p[2]}, w[3] = {s[0] - p[0], s[1] - p[1], s[2] - p[2]};
      const double cx = u[1] * w[2] - u[2] * w[1], cy = u[2] * w[0] - u[0] * w[2], cz = u[0] * w[1] - u[1] * w[0];
      angle[c] = std::atan2(std::sqrt(cx * cx + cy * cy + cz * cz), u[0] * w[0] + u[1] * w[1] + u[2] * w[2]) * 180 / M_PI;
    }
    auto bin = [&](double a) { return std::clamp(static_cast<int>(a / 180 * bins), 0, bins - 1); };
    for (double a : angle) {
      ++r.angle_histogram[bin(a)];
      sum += a;
      r.min_angle = std::min(r.min_angle, a);
      r.max_angle = std::max(r.max_angle, a);
    }
    ++r.min_angle_histogram[bin(*std::min_element(angle.begin(), angle.end()))];
    counted += 3;
  }
  if (counted) {
    r.mean_angle = sum / static_cast<double>(counted);
  } else {
    r.min_angle = 0;
  }

  if (options.self_intersections) {
    std::vector<std::pair<std::size_t, std::size_t>> found =
        intersecting_pairs(m, [&](std::size_t f) { return degenerate[f] != 0; }, nullptr);
    r.self_intersections_checked = true;
    r.self_intersecting_pairs = found.size();
    found.resize(std::min(found.size(), options.max_examples));
    r.intersecting_examples = std::move(found);
  }
  return r;
}

}  // namespace octomesh
