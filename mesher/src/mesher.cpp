#include "octomesh/mesher.h"

#include <sys/resource.h>
#include <tbb/task_arena.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <iterator>
#include <cmath>
#include <limits>
#include <memory>
#include <mutex>
#include <optional>
#include <type_traits>

#include "coverage.h"
#include "memory.h"
#include "octomesh/check.h"
#include "octomesh/io.h"
#include "octomesh/solid.h"

namespace octomesh {
namespace {

constexpr const char* no_solid =
    "the surface encloses no solid: no grid vertex has a winding number of 1/2 or more (an open sheet, such as a "
    "single plane, bounds nothing)";

/// The stages of one run: their times and memory for the stats, the caller's progress
/// hook (at most every 50 ms within a stage, always at its start and end) and its cancel
/// hook (polled at every report and tick). Ticks come from worker threads: one lock.
class Run {
 public:
  explicit Run(const RunHooks& hooks) : hooks_(hooks) {}

  /// Ends the current stage and starts the next.
  void stage(const char* name) {
    std::lock_guard lock(mutex_);
    end_stage();
    stage_ = name;
    done_ = reported_ = 0;
    total_ = 1;
    stage_start_ = last_report_ = Clock::now();
    if (hooks_.progress) hooks_.progress(stage_, 0, 1);
    poll();
  }
  /// Ends the last stage; the stats' "total".
  void finish() {
    std::lock_guard lock(mutex_);
    end_stage();
    times["total"] = seconds(start_, Clock::now());
  }
  /// A Tick for the current stage's loops.
  Tick tick() {
    return [this](std::size_t done, std::size_t total) {
      std::lock_guard lock(mutex_);
      const auto now = Clock::now();
      // Workers finish out of order: report the most done so far, never less.
      done_ = std::max(done_, std::min(done, total));
      total_ = total;
      if (hooks_.progress && done_ > reported_ && (done_ >= total || now - last_report_ > std::chrono::milliseconds(50))) {
        hooks_.progress(stage_, done_, total);
        reported_ = done_;
        last_report_ = now;
      }
      poll();
    };
  }
  Json times = Json::object(), memory = Json::object();

 private:
  using Clock = std::chrono::steady_clock;
  static double seconds(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double>(b - a).count(); }
  void end_stage() {
    if (stage_.empty()) return;
    times[stage_] = seconds(stage_start_, Clock::now());
    memory[stage_] = octomesh::peak_memory_mb();
    if (hooks_.progress && reported_ < total_) hooks_.progress(stage_, total_, total_);
    stage_.clear();
  }
  void poll() {
    if (hooks_.cancelled && hooks_.cancelled()) throw Error(ErrorKind::cancelled, "cancelled");
  }
  const RunHooks& hooks_;
  std::mutex mutex_;
  std::string stage_;
  std::size_t done_ = 0, reported_ = 0, total_ = 1;
  Clock::time_point start_ = Clock::now(), stage_start_, last_report_;
};

std::size_t memory_limit(const MeshOptions& o) {
  return o.memory_limit > 0 ? static_cast<std::size_t>(o.memory_limit)
                            : static_cast<std::size_t>(0.8 * static_cast<double>(detail::available_memory()));
}

/// Before sampling: the per-line arrays and, from the surface area, the crossings and
/// everything that grows with them (and the winding number's tree on open input).
void check_memory_before_sampling(std::size_t limit, const TriangleMesh& mesh, const Frame& frame,
                                  double per_crossing, bool open) {
  const double crossings = expected_crossings(mesh, frame);
  const double tree = open ? WindingNumber::bytes_per_triangle * static_cast<double>(mesh.triangle_count()) : 0;
  char what[160];
  std::snprintf(what, sizeof what, "%u x %u x %u cells, about %.3g crossings predicted from the surface area",
                frame.cells(0), frame.cells(1), frame.cells(2), crossings);
  detail::check_memory(limit, static_cast<double>(line_array_bytes(frame)) + crossings * per_crossing + tree, what);
}

/// Bytes per crossing of everything after sampling: the octree and mesh, the level set.
double bytes_after_sampling(const MeshOptions& o) {
  return (o.method == Method::dmc ? detail::dmc_bytes_per_crossing : detail::dc_bytes_per_crossing) +
         (o.level_set_band > 0 ? detail::level_set_bytes_per_crossing(o.level_set_band) : 0.0);
}

Json orientation_json(const OrientStats& o) {
  return {{"shells", o.shells},
          {"faces_flipped", o.faces_flipped},
          {"shells_without_orientation", o.shells_without_orientation},
          {"open_edges", o.open_edges},
          {"reversed", o.reversed}};
}

Json holes_json(const HoleStats& h) {
  return {{"loops", h.loops},
          {"filled", h.filled},
          {"filled_edges", h.filled_edges},
          {"added_triangles", h.added_triangles},
          {"filled_area", h.filled_area},
          {"slits", h.slits},
          {"unfilled_edges", h.unfilled_edges},
          {"area", h.area},
          {"sheets_left_out",
           {{"parts", h.sheet_parts}, {"triangles", h.sheet_triangles}, {"boundary_edges", h.sheet_edges},
            {"area", h.sheet_area}, {"area_fraction", h.area > 0 ? h.sheet_area / h.area : 0.0}}},
          {"unfilled",
           {{"tangled", h.tangled},
            {"too_long", h.too_long},
            {"no_patch", h.no_patch},
            {"crossing", h.crossing},
            {"blocked", h.blocked},
            {"sheets", h.sheets},
            {"odd_edges", h.odd_edges}}}};
}

Json signs_json(const SamplingStats& ss) {
  return {{"by_crossings", ss.vertices_by_crossings},
          {"by_vote", ss.vertices_by_vote},
          {"by_winding_number", ss.vertices_by_winding},
          {"winding_evaluations", ss.winding_evaluations},
          {"closure_crossings", ss.closure_crossings},
          {"closure_missed", ss.closure_missed}};
}

/// The stats' "sampling": rays, hits and crossings, lines that do not pair up.
Json sampling_json(const SamplingStats& ss, std::size_t bytes) {
  auto sum3 = [](const std::array<std::size_t, 3>& a) { return a[0] + a[1] + a[2]; };
  return {{"rays", sum3(ss.rays)},
          {"raw_hits", sum3(ss.raw_hits)},
          {"crossings", sum3(ss.crossings)},
          {"crossings_per_axis", ss.crossings},
          {"tangent_dropped", sum3(ss.tangent_dropped)},
          {"inconsistent_lines", sum3(ss.inconsistent_lines)},
          {"inconsistent_lines_per_axis", ss.inconsistent_lines},
          {"hermite_bytes", bytes}};
}

Json level_set_json(const LevelSet& ls, const LevelSetStats& s) {
  return {{"voxel_size", ls.voxel_size()},
          {"background", ls.background()},
          {"active_voxels", s.active_voxels},
          {"inside_voxels", s.inside_voxels},
          {"candidate_voxels", s.candidates},
          {"uncertain_sign_voxels", s.uncertain_sign},
          {"bytes", s.bytes}};
}

Json grid_json(const Frame& frame) {
  return {{"cells", {frame.cells(0), frame.cells(1), frame.cells(2)}},
          {"uniform", frame.is_uniform()},
          {"min_spacing", frame.min_spacing()},
          {"max_spacing", frame.max_spacing()}};
}

Vec3 bounds_centre(const TriangleMesh& m) {
  const Bounds b = bounds_of(m);
  return {0.5 * (b.lo[0] + b.hi[0]), 0.5 * (b.lo[1] + b.hi[1]), 0.5 * (b.lo[2] + b.hi[2])};
}

/// Components of a mesh, by shared vertices (triangles joined at a vertex are one).
std::size_t component_count(const TriangleMesh& m) {
  const std::vector<std::uint32_t> root = vertex_components(m);
  std::vector<std::uint8_t> used(root.size(), 0);
  for (std::uint32_t v : m.tri) used[root[v]] = 1;
  return static_cast<std::size_t>(std::count(used.begin(), used.end(), 1));
}

/// What detail::drop_fragments left out, lengths in cells of `h`.
Json fragments_json(const detail::Fragments& f, double h) {
  return {{"components", f.count}, {"triangles", f.triangles}, {"widest_cells", f.widest / h},
          {"farthest_cells", f.farthest / h}};
}

/// Vertices at the position of another vertex: where a mesh is 2-manifold by index but
/// not once its vertices are welded by position (as downstream tools weld them).
std::size_t coincident_vertices(const TriangleMesh& m) {
  std::vector<std::array<double, 3>> p(m.vertex_count());
  for (std::size_t v = 0; v < p.size(); ++v) p[v] = m.vertex(v);
  std::sort(p.begin(), p.end());
  std::size_t n = 0;
  for (std::size_t v = 1; v < p.size(); ++v) n += p[v] == p[v - 1];
  return n;
}

/// DC's refinement as the options ask, with the run's progress and the exact
/// self-intersection test (verify/) when intersections are to be fixed.
DcRefineOptions refine_options(const MeshOptions& o, Run& run) {
  DcRefineOptions refine = o.refine;
  refine.tick = run.tick();
  if (o.fix_intersections) refine.intersections = exact_repair_options().intersections;
  return refine;
}

/// Of the triangles where the fine budget stopped the build (Octree::unresolved_triangles),
/// each judged once: those that bound a thin part (the solid behind them ends within 4
/// cells `h`) and those that bound a thin gap (the outside before them ends so), each
/// sorted. A slot's wall is the second, not the first; a face inside the solid where
/// solids overlap, or one across which a sharp edge passes between a node's corners, is
/// neither; so is one that is both (a plate thinner than a cell between two slots as
/// thin: thickened, its slab would fill the gaps but for slivers the carving cuts,
/// themselves thinner than a cell; left alone, the gaps' carvings take it in).
struct ThinSides {
  std::vector<std::uint32_t> parts, gaps;
};
ThinSides thin_sides(const LazyHermite& grid, const std::vector<std::uint32_t>& triangles, double h) {
  std::vector<std::uint8_t> kind(triangles.size());  // 1 part, 2 gap
  tbb::parallel_for(std::size_t(0), triangles.size(), [&](std::size_t i) {
    const LazyHermite::SideRuns r = grid.side_runs(triangles[i]);
    const bool part = r.solid_behind > 0 && r.solid_behind <= 4 * h, gap = r.gap_before > 0 && r.gap_before <= 4 * h;
    kind[i] = part == gap ? 0 : part ? 1 : 2;
  });
  ThinSides out;
  for (std::size_t i = 0; i < triangles.size(); ++i)
    if (kind[i]) (kind[i] == 1 ? out.parts : out.gaps).push_back(triangles[i]);
  return out;
}

/// What DC's rounds left of its intersections, removed by local operations
/// (repair_surface) whose new triangles stay within `tol` of the surface contoured (the
/// input, or its offset at `offset`); the pairs left are then rs.intersecting_pairs.
/// Returns the repair's stats.
Json repair_left_pairs(TriangleMesh& out, const Scene& scene, double offset, double tol, DcRefineStats& rs,
                       std::array<const Thickening*, 2> thickenings = {}) {
  if (rs.intersecting_pairs == 0 && rs.nonmanifold_vertices == 0) return {{"pairs_after_rounds", 0}};
  RepairOptions ro = exact_repair_options();
  ro.near = [&scene, offset, tol, thickenings](const Vec3& q) {
    const double d = scene.distance_within(q - scene.centre(), offset + tol);
    if (d <= offset + tol && d >= offset - tol) return true;
    // A thickening's or a carving's surface, its distance from its triangles.
    for (const Thickening* t : thickenings) {
      if (!t) continue;
      const double dt = t->distance_to(q - scene.centre(), t->distance() + tol);
      if (dt <= t->distance() + tol && dt >= t->distance() - tol) return true;
    }
    return false;
  };
  RepairStats st;
  repair_surface(out, ro, &st);
  const Json j = {{"pairs_after_rounds", rs.intersecting_pairs}, {"collapses", st.collapses}, {"flips", st.flips},
                  {"moves", st.moves}, {"separated_vertices", st.separated}, {"bubbles", st.bubbles}};
  rs.intersecting_pairs = st.pairs;
  return j;
}

/// The stats' "output": what the contouring made.
/// The output's non-manifold vertices where DC's rounds already counted them: the rounds
/// check every round's mesh, the last one being the output, so where they ran and found it
/// a 2-manifold without intersecting pairs (nor did the local repair run after them) it
/// has none. Call before the repair.
std::optional<std::size_t> clean_after_rounds(const DcRefineOptions& refine, const DcRefineStats& rs) {
  const bool ran = refine.max_error > 0 || bool(refine.intersections);
  if (ran && rs.nonmanifold_vertices == 0 && rs.intersecting_pairs == 0) return 0;
  return std::nullopt;
}

Json output_json(const MeshOptions& o, bool adaptive, const TriangleMesh& out, const ContourStats& cs,
                 std::optional<std::size_t> nonmanifold = std::nullopt) {
  return {{"method", method_name(o.method)},
          {"adaptive", adaptive},
          {"vertices", out.vertex_count()},
          {"triangles", out.triangle_count()},
          {"sign_edges", cs.sign_edges},
          {"cells", cs.cells},
          {"cells_without_data", cs.cells_without_data},
          {"constrained_vertices", cs.constrained},
          {"coincident_vertices", coincident_vertices(out)},
          // Welded by position: where the output is not a closed 2-manifold.
          {"nonmanifold_vertices", nonmanifold ? *nonmanifold : nonmanifold_vertices(out).size()}};
}

/// The spacing of the target resolution, as Frame::uniform computes it.
double target_spacing(const Bounds& b, const MeshOptions& o) {
  if (o.frame.voxel_size > 0) return o.frame.voxel_size;
  const int resolution = o.max_depth > 0 ? (1 << o.max_depth) - 2 * o.frame.padding : o.frame.resolution;
  return b.longest_side() / resolution;
}

/// A copy of the input fit to mesh: indices and coordinates checked, degenerate and
/// duplicate triangles dropped, shells oriented.
struct Prepared {
  TriangleMesh mesh;  // the input, as the checks measure against it
  ReadStats cleaned;
  std::vector<std::uint32_t> kept;  // each triangle's index in the input as given
  OrientStats orientation;
  /// The input with its holes' patches appended (when any hole was filled) and without its
  /// parts that bound no solid (when any was found): what is sampled.
  std::optional<TriangleMesh> closed;
  HoleStats holes;
  /// With parts that bound no solid left out: the input without them (what the coverage
  /// check measures against; they are reported on their own), and each triangle of
  /// `closed` as its index in the input as given (patches: none).
  std::optional<TriangleMesh> without_sheets;
  std::vector<std::uint32_t> closed_kept;
  const TriangleMesh& solid() const { return closed ? *closed : mesh; }
  const TriangleMesh& covered() const { return without_sheets ? *without_sheets : mesh; }
  /// Each triangle of solid() as its index in the input as given; beyond the end: patches.
  const std::vector<std::uint32_t>& solid_kept() const { return without_sheets ? closed_kept : kept; }
  /// Boundary edges left open after the patches: the winding number decides the signs.
  bool open() const {
    return closed ? holes.unfilled_edges > holes.sheet_edges : orientation.open_edges > 0;
  }
};

/// A percentage for messages: "12%", "0.3%".
std::string percent(double fraction) {
  char buf[32];
  std::snprintf(buf, sizeof buf, fraction >= 0.1 ? "%.0f%%" : "%.1f%%", 100 * fraction);
  return buf;
}

/// Indices within the vertices, coordinates finite and not huge; else Error(invalid_input).
void check_arrays(const TriangleMesh& input) {
  if (input.tri.size() % 3 != 0 || input.xyz.size() % 3 != 0)
    throw Error(ErrorKind::invalid_input, "the mesh's arrays do not hold whole triangles and vertices");
  const std::size_t nv = input.vertex_count();
  for (std::size_t i = 0; i < input.tri.size(); ++i)
    if (input.tri[i] >= nv)
      throw Error(ErrorKind::invalid_input, "triangle " + std::to_string(i / 3) + " uses vertex " +
                                                std::to_string(input.tri[i]) + " of " + std::to_string(nv));
  for (std::size_t i = 0; i < input.xyz.size(); ++i)
    if (!std::isfinite(input.xyz[i]) || std::abs(input.xyz[i]) > ReadOptions{}.max_abs_coordinate)
      throw Error(ErrorKind::invalid_input, "vertex " + std::to_string(i / 3) + " has a non-finite or huge coordinate");
}

/// `input` by value: a caller that gives its mesh up (mesh(TriangleMesh&&)) saves a copy.
Prepared prepare(TriangleMesh input, const MeshOptions& o) {
  check_arrays(input);
  Prepared p;
  const std::size_t read = input.triangle_count();
  p.mesh = std::move(input);
  p.cleaned.triangles_read = read;
  // Vertices at one position are one vertex (OFF, OBJ and PLY exports often repeat them per
  // face or per patch: CGAL's boeing is 122 open shells so, and one closed solid welded).
  p.cleaned.vertices_welded = weld_positions(p.mesh);
  detail::clean_triangles(p.mesh, p.cleaned, &p.kept);
  if (p.mesh.tri.empty())
    throw Error(ErrorKind::invalid_input, read == 0 ? std::string("the mesh holds no triangles")
                                                    : "no valid triangle: all " + std::to_string(read) +
                                                          " triangles are degenerate or duplicates");
  // Each shell consistent with most of its faces, and the whole facing outward.
  p.orientation = orient_shells(p.mesh);
  if (p.orientation.open_edges > 0 && o.fill_holes) {
    // Holes closed by patches of the input's own vertices, so the input is sampled as a
    // closed solid; what stays open is closed by the winding number. A part thinner than a
    // quarter cell on average once closed is a sheet, not a solid with holes.
    HoleOptions ho;
    ho.min_thickness = target_spacing(bounds_of(p.mesh), o) / 4;
    ho.intersections = exact_repair_options().intersections;
    TriangleMesh closed = p.mesh;
    std::vector<std::uint8_t> in_sheet;
    p.holes = fill_holes(closed, ho, &in_sheet);
    const HoleStats& h = p.holes;
    if (h.sheet_parts > 0) {
      // Open sheets: where most of the input is sheets, there is no solid to mesh; where
      // some is, the sheets are left out (the winding number would close them with
      // surface far from the input) and counted.
      if (h.sheet_area >= 0.5 * h.area)
        throw Error(ErrorKind::invalid_input,
                    "the surface encloses no solid: most of it is open sheets (" + std::to_string(h.sheet_parts) +
                        " part" + (h.sheet_parts == 1 ? "" : "s") + ", " + std::to_string(h.sheet_triangles) + " of " +
                        std::to_string(p.mesh.triangle_count()) + " triangles, " + percent(h.sheet_area / h.area) +
                        " of the area, " + std::to_string(h.sheet_edges) +
                        " boundary edges), whose boundary loops span at least half their area: neither patches nor "
                        "the winding number close them into a solid (--offset D meshes every point within D of them)");
      TriangleMesh kept_input, sampled;
      kept_input.xyz = p.mesh.xyz;
      sampled.xyz = closed.xyz;
      const std::size_t nt = p.mesh.triangle_count();
      for (std::size_t t = 0; t < closed.triangle_count(); ++t) {
        if (t < nt && in_sheet[t]) continue;
        sampled.tri.insert(sampled.tri.end(), closed.tri.begin() + 3 * t, closed.tri.begin() + 3 * t + 3);
        if (t < nt) {
          kept_input.tri.insert(kept_input.tri.end(), p.mesh.tri.begin() + 3 * t, p.mesh.tri.begin() + 3 * t + 3);
          p.closed_kept.push_back(p.kept[t]);
        }
      }
      closed = std::move(sampled);
      p.without_sheets = std::move(kept_input);
    }
    if (h.filled > 0 || h.slits > 0 || h.sheet_parts > 0) {
      orient_outward(closed);
      p.closed = std::move(closed);
    }
  }
  return p;
}

Frame make_frame(const TriangleMesh& mesh, const MeshOptions& o) {
  const Bounds bounds = bounds_of(mesh);
  if (o.mesh_lines[0].empty()) {
    FrameOptions fo = o.frame;
    // max_depth D: the grid of 2^D cells per axis, less the padding on both sides.
    if (o.max_depth > 0) fo.resolution = (1 << o.max_depth) - 2 * fo.padding, fo.voxel_size = 0;
    return Frame::uniform(bounds, fo);
  }
  try {
    return Frame::from_planes(o.mesh_lines, bounds);
  } catch (const GridError& e) {
    // The planes are data about the input's grid: invalid input, as a bad file is.
    throw Error(ErrorKind::invalid_input, e.what());
  }
}

/// DMC's options as the run asks for them: its progress, and the exact tests for the
/// repair when intersections are fixed (the rest of o.dmc.repair as asked).
DmcOptions dmc_options(const MeshOptions& o, Run& run) {
  DmcOptions dmc = o.dmc;
  dmc.tick = run.tick();
  if (o.fix_intersections) {
    const RepairOptions exact = exact_repair_options();
    dmc.repair.intersections = exact.intersections;
    dmc.repair.collinear = exact.collinear;
  }
  return dmc;
}

Json dmc_json(const DmcStats& ds, const DmcOptions& dmc) {
  return {{"dual_cells", ds.dual_cells},
          {"dual_vertices", ds.dual_vertices},
          {"on_surface", ds.on_surface},
          {"dual_edges", ds.dual_edges},
          {"snapped", ds.snapped},
          {"unresolved", ds.unresolved},
          {"degenerate_dropped", ds.degenerate_dropped},
          {"forced_diagonals", ds.forced_diagonals},
          {"collapsed_edges", ds.collapsed_edges},
          {"tiny_components", ds.tiny_components},
          {"split_vertices", ds.split_vertices},
          {"joined_vertices", ds.joined_vertices},
          {"join_skipped", ds.join_skipped},
          {"refinement_rounds", ds.refinement_rounds},
          {"conflicting_edges", ds.conflicting_edges},
          {"far_cells", ds.far_cells},
          {"uncovered_nodes", ds.uncovered_nodes},
          {"repair",
           {{"intersections_checked", bool(dmc.repair.intersections)},
            {"split_vertices", ds.repair.split_vertices},
            {"separated_vertices", ds.repair.separated},
            {"bubbles", ds.repair.bubbles},
            {"first_intersecting_pairs", ds.repair.first_pairs},
            {"first_degenerate", ds.repair.first_degenerate},
            {"intersecting_pairs", ds.repair.pairs},
            {"degenerate", ds.repair.degenerate},
            {"collapses", ds.repair.collapses},
            {"flips", ds.repair.flips},
            {"moves", ds.repair.moves},
            {"rounds", ds.repair.rounds}}}};
}

/// Octree, contouring and the stats of everything after sampling.
void contour(const HermiteGrid& grid, const Scene* scene, const MeshOptions& o, Run& run, MeshResult& result) {
  const Frame& frame = grid.frame();
  ContourStats cs;
  TriangleMesh out;
  Json octree_stats, dmc_stats;
  std::optional<std::size_t> nonmanifold;  // counted by DC's rounds, where they did
  std::optional<detail::Fragments> fragments;  // dropped by adaptive DC from a mesh
  if (o.method == Method::mc) {
    run.stage("contour");
    out = marching_cubes(grid, &cs);
  } else if (o.uniform && o.method == Method::dc) {
    run.stage("contour");
    ContourOptions copt;
    copt.qef = o.octree.qef;
    out = dual_contour(grid, copt, &cs);
  } else {
    run.stage("octree");
    OctreeOptions oo = o.octree;
    oo.tick = run.tick();
    if (o.uniform) oo.min_depth = octree_depth(frame);  // every leaf at the grid level
    DmcStats ds;
    const DmcOptions dmc = dmc_options(o, run);
    Octree tree = o.method == Method::dmc ? build_dmc_octree(grid, *scene, oo, dmc, &ds) : build_octree(grid, oo);
    octree_stats = {{"depth", tree.depth()},
                    {"nodes", tree.node_count()},
                    {"leaves_per_level", tree.leaves_per_level()},
                    {"bytes", tree.memory_bytes()},
                    {"angle", oo.angle},
                    {"error", oo.error},
                    {"min_depth", oo.min_depth}};
    run.stage("contour");
    if (o.method == Method::dmc) {
      out = dual_marching_cubes(tree, grid, *scene, dmc, &ds);
      dmc_stats = dmc_json(ds, dmc);
    } else {
      // A level set as input has no triangles to measure the error against.
      DcRefineStats rs;
      const DcRefineOptions refine = refine_options(o, run);
      out = scene ? refined_dual_contour(tree, grid, *scene, oo, refine, &cs, &rs) : dual_contour(tree, grid, &cs);
      if (scene) nonmanifold = clean_after_rounds(refine, rs);
      Json repaired;
      if (scene && refine.intersections)
        repaired = repair_left_pairs(out, *scene, refine.offset,
                                     (refine.max_error > 0 ? refine.max_error : 0.5) * frame.min_spacing(), rs);
      if (scene && refine.offset == 0 && !o.keep_fragments)
        fragments = detail::drop_fragments(out, frame.min_spacing(),
                                           (refine.max_error > 0 ? refine.max_error : 0.5) * frame.min_spacing());
      tree.release_decisions();
      octree_stats["leaves_per_level"] = tree.leaves_per_level();
      octree_stats["refinement"] = {{"max_error_cells", scene ? o.refine.max_error : 0.0},
                                    {"rounds", rs.rounds},
                                    {"split_leaves", rs.split_leaves},
                                    {"checked_triangles", rs.checked_triangles},
                                    {"far_triangles", rs.far_triangles},
                                    {"intersections_checked", scene && refine.intersections},
                                    {"intersecting_pairs", rs.intersecting_pairs},
                                    {"first_intersecting_pairs", rs.first_pairs},
                                    {"moved_vertices", rs.moved_vertices},
                                    {"repair", repaired}};
    }
  }
  const SamplingStats& ss = grid.stats();
  Json& stats = result.stats;
  stats["grid"] = grid_json(frame);
  stats["grid"]["cell"] = frame.min_spacing();
  stats["sampling"] = sampling_json(ss, grid.memory_bytes());
  stats["sampling"]["repaired_vertices"] = ss.repaired_vertices;
  stats["sampling"]["vertex_signs"] = signs_json(ss);
  if (!octree_stats.is_null()) stats["octree"] = octree_stats;
  stats["output"] = output_json(o, o.method != Method::mc && !o.uniform, out, cs, nonmanifold);
  if (fragments) stats["output"]["fragments_dropped"] = fragments_json(*fragments, frame.min_spacing());
  if (!dmc_stats.is_null()) stats["dmc"] = dmc_stats;
  result.mesh = std::move(out);
  result.cell = frame.min_spacing();
}

/// An exact surface asked with the index of a kept triangle, answered with its index in
/// the input as given.
class KeptIndex final : public ExactSurface {
 public:
  KeptIndex(const ExactSurface& s, const std::vector<std::uint32_t>& kept) : s_(s), kept_(kept) {}
  double distance(const std::array<double, 3>& p, std::size_t near) const override {
    return s_.distance(p, kept_.at(near));
  }
  std::vector<std::array<double, 3>> samples(double& spacing, std::size_t max_samples) const override {
    return s_.samples(spacing, max_samples);
  }
  std::vector<std::array<double, 3>> sharp_edge_samples(double spacing, double angle, std::size_t& edges) const override {
    return s_.sharp_edge_samples(spacing, angle, edges);
  }

 private:
  const ExactSurface& s_;
  const std::vector<std::uint32_t>& kept_;
};

/// Each output triangle's source: the triangle of what was sampled (the input, then the
/// patches that closed its holes) nearest to its centroid, the lowest index among equally
/// near ones (so the tags do not depend on the thread count), as its index in the input as
/// given (`kept`); a triangle nearest to a patch has no source.
void tag_sources(const TriangleMesh& sampled, const std::vector<std::uint32_t>& kept, Run& run, MeshResult& result) {
  run.stage("sources");
  const Vec3 centre = bounds_centre(sampled);
  const Scene scene(sampled, centre);
  const TriangleMesh& out = result.mesh;
  const std::size_t n = out.triangle_count();
  // Far enough to reach the input from any output point: every centroid gets a source.
  const double radius = 4 * (bounds_of(sampled).diagonal() + bounds_of(out).diagonal());
  result.source_triangle.assign(n, MeshResult::no_source);
  const Tick tick = run.tick();
  std::atomic<std::size_t> done{0};
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 4096), [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t t = r.begin(); t < r.end(); ++t) {
      Vec3 c = Vec3::Zero();
      for (int k = 0; k < 3; ++k) c += Vec3(out.xyz[3 * out.tri[3 * t + k]], out.xyz[3 * out.tri[3 * t + k] + 1],
                                            out.xyz[3 * out.tri[3 * t + k] + 2]);
      const std::uint32_t s = scene.nearest_index(c / 3 - centre, radius);
      if (s != Scene::none && s < kept.size()) result.source_triangle[t] = kept[s];
    }
    tick(done += r.size(), n);
  });
  std::size_t untagged = 0;
  for (std::uint32_t s : result.source_triangle) untagged += s == MeshResult::no_source;
  result.stats["sources"] = {{"tagged", n - untagged}, {"untagged", untagged}};
}

/// The sources, the coverage and the check (with the input as reference where there is
/// one: `in` is null for a level set), then the times.
void finish(const Prepared* in, const MeshOptions& o, Run& run, MeshResult& result,
            const ExactSurface* exact = nullptr) {
  const TriangleMesh* reference = in ? &in->mesh : nullptr;
  if (in && o.sources) tag_sources(in->solid(), in->solid_kept(), run, result);
  if (reference && o.lost_distance > 0) {
    // Parts that bound no solid were left out and are reported as such: the coverage
    // measures against the rest.
    const TriangleMesh& covered = in->covered();
    // Samples two cells apart (every input vertex among them), so a lost part two cells
    // long in some direction, or with a vertex of the input, is seen. Their number grows
    // with the input's area over the cell squared, the output's with its features: past
    // max(2^20, 16 per output triangle) samples the spacing grows to keep that count, so
    // the check follows the output (every input vertex is still a sample, so a small part
    // is seen at any spacing; a hole in the middle of a large triangle only if it is a
    // spacing wide). The spacing is in the stats.
    run.stage("coverage");
    const double h = result.cell;
    const double area = detail::surface_area(covered);
    const double budget = std::max(double(1 << 20), 16.0 * static_cast<double>(result.mesh.triangle_count()));
    const double spacing = std::max(2 * h, std::sqrt(area / budget));
    const detail::Coverage c = detail::input_coverage(covered, result.mesh, bounds_centre(covered),
                                                      o.lost_distance * h, spacing, run.tick());
    Json places = Json::array();
    for (std::size_t i = 0; i < c.places.size() && i < 10; ++i) {
      const detail::LostPlace& p = c.places[i];
      places.push_back({{"farthest", {p.farthest[0], p.farthest[1], p.farthest[2]}},
                        {"distance_cells", p.distance / h},
                        {"at_least", p.distance >= c.cap},
                        {"samples", p.points},
                        {"min", {p.box.lo[0], p.box.lo[1], p.box.lo[2]}},
                        {"max", {p.box.hi[0], p.box.hi[1], p.box.hi[2]}}});
    }
    result.stats["coverage"] = {{"lost_distance_cells", o.lost_distance},
                                {"spacing_cells", spacing / h},
                                {"samples", c.points},
                                {"lost_samples", c.lost_points},
                                {"lost_places", c.places.size()},
                                {"max_distance_cells", c.places.empty() ? 0.0 : c.places.front().distance / h},
                                {"places", places},
                                // More pieces out than in: a part thinner than the finest
                                // cell came apart (its corners saw it only here and there).
                                {"input_components", component_count(covered)},
                                {"output_components", component_count(result.mesh)}};
  }
  if (o.check) {
    run.stage("check");
    CheckSettings cs;
    cs.cell = result.cell;
    // The exact surface knows the input's triangles as given; the reference is the input
    // less its degenerate triangles.
    std::optional<KeptIndex> by_kept;
    if (exact && in) cs.exact = &by_kept.emplace(*exact, in->kept);
    result.stats["check"] = check_report(result.mesh, reference, cs);
  }
  run.finish();
  result.stats["seconds"] = run.times;
  result.stats["peak_memory_mb"] = octomesh::peak_memory_mb();
  result.stats["peak_memory_mb_after"] = run.memory;
  result.stats["threads"] = o.threads;
}

/// Runs f in an arena of the options' thread count: the run's loops (ours, Embree's and
/// CGAL's TBB work) use at most that many threads, whatever other runs in the process use.
template <class F>
void in_arena(int threads, F&& f) {
  tbb::task_arena arena(threads > 0 ? threads : tbb::task_arena::automatic);
  arena.execute(f);
}

void check_range(bool ok, const char* option, const std::string& expected, double value) {
  if (ok) return;
  char got[64];
  std::snprintf(got, sizeof got, "%g", value);
  throw Error(ErrorKind::invalid_options, std::string("option ") + option + " must be " + expected + " (got " + got + ")");
}

void check_number(double v, const char* option, double lo, double hi) {
  char expected[96];
  if (hi >= 1e300)
    std::snprintf(expected, sizeof expected, "a finite number >= %g", lo);
  else
    std::snprintf(expected, sizeof expected, "a number from %g to %g", lo, hi);
  check_range(std::isfinite(v) && v >= lo && v <= hi, option, expected, v);
}

/// The input prepared, its frame, scene and Hermite data: the stages mesh() and
/// level_set() share. Memory is checked before casting a ray (with `bytes_after` per
/// crossing for what follows the sampling).
struct SampledInput {
  std::unique_ptr<Prepared> in;  // on the heap: the scene refers to its mesh
  Frame frame;
  std::unique_ptr<Scene> scene;
  std::optional<HermiteGrid> grid;
};

SampledInput sample_input(std::unique_ptr<Prepared> in, const MeshOptions& o, Run& run, double bytes_after) {
  SampledInput s;
  s.in = std::move(in);
  s.frame = make_frame(s.in->solid(), o);
  run.stage("bvh");
  s.scene = std::make_unique<Scene>(s.in->solid(), s.frame.centre());
  check_memory_before_sampling(memory_limit(o), s.in->solid(), s.frame, detail::sampling_bytes_per_crossing + bytes_after,
                               s.in->open() || o.sampling.sign == SignMethod::winding);
  run.stage("sample");
  SamplingOptions so = o.sampling;
  so.tick = run.tick();
  s.grid.emplace(sample_hermite(*s.scene, s.frame, so));
  if (!s.grid->any_inside()) throw Error(ErrorKind::invalid_input, no_solid);
  return s;
}

/// Why a run builds its octree bottom-up (from the uniform grid of lines), or null when it
/// builds it top-down.
const char* bottom_up_reason(const MeshOptions& o, const Prepared& in) {
  if (o.build == MeshOptions::Build::bottom_up) return "asked for (--build bottom-up)";
  if (o.method == Method::mc) return "the method is mc";
  if (o.method == Method::dmc && o.build != MeshOptions::Build::top_down)
    return "dmc (--build top-down builds its octree top-down, not yet the default)";
  if (o.uniform) return "a uniform run";
  if (!o.mesh_lines[0].empty()) return "mesh lines";
  if (o.level_set_band > 0) return "a level set is made on the grid";
  if (o.build == MeshOptions::Build::automatic && in.open())
    return "open input (--build top-down forces the top-down build, not yet reliable there)";
  return nullptr;
}

struct TopDownFrame {
  Frame frame;
  int fine = 0;  // levels below the target cell
  double h = 0;  // the target cell
};

/// The frame of a top-down run on input within `bounds`: DC's grid is 2^fine times finer
/// than the target cell (what is thinner than a cell refines below it); DMC's is the
/// target cell (its leaves keep thinner walls).
TopDownFrame top_down_frame(const Bounds& bounds, const MeshOptions& o) {
  const double h = target_spacing(bounds, o);
  const bool dmc = o.method == Method::dmc;
  int fine = 0;
  while (!dmc && fine < 10 && std::ldexp(1.0, -(fine + 1)) >= o.finest * (1 - 1e-9)) ++fine;
  // The octree's keys hold 19 levels (Octree::key): fewer fine levels where the grid would
  // outgrow 2^19 cells per axis, and a resolution beyond it is refused.
  auto fits = [&](int f) {
    for (int a = 0; a < 3; ++a)
      if ((bounds.hi[a] - bounds.lo[a]) / h * std::ldexp(1.0, f) + 2.0 * (o.frame.padding << f) + 1 > double(1 << 19))
        return false;
    return true;
  };
  while (fine > 0 && !fits(fine)) --fine;
  if (!fits(0))
    throw Error(ErrorKind::invalid_options,
                "the resolution needs more than 2^19 cells (the octree's depth of 19) along an axis; the most is " +
                    std::to_string((1 << 19) - 2 * o.frame.padding - 1));
  FrameOptions fo;
  fo.voxel_size = std::ldexp(h, -fine);
  fo.padding = o.frame.padding << fine;
  return {Frame::uniform(bounds, fo), fine, h};
}

template <class T>
void append_bytes(std::string& out, const T* data, std::size_t count) {
  static_assert(std::is_trivially_copyable_v<T>);
  if (count > 0) out.append(reinterpret_cast<const char*>(data), count * sizeof(T));
}

/// The counts of DcRefineStats a part carries, in their order there (rounds apart).
constexpr std::size_t DcRefineStats::*part_counts[] = {
    &DcRefineStats::split_leaves, &DcRefineStats::checked_triangles, &DcRefineStats::far_triangles,
    &DcRefineStats::intersecting_pairs, &DcRefineStats::first_pairs, &DcRefineStats::moved_vertices,
    &DcRefineStats::nonmanifold_vertices, &DcRefineStats::triangles, &DcRefineStats::fresh_triangles};
constexpr std::size_t part_stats = 1 + std::size(part_counts);

/// A brick's part: its octree's bytes (octree_brick_bytes), then what its regions' rounds
/// left (RoundsSeed), then that section's length.
std::string with_rounds(std::string part, const RoundsSeed& seed) {
  const std::size_t start = part.size();
  const std::uint64_t head[2] = {seed.near.size(), seed.pairs.size()};
  append_bytes(part, head, 2);
  append_bytes(part, seed.near.data(), seed.near.size());
  for (const auto& [a, b] : seed.pairs) {
    const std::uint64_t pair[2] = {a, b};
    append_bytes(part, pair, 2);
  }
  std::uint64_t stats[part_stats] = {static_cast<std::uint64_t>(seed.stats.rounds)};
  for (std::size_t i = 0; i < std::size(part_counts); ++i) stats[1 + i] = seed.stats.*part_counts[i];
  append_bytes(part, stats, part_stats);
  const std::uint64_t length = part.size() - start;
  append_bytes(part, &length, 1);
  return part;
}

/// The octree's bytes of a part (for join_octree_bricks), its rounds' seed into `seed`;
/// throws std::invalid_argument on a part that is not one.
std::string without_rounds(std::string part, RoundsSeed& seed) {
  const std::uint64_t code = octree_part_code(part);
  const std::string bad = "the part of brick " + std::to_string(code) + " ends early (truncated or not a part)";
  std::uint64_t length = 0;
  if (part.size() < sizeof length) throw std::invalid_argument(bad);
  std::memcpy(&length, part.data() + part.size() - sizeof length, sizeof length);
  if (length < 16 + 8 * part_stats || length > part.size() - sizeof length) throw std::invalid_argument(bad);
  std::size_t at = part.size() - sizeof length - length;
  auto take = [&](void* to, std::uint64_t n) {
    if (n > 0) std::memcpy(to, part.data() + at, n);  // an empty vector's data() may be null
    at += n;
  };
  std::uint64_t head[2];
  take(head, sizeof head);
  if (head[0] > length / 8 || head[1] > length / 16 || length != 16 + 8 * head[0] + 16 * head[1] + 8 * part_stats)
    throw std::invalid_argument(bad);
  seed.near.resize(head[0]);
  take(seed.near.data(), 8 * head[0]);
  seed.pairs.resize(head[1]);
  for (auto& [a, b] : seed.pairs) {
    take(&a, 8);
    take(&b, 8);
  }
  if (!std::is_sorted(seed.near.begin(), seed.near.end()))
    throw std::invalid_argument("the part of brick " + std::to_string(code) + " is malformed");
  std::uint64_t stats[part_stats];
  take(stats, sizeof stats);
  seed.stats.rounds = static_cast<int>(stats[0]);
  for (std::size_t i = 0; i < std::size(part_counts); ++i) seed.stats.*part_counts[i] = stats[1 + i];
  part.resize(part.size() - sizeof length - length);
  return part;
}

/// Adaptive DC or DMC with the octree built top-down: only the lines the nodes ask for
/// are cast. `solid` is what is sampled (a brick's share of it), `bounds` the whole's.
void mesh_top_down(const TriangleMesh& solid, const Bounds& bounds, bool open, const MeshOptions& o, Run& run,
                   MeshResult& result, detail::BrickStep* step = nullptr) {
  const bool dmc = o.method == Method::dmc;
  TopDownFrame tf = top_down_frame(bounds, o);
  Frame& frame = tf.frame;
  const int fine = tf.fine;
  const double h = tf.h;
  run.stage("bvh");
  const Scene scene(solid, frame.centre());
  // Open input (or asked for): signs from the winding number, as the bottom-up sampling.
  std::shared_ptr<const WindingNumber> winding;
  if (o.sampling.sign == SignMethod::winding || (o.sampling.sign == SignMethod::automatic && open)) {
    detail::check_memory(memory_limit(o), WindingNumber::bytes_per_triangle * static_cast<double>(solid.triangle_count()),
                         "the winding number's tree");
    winding = std::make_shared<WindingNumber>(solid, frame.centre());
  }
  run.stage("octree");
  LazyHermite grid(scene, frame, o.sampling, winding);
  OctreeOptions oo = o.octree;
  oo.fine_levels = fine;
  oo.tick = run.tick();
  const double tolerance = o.tolerance_absolute > 0 ? o.tolerance_absolute : o.tolerance * h;
  oo.tolerance = tolerance / 2;
  const std::size_t limit = memory_limit(o);
  oo.memory_check = [limit](double bytes) { detail::check_memory(limit, bytes, "the octree's next level and its lines"); };
  DmcStats ds;
  const DmcOptions dmc_opt = dmc_options(o, run);
  DcRefineOptions refine = refine_options(o, run);
  if (refine.max_error > 0) refine.max_error = tolerance / h;
  if (winding) refine.on_closure = [winding](const Vec3& local) { return std::abs((*winding)(local) - 0.5) < 0.25; };
  // With MeshOptions::Rounds::regions, the rounds in two passes (RoundsSeed): each
  // region's own, then the rest; a brick runs the first on its regions, the stitch the
  // second.
  const bool two_passes = o.rounds == MeshOptions::Rounds::regions && !dmc;
  const int regions = octree_brick_levels(frame, oo);
  RoundsSeed seed;
  Octree tree;
  if (step) {
    if (dmc) throw Error(ErrorKind::invalid_options, "runs in bricks mesh with dc (the default method), not dmc");
    try {
      switch (step->step) {
        case detail::BrickStep::Step::plan:
          step->bricks = octree_bricks(grid, oo, step->level);
          if (step->bricks.empty()) throw Error(ErrorKind::invalid_input, no_solid);
          return;
        case detail::BrickStep::Step::brick: {
          // The first build only: the triangles its fine budget left unresolved go with the
          // part, and the stitch, which holds the whole input, judges them and builds again
          // where walls or gaps are thinner than it can show (MeshOptions::thicken).
          tree = build_octree_brick_tree(grid, oo, step->level, step->code);
          const Octree::BuildStats built = tree.build_stats();
          run.stage("contour");
          if (two_passes) region_rounds(tree, grid, scene, oo, refine, regions, seed);
          step->part = with_rounds(octree_brick_bytes(tree, step->level, step->code, &built, step->share_triangles), seed);
          return;
        }
        case detail::BrickStep::Step::stitch: {
          std::vector<std::string> parts;
          for (std::string& part : step->parts) {
            RoundsSeed s;
            parts.push_back(without_rounds(std::move(part), s));
            seed.add(s);
          }
          std::vector<std::string>().swap(step->parts);
          tree = join_octree_bricks(grid, oo, step->level, std::move(parts));
          if (!tree.unresolved_triangles().empty() && tree.unresolved_triangles().back() >= solid.triangle_count())
            throw std::invalid_argument("a brick's part names a triangle beyond the input (malformed, or of another input)");
          break;
        }
      }
    } catch (const std::invalid_argument& e) {
      throw Error(step->step == detail::BrickStep::Step::stitch ? ErrorKind::invalid_input : ErrorKind::invalid_options,
                  e.what());
    }
  } else {
    tree = dmc ? build_dmc_octree(grid, scene, oo, dmc_opt, &ds) : grown_octree(grid, oo);
  }
  // What the tree cannot show (walls thinner than the finest cell or than the fine budget
  // lets it refine to): built again with those triangles' offset at half a cell joined to
  // the solid, so they come out as slabs about a cell thick; and gaps as thin (slots,
  // cracks) built again with the points within half a cell of their walls taken out of
  // the solid, so they come out about a cell wide (MeshOptions::thicken).
  Json thickening_stats;
  bool rebuilt = false;  // (in the stitch: the tree is no longer the bricks')
  if (!dmc && o.thicken && !winding && (!step || step->step == detail::BrickStep::Step::stitch)) {
    // Built again while the last build stopped at thin parts or gaps not yet thickened or
    // carved (a wall whose other triangles the budget reached only once the first were
    // thickened), at most max_builds times in all.
    constexpr int max_builds = 4;
    std::vector<std::uint32_t> walls, gaps, judged;  // sorted
    std::shared_ptr<const Thickening> th, carve;
    const Octree::BuildStats first = tree.build_stats();
    const std::size_t first_lines = grid.line_count();
    auto with = [](const std::vector<std::uint32_t>& had, const std::vector<std::uint32_t>& more) {
      std::vector<std::uint32_t> all;
      std::set_union(had.begin(), had.end(), more.begin(), more.end(), std::back_inserter(all));
      return all;
    };
    int builds = 1;
    for (; builds < max_builds; ++builds) {
      // The triangles not judged in an earlier build (a triangle's sides do not change).
      std::vector<std::uint32_t> fresh;
      std::set_difference(tree.unresolved_triangles().begin(), tree.unresolved_triangles().end(), judged.begin(),
                          judged.end(), std::back_inserter(fresh));
      const ThinSides thin = thin_sides(grid, fresh, h);
      judged = with(judged, fresh);
      std::vector<std::uint32_t> w = with(walls, thin.parts), g = with(gaps, thin.gaps);
      if (w.size() == walls.size() && g.size() == gaps.size()) break;
      std::shared_ptr<const Thickening> next_carve = carve;
      if (g.size() != gaps.size()) {
        detail::check_memory(memory_limit(o), Thickening::bytes(scene, g, 0.5 * h) + static_cast<double>(tree.memory_bytes()),
                             "the thickening's triangles and buckets");
        next_carve = std::make_shared<const Thickening>(scene, g, 0.5 * h);
      }
      // Where a thin part comes within twice the distance of a thin gap's wall (the top
      // and ends of such a plate), its slab would bridge the widened gap: the carving
      // wins there, and the part is left to it.
      if (next_carve && !w.empty()) {
        std::vector<std::uint8_t> keep(w.size());
        tbb::parallel_for(std::size_t(0), w.size(), [&](std::size_t i) {
          keep[i] = !next_carve->within(scene.local_vertex(w[i], 0), scene.local_vertex(w[i], 1),
                                        scene.local_vertex(w[i], 2), 2 * next_carve->distance());
        });
        std::size_t kept = 0;
        for (std::size_t i = 0; i < w.size(); ++i)
          if (keep[i]) w[kept++] = w[i];
        w.resize(kept);
        if (w.size() == walls.size() && g.size() == gaps.size()) break;
      }
      detail::check_memory(memory_limit(o),
                           Thickening::bytes(scene, w, 0.5 * h) + Thickening::bytes(scene, g, 0.5 * h) +
                               static_cast<double>(tree.memory_bytes()),
                           "the thickening's triangles and buckets");
      if (w != walls) th = w.empty() ? nullptr : std::make_shared<const Thickening>(scene, w, 0.5 * h);
      walls = std::move(w);
      gaps = std::move(g);
      carve = std::move(next_carve);
      grid.thicken(th, carve);
      // The QEF of tangent planes of a round part puts a vertex beyond it (tangent planes
      // meet outside a cylinder or a ball; a slab's corner √3 times the distance out),
      // for the thickening in the air, for the carving in the solid: a vertex farther
      // than the distance from either's triangles, the nearest input one of them, goes
      // onto its surface, where that stays in its leaf.
      oo.place = [th, carve, &scene](const Vec3& p, const Box& box) {
        const Vec3 local = p - scene.centre();
        const double most = 0.5 * (box.hi - box.lo).norm();
        for (const Thickening* t : {th.get(), carve.get()}) {
          if (!t) continue;
          Vec3 c;
          if (!t->closest(local, std::min(4 * t->distance(), t->distance() + 2 * most), c)) continue;
          const double d = (local - c).norm();
          if (!(d > t->distance()) || scene.distance_within(local, d) < d * (1 - 1e-9)) continue;
          const Vec3 on = c + (local - c) * (t->distance() / d) + scene.centre();
          return Vec3(on.cwiseMax(box.lo).cwiseMin(box.hi));
        }
        return p;
      };
      tree = Octree();  // (the last build's tree is not needed: freed before the next)
      tree = grown_octree(grid, oo);
      rebuilt = true;
    }
    if (th || carve) {
      auto part = [](const std::shared_ptr<const Thickening>& t) {
        return Json{{"triangles", t ? t->triangles().size() : 0}, {"area", t ? t->area() : 0.0}};
      };
      thickening_stats = part(th);
      thickening_stats["gaps"] = part(carve);
      thickening_stats["distance"] = 0.5 * h;
      thickening_stats["distance_cells"] = 0.5;
      thickening_stats["builds"] = builds;
      if (step) thickening_stats["builds_in_stitch"] = builds - 1;  // the bricks made the first
      thickening_stats["first_build"] = {{"fine_budget_stopped_regions", first.stopped_regions},
                                         {"fine_budget_stopped_nodes", first.stopped_nodes},
                                         {"blind_finest_cells", first.blind_cells},
                                         {"lines_cast", first_lines}};
      // The thickening's and the carving's surfaces lie their distance from the input:
      // the rounds measure them as the closure of open input is measured (not against
      // the tolerance).
      const double reach = 0.5 * h + tolerance;
      refine.on_closure = [th, carve, reach](const Vec3& local) {
        return (th && th->distance_to(local, reach) <= reach) || (carve && carve->distance_to(local, reach) <= reach);
      };
    }
  }
  if (!dmc && (!step || rebuilt)) finish_octree(tree, grid, oo);
  Json octree_stats = {{"depth", tree.depth()},
                       {"nodes", tree.node_count()},
                       {"leaves_per_level", tree.leaves_per_level()},
                       {"bytes", tree.memory_bytes()},
                       {"min_depth", oo.min_depth},
                       {"tolerance", tolerance},
                       {"tolerance_cells", tolerance / h},
                       {"build",
                        {{"method", "top-down"},
                         {"fine_levels", fine},
                         {"finest_cells", std::ldexp(1.0, -fine)},
                         {"fine_budget", oo.fine_budget},
                         {"target_nodes", tree.build_stats().target_nodes},
                         {"fine_nodes", tree.build_stats().fine_nodes},
                         {"fine_budget_stopped_level", tree.build_stats().stopped_level},
                         {"fine_budget_stopped_regions", tree.build_stats().stopped_regions},
                         {"fine_budget_stopped_nodes", tree.build_stats().stopped_nodes}}}};
  {
    std::size_t thickenings = 0;
    for (const Thickening* t : {grid.thickening(), grid.carving()}) thickenings += t ? t->memory_bytes() : 0;
    detail::check_memory(memory_limit(o), static_cast<double>(tree.memory_bytes() + grid.memory_bytes() + thickenings),
                         "the octree and the lines it cast");
  }
  run.stage("contour");
  ContourStats cs;
  Json& stats = result.stats;
  auto grid_stats = [&] {  // after contouring, which casts lines too
    const SamplingStats ss = grid.stats();
    stats["grid"] = grid_json(frame);
    stats["grid"]["target_cells"] = {frame.cells(0) >> fine, frame.cells(1) >> fine, frame.cells(2) >> fine};
    stats["grid"]["cell"] = h;
    stats["sampling"] = sampling_json(ss, grid.memory_bytes());
    stats["sampling"]["lines_cast"] = grid.line_count();
    stats["sampling"]["vertex_signs"] = {{"by_winding_number", ss.vertices_by_winding}};
  };
  if (dmc) {
    TriangleMesh out = dual_marching_cubes(tree, grid, scene, dmc_opt, &ds);
    if (out.tri.empty()) throw Error(ErrorKind::invalid_input, no_solid);
    tree.release_decisions();
    octree_stats["leaves"] = tree.leaves().size();
    grid_stats();
    stats["octree"] = octree_stats;
    stats["output"] = output_json(o, true, out, cs);
    stats["dmc"] = dmc_json(ds, dmc_opt);
    result.mesh = std::move(out);
    result.cell = h;
    return;
  }
  DcRefineStats rs;
  if (two_passes && (!step || rebuilt)) {
    seed = RoundsSeed{};  // (the bricks' rounds were on their first build's tree)
    region_rounds(tree, grid, scene, oo, refine, regions, seed);
  }
  TriangleMesh out = two_passes ? refined_dual_contour(tree, grid, scene, oo, refine, &cs, &rs, seed, regions)
                                : refined_dual_contour(tree, grid, scene, oo, refine, &cs, &rs);
  if (out.tri.empty()) throw Error(ErrorKind::invalid_input, no_solid);
  const DcRefineStats rest = rs;
  {
    const DcRefineStats& first = seed.stats;
    rs.rounds += first.rounds;
    rs.split_leaves += first.split_leaves;
    rs.checked_triangles += first.checked_triangles;
    rs.first_pairs += first.first_pairs;
    rs.moved_vertices += first.moved_vertices;
  }
  const std::optional<std::size_t> nonmanifold = clean_after_rounds(refine, rs);
  const Json repaired =
      refine.intersections ? repair_left_pairs(out, scene, refine.offset, tolerance, rs, {grid.thickening(), grid.carving()}) : Json();
  const detail::Fragments fragments = o.keep_fragments ? detail::Fragments{} : detail::drop_fragments(out, h, tolerance);
  tree.release_decisions();
  octree_stats["leaves_per_level"] = tree.leaves_per_level();
  octree_stats["leaves"] = tree.leaves().size();
  octree_stats["build"]["blind_finest_cells"] = tree.build_stats().blind_cells;  // the rounds' decisions too
  octree_stats["refinement"] = {{"max_error_cells", refine.max_error},
                                {"rounds", rs.rounds},
                                {"split_leaves", rs.split_leaves},
                                {"checked_triangles", rs.checked_triangles},
                                {"far_triangles", rs.far_triangles},
                                {"intersections_checked", bool(refine.intersections)},
                                {"intersecting_pairs", rs.intersecting_pairs},
                                {"first_intersecting_pairs", rs.first_pairs},
                                {"moved_vertices", rs.moved_vertices},
                                {"nonmanifold_vertices", rs.nonmanifold_vertices},
                                {"repair", repaired}};
  // The two passes (RoundsSeed): the regions' own triangles (in the bricks, when run in
  // bricks), then the rest, where only what the first did not judge is tested afresh.
  auto pass = [](const DcRefineStats& p) {
    return Json{{"rounds", p.rounds},           {"triangles", p.triangles},
                {"fresh_triangles", p.fresh_triangles}, {"first_intersecting_pairs", p.first_pairs},
                {"split_leaves", p.split_leaves}, {"moved_vertices", p.moved_vertices},
                {"checked_triangles", p.checked_triangles}};
  };
  if (two_passes) {
    Json second = pass(rest);
    second["band_triangles"] = rest.band_triangles;
    second["band_rounds"] = rest.band_rounds;
    octree_stats["refinement"]["passes"] = {{"region_level", regions}, {"regions", pass(seed.stats)}, {"rest", second}};
  }
  grid_stats();
  stats["octree"] = octree_stats;
  if (!thickening_stats.is_null()) stats["thickening"] = thickening_stats;
  stats["output"] = output_json(o, true, out, cs, nonmanifold);
  stats["output"]["fragments_dropped"] = fragments_json(fragments, h);
  result.mesh = std::move(out);
  result.cell = h;
}

}  // namespace

const char* method_name(Method m) {
  switch (m) {
    case Method::dc: return "dc";
    case Method::dmc: return "dmc";
    case Method::mc: return "mc";
  }
  return "dc";
}

void validate(const MeshOptions& o) {
  check_number(o.frame.resolution, "--resolution", 1, 1 << 20);
  check_number(o.frame.voxel_size, "--voxel-size", 0, 1e300);
  check_number(o.frame.padding, "padding", 1, 1 << 10);
  check_range(o.max_depth == 0 || (o.max_depth >= 2 && o.max_depth <= 19), "--max-depth", "0 or from 2 to 19",
              o.max_depth);
  const bool lines = !o.mesh_lines[0].empty() || !o.mesh_lines[1].empty() || !o.mesh_lines[2].empty();
  if (lines && (o.mesh_lines[0].empty() || o.mesh_lines[1].empty() || o.mesh_lines[2].empty()))
    throw Error(ErrorKind::invalid_options, "option --mesh-lines needs planes along x, y and z");
  if (lines && (o.frame.voxel_size > 0 || o.max_depth > 0))
    throw Error(ErrorKind::invalid_options, "option --mesh-lines excludes --voxel-size and --max-depth");
  if (o.max_depth > 0 && o.frame.voxel_size > 0)
    throw Error(ErrorKind::invalid_options, "option --max-depth excludes --voxel-size");
  check_number(o.octree.min_depth, "--min-depth", 0, 19);
  check_number(o.octree.angle, "--angle", 0, 180);
  check_number(o.octree.error, "--error", 0, 1e300);
  check_number(o.octree.max_residual_cells, "max_residual_cells", 0, 1e300);
  check_number(o.octree.qef.eigen_threshold, "--eigen-threshold", 0, 1);
  check_number(o.refine.max_error, "--max-error", 0, 1e300);
  check_number(o.refine.max_rounds, "refine max_rounds", 0, 1000);
  check_number(o.dmc.near, "--near", 0, 1);
  check_number(o.dmc.snap, "--snap", 0, 0.5);
  check_number(o.dmc.max_rounds, "--dmc-rounds", 0, 64);
  check_number(o.dmc.max_error, "--dmc-max-error", 0, 1e6);
  const int leaf = o.dmc.max_leaf_cells;
  check_range(leaf >= 0 && leaf <= 1024 && (leaf & (leaf - 1)) == 0, "--max-leaf", "0 or a power of two up to 1024",
              leaf);
  check_number(o.memory_limit, "--memory-limit", 0, 1e300);
  check_number(o.threads, "--threads", 0, 1 << 16);
  check_range(o.level_set_band == 0 || (o.level_set_band >= 1 && o.level_set_band <= 64), "--band",
              "0 (no level set) or from 1 to 64", o.level_set_band);
  if (o.level_set_band > 0 && lines)
    throw Error(ErrorKind::invalid_options, "a level set needs a uniform grid, not --mesh-lines");
  check_number(o.sampling.merge_fraction, "merge_fraction", 0, 1);
  check_number(o.lost_distance, "--lost-distance", 0, 1e300);
  check_number(o.offset, "--offset", 0, 1 << 20);
  check_number(o.offset_absolute, "--offset", 0, 1e300);
  if (o.offset_inward && !(o.offset > 0 || o.offset_absolute > 0))
    throw Error(ErrorKind::invalid_options, "--inward needs --offset D (the distance inward)");
  check_number(o.finest, "--finest", 1e-3, 1);
  check_number(o.tolerance, "--tolerance", 1e-6, 1e6);
  check_number(o.tolerance_absolute, "--tolerance", 0, 1e300);
  check_number(o.cad.deflection, "--deflection", 1e-4, 10);
  check_number(o.cad.deflection_absolute, "--deflection", 0, 1e300);
  check_number(o.cad.angle, "--cad-angle", 0.5, 90);
}

namespace {

/// mesh() within its arena and run.
void mesh_soup(TriangleMesh input, const MeshOptions& options, Run& run, MeshResult& result,
               const ExactSurface* exact = nullptr, detail::BrickStep* step = nullptr) {
    run.stage("prepare");
    auto prepared = std::make_unique<Prepared>(prepare(std::move(input), options));
    result.stats["input"] = {{"triangles", prepared->mesh.triangle_count()},
                             {"vertices", prepared->mesh.vertex_count()},
                             {"degenerate_dropped", prepared->cleaned.degenerate_dropped},
                             {"caps_resolved", prepared->cleaned.caps_resolved},
                             {"duplicates_dropped", prepared->cleaned.duplicates_dropped},
                             {"vertices_welded", prepared->cleaned.vertices_welded},
                             {"orientation", orientation_json(prepared->orientation)}};
    if (prepared->orientation.open_edges > 0)
      result.stats["input"]["holes"] = options.fill_holes ? holes_json(prepared->holes) : Json{{"filled", 0}, {"fill_holes", false}};
    const char* bottom_up = bottom_up_reason(options, *prepared);
    if (step && bottom_up)
      throw Error(ErrorKind::invalid_options,
                  std::string("runs in bricks need the top-down octree build, and this run builds bottom-up: ") + bottom_up);
    if (!bottom_up) {
      if (step && step->prepared)
        *step->prepared = {prepared->solid(), bounds_of(prepared->solid()), prepared->open(),
                           !prepared->closed && !prepared->without_sheets, result.stats["input"], std::nullopt, {}};
      mesh_top_down(prepared->solid(), bounds_of(prepared->solid()), prepared->open(), options, run, result, step);
      if (step && step->step != detail::BrickStep::Step::stitch) return;
      finish(prepared.get(), options, run, result, exact);
      return;
    }
    const SampledInput s = sample_input(std::move(prepared), options, run, bytes_after_sampling(options));
    detail::check_memory(memory_limit(options), static_cast<double>(s.grid->crossing_count()) * bytes_after_sampling(options),
                         std::to_string(s.grid->crossing_count()) + " crossings to mesh");
    const Prepared& in = *s.in;
    if (options.level_set_band > 0) {
      run.stage("vdb");
      LevelSetOptions lo;
      lo.band = options.level_set_band;
      LevelSetStats ls;
      result.level_set = LevelSet::from_mesh(*s.scene, *s.grid, lo, &ls);
      result.stats["vdb"] = level_set_json(*result.level_set, ls);
    }
    contour(*s.grid, s.scene.get(), options, run, result);
    if (result.stats.contains("octree")) result.stats["octree"]["build"] = {{"method", "bottom-up"}, {"why", bottom_up}};
    finish(&in, options, run, result, exact);
}

}  // namespace

namespace {

/// Drops the components (by shared vertices) whose signed volume is negative, and the
/// vertices left unused; returns how many were dropped.
std::size_t drop_inward_components(TriangleMesh& m) {
  const std::size_t nv = m.vertex_count(), nt = m.triangle_count();
  const std::vector<std::uint32_t> root = vertex_components(m);
  std::vector<double> volume(nv, 0);
  for (std::size_t t = 0; t < nt; ++t) {
    const std::uint32_t r = root[m.tri[3 * t]];
    const Vec3 o(m.xyz[3 * r], m.xyz[3 * r + 1], m.xyz[3 * r + 2]);
    Vec3 p[3];
    for (int c = 0; c < 3; ++c) {
      const std::uint32_t v = m.tri[3 * t + c];
      p[c] = Vec3(m.xyz[3 * v], m.xyz[3 * v + 1], m.xyz[3 * v + 2]) - o;
    }
    volume[r] += p[0].dot(p[1].cross(p[2])) / 6;
  }
  std::size_t dropped = 0;
  for (std::size_t v = 0; v < nv; ++v) dropped += root[v] == v && volume[v] < 0;
  if (dropped == 0) return 0;
  detail::keep_triangles(m, [&](std::size_t t) { return volume[root[m.tri[3 * t]]] >= 0; });
  return dropped;
}

/// The input's outer offset (MeshOptions::offset): exact Hermite data of the points within
/// the distance of its triangles (offset_hermite), then adaptive DC with the repair rounds'
/// intersection removal (no error rounds: the input is not the surface meshed). With
/// MeshOptions::offset_inward, a closed solid's inner offset: its points farther than the
/// distance from its surface.
void mesh_offset(const TriangleMesh& input, const MeshOptions& options, Run& run, MeshResult& result) {
  if (options.method != Method::dc || options.uniform || !options.mesh_lines[0].empty() || options.level_set_band > 0 ||
      options.max_depth > 0)
    throw Error(ErrorKind::invalid_options,
                "--offset meshes with adaptive DC on a uniform frame: --method, --uniform, --mesh-lines, --max-depth and "
                "--vdb do not apply");
  run.stage("prepare");
  check_arrays(input);
  if (input.tri.empty()) throw Error(ErrorKind::invalid_input, "the mesh holds no triangles");
  const Bounds b = bounds_of(input);
  const double h = target_spacing(b, options);
  const double distance = options.offset_absolute > 0 ? options.offset_absolute : options.offset * h;
  const bool inward = options.offset_inward;
  MeshOptions o = options;
  // The frame holds the offset, and a cell beyond it (the inner offset lies inside the
  // input's).
  if (!inward) o.frame.padding += static_cast<int>(std::ceil(distance / h)) + 1;
  o.refine.max_error = 0;
  o.refine.offset = distance;
  // One accuracy knob, as for the input itself: the leaves follow the offset within the
  // tolerance (their tangent planes within half of it from their vertices).
  o.octree.tolerance = 0.5 * (options.tolerance_absolute > 0 ? options.tolerance_absolute : options.tolerance * h);
  const Frame frame = make_frame(input, o);
  // Before any of it: the intervals (two copies), the crossings of about twice the
  // input's area (the offset's two sides of a sheet) and what follows sampling.
  {
    const double pairs = offset_line_pairs(input, frame, distance);
    char what[160];
    std::snprintf(what, sizeof what, "the offset on %u x %u x %u cells, up to %.3g (triangle, line) pairs",
                  frame.cells(0), frame.cells(1), frame.cells(2), pairs);
    detail::check_memory(memory_limit(o),
                         static_cast<double>(line_array_bytes(frame)) + 64 * pairs +
                             2 * expected_crossings(input, frame) * (32 + bytes_after_sampling(o)),
                         what);
  }
  // The scene (for the vertices' placement and the rounds) and the input's shells (is
  // it closed?) at once: neither needs the other.
  std::unique_ptr<const Scene> scene_ptr;
  std::unique_ptr<WindingNumber> winding;
  std::size_t open_edges = 0;
  tbb::parallel_invoke([&] { scene_ptr = std::make_unique<const Scene>(input, frame.centre()); },
                       [&] {
                         // A closed input's shell has a cavity (the inside farther than the
                         // distance): where the input is closed, a gap on a line inside it
                         // (winding number 1/2 or more) is filled, so the cavity is never
                         // sampled nor contoured.
                         TriangleMesh oriented = input;
                         open_edges = orient_shells(oriented).open_edges;
                         if (open_edges > 0) return;
                         orient_outward(oriented);
                         // Its midpoints lie at least the distance from the surface, where the
                         // winding number of a closed part is near 0 or 1: a coarse expansion
                         // (1.2 radii) tells them apart.
                         winding = std::make_unique<WindingNumber>(oriented, frame.centre(), 1.2);
                       });
  const Scene& scene = *scene_ptr;
  if (inward && open_edges > 0)
    throw Error(ErrorKind::invalid_input, "--inward needs a closed solid: the input has " +
                                              std::to_string(open_edges) + " open edges (its outer offset has none)");
  // The QEF of an offset's tangent planes puts a vertex beyond its round parts (up to 0.4
  // cells where a sheet's edge is rounded at one cell): each leaf vertex goes onto the
  // offset (a crease's vertex is on it already), where that stays in its leaf.
  o.octree.place = [&scene, distance](const Vec3& p, const Box& box) {
    Vec3 on;
    if (!scene.onto_offset(p - scene.centre(), distance, distance + (box.hi - box.lo).norm(), on)) return p;
    return Vec3((on + scene.centre()).cwiseMax(box.lo).cwiseMin(box.hi));
  };
  run.stage("sample");
  OffsetStats os;
  std::function<bool(const Vec3&)> enclosed;
  if (winding) enclosed = [&](const Vec3& p) { return (*winding)(p - frame.centre()) >= 0.5; };
  const HermiteGrid grid = offset_hermite(input, frame, distance, &os, enclosed, inward);
  if (!grid.any_inside()) {
    if (!inward) throw Error(ErrorKind::invalid_input, no_solid);
    char what[200];
    std::snprintf(what, sizeof what,
                  "the inner offset is empty: no grid vertex of the solid lies farther than %.6g (%.3g cells) from "
                  "its surface",
                  distance, distance / frame.min_spacing());
    throw Error(ErrorKind::invalid_input, what);
  }
  result.stats["input"] = {{"triangles", input.triangle_count()}, {"vertices", input.vertex_count()}};
  result.stats["offset"] = {{"distance", distance}, {"distance_cells", distance / frame.min_spacing()},
                            {"intervals", os.intervals}, {"intervals_left_out", os.intervals_left_out}, {"input_closed", winding != nullptr},
                            {"inward", inward}, {"gaps_filled", os.gaps_filled}};
  contour(grid, &scene, o, run, result);
  // The envelope: components that face inward (negative volume: the inner side of a
  // closed part's shell, a cavity of the offset) are dropped, so the output encloses the
  // input and everything it encloses, as a wrap does.
  // The inner offset keeps them all: a hollow part's cavity has one too.
  TriangleMesh& out = result.mesh;
  const std::size_t cavities = inward ? 0 : drop_inward_components(out);
  result.stats["output"]["vertices"] = out.vertex_count();
  result.stats["output"]["triangles"] = out.triangle_count();
  result.stats["offset"]["cavities_filled"] = cavities;
  finish(nullptr, o, run, result);
}

}  // namespace

namespace {

/// mesh() for a mesh the caller keeps (const&) or gives up (&&: the soup path moves it in,
/// with no copy).
template <class Input>
MeshResult mesh_input(Input&& input, const MeshOptions& options, const RunHooks& hooks,
                      detail::BrickStep* step = nullptr) {
  validate(options);
  MeshResult result;
  Run run(hooks);
  in_arena(options.threads, [&] {
    if (options.offset > 0 || options.offset_absolute > 0) {
      if (step) throw Error(ErrorKind::invalid_options, "runs in bricks do not mesh offsets yet (--offset)");
      mesh_offset(input, options, run, result);
    } else {
      mesh_soup(std::forward<Input>(input), options, run, result, nullptr, step);
    }
  });
  return result;
}

/// What the stats say of a B-rep input, whatever is meshed of it.
Json cad_input_json(const CadModel& model) {
  return {{"format", model.format()},
          {"unit", model.unit()},
          {"coordinates_unit", model.coordinates_unit()},
          {"bodies", model.bodies().size()},
          {"faces", model.face_count()}};
}

}  // namespace

MeshResult mesh(const TriangleMesh& input, const MeshOptions& options, const RunHooks& hooks) {
  return mesh_input(input, options, hooks);
}

MeshResult mesh(TriangleMesh&& input, const MeshOptions& options, const RunHooks& hooks) {
  return mesh_input(std::move(input), options, hooks);
}

std::vector<std::uint64_t> plan_bricks(const TriangleMesh& input, const MeshOptions& options, int level,
                                       const RunHooks& hooks, BrickInput* prepared) {
  detail::BrickStep step;
  step.step = detail::BrickStep::Step::plan;
  step.level = level;
  step.prepared = prepared;
  mesh_input(input, options, hooks, &step);
  return step.bricks;
}

namespace {

constexpr char brick_input_magic[16] = "octomesh-input2";

}  // namespace

std::string brick_input_bytes(const BrickInput& input) {
  const std::string stats = input.input_stats.dump();
  std::string out;
  out.reserve(sizeof brick_input_magic + 9 * sizeof(std::uint64_t) + sizeof(double) * input.solid.xyz.size() +
              sizeof(std::uint32_t) * input.solid.tri.size() + stats.size() + sizeof(std::uint64_t));
  out.append(brick_input_magic, sizeof brick_input_magic);
  const std::uint64_t head[3] = {(input.open ? 1u : 0u) | (input.is_input ? 2u : 0u), input.solid.vertex_count(),
                                 input.solid.triangle_count()};
  append_bytes(out, head, 3);
  append_bytes(out, input.bounds.lo.data(), 3);
  append_bytes(out, input.bounds.hi.data(), 3);
  append_bytes(out, input.solid.xyz.data(), input.solid.xyz.size());
  append_bytes(out, input.solid.tri.data(), input.solid.tri.size());
  // Then the input's stats (JSON text) and their length.
  out += stats;
  const std::uint64_t length = stats.size();
  append_bytes(out, &length, 1);
  return out;
}

namespace {

/// The mesh of triangles `tri` (indices into the `nv` vertices at `xyz`) with only the
/// vertices they use, in the order of first use.
TriangleMesh with_used_vertices(const double* xyz, std::size_t nv, std::vector<std::uint32_t> tri) {
  TriangleMesh m;
  std::vector<std::uint32_t> index(nv, UINT32_MAX);
  std::uint32_t used = 0;
  for (std::uint32_t& v : tri) {
    if (index[v] == UINT32_MAX) index[v] = used++;
    v = index[v];
  }
  m.xyz.resize(3 * static_cast<std::size_t>(used));
  for (std::size_t v = 0; v < nv; ++v)
    if (index[v] != UINT32_MAX) std::copy_n(xyz + 3 * v, 3, m.xyz.data() + 3 * static_cast<std::size_t>(index[v]));
  m.tri = std::move(tri);
  return m;
}

/// The bounds of the triangle of vertices t[0], t[1], t[2] (indices into `xyz`).
Box triangle_bounds(const double* xyz, const std::uint32_t* t) {
  Box b;
  for (int a = 0; a < 3; ++a) {
    b.lo[a] = b.hi[a] = xyz[3 * static_cast<std::size_t>(t[0]) + a];
    for (int c = 1; c < 3; ++c) {
      const double x = xyz[3 * static_cast<std::size_t>(t[c]) + a];
      b.lo[a] = std::min(b.lo[a], x), b.hi[a] = std::max(b.hi[a], x);
    }
  }
  return b;
}

Error not_a_brick_input(const std::string& why) { return Error(ErrorKind::invalid_input, "not a brick input: " + why); }

/// Bytes read from the front, each read checked against what is left.
struct ByteCursor {
  const char* at;
  std::uint64_t left;
  /// The next n bytes, where they lie.
  const char* skip(std::uint64_t n) {
    if (n > left) throw not_a_brick_input("it ends early");
    const char* p = at;
    at += n, left -= n;
    return p;
  }
  void take(void* to, std::uint64_t n) {
    const char* p = skip(n);
    if (n > 0) std::memcpy(to, p, n);
  }
};

void check_indices(const std::uint32_t* tri, std::size_t count, std::uint64_t nv) {
  for (std::size_t i = 0; i < count; ++i)
    if (tri[i] >= nv) throw not_a_brick_input("a triangle names a vertex it does not have");
}


/// A brick's box, in coordinates, grown on every side by what its steps look at beyond
/// it: a cell of the grid (the lines on its faces, and the perturbation of every line off
/// its planes, stay well inside), and for its regions' repair rounds (RoundsSeed) the
/// input within the tolerance of its triangles (the error check) and within a leaf's
/// diagonal of a leaf of two cells (where a vertex moves to the input's closest point):
/// 4 cells and the tolerance (only with MeshOptions::Rounds::regions: otherwise bricks
/// run no rounds).
Box brick_box(const Frame& frame, const Bounds& bounds, const MeshOptions& o, int level, std::uint64_t code) {
  const int D = octree_depth(frame);
  if (level < 0 || level > std::min(D, 3) || code >> (3 * level) != 0)
    throw Error(ErrorKind::invalid_options, "brick " + std::to_string(code) + " is not a node of octree level " +
                                                 std::to_string(level));
  const double h = target_spacing(bounds, o);
  const double tolerance = o.tolerance_absolute > 0 ? o.tolerance_absolute : o.tolerance * h;
  const double s = std::ldexp(1.0, D - level), spacing = frame.min_spacing();
  const double grow = o.rounds == MeshOptions::Rounds::regions ? std::max(spacing, 4 * h + tolerance) : spacing;
  Box box;
  for (int a = 0; a < 3; ++a) {
    std::uint64_t p = 0;
    for (int b = 0; b < level; ++b) p |= ((code >> (3 * b + a)) & 1u) << b;
    box.lo[a] = frame.plane(a, 0) + static_cast<double>(p) * s * spacing - grow;
    box.hi[a] = frame.plane(a, 0) + static_cast<double>(p + 1) * s * spacing + grow;
  }
  return box;
}

Bounds as_bounds(const Box& b) { return {{b.lo[0], b.lo[1], b.lo[2]}, {b.hi[0], b.hi[1], b.hi[2]}}; }

/// Triangle t's bounds.
Box triangle_bounds(const TriangleMesh& m, std::size_t t) { return triangle_bounds(m.xyz.data(), m.tri.data() + 3 * t); }

/// Whether bounds `t` meet one of the three slabs through `box` (across axis a: the box's
/// extent on the other two axes, all of axis a).
bool in_slabs(const Box& t, const Box& box) {
  bool meets[3];
  for (int a = 0; a < 3; ++a) meets[a] = t.lo[a] <= box.hi[a] && t.hi[a] >= box.lo[a];
  return (meets[1] && meets[2]) || (meets[2] && meets[0]) || (meets[0] && meets[1]);
}

}  // namespace

TriangleMesh brick_share(const BrickInput& input, const MeshOptions& options, int level, std::uint64_t code,
                         std::vector<std::uint32_t>* triangles) {
  const TriangleMesh& m = input.solid;
  const Box box = brick_box(top_down_frame(input.bounds, options).frame, input.bounds, options, level, code);
  if (triangles) triangles->clear();
  if (input.open || level == 0) return m;
  const std::size_t nt = m.triangle_count();
  std::vector<std::uint8_t> keep(nt);
  tbb::parallel_for(std::size_t(0), nt, [&](std::size_t t) { keep[t] = in_slabs(triangle_bounds(m, t), box); });
  std::vector<std::uint32_t> tri;
  for (std::size_t t = 0; t < nt; ++t)
    if (keep[t]) {
      tri.insert(tri.end(), m.tri.begin() + 3 * t, m.tri.begin() + 3 * t + 3);
      if (triangles) triangles->push_back(static_cast<std::uint32_t>(t));
    }
  return with_used_vertices(m.xyz.data(), m.vertex_count(), std::move(tri));
}

namespace {
/// Bytes a brick holds per triangle of its share beyond the share's arrays (24 bytes):
/// Embree's BVH and the build's triangle lists (measured: 45 in all, arrays included, on
/// fandisk cut into 1.3M triangles at N = 1024; with a margin), and each triangle's index
/// in the prepared input (4).
constexpr double share_bytes_per_triangle = 44;

double frame_bytes(const Frame& frame) {
  return 8.0 * (frame.plane_count(0) + frame.plane_count(1) + frame.plane_count(2));
}
}  // namespace

Frame brick_frame(const BrickInput& input, const MeshOptions& options) {
  return top_down_frame(input.bounds, options).frame;
}

std::vector<BrickShare> brick_shares(const BrickInput& input, const MeshOptions& options, int level,
                                     const std::vector<std::uint64_t>& codes) {
  const Frame frame = brick_frame(input, options);
  std::vector<Box> boxes;
  for (const std::uint64_t c : codes) boxes.push_back(brick_box(frame, input.bounds, options, level, c));
  const std::size_t nt = input.solid.triangle_count();
  std::vector<std::size_t> count(codes.size(), nt);
  if (!input.open && level > 0)
    count = tbb::parallel_reduce(
        tbb::blocked_range<std::size_t>(0, nt), std::vector<std::size_t>(codes.size(), 0),
        [&](const tbb::blocked_range<std::size_t>& r, std::vector<std::size_t> c) {
          for (std::size_t t = r.begin(); t < r.end(); ++t) {
            const Box bounds = triangle_bounds(input.solid, t);
            for (std::size_t b = 0; b < boxes.size(); ++b) c[b] += in_slabs(bounds, boxes[b]);
          }
          return c;
        },
        [](std::vector<std::size_t> a, const std::vector<std::size_t>& b) {
          for (std::size_t i = 0; i < a.size(); ++i) a[i] += b[i];
          return a;
        });
  // The prepared input's vertices (read_brick_share takes the share from them where they
  // lie: a mapped file's pages are resident once read) and a block of its triangles (the
  // command line's brick lets each block's pages go once passed), then the share (its
  // triangles and about as many vertices), its BVH and lists, and the frame's planes.
  const double read = 24.0 * static_cast<double>(input.solid.vertex_count()) + 12.0 * (1 << 18);
  std::vector<BrickShare> shares;
  for (const std::size_t c : count)
    shares.push_back({c, read + (24 + share_bytes_per_triangle) * static_cast<double>(c) + frame_bytes(frame)});
  return shares;
}

namespace {

/// A brick input from bytes: all of it (without `options`), or the share of the brick at
/// `level` and `code` for those options, tagged with its box.
BrickInput from_bytes(std::string_view bytes, const MeshOptions* options, int level, std::uint64_t code,
                      const std::function<void(std::size_t, std::size_t)>& passed) {
  ByteCursor in{bytes.data(), bytes.size()};
  BrickInput b;
  // The head: magic, flags, counts, bounds.
  char magic[sizeof brick_input_magic];
  std::uint64_t head[3];
  if (in.left < sizeof magic + sizeof head + 6 * sizeof(double)) throw not_a_brick_input("it ends early");
  in.take(magic, sizeof magic);
  if (std::memcmp(magic, brick_input_magic, sizeof magic) != 0) throw not_a_brick_input("another kind of file");
  in.take(head, sizeof head);
  in.take(b.bounds.lo.data(), 3 * sizeof(double));
  in.take(b.bounds.hi.data(), 3 * sizeof(double));
  const std::uint64_t nv = head[1], nt = head[2];
  if (nv > in.left / (3 * sizeof(double)) || nt > in.left / (3 * sizeof(std::uint32_t)) ||
      in.left < 3 * sizeof(double) * nv + 3 * sizeof(std::uint32_t) * nt + sizeof(std::uint64_t))
    throw not_a_brick_input("it ends early");
  if (head[0] > 3) throw not_a_brick_input("unknown flags");
  b.open = (head[0] & 1) != 0;
  b.is_input = (head[0] & 2) != 0;
  const Box box = options ? brick_box(brick_frame(b, *options), b.bounds, *options, level, code) : Box{};
  // The vertices and triangles where they lie (a copy only where they are not aligned for
  // their type), and only the share's taken from them.
  const char* const xyz_at = in.skip(3 * sizeof(double) * nv);
  const char* const tri_at = in.skip(3 * sizeof(std::uint32_t) * nt);
  std::unique_ptr<double[]> xyz_copy;
  std::unique_ptr<std::uint32_t[]> tri_copy;
  const double* xyz = reinterpret_cast<const double*>(xyz_at);
  const std::uint32_t* tri = reinterpret_cast<const std::uint32_t*>(tri_at);
  if (reinterpret_cast<std::uintptr_t>(xyz_at) % alignof(double) != 0) {
    xyz_copy.reset(new double[3 * nv]);
    std::memcpy(xyz_copy.get(), xyz_at, 3 * sizeof(double) * nv);
    xyz = xyz_copy.get();
  }
  if (reinterpret_cast<std::uintptr_t>(tri_at) % alignof(std::uint32_t) != 0) {
    tri_copy.reset(new std::uint32_t[3 * nt]);
    std::memcpy(tri_copy.get(), tri_at, 3 * sizeof(std::uint32_t) * nt);
    tri = tri_copy.get();
  }
  if (!options || b.open || level == 0) {
    // All of it (also brick_share's rule for these).
    check_indices(tri, 3 * nt, nv);
    b.solid.xyz.assign(xyz, xyz + 3 * nv);
    b.solid.tri.assign(tri, tri + 3 * nt);
  } else {
    // A block of triangles at a time, each block's bytes passed once it is done with.
    constexpr std::uint64_t per_block = 1 << 18;
    std::vector<std::uint32_t> kept;
    for (std::uint64_t t0 = 0; t0 < nt; t0 += per_block) {
      const std::uint64_t t1 = std::min(nt, t0 + per_block);
      check_indices(tri + 3 * t0, 3 * (t1 - t0), nv);
      for (std::uint64_t t = t0; t < t1; ++t)
        if (in_slabs(triangle_bounds(xyz, tri + 3 * t), box)) {
          kept.insert(kept.end(), tri + 3 * t, tri + 3 * t + 3);
          b.share_triangles.push_back(static_cast<std::uint32_t>(t));
        }
      if (passed && !tri_copy)
        passed(static_cast<std::size_t>(tri_at - bytes.data()) + 3 * sizeof(std::uint32_t) * t0,
               3 * sizeof(std::uint32_t) * (t1 - t0));
    }
    b.solid = with_used_vertices(xyz, nv, std::move(kept));
  }
  // The input's stats (JSON text), then their length.
  std::string stats(in.left - sizeof(std::uint64_t), '\0');
  in.take(stats.data(), stats.size());
  std::uint64_t stated = 0;
  in.take(&stated, sizeof stated);
  if (stated != stats.size()) throw not_a_brick_input("its stats' length is not theirs");
  b.input_stats = Json::parse(stats, nullptr, false);
  if (b.input_stats.is_discarded() || !b.input_stats.is_object()) throw not_a_brick_input("its stats are not a JSON object");
  if (options) b.share_box = as_bounds(box);
  return b;
}

}  // namespace

BrickInput read_brick_input(std::string_view bytes) { return from_bytes(bytes, nullptr, 0, 0, nullptr); }

BrickInput read_brick_share(std::string_view bytes, const MeshOptions& options, int level, std::uint64_t code,
                            const std::function<void(std::size_t, std::size_t)>& passed) {
  return from_bytes(bytes, &options, level, code, passed);
}

std::string mesh_brick(BrickInput input, const MeshOptions& options, int level, std::uint64_t code,
                       const RunHooks& hooks) {
  validate(options);
  if (options.offset > 0 || options.offset_absolute > 0)
    throw Error(ErrorKind::invalid_options, "runs in bricks do not mesh offsets yet (--offset)");
  detail::BrickStep step;
  step.step = detail::BrickStep::Step::brick;
  step.level = level;
  step.code = code;
  MeshResult result;
  Run run(hooks);
  in_arena(options.threads, [&] {
    run.stage("prepare");
    // (A share read_brick_share kept for this brick's box is the brick's: its share is
    // itself.)
    const Bounds box = as_bounds(brick_box(top_down_frame(input.bounds, options).frame, input.bounds, options, level, code));
    std::vector<std::uint32_t> ids;  // the share's triangles' indices in the prepared input
    const bool kept = input.share_box && input.share_box->lo == box.lo && input.share_box->hi == box.hi;
    TriangleMesh share = kept ? std::move(input.solid) : brick_share(input, options, level, code, &ids);
    if (kept) ids = std::move(input.share_triangles);
    step.share_triangles = &ids;
    input.solid = TriangleMesh();  // freed before the BVH
    // What the plan predicted beyond the share's arrays (brick_shares), before any of it
    // is taken; the tree's levels are checked as they come.
    detail::check_memory(memory_limit(options),
                         share_bytes_per_triangle * static_cast<double>(share.triangle_count()) +
                             frame_bytes(top_down_frame(input.bounds, options).frame),
                         "brick " + std::to_string(code) + "'s share of the input (" +
                             std::to_string(share.triangle_count()) + " triangles) and its BVH");
    mesh_top_down(share, input.bounds, input.open, options, run, result, &step);
  });
  return std::move(step.part);
}

namespace {

/// The stitch's step: the parts of a plan's bricks at `level`.
detail::BrickStep stitch_step(int level, std::vector<std::string> parts) {
  detail::BrickStep step;
  step.step = detail::BrickStep::Step::stitch;
  step.level = level;
  step.parts = std::move(parts);
  return step;
}

}  // namespace

MeshResult stitch_bricks(BrickInput prepared, const MeshOptions& options, int level, std::vector<std::string> parts,
                         const RunHooks& hooks) {
  validate(options);
  if (!prepared.is_input)
    throw Error(ErrorKind::invalid_options,
                "the prepared input is not the input (patches closed its holes, or open sheets were left out): the "
                "stitch needs the input itself");
  if (options.sources)
    throw Error(ErrorKind::invalid_options, "the sources name the input's triangles as given: the stitch needs the input itself");
  const std::size_t count = parts.size();  // (the stitch frees the parts as it joins them)
  detail::BrickStep step = stitch_step(level, std::move(parts));
  MeshResult result;
  Run run(hooks);
  in_arena(options.threads, [&] {
    // What mesh_soup does after preparing: the input as prepared (no patch, no sheet left
    // out, so it is also the reference the checks measure against), its stats as the plan
    // found them.
    run.stage("prepare");
    auto in = std::make_unique<Prepared>();
    in->mesh = std::move(prepared.solid);
    result.stats["input"] = std::move(prepared.input_stats);
    mesh_top_down(in->mesh, prepared.bounds, prepared.open, options, run, result, &step);
    finish(in.get(), options, run, result);
  });
  result.stats["bricks"] = {{"level", level}, {"parts", count}};
  return result;
}

MeshResult stitch_bricks(const TriangleMesh& input, const MeshOptions& options, int level,
                         std::vector<std::string> parts, const RunHooks& hooks) {
  const std::size_t count = parts.size();  // (the stitch frees the parts as it joins them)
  detail::BrickStep step = stitch_step(level, std::move(parts));
  MeshResult r = mesh_input(input, options, hooks, &step);
  r.stats["bricks"] = {{"level", level}, {"parts", count}};
  return r;
}

MeshResult mesh_cad(const CadModel& model, const MeshOptions& options, const RunHooks& hooks) {
  validate(options);
  const bool offset = options.offset > 0 || options.offset_absolute > 0;
  MeshOptions o = options;
  o.sources = !offset;  // an offset's triangles lie on no face
  MeshResult result;
  Run run(hooks);
  in_arena(o.threads, [&] {
    run.stage("tessellate");
    const Bounds bounds = model.bounds();
    double h = target_spacing(bounds, o);
    if (!o.mesh_lines[0].empty()) {
      h = std::numeric_limits<double>::infinity();
      for (const auto& planes : o.mesh_lines)
        for (std::size_t i = 1; i < planes.size(); ++i) h = std::min(h, planes[i] - planes[i - 1]);
    }
    TessellationOptions to;
    to.deflection = o.cad.deflection_absolute > 0 ? o.cad.deflection_absolute : o.cad.deflection * h;
    to.angle = o.cad.angle * M_PI / 180;
    to.parallel = o.threads != 1;
    // Before BRepMesh runs: its triangles as predicted from the faces, each with its
    // vertex (about half a vertex per triangle), parameters and face tag, and twice that
    // for BRepMesh's own structures while it works.
    const std::size_t predicted = model.predict_triangles(to);
    constexpr double tessellation_bytes_per_triangle = 3 * sizeof(std::uint32_t)       // corners
                                                       + 0.5 * 3 * sizeof(double)      // half a vertex
                                                       + 6 * sizeof(double)            // parameters
                                                       + sizeof(std::uint32_t);        // face tag
    {
      char what[120];
      std::snprintf(what, sizeof what, "the tessellation (about %zu triangles, predicted from the faces)", predicted);
      detail::check_memory(memory_limit(o), 3 * tessellation_bytes_per_triangle * static_cast<double>(predicted), what);
    }
    Tessellation t = model.tessellate(to);
    if (t.mesh.tri.empty())
      throw InputError(model.path(), 0, "no face of the model could be tessellated (" + std::to_string(t.faces_without_triangles) + " faces)");
    // The tessellation stays for the whole run: what follows may use the rest of the limit.
    const double bytes = static_cast<double>(t.mesh.xyz.size() * sizeof(double) + t.mesh.tri.size() * sizeof(std::uint32_t) +
                                             t.face_of_triangle.size() * sizeof(std::uint32_t));
    const std::size_t limit = memory_limit(o);
    detail::check_memory(limit, bytes, "the tessellation");
    o.memory_limit = std::max(1.0, static_cast<double>(limit) - bytes);  // 0 would mean "the default"

    const Json tessellation = {{"deflection", to.deflection},
                                    {"deflection_cells", to.deflection / h},
                                    {"angle_degrees", o.cad.angle},
                                    {"triangles", t.mesh.triangle_count()},
                                    {"predicted_triangles", predicted},
                                    {"vertices", t.mesh.vertex_count()},
                                    {"faces_without_triangles", t.faces_without_triangles},
                                    {"bytes", bytes}};
    if (offset) {
      // The offset of the tessellation (its deflection well inside a cell): every point
      // within the distance of the part, whatever its faces bound.
      mesh_offset(t.mesh, o, run, result);
      result.stats["tessellation"] = tessellation;
      result.stats["input"]["cad"] = cad_input_json(model);
      result.tessellation = std::move(t.mesh);
      return;
    }
    const CadSurface exact(model, t);
    mesh_soup(t.mesh, o, run, result, &exact);
    result.stats["tessellation"] = tessellation;
    // Faces and bodies of the output triangles, and how much of the output each holds.
    const std::size_t nf = model.face_count(), nb = model.bodies().size();
    const TriangleMesh& out = result.mesh;
    result.source_face.assign(out.triangle_count(), MeshResult::no_source);
    result.source_body.assign(out.triangle_count(), MeshResult::no_source);
    std::vector<std::size_t> face_tris(nf, 0), body_tris(nb, 0);
    std::vector<double> face_area(nf, 0.0), body_area(nb, 0.0);
    std::size_t untagged = 0;
    for (std::size_t i = 0; i < out.triangle_count(); ++i) {
      const std::uint32_t s = result.source_triangle[i];
      if (s == MeshResult::no_source) {
        ++untagged;
        continue;
      }
      const std::uint32_t f = t.face_of_triangle[s];
      const std::uint32_t b = static_cast<std::uint32_t>(model.body_of_face(f));
      result.source_face[i] = f;
      result.source_body[i] = b;
      const Vec3 p0(out.xyz[3 * out.tri[3 * i]], out.xyz[3 * out.tri[3 * i] + 1], out.xyz[3 * out.tri[3 * i] + 2]);
      const Vec3 p1(out.xyz[3 * out.tri[3 * i + 1]], out.xyz[3 * out.tri[3 * i + 1] + 1], out.xyz[3 * out.tri[3 * i + 1] + 2]);
      const Vec3 p2(out.xyz[3 * out.tri[3 * i + 2]], out.xyz[3 * out.tri[3 * i + 2] + 1], out.xyz[3 * out.tri[3 * i + 2] + 2]);
      const double a = 0.5 * (p1 - p0).cross(p2 - p0).norm();
      ++face_tris[f], ++body_tris[b];
      face_area[f] += a, body_area[b] += a;
    }
    Json faces = Json::array(), bodies = Json::array();
    std::size_t faces_without_output = 0;
    for (std::size_t f = 0; f < nf; ++f) {
      faces_without_output += face_tris[f] == 0;
      faces.push_back({{"body", model.body_of_face(f)},
                       {"area", model.face_area(f)},
                       {"output_triangles", face_tris[f]},
                       {"output_area", face_area[f]}});
    }
    for (std::size_t b = 0; b < nb; ++b) {
      const CadBody& body = model.bodies()[b];
      bodies.push_back({{"name", body.name},
                        {"kind", kind_name(body.kind)},
                        {"faces", body.faces},
                        {"output_triangles", body_tris[b]},
                        {"output_area", body_area[b]}});
    }
    const CadSewing& sewing = model.sewing();
    Json& cad = result.stats["input"]["cad"];
    cad = cad_input_json(model);
    cad["sewing"] = {{"faces", sewing.faces}, {"bodies", sewing.bodies}, {"free_edges", sewing.free_edges},
                     {"tolerance", sewing.tolerance}};
    const CadFusion& fusion = model.fusion();
    cad["fusion"] = {{"solids", fusion.solids}, {"faces_before", fusion.faces_before},
                     {"faces_after", fusion.faces_after}, {"failed", fusion.failed}};
    if (fusion.failed) cad["fusion"]["message"] = fusion.message;
    result.stats["sources"]["untagged"] = untagged;
    result.stats["sources"]["faces_without_output"] = faces_without_output;
    result.stats["sources"]["bodies"] = bodies;
    result.stats["sources"]["faces"] = faces;
    result.tessellation = std::move(t.mesh);
  });
  return result;
}

MeshResult mesh_level_set(const LevelSet& level_set, const MeshOptions& options, const RunHooks& hooks) {
  validate(options);
  if (!options.mesh_lines[0].empty() || options.frame.voxel_size > 0 || options.max_depth > 0 ||
      options.level_set_band > 0)
    throw Error(ErrorKind::invalid_options,
                "a level-set input has its own voxels: --resolution, --voxel-size, --mesh-lines, --max-depth and "
                "--vdb do not apply");
  if (options.offset > 0 || options.offset_absolute > 0)
    throw Error(ErrorKind::invalid_options, "--offset is not available for level-set input");
  if (options.sampling.sign != SignMethod::automatic)
    throw Error(ErrorKind::invalid_options, "a level-set input has its signs in its values: --sign does not apply");
  MeshResult result;
  Run run(hooks);
  in_arena(options.threads, [&] {
    run.stage("sample");
    std::optional<HermiteGrid> grid(hermite_from_level_set(level_set));
    const Frame frame = grid->frame();
    // DMC casts segment rays and asks point queries, which need triangles: the level set's
    // zero surface at voxel resolution (uniform DC) stands in as the input mesh, sampled
    // again on the same voxels.
    TriangleMesh surface;
    std::unique_ptr<Scene> scene;
    if (options.method == Method::dmc) {
      surface = dual_contour(*grid);
      scene = std::make_unique<Scene>(surface, frame.centre());
      SamplingOptions so;
      so.sign = SignMethod::crossings;
      so.tick = run.tick();
      grid.emplace(sample_hermite(*scene, frame, so));
    }
    if (!grid->any_inside()) throw Error(ErrorKind::invalid_input, no_solid);
    result.stats["input"] = {{"triangles", surface.triangle_count()},
                             {"vertices", surface.vertex_count()},
                             {"level_set_voxels", level_set.active_voxels()},
                             {"triangles_are_the_zero_surface", options.method == Method::dmc}};
    contour(*grid, scene.get(), options, run, result);
    finish(nullptr, options, run, result);
  });
  return result;
}

LevelSetResult level_set(const TriangleMesh& input, const MeshOptions& options, const LevelSetOptions& band,
                         const RunHooks& hooks) {
  validate(options);
  check_number(band.band, "--band", 1, 64);
  if (!options.mesh_lines[0].empty())
    throw Error(ErrorKind::invalid_options, "a level set needs a uniform grid, not --mesh-lines");
  std::optional<LevelSetResult> result;
  Run run(hooks);
  in_arena(options.threads, [&] {
    // The same grid as mesh() (voxels beyond it are outside), so both agree.
    run.stage("prepare");
    const SampledInput s =
        sample_input(std::make_unique<Prepared>(prepare(input, options)), options, run, detail::level_set_bytes_per_crossing(band.band));
    const Prepared& in = *s.in;
    const Frame& frame = s.frame;
    const HermiteGrid& grid = *s.grid;
    const Scene& scene = *s.scene;
    run.stage("distances");
    LevelSetStats ls;
    result.emplace(LevelSetResult{LevelSet::from_mesh(scene, grid, band, &ls), Json::object()});
    run.finish();
    result->stats = {{"input",
                      {{"triangles", in.mesh.triangle_count()}, {"orientation", orientation_json(in.orientation)}}},
                     {"level_set", level_set_json(result->level_set, ls)},
                     {"vertex_signs", signs_json(grid.stats())},
                     {"grid", {{"cells", {frame.cells(0), frame.cells(1), frame.cells(2)}}}},
                     {"seconds", run.times},
                     {"peak_memory_mb", octomesh::peak_memory_mb()}};
  });
  return std::move(*result);
}

RepairOptions exact_repair_options() {
  RepairOptions ro;
  ro.intersections = [](const TriangleMesh& m, const std::vector<std::uint8_t>& only) {
    return self_intersecting_pairs(m, &only);
  };
  ro.collinear = [](const Vec3& a, const Vec3& b, const Vec3& c) {
    return collinear({a[0], a[1], a[2]}, {b[0], b[1], b[2]}, {c[0], c[1], c[2]});
  };
  return ro;
}

}  // namespace octomesh
