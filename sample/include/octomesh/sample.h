// Sampling the input: the grid frame, the Embree scene and the Hermite data on the grid
// lines.
//
//   Frame        padded domain and the per-axis coordinates of its grid planes
//                (uniform, or user mesh lines), plus the re-centring origin.
//   Scene        an Embree 3 BVH over the input triangles (robust mode, no globals).
//   HermiteGrid  the exact surface crossings of every grid line (position and unit
//                normal, every crossing kept) and the inside/outside state of every
//                grid vertex, stored sparsely: memory grows with the crossings. Signs follow
//                the inside/outside rule of solid.h.
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <memory>
#include <functional>
#include <iterator>
#include <span>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "octomesh/error.h"
#include "octomesh/mesh.h"
#include "octomesh/progress.h"
#include "octomesh/qef.h"

namespace octomesh {

/// Invalid grid settings (resolution, voxel size, mesh lines): ErrorKind::invalid_options.
class GridError : public Error {
 public:
  explicit GridError(const std::string& what) : Error(ErrorKind::invalid_options, what) {}
};

/// Embree reported an error (out of memory, invalid arguments): ErrorKind::internal.
class SceneError : public Error {
 public:
  explicit SceneError(const std::string& what) : Error(ErrorKind::internal, what) {}
};

struct FrameOptions {
  int resolution = 256;    ///< cells along the longest side of the bounding box
  double voxel_size = 0;   ///< when > 0, overrides resolution
  int padding = 1;         ///< empty cells added beyond the bounding box on every side
};

/// Largest number of cells along one axis (keys pack 21 bits per axis).
inline constexpr std::uint32_t max_cells_per_axis = (1u << 21) - 2;

class Frame {
 public:
  /// Uniform planes: spacing h = longest side / resolution (or voxel_size), starting
  /// `padding` cells below the box minimum, so a box corner lies on a grid vertex.
  static Frame uniform(const Bounds& bounds, const FrameOptions& options);
  /// User planes (strictly increasing per axis); they must enclose the bounding box
  /// with at least one cell of margin on each side.
  static Frame from_planes(std::array<std::vector<double>, 3> planes, const Bounds& bounds);

  std::uint32_t cells(int axis) const { return static_cast<std::uint32_t>(planes_[axis].size() - 1); }
  std::uint32_t plane_count(int axis) const { return static_cast<std::uint32_t>(planes_[axis].size()); }
  double plane(int axis, std::uint32_t i) const { return planes_[axis][i]; }
  const std::vector<double>& planes(int axis) const { return planes_[axis]; }
  bool is_uniform() const { return uniform_; }
  double min_spacing() const { return min_spacing_; }
  double max_spacing() const { return max_spacing_; }
  /// Origin of the local coordinates used for Embree's floats.
  const Vec3& centre() const { return centre_; }
  /// Grid vertices are treated as shifted by this amount along +x, +y and +z, so a
  /// surface lying exactly on a grid plane or line is on a well-defined side of it.
  double perturbation() const { return perturbation_; }
  Box cell_box(std::uint32_t i, std::uint32_t j, std::uint32_t k) const;
  Vec3 vertex(std::uint32_t i, std::uint32_t j, std::uint32_t k) const {
    return {planes_[0][i], planes_[1][j], planes_[2][k]};
  }
  Bounds domain() const;
  /// The index of the first plane along `axis` not below x (std::lower_bound's answer, 0
  /// to plane_count): guessed from the mean spacing and stepped to, a search where the
  /// planes are spaced unevenly.
  std::uint32_t plane_at_or_above(int axis, double x) const;

 private:
  void finish();
  std::array<std::vector<double>, 3> planes_;
  Vec3 centre_ = Vec3::Zero();
  double perturbation_ = 0;
  double min_spacing_ = 0;
  double max_spacing_ = 0;
  bool uniform_ = false;
};

/// A hit of a ray with one input triangle.
struct RawHit {
  float t;
  std::uint32_t prim;
};

class Scene {
 public:
  /// Builds the BVH over the mesh in coordinates relative to `centre`.
  Scene(const TriangleMesh& mesh, const Vec3& centre);
  ~Scene();
  Scene(const Scene&) = delete;
  Scene& operator=(const Scene&) = delete;

  /// Every hit of the ray origin + t * e_axis, t in [0, length]; origin in local coordinates.
  void line_hits(int axis, const Vec3& local_origin, double length, std::vector<RawHit>& hits) const;
  /// Every hit of the segment from + t * (to - from), t in [t0, t1] (local coordinates;
  /// t in the hits is that parameter, in float).
  void segment_hits(const Vec3& local_from, const Vec3& local_to, double t0, double t1, std::vector<RawHit>& hits) const;
  /// The nearest hit of the ray origin + t * dir, t >= 0 (local coordinates; t in units of
  /// dir); false when it misses.
  bool first_hit(const Vec3& local_origin, const Vec3& dir, RawHit& hit) const;
  /// Distance from a point (local coordinates) to the nearest input triangle, computed in
  /// double, when it is at most `radius`; +infinity otherwise (Embree point query).
  double distance_within(const Vec3& local_point, double radius) const;
  /// The closest point of the input (local coordinates) when within `radius`.
  bool closest_within(const Vec3& local_point, double radius, Vec3& closest) const;
  /// The input's offset at `distance` seen from a point (local coordinates): from the
  /// input's closest point (within `radius`) out through the point to `distance` from it,
  /// into `on`; false when no input is within the radius or the point lies on it.
  bool onto_offset(const Vec3& local_point, double distance, double radius, Vec3& on) const;
  /// The input triangle nearest to the point (local coordinates) within `radius`, the
  /// lowest index among equally near ones (so the answer does not depend on the BVH's
  /// traversal); Scene::none when no triangle is within it.
  std::uint32_t nearest_index(const Vec3& local_point, double radius) const;
  /// Whether some input triangle lies within `radius` of the point (local coordinates):
  /// distance_within(p, radius) <= radius, stopping at the first triangle found (its
  /// index goes to *triangle when given).
  bool any_within(const Vec3& local_point, double radius, std::uint32_t* triangle = nullptr) const;
  /// The same, counting only triangles that face the way of `normal` (a unit normal with
  /// normal . n >= 0): the distance to the nearest sheet facing that way.
  double distance_facing(const Vec3& local_point, double radius, const Vec3& normal) const;
  /// Whether a triangle facing the way of `normal` lies within `radius` (its index goes to
  /// *triangle when given).
  bool any_facing_within(const Vec3& local_point, double radius, const Vec3& normal,
                         std::uint32_t* triangle = nullptr) const;
  /// Appends every triangle that may lie within `radius` of the point (local
  /// coordinates): a superset, from the BVH's bounds; the caller tests them exactly.
  void triangles_near(const Vec3& local_point, double radius, std::vector<std::uint32_t>& out) const;
  /// Appends the triangles whose bounds meet the box [lo, hi] (local coordinates).
  void triangles_in_box(const Vec3& lo, const Vec3& hi, std::vector<std::uint32_t>& out) const;
  const TriangleMesh& mesh() const { return mesh_; }
  const Vec3& centre() const { return centre_; }
  /// Unit normal of a triangle, from the double coordinates.
  Vec3 normal(std::uint32_t tri) const;
  /// No triangle (for callers that remember one).
  static constexpr std::uint32_t none = 0xFFFFFFFFu;
  /// Vertex of a triangle in local coordinates (double).
  Vec3 local_vertex(std::uint32_t tri, int corner) const {
    const std::uint32_t k = mesh_.tri[3 * tri + corner];
    return Vec3(mesh_.xyz[3 * k], mesh_.xyz[3 * k + 1], mesh_.xyz[3 * k + 2]) - centre_;
  }

 private:
  struct Impl;
  const TriangleMesh& mesh_;
  Vec3 centre_;
  std::unique_ptr<Impl> impl_;
};

namespace detail {
struct McCase;
}

/// An allocator that leaves trivially constructible elements uninitialised when a vector
/// grows by resize(): large buffers that threads fill in parallel right after sizing them
/// are not first zeroed (and their pages faulted in) by one thread.
template <class T>
struct UninitializedAllocator : std::allocator<T> {
  template <class U>
  struct rebind {
    using other = UninitializedAllocator<U>;
  };
  UninitializedAllocator() = default;
  template <class U>
  UninitializedAllocator(const UninitializedAllocator<U>&) noexcept {}
  template <class U>
  void construct(U* p) noexcept {
    ::new (static_cast<void*>(p)) U;
  }
  template <class U, class... A>
  void construct(U* p, A&&... a) {
    ::new (static_cast<void*>(p)) U(std::forward<A>(a)...);
  }
};
/// A vector whose resize() leaves new trivially constructible elements uninitialised.
template <class T>
using UninitializedVector = std::vector<T, UninitializedAllocator<T>>;

/// One surface crossing of a grid line.
struct Crossing {
  double t;            ///< coordinate along the line's axis (absolute)
  float n[3];          ///< unit outward normal
  std::int8_t sign;    ///< +1 entering the solid along +axis, -1 leaving
};

/// A grid edge whose end vertices differ in inside/outside state.
struct SignEdge {
  std::uint32_t i, j, k;   ///< lower vertex
  std::uint8_t axis;
  bool inside_first;       ///< the lower vertex is inside
};

/// How grid vertices get their inside/outside state (the rule: inside where the input's
/// winding number is at least 1/2).
enum class SignMethod {
  /// From the crossings along each x-line (+1 entering, -1 leaving); a line whose
  /// crossings do not pair up takes each vertex from the y and z lines through it (majority).
  crossings,
  /// The generalized winding number on every x-line with crossings (at the ends of each
  /// stretch between crossings, bisecting where they differ).
  winding,
  /// Crossings on closed input (every line pairs up, or the input has no boundary edge:
  /// then a line that does not pair up grazed an edge and the vote repairs it); on open
  /// input (some line does not pair up and some edge has an odd number of faces), the
  /// winding number on every line with crossings.
  automatic,
};

struct SamplingOptions {
  SignMethod sign = SignMethod::automatic;
  /// Hits closer than this fraction of the grid perturbation are one crossing
  /// (rays through shared edges and vertices hit two or more triangles there).
  double merge_fraction = 0.25;
  /// Progress over the blocks of lines (all three axes), and where a cancel stops it.
  Tick tick;
};

struct SamplingStats {
  std::array<std::size_t, 3> rays{};
  std::array<std::size_t, 3> raw_hits{};
  std::array<std::size_t, 3> crossings{};
  std::array<std::size_t, 3> tangent_dropped{};   ///< coincident hits whose signs cancel
  std::array<std::size_t, 3> inconsistent_lines{};  ///< crossings that do not pair up
  std::size_t repaired_vertices = 0;                ///< x-line vertices not decided by their own line
  std::size_t vertices_by_crossings = 0;            ///< states from their x-line's crossings
  std::size_t vertices_by_vote = 0;                 ///< from the y and z lines through them
  std::size_t vertices_by_winding = 0;              ///< from the generalized winding number
  std::size_t winding_evaluations = 0;              ///< of it, at grid vertices (a few per crossing)
  /// Sign changes with no input crossing (where the winding number closes a hole): their
  /// crossing placed where the winding number is 1/2, its normal down the gradient.
  std::size_t closure_crossings = 0;
  std::size_t closure_missed = 0;  ///< such edges whose ends the winding number puts on one side
};

class WindingNumber;

namespace detail {
/// Calls f(axis, start) for the 12 edges of the node at o of size s (start: the edge's
/// lower end) until f returns true; returns whether it did.
template <class F>
bool each_edge(const std::array<std::uint32_t, 3>& o, std::uint32_t s, F&& f) {
  for (int a = 0; a < 3; ++a) {
    const int au = (a + 1) % 3, av = (a + 2) % 3;
    for (int e = 0; e < 4; ++e) {
      std::array<std::uint32_t, 3> p = o;
      p[au] += s * (e & 1);
      p[av] += s * ((e >> 1) & 1);
      if (f(a, p)) return true;
    }
  }
  return false;
}
/// The corners' states of the cube with lowest vertex o and side s as an MC case (bit c
/// set when corner c is inside), from any source with inside_or_outer.
template <class Grid>
int corner_case_of(const Grid& g, const std::array<std::uint32_t, 3>& o, std::uint32_t s) {
  int cc = 0;
  for (int c = 0; c < 8; ++c)
    cc |= g.inside_or_outer(o[0] + s * (c & 1), o[1] + s * ((c >> 1) & 1), o[2] + s * ((c >> 2) & 1)) << c;
  return cc;
}
/// The crossings of a line (sorted by t) with lo < t <= hi.
inline std::span<const Crossing> crossings_between(std::span<const Crossing> all, double lo, double hi) {
  auto first = std::upper_bound(all.begin(), all.end(), lo, [](double x, const Crossing& c) { return x < c.t; });
  auto last = std::upper_bound(first, all.end(), hi, [](double x, const Crossing& c) { return x < c.t; });
  return {first, last};
}
/// The 3D point of a crossing at t on the (perturbed) line along `axis` through planes u, v.
inline Vec3 line_point(const Frame& f, int axis, std::uint32_t u, std::uint32_t v, double t) {
  Vec3 p;
  const int au = (axis + 1) % 3, av = (axis + 2) % 3;
  p[axis] = t;
  p[au] = f.plane(au, u) + f.perturbation();
  p[av] = f.plane(av, v) + f.perturbation();
  return p;
}
/// HermiteGrid::dc_cell_case's rule for any source with corner_case.
template <class Grid>
const McCase& dc_cell_case_of(const Grid& g, const std::array<std::uint32_t, 3>& o, int cc);
}  // namespace detail

class HermiteGrid {
 public:
  const Frame& frame() const { return frame_; }
  const SamplingStats& stats() const { return stats_; }

  /// Crossings of the line along `axis` through plane u of axis (axis+1)%3 and plane v
  /// of axis (axis+2)%3, sorted by t.
  std::span<const Crossing> line(int axis, std::uint32_t u, std::uint32_t v) const;
  /// Crossings on the grid edge from vertex (i,j,k) to its neighbour along `axis`.
  std::span<const Crossing> edge(int axis, std::uint32_t i, std::uint32_t j, std::uint32_t k) const;
  /// The 3D point of a crossing of the line (axis, u, v).
  Vec3 point(int axis, std::uint32_t u, std::uint32_t v, const Crossing& c) const;
  /// Adds the planes of every crossing on the 12 edges of cell (i,j,k) to `qef`, and
  /// their normals to `normal_sum`.
  void accumulate_cell(std::uint32_t i, std::uint32_t j, std::uint32_t k, Qef& qef, Vec3& normal_sum) const;
  /// The same for every grid edge in the closed box of vertices lo..hi (inclusive);
  /// indices beyond the grid are ignored.
  void accumulate_box(const std::array<std::uint32_t, 3>& lo, const std::array<std::uint32_t, 3>& hi, Qef& qef,
                      Vec3& normal_sum) const;
  /// The same for one cube edge (numbered as in detail::edge_corner) of the cell at o.
  void accumulate_cube_edge(const std::array<std::uint32_t, 3>& o, int edge, Qef& qef, Vec3& normal_sum) const {
    const int a = edge / 4;
    std::array<std::uint32_t, 3> p = o;
    p[(a + 1) % 3] += edge & 1;
    p[(a + 2) % 3] += (edge >> 1) & 1;
    std::array<std::uint32_t, 3> q = p;
    ++q[a];
    accumulate_box(p, q, qef, normal_sum);  // a box of zero width on two axes: the edge
  }
  /// A leaf's planes (the octree's vertices): every crossing in its closed box.
  void accumulate_leaf(const std::array<std::uint32_t, 3>& o, std::uint32_t s, Qef& qef, Vec3& normal_sum) const {
    accumulate_box(o, {o[0] + s, o[1] + s, o[2] + s}, qef, normal_sum);
  }
  /// Calls f(point, normal) for every crossing on a grid edge in the closed box lo..hi.
  template <class F>
  void for_each_crossing(const std::array<std::uint32_t, 3>& lo, const std::array<std::uint32_t, 3>& hi, F&& f) const;
  /// Inside/outside state of a grid vertex; vertices beyond the grid are outside.
  bool inside_or_outer(std::uint32_t i, std::uint32_t j, std::uint32_t k) const {
    return i < frame_.plane_count(0) && j < frame_.plane_count(1) && k < frame_.plane_count(2) && inside(i, j, k);
  }
  /// Corner signs of the cube with lowest vertex o and side s (in cells) as an MC case:
  /// bit c is set when corner c (x = bit 0, y = bit 1, z = bit 2) is inside.
  int corner_case(const std::array<std::uint32_t, 3>& o, std::uint32_t s = 1) const {
    return detail::corner_case_of(*this, o, s);
  }
  /// The Marching Cubes case of grid cell o as Dual Contouring uses it (a vertex per
  /// polygon): the standard table's, except on an ambiguous face through which the cells
  /// on both sides each pass one polygon twice. Their two vertices would share four quads
  /// there (a non-manifold edge), so that face joins its inside corners instead; the rule
  /// depends on the two cells alone, so both decide alike, and after joining each cell has
  /// a polygon per segment of the face.
  const detail::McCase& dc_cell_case(const std::array<std::uint32_t, 3>& o) const {
    return dc_cell_case(o, corner_case(o));
  }
  /// The same, given the cell's corner case.
  const detail::McCase& dc_cell_case(const std::array<std::uint32_t, 3>& o, int cc) const;
  /// Every grid edge that holds at least one crossing (inside_first is unused).
  std::vector<SignEdge> crossing_edges() const;
  /// Inside/outside state of a grid vertex.
  bool inside(std::uint32_t i, std::uint32_t j, std::uint32_t k) const;
  /// Do the crossings of line (axis, u, v) pair up? Vertices on an x-line that does not
  /// have their state from the y and z lines (a repair): less certain.
  bool line_consistent(int axis, std::uint32_t u, std::uint32_t v) const {
    return lines_[axis].consistent[line_id(axis, u, v)] != 0;
  }
  /// Every sign-changing grid edge, in a fixed order.
  std::vector<SignEdge> sign_edges() const;
  /// The grid cells around every edge that holds a crossing or changes sign, per slab k
  /// of cells (lowest vertex on z plane k; nz planes, the last slab beyond the grid): cell
  /// (i, j, k) as (j << 22 | i) << 1 | flag, sorted and unique, where the flag says the
  /// cell is around a sign change without a crossing. One pass over the lines per slab,
  /// in parallel over slabs; the cells of a slab are marked in a bitmap per thread and read
  /// back in order, or sorted where a slab has more than `bitmap_limit` cells (the same
  /// result with less memory).
  std::vector<std::vector<std::uint64_t>> surface_cells(std::size_t bitmap_limit = std::size_t(1) << 26) const;
  std::size_t crossing_count() const;
  /// The input's winding number when the sampling built one (open input, or asked for):
  /// the rule the grid's signs follow, for point queries elsewhere (DMC); else null.
  const WindingNumber* winding() const { return winding_.get(); }
  /// Whether any grid vertex is inside (an open sheet such as a plane bounds nothing).
  bool any_inside() const { return !runs_.empty(); }
  std::size_t memory_bytes() const;

 private:
  friend HermiteGrid sample_hermite(const Scene&, const Frame&, const SamplingOptions&);
  friend HermiteGrid hermite_from_crossings(const Frame&, std::array<std::vector<std::pair<std::uint64_t, Crossing>>, 3>);
  struct Lines {
    std::uint32_t nu = 0, nv = 0;
    std::vector<std::uint32_t> offset;  // nu * nv + 1
    UninitializedVector<Crossing> crossings;
    std::vector<std::uint8_t> consistent;  // per line
  };
  std::uint32_t line_id(int axis, std::uint32_t u, std::uint32_t v) const { return u + lines_[axis].nu * v; }
  bool line_state(int axis, std::uint32_t u, std::uint32_t v, double x) const;
  /// The sign field from the crossings; lines the method does not leave to their
  /// crossings ask `winding` (when given) or the y and z lines.
  void build_sign_field(const WindingNumber* winding = nullptr, SignMethod method = SignMethod::crossings,
                        const std::vector<Box>& holes = {});
  /// Adds a crossing to every sign-changing edge without one, where the winding number
  /// is 1/2 on it (bisection), with the normal against its gradient.
  void close_holes(const WindingNumber& winding);
  /// Offsets, consistency flags and counts of one axis from its crossings in line order.
  void finish_axis(int axis, const std::vector<std::uint32_t>& counts, UninitializedVector<Crossing>&& all);
  /// Inside runs of x-line (j, k); returns how its states were decided (0 crossings,
  /// 1 vote, 2 winding number).
  int runs_of_line(std::uint32_t j, std::uint32_t k, const WindingNumber* winding, SignMethod method,
                   std::span<const std::pair<std::uint32_t, std::uint32_t>> holes, std::vector<std::uint32_t>& out,
                   std::size_t& evaluations) const;

  Frame frame_;
  SamplingStats stats_;
  std::array<Lines, 3> lines_;
  // Sign field: for each x-line, sorted half-open runs [begin, end) of inside vertex indices.
  std::vector<std::uint32_t> run_offset_;
  std::vector<std::uint32_t> runs_;
  std::shared_ptr<const WindingNumber> winding_;
};

namespace detail {
/// Walks intervals sorted by their starts (lo(x)) and calls f(first, last) once per
/// stretch of their union: `first` the interval that starts it, `last` the one that ends
/// it (the greatest hi(x) of those joined, the earliest on a tie). The offset's lines and
/// the thickening's join their stretches so.
template <class It, class Lo, class Hi, class F>
void each_union(It begin, It end, Lo lo, Hi hi, F&& f) {
  for (It i = begin; i != end;) {
    It last = i, j = std::next(i);
    for (; j != end && lo(*j) <= hi(*last); ++j)
      if (hi(*j) > hi(*last)) last = j;
    f(*i, *last);
    i = j;
  }
}

/// Calls f(point, normal) for every crossing on the grid edges in the closed box lo..hi
/// (grid vertex indices) of a grid with lines (HermiteGrid, LazyHermite).
template <class G, class F>
void for_each_crossing_of(const G& grid, const std::array<std::uint32_t, 3>& lo, const std::array<std::uint32_t, 3>& hi,
                          F&& f) {
  const Frame& frame = grid.frame();
  const double d = frame.perturbation();
  for (int axis = 0; axis < 3; ++axis) {
    const int au = (axis + 1) % 3, av = (axis + 2) % 3;
    if (lo[axis] >= frame.cells(axis)) continue;
    // Edge (i, i+1) holds the crossings with x_i + d < t <= x_{i+1} + d.
    const double from = frame.plane(axis, lo[axis]) + d;
    const double to = frame.plane(axis, hi[axis] < frame.cells(axis) ? hi[axis] : frame.cells(axis)) + d;
    const std::uint32_t u_end = hi[au] < frame.plane_count(au) ? hi[au] : frame.plane_count(au) - 1;
    const std::uint32_t v_end = hi[av] < frame.plane_count(av) ? hi[av] : frame.plane_count(av) - 1;
    for (std::uint32_t v = lo[av]; v <= v_end; ++v)
      for (std::uint32_t u = lo[au]; u <= u_end; ++u) {
        const std::span<const Crossing> all = grid.line(axis, u, v);
        if (all.empty() || all.back().t <= from) continue;
        std::size_t a = 0, b = all.size();
        while (a < b) {  // first crossing with t > from
          const std::size_t m = (a + b) / 2;
          if (all[m].t > from) b = m; else a = m + 1;
        }
        for (std::size_t c = a; c < all.size() && all[c].t <= to; ++c)
          f(grid.point(axis, u, v, all[c]), Vec3(all[c].n[0], all[c].n[1], all[c].n[2]));
      }
  }
}
}  // namespace detail

template <class F>
void HermiteGrid::for_each_crossing(const std::array<std::uint32_t, 3>& lo, const std::array<std::uint32_t, 3>& hi,
                                    F&& f) const {
  detail::for_each_crossing_of(*this, lo, hi, std::forward<F>(f));
}

/// A piece of an input triangle inside a box: its centroid, unit normal and area.
struct SurfacePiece {
  Vec3 centroid;
  Vec3 normal;
  double area;
  std::uint32_t triangle;
};

/// Walls thinner than the octree can resolve, made thicker: the solid is joined with the
/// points within `distance` of some of the scene's triangles (their outer offset), so a
/// wall or plate thinner than the finest cell becomes a slab at least twice the distance
/// thick, which the grid's vertices see. LazyHermite samples that union when given one
/// (LazyHermite::thicken). Exact on a grid line as offset_hermite is (the distance to a
/// triangle is convex along a line); the lines are found from buckets of the triangles'
/// bounds across each axis. Safe to query from many threads.
class Thickening {
 public:
  /// `triangles`: indices into the scene's mesh; `distance` absolute, > 0.
  Thickening(const Scene& scene, std::vector<std::uint32_t> triangles, double distance);
  ~Thickening();
  Thickening(const Thickening&) = delete;
  Thickening& operator=(const Thickening&) = delete;
  double distance() const { return distance_; }
  const std::vector<std::uint32_t>& triangles() const { return triangles_; }
  /// What one made of these triangles (each once) will hold, before it is made.
  static double bytes(const Scene& scene, const std::vector<std::uint32_t>& triangles, double distance);
  std::size_t memory_bytes() const;
  /// The triangles' total area.
  double area() const;
  /// One stretch of a line within the distance: the line's coordinate s (local, along its
  /// axis) at each end and the unit normal there, away from the nearest triangle.
  struct Stretch {
    double s0, s1;
    Vec3 n0, n1;
  };
  /// The union of the stretches of the line through `from` (local coordinates; from[axis]
  /// is ignored) along `axis`, sorted and disjoint. Replaces `out`.
  void line_stretches(int axis, const Vec3& from, std::vector<Stretch>& out) const;
  /// Whether the box [lo, hi] (local) may come within the distance plus `margin` of a
  /// triangle (their bounds so grown meet it).
  bool near(const Vec3& lo, const Vec3& hi, double margin) const;
  /// The distance from p (local) to the nearest triangle when at most `most` (at most
  /// four times the distance: farther triangles may not be found), else +inf.
  double distance_to(const Vec3& p, double most) const;
  /// Whether one of its triangles comes within `most` of the triangle a, b, c (local),
  /// the two not crossing each other (exact: corners against triangles, edges against
  /// edges, for every triangle whose bounds come so near).
  bool within(const Vec3& a, const Vec3& b, const Vec3& c, double most) const;
  /// The nearest triangle's closest point to p (local), when within `most` (as above).
  bool closest(const Vec3& p, double most, Vec3& out) const;

 private:
  struct Impl;
  /// Whether f(i) holds for one of the triangles whose bounds grown by four times the
  /// distance meet the box [lo, hi] (local).
  template <class F>
  bool any_meeting(const Vec3& lo, const Vec3& hi, F&& f) const;
  std::vector<std::uint32_t> triangles_;
  double distance_;
  std::unique_ptr<Impl> impl_;
};

namespace detail {
struct RayCrossing;
}  // namespace detail

/// Hermite data cast where it is asked for, for an octree built top-down: a grid line
/// is cast (in full, as sample_hermite casts it, so every query of it agrees) the first
/// time a query needs it and kept; the inside/outside state of a grid vertex follows
/// from the crossings of its x-line before it (closed input), or, where that line does
/// not pair up, from the y and z lines through it. The same queries as HermiteGrid
/// where the octree and Dual Contouring ask them, plus the input's pieces in a node's box
/// (the exact planes a leaf's vertex fits). Safe to query from many threads; the answers
/// do not depend on their order, so results are the same for any thread count.
class LazyHermite {
 public:
  /// With `winding` (open input), a vertex on a line with crossings takes its state from
  /// the winding number (inside where it is at least 1/2; cached per vertex), as the
  /// bottom-up sampling does on open input, and a sign change that no input crossing
  /// explains gets a closure crossing where the winding number is 1/2 on the edge.
  LazyHermite(const Scene& scene, const Frame& frame, const SamplingOptions& options = {},
              std::shared_ptr<const WindingNumber> winding = nullptr);
  ~LazyHermite();
  LazyHermite(const LazyHermite&) = delete;
  LazyHermite& operator=(const LazyHermite&) = delete;

  const Frame& frame() const { return frame_; }
  const Scene& scene() const { return scene_; }
  /// Crossings of the line along `axis` through plane u of axis (axis+1)%3 and plane v of
  /// axis (axis+2)%3, sorted by t (cast on first use).
  std::span<const Crossing> line(int axis, std::uint32_t u, std::uint32_t v) const;
  bool line_consistent(int axis, std::uint32_t u, std::uint32_t v) const;
  /// Crossings on the segment of the line along `axis` from grid vertex p over s cells
  /// (x_p + d < t <= x_{p+s} + d, d the perturbation); empty beyond the grid.
  std::span<const Crossing> segment(int axis, const std::array<std::uint32_t, 3>& p, std::uint32_t s) const;
  std::span<const Crossing> edge(int axis, std::uint32_t i, std::uint32_t j, std::uint32_t k) const {
    return segment(axis, {i, j, k}, 1);
  }
  Vec3 point(int axis, std::uint32_t u, std::uint32_t v, const Crossing& c) const;
  bool inside(std::uint32_t i, std::uint32_t j, std::uint32_t k) const;
  bool inside_or_outer(std::uint32_t i, std::uint32_t j, std::uint32_t k) const {
    return i < frame_.plane_count(0) && j < frame_.plane_count(1) && k < frame_.plane_count(2) && inside(i, j, k);
  }
  /// Calls f(point, normal) for every crossing on the grid edges in the closed box lo..hi
  /// (casting the lines it needs), as HermiteGrid::for_each_crossing.
  template <class F>
  void for_each_crossing(const std::array<std::uint32_t, 3>& lo, const std::array<std::uint32_t, 3>& hi, F&& f) const {
    detail::for_each_crossing_of(*this, lo, hi, std::forward<F>(f));
  }
  int corner_case(const std::array<std::uint32_t, 3>& o, std::uint32_t s = 1) const {
    return detail::corner_case_of(*this, o, s);
  }
  /// As HermiteGrid::dc_cell_case: the case of grid cell o for Dual Contouring.
  const detail::McCase& dc_cell_case(const std::array<std::uint32_t, 3>& o, int cc) const {
    return detail::dc_cell_case_of(*this, o, cc);
  }
  /// The crossings of one cube edge of the grid cell at o.
  void accumulate_cube_edge(const std::array<std::uint32_t, 3>& o, int edge, Qef& qef, Vec3& normal_sum) const;
  /// A leaf's planes: every piece of the input in the node's box (origin o, s cells), each
  /// plane weighted by its piece's area; where no piece is found (a sign change the
  /// input does not reach), the crossings on the node's 12 edges.
  void accumulate_leaf(const std::array<std::uint32_t, 3>& o, std::uint32_t s, Qef& qef, Vec3& normal_sum) const;
  /// The same with the node's triangle list (meeting()) known.
  void accumulate_leaf(const std::array<std::uint32_t, 3>& o, std::uint32_t s, std::span<const std::uint32_t> triangles,
                       Qef& qef, Vec3& normal_sum) const;
  /// The pieces of input triangles in the node's box (perturbed as the grid vertices are),
  /// in triangle order; `scratch` is working memory.
  void pieces(const std::array<std::uint32_t, 3>& o, std::uint32_t s, std::vector<SurfacePiece>& out,
              std::vector<std::uint32_t>& scratch) const;
  /// The same from the node's triangle list (meeting(), or a parent's list split by
  /// child_masks()), stopping once `most` are found: no query of the BVH.
  void pieces(const std::array<std::uint32_t, 3>& o, std::uint32_t s, std::span<const std::uint32_t> triangles,
              std::vector<SurfacePiece>& out, std::size_t most = SIZE_MAX) const;
  /// Calls f(piece) for each piece of the listed triangles in the node's box, in list
  /// order, until it returns true: the pieces without storing them.
  template <class F>
  void each_piece(const std::array<std::uint32_t, 3>& o, std::uint32_t s, std::span<const std::uint32_t> triangles,
                  F&& f) const {
    const Box b = box(o, s);
    const Vec3 lo = b.lo - frame_.centre(), hi = b.hi - frame_.centre();
    SurfacePiece piece;
    for (const std::uint32_t t : triangles)
      if (piece_of(t, lo, hi, piece) && f(piece)) return;
  }
  /// The piece of triangle t in the box [lo, hi] (relative to the frame's centre); false
  /// where it has none of positive area.
  bool piece_of(std::uint32_t t, const Vec3& lo, const Vec3& hi, SurfacePiece& out) const;
  /// The input triangles whose bounds meet the node's box (closed), in increasing order:
  /// a superset of those with a piece in it.
  void meeting(const std::array<std::uint32_t, 3>& o, std::uint32_t s, std::vector<std::uint32_t>& out) const;
  /// For each triangle of the node's list (meeting()), the octants of the node whose boxes
  /// its bounds meet (bit c for the child at octant c, x = bit 0): the children's lists are
  /// exactly what meeting() gives for them, in the same order, without the BVH.
  void child_masks(const std::array<std::uint32_t, 3>& o, std::uint32_t s, std::span<const std::uint32_t> triangles,
                   std::uint8_t* masks) const;
  /// Adds the pieces' planes to a leaf's QEF, each weighted by its area relative to a face
  /// of `box` (so weights stay near 1 at every level), and their normals so weighted.
  static void add_pieces(const std::vector<SurfacePiece>& pieces, const Box& box, Qef& qef, Vec3& normal_sum);
  /// One piece so added.
  static void add_piece(const SurfacePiece& piece, const Box& box, Qef& qef, Vec3& normal_sum);
  /// Whether some input triangle meets the node's box (stops at the first piece).
  bool holds_input(const std::array<std::uint32_t, 3>& o, std::uint32_t s, std::vector<std::uint32_t>& scratch) const;
  /// The same from the node's triangle list.
  bool holds_input(const std::array<std::uint32_t, 3>& o, std::uint32_t s, std::span<const std::uint32_t> triangles) const;
  /// The node's box (perturbed), in absolute coordinates.
  Box box(const std::array<std::uint32_t, 3>& o, std::uint32_t s) const;

  /// The closure crossing of the edge from grid vertex p along `axis` over s cells (its
  /// ends differ in state, no input crossing on it): where the winding number is 1/2, the
  /// normal down its gradient. False without a winding number or where its ends agree.
  bool closure_crossing(int axis, const std::array<std::uint32_t, 3>& p, std::uint32_t s, Vec3& point,
                        Vec3& normal) const;
  const WindingNumber* winding() const { return winding_.get(); }
  /// Samples the solid joined with the thickening, less the carving, from now on
  /// (nullptr: neither): the lines cast so far are forgotten (and their counts). A
  /// carving holds the walls of gaps thinner than a cell (slots, cracks): the points
  /// within its distance of them are taken out of the solid, so the gap opens to about
  /// a cell.
  void thicken(std::shared_ptr<const Thickening> thickening, std::shared_ptr<const Thickening> carving = nullptr);
  const Thickening* thickening() const { return thickening_.get(); }
  const Thickening* carving() const { return carving_.get(); }
  /// Whether the node's box comes within the thickening's or the carving's distance of
  /// their triangles: there the surface is theirs where it differs from the input's, so
  /// the node's planes come from the crossings on its edges, not from the input's pieces.
  bool thickened(const std::array<std::uint32_t, 3>& o, std::uint32_t s) const;
  /// The same for the thickening alone, and for the carving alone.
  bool near_thickening(const std::array<std::uint32_t, 3>& o, std::uint32_t s) const { return near(thickening_.get(), o, s); }
  bool near_carving(const std::array<std::uint32_t, 3>& o, std::uint32_t s) const { return near(carving_.get(), o, s); }
  /// On the line along the grid axis nearest the triangle's normal through its centroid
  /// (cast as a grid line is), the lengths of the stretch inside the solid behind the
  /// triangle and of the stretch outside it before the triangle (where its normal
  /// points), each starting at the triangle; 0 where that side is not so, +inf where the
  /// stretch does not end, both 0 where the line's crossings' sum leaves 0 and 1 (the
  /// solid overlaps itself there). A thin part's walls have a short solid behind them, a
  /// thin gap's a short outside before them; a face inside the solid (where solids
  /// overlap) has neither.
  struct SideRuns {
    double solid_behind = 0, gap_before = 0;
  };
  SideRuns side_runs(std::uint32_t triangle) const;
  /// Whether some edge of the node changes state with no input crossing on it: the
  /// surface that closes a hole passes through the node (open input only).
  bool holds_closure(const std::array<std::uint32_t, 3>& o, std::uint32_t s) const;
  /// Whether a boundary edge of the input (an edge of one triangle: a hole's rim) meets
  /// the node's box; `pieces` are the node's (open input only: false without a winding
  /// number).
  bool holds_rim(const std::array<std::uint32_t, 3>& o, std::uint32_t s, const std::vector<SurfacePiece>& pieces) const;

  /// Lines cast, their hits and crossings (per axis), lines that do not pair up; vertices
  /// decided by the winding number.
  SamplingStats stats() const;
  std::size_t line_count() const;
  std::size_t memory_bytes() const;

 private:
  struct Line;
  const Line& get(int axis, std::uint32_t u, std::uint32_t v) const;
  bool line_state(const Line& line, double x) const;
  struct Impl;
  bool winding_inside(std::uint32_t i, std::uint32_t j, std::uint32_t k) const;
  /// The whole line along `axis` through `local` (local coordinates; local[axis] is
  /// ignored), from the first plane to the last, its hits merged: t from the first plane.
  void cast(int axis, Vec3 local, std::vector<detail::RayCrossing>& merged, std::size_t* raw_hits = nullptr,
            std::size_t* tangent = nullptr) const;
  bool near(const Thickening* t, const std::array<std::uint32_t, 3>& o, std::uint32_t s) const;
  /// The line's crossings joined with the thickening's stretches on it, less the
  /// carving's (`local`: the line's start, local coordinates).
  void join_thickening(int axis, const Vec3& local, std::vector<Crossing>& crossings) const;
  const Scene& scene_;
  Frame frame_;
  double merge_ = 0;
  std::shared_ptr<const WindingNumber> winding_;
  std::shared_ptr<const Thickening> thickening_, carving_;
  std::unique_ptr<Impl> impl_;
};

/// The number of crossings sampling will find, predicted before casting a ray: a line
/// along axis a meets a triangle once per 1/h^2 of its area projected along a, so the
/// sum over triangles of |area vector|_1 / h^2 (min spacing for mesh lines: an upper
/// bound there). Exact in expectation; within a few percent on real models.
double expected_crossings(const TriangleMesh& mesh, const Frame& frame);

/// Bytes of the per-line arrays sampling allocates whatever the surface (offsets and
/// flags of 3 (N+1)^2 lines, the sign field's run offsets).
std::size_t line_array_bytes(const Frame& frame);

struct OffsetStats {
  std::size_t intervals = 0;    ///< (triangle, grid line) pairs within the distance, computed
  std::size_t intervals_left_out = 0;  ///< pairs inside the union of the line's prisms, not computed
  std::size_t gaps_filled = 0;  ///< gaps on lines between two intervals, joined as enclosed
                                ///< (inward: the enclosed gaps, the inner offset's stretches)
};
/// Hermite data of the outer offset of the triangles: the points within `distance` of
/// any of them (absolute, > 0), whatever they are (sheets, soups, open or self-intersecting
/// parts, degenerate faces: a segment or a point has its own offset). Exact on every grid
/// line: the points of a line within the distance of one triangle form an interval (the
/// distance to a convex set is convex along the line), in closed form in double (the
/// triangle's prism, edge cylinders and corner balls); the line's crossings are the ends
/// of the union of its intervals,
/// each with the unit normal from its triangle's closest point, away from it. The frame
/// must hold the offset (its padding at least the distance). Parallel; the same for any
/// thread count. With `enclosed` (a point in absolute coordinates), a gap on a line between
/// two stretches within the distance whose middle it says is enclosed is filled: the
/// offset's cavities (the inside of a closed part farther than the distance from it) go.
/// With `inward` (and `enclosed`, which it needs), the inner offset instead: the points
/// that `enclosed` holds farther than the distance from every triangle, its crossings the
/// ends of the enclosed gaps, each normal towards its triangle's closest point.
HermiteGrid offset_hermite(const TriangleMesh& mesh, const Frame& frame, double distance, OffsetStats* stats = nullptr,
                           const std::function<bool(const Vec3&)>& enclosed = {}, bool inward = false);
/// The (triangle, grid line) pairs offset_hermite looks at (lines within the distance of
/// each triangle's bounds): an upper bound of its intervals, for the memory it will need.
double offset_line_pairs(const TriangleMesh& mesh, const Frame& frame, double distance);

/// Casts one multi-hit ray per grid line along x, y and z, merges coincident hits into
/// crossings and derives the inside/outside state of every grid vertex. Parallel over
/// lines with TBB; the result is identical for any number of threads.
HermiteGrid sample_hermite(const Scene& scene, const Frame& frame, const SamplingOptions& options = {});

/// Hermite data from crossings found elsewhere (a level set's zero crossings): per axis,
/// (line, crossing) pairs with line = u + plane_count((axis+1)%3) * v and the crossing's
/// t on the edge it belongs to (x_i + perturbation < t <= x_{i+1} + perturbation).
HermiteGrid hermite_from_crossings(const Frame& frame,
                                   std::array<std::vector<std::pair<std::uint64_t, Crossing>>, 3> crossings);

namespace detail {

/// Cube conventions: corner c has x = bit 0, y = bit 1, z = bit 2; edge e runs along
/// axis e / 4 from the corner whose other two coordinates are bit 0 and bit 1 of e % 4
/// (on axes (axis+1)%3 and (axis+2)%3).
int edge_corner(int edge, int end);

/// One hit of a ray with a triangle: t recomputed in double from the triangle's plane.
struct RayHit {
  double t;
  std::uint32_t prim;
  int entering;  ///< +1 when the ray enters the solid there (normal against the ray), -1 leaving
};
/// A surface crossing of a ray: coincident hits merged, with their summed sign and normal.
struct RayCrossing {
  double t;
  int sign;     ///< +1 entering the solid, -1 leaving
  Vec3 normal;  ///< unit outward normal
};
/// Turns the raw hits of the ray from + t * dir (local coordinates) into crossings, sorted
/// by t: t recomputed in double from each triangle's plane; hits within `merge` (in t)
/// are one event (rays through shared edges and vertices hit two or more triangles
/// there), and an event whose entering and leaving triangles cancel (the ray grazes a
/// ridge or passes between two touching solids) is no crossing; those are counted in
/// *tangent. `scratch` is working memory. Appends to `out`.
void merge_hits(const Scene& scene, const Vec3& from, const Vec3& dir, const std::vector<RawHit>& raw, double merge,
                std::vector<RayHit>& scratch, std::vector<RayCrossing>& out, std::size_t* tangent = nullptr);

/// Our Marching Cubes table, generated from the case's corner signs: polygons as lists
/// of cube edges, counter-clockwise seen from outside (normals point out of the solid).
/// An ambiguous face (inside corners on one diagonal) separates its inside corners, a
/// rule that depends on the face alone, so neighbouring cubes always agree. Used by MC,
/// by DC to give each surface component of a cell its own vertex, and by the octree's
/// single-sheet test.
struct McCase {
  std::vector<std::vector<std::uint8_t>> polygons;
  std::array<std::int8_t, 12> polygon_of_edge;  ///< the polygon through each cube edge, -1 without sign change
};
const std::array<McCase, 256>& mc_table();
/// The same table for any choice on the ambiguous faces: bit 2 * axis + side of
/// join_inside joins that face's inside corners instead of separating them (a rule that
/// depends on the face alone, so cubes sharing a face agree when they choose alike).
const McCase& mc_case(int signs, int join_inside);
/// The faces (bit 2 * axis + side) whose inside corners lie on one diagonal.
int ambiguous_faces(int signs);
/// Whether the standard table's case passes one polygon through both segments of the
/// ambiguous face f (bit index 2 * axis + side).
bool one_polygon_through_face(int signs, int face);

}  // namespace detail

/// The point of triangle (a, b, c) nearest to p.
Vec3 closest_point_on_triangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c);

namespace detail {
template <class Grid>
const McCase& dc_cell_case_of(const Grid& g, const std::array<std::uint32_t, 3>& o, int cc) {
  const int ambiguous = ambiguous_faces(cc);
  int join = 0;
  for (int f = 0; f < 6; ++f) {
    if (!((ambiguous >> f) & 1) || !one_polygon_through_face(cc, f)) continue;
    const int axis = f / 2, side = f % 2;
    if (side == 0 && o[axis] == 0) continue;  // nothing beyond the first plane (all outside)
    std::array<std::uint32_t, 3> n = o;
    n[axis] = side ? n[axis] + 1 : n[axis] - 1;
    if (one_polygon_through_face(g.corner_case(n), f ^ 1)) join |= 1 << f;
  }
  return join ? mc_case(cc, join) : mc_table()[cc];
}
}  // namespace detail

}  // namespace octomesh
