// Local repair of a closed triangle surface as a user's tools judge it: welded by
// position, 2-manifold, no degenerate triangle, no pair of triangles that meet other than
// at what they share. Edge collapses onto an existing vertex, edge flips and vertex moves
// towards their neighbours, each kept only when the exact test finds fewer pairs around
// it than before.
#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <unordered_map>

#include "collapse.h"
#include "octomesh/contour.h"

namespace octomesh {

namespace {

using Tri = std::array<std::uint32_t, 3>;
constexpr std::uint32_t none = 0xFFFFFFFFu;

/// The surface being repaired: positions, triangles (dead ones kept as holes in the
/// numbering), the triangles at each vertex and a hash grid of triangle boxes.
class Surface {
 public:
  Surface(const TriangleMesh& m, const RepairOptions& o) : options_(o) {
    for (std::size_t v = 0; v < m.vertex_count(); ++v) p_.emplace_back(m.xyz[3 * v], m.xyz[3 * v + 1], m.xyz[3 * v + 2]);
    at_.resize(p_.size());
    double sum = 0;
    for (std::size_t t = 0; t < m.triangle_count(); ++t) {
      const Tri x{m.tri[3 * t], m.tri[3 * t + 1], m.tri[3 * t + 2]};
      sum += (p_[x[0]] - p_[x[1]]).norm();
      add(x);
    }
    cell_ = t_.empty() ? 1 : std::max(2 * sum / t_.size(), 1e-300);
    for (std::uint32_t t = 0; t < t_.size(); ++t) index(t);
  }

  bool alive(std::uint32_t t) const { return alive_[t] != 0; }
  const Tri& tri(std::uint32_t t) const { return t_[t]; }
  const Vec3& pos(std::uint32_t v) const { return p_[v]; }

  TriangleMesh mesh(std::vector<std::uint32_t>* index_of = nullptr) const {
    TriangleMesh m;
    std::vector<std::uint32_t> to(p_.size(), none);
    std::uint32_t n = 0;
    for (std::uint32_t t = 0; t < t_.size(); ++t) {
      if (!alive_[t]) continue;
      if (index_of) index_of->push_back(t);
      for (std::uint32_t v : t_[t]) {
        if (to[v] == none) {
          to[v] = n++;
          m.xyz.insert(m.xyz.end(), {p_[v][0], p_[v][1], p_[v][2]});
        }
        m.tri.push_back(to[v]);
      }
    }
    return m;
  }

  bool degenerate(const Vec3& a, const Vec3& b, const Vec3& c) const {
    if (options_.collinear) return options_.collinear(a, b, c);
    return (b - a).cross(c - a).squaredNorm() == 0;
  }
  bool degenerate(std::uint32_t t) const { return degenerate(p_[t_[t][0]], p_[t_[t][1]], p_[t_[t][2]]); }

  /// Replaces the triangles `gone` by `made` when every triangle made is non-degenerate,
  /// passes the near test, and they meet fewer triangles around them than the old ones did
  /// (none, or fewer); returns whether. Facing is not tested: a fold's own triangles face
  /// the wrong way; the near test bounds how far a new triangle strays.
  bool replace(const std::vector<std::uint32_t>& gone, const std::vector<Tri>& made) {
    for (const Tri& x : made)
      if (degenerate(p_[x[0]], p_[x[1]], p_[x[2]]) || !near_input(x)) return false;
    // Pairs the new triangles make with those around them, against those the old ones made:
    // kept when fewer (none, mostly), so the total falls with every operation kept.
    const std::size_t after = pairs_with(made, gone);
    std::vector<Tri> old;
    for (std::uint32_t t : gone) old.push_back(t_[t]);
    const std::size_t before = pairs_with(old, gone);
    if (after > 0 && (plateau_ && collapsing_ ? after > before : after >= before)) return false;
    for (std::uint32_t t : gone) kill(t);
    for (const Tri& x : made) index(add(x));
    return true;
  }

  /// Triangles at v (live ones).
  const std::vector<std::uint32_t>& around(std::uint32_t v) {
    auto& a = at_[v];
    a.erase(std::remove_if(a.begin(), a.end(), [&](std::uint32_t t) { return !alive_[t]; }), a.end());
    return a;
  }

  void ring(std::uint32_t v, std::vector<std::uint32_t>& out) {
    out.clear();
    for (std::uint32_t t : around(v))
      for (std::uint32_t w : t_[t])
        if (w != v) out.push_back(w);
    std::sort(out.begin(), out.end());
    out.erase(std::unique(out.begin(), out.end()), out.end());
  }

  /// Collapses edge (a, b) onto b: a's triangles take b instead, the two on the edge go.
  bool collapse(std::uint32_t a, std::uint32_t b) {
    if (options_.max_move > 0 && (p_[a] - p_[b]).norm() > options_.max_move) return false;
    std::vector<std::uint32_t> gone, opposite;
    std::vector<Tri> made;
    for (std::uint32_t t : around(a)) {
      const Tri& x = t_[t];
      gone.push_back(t);
      if (x[0] == b || x[1] == b || x[2] == b) {
        for (std::uint32_t w : x)
          if (w != a && w != b) opposite.push_back(w);
        continue;
      }
      Tri y = x;
      for (std::uint32_t& w : y)
        if (w == a) w = b;
      made.push_back(y);
    }
    if (opposite.size() != 2 || opposite[0] == opposite[1]) return false;  // not a manifold edge
    ring(a, ra_);
    ring(b, rb_);
    if (ra_.size() <= 3 || rb_.size() <= 3) return false;  // never shrink a tetrahedron
    common_.clear();
    std::set_intersection(ra_.begin(), ra_.end(), rb_.begin(), rb_.end(), std::back_inserter(common_));
    std::sort(opposite.begin(), opposite.end());
    if (common_ != opposite) return false;  // the link condition
    collapsing_ = true;
    const bool done = replace(gone, made);
    collapsing_ = false;
    return done;
  }

  /// Moves vertex v to q (not farther than max_move), its triangles as they are.
  bool move(std::uint32_t v, const Vec3& q) {
    if (options_.max_move > 0 && (p_[v] - q).norm() > options_.max_move) return false;
    const std::vector<std::uint32_t> fan = around(v);
    std::vector<Tri> tris;
    for (std::uint32_t t : fan) tris.push_back(t_[t]);
    const Vec3 was = p_[v];
    p_[v] = q;
    bool ok = true;
    for (const Tri& x : tris) ok = ok && !degenerate(p_[x[0]], p_[x[1]], p_[x[2]]) && near_input(x);
    // The costly counts only for a move that passes the cheap tests; the count before
    // only when the one after is not 0.
    if (ok) {
      const std::size_t after = pairs_with(tris, fan);
      if (after > 0) {
        p_[v] = was;
        const std::size_t before = pairs_with(tris, fan);
        p_[v] = q;
        ok = after < before;
      }
    }
    if (!ok) {
      p_[v] = was;
      return false;
    }
    for (std::uint32_t t : fan) index(t);  // the old cells still list it: harmless, boxes are tested
    return true;
  }

  /// Stuck rounds: a collapse may also keep the count of pairs around it (it removes two
  /// triangles, so this ends), for folds that only two operations together undo.
  void set_plateau(bool on) { plateau_ = on; }

  /// v's neighbours (a copy).
  std::vector<std::uint32_t> neighbours(std::uint32_t v) {
    std::vector<std::uint32_t> r;
    ring(v, r);
    return r;
  }

  /// The mean of v's neighbours.
  Vec3 ring_mean(std::uint32_t v) {
    ring(v, ra_);
    Vec3 m = Vec3::Zero();
    for (std::uint32_t w : ra_) m += p_[w];
    return ra_.empty() ? p_[v] : Vec3(m / ra_.size());
  }

  /// Flips edge (a, b) to the diagonal between the two vertices opposite it.
  bool flip(std::uint32_t a, std::uint32_t b) {
    std::uint32_t t1 = none, t2 = none, c = none, d = none;
    int count = 0;
    for (std::uint32_t t : around(a)) {
      const Tri& x = t_[t];
      for (int k = 0; k < 3; ++k) {
        if (x[k] == a && x[(k + 1) % 3] == b) t1 = t, c = x[(k + 2) % 3], ++count;
        if (x[k] == b && x[(k + 1) % 3] == a) t2 = t, d = x[(k + 2) % 3], ++count;
      }
    }
    if (count != 2 || t1 == none || t2 == none || c == d) return false;
    ring(c, ra_);
    if (std::binary_search(ra_.begin(), ra_.end(), d)) return false;  // the diagonal exists
    return replace({t1, t2}, {Tri{c, a, d}, Tri{d, b, c}});
  }

 private:
  /// Pairs between the triangles `tris` and the live triangles whose boxes meet theirs
  /// (less `skip`), and among `tris`.
  std::size_t pairs_with(const std::vector<Tri>& tris, const std::vector<std::uint32_t>& skip) {
    Vec3 lo = Vec3::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
    for (const Tri& x : tris)
      for (std::uint32_t v : x) lo = lo.cwiseMin(p_[v]), hi = hi.cwiseMax(p_[v]);
    near_.clear();
    // A live triangle whose box meets the query's, less `skip`: the box is tested before
    // anything is gathered and sorted (beside much smaller triangles the large ones are
    // many; at 2^19 cells per side sorting them all for every query was a third of a 34 s
    // run).
    auto consider = [&](std::uint32_t t) {
      if (!alive_[t]) return;
      const Tri& x = t_[t];
      const Vec3 tlo = p_[x[0]].cwiseMin(p_[x[1]]).cwiseMin(p_[x[2]]), thi = p_[x[0]].cwiseMax(p_[x[1]]).cwiseMax(p_[x[2]]);
      if ((tlo.array() > hi.array()).any() || (thi.array() < lo.array()).any()) return;
      if (std::find(skip.begin(), skip.end(), t) == skip.end()) near_.push_back(t);
    };
    if (small(lo, hi)) {
      for_cells(lo, hi, [&](std::uint64_t key) {
        const auto it = grid_.find(key);
        if (it != grid_.end())
          for (std::uint32_t t : it->second) consider(t);
      });
      for (std::uint32_t t : big_) consider(t);
      std::sort(near_.begin(), near_.end());
      near_.erase(std::unique(near_.begin(), near_.end()), near_.end());
    } else {
      // A box over more cells than triangles are worth (a large triangle beside small
      // ones): every triangle whose box meets it, already in order.
      for (std::uint32_t t = 0; t < t_.size(); ++t) consider(t);
    }
    TriangleMesh sub;
    local_.clear();
    auto put = [&](const Tri& x) {
      for (std::uint32_t v : x) {
        auto [it, fresh] = local_.try_emplace(v, static_cast<std::uint32_t>(local_.size()));
        if (fresh) sub.xyz.insert(sub.xyz.end(), {p_[v][0], p_[v][1], p_[v][2]});
        sub.tri.push_back(it->second);
      }
    };
    std::vector<std::uint8_t> flag;
    for (const Tri& x : tris) put(x), flag.push_back(1);
    for (std::uint32_t t : near_) put(t_[t]), flag.push_back(0);  // each meets the box
    return options_.intersections(sub, flag).size();
  }

  /// Whether the triangle's centroid and edge midpoints pass options_.near (always
  /// without it).
  bool near_input(const Tri& x) const {
    if (!options_.near) return true;
    const Vec3 &a = p_[x[0]], &b = p_[x[1]], &c = p_[x[2]];
    for (const Vec3& q : {Vec3((a + b + c) / 3), Vec3(0.5 * (a + b)), Vec3(0.5 * (b + c)), Vec3(0.5 * (c + a))})
      if (!options_.near(q)) return false;
    return true;
  }

  std::uint32_t add(const Tri& x) {
    const auto t = static_cast<std::uint32_t>(t_.size());
    t_.push_back(x);
    alive_.push_back(1);
    for (std::uint32_t v : x) at_[v].push_back(t);
    return t;
  }
  void kill(std::uint32_t t) { alive_[t] = 0; }

  /// Whether a box spans few enough hash cells to go through them (at most 4096, and
  /// coordinates that fit the cells' integers); bigger triangles are listed apart.
  bool small(const Vec3& lo, const Vec3& hi) const {
    double count = 1;
    for (int k = 0; k < 3; ++k) {
      const double a = std::floor(lo[k] / cell_), b = std::floor(hi[k] / cell_);
      if (!(std::abs(a) < 1e15 && std::abs(b) < 1e15)) return false;
      count *= b - a + 1;
    }
    return count <= 4096;
  }

  template <class F>
  void for_cells(const Vec3& lo, const Vec3& hi, F&& f) const {
    std::int64_t a[3], b[3];
    for (int k = 0; k < 3; ++k) a[k] = static_cast<std::int64_t>(std::floor(lo[k] / cell_)), b[k] = static_cast<std::int64_t>(std::floor(hi[k] / cell_));
    for (std::int64_t z = a[2]; z <= b[2]; ++z)
      for (std::int64_t y = a[1]; y <= b[1]; ++y)
        for (std::int64_t x = a[0]; x <= b[0]; ++x)
          f((static_cast<std::uint64_t>(x) & 0x1FFFFF) | (static_cast<std::uint64_t>(y) & 0x1FFFFF) << 21 |
            (static_cast<std::uint64_t>(z) & 0x1FFFFF) << 42);
  }
  void index(std::uint32_t t) {
    const Tri& x = t_[t];
    const Vec3 lo = p_[x[0]].cwiseMin(p_[x[1]]).cwiseMin(p_[x[2]]), hi = p_[x[0]].cwiseMax(p_[x[1]]).cwiseMax(p_[x[2]]);
    if (small(lo, hi))
      for_cells(lo, hi, [&](std::uint64_t key) { grid_[key].push_back(t); });
    else
      big_.push_back(t);
  }

  const RepairOptions& options_;
  std::vector<Vec3> p_;
  std::vector<Tri> t_;
  std::vector<std::uint8_t> alive_;
  std::vector<std::vector<std::uint32_t>> at_;
  std::unordered_map<std::uint64_t, std::vector<std::uint32_t>> grid_;
  std::vector<std::uint32_t> big_;  // triangles over too many cells, tested with every query
  bool plateau_ = false, collapsing_ = false;
  double cell_ = 1;
  std::vector<std::uint32_t> near_, ra_, rb_, common_;
  std::unordered_map<std::uint32_t, std::uint32_t> local_;
};

/// Moves every vertex that shares its position with another (the copies split_nonmanifold
/// made, crossings snapped to one point) a little way into its own fan, towards the mean
/// of its neighbours, so the sheets that touched there are apart by position too. Returns
/// the vertices moved.
std::size_t separate_copies(TriangleMesh& m, double fraction) {
  const std::size_t nv = m.vertex_count();
  std::vector<std::uint32_t> order(nv);
  std::iota(order.begin(), order.end(), 0u);
  std::sort(order.begin(), order.end(), [&](std::uint32_t a, std::uint32_t b) {
    const auto pa = m.vertex(a), pb = m.vertex(b);
    return pa < pb || (pa == pb && a < b);
  });
  std::vector<std::uint8_t> shared(nv, 0);
  for (std::size_t i = 1; i < nv; ++i)
    if (m.vertex(order[i]) == m.vertex(order[i - 1])) shared[order[i]] = shared[order[i - 1]] = 1;
  std::vector<Vec3> sum(nv, Vec3::Zero());
  std::vector<std::uint32_t> count(nv, 0);
  for (std::size_t t = 0; t < m.triangle_count(); ++t)
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t v = m.tri[3 * t + k];
      if (!shared[v]) continue;
      for (int j = 1; j <= 2; ++j) {
        const std::uint32_t w = m.tri[3 * t + (k + j) % 3];
        sum[v] += Vec3(m.xyz[3 * w], m.xyz[3 * w + 1], m.xyz[3 * w + 2]);
        ++count[v];
      }
    }
  std::size_t moved = 0;
  for (std::uint32_t v = 0; v < nv; ++v) {
    if (!shared[v] || count[v] == 0) continue;
    const Vec3 p(m.xyz[3 * v], m.xyz[3 * v + 1], m.xyz[3 * v + 2]);
    const Vec3 q = p + fraction * (sum[v] / count[v] - p);
    for (int a = 0; a < 3; ++a) m.xyz[3 * v + a] = q[a];
    ++moved;
  }
  return moved;
}

}  // namespace

void repair_surface(TriangleMesh& mesh, const RepairOptions& options, RepairStats* stats) {
  RepairStats st;
  // Touching sheets (edges with more than two triangles, vertices with several fans)
  // become separate sheets; then every vertex that shares its position with another moves
  // a little way into its own fan, so the surface is the same 2-manifold by position as
  // by index.
  st.split_vertices = detail::split_nonmanifold(mesh);
  st.separated = separate_copies(mesh, options.separation);
  if (options.bubble_size > 0)  // (no edge is 0 long after the separation: only the bubbles go)
    st.bubbles = detail::collapse_short_edges(mesh, 0, options.bubble_size, options.bubble_thickness).tiny_components;
  if (!options.intersections) {
    if (stats) *stats = st;
    return;
  }
  Surface s(mesh, options);
  std::vector<std::uint32_t> index_of;
  bool stuck = false;  // the last round changed nothing: this one may go across a plateau
  for (int round = 0;; ++round) {
    index_of.clear();
    const TriangleMesh m = s.mesh(&index_of);
    const auto pairs = options.intersections(m, std::vector<std::uint8_t>(m.triangle_count(), 1));
    std::vector<std::vector<std::uint32_t>> defects;  // triangles (surface indices) to mend together
    for (const auto& [f, g] : pairs) defects.push_back({index_of[f], index_of[g]});
    std::size_t degenerate = 0;
    for (std::uint32_t t : index_of)
      if (s.degenerate(t)) defects.push_back({t}), ++degenerate;
    if (round == 0) st.first_pairs = pairs.size(), st.first_degenerate = degenerate;
    st.pairs = pairs.size();
    st.degenerate = degenerate;
    st.rounds = round;
    if (defects.empty() || round >= options.max_rounds) break;
    s.set_plateau(stuck);
    std::size_t changed = 0;
    for (const auto& d : defects) {
      if (std::any_of(d.begin(), d.end(), [&](std::uint32_t t) { return !s.alive(t); })) continue;  // mended already
      // The edges of the defect's triangles, shortest first; per edge a collapse onto
      // either end, then a flip.
      std::vector<std::pair<double, std::pair<std::uint32_t, std::uint32_t>>> edges;
      for (std::uint32_t t : d)
        for (int k = 0; k < 3; ++k) {
          const std::uint32_t a = s.tri(t)[k], b = s.tri(t)[(k + 1) % 3];
          edges.push_back({(s.pos(a) - s.pos(b)).norm(), {std::min(a, b), std::max(a, b)}});
        }
      std::sort(edges.begin(), edges.end());
      edges.erase(std::unique(edges.begin(), edges.end()), edges.end());
      bool done = false;
      for (const auto& [len, e] : edges) {
        if (s.collapse(e.first, e.second) || s.collapse(e.second, e.first)) {
          ++st.collapses, done = true;
          break;
        }
      }
      for (std::size_t i = edges.size(); i-- > 0 && !done;)  // flips: longest first
        if (s.flip(edges[i].second.first, edges[i].second.second)) ++st.flips, done = true;
      // Last, a vertex of the defect towards the mean of its neighbours (all the way, then
      // half): a fan folded over itself unfolds. Vertices shared by the defect first.
      std::vector<std::pair<int, std::uint32_t>> verts;
      for (std::uint32_t t : d)
        for (std::uint32_t v : s.tri(t)) verts.push_back({0, v});
      std::sort(verts.begin(), verts.end(), [](const auto& a, const auto& b) { return a.second < b.second; });
      for (std::size_t i = 0; i < verts.size();) {
        std::size_t j = i;
        while (j < verts.size() && verts[j].second == verts[i].second) ++j;
        for (std::size_t k = i; k < j; ++k) verts[k].first = -static_cast<int>(j - i);
        i = j;
      }
      std::sort(verts.begin(), verts.end());
      verts.erase(std::unique(verts.begin(), verts.end()), verts.end());
      for (const auto& [rank, v] : verts) {
        if (done) break;
        // Its whole fan's edges, onto the far end, shortest first (a fold around a vertex
        // often lies beyond the two triangles of the pair).
        std::vector<std::pair<double, std::uint32_t>> out;
        for (std::uint32_t w : s.neighbours(v)) out.push_back({(s.pos(w) - s.pos(v)).norm(), w});
        std::sort(out.begin(), out.end());
        for (const auto& [len, w] : out)
          if (!done && s.collapse(v, w)) ++st.collapses, done = true;
        if (done) break;
        const Vec3 p = s.pos(v), m = s.ring_mean(v);
        for (double f : {1.0, 0.5, 0.25})
          if (!done && s.move(v, p + f * (m - p))) ++st.moves, done = true;
      }
      changed += done;
    }
    if (changed == 0 && stuck) break;
    stuck = changed == 0;
  }
  mesh = s.mesh();
  if (stats) *stats = st;
}

}  // namespace octomesh
