// Hermite data of an offset: the set of points within a distance of the input's triangles,
// found exactly on every grid line. Each triangle is convex, so the points of a line within
// the distance of it form one interval; the line's crossings are the ends of the union of
// those intervals, each with the normal from its triangle's closest point.
#include <tbb/enumerable_thread_specific.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <span>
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
  /// Per edge i (corner i to corner i + 1) its length, and (when not flat) n the unit
  /// normal: what line_interval needs of the triangle whatever the line, computed once
  /// (the edges' directions and in-plane normals, three times the memory, it computes as
  /// it goes: a triangle's are needed on few lines, and fresh memory is slow to touch).
  double len[3];
  Vec3 n;
  /// The triangle a, b, c (flat when its area is negligible against its sides), prepared.
  static Tri of(const Vec3& a, const Vec3& b, const Vec3& c) {
    Tri x;
    x.a = a, x.b = b, x.c = c;
    const double scale = std::max({(b - a).squaredNorm(), (c - a).squaredNorm(), (c - b).squaredNorm()});
    x.flat = !((b - a).cross(c - a).squaredNorm() > 1e-24 * scale * scale);
    x.prepare();
    return x;
  }
  void prepare() {
    const Vec3* v[3] = {&a, &b, &c};
    if (!flat) {
      n = (b - a).cross(c - a);
      n.normalize();
    }
    for (int i = 0; i < 3; ++i) len[i] = (*v[(i + 1) % 3] - *v[i]).norm();
  }
  Vec3 closest(const Vec3& p) const {
    if (!flat) return closest_point_on_triangle(p, a, b, c);
    Vec3 best = closest_on_segment(p, a, b);
    for (const Vec3& q : {closest_on_segment(p, b, c), closest_on_segment(p, c, a)})
      if ((q - p).squaredNorm() < (best - p).squaredNorm()) best = q;
    return best;
  }
  double distance(const Vec3& p) const { return (closest(p) - p).norm(); }
};

/// Where s stays within [lo, hi] given c0 + s c1 >= 0 (a half-space along the line).
void clip(double c0, double c1, double& lo, double& hi) {
  if (c1 > 0) lo = std::max(lo, -c0 / c1);
  else if (c1 < 0) hi = std::min(hi, -c0 / c1);
  else if (c0 < 0) lo = 1, hi = 0;  // parallel and outside
}

/// The smallest interval holding those added (the non-empty ones): a convex set's
/// intersection with a line, from its pieces'.
struct Hull {
  double lo = std::numeric_limits<double>::infinity(), hi = -std::numeric_limits<double>::infinity();
  void add(double a, double b) {
    if (!(a < b)) return;
    lo = std::min(lo, a);
    hi = std::max(hi, b);
  }
  bool get(double& a, double& b) const {
    if (!(lo < hi)) return false;
    a = lo, b = hi;
    return true;
  }
};

/// Where k2 s^2 + 2 k1 s + k0 < 0 (k2 > 0), into [lo, hi]; false when nowhere. The roots
/// in the stable form (no cancellation between -k1 and the root of the discriminant).
bool below_zero(double k2, double k1, double k0, double& lo, double& hi) {
  const double disc = k1 * k1 - k2 * k0;
  if (!(disc > 0)) return false;
  const double q = -(k1 + std::copysign(std::sqrt(disc), k1));
  double r0 = q / k2, r1 = q != 0 ? k0 / q : -r0;
  if (r0 > r1) std::swap(r0, r1);
  lo = r0, hi = r1;
  return true;
}

/// The points of the line p + s e_axis (p[axis] = 0) within `distance` of the triangle, in
/// closed form: the distance's sublevel set is the triangle's Minkowski sum with a ball,
/// the union of the prism over the triangle (its plane +- the distance), the cylinders about
/// its edges and the balls about its corners; it is convex, so the line meets it in one
/// interval, from the least start to the greatest end of the pieces' intervals (each
/// a quadratic or linear inequality in s). False when the line misses it.
bool line_interval(const Tri& x, const Vec3& p, int axis, double distance, double& s0, double& s1) {
  const double d2 = distance * distance;
  Hull hull;
  auto add = [&](double lo, double hi) { hull.add(lo, hi); };
  const Vec3 e = Vec3::Unit(axis);
  const Vec3* v[3] = {&x.a, &x.b, &x.c};
  for (int i = 0; i < 3; ++i) {
    // The ball about a corner: (s - v_axis)^2 + r^2 < D^2, r the line's distance to it.
    const Vec3 q = p - *v[i];
    const double r2 = q.squaredNorm() - q[axis] * q[axis];
    if (r2 < d2) {
      const double h = std::sqrt(d2 - r2);
      add((*v[i])[axis] - h, (*v[i])[axis] + h);
    }
    // The cylinder about the edge u -> w, between the planes through its ends.
    const double len = x.len[i];
    if (!(len > 0)) continue;
    const Vec3 t = (*v[(i + 1) % 3] - *v[i]) / len;
    const Vec3 A = e - e.dot(t) * t, B = q - q.dot(t) * t;  // q = p - u
    double lo = -std::numeric_limits<double>::infinity(), hi = -lo;
    const double aa = A.squaredNorm();
    if (aa > 1e-30) {
      if (!below_zero(aa, A.dot(B), B.squaredNorm() - d2, lo, hi)) continue;
    } else if (!(B.squaredNorm() < d2)) {
      continue;  // along the edge, farther than the distance
    }
    clip(q.dot(t), e.dot(t), lo, hi);        // (x - u) . t >= 0
    clip(len - q.dot(t), -e.dot(t), lo, hi);  // (x - u) . t <= len
    add(lo, hi);
  }
  if (!x.flat) {
    // The prism: within the distance of the plane, over the triangle.
    const Vec3& n = x.n;
    double lo = -std::numeric_limits<double>::infinity(), hi = -lo;
    const double h = n.dot(p - x.a), dn = n[axis];
    clip(distance - h, -dn, lo, hi);  // n . (x - a) <= D
    clip(distance + h, dn, lo, hi);   // n . (x - a) >= -D
    for (int i = 0; i < 3 && lo < hi; ++i) {
      const Vec3 m = n.cross(*v[(i + 1) % 3] - *v[i]);  // in the plane, into the triangle
      clip(m.dot(p - *v[i]), m[axis], lo, hi);
    }
    add(lo, hi);
  }
  return hull.get(s0, s1);
}

/// The row y of a plane (coordinates x, y) within `distance` of a triangle there (a
/// triangle's shadow across an axis): its points x in [x0, x1], the union of the triangle's
/// own, its edges' strips (between the lines through their ends) and its corners' discs, as
/// line_interval does in space. False when the row misses it.
bool row_range(const Eigen::Vector2d (&c)[3], double y, double distance, double& x0, double& x1) {
  const double d2 = distance * distance;
  Hull hull;
  auto add = [&](double lo, double hi) { hull.add(lo, hi); };
  // A point of the row is (x, y): each constraint below is c0 + x c1 >= 0.
  const double twice_area = (c[1] - c[0]).x() * (c[2] - c[0]).y() - (c[1] - c[0]).y() * (c[2] - c[0]).x();
  double tlo = -std::numeric_limits<double>::infinity(), thi = -tlo;
  for (int i = 0; i < 3; ++i) {
    const Eigen::Vector2d& u = c[i];
    const Eigen::Vector2d& w = c[(i + 1) % 3];
    if (std::abs(y - u.y()) < distance) {
      const double h = std::sqrt(d2 - (y - u.y()) * (y - u.y()));
      add(u.x() - h, u.x() + h);
    }
    const Eigen::Vector2d e = w - u;
    const double len = e.norm();
    // Inside the triangle: left of every edge (counter-clockwise), or right of every one.
    const Eigen::Vector2d left(-e.y(), e.x());
    const double side = twice_area > 0 ? 1 : -1;
    clip(side * left.y() * (y - u.y()) - side * left.x() * u.x(), side * left.x(), tlo, thi);
    if (!(len > 0)) continue;
    const Eigen::Vector2d t = e / len, n(-t.y(), t.x());
    double lo = -std::numeric_limits<double>::infinity(), hi = -lo;
    // |n . (p - u)| <= D and 0 <= t . (p - u) <= len, with p - u = (x - u.x, y - u.y).
    const double ny = n.y() * (y - u.y()) - n.x() * u.x(), ty = t.y() * (y - u.y()) - t.x() * u.x();
    clip(distance - ny, -n.x(), lo, hi);
    clip(distance + ny, n.x(), lo, hi);
    clip(ty, t.x(), lo, hi);
    clip(len - ty, -t.x(), lo, hi);
    add(lo, hi);
  }
  if (twice_area != 0) add(tlo, thi);
  return hull.get(x0, x1);
}

/// The grid lines (planes perturbed by d, as the grid's lines are) from lo to hi along an
/// axis: plane indices [first, second).
std::pair<std::size_t, std::size_t> lines_between(const Frame& frame, int axis, double lo, double hi) {
  const double d = frame.perturbation();
  return {frame.plane_at_or_above(axis, lo - d), frame.plane_at_or_above(axis, hi - d)};
}

/// The squared distance between the segments p0-p1 and q0-q1: the closest points'
/// parameters from the stationary point of the distance, clamped to [0, 1] each in turn.
double segments_distance2(const Vec3& p0, const Vec3& p1, const Vec3& q0, const Vec3& q1) {
  const Vec3 d1 = p1 - p0, d2 = q1 - q0, r = p0 - q0;
  const double a = d1.squaredNorm(), e = d2.squaredNorm(), f = d2.dot(r);
  if (!(a > 0) && !(e > 0)) return r.squaredNorm();
  double s = 0, t = 0;
  if (!(a > 0)) {
    t = std::clamp(f / e, 0.0, 1.0);
  } else {
    const double c = d1.dot(r);
    if (!(e > 0)) {
      s = std::clamp(-c / a, 0.0, 1.0);
    } else {
      const double b = d1.dot(d2), denom = a * e - b * b;
      s = denom > 0 ? std::clamp((b * f - c * e) / denom, 0.0, 1.0) : 0.0;
      t = (b * s + f) / e;
      if (t < 0) t = 0, s = std::clamp(-c / a, 0.0, 1.0);
      else if (t > 1) t = 1, s = std::clamp((b - c) / a, 0.0, 1.0);
    }
  }
  return (p0 + s * d1 - (q0 + t * d2)).squaredNorm();
}

/// The distance between two triangles that do not cross each other: the least of their
/// corners' distances to the other and their edges' distances to each other's.
double triangles_distance(const Tri& x, const Tri& y) {
  double best = std::numeric_limits<double>::infinity();
  for (const Vec3* p : {&x.a, &x.b, &x.c}) best = std::min(best, y.distance(*p));
  for (const Vec3* p : {&y.a, &y.b, &y.c}) best = std::min(best, x.distance(*p));
  const Vec3* u[3] = {&x.a, &x.b, &x.c};
  const Vec3* v[3] = {&y.a, &y.b, &y.c};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      best = std::min(best, std::sqrt(segments_distance2(*u[i], *u[(i + 1) % 3], *v[j], *v[(j + 1) % 3])));
  return best;
}

struct Interval {
  std::uint64_t line;
  double x0, x1;      // the line's points within the distance (relative to the origin)
  std::uint32_t tri;  // the triangle
};

/// A triangle's shadow across an axis (its corners' other two coordinates, in axis order)
/// as the bounds of its intervals on that axis's lines need it: the corners' extent along
/// the axis, and each edge's outward unit normal and offset (out . x <= off inside), when
/// the shadow has area.
struct Shadow {
  double lo, hi;
  Eigen::Vector2d out[3];
  double off[3];
  bool area;
  static Shadow of(const Tri& x, int axis, double lo, double hi) {
    Shadow s;
    s.lo = lo, s.hi = hi;
    s.area = false;
    const int au = (axis + 1) % 3, av = (axis + 2) % 3;
    const Eigen::Vector2d c[3] = {{x.a[au], x.a[av]}, {x.b[au], x.b[av]}, {x.c[au], x.c[av]}};
    const double twice = (c[1] - c[0]).x() * (c[2] - c[0]).y() - (c[1] - c[0]).y() * (c[2] - c[0]).x();
    const double scale = std::max({(c[1] - c[0]).squaredNorm(), (c[2] - c[0]).squaredNorm(), (c[2] - c[1]).squaredNorm()});
    if (!(std::abs(twice) > 1e-12 * scale)) return s;
    for (int i = 0; i < 3; ++i) {
      const Eigen::Vector2d e = c[(i + 1) % 3] - c[i];
      const double len = e.norm();
      if (!(len > 0)) return s;
      s.out[i] = (twice > 0 ? Eigen::Vector2d(e.y(), -e.x()) : Eigen::Vector2d(-e.y(), e.x())) / len;
      s.off[i] = s.out[i].dot(c[i]);
    }
    s.area = true;
    return s;
  }
};

}  // namespace

namespace {
/// The bucket side of a thickening of triangles whose bounds, grown by `reach`, span
/// lo..hi: four reaches, or coarser where they spread far (at most 256 a side).
double bucket_side(double reach, const Vec3& lo, const Vec3& hi) { return std::max(4 * reach, (hi - lo).maxCoeff() / 256); }
/// The bucket of coordinate x, buckets `side` wide from `origin`.
std::uint64_t bucket_of(double x, double origin, double side) {
  return static_cast<std::uint64_t>(std::max(0.0, std::floor((x - origin) / side)));
}
/// A triangle's bounds grown by `reach`.
void grown_bounds(const Vec3& a, const Vec3& b, const Vec3& c, double reach, Vec3& lo, Vec3& hi) {
  lo = a.cwiseMin(b).cwiseMin(c) - Vec3::Constant(reach);
  hi = a.cwiseMax(b).cwiseMax(c) + Vec3::Constant(reach);
}
/// The buckets across `axis` that the bounds lo..hi meet.
std::uint64_t buckets_met(int axis, const Vec3& lo, const Vec3& hi, const Vec3& origin, double side) {
  const int au = (axis + 1) % 3, av = (axis + 2) % 3;
  return (bucket_of(hi[au], origin[au], side) - bucket_of(lo[au], origin[au], side) + 1) *
         (bucket_of(hi[av], origin[av], side) - bucket_of(lo[av], origin[av], side) + 1);
}
}  // namespace

struct Thickening::Impl {
  std::vector<Tri> tris;             // local coordinates (the scene's)
  std::vector<Vec3> lo, hi;          // their bounds grown by `reach`
  double reach = 0, bucket = 0;
  Vec3 origin = Vec3::Zero();        // the least grown bound
  Vec3 all_lo = Vec3::Zero(), all_hi = Vec3::Zero();
  // Per axis: (bucket key across the axis, triangle), sorted.
  std::array<std::vector<std::pair<std::uint64_t, std::uint32_t>>, 3> buckets;
  std::uint64_t cell(double x, int k) const { return bucket_of(x, origin[k], bucket); }
  std::uint64_t key(int axis, double u, double v) const {
    return cell(u, (axis + 1) % 3) << 32 | cell(v, (axis + 2) % 3);
  }
  /// The triangles registered in the bucket of the point across the axis.
  std::span<const std::pair<std::uint64_t, std::uint32_t>> at(int axis, const Vec3& p) const {
    const auto& b = buckets[axis];
    const std::uint64_t k = key(axis, p[(axis + 1) % 3], p[(axis + 2) % 3]);
    const auto first = std::lower_bound(b.begin(), b.end(), std::make_pair(k, std::uint32_t(0)));
    auto last = first;
    while (last != b.end() && last->first == k) ++last;
    return {first, last};
  }
};

double Thickening::bytes(const Scene& scene, const std::vector<std::uint32_t>& triangles, double distance) {
  if (triangles.empty()) return 0;
  const double reach = 4 * distance;
  std::vector<Vec3> lo(triangles.size()), hi(triangles.size());
  Vec3 all_lo = Vec3::Constant(std::numeric_limits<double>::infinity()), all_hi = -all_lo;
  for (std::size_t i = 0; i < triangles.size(); ++i) {
    const std::uint32_t t = triangles[i];
    grown_bounds(scene.local_vertex(t, 0), scene.local_vertex(t, 1), scene.local_vertex(t, 2), reach, lo[i], hi[i]);
    all_lo = all_lo.cwiseMin(lo[i]);
    all_hi = all_hi.cwiseMax(hi[i]);
  }
  const double side = bucket_side(reach, all_lo, all_hi);
  double entries = 0;
  for (std::size_t i = 0; i < triangles.size(); ++i)
    for (int axis = 0; axis < 3; ++axis) entries += static_cast<double>(buckets_met(axis, lo[i], hi[i], all_lo, side));
  // The triangles' copies (the list, a prepared triangle and its bounds each) and the
  // buckets (one entry per axis and bucket a triangle's bounds meet).
  const double per_triangle = sizeof(std::uint32_t) + sizeof(Tri) + 2 * sizeof(Vec3);
  return static_cast<double>(triangles.size()) * per_triangle + entries * sizeof(std::pair<std::uint64_t, std::uint32_t>);
}

std::size_t Thickening::memory_bytes() const {
  std::size_t b = triangles_.capacity() * sizeof(std::uint32_t) + impl_->tris.capacity() * sizeof(Tri) +
                  (impl_->lo.capacity() + impl_->hi.capacity()) * sizeof(Vec3);
  for (const auto& bucket : impl_->buckets) b += bucket.capacity() * sizeof(bucket[0]);
  return b;
}

Thickening::Thickening(const Scene& scene, std::vector<std::uint32_t> triangles, double distance)
    : triangles_(std::move(triangles)), distance_(distance), impl_(std::make_unique<Impl>()) {
  if (!(distance > 0) || !std::isfinite(distance)) throw GridError("a thickening needs a distance > 0");
  std::sort(triangles_.begin(), triangles_.end());
  triangles_.erase(std::unique(triangles_.begin(), triangles_.end()), triangles_.end());
  Impl& m = *impl_;
  const std::size_t n = triangles_.size();
  m.tris.resize(n);
  m.lo.resize(n);
  m.hi.resize(n);
  m.reach = 4 * distance;
  m.all_lo = Vec3::Constant(std::numeric_limits<double>::infinity());
  m.all_hi = -m.all_lo;
  for (std::size_t i = 0; i < n; ++i) {
    const Tri& x = m.tris[i] = Tri::of(scene.local_vertex(triangles_[i], 0), scene.local_vertex(triangles_[i], 1),
                                       scene.local_vertex(triangles_[i], 2));
    grown_bounds(x.a, x.b, x.c, m.reach, m.lo[i], m.hi[i]);
    m.all_lo = m.all_lo.cwiseMin(m.lo[i]);
    m.all_hi = m.all_hi.cwiseMax(m.hi[i]);
  }
  if (n == 0) return;
  m.origin = m.all_lo;
  m.bucket = bucket_side(m.reach, m.all_lo, m.all_hi);
  for (int axis = 0; axis < 3; ++axis) {
    const int au = (axis + 1) % 3, av = (axis + 2) % 3;
    auto& b = m.buckets[axis];
    std::size_t entries = 0;
    for (std::size_t i = 0; i < n; ++i) entries += buckets_met(axis, m.lo[i], m.hi[i], m.origin, m.bucket);
    b.reserve(entries);
    for (std::size_t i = 0; i < n; ++i)
      for (std::uint64_t u = m.cell(m.lo[i][au], au); u <= m.cell(m.hi[i][au], au); ++u)
        for (std::uint64_t v = m.cell(m.lo[i][av], av); v <= m.cell(m.hi[i][av], av); ++v)
          b.push_back({u << 32 | v, static_cast<std::uint32_t>(i)});
    std::sort(b.begin(), b.end());
  }
}

Thickening::~Thickening() = default;

double Thickening::area() const {
  double a = 0;
  for (const Tri& x : impl_->tris) a += 0.5 * (x.b - x.a).cross(x.c - x.a).norm();
  return a;
}

void Thickening::line_stretches(int axis, const Vec3& from, std::vector<Stretch>& out) const {
  out.clear();
  const Impl& m = *impl_;
  if (m.tris.empty()) return;
  const int au = (axis + 1) % 3, av = (axis + 2) % 3;
  if (from[au] < m.all_lo[au] || from[au] > m.all_hi[au] || from[av] < m.all_lo[av] || from[av] > m.all_hi[av]) return;
  Vec3 p = from;
  p[axis] = 0;
  struct Found {
    double s0, s1;
    std::uint32_t tri;
  };
  std::vector<Found> found;
  for (const auto& [key, i] : m.at(axis, p)) {
    if (p[au] < m.lo[i][au] || p[au] > m.hi[i][au] || p[av] < m.lo[i][av] || p[av] > m.hi[i][av]) continue;
    double s0, s1;
    if (line_interval(m.tris[i], p, axis, distance_, s0, s1)) found.push_back({s0, s1, i});
  }
  std::sort(found.begin(), found.end(),
            [](const Found& a, const Found& b) { return a.s0 != b.s0 ? a.s0 < b.s0 : a.tri < b.tri; });
  auto normal = [&](std::uint32_t i, double s, double away) {
    Vec3 q = p;
    q[axis] = s;
    Vec3 n = q - m.tris[i].closest(q);
    if (n.norm() > 0) return Vec3(n.normalized());
    return Vec3(Vec3::Unit(axis) * away);
  };
  detail::each_union(
      found.begin(), found.end(), [](const Found& f) { return f.s0; }, [](const Found& f) { return f.s1; },
      [&](const Found& start, const Found& end) {
        out.push_back({start.s0, end.s1, normal(start.tri, start.s0, -1), normal(end.tri, end.s1, 1)});
      });
}

template <class F>
bool Thickening::any_meeting(const Vec3& lo, const Vec3& hi, F&& f) const {
  const Impl& m = *impl_;
  if (m.tris.empty()) return false;
  // The triangles whose bounds grown by m.reach meet the box, from the buckets across
  // axis 0 (each holds every triangle whose grown bounds meet it); all are looked at for a
  // box over very many buckets.
  if ((lo.array() > m.all_hi.array()).any() || (hi.array() < m.all_lo.array()).any()) return false;
  auto meets = [&](std::uint32_t i) {
    if ((m.lo[i].array() > hi.array()).any() || (m.hi[i].array() < lo.array()).any()) return false;
    return f(i);
  };
  const std::uint64_t u0 = m.cell(lo[1], 1), u1 = m.cell(hi[1], 1), v0 = m.cell(lo[2], 2), v1 = m.cell(hi[2], 2);
  if ((u1 - u0 + 1) * (v1 - v0 + 1) > 1024) {
    for (std::uint32_t i = 0; i < m.tris.size(); ++i)
      if (meets(i)) return true;
    return false;
  }
  const auto& b = m.buckets[0];
  for (std::uint64_t u = u0; u <= u1; ++u)
    for (auto it = std::lower_bound(b.begin(), b.end(), std::make_pair(u << 32 | v0, std::uint32_t(0)));
         it != b.end() && it->first <= (u << 32 | v1); ++it)
      if (meets(it->second)) return true;
  return false;
}

bool Thickening::near(const Vec3& lo, const Vec3& hi, double margin) const {
  const Impl& m = *impl_;
  if (m.tris.empty()) return false;
  // Within the distance of a triangle somewhere in the box: its centre within that plus
  // half the box's diagonal (tight to the box's size). The triangles' bounds are grown
  // by m.reach; the box is grown by what the reach exceeds it.
  const Vec3 centre = 0.5 * (lo + hi);
  const double reach = distance_ + margin + 0.5 * (hi - lo).norm();
  const Vec3 g = Vec3::Constant(std::max(0.0, reach - m.reach));
  return any_meeting(lo - g, hi + g, [&](std::uint32_t i) {
    return (m.tris[i].closest(centre) - centre).squaredNorm() <= reach * reach;
  });
}

bool Thickening::within(const Vec3& a, const Vec3& b, const Vec3& c, double most) const {
  const Impl& m = *impl_;
  const Tri x = Tri::of(a, b, c);
  // The triangle's bounds grown by `most`, beyond what the triangles' own are grown by.
  const Vec3 g = Vec3::Constant(std::max(0.0, most - m.reach));
  return any_meeting(a.cwiseMin(b).cwiseMin(c) - g, a.cwiseMax(b).cwiseMax(c) + g,
                     [&](std::uint32_t i) { return triangles_distance(x, m.tris[i]) <= most; });
}

bool Thickening::closest(const Vec3& p, double most, Vec3& out) const {
  const Impl& m = *impl_;
  if (m.tris.empty() || (p.array() < m.all_lo.array()).any() || (p.array() > m.all_hi.array()).any()) return false;
  double best = std::numeric_limits<double>::infinity();
  for (const auto& [key, i] : m.at(0, p)) {
    if ((p.array() < m.lo[i].array()).any() || (p.array() > m.hi[i].array()).any()) continue;
    const Vec3 c = m.tris[i].closest(p);
    const double d = (c - p).norm();
    if (d < best) best = d, out = c;
  }
  return best <= most;
}

double Thickening::distance_to(const Vec3& p, double most) const {
  Vec3 c;
  return closest(p, most, c) ? (c - p).norm() : std::numeric_limits<double>::infinity();
}

double offset_line_pairs(const TriangleMesh& mesh, const Frame& frame, double distance) {
  // Counted in integers (the same sum in any order), in parallel.
  const std::uint64_t pairs = tbb::parallel_reduce(
      tbb::blocked_range<std::size_t>(0, mesh.triangle_count()), std::uint64_t(0),
      [&](const tbb::blocked_range<std::size_t>& r, std::uint64_t sum) {
        for (std::size_t t = r.begin(); t < r.end(); ++t) {
          const Vec3 a = corner(mesh, t, 0), b = corner(mesh, t, 1), c = corner(mesh, t, 2);
          const Vec3 lo = a.cwiseMin(b).cwiseMin(c), hi = a.cwiseMax(b).cwiseMax(c);
          for (int axis = 0; axis < 3; ++axis) {
            std::uint64_t lines = 1;
            for (const int k : {(axis + 1) % 3, (axis + 2) % 3}) {
              const auto [first, last] = lines_between(frame, k, lo[k] - distance, hi[k] + distance);
              lines *= last - first;
            }
            sum += lines;
          }
        }
        return sum;
      },
      std::plus<>());
  return static_cast<double>(pairs);
}

HermiteGrid offset_hermite(const TriangleMesh& mesh, const Frame& frame, double distance, OffsetStats* stats,
                           const std::function<bool(const Vec3&)>& enclosed, bool inward) {
  if (!(distance > 0) || !std::isfinite(distance)) throw GridError("an offset needs a distance > 0");
  if (inward && !enclosed) throw GridError("an inner offset needs to know which points are enclosed");
  const std::size_t nt = mesh.triangle_count();
  const Vec3 origin = frame.centre();
  const double d = frame.perturbation();
  UninitializedVector<Tri> tris(nt);  // filled in parallel, not first zeroed by one thread
  tbb::parallel_for(std::size_t(0), nt, [&](std::size_t t) {
    tris[t] = Tri::of(corner(mesh, t, 0) - origin, corner(mesh, t, 1) - origin, corner(mesh, t, 2) - origin);
  });
  std::array<std::vector<std::pair<std::uint64_t, Crossing>>, 3> crossings;
  std::size_t evaluated = 0, left_out = 0, gaps_filled = 0;
  for (int axis = 0; axis < 3; ++axis) {
    const int au = (axis + 1) % 3, av = (axis + 2) % 3;
    const auto& pu = frame.planes(au);
    const auto& pv = frame.planes(av);
    const std::uint64_t nu = pu.size();
    // The lines in rows across the other axis with more planes (`ra`, the rows along it;
    // `ca` the columns, a row's lines), so that there are many rows to share out, each
    // with few lines; a line's key stays u + nu v.
    const int ra = pv.size() >= pu.size() ? av : au, ca = ra == av ? au : av;
    const auto& pr = frame.planes(ra);
    const auto& pc = frame.planes(ca);
    const std::uint64_t nc = pc.size();
    auto key = [&](std::uint64_t row, std::uint64_t col) { return ra == av ? col + nu * row : row + nu * col; };
    auto column = [&](std::uint64_t line) { return ra == av ? line % nu : line / nu; };
    // The rows each triangle's bounds reach within the distance, and its columns there;
    // then the triangles of each row, in triangle order.
    std::vector<std::array<std::uint32_t, 4>> reach(nt);  // c0, c1, r0, r1
    UninitializedVector<Shadow> shadows(nt);
    tbb::parallel_for(std::size_t(0), nt, [&](std::size_t t) {
      const Tri& x = tris[t];
      const Vec3 lo = x.a.cwiseMin(x.b).cwiseMin(x.c), hi = x.a.cwiseMax(x.b).cwiseMax(x.c);
      shadows[t] = Shadow::of(x, axis, lo[axis], hi[axis]);
      const auto [c0, c1] = lines_between(frame, ca, lo[ca] - distance + origin[ca], hi[ca] + distance + origin[ca]);
      const auto [r0, r1] = lines_between(frame, ra, lo[ra] - distance + origin[ra], hi[ra] + distance + origin[ra]);
      reach[t] = {static_cast<std::uint32_t>(c0), static_cast<std::uint32_t>(c1), static_cast<std::uint32_t>(r0),
                  static_cast<std::uint32_t>(r1)};
    });
    const std::size_t rows = pr.size();
    std::vector<std::size_t> row_first(rows + 1, 0);
    for (const auto& r : reach)
      for (std::uint32_t v = r[2]; v < r[3]; ++v) ++row_first[v + 1];
    for (std::size_t v = 0; v < rows; ++v) row_first[v + 1] += row_first[v];
    std::vector<std::uint32_t> row_tris(row_first[rows]);
    {
      std::vector<std::size_t> fill(row_first.begin(), row_first.end() - 1);
      for (std::uint32_t t = 0; t < nt; ++t)
        for (std::uint32_t v = reach[t][2]; v < reach[t][3]; ++v) row_tris[fill[v]++] = t;
    }
    // The union per line: each merged interval's ends are crossings, entering at its start
    // and leaving at its end, the normal away from the triangle that ends it. Row by row
    // in parallel (each row's intervals made, sorted and joined on their own: no sort of
    // every interval, and the winding number at the gaps is most of the time on a closed
    // part), joined in row order (hermite_from_crossings puts them in line order).
    const auto& pa = frame.planes(axis);
    auto crossing = [&](std::vector<std::pair<std::uint64_t, Crossing>>& out, const Interval& iv, double s,
                        std::int8_t sign) {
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
      out.push_back({iv.line, c});
    };
    std::vector<std::vector<std::pair<std::uint64_t, Crossing>>> parts(rows);
    std::vector<std::size_t> gaps(rows, 0), made(rows, 0), inside(rows, 0);
    // A (triangle, line) pair of the row, with bounds of its interval (o0, o1: the
    // corners' extent along the axis, grown by w, as far as a point within the distance of
    // the triangle can lie beyond it at the line's distance from the shadow).
    struct Pair {
      std::uint64_t line;
      double w, o0, o1;
      std::uint32_t tri;
    };
    // Lines with fewer pairs have every interval computed.
    constexpr std::size_t few = 8;
    // Above the rounding of the bounds and of the intervals (a corner ball's half-width, a
    // square root of a difference of squares of coordinates, is off by up to about 1e-8 of
    // them).
    double extent = 0;
    for (int k = 0; k < 3; ++k)
      extent = std::max({extent, std::abs(frame.planes(k).front() - origin[k]), std::abs(frame.planes(k).back() - origin[k])});
    const double slack = 1e-5 * distance + 1e-7 * extent;
    struct Scratch {
      std::vector<Pair> pairs;
      std::vector<std::uint32_t> count, order;
      std::vector<std::uint64_t> nearest;             // a line's pairs, the widest bounds first
      std::vector<std::pair<double, double>> joined;  // the union of the intervals computed so far
      std::vector<Interval> found;
      std::vector<std::pair<Interval, Interval>> merged;  // (start, end) per merged interval
    };
    tbb::enumerable_thread_specific<Scratch> scratch;
    tbb::parallel_for(std::size_t(0), rows, [&](std::size_t v) {
      if (row_first[v] == row_first[v + 1]) return;
      Scratch& sc = scratch.local();
      auto& pairs = sc.pairs;
      pairs.clear();
      const double y = pr[v] + d - origin[ra];
      for (std::size_t k = row_first[v]; k < row_first[v + 1]; ++k) {
        const std::uint32_t t = row_tris[k];
        const Tri& x = tris[t];
        const Shadow& sh = shadows[t];
        // The triangle's shadow across the axis: a line is at least as far from the
        // triangle as its point is from the shadow, so in the row only the lines within
        // the distance of the shadow are looked at.
        const Eigen::Vector2d shadow[3] = {{x.a[ca], x.a[ra]}, {x.b[ca], x.b[ra]}, {x.c[ca], x.c[ra]}};
        double r0, r1;
        if (!row_range(shadow, y, distance, r0, r1)) continue;
        const auto [first, last] = lines_between(frame, ca, r0 + origin[ca], r1 + origin[ca]);
        for (std::size_t u = std::max<std::size_t>(first, reach[t][0]); u < std::min<std::size_t>(last + 1, reach[t][1]); ++u) {
          Vec3 p;
          p[ca] = pc[u] + d - origin[ca];
          p[ra] = y;
          // The line's distance from the shadow is at least its distance from each edge's
          // line it lies beyond; a point of the line within the distance of the triangle
          // then lies within sqrt(D^2 - r^2) of the corners' extent along the axis.
          double r = 0;
          if (sh.area)
            for (int i = 0; i < 3; ++i) r = std::max(r, sh.out[i].x() * p[au] + sh.out[i].y() * p[av] - sh.off[i]);
          const double w = r > 0 ? std::sqrt(std::max(0.0, distance * distance - r * r)) : distance;
          pairs.push_back({key(v, u), w, sh.lo - w - slack, sh.hi + w + slack, t});
        }
      }
      // The pairs in line order, by counting (they come in triangle order, one per line
      // and triangle, and stay so).
      auto& order = sc.order;
      {
        auto& count = sc.count;
        count.assign(nc + 1, 0);
        for (const Pair& q : pairs) ++count[column(q.line) + 1];
        for (std::uint64_t u = 0; u < nc; ++u) count[u + 1] += count[u];
        order.resize(pairs.size());
        for (std::uint32_t i = 0; i < pairs.size(); ++i) order[count[column(pairs[i].line)]++] = i;
      }
      auto& out = parts[v];
      // Per line: the merged intervals; a gap between two of them that `enclosed` says is
      // enclosed joins them (no crossings at its ends).
      auto& merged = sc.merged;
      auto& found = sc.found;
      auto& joined = sc.joined;
      for (std::size_t l = 0; l < order.size();) {
        const std::uint64_t line = pairs[order[l]].line;
        std::size_t end_of_line = l;
        while (end_of_line < order.size() && pairs[order[end_of_line]].line == line) ++end_of_line;
        Vec3 p;
        p[ca] = pc[column(line)] + d - origin[ca];
        p[ra] = y;
        p[axis] = 0;
        // The intervals, the nearest triangles' first (the widest bounds). A pair whose
        // bounds lie strictly inside a stretch of the union of those computed before it
        // adds nothing to the union of them all and starts or ends none of its stretches
        // (each_union's first and last intervals are those of the computed ones): its
        // interval is not computed.
        const bool skipping = end_of_line - l >= few;
        auto& nearest = sc.nearest;  // the pairs' indices in the order they are computed
        nearest.clear();
        for (std::size_t k = l; k < end_of_line; ++k) {
          if (!skipping) {
            nearest.push_back(order[k]);
            continue;
          }
          // By w, as float (w >= 0: its bits order it; the order is only how soon the
          // union grows), the widest first, then by the pair.
          const float w = static_cast<float>(pairs[order[k]].w);
          std::uint32_t bits;
          std::memcpy(&bits, &w, sizeof bits);
          nearest.push_back(static_cast<std::uint64_t>(~bits) << 32 | order[k]);
        }
        if (skipping) std::sort(nearest.begin(), nearest.end());
        found.clear();
        joined.clear();
        for (const std::uint64_t n : nearest) {
          const Pair& q = pairs[static_cast<std::uint32_t>(n)];
          if (skipping && !joined.empty()) {
            auto s = std::upper_bound(joined.begin(), joined.end(), q.o0,
                                      [](double x, const std::pair<double, double>& j) { return x < j.first; });
            if (s != joined.begin() && std::prev(s)->first < q.o0 && q.o1 < std::prev(s)->second) {
              ++inside[v];
              continue;
            }
          }
          double x0, x1;
          if (!line_interval(tris[q.tri], p, axis, distance, x0, x1)) continue;
          found.push_back({line, x0, x1, q.tri});
          if (!skipping) continue;
          // Into the union, as each_union joins (touching stretches are one).
          auto lo = std::lower_bound(joined.begin(), joined.end(), x0,
                                     [](const std::pair<double, double>& j, double x) { return j.second < x; });
          auto hi = lo;
          double a = x0, b = x1;
          for (; hi != joined.end() && hi->first <= x1; ++hi) a = std::min(a, hi->first), b = std::max(b, hi->second);
          if (lo == hi) {
            joined.insert(lo, {a, b});
          } else {
            *lo = {a, b};
            joined.erase(std::next(lo), hi);
          }
        }
        made[v] += found.size();
        if (found.size() > 1)
          std::sort(found.begin(), found.end(),
                    [](const Interval& a, const Interval& b) { return a.x0 != b.x0 ? a.x0 < b.x0 : a.tri < b.tri; });
        l = end_of_line;
        merged.clear();
        detail::each_union(
            found.begin(), found.end(), [](const Interval& iv) { return iv.x0; },
            [](const Interval& iv) { return iv.x1; },
            [&](const Interval& start, const Interval& end) { merged.push_back({start, end}); });
        auto middle = [&](double a, double b) {
          Vec3 p;
          p[au] = pu[line % nu] + d;
          p[av] = pv[line / nu] + d;
          p[axis] = 0.5 * (a + b) + origin[axis];
          return p;
        };
        if (inward) {
          // The inner offset: the enclosed gaps, entered at the end of the stretch before
          // and left at the start of the one after.
          for (std::size_t m = 1; m < merged.size(); ++m) {
            if (!enclosed(middle(merged[m - 1].second.x1, merged[m].first.x0))) continue;
            crossing(out, merged[m - 1].second, merged[m - 1].second.x1, 1);
            crossing(out, merged[m].first, merged[m].first.x0, -1);
            ++gaps[v];
          }
          continue;
        }
        if (enclosed && merged.size() > 1) {
          std::size_t k = 0;
          for (std::size_t m = 1; m < merged.size(); ++m) {
            if (enclosed(middle(merged[k].second.x1, merged[m].first.x0))) {
              merged[k].second = merged[m].second;
              ++gaps[v];
            } else {
              merged[++k] = merged[m];
            }
          }
          merged.resize(k + 1);
        }
        // Beyond the grid's first or last plane the line's ends are outside anyway (the
        // frame's padding holds the offset).
        for (const auto& [start, end] : merged) {
          crossing(out, start, start.x0, 1);
          crossing(out, end, end.x1, -1);
        }
      }
    });
    std::size_t total = 0;
    for (const auto& part : parts) total += part.size();
    crossings[axis].reserve(total);
    for (std::size_t v = 0; v < rows; ++v) {
      crossings[axis].insert(crossings[axis].end(), parts[v].begin(), parts[v].end());
      std::vector<std::pair<std::uint64_t, Crossing>>().swap(parts[v]);
      gaps_filled += gaps[v];
      evaluated += made[v];
      left_out += inside[v];
    }
  }
  if (stats) {
    stats->intervals = evaluated;
    stats->intervals_left_out = left_out;
    stats->gaps_filled = gaps_filled;
  }
  return hermite_from_crossings(frame, std::move(crossings));
}

}  // namespace octomesh
