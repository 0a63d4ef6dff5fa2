// Hermite data of an offset: the set of points within a distance of the input's triangles,
// found exactly on every grid line. Each triangle is convex, so the points of a line within
// the distance of it form one interval; the line's crossings are the ends of the union of
// those intervals, each with the normal from its triangle's closest point.
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <vector>

#include "octomesh/sample.h"

namespace octomesh {
namespace {

Vec3 corner(const TriangleMesh& m, std::size_t t, int c) {
  const std::uint32_t v = m.tri[3 * t + c];
  return Vec3(m.xyz[3 * v], m.xyz[3 * v + 1], m.xyz[3 * v + 2]);
}

Vec3 closest_on_segment(const Vec3& p, const Vec3& a, const Vec3& b) {
  const Vec3 ab = b - a;
  const double l2 = ab.squaredNorm();
  if (!(l2 > 0)) return a;
  return a + std::clamp((p - a).dot(ab) / l2, 0.0, 1.0) * ab;
}

/// A triangle as the offset sees it: its corners relative to `origin` (so the values stay
/// small), and whether it has no area (a segment or a point: its closest points are those
/// of its edges).
struct Tri {
  Vec3 a, b, c;
  bool flat;
  Vec3 closest(const Vec3& p) const {
    if (!flat) return closest_point_on_triangle(p, a, b, c);
    Vec3 best = closest_on_segment(p, a, b);
    for (const Vec3& q : {closest_on_segment(p, b, c), closest_on_segment(p, c, a)})
      if ((q - p).squaredNorm() < (best - p).squaredNorm()) best = q;
    return best;
  }
  double distance(const Vec3& p) const { return (closest(p) - p).norm(); }
};

/// The grid lines (planes perturbed by d, as the grid's lines are) from lo to hi along an
/// axis: indices [first, second) of `planes`.
std::pair<std::size_t, std::size_t> lines_between(const std::vector<double>& planes, double lo, double hi, double d) {
  const auto at = [&](double x) {
    return static_cast<std::size_t>(std::lower_bound(planes.begin(), planes.end(), x - d) - planes.begin());
  };
  return {at(lo), at(hi)};
}

struct Interval {
  std::uint64_t line;
  double x0, x1;      // the line's points within the distance (relative to the origin)
  std::uint32_t tri;  // the triangle
};

}  // namespace

double offset_line_pairs(const TriangleMesh& mesh, const Frame& frame, double distance) {
  const double d = frame.perturbation();
  double pairs = 0;
  for (std::size_t t = 0; t < mesh.triangle_count(); ++t) {
    const Vec3 a = corner(mesh, t, 0), b = corner(mesh, t, 1), c = corner(mesh, t, 2);
    const Vec3 lo = a.cwiseMin(b).cwiseMin(c), hi = a.cwiseMax(b).cwiseMax(c);
    for (int axis = 0; axis < 3; ++axis) {
      double lines = 1;
      for (const int k : {(axis + 1) % 3, (axis + 2) % 3}) {
        const auto [first, last] = lines_between(frame.planes(k), lo[k] - distance, hi[k] + distance, d);
        lines *= static_cast<double>(last - first);
      }
      pairs += lines;
    }
  }
  return pairs;
}

HermiteGrid offset_hermite(const TriangleMesh& mesh, const Frame& frame, double distance, OffsetStats* stats,
                           const std::function<bool(const Vec3&)>& enclosed, bool inward) {
  if (!(distance > 0) || !std::isfinite(distance)) throw GridError("an offset needs a distance > 0");
  if (inward && !enclosed) throw GridError("an inner offset needs to know which points are enclosed");
  const std::size_t nt = mesh.triangle_count();
  const Vec3 origin = frame.centre();
  const double d = frame.perturbation();
  std::vector<Tri> tris(nt);
  tbb::parallel_for(std::size_t(0), nt, [&](std::size_t t) {
    Tri& x = tris[t];
    x.a = corner(mesh, t, 0) - origin;
    x.b = corner(mesh, t, 1) - origin;
    x.c = corner(mesh, t, 2) - origin;
    const double scale = std::max({(x.b - x.a).squaredNorm(), (x.c - x.a).squaredNorm(), (x.c - x.b).squaredNorm()});
    x.flat = !((x.b - x.a).cross(x.c - x.a).squaredNorm() > 1e-24 * scale * scale);
  });
  std::array<std::vector<std::pair<std::uint64_t, Crossing>>, 3> crossings;
  std::size_t evaluated = 0, gaps_filled = 0;
  for (int axis = 0; axis < 3; ++axis) {
    const int au = (axis + 1) % 3, av = (axis + 2) % 3;
    const auto& pu = frame.planes(au);
    const auto& pv = frame.planes(av);
    const std::uint64_t nu = pu.size();
    tbb::enumerable_thread_specific<std::vector<Interval>> found;
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, nt, 256), [&](const tbb::blocked_range<std::size_t>& r) {
      auto& out = found.local();
      for (std::size_t t = r.begin(); t < r.end(); ++t) {
        const Tri& x = tris[t];
        const Vec3 lo = x.a.cwiseMin(x.b).cwiseMin(x.c), hi = x.a.cwiseMax(x.b).cwiseMax(x.c);
        // The lines within the distance of the bounds.
        const auto [u0, u1] = lines_between(pu, lo[au] - distance + origin[au], hi[au] + distance + origin[au], d);
        const auto [v0, v1] = lines_between(pv, lo[av] - distance + origin[av], hi[av] + distance + origin[av], d);
        for (std::size_t v = v0; v < v1; ++v)
          for (std::size_t u = u0; u < u1; ++u) {
            Vec3 p;
            p[au] = pu[u] + d - origin[au];
            p[av] = pv[v] + d - origin[av];
            // The line is at least as far from the triangle as its point is from the
            // triangle's shadow across the axis (the plane of the other two axes).
            {
              Vec3 q = p, sa = x.a, sb = x.b, sc = x.c;
              q[axis] = sa[axis] = sb[axis] = sc[axis] = 0;
              const double e1 = (q - sa).cross(sb - sa)[axis], e2 = (q - sb).cross(sc - sb)[axis],
                           e3 = (q - sc).cross(sa - sc)[axis];
              const bool over = (e1 >= 0 && e2 >= 0 && e3 >= 0) || (e1 <= 0 && e2 <= 0 && e3 <= 0);
              if (!over) {
                double shadow = (closest_on_segment(q, sa, sb) - q).squaredNorm();
                shadow = std::min(shadow, (closest_on_segment(q, sb, sc) - q).squaredNorm());
                shadow = std::min(shadow, (closest_on_segment(q, sc, sa) - q).squaredNorm());
                if (!(shadow < distance * distance)) continue;
              }
            }
            auto f = [&](double s) {
              p[axis] = s;
              return x.distance(p);
            };
            // The distance along the line is convex; its least value lies over the
            // triangle's own extent along the axis. Golden-section search for a point
            // within the distance (stopping at the first: the interval holds it), else the
            // least value.
            constexpr double g = 0.6180339887498949;
            double a = lo[axis], b = hi[axis];
            double m1 = b - g * (b - a), m2 = a + g * (b - a), f1 = f(m1), f2 = f(m2);
            for (int i = 0; i < 80 && b - a > 0 && f1 >= distance && f2 >= distance; ++i) {
              if (f1 <= f2) {
                b = m2, m2 = m1, f2 = f1, m1 = b - g * (b - a), f1 = f(m1);
              } else {
                a = m1, m1 = m2, f1 = f2, m2 = a + g * (b - a), f2 = f(m2);
              }
            }
            const double xm = f1 <= f2 ? m1 : m2, fm = std::min(f1, f2);
            if (!(fm < distance)) continue;
            // Both ends by bisection: at the bounds less the distance the line is at least
            // that far.
            // Where the distance passes D between a point within it and one beyond it:
            // regula falsi with the Illinois step (superlinear on the smooth distance),
            // kept to its bracket, until the bracket is 1e-12 of the distance wide.
            auto root = [&](double inside, double outside) {
              double fi = f(inside) - distance, fo = f(outside) - distance;
              int side = 0;
              for (int i = 0; i < 100 && std::abs(outside - inside) > 1e-12 * distance; ++i) {
                double x = (inside * fo - outside * fi) / (fo - fi);
                if (!(std::min(inside, outside) < x && x < std::max(inside, outside))) x = 0.5 * (inside + outside);
                const double fx = f(x) - distance;
                if (fx < 0) {
                  inside = x, fi = fx;
                  if (side == -1) fo *= 0.5;
                  side = -1;
                } else {
                  outside = x, fo = fx;
                  if (side == 1) fi *= 0.5;
                  side = 1;
                }
              }
              return 0.5 * (inside + outside);
            };
            const double x0 = root(xm, lo[axis] - 2 * distance), x1 = root(xm, hi[axis] + 2 * distance);
            out.push_back({static_cast<std::uint64_t>(u) + nu * static_cast<std::uint64_t>(v), x0, x1,
                           static_cast<std::uint32_t>(t)});
          }
      }
    });
    std::vector<Interval> all;
    for (auto& l : found) {
      all.insert(all.end(), l.begin(), l.end());
      std::vector<Interval>().swap(l);
    }
    evaluated += all.size();
    tbb::parallel_sort(all.begin(), all.end(), [](const Interval& p, const Interval& q) {
      return p.line != q.line ? p.line < q.line : p.x0 != q.x0 ? p.x0 < q.x0 : p.tri < q.tri;
    });
    // The union per line: each merged interval's ends are crossings, entering at its start
    // and leaving at its end, the normal away from the triangle that ends it.
    const auto& pa = frame.planes(axis);
    auto crossing = [&](const Interval& iv, double s, std::int8_t sign) {
      Vec3 p;
      const std::uint64_t u = iv.line % nu, v = iv.line / nu;
      p[au] = pu[u] + d - origin[au];
      p[av] = pv[v] + d - origin[av];
      p[axis] = s;
      // Out of the region: away from the closest point (the outer offset), towards it
      // (the inner one).
      Vec3 n = p - tris[iv.tri].closest(p);
      if (inward) n = -n;
      if (n.norm() > 0) n.normalize();
      else n = Vec3::Unit(axis) * -sign;
      // Not on a grid vertex (x_i + d): the edges own their ends exclusively.
      double t = s + origin[axis];
      const auto it = std::lower_bound(pa.begin(), pa.end(), t - d);
      if (it != pa.end() && std::abs(*it + d - t) < 1e-3 * d) t = *it + d + 1e-3 * d;
      Crossing c{t, {static_cast<float>(n[0]), static_cast<float>(n[1]), static_cast<float>(n[2])}, sign};
      crossings[axis].push_back({iv.line, c});
    };
    // Per line: the merged intervals; a gap between two of them that `enclosed` says is
    // enclosed joins them (no crossings at its ends).
    std::vector<std::pair<Interval, Interval>> merged;  // (start, end) per merged interval
    for (std::size_t i = 0; i < all.size();) {
      const std::uint64_t line = all[i].line;
      merged.clear();
      while (i < all.size() && all[i].line == line) {
        const Interval start = all[i];
        Interval end = all[i];
        std::size_t j = i + 1;
        while (j < all.size() && all[j].line == line && all[j].x0 <= end.x1) {
          if (all[j].x1 > end.x1) end = all[j];
          ++j;
        }
        merged.push_back({start, end});
        i = j;
      }
      if (inward) {
        // The inner offset: the enclosed gaps, entered at the end of the stretch before
        // and left at the start of the one after.
        for (std::size_t m = 1; m < merged.size(); ++m) {
          Vec3 p;
          p[au] = pu[line % nu] + d;
          p[av] = pv[line / nu] + d;
          p[axis] = 0.5 * (merged[m - 1].second.x1 + merged[m].first.x0) + origin[axis];
          if (!enclosed(p)) continue;
          crossing(merged[m - 1].second, merged[m - 1].second.x1, 1);
          crossing(merged[m].first, merged[m].first.x0, -1);
          ++gaps_filled;
        }
        continue;
      }
      if (enclosed && merged.size() > 1) {
        std::size_t k = 0;
        for (std::size_t m = 1; m < merged.size(); ++m) {
          Vec3 p;
          p[au] = pu[line % nu] + d;
          p[av] = pv[line / nu] + d;
          p[axis] = 0.5 * (merged[k].second.x1 + merged[m].first.x0) + origin[axis];
          if (enclosed(p)) {
            merged[k].second = merged[m].second;
            ++gaps_filled;
          } else {
            merged[++k] = merged[m];
          }
        }
        merged.resize(k + 1);
      }
      // Beyond the grid's first or last plane the line's ends are outside anyway (the
      // frame's padding holds the offset).
      for (const auto& [start, end] : merged) {
        crossing(start, start.x0, 1);
        crossing(end, end.x1, -1);
      }
    }
  }
  if (stats) {
    stats->intervals = evaluated;
    stats->gaps_filled = gaps_filled;
  }
  return hermite_from_crossings(frame, std::move(crossings));
}

}  // namespace octomesh
