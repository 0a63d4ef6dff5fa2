#include <atomic>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <bit>
#include <cmath>

#include "octomesh/sample.h"
#include "octomesh/solid.h"

namespace octomesh {

namespace detail {

void merge_hits(const Scene& scene, const Vec3& from, const Vec3& dir, const std::vector<RawHit>& raw, double merge,
                std::vector<RayHit>& hits, std::vector<RayCrossing>& out, std::size_t* tangent) {
  hits.clear();
  for (const RawHit& r : raw) {
    const Vec3 n = scene.normal(r.prim);
    const double nd = n.dot(dir);
    double t = static_cast<double>(r.t);
    if (std::fabs(nd) > 1e-9 * dir.norm()) t = n.dot(scene.local_vertex(r.prim, 0) - from) / nd;
    hits.push_back({t, r.prim, nd < 0 ? 1 : (nd > 0 ? -1 : 0)});
  }
  std::sort(hits.begin(), hits.end(), [](const RayHit& a, const RayHit& b) { return a.t < b.t || (a.t == b.t && a.prim < b.prim); });
  for (std::size_t g = 0; g < hits.size();) {
    std::size_t e = g + 1;
    while (e < hits.size() && hits[e].t - hits[e - 1].t <= merge) ++e;
    int sum = 0;
    for (std::size_t h = g; h < e; ++h) {
      bool repeat = false;  // the same triangle reported twice
      for (std::size_t q = g; q < h; ++q) repeat = repeat || hits[q].prim == hits[h].prim;
      if (!repeat) sum += hits[h].entering;
    }
    if (sum == 0) {
      if (tangent) ++*tangent;
    } else {
      const int sign = sum > 0 ? 1 : -1;
      Vec3 nsum = Vec3::Zero();
      double tsum = 0;
      int used = 0;
      for (std::size_t h = g; h < e; ++h) {
        if (hits[h].entering != sign) continue;
        nsum += scene.normal(hits[h].prim);
        tsum += hits[h].t;
        ++used;
      }
      out.push_back({tsum / used, sign, nsum.normalized()});
    }
    g = e;
  }
}

}  // namespace detail

namespace {

constexpr std::size_t lines_per_block = 512;

void crossings_of_line(const Scene& scene, int axis, const Vec3& local_origin, double origin_t,
                       const std::vector<RawHit>& raw, double merge, std::vector<detail::RayHit>& scratch,
                       std::vector<detail::RayCrossing>& merged, std::vector<Crossing>& out, std::size_t& tangent) {
  Vec3 dir = Vec3::Zero();
  dir[axis] = 1;
  merged.clear();
  detail::merge_hits(scene, local_origin, dir, raw, merge, scratch, merged, &tangent);
  for (const detail::RayCrossing& c : merged)
    out.push_back({origin_t + c.t,
                   {static_cast<float>(c.normal[0]), static_cast<float>(c.normal[1]), static_cast<float>(c.normal[2])},
                   static_cast<std::int8_t>(c.sign)});
}

}  // namespace

void HermiteGrid::finish_axis(int axis, const std::vector<std::uint32_t>& counts, UninitializedVector<Crossing>&& all) {
  Lines& L = lines_[axis];
  const std::size_t nlines = static_cast<std::size_t>(L.nu) * L.nv;
  L.offset.resize(nlines + 1);
  L.offset[0] = 0;
  std::size_t total = 0;
  for (std::size_t id = 0; id < nlines; ++id) {
    total += counts[id];
    if (total > 0xFFFFFFFFull) throw GridError("more than 4 billion crossings along one axis");
    L.offset[id + 1] = static_cast<std::uint32_t>(total);
  }
  L.crossings = std::move(all);
  L.consistent.resize(nlines);
  std::size_t inconsistent = 0;
  for (std::size_t id = 0; id < nlines; ++id) {
    int sum = 0;
    for (std::uint32_t c = L.offset[id]; c < L.offset[id + 1]; ++c) sum += L.crossings[c].sign;
    L.consistent[id] = sum == 0;
    inconsistent += sum != 0;
  }
  stats_.rays[axis] = nlines;
  stats_.crossings[axis] = total;
  stats_.inconsistent_lines[axis] = inconsistent;
}

HermiteGrid hermite_from_crossings(const Frame& frame,
                                   std::array<std::vector<std::pair<std::uint64_t, Crossing>>, 3> crossings) {
  HermiteGrid grid;
  grid.frame_ = frame;
  for (int axis = 0; axis < 3; ++axis) {
    HermiteGrid::Lines& L = grid.lines_[axis];
    L.nu = frame.plane_count((axis + 1) % 3);
    L.nv = frame.plane_count((axis + 2) % 3);
    const std::size_t nlines = static_cast<std::size_t>(L.nu) * L.nv;
    auto& list = crossings[axis];
    std::sort(list.begin(), list.end(), [](const auto& a, const auto& b) {
      return a.first != b.first ? a.first < b.first : a.second.t < b.second.t;
    });
    std::vector<std::uint32_t> counts(nlines, 0);
    UninitializedVector<Crossing> all;
    all.reserve(list.size());
    for (const auto& [line, c] : list) {
      if (line >= nlines) throw GridError("a crossing on a line beyond the grid");
      ++counts[line];
      all.push_back(c);
    }
    std::vector<std::pair<std::uint64_t, Crossing>>().swap(list);
    grid.finish_axis(axis, counts, std::move(all));
  }
  grid.build_sign_field();
  return grid;
}

HermiteGrid sample_hermite(const Scene& scene, const Frame& frame, const SamplingOptions& options) {
  HermiteGrid grid;
  grid.frame_ = frame;
  const double delta = frame.perturbation();
  const double merge = options.merge_fraction * delta;
  std::size_t total_blocks = 0;
  for (int axis = 0; axis < 3; ++axis)
    total_blocks += (std::size_t(frame.plane_count((axis + 1) % 3)) * frame.plane_count((axis + 2) % 3) +
                     lines_per_block - 1) / lines_per_block;
  std::atomic<std::size_t> blocks_done{0};
  for (int axis = 0; axis < 3; ++axis) {
    const int au = (axis + 1) % 3, av = (axis + 2) % 3;
    HermiteGrid::Lines& L = grid.lines_[axis];
    L.nu = frame.plane_count(au);
    L.nv = frame.plane_count(av);
    const std::size_t nlines = static_cast<std::size_t>(L.nu) * L.nv;
    const double start = frame.plane(axis, 0);
    const double length = frame.plane(axis, frame.cells(axis)) - start;
    const std::size_t nblocks = (nlines + lines_per_block - 1) / lines_per_block;
    std::vector<std::vector<Crossing>> block_out(nblocks);
    std::vector<std::uint32_t> counts(nlines);
    std::vector<std::size_t> block_raw(nblocks), block_tangent(nblocks);
    tbb::parallel_for(std::size_t(0), nblocks, [&](std::size_t b) {
      std::vector<RawHit> raw;
      std::vector<detail::RayHit> hits;
      std::vector<detail::RayCrossing> merged;
      std::vector<Crossing>& out = block_out[b];
      const std::size_t end = std::min(nlines, (b + 1) * lines_per_block);
      for (std::size_t id = b * lines_per_block; id < end; ++id) {
        const auto u = static_cast<std::uint32_t>(id % L.nu), v = static_cast<std::uint32_t>(id / L.nu);
        Vec3 o;
        o[axis] = start;
        o[au] = frame.plane(au, u) + delta;  // the perturbed grid line
        o[av] = frame.plane(av, v) + delta;
        const Vec3 local = o - frame.centre();
        raw.clear();
        scene.line_hits(axis, local, length, raw);
        block_raw[b] += raw.size();
        const std::size_t before = out.size();
        crossings_of_line(scene, axis, local, start, raw, merge, hits, merged, out, block_tangent[b]);
        counts[id] = static_cast<std::uint32_t>(out.size() - before);
      }
      if (options.tick) options.tick(++blocks_done, total_blocks);
    });
    // The blocks' crossings, gathered in parallel into one array in line order.
    std::vector<std::size_t> block_offset(nblocks + 1, 0);
    for (std::size_t b = 0; b < nblocks; ++b) block_offset[b + 1] = block_offset[b] + block_out[b].size();
    UninitializedVector<Crossing> all;
    all.resize(block_offset.back());
    tbb::parallel_for(std::size_t(0), nblocks, [&](std::size_t b) {
      std::copy(block_out[b].begin(), block_out[b].end(), all.begin() + block_offset[b]);
      std::vector<Crossing>().swap(block_out[b]);
    });
    grid.finish_axis(axis, counts, std::move(all));
    SamplingStats& s = grid.stats_;
    for (std::size_t b = 0; b < nblocks; ++b) {
      s.raw_hits[axis] += block_raw[b];
      s.tangent_dropped[axis] += block_tangent[b];
    }
  }
  // The winding number is built only when some line does not pair up (the input is open
  // or its rays run along faces) or it is asked for.
  std::shared_ptr<WindingNumber> winding;
  const auto& bad = grid.stats_.inconsistent_lines;
  std::vector<Box> holes;
  bool by_winding = options.sign == SignMethod::winding;
  if (by_winding || (options.sign == SignMethod::automatic && bad[0] + bad[1] + bad[2] > 0)) {
    holes = hole_boxes(scene.mesh(), 2 * frame.max_spacing());
    // Without holes (every edge has an even number of faces) a line that does not pair up
    // is a ray that grazed an edge or a vertex: the vote repairs it where it is.
    by_winding = by_winding || !holes.empty();
  }
  if (by_winding) winding = std::make_shared<WindingNumber>(scene.mesh(), frame.centre());
  grid.build_sign_field(winding.get(), winding ? options.sign : SignMethod::crossings, holes);
  if (winding) grid.close_holes(*winding);
  grid.winding_ = std::move(winding);
  return grid;
}

void HermiteGrid::close_holes(const WindingNumber& winding) {
  const std::vector<SignEdge> edges = sign_edges();
  const double d = frame_.perturbation();
  const Vec3 shift = Vec3::Constant(d) - frame_.centre();
  const double step = 0.05 * frame_.min_spacing();
  std::vector<std::uint8_t> state(edges.size(), 0);  // 0 has a crossing, 1 made, 2 missed
  std::vector<Crossing> made(edges.size());
  tbb::parallel_for(std::size_t(0), edges.size(), [&](std::size_t e) {
    const SignEdge& se = edges[e];
    const int axis = se.axis;
    if (!edge(axis, se.i, se.j, se.k).empty()) return;
    const std::uint32_t idx[3] = {se.i, se.j, se.k};
    const Vec3 a = frame_.vertex(se.i, se.j, se.k) + shift;
    Vec3 b = a;
    b[axis] += frame_.plane(axis, idx[axis] + 1) - frame_.plane(axis, idx[axis]);
    const bool a_in = winding(a) >= 0.5;
    if (a_in == (winding(b) >= 0.5)) {
      state[e] = 2;
      return;
    }
    const double t = winding.half_crossing(a, b, a_in);
    const Vec3 p = a + t * (b - a);
    Vec3 g;
    for (int k = 0; k < 3; ++k) {
      Vec3 dp = Vec3::Zero();
      dp[k] = step;
      g[k] = winding(p + dp) - winding(p - dp);
    }
    Vec3 n = -g;
    if (!(n.norm() > 0)) n = Vec3::Zero(), n[axis] = a_in ? 1 : -1;
    n.normalize();
    Crossing& c = made[e];
    c.t = frame_.plane(axis, idx[axis]) + d + t * (frame_.plane(axis, idx[axis] + 1) - frame_.plane(axis, idx[axis]));
    for (int k = 0; k < 3; ++k) c.n[k] = static_cast<float>(n[k]);
    c.sign = a_in ? -1 : 1;
    state[e] = 1;
  });
  // Merge the new crossings into their lines, keeping each line sorted by t.
  std::array<std::vector<std::pair<std::uint32_t, Crossing>>, 3> extra;
  for (std::size_t e = 0; e < edges.size(); ++e) {
    if (state[e] == 2) ++stats_.closure_missed;
    if (state[e] != 1) continue;
    const SignEdge& se = edges[e];
    const std::uint32_t idx[3] = {se.i, se.j, se.k};
    extra[se.axis].push_back({line_id(se.axis, idx[(se.axis + 1) % 3], idx[(se.axis + 2) % 3]), made[e]});
    ++stats_.closure_crossings;
  }
  for (int axis = 0; axis < 3; ++axis) {
    auto& add = extra[axis];
    if (add.empty()) continue;
    std::sort(add.begin(), add.end(), [](const auto& x, const auto& y) {
      return x.first != y.first ? x.first < y.first : x.second.t < y.second.t;
    });
    Lines& L = lines_[axis];
    UninitializedVector<Crossing> merged;
    merged.reserve(L.crossings.size() + add.size());
    std::vector<std::uint32_t> offset(L.offset.size());
    std::size_t q = 0;
    for (std::size_t id = 0; id + 1 < L.offset.size(); ++id) {
      offset[id] = static_cast<std::uint32_t>(merged.size());
      const std::size_t begin = merged.size();
      merged.insert(merged.end(), L.crossings.begin() + L.offset[id], L.crossings.begin() + L.offset[id + 1]);
      const std::size_t middle = merged.size();
      for (; q < add.size() && add[q].first == id; ++q) merged.push_back(add[q].second);
      std::inplace_merge(merged.begin() + begin, merged.begin() + middle, merged.end(),
                         [](const Crossing& x, const Crossing& y) { return x.t < y.t; });
    }
    if (merged.size() > 0xFFFFFFFFull) throw GridError("more than 4 billion crossings along one axis");
    offset.back() = static_cast<std::uint32_t>(merged.size());
    L.crossings = std::move(merged);
    L.offset = std::move(offset);
  }
}

double expected_crossings(const TriangleMesh& mesh, const Frame& frame) {
  double sum = 0;
  for (std::size_t t = 0; t < mesh.triangle_count(); ++t) {
    Vec3 p[3];
    for (int c = 0; c < 3; ++c) {
      const std::uint32_t v = mesh.tri[3 * t + c];
      p[c] = Vec3(mesh.xyz[3 * v], mesh.xyz[3 * v + 1], mesh.xyz[3 * v + 2]);
    }
    sum += 0.5 * (p[1] - p[0]).cross(p[2] - p[0]).lpNorm<1>();
  }
  return sum / (frame.min_spacing() * frame.min_spacing());
}

std::size_t line_array_bytes(const Frame& frame) {
  std::size_t b = 0;
  for (int axis = 0; axis < 3; ++axis) {
    const std::size_t lines =
        static_cast<std::size_t>(frame.plane_count((axis + 1) % 3)) * frame.plane_count((axis + 2) % 3);
    b += lines * (sizeof(std::uint32_t) + 1) + (axis == 0 ? lines * sizeof(std::uint32_t) : 0);
  }
  return b;
}

std::span<const Crossing> HermiteGrid::line(int axis, std::uint32_t u, std::uint32_t v) const {
  const Lines& L = lines_[axis];
  const std::uint32_t id = line_id(axis, u, v);
  return {L.crossings.data() + L.offset[id], L.crossings.data() + L.offset[id + 1]};
}

std::span<const Crossing> HermiteGrid::edge(int axis, std::uint32_t i, std::uint32_t j, std::uint32_t k) const {
  const std::uint32_t idx[3] = {i, j, k};
  const std::span<const Crossing> all = line(axis, idx[(axis + 1) % 3], idx[(axis + 2) % 3]);
  const double d = frame_.perturbation();
  const double lo = frame_.plane(axis, idx[axis]) + d, hi = frame_.plane(axis, idx[axis] + 1) + d;
  // A crossing belongs to the edge whose perturbed end vertices enclose it: (lo, hi].
  return detail::crossings_between(all, lo, hi);
}

Vec3 HermiteGrid::point(int axis, std::uint32_t u, std::uint32_t v, const Crossing& c) const {
  return detail::line_point(frame_, axis, u, v, c.t);
}

void HermiteGrid::accumulate_cell(std::uint32_t i, std::uint32_t j, std::uint32_t k, Qef& qef,
                                  Vec3& normal_sum) const {
  accumulate_box({i, j, k}, {i + 1, j + 1, k + 1}, qef, normal_sum);
}

void HermiteGrid::accumulate_box(const std::array<std::uint32_t, 3>& lo, const std::array<std::uint32_t, 3>& hi,
                                 Qef& qef, Vec3& normal_sum) const {
  for_each_crossing(lo, hi, [&](const Vec3& p, const Vec3& n) {
    qef.add(p, n);
    normal_sum += n;
  });
}

std::vector<SignEdge> HermiteGrid::crossing_edges() const {
  std::vector<SignEdge> out;
  const double d = frame_.perturbation();
  for (int axis = 0; axis < 3; ++axis) {
    const int au = (axis + 1) % 3, av = (axis + 2) % 3;
    const Lines& L = lines_[axis];
    const std::vector<double>& p = frame_.planes(axis);
    for (std::uint32_t v = 0; v < L.nv; ++v)
      for (std::uint32_t u = 0; u < L.nu; ++u) {
        std::uint32_t last = 0xFFFFFFFFu;
        for (const Crossing& c : line(axis, u, v)) {
          // The edge (i, i+1) with x_i + d < t <= x_{i+1} + d.
          const auto up = static_cast<std::uint32_t>(std::lower_bound(p.begin(), p.end(), c.t - d) - p.begin());
          if (up == 0 || up >= p.size() || up - 1 == last) continue;
          last = up - 1;
          std::uint32_t idx[3];
          idx[axis] = last;
          idx[au] = u;
          idx[av] = v;
          out.push_back({idx[0], idx[1], idx[2], static_cast<std::uint8_t>(axis), false});
        }
      }
  }
  return out;
}

bool HermiteGrid::line_state(int axis, std::uint32_t u, std::uint32_t v, double x) const {
  int w = 0;
  for (const Crossing& c : line(axis, u, v)) {
    if (c.t > x + frame_.perturbation()) break;
    w += c.sign;
  }
  return w >= 1;
}

int HermiteGrid::runs_of_line(std::uint32_t j, std::uint32_t k, const WindingNumber* winding, SignMethod method,
                              std::span<const std::pair<std::uint32_t, std::uint32_t>> holes,
                              std::vector<std::uint32_t>& out, std::size_t& evaluations) const {
  const std::vector<double>& px = frame_.planes(0);
  const double d = frame_.perturbation();
  const std::uint32_t n = frame_.plane_count(0);
  const std::uint32_t id = line_id(0, j, k);
  auto push_state = [&out](std::uint32_t a, std::uint32_t b) {
    if (a >= b) return;
    if (!out.empty() && out.back() == a)
      out.back() = b;
    else
      out.insert(out.end(), {a, b});
  };
  // Crossings decide a line that pairs up (every line under `crossings`, or of a closed
  // input under `automatic`); the winding number decides every line with crossings
  // otherwise (on open input a line can pair up and still be wrong: in through one hole
  // and out through another).
  const bool by_crossings = method == SignMethod::crossings || winding == nullptr
                                ? lines_[0].consistent[id] != 0
                                : line(0, j, k).empty() && holes.empty();
  if (by_crossings) {
    int w = 0;
    std::uint32_t prev = 0;
    for (const Crossing& c : line(0, j, k)) {
      // The crossing lies before every vertex b with x_b + d >= t.
      const auto b = static_cast<std::uint32_t>(std::lower_bound(px.begin(), px.end(), c.t - d) - px.begin());
      if (w >= 1) push_state(prev, b);
      prev = std::max(prev, b);
      w += c.sign;
    }
    if (w >= 1) push_state(prev, n);
    return 0;
  }
  if (winding != nullptr) {
    // The winding number jumps by one across each crossing and changes smoothly between
    // them, passing 1/2 only on a hole's closure, inside the hole boxes. So a stretch of
    // vertices between two crossings and outside the boxes has one state (one
    // evaluation), and inside a box every vertex is evaluated.
    const Vec3 shift = Vec3::Constant(d) - frame_.centre();
    auto in = [&](std::uint32_t i) {
      ++evaluations;
      return (*winding)(frame_.vertex(i, j, k) + shift) >= 0.5;
    };
    std::size_t h = 0;  // next hole interval
    auto stretch = [&](std::uint32_t a, std::uint32_t b) {  // vertices [a, b)
      while (a < b) {
        while (h < holes.size() && holes[h].second <= a) ++h;
        if (h < holes.size() && holes[h].first <= a) {
          // In a box: every 4th vertex, and between two that differ, the switch by
          // bisection (a closure met twice within 4 cells is missed).
          const std::uint32_t e = std::min(b, holes[h].second);
          bool prev = in(a);
          std::uint32_t p = a;
          while (p + 1 < e) {
            const std::uint32_t q = std::min(e - 1, p + 4);
            const bool sq = in(q);
            if (sq == prev) {
              if (prev) push_state(p, q);
            } else {
              std::uint32_t lo = p, hi = q;
              while (hi - lo > 1) {
                const std::uint32_t mid = lo + (hi - lo) / 2;
                if (in(mid) == prev) lo = mid; else hi = mid;
              }
              if (prev) push_state(p, hi); else push_state(hi, q);
            }
            p = q;
            prev = sq;
          }
          if (prev) push_state(e - 1, e);
          a = e;
        } else {  // up to the next box: one state
          const std::uint32_t e = h < holes.size() ? std::min(b, holes[h].first) : b;
          if (in(a + (e - a) / 2)) push_state(a, e);
          a = e;
        }
      }
    };
    std::uint32_t a = 0;
    for (const Crossing& c : line(0, j, k)) {
      const auto b = static_cast<std::uint32_t>(std::lower_bound(px.begin(), px.end(), c.t - d) - px.begin());
      stretch(a, b);
      a = std::max(a, b);
    }
    stretch(a, n);
    return 2;
  }
  // The x-line's crossings do not pair up: each vertex follows the consistent y and z
  // lines through it (majority), or this line's own count where they cannot decide.
  for (std::uint32_t i = 0; i < n; ++i) {
    int votes = 0, inside_votes = 0;
    if (lines_[1].consistent[line_id(1, k, i)]) {
      ++votes;
      inside_votes += line_state(1, k, i, frame_.plane(1, j));
    }
    if (lines_[2].consistent[line_id(2, i, j)]) {
      ++votes;
      inside_votes += line_state(2, i, j, frame_.plane(2, k));
    }
    bool in;
    if (2 * inside_votes > votes) in = true;
    else if (2 * inside_votes < votes) in = false;
    else in = line_state(0, j, k, px[i]);
    if (in) push_state(i, i + 1);
  }
  return 1;
}

void HermiteGrid::build_sign_field(const WindingNumber* winding, SignMethod method, const std::vector<Box>& holes) {
  const Lines& L = lines_[0];
  const std::size_t nlines = static_cast<std::size_t>(L.nu) * L.nv;
  // The x-lines through each hole box, with the box's vertex range on them: (line, [a, b)),
  // sorted and merged per line.
  std::vector<std::pair<std::uint32_t, std::pair<std::uint32_t, std::uint32_t>>> through;
  auto range = [&](int axis, double lo, double hi) {
    const std::vector<double>& p = frame_.planes(axis);
    const auto a = static_cast<std::uint32_t>(std::lower_bound(p.begin(), p.end(), lo) - p.begin());
    const auto b = static_cast<std::uint32_t>(std::upper_bound(p.begin(), p.end(), hi) - p.begin());
    return std::pair<std::uint32_t, std::uint32_t>(a > 0 ? a - 1 : 0, std::min<std::uint32_t>(b + 1, p.size()));
  };
  for (const Box& box : holes) {
    const auto [i0, i1] = range(0, box.lo[0], box.hi[0]);
    const auto [j0, j1] = range(1, box.lo[1], box.hi[1]);
    const auto [k0, k1] = range(2, box.lo[2], box.hi[2]);
    for (std::uint32_t kk = k0; kk < k1; ++kk)
      for (std::uint32_t jj = j0; jj < j1; ++jj) through.push_back({line_id(0, jj, kk), {i0, i1}});
  }
  std::sort(through.begin(), through.end());
  std::vector<std::pair<std::uint32_t, std::pair<std::uint32_t, std::uint32_t>>> merged;
  for (const auto& t : through) {
    if (!merged.empty() && merged.back().first == t.first && t.second.first <= merged.back().second.second)
      merged.back().second.second = std::max(merged.back().second.second, t.second.second);
    else
      merged.push_back(t);
  }
  std::vector<std::pair<std::uint32_t, std::uint32_t>> intervals(merged.size());
  std::vector<std::uint32_t> line_of(merged.size());
  for (std::size_t q = 0; q < merged.size(); ++q) intervals[q] = merged[q].second, line_of[q] = merged[q].first;
  auto holes_of = [&](std::uint32_t id) {
    const auto a = std::lower_bound(line_of.begin(), line_of.end(), id) - line_of.begin();
    const auto b = std::upper_bound(line_of.begin(), line_of.end(), id) - line_of.begin();
    return std::span<const std::pair<std::uint32_t, std::uint32_t>>(intervals.data() + a, intervals.data() + b);
  };
  const std::size_t nblocks = (nlines + lines_per_block - 1) / lines_per_block;
  std::vector<std::vector<std::uint32_t>> block_runs(nblocks);
  std::vector<std::uint32_t> counts(nlines);
  std::vector<std::array<std::size_t, 3>> decided(nblocks);  // lines by crossings, vote, winding
  std::vector<std::size_t> evaluations(nblocks, 0);
  tbb::parallel_for(std::size_t(0), nblocks, [&](std::size_t b) {
    std::vector<std::uint32_t> runs;
    const std::size_t end = std::min(nlines, (b + 1) * lines_per_block);
    for (std::size_t id = b * lines_per_block; id < end; ++id) {
      runs.clear();
      const auto j = static_cast<std::uint32_t>(id % L.nu), k = static_cast<std::uint32_t>(id / L.nu);
      const int by = runs_of_line(j, k, winding, method, holes_of(static_cast<std::uint32_t>(id)), runs, evaluations[b]);
      ++decided[b][by];
      if (by != 0) {
        // The grid's outermost vertices lie a cell or more beyond the input's bounds, so
        // outside; the winding number of an open sheet passes 1/2 out there too (a point
        // a cell below a large open sheet sees about half of it), and a vote can err.
        // Inside there, the surface would leave the grid: no cells beyond it hold its
        // faces (CGAL's boeing came out open, and MC read edges that are not there).
        if (j == 0 || k == 0 || j + 1 >= L.nu || k + 1 >= L.nv) runs.clear();
        std::size_t kept = 0;
        const std::uint32_t n = frame_.plane_count(0);
        for (std::size_t q = 0; q + 1 < runs.size(); q += 2) {
          const std::uint32_t a = std::max(runs[q], 1u), e = std::min(runs[q + 1], n - 1);
          if (a < e) runs[kept++] = a, runs[kept++] = e;
        }
        runs.resize(kept);
      }
      counts[id] = static_cast<std::uint32_t>(runs.size());
      block_runs[b].insert(block_runs[b].end(), runs.begin(), runs.end());
    }
  });
  run_offset_.resize(nlines + 1);
  run_offset_[0] = 0;
  for (std::size_t id = 0; id < nlines; ++id) run_offset_[id + 1] = run_offset_[id] + counts[id];
  runs_.clear();
  runs_.reserve(run_offset_.back());
  for (auto& br : block_runs) runs_.insert(runs_.end(), br.begin(), br.end());
  std::array<std::size_t, 3> lines{};
  for (const auto& dl : decided)
    for (int m = 0; m < 3; ++m) lines[m] += dl[m];
  const std::size_t n = frame_.plane_count(0);
  stats_.vertices_by_crossings = lines[0] * n;
  stats_.vertices_by_vote = lines[1] * n;
  stats_.vertices_by_winding = lines[2] * n;
  stats_.repaired_vertices = stats_.vertices_by_vote + stats_.vertices_by_winding;
  stats_.winding_evaluations = 0;
  for (std::size_t e : evaluations) stats_.winding_evaluations += e;
}

bool HermiteGrid::inside(std::uint32_t i, std::uint32_t j, std::uint32_t k) const {
  const std::uint32_t id = line_id(0, j, k);
  const std::uint32_t* first = runs_.data() + run_offset_[id];
  const std::uint32_t* last = runs_.data() + run_offset_[id + 1];
  // Runs are [begin, end) pairs flattened: i is inside when an odd number of bounds are <= i.
  const auto pos = std::upper_bound(first, last, i) - first;
  return (pos & 1) != 0;
}

namespace {

/// Indices where two run lists (flattened [begin, end) pairs) differ in state.
template <class F>
void for_each_difference(std::span<const std::uint32_t> a, std::span<const std::uint32_t> b, F&& f) {
  // Merge the bounds: the state of each list toggles at its bounds; report the spans
  // where exactly one list is inside, index by index.
  std::size_t ia = 0, ib = 0;
  bool sa = false, sb = false;
  std::uint32_t pos = 0;
  while (ia < a.size() || ib < b.size()) {
    const std::uint32_t next = std::min(ia < a.size() ? a[ia] : UINT32_MAX, ib < b.size() ? b[ib] : UINT32_MAX);
    if (sa != sb)
      for (std::uint32_t i = pos; i < next; ++i) f(i, sa);
    while (ia < a.size() && a[ia] == next) sa = !sa, ++ia;
    while (ib < b.size() && b[ib] == next) sb = !sb, ++ib;
    pos = next;
  }
}

}  // namespace

std::vector<SignEdge> HermiteGrid::sign_edges() const {
  const Lines& L = lines_[0];
  const std::uint32_t ny = L.nu, nz = L.nv;
  std::vector<std::vector<SignEdge>> per_k(nz);
  auto runs = [&](std::uint32_t j, std::uint32_t k) {
    const std::uint32_t id = line_id(0, j, k);
    return std::span<const std::uint32_t>(runs_.data() + run_offset_[id], runs_.data() + run_offset_[id + 1]);
  };
  tbb::parallel_for(std::uint32_t(0), nz, [&](std::uint32_t k) {
    std::vector<SignEdge>& out = per_k[k];
    for (std::uint32_t j = 0; j < ny; ++j) {
      const auto r = runs(j, k);
      for (std::size_t q = 0; q < r.size(); q += 2) {
        if (r[q] > 0) out.push_back({r[q] - 1, j, k, 0, false});
        if (r[q + 1] < frame_.plane_count(0)) out.push_back({r[q + 1] - 1, j, k, 0, true});
      }
      if (j + 1 < ny)
        for_each_difference(r, runs(j + 1, k), [&](std::uint32_t i, bool lower_in) {
          out.push_back({i, j, k, 1, lower_in});
        });
      if (k + 1 < nz)
        for_each_difference(r, runs(j, k + 1), [&](std::uint32_t i, bool lower_in) {
          out.push_back({i, j, k, 2, lower_in});
        });
    }
  });
  std::vector<SignEdge> all;
  std::size_t total = 0;
  for (const auto& v : per_k) total += v.size();
  all.reserve(total);
  for (const auto& v : per_k) all.insert(all.end(), v.begin(), v.end());
  return all;
}

std::vector<std::vector<std::uint64_t>> HermiteGrid::surface_cells(std::size_t bitmap_limit) const {
  const std::uint32_t nx = frame_.plane_count(0), ny = frame_.plane_count(1), nz = frame_.plane_count(2);
  const double d = frame_.perturbation();
  // Index i of the edge (i, i+1) along `axis` that holds a crossing at t: x_i + d < t <= x_{i+1} + d;
  // planes.size() when none does.
  auto edge_of = [&](int axis, double t) {
    const std::vector<double>& p = frame_.planes(axis);
    const auto up = static_cast<std::size_t>(std::lower_bound(p.begin(), p.end(), t - d) - p.begin());
    return up == 0 || up >= p.size() ? static_cast<std::uint32_t>(p.size()) : static_cast<std::uint32_t>(up - 1);
  };
  // f(i) for each edge (i, i+1) of line (axis, u, v) that holds a crossing, once.
  auto for_each_edge_with_crossings = [&](int axis, std::uint32_t u, std::uint32_t v, auto&& f) {
    const auto none = static_cast<std::uint32_t>(frame_.plane_count(axis));
    std::uint32_t last = none;
    for (const Crossing& c : line(axis, u, v)) {
      const std::uint32_t i = edge_of(axis, c.t);
      if (i == none || i == last) continue;
      f(i);
      last = i;
    }
  };
  // The z-lines' crossing edges, by the slab they lie in: (j << 22 | i) of the line.
  std::vector<std::vector<std::uint64_t>> z_edges(nz);
  {
    std::vector<std::vector<std::pair<std::uint32_t, std::uint32_t>>> per_j(ny);  // (k, i)
    tbb::parallel_for(std::uint32_t(0), ny, [&](std::uint32_t j) {
      for (std::uint32_t i = 0; i < nx; ++i)
        for_each_edge_with_crossings(2, i, j, [&](std::uint32_t k) { per_j[j].push_back({k, i}); });
    });
    for (std::uint32_t j = 0; j < ny; ++j)
      for (const auto& [k, i] : per_j[j]) z_edges[k].push_back(std::uint64_t(j) << 22 | i);
  }
  auto runs = [&](std::uint32_t j, std::uint32_t k) {
    const std::uint32_t id = line_id(0, j, k);
    return std::span<const std::uint32_t>(runs_.data() + run_offset_[id], runs_.data() + run_offset_[id + 1]);
  };
  std::vector<std::vector<std::uint64_t>> out(nz);
  // Bitmaps of a slab's cells (bit j * nx + i): any, and around a sign change without data;
  // a bit per word of `any` that has one set, so reading back visits only the words the
  // surface touched (the cost stays with the surface, not the slab's area).
  struct Bitmaps {
    std::vector<std::uint64_t> any, no_data, words;
  };
  const std::size_t slab_cells = static_cast<std::size_t>(nx) * ny;
  const bool bitmap = slab_cells <= bitmap_limit;
  const std::size_t words = bitmap ? (slab_cells + 63) / 64 : 0;
  tbb::enumerable_thread_specific<Bitmaps> bitmaps([&] {
    return Bitmaps{std::vector<std::uint64_t>(words, 0), std::vector<std::uint64_t>(words, 0),
                   std::vector<std::uint64_t>((words + 63) / 64, 0)};
  });
  tbb::parallel_for(std::uint32_t(0), nz, [&](std::uint32_t k) {
    std::vector<std::uint64_t>& cells = out[k];
    Bitmaps* bits = bitmap ? &bitmaps.local() : nullptr;
    auto add = [&](std::uint32_t i, std::uint32_t j, bool no_data) {
      if (bitmap) {
        const std::size_t bit = static_cast<std::size_t>(j) * nx + i, w = bit >> 6;
        bits->any[w] |= std::uint64_t(1) << (bit & 63);
        bits->no_data[w] |= std::uint64_t(no_data) << (bit & 63);
        bits->words[w >> 6] |= std::uint64_t(1) << (w & 63);
      } else {
        cells.push_back((std::uint64_t(j) << 22 | i) << 1 | std::uint64_t(no_data));
      }
    };
    // The cells of slab k around an edge along x or y at (i, j) on plane k2 of z (k or k + 1),
    // and around an edge along z at (i, j) in the slab.
    auto x_edge = [&](std::uint32_t i, std::uint32_t j, bool no_data) {
      if (j > 0) add(i, j - 1, no_data);
      add(i, j, no_data);
    };
    auto y_edge = [&](std::uint32_t i, std::uint32_t j, bool no_data) {
      if (i > 0) add(i - 1, j, no_data);
      add(i, j, no_data);
    };
    auto z_edge = [&](std::uint32_t i, std::uint32_t j, bool no_data) {
      x_edge(i, j, no_data);
      if (i > 0) x_edge(i - 1, j, no_data);
    };
    for (std::uint32_t k2 = k; k2 <= k + 1 && k2 < nz; ++k2) {
      for (std::uint32_t j = 0; j < ny; ++j) {
        for_each_edge_with_crossings(0, j, k2, [&](std::uint32_t i) { x_edge(i, j, false); });
        const auto r = runs(j, k2);
        for (std::size_t q = 0; q < r.size(); q += 2) {
          if (r[q] > 0 && edge(0, r[q] - 1, j, k2).empty()) x_edge(r[q] - 1, j, true);
          if (r[q + 1] < nx && edge(0, r[q + 1] - 1, j, k2).empty()) x_edge(r[q + 1] - 1, j, true);
        }
        if (j + 1 < ny)
          for_each_difference(r, runs(j + 1, k2), [&](std::uint32_t i, bool) {
            if (edge(1, i, j, k2).empty()) y_edge(i, j, true);
          });
      }
      for (std::uint32_t i = 0; i < nx; ++i)
        for_each_edge_with_crossings(1, k2, i, [&](std::uint32_t j) { y_edge(i, j, false); });
    }
    for (const std::uint64_t e : z_edges[k]) z_edge(static_cast<std::uint32_t>(e & 0x3FFFFF), static_cast<std::uint32_t>(e >> 22), false);
    if (k + 1 < nz)
      for (std::uint32_t j = 0; j < ny; ++j)
        for_each_difference(runs(j, k), runs(j, k + 1), [&](std::uint32_t i, bool) {
          if (edge(2, i, j, k).empty()) z_edge(i, j, true);
        });
    if (bitmap) {
      // Read back in order (j, then i) and cleared for the thread's next slab.
      auto for_each_word = [&](auto&& f) {
        for (std::size_t q = 0; q < bits->words.size(); ++q)
          for (std::uint64_t m = bits->words[q]; m != 0; m &= m - 1)
            f(q * 64 + static_cast<std::size_t>(std::countr_zero(m)));
      };
      std::size_t count = 0;
      for_each_word([&](std::size_t w) { count += static_cast<std::size_t>(std::popcount(bits->any[w])); });
      cells.reserve(count);
      for_each_word([&](std::size_t w) {
        for (std::uint64_t a = bits->any[w]; a != 0; a &= a - 1) {
          const int b = std::countr_zero(a);
          const std::size_t bit = w * 64 + static_cast<std::size_t>(b);
          const auto i = static_cast<std::uint32_t>(bit % nx), j = static_cast<std::uint32_t>(bit / nx);
          cells.push_back((std::uint64_t(j) << 22 | i) << 1 | ((bits->no_data[w] >> b) & 1));
        }
        bits->any[w] = 0;
        bits->no_data[w] = 0;
      });
      std::fill(bits->words.begin(), bits->words.end(), 0);
      return;
    }
    // Sorted and unique by cell; a cell is without data when any of its edges is.
    std::sort(cells.begin(), cells.end());
    std::size_t w = 0;
    for (std::size_t r = 0; r < cells.size(); ++r) {
      if (w > 0 && (cells[w - 1] >> 1) == (cells[r] >> 1)) {
        cells[w - 1] |= cells[r] & 1;
        continue;
      }
      cells[w++] = cells[r];
    }
    cells.resize(w);
    cells.shrink_to_fit();
  });
  return out;
}

const detail::McCase& HermiteGrid::dc_cell_case(const std::array<std::uint32_t, 3>& o, int cc) const {
  return detail::dc_cell_case_of(*this, o, cc);
}

std::size_t HermiteGrid::crossing_count() const {
  return lines_[0].crossings.size() + lines_[1].crossings.size() + lines_[2].crossings.size();
}

std::size_t HermiteGrid::memory_bytes() const {
  std::size_t b = (runs_.capacity() + run_offset_.capacity()) * sizeof(std::uint32_t);
  for (const Lines& L : lines_)
    b += L.offset.capacity() * sizeof(std::uint32_t) + L.crossings.capacity() * sizeof(Crossing) + L.consistent.capacity();
  return b;
}

}  // namespace octomesh
