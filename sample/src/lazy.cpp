// Hermite data on demand (LazyHermite): grid lines cast the first time a query needs them.
#include <tbb/concurrent_unordered_map.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <limits>

#include "octomesh/sample.h"
#include "octomesh/solid.h"

namespace octomesh {

struct LazyHermite::Line {
  std::vector<Crossing> crossings;
  bool consistent = true;
};

/// A mixing hash: keys differ mostly in their high bits (the second plane index), which
/// an identity hash would put in the same bucket.
struct MixHash {
  std::size_t operator()(std::uint64_t x) const {
    x ^= x >> 33;
    x *= 0xff51afd7ed558ccdull;
    x ^= x >> 33;
    x *= 0xc4ceb9fe1a85ec53ull;
    x ^= x >> 33;
    return static_cast<std::size_t>(x);
  }
};

/// A number per LazyHermite, never reused: the key of its entries in the threads' caches.
std::atomic<std::uint64_t> next_lazy_id{1};

struct LazyHermite::Impl {
  const std::uint64_t id = next_lazy_id++;
  tbb::concurrent_unordered_map<std::uint64_t, Line, MixHash> lines;  // never erased: lines stay in place
  tbb::concurrent_unordered_map<std::uint64_t, std::uint8_t, MixHash> states;  // winding number's, per vertex
  std::vector<std::uint8_t> boundary;  // open input: per triangle, bit c for its edge c -> c + 1 on a rim
  std::atomic<std::size_t> by_winding{0};
  std::array<std::atomic<std::size_t>, 3> cast{}, raw{}, crossings{}, tangent{}, inconsistent{};
};

namespace {

std::uint64_t line_key(int axis, std::uint32_t u, std::uint32_t v) {
  return (std::uint64_t(axis) << 60) | (std::uint64_t(v) << 30) | u;
}

/// Plane i of an axis; beyond the last plane the last spacing goes on.
double plane_at(const Frame& f, int a, std::uint32_t i) {
  const std::uint32_t n = f.cells(a);
  if (i <= n) return f.plane(a, i);
  return f.plane(a, n) + (f.plane(a, n) - f.plane(a, n - 1)) * (i - n);
}

/// Sutherland-Hodgman: the part of the convex polygon p[0..n) with x[axis] >= c (keep
/// = +1) or <= c (keep = -1); returns the new count (at most n + 1).
int clip(const Vec3* p, int n, int axis, double c, int keep, Vec3* out) {
  int m = 0;
  for (int i = 0; i < n; ++i) {
    const Vec3& a = p[i];
    const Vec3& b = p[(i + 1) % n];
    const double da = keep * (a[axis] - c), db = keep * (b[axis] - c);
    if (da >= 0) out[m++] = a;
    if ((da < 0 && db > 0) || (da > 0 && db < 0)) {
      const double t = da / (da - db);
      Vec3 x = a + t * (b - a);
      x[axis] = c;
      out[m++] = x;
    }
  }
  return m;
}


/// Per triangle, bit c set when its edge from corner c to c + 1 belongs to no other
/// triangle (an odd count of triangles on the edge: a hole's rim).
std::vector<std::uint8_t> boundary_edges(const TriangleMesh& m) {
  const std::size_t nt = m.triangle_count();
  std::vector<std::pair<std::uint64_t, std::uint32_t>> edges(3 * nt);  // (edge, triangle * 3 + c)
  for (std::size_t t = 0; t < nt; ++t)
    for (int c = 0; c < 3; ++c) {
      const std::uint64_t a = m.tri[3 * t + c], b = m.tri[3 * t + (c + 1) % 3];
      edges[3 * t + c] = {std::min(a, b) << 32 | std::max(a, b), static_cast<std::uint32_t>(3 * t + c)};
    }
  std::sort(edges.begin(), edges.end());
  std::vector<std::uint8_t> out(nt, 0);
  for (std::size_t i = 0; i < edges.size();) {
    std::size_t j = i;
    while (j < edges.size() && edges[j].first == edges[i].first) ++j;
    if ((j - i) % 2 == 1)
      for (std::size_t k = i; k < j; ++k) out[edges[k].second / 3] |= std::uint8_t(1u << (edges[k].second % 3));
    i = j;
  }
  return out;
}

/// Whether the segment a-b meets the box [lo, hi] (slabs).
bool segment_meets_box(const Vec3& a, const Vec3& b, const Vec3& lo, const Vec3& hi) {
  double t0 = 0, t1 = 1;
  for (int k = 0; k < 3; ++k) {
    const double d = b[k] - a[k];
    if (d == 0) {
      if (a[k] < lo[k] || a[k] > hi[k]) return false;
      continue;
    }
    double u = (lo[k] - a[k]) / d, v = (hi[k] - a[k]) / d;
    if (u > v) std::swap(u, v);
    t0 = std::max(t0, u);
    t1 = std::min(t1, v);
    if (t0 > t1) return false;
  }
  return true;
}

}  // namespace

LazyHermite::LazyHermite(const Scene& scene, const Frame& frame, const SamplingOptions& options,
                         std::shared_ptr<const WindingNumber> winding)
    : scene_(scene), frame_(frame), merge_(options.merge_fraction * frame.perturbation()),
      winding_(std::move(winding)), impl_(std::make_unique<Impl>()) {
  if (winding_) impl_->boundary = boundary_edges(scene_.mesh());
}

LazyHermite::~LazyHermite() = default;

bool LazyHermite::holds_rim(const std::array<std::uint32_t, 3>& o, std::uint32_t s,
                            const std::vector<SurfacePiece>& pieces) const {
  if (!winding_ || impl_->boundary.empty()) return false;
  const Box b = box(o, s);
  const Vec3 lo = b.lo - frame_.centre(), hi = b.hi - frame_.centre();
  for (const SurfacePiece& p : pieces) {
    const std::uint8_t bits = impl_->boundary[p.triangle];
    for (int c = 0; c < 3; ++c)
      if ((bits >> c & 1) &&
          segment_meets_box(scene_.local_vertex(p.triangle, c), scene_.local_vertex(p.triangle, (c + 1) % 3), lo, hi))
        return true;
  }
  return false;
}

void LazyHermite::cast(int axis, Vec3 local, std::vector<detail::RayCrossing>& merged, std::size_t* raw_hits,
                       std::size_t* tangent) const {
  local[axis] = frame_.plane(axis, 0) - frame_.centre()[axis];
  const double length = frame_.plane(axis, frame_.cells(axis)) - frame_.plane(axis, 0);
  std::vector<RawHit> raw;
  scene_.line_hits(axis, local, length, raw);
  if (raw_hits) *raw_hits = raw.size();
  std::vector<detail::RayHit> scratch;
  detail::merge_hits(scene_, local, Vec3::Unit(axis), raw, merge_, scratch, merged, tangent);
}

const LazyHermite::Line& LazyHermite::get(int axis, std::uint32_t u, std::uint32_t v) const {
  const std::uint64_t key = line_key(axis, u, v);
  // Each thread keeps the lines it used last, direct-mapped: a node's corners and edges
  // ask for the same few lines again and again, and the shared map's lookup was the
  // largest single cost of the build (the pinion at N = 1024: 15% of the run).
  struct Slot {
    std::uint64_t owner = 0, key = 0;
    const Line* line = nullptr;
  };
  thread_local std::array<Slot, 1024> cache;
  Slot& slot = cache[MixHash{}(key) & 1023];
  if (slot.owner == impl_->id && slot.key == key) return *slot.line;
  auto it = impl_->lines.find(key);
  if (it != impl_->lines.end()) {
    slot = {impl_->id, key, &it->second};
    return it->second;
  }
  // Cast it as sample_hermite does: the whole line, from the first plane to the last.
  const int au = (axis + 1) % 3, av = (axis + 2) % 3;
  const double d = frame_.perturbation();
  const double start = frame_.plane(axis, 0);
  Vec3 o;
  o[axis] = start;
  o[au] = frame_.plane(au, u) + d;
  o[av] = frame_.plane(av, v) + d;
  const Vec3 local = o - frame_.centre();
  std::vector<detail::RayCrossing> merged;
  std::size_t raw = 0, tangent = 0;
  cast(axis, local, merged, &raw, &tangent);
  Line line;
  line.crossings.reserve(merged.size());
  int sum = 0;
  for (const detail::RayCrossing& c : merged) {
    line.crossings.push_back({start + c.t,
                              {static_cast<float>(c.normal[0]), static_cast<float>(c.normal[1]),
                               static_cast<float>(c.normal[2])},
                              static_cast<std::int8_t>(c.sign)});
    sum += c.sign;
  }
  line.consistent = sum == 0;
  if (thickening_ || carving_) join_thickening(axis, local, line.crossings);
  const std::size_t n = line.crossings.size();
  auto [at, inserted] = impl_->lines.emplace(key, std::move(line));
  slot = {impl_->id, key, &at->second};
  if (inserted) {  // counted once per line, whichever thread cast it first
    impl_->cast[axis] += 1;
    impl_->raw[axis] += raw;
    impl_->crossings[axis] += n;
    impl_->tangent[axis] += tangent;
    impl_->inconsistent[axis] += !at->second.consistent;
  }
  return at->second;
}

void LazyHermite::join_thickening(int axis, const Vec3& local, std::vector<Crossing>& crossings) const {
  std::vector<Thickening::Stretch> added, cut;
  if (thickening_) thickening_->line_stretches(axis, local, added);
  if (carving_) carving_->line_stretches(axis, local, cut);
  if (added.empty() && cut.empty()) return;
  // The solid's stretches on the line (where the crossings' sum is at least 1) less the
  // carving's, joined with the thickening's (which wins: a thin part beside a thin gap is
  // kept, not cut away): the ends of the union are the line's crossings, each with its
  // own normal (out of the solid: at a carved stretch's end, towards the carved walls). A
  // stretch of the solid left open (a line that does not pair up) runs on (its end at
  // infinity).
  struct Run {
    Crossing start, end;
  };
  constexpr double open = std::numeric_limits<double>::infinity();
  std::vector<Run> runs;
  int w = 0;
  for (const Crossing& c : crossings) {
    const int before = w;
    w += c.sign;
    if (before < 1 && w >= 1) runs.push_back({c, {open, {0, 0, 0}, -1}});
    else if (before >= 1 && w < 1 && !runs.empty()) runs.back().end = c;
  }
  const double shift = frame_.centre()[axis];
  auto crossing = [](double t, const Vec3& n, std::int8_t sign) {
    return Crossing{t, {static_cast<float>(n[0]), static_cast<float>(n[1]), static_cast<float>(n[2])}, sign};
  };
  if (!cut.empty()) {
    // Each run less the carved stretches (sorted, disjoint) that meet it.
    std::vector<Run> left;
    std::size_t k = 0;
    for (Run r : runs) {
      while (k < cut.size() && cut[k].s1 + shift <= r.start.t) ++k;
      for (std::size_t j = k; j < cut.size() && cut[j].s0 + shift < r.end.t; ++j) {
        const double c0 = cut[j].s0 + shift, c1 = cut[j].s1 + shift;
        if (c0 > r.start.t) left.push_back({r.start, crossing(c0, -cut[j].n0, -1)});
        if (c1 >= r.end.t) {
          r.start.t = open;  // nothing of the run is left past this stretch
          break;
        }
        r.start = crossing(c1, -cut[j].n1, 1);
      }
      if (r.start.t != open) left.push_back(r);
    }
    runs = std::move(left);
  }
  for (const Thickening::Stretch& st : added)
    runs.push_back({crossing(st.s0 + shift, st.n0, 1), crossing(st.s1 + shift, st.n1, -1)});
  std::sort(runs.begin(), runs.end(), [](const Run& a, const Run& b) { return a.start.t < b.start.t; });
  std::vector<Run> joined;
  detail::each_union(
      runs.begin(), runs.end(), [](const Run& r) { return r.start.t; }, [](const Run& r) { return r.end.t; },
      [&](const Run& first, const Run& last) { joined.push_back({first.start, last.end}); });
  // Not on a grid vertex (x_i + d): the edges own their ends exclusively.
  const auto& planes = frame_.planes(axis);
  const double d = frame_.perturbation();
  auto off_vertex = [&](Crossing c) {
    const auto it = std::lower_bound(planes.begin(), planes.end(), c.t - d);
    if (it != planes.end() && std::abs(*it + d - c.t) < 1e-3 * d) c.t = *it + d + 1e-3 * d;
    c.sign = c.sign > 0 ? 1 : -1;
    return c;
  };
  std::vector<Crossing> out;
  for (const Run& r : joined) {
    out.push_back(off_vertex(r.start));
    if (r.end.t != open) out.push_back(off_vertex(r.end));
  }
  crossings = std::move(out);
}

void LazyHermite::thicken(std::shared_ptr<const Thickening> thickening, std::shared_ptr<const Thickening> carving) {
  thickening_ = std::move(thickening);
  carving_ = std::move(carving);
  auto fresh = std::make_unique<Impl>();
  fresh->boundary = std::move(impl_->boundary);
  impl_ = std::move(fresh);
}

bool LazyHermite::near(const Thickening* t, const std::array<std::uint32_t, 3>& o, std::uint32_t s) const {
  if (!t) return false;
  const Box b = box(o, s);
  return t->near(b.lo - frame_.centre(), b.hi - frame_.centre(), 0);
}

bool LazyHermite::thickened(const std::array<std::uint32_t, 3>& o, std::uint32_t s) const {
  return near_thickening(o, s) || near_carving(o, s);
}

LazyHermite::SideRuns LazyHermite::side_runs(std::uint32_t triangle) const {
  const Vec3 a = scene_.local_vertex(triangle, 0), b = scene_.local_vertex(triangle, 1),
             c = scene_.local_vertex(triangle, 2);
  const Vec3 n = (b - a).cross(c - a);
  if (!(n.squaredNorm() > 0)) return {};
  int axis = 0;
  for (int k = 1; k < 3; ++k)
    if (std::abs(n[k]) > std::abs(n[axis])) axis = k;
  // The line along that axis through the centroid, cast and merged as a grid line is;
  // the crossing of the triangle is the one nearest the centroid.
  const Vec3 centroid = (a + b + c) / 3;
  std::vector<detail::RayCrossing> merged;
  cast(axis, centroid, merged);
  if (merged.empty()) return {};
  const double at = centroid[axis] - (frame_.plane(axis, 0) - frame_.centre()[axis]);
  std::size_t k = 0;
  for (std::size_t i = 1; i < merged.size(); ++i)
    if (std::abs(merged[i].t - at) < std::abs(merged[k].t - at)) k = i;
  // w[i]: the crossings' sum before crossing i, the state between crossings i - 1 and i.
  std::vector<int> w(merged.size() + 1, 0);
  for (std::size_t i = 0; i < merged.size(); ++i) {
    w[i + 1] = w[i] + merged[i].sign;
    // A line on which the solid overlaps itself or turns inside out (input that crosses
    // itself) says nothing sure about how thin a part or a gap is.
    if (w[i + 1] < 0 || w[i + 1] > 1) return {};
  }
  auto in = [&](std::size_t i) { return w[i] >= 1; };
  constexpr double open = std::numeric_limits<double>::infinity();
  // The stretch on one side of the triangle's crossing when it is inside (or outside) as
  // asked. The side the normal points to lies past the crossing when n[axis] > 0.
  auto run = [&](bool front, bool inside) {
    if (front == (n[axis] > 0)) {
      if (in(k + 1) != inside) return 0.0;
      for (std::size_t i = k + 1; i < merged.size(); ++i)
        if (in(i + 1) != inside) return merged[i].t - merged[k].t;
      return open;
    }
    if (in(k) != inside) return 0.0;
    for (std::size_t i = k; i-- > 0;)
      if (in(i) != inside) return merged[k].t - merged[i].t;
    return open;
  };
  return {run(false, true), run(true, false)};
}

std::span<const Crossing> LazyHermite::line(int axis, std::uint32_t u, std::uint32_t v) const {
  const Line& l = get(axis, u, v);
  return {l.crossings.data(), l.crossings.size()};
}

bool LazyHermite::line_consistent(int axis, std::uint32_t u, std::uint32_t v) const {
  return get(axis, u, v).consistent;
}

std::span<const Crossing> LazyHermite::segment(int axis, const std::array<std::uint32_t, 3>& p,
                                               std::uint32_t s) const {
  const int au = (axis + 1) % 3, av = (axis + 2) % 3;
  if (p[au] >= frame_.plane_count(au) || p[av] >= frame_.plane_count(av) || p[axis] >= frame_.cells(axis)) return {};
  const std::span<const Crossing> all = line(axis, p[au], p[av]);
  const double d = frame_.perturbation();
  const double lo = frame_.plane(axis, p[axis]) + d;
  const double hi = frame_.plane(axis, std::min(p[axis] + s, frame_.cells(axis))) + d;
  return detail::crossings_between(all, lo, hi);
}

Vec3 LazyHermite::point(int axis, std::uint32_t u, std::uint32_t v, const Crossing& c) const {
  return detail::line_point(frame_, axis, u, v, c.t);
}

bool LazyHermite::line_state(const Line& line, double x) const {
  int w = 0;
  for (const Crossing& c : line.crossings) {
    if (c.t > x + frame_.perturbation()) break;
    w += c.sign;
  }
  return w >= 1;
}

bool LazyHermite::winding_inside(std::uint32_t i, std::uint32_t j, std::uint32_t k) const {
  const std::uint64_t key = (std::uint64_t(k) << 42) | (std::uint64_t(j) << 21) | i;
  auto it = impl_->states.find(key);
  if (it != impl_->states.end()) return it->second != 0;
  const Vec3 p = frame_.vertex(i, j, k) + Vec3::Constant(frame_.perturbation()) - frame_.centre();
  const std::uint8_t in = (*winding_)(p) >= 0.5;
  if (impl_->states.emplace(key, in).second) ++impl_->by_winding;
  return in != 0;
}

bool LazyHermite::closure_crossing(int axis, const std::array<std::uint32_t, 3>& p, std::uint32_t s, Vec3& point,
                                   Vec3& normal) const {
  if (!winding_) return false;
  std::array<std::uint32_t, 3> q = p;
  q[axis] += s;
  if (q[axis] > frame_.cells(axis)) return false;
  const bool a_in = inside_or_outer(p[0], p[1], p[2]);
  if (a_in == inside_or_outer(q[0], q[1], q[2])) return false;
  const Vec3 shift = Vec3::Constant(frame_.perturbation()) - frame_.centre();
  const Vec3 a = frame_.vertex(p[0], p[1], p[2]) + shift, b = frame_.vertex(q[0], q[1], q[2]) + shift;
  const double t = winding_->half_crossing(a, b, a_in);
  const Vec3 x = a + t * (b - a);
  const double step = 0.05 * frame_.min_spacing() * s;
  Vec3 g;
  for (int c = 0; c < 3; ++c) {
    Vec3 dp = Vec3::Zero();
    dp[c] = step;
    g[c] = (*winding_)(x + dp) - (*winding_)(x - dp);
  }
  normal = -g;
  if (!(normal.norm() > 0)) normal = Vec3::Zero(), normal[axis] = a_in ? 1 : -1;
  normal.normalize();
  point = x + frame_.centre();
  return true;
}

bool LazyHermite::inside(std::uint32_t i, std::uint32_t j, std::uint32_t k) const {
  const Line& x = get(0, j, k);
  // Open input: the winding number, on every line with crossings (as sample_hermite).
  if (winding_) return !x.crossings.empty() && winding_inside(i, j, k);
  if (x.consistent) return line_state(x, frame_.plane(0, i));
  // The x-line grazed an edge or a vertex: the y and z lines through the vertex vote
  // (those that pair up), the x-line's own state breaking a tie.
  const Line& y = get(1, k, i);
  const Line& z = get(2, i, j);
  int in = 0, votes = 0;
  if (y.consistent) in += line_state(y, frame_.plane(1, j)), ++votes;
  if (z.consistent) in += line_state(z, frame_.plane(2, k)), ++votes;
  if (votes == 0 || 2 * in == votes) return line_state(x, frame_.plane(0, i));
  return 2 * in > votes;
}

bool LazyHermite::holds_closure(const std::array<std::uint32_t, 3>& o, std::uint32_t s) const {
  if (!winding_) return false;
  return detail::each_edge(o, s, [&](int a, const std::array<std::uint32_t, 3>& p) {
    std::array<std::uint32_t, 3> q = p;
    q[a] += s;
    return q[a] <= frame_.cells(a) && segment(a, p, s).empty() &&
           inside_or_outer(p[0], p[1], p[2]) != inside_or_outer(q[0], q[1], q[2]);
  });
}

void LazyHermite::accumulate_cube_edge(const std::array<std::uint32_t, 3>& o, int edge, Qef& qef,
                                       Vec3& normal_sum) const {
  const int a = edge / 4, au = (a + 1) % 3, av = (a + 2) % 3;
  std::array<std::uint32_t, 3> p = o;
  p[au] += edge & 1;
  p[av] += (edge >> 1) & 1;
  const std::span<const Crossing> on = segment(a, p, 1);
  for (const Crossing& c : on) {
    const Vec3 n(c.n[0], c.n[1], c.n[2]);
    qef.add(point(a, p[au], p[av], c), n);
    normal_sum += n;
  }
  Vec3 x, n;
  if (on.empty() && closure_crossing(a, p, 1, x, n)) {
    qef.add(x, n);
    normal_sum += n;
  }
}

Box LazyHermite::box(const std::array<std::uint32_t, 3>& o, std::uint32_t s) const {
  const double d = frame_.perturbation();
  Box b;
  for (int a = 0; a < 3; ++a) {
    b.lo[a] = plane_at(frame_, a, o[a]) + d;
    b.hi[a] = plane_at(frame_, a, o[a] + s) + d;
  }
  return b;
}

void LazyHermite::pieces(const std::array<std::uint32_t, 3>& o, std::uint32_t s, std::vector<SurfacePiece>& out,
                         std::vector<std::uint32_t>& scratch) const {
  meeting(o, s, scratch);
  pieces(o, s, scratch, out);
}

void LazyHermite::meeting(const std::array<std::uint32_t, 3>& o, std::uint32_t s, std::vector<std::uint32_t>& out) const {
  const Box b = box(o, s);
  out.clear();
  scene_.triangles_in_box(b.lo - frame_.centre(), b.hi - frame_.centre(), out);
  // (All of them come in order, from a box around the whole scene.)
  if (!std::is_sorted(out.begin(), out.end())) std::sort(out.begin(), out.end());
  out.erase(std::unique(out.begin(), out.end()), out.end());
}

void LazyHermite::child_masks(const std::array<std::uint32_t, 3>& o, std::uint32_t s,
                              std::span<const std::uint32_t> triangles, std::uint8_t* masks) const {
  // The planes between the children, as the children's boxes have them (box() of the
  // child, less the centre), so the tests are those of meeting() on the child.
  const Box b = box({o[0] + s / 2, o[1] + s / 2, o[2] + s / 2}, s / 2);
  const Vec3 mid = b.lo - frame_.centre();
  for (std::size_t i = 0; i < triangles.size(); ++i) {
    const std::uint32_t t = triangles[i];
    const Vec3 p = scene_.local_vertex(t, 0), q = scene_.local_vertex(t, 1), r = scene_.local_vertex(t, 2);
    // Bit a of `low`/`high`: the bounds reach the lower/upper half along axis a (the node's
    // own box is met already).
    unsigned low = 0, high = 0;
    for (int a = 0; a < 3; ++a) {
      low |= unsigned(std::min({p[a], q[a], r[a]}) <= mid[a]) << a;
      high |= unsigned(std::max({p[a], q[a], r[a]}) >= mid[a]) << a;
    }
    std::uint8_t m = 0;
    for (unsigned c = 0; c < 8; ++c)
      if (((c & high) | (~c & low & 7u)) == 7u) m |= std::uint8_t(1u << c);
    masks[i] = m;
  }
}

bool LazyHermite::piece_of(std::uint32_t t, const Vec3& lo, const Vec3& hi, SurfacePiece& out) const {
  Vec3 buf[2][10];
  int n = 3;
  for (int c = 0; c < 3; ++c) buf[0][c] = scene_.local_vertex(t, c);
  // A triangle inside the box is not clipped (most of them on a dense input).
  bool inside = true;
  for (int a = 0; a < 3 && inside; ++a) {
    const double mn = std::min({buf[0][0][a], buf[0][1][a], buf[0][2][a]});
    const double mx = std::max({buf[0][0][a], buf[0][1][a], buf[0][2][a]});
    inside = mn >= lo[a] && mx <= hi[a];
  }
  int cur = 0;
  for (int a = 0; a < 3 && n > 0 && !inside; ++a) {
    n = clip(buf[cur], n, a, lo[a], 1, buf[1 - cur]);
    cur = 1 - cur;
    n = clip(buf[cur], n, a, hi[a], -1, buf[1 - cur]);
    cur = 1 - cur;
  }
  if (n < 3) return false;
  // Area and centroid of the convex polygon, as a fan.
  Vec3 csum = Vec3::Zero();
  double area = 0;
  for (int i = 1; i + 1 < n; ++i) {
    const Vec3 cr = (buf[cur][i] - buf[cur][0]).cross(buf[cur][i + 1] - buf[cur][0]);
    const double ai = 0.5 * cr.norm();
    area += ai;
    csum += ai * (buf[cur][0] + buf[cur][i] + buf[cur][i + 1]) / 3.0;
  }
  if (!(area > 0)) return false;
  out = SurfacePiece{csum / area + frame_.centre(), scene_.normal(t), area, t};
  return true;
}

void LazyHermite::pieces(const std::array<std::uint32_t, 3>& o, std::uint32_t s,
                         std::span<const std::uint32_t> triangles, std::vector<SurfacePiece>& out,
                         std::size_t most) const {
  out.clear();
  if (most == 0) return;
  each_piece(o, s, triangles, [&](const SurfacePiece& p) {
    out.push_back(p);
    return out.size() >= most;
  });
}

bool LazyHermite::holds_input(const std::array<std::uint32_t, 3>& o, std::uint32_t s,
                              std::vector<std::uint32_t>& scratch) const {
  meeting(o, s, scratch);
  return holds_input(o, s, std::span<const std::uint32_t>(scratch));
}

bool LazyHermite::holds_input(const std::array<std::uint32_t, 3>& o, std::uint32_t s,
                              std::span<const std::uint32_t> triangles) const {
  bool found = false;
  each_piece(o, s, triangles, [&](const SurfacePiece&) { return found = true; });
  return found;
}

void LazyHermite::add_piece(const SurfacePiece& p, const Box& box, Qef& qef, Vec3& normal_sum) {
  const double unit = (box.hi[0] - box.lo[0]) * (box.hi[1] - box.lo[1]);
  qef.add(p.centroid, p.normal, p.area / unit);
  normal_sum += p.area / unit * p.normal;
}

void LazyHermite::add_pieces(const std::vector<SurfacePiece>& pieces, const Box& box, Qef& qef, Vec3& normal_sum) {
  for (const SurfacePiece& p : pieces) add_piece(p, box, qef, normal_sum);
}

void LazyHermite::accumulate_leaf(const std::array<std::uint32_t, 3>& o, std::uint32_t s, Qef& qef,
                                  Vec3& normal_sum) const {
  std::vector<std::uint32_t> triangles;
  meeting(o, s, triangles);
  accumulate_leaf(o, s, triangles, qef, normal_sum);
}

void LazyHermite::accumulate_leaf(const std::array<std::uint32_t, 3>& o, std::uint32_t s,
                                  std::span<const std::uint32_t> triangles, Qef& qef, Vec3& normal_sum) const {
  std::vector<SurfacePiece> found;
  if (!thickened(o, s)) pieces(o, s, triangles, found);
  if (!found.empty()) {
    add_pieces(found, box(o, s), qef, normal_sum);
    if (!winding_) return;
  }
  // The node's edges: their crossings where no piece was found, and on open input the
  // closing surface's crossing where an edge changes sign with none (with pieces: a
  // hole's rim, where the vertex belongs where the two meet).
  detail::each_edge(o, s, [&](int a, const std::array<std::uint32_t, 3>& p) {
    const std::span<const Crossing> on = segment(a, p, s);
    if (found.empty())
      for (const Crossing& c : on) {
        const Vec3 n(c.n[0], c.n[1], c.n[2]);
        qef.add(point(a, p[(a + 1) % 3], p[(a + 2) % 3], c), n);
        normal_sum += n;
      }
    Vec3 x, n;
    if (on.empty() && closure_crossing(a, p, s, x, n)) {
      qef.add(x, n);
      normal_sum += n;
    }
    return false;
  });
}

SamplingStats LazyHermite::stats() const {
  SamplingStats s;
  for (int a = 0; a < 3; ++a) {
    s.rays[a] = impl_->cast[a];
    s.raw_hits[a] = impl_->raw[a];
    s.crossings[a] = impl_->crossings[a];
    s.tangent_dropped[a] = impl_->tangent[a];
    s.inconsistent_lines[a] = impl_->inconsistent[a];
  }
  s.vertices_by_winding = impl_->by_winding;
  s.winding_evaluations = impl_->by_winding;
  return s;
}

std::size_t LazyHermite::line_count() const { return impl_->lines.size(); }

std::size_t LazyHermite::memory_bytes() const {
  std::size_t crossings = 0;
  for (int a = 0; a < 3; ++a) crossings += impl_->crossings[a];
  // A node of the map per line (key, vector, flag, links) and the crossings.
  return impl_->lines.size() * (sizeof(std::uint64_t) + sizeof(Line) + 4 * sizeof(void*)) + crossings * sizeof(Crossing) +
         impl_->states.size() * (2 * sizeof(std::uint64_t) + 4 * sizeof(void*));
}

}  // namespace octomesh
