// octomesh: triangle-mesh CAD models to dual-contoured surface meshes.
//
// Exit codes: 0 ok, 1 usage, 2 unreadable or invalid input, 3 output not written,
// 4 a --require failed, 5 out of memory or internal error.
#include <malloc.h>
#include <sys/resource.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <map>
#include <optional>
#include <string>
#include <tbb/global_control.h>

#include "check.h"
#include "memory.h"
#include "report_page.h"
#include "octomesh/check.h"
#include "octomesh/contour.h"
#include "octomesh/io.h"
#include "octomesh/octree.h"
#include "octomesh/vdb.h"

namespace {

using octomesh::Frame;
using Json = nlohmann::ordered_json;

enum Exit { ok = 0, usage = 1, bad_input = 2, bad_output = 3, requirement_failed = 4, internal = 5 };

const std::map<std::string, octomesh::SignMethod> sign_methods = {{"auto", octomesh::SignMethod::automatic},
                                                                  {"crossings", octomesh::SignMethod::crossings},
                                                                  {"winding", octomesh::SignMethod::winding}};

constexpr const char* no_solid =
    "the surface encloses no solid: no grid vertex has a winding number of 1/2 or more (an open sheet, such as a "
    "single plane, bounds nothing)";

std::size_t memory_limit(double gb) {
  return gb > 0 ? static_cast<std::size_t>(gb * 1e9)
                : static_cast<std::size_t>(0.8 * static_cast<double>(octomesh::app::available_memory()));
}

/// Before sampling: the per-line arrays and, from the surface area, the crossings and
/// everything that grows with them.
void check_memory_before_sampling(std::size_t limit, const octomesh::TriangleMesh& mesh, const Frame& frame,
                                  double per_crossing, bool open) {
  const double crossings = octomesh::expected_crossings(mesh, frame);
  // Open input also builds the winding number's tree over the triangles.
  const double tree = open ? octomesh::WindingNumber::bytes_per_triangle * static_cast<double>(mesh.triangle_count()) : 0;
  char what[160];
  std::snprintf(what, sizeof what, "%u x %u x %u cells, about %.3g crossings predicted from the surface area",
                frame.cells(0), frame.cells(1), frame.cells(2), crossings);
  octomesh::app::check_memory(limit,
                              static_cast<double>(octomesh::line_array_bytes(frame)) + crossings * per_crossing + tree,
                              what);
}

Json orientation_json(const octomesh::OrientStats& o) {
  return {{"shells", o.shells},
          {"faces_flipped", o.faces_flipped},
          {"shells_without_orientation", o.shells_without_orientation},
          {"open_edges", o.open_edges},
          {"reversed", o.reversed}};
}

Json signs_json(const octomesh::SamplingStats& ss) {
  return {{"by_crossings", ss.vertices_by_crossings},
          {"by_vote", ss.vertices_by_vote},
          {"by_winding_number", ss.vertices_by_winding},
          {"winding_evaluations", ss.winding_evaluations},
          {"closure_crossings", ss.closure_crossings},
          {"closure_missed", ss.closure_missed}};
}
struct MeshArgs {
  std::string input, output, mesh_lines, stats_file, method = "dc";
  int resolution = 256;
  double voxel_size = 0;
  int threads = 0;
  double eigen_threshold = octomesh::QefOptions{}.eigen_threshold;
  octomesh::OctreeOptions octree;
  octomesh::DmcOptions dmc;
  octomesh::DcRefineOptions refine;
  bool fix_intersections = true;
  int max_depth = 0;
  bool uniform = false;
  bool check = false;
  std::string report, vdb;
  double band = 3;
  std::vector<std::string> require;
  octomesh::SignMethod sign = octomesh::SignMethod::automatic;
  double memory_limit_gb = 0;  // 0: 80% of the machine's (or the cgroup's) memory
  bool verbose = false, quiet = false;
};

struct CheckArgs {
  std::string mesh, reference, json, report;
  int image_size = 480;
  std::vector<std::string> require;
  octomesh::app::CheckSettings settings;
  bool no_self_intersections = false;
  bool quiet = false;
};

double peak_memory_mb() {
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  return static_cast<double>(ru.ru_maxrss) / 1024.0;  // ru_maxrss is in KiB on Linux
}

class Stopwatch {
 public:
  double lap() {
    const auto now = std::chrono::steady_clock::now();
    const double s = std::chrono::duration<double>(now - last_).count();
    last_ = now;
    return s;
  }

 private:
  std::chrono::steady_clock::time_point last_ = std::chrono::steady_clock::now();
};

/// Reads the mesh-lines JSON ({"x": [...], "y": [...], "z": [...]}); throws InputError.
std::array<std::vector<double>, 3> read_mesh_lines(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw octomesh::InputError(path, 0, "cannot open the mesh-lines file");
  Json j;
  try {
    j = Json::parse(in);
  } catch (const Json::parse_error& e) {
    throw octomesh::InputError(path, 0, std::string("invalid JSON: ") + e.what());
  }
  std::array<std::vector<double>, 3> planes;
  const char* names[3] = {"x", "y", "z"};
  for (int a = 0; a < 3; ++a) {
    if (!j.is_object() || !j.contains(names[a]) || !j[names[a]].is_array())
      throw octomesh::InputError(path, 0, std::string("expected an array '") + names[a] + "' of plane coordinates");
    for (const auto& v : j[names[a]]) {
      if (!v.is_number()) throw octomesh::InputError(path, 0, std::string("'") + names[a] + "' holds a non-number");
      planes[a].push_back(v.get<double>());
    }
  }
  return planes;
}

Json level_set_json(const std::string& file, const octomesh::LevelSet& ls, const octomesh::LevelSetStats& s) {
  return {{"file", file},
          {"voxel_size", ls.voxel_size()},
          {"background", ls.background()},
          {"active_voxels", s.active_voxels},
          {"inside_voxels", s.inside_voxels},
          {"candidate_voxels", s.candidates},
          {"uncertain_sign_voxels", s.uncertain_sign},
          {"bytes", s.bytes}};
}

bool same_file(const std::string& a, const std::string& b) {
  std::error_code ec;
  return std::filesystem::exists(b, ec) && std::filesystem::equivalent(a, b, ec);
}

int run_mesh(const MeshArgs& args) {
  const bool progress = !args.quiet && isatty(STDERR_FILENO);
  auto note = [&](const char* stage) {
    if (progress) std::fprintf(stderr, "\r\033[K%s...", stage);
  };
  std::optional<tbb::global_control> threads;
  if (args.threads > 0) threads.emplace(tbb::global_control::max_allowed_parallelism, args.threads);

  for (const std::string& out : {args.output, args.stats_file, args.report,
                                 args.report.empty() ? std::string() : octomesh::app::json_path_for(args.report)})
    if (!out.empty() && same_file(args.input, out)) {
      std::fprintf(stderr, "octomesh: the output %s is the input file; refusing to overwrite it\n", out.c_str());
      return usage;
    }
  try {
    octomesh::format_of(args.output);
  } catch (const octomesh::InputError&) {
    std::fprintf(stderr, "octomesh: %s: unknown output format (use .obj, .ply, .stl or .off)\n", args.output.c_str());
    return usage;
  }

  // Requirements are checked before any work, so a typo costs nothing.
  const bool has_reference = std::filesystem::path(args.input).extension() != ".vdb";
  const auto requirements = octomesh::app::parse_requirements(args.require, has_reference, true);

  Json stats;
  Json times, memory;
  Stopwatch clock, total;
  auto stage = [&](const char* name) {
    times[name] = clock.lap();
    memory[name] = peak_memory_mb();
  };
  // The input: a mesh, sampled by ray casting, or a level set, whose zero crossings are the
  // Hermite data (no mesh, so no DMC and no distance checks).
  const bool vdb_input = std::filesystem::path(args.input).extension() == ".vdb";
  const std::size_t limit = memory_limit(args.memory_limit_gb);
  // Bytes per crossing of everything after sampling: the octree and mesh, the level set.
  const double after_sampling = (args.method == "dmc" ? octomesh::app::dmc_bytes_per_crossing
                                                     : octomesh::app::dc_bytes_per_crossing) +
                                (args.vdb.empty() ? 0.0 : octomesh::app::level_set_bytes_per_crossing(args.band));
  if (vdb_input && (!args.mesh_lines.empty() || args.voxel_size > 0 || args.max_depth > 0 || !args.vdb.empty())) {
    std::fprintf(stderr, "octomesh: a level-set input has its own voxels: --resolution, --voxel-size, --mesh-lines, "
                         "--max-depth and --vdb do not apply\n");
    return usage;
  }
  if (vdb_input && args.sign != octomesh::SignMethod::automatic) {
    std::fprintf(stderr, "octomesh: a level-set input has its signs in its values: --sign does not apply\n");
    return usage;
  }
  if (!args.vdb.empty() && !args.mesh_lines.empty()) {
    std::fprintf(stderr, "octomesh: --vdb needs a uniform grid, not --mesh-lines\n");
    return usage;
  }
  if (!args.vdb.empty() && std::filesystem::path(args.vdb).extension() != ".vdb") {
    std::fprintf(stderr, "octomesh: %s: the level set goes to a .vdb file\n", args.vdb.c_str());
    return usage;
  }
  note("reading");
  octomesh::ReadResult in;
  std::optional<octomesh::LevelSet> level_set;
  if (vdb_input) {
    try {
      level_set = octomesh::LevelSet::read(args.input);
    } catch (const octomesh::VdbError& e) {
      throw octomesh::InputError(args.input, 0, e.what());
    }
  } else {
    in = octomesh::read_mesh(args.input);
  }
  stage("read");
  // Each shell consistent with most of its faces, and the whole facing outward.
  const octomesh::OrientStats orientation = vdb_input ? octomesh::OrientStats{} : octomesh::orient_shells(in.mesh);

  Frame frame;
  std::unique_ptr<octomesh::Scene> scene_ptr;
  std::optional<octomesh::HermiteGrid> grid_storage;
  if (vdb_input) {
    note("finding zero crossings");
    grid_storage.emplace(octomesh::hermite_from_level_set(*level_set));
    frame = grid_storage->frame();
    if (args.method == "dmc") {
      // DMC casts segment rays and asks point queries, which need triangles: the level
      // set's zero surface at voxel resolution (uniform DC) stands in as the input mesh,
      // sampled again on the same voxels.
      in.mesh = octomesh::dual_contour(*grid_storage);
      scene_ptr = std::make_unique<octomesh::Scene>(in.mesh, frame.centre());
      grid_storage.emplace(octomesh::sample_hermite(*scene_ptr, frame, {octomesh::SignMethod::crossings}));
    }
    stage("sample");
  } else {
    const octomesh::Bounds bounds = octomesh::bounds_of(in.mesh);
    try {
      // --max-depth D: the grid of 2^D cells per axis, less the padding on both sides.
      const int resolution = args.max_depth > 0 ? (1 << args.max_depth) - 2 : args.resolution;
      frame = args.mesh_lines.empty() ? Frame::uniform(bounds, {resolution, args.voxel_size, 1})
                                      : Frame::from_planes(read_mesh_lines(args.mesh_lines), bounds);
    } catch (const octomesh::GridError& e) {
      std::fprintf(stderr, "octomesh: %s%s%s\n", args.mesh_lines.empty() ? "" : args.mesh_lines.c_str(),
                   args.mesh_lines.empty() ? "" : ": ", e.what());
      return args.mesh_lines.empty() ? usage : bad_input;
    }
    note("building the BVH");
    scene_ptr = std::make_unique<octomesh::Scene>(in.mesh, frame.centre());
    stage("bvh");
    check_memory_before_sampling(limit, in.mesh, frame, octomesh::app::sampling_bytes_per_crossing + after_sampling,
                                 orientation.open_edges > 0 || args.sign == octomesh::SignMethod::winding);
    note("casting rays");
    octomesh::SamplingOptions so;
    so.sign = args.sign;
    grid_storage.emplace(octomesh::sample_hermite(*scene_ptr, frame, so));
    stage("sample");
  }
  const octomesh::HermiteGrid& grid = *grid_storage;
  if (!grid.any_inside()) throw octomesh::InputError(args.input, 0, no_solid);
  octomesh::app::check_memory(limit, static_cast<double>(grid.crossing_count()) * after_sampling,
                              std::to_string(grid.crossing_count()) + " crossings to mesh");
  Json vdb_stats;
  if (!args.vdb.empty()) {
    note("writing the level set");
    octomesh::LevelSetOptions lo;
    lo.band = args.band;
    octomesh::LevelSetStats ls;
    const octomesh::LevelSet exported = octomesh::LevelSet::from_mesh(*scene_ptr, grid, lo, &ls);
    exported.write(args.vdb);
    vdb_stats = level_set_json(args.vdb, exported, ls);
    stage("vdb");
  }
  octomesh::ContourStats cs;
  octomesh::ContourOptions copt;
  copt.qef.eigen_threshold = args.eigen_threshold;
  octomesh::TriangleMesh out;
  Json octree_stats, dmc_stats;
  if (args.method == "mc") {
    note("contouring");
    out = octomesh::marching_cubes(grid, &cs);
  } else if (args.uniform && args.method == "dc") {
    note("contouring");
    out = octomesh::dual_contour(grid, copt, &cs);
  } else {
    note("building the octree");
    octomesh::OctreeOptions oo = args.octree;
    oo.qef = copt.qef;
    if (args.uniform) oo.min_depth = octomesh::octree_depth(frame);  // every leaf at the grid level
    octomesh::DmcStats ds;
    octomesh::Octree tree = args.method == "dmc" ? octomesh::build_dmc_octree(grid, *scene_ptr, oo, args.dmc, &ds)
                                                       : octomesh::build_octree(grid, oo);
    stage("octree");
    octree_stats = {{"depth", tree.depth()},
                    {"nodes", tree.node_count()},
                    {"leaves_per_level", tree.leaves_per_level()},
                    {"bytes", tree.memory_bytes()},
                    {"angle", oo.angle},
                    {"error", oo.error},
                    {"min_depth", oo.min_depth}};
    note("contouring");
    if (args.method == "dmc") {
      out = octomesh::dual_marching_cubes(tree, grid, *scene_ptr, args.dmc, &ds);
      dmc_stats = {{"dual_cells", ds.dual_cells},         {"dual_vertices", ds.dual_vertices},
                   {"on_surface", ds.on_surface},         {"dual_edges", ds.dual_edges},
                   {"snapped", ds.snapped},               {"unresolved", ds.unresolved},
                   {"degenerate_dropped", ds.degenerate_dropped}, {"forced_diagonals", ds.forced_diagonals},
                   {"collapsed_edges", ds.collapsed_edges},       {"tiny_components", ds.tiny_components},
                   {"split_vertices", ds.split_vertices},
                   {"refinement_rounds", ds.refinement_rounds},   {"conflicting_edges", ds.conflicting_edges},
                   {"far_cells", ds.far_cells}};
    } else {
      // A level set as input has no triangles to measure the error against.
      octomesh::DcRefineStats rs;
      octomesh::DcRefineOptions refine = args.refine;
      if (args.fix_intersections)
        refine.intersections = [](const octomesh::TriangleMesh& m, const std::vector<std::uint8_t>& only) {
          return octomesh::self_intersecting_pairs(m, &only);
        };
      out = scene_ptr ? octomesh::refined_dual_contour(tree, grid, *scene_ptr, oo, refine, &cs, &rs)
                      : octomesh::dual_contour(tree, grid, &cs);
      tree.release_decisions();
      octree_stats["leaves_per_level"] = tree.leaves_per_level();
      octree_stats["refinement"] = {{"max_error_cells", scene_ptr ? args.refine.max_error : 0.0},
                                    {"rounds", rs.rounds},
                                    {"split_leaves", rs.split_leaves},
                                    {"checked_triangles", rs.checked_triangles},
                                    {"far_triangles", rs.far_triangles},
                                    {"intersections_checked", scene_ptr && refine.intersections},
                                    {"intersecting_pairs", rs.intersecting_pairs},
                                    {"first_intersecting_pairs", rs.first_pairs},
                                    {"moved_vertices", rs.moved_vertices}};
    }
  }
  stage("contour");
  note("writing");
  octomesh::write_mesh(args.output, out);
  stage("write");
  bool passed = true;
  if (args.check || !requirements.empty() || !args.report.empty()) {
    note("checking");
    octomesh::app::CheckSettings cs_settings;
    cs_settings.cell = frame.min_spacing();
    Json check = octomesh::app::check_report(out, vdb_input ? nullptr : &in.mesh, cs_settings);
    passed = octomesh::app::evaluate_requirements(check, requirements);
    stats["check"] = check;
    stage("check");
  }
  times["total"] = total.lap();
  if (progress) std::fprintf(stderr, "\r\033[K");

  const auto& ss = grid.stats();
  auto sum3 = [](const std::array<std::size_t, 3>& a) { return a[0] + a[1] + a[2]; };
  stats["input"] = {{"file", args.input},
                    {"triangles", in.mesh.triangle_count()},
                    {"vertices", in.mesh.vertex_count()},
                    {"degenerate_dropped", in.stats.degenerate_dropped},
                    {"duplicates_dropped", in.stats.duplicates_dropped},
                    {"orientation", orientation_json(orientation)}};
  if (vdb_input) {
    // A level set: its voxels; for DMC the triangles above are its zero surface's.
    stats["input"]["level_set_voxels"] = level_set->active_voxels();
    stats["input"]["triangles_are_the_zero_surface"] = args.method == "dmc";
  }
  stats["grid"] = {{"cells", {frame.cells(0), frame.cells(1), frame.cells(2)}},
                   {"uniform", frame.is_uniform()},
                   {"min_spacing", frame.min_spacing()},
                   {"max_spacing", frame.max_spacing()}};
  stats["sampling"] = {{"rays", sum3(ss.rays)},
                       {"raw_hits", sum3(ss.raw_hits)},
                       {"crossings", sum3(ss.crossings)},
                       {"crossings_per_axis", ss.crossings},
                       {"tangent_dropped", sum3(ss.tangent_dropped)},
                       {"inconsistent_lines", sum3(ss.inconsistent_lines)},
                       {"inconsistent_lines_per_axis", ss.inconsistent_lines},
                       {"repaired_vertices", ss.repaired_vertices},
                       {"vertex_signs", signs_json(ss)},
                       {"hermite_bytes", grid.memory_bytes()}};
  if (!octree_stats.is_null()) stats["octree"] = octree_stats;
  stats["output"] = {{"file", args.output},
                     {"method", args.method},
                     {"adaptive", args.method != "mc" && !args.uniform},
                     {"vertices", out.vertex_count()},
                     {"triangles", out.triangle_count()},
                     {"sign_edges", cs.sign_edges},
                     {"cells", cs.cells},
                     {"cells_without_data", cs.cells_without_data},
                     {"constrained_vertices", cs.constrained}};
  if (!dmc_stats.is_null()) stats["dmc"] = dmc_stats;
  if (!vdb_stats.is_null()) stats["vdb"] = vdb_stats;
  stats["seconds"] = times;
  stats["peak_memory_mb"] = peak_memory_mb();
  stats["peak_memory_mb_after"] = memory;
  stats["threads"] = args.threads;

  if (!args.stats_file.empty()) octomesh::write_file(args.stats_file, stats.dump(2) + "\n");
  if (!args.report.empty()) {
    note("writing the report");
    Json settings = {{"input", args.input},       {"output", args.output},
                     {"method", args.method},     {"adaptive", args.method != "mc" && !args.uniform},
                     {"grid cells", std::to_string(frame.cells(0)) + " x " + std::to_string(frame.cells(1)) + " x " +
                                        std::to_string(frame.cells(2))},
                     {"finest cell", frame.min_spacing()}, {"input triangles", in.mesh.triangle_count()},
                     {"threads", args.threads > 0 ? std::to_string(args.threads) : std::string("all cores")}};
    if (args.method != "mc" && !args.uniform) {
      settings["angle"] = args.octree.angle;
      settings["error"] = args.octree.error;
      settings["min depth"] = args.octree.min_depth;
    }
    if (args.method == "dmc") {
      settings["near"] = args.dmc.near;
      settings["snap"] = args.dmc.snap;
      settings["max leaf"] = args.dmc.max_leaf_cells;
      settings["max error"] = args.dmc.max_error;
    }
    Json data = {{"title", "octomesh " + args.method + ": " + std::filesystem::path(args.output).filename().string()},
                 {"subtitle", args.input + " → " + args.output},
                 {"settings", settings},
                 {"stats", stats},
                 {"check", stats["check"]}};
    octomesh::app::ReportSettings rs;
    rs.cell = frame.min_spacing();
    octomesh::app::write_report(args.report, out, vdb_input ? nullptr : &in.mesh, data, rs);
  }
  if (!args.quiet) {
    std::fprintf(stderr,
                 "octomesh %s: %zu input triangles -> %zu vertices, %zu triangles (%s)\n"
                 "  grid %u x %u x %u cells, %zu rays, %zu crossings, %zu inconsistent lines\n"
                 "  seconds: read %.3f, bvh %.3f, sample %.3f, octree %.3f, contour %.3f, write %.3f, total %.3f\n"
                 "  peak memory %.1f MB\n",
                 args.method.c_str(), in.mesh.triangle_count(), out.vertex_count(), out.triangle_count(),
                 args.output.c_str(), frame.cells(0), frame.cells(1), frame.cells(2), sum3(ss.rays),
                 sum3(ss.crossings), sum3(ss.inconsistent_lines), times["read"].get<double>(),
                 times.value("bvh", 0.0), times["sample"].get<double>(), times.value("octree", 0.0),
                 times["contour"].get<double>(), times["write"].get<double>(), times["total"].get<double>(),
                 peak_memory_mb());
    if (!octree_stats.is_null()) std::fprintf(stderr, "  octree depth %d, leaves per level %s\n",
                                              octree_stats["depth"].get<int>(),
                                              octree_stats["leaves_per_level"].dump().c_str());
    if (stats.contains("check")) std::fprintf(stderr, "check:\n%s", octomesh::app::summary(stats["check"]).c_str());
    if (args.verbose) std::fprintf(stderr, "%s\n", stats.dump(2).c_str());
  }
  return passed ? ok : requirement_failed;
}

struct VdbArgs {
  std::string input, output, stats_file;
  int resolution = 256;
  double voxel_size = 0, band = 3;
  int threads = 0;
  octomesh::SignMethod sign = octomesh::SignMethod::automatic;
  double memory_limit_gb = 0;
  bool quiet = false;
};



int run_vdb(const VdbArgs& args) {
  std::optional<tbb::global_control> threads;
  if (args.threads > 0) threads.emplace(tbb::global_control::max_allowed_parallelism, args.threads);
  if (std::filesystem::path(args.output).extension() != ".vdb") {
    std::fprintf(stderr, "octomesh: %s: the level set goes to a .vdb file\n", args.output.c_str());
    return usage;
  }
  for (const std::string& out : {args.output, args.stats_file})
    if (!out.empty() && same_file(args.input, out)) {
      std::fprintf(stderr, "octomesh: the output %s is the input file; refusing to overwrite it\n", out.c_str());
      return usage;
    }
  Stopwatch clock;
  Json times;
  octomesh::ReadResult in = octomesh::read_mesh(args.input);
  times["read"] = clock.lap();
  const octomesh::OrientStats orientation = octomesh::orient_shells(in.mesh);
  // The same grid as `octomesh mesh` (voxels beyond it are outside), so both agree.
  const Frame frame = Frame::uniform(octomesh::bounds_of(in.mesh), {args.resolution, args.voxel_size, 1});
  octomesh::Scene scene(in.mesh, frame.centre());
  times["bvh"] = clock.lap();
  check_memory_before_sampling(memory_limit(args.memory_limit_gb), in.mesh, frame,
                               octomesh::app::sampling_bytes_per_crossing +
                                   octomesh::app::level_set_bytes_per_crossing(args.band),
                               orientation.open_edges > 0 || args.sign == octomesh::SignMethod::winding);
  octomesh::SamplingOptions so;
  so.sign = args.sign;
  const octomesh::HermiteGrid grid = octomesh::sample_hermite(scene, frame, so);
  if (!grid.any_inside()) throw octomesh::InputError(args.input, 0, no_solid);
  times["sample"] = clock.lap();
  octomesh::LevelSetOptions lo;
  lo.band = args.band;
  octomesh::LevelSetStats ls;
  const octomesh::LevelSet level_set = octomesh::LevelSet::from_mesh(scene, grid, lo, &ls);
  times["distances"] = clock.lap();
  level_set.write(args.output);
  times["write"] = clock.lap();
  Json stats = {{"input", {{"file", args.input}, {"triangles", in.mesh.triangle_count()},
                          {"orientation", orientation_json(orientation)}}},
                {"level_set", level_set_json(args.output, level_set, ls)},
                {"vertex_signs", signs_json(grid.stats())},
                {"grid", {{"cells", {frame.cells(0), frame.cells(1), frame.cells(2)}}}},
                {"seconds", times},
                {"peak_memory_mb", peak_memory_mb()}};
  if (!args.stats_file.empty()) octomesh::write_file(args.stats_file, stats.dump(2) + "\n");
  if (!args.quiet)
    std::fprintf(stderr, "octomesh vdb: %zu input triangles -> %zu band voxels (%zu inside, %zu uncertain signs), voxel %g, "
                         "band %g voxels (%s)\n  seconds: sample %.3f, distances %.3f, write %.3f; peak memory %.1f MB\n",
                 in.mesh.triangle_count(), ls.active_voxels, ls.inside_voxels, ls.uncertain_sign, frame.min_spacing(),
                 args.band, args.output.c_str(), times["sample"].get<double>(), times["distances"].get<double>(),
                 times["write"].get<double>(), peak_memory_mb());
  return ok;
}

Json settings_cell_or_null(double cell) { return cell > 0 ? Json(cell) : Json(nullptr); }

int run_check(const CheckArgs& args) {
  std::vector<std::string> outputs;
  if (!args.json.empty() && args.json != "-") outputs.push_back(args.json);
  if (!args.report.empty()) {
    outputs.push_back(args.report);
    outputs.push_back(octomesh::app::json_path_for(args.report));
  }
  for (const std::string& out : outputs)
    for (const std::string& in : {args.mesh, args.reference})
      if (!in.empty() && same_file(in, out)) {
        std::fprintf(stderr, "octomesh: the output %s is an input file; refusing to overwrite it\n", out.c_str());
        return usage;
      }
  const auto requirements =
      octomesh::app::parse_requirements(args.require, !args.reference.empty(), args.settings.cell > 0);
  octomesh::ReadOptions keep;
  keep.keep_all = true;  // degenerate and duplicate faces are findings, not noise
  const octomesh::ReadResult mesh = octomesh::read_mesh(args.mesh, keep);
  std::optional<octomesh::ReadResult> reference;
  if (!args.reference.empty()) reference = octomesh::read_mesh(args.reference);
  octomesh::app::CheckSettings settings = args.settings;
  settings.self_intersections = !args.no_self_intersections;
  Json report = octomesh::app::check_report(mesh.mesh, reference ? &reference->mesh : nullptr, settings);
  report["mesh"]["file"] = args.mesh;
  if (reference) report["distance"]["reference"] = args.reference;
  const bool passed = octomesh::app::evaluate_requirements(report, requirements);
  if (!args.report.empty()) {
    Json settings = {{"mesh", args.mesh}, {"reference", args.reference.empty() ? Json(nullptr) : Json(args.reference)}};
    settings["cell"] = settings_cell_or_null(args.settings.cell);
    settings["feature angle"] = args.settings.feature_angle;
    Json data = {{"title", "octomesh report: " + std::filesystem::path(args.mesh).filename().string()},
                 {"subtitle", args.reference.empty() ? args.mesh : args.mesh + " against " + args.reference},
                 {"settings", settings},
                 {"check", report}};
    octomesh::app::ReportSettings rs;
    rs.cell = args.settings.cell;
    rs.image_size = args.image_size;
    octomesh::app::write_report(args.report, mesh.mesh, reference ? &reference->mesh : nullptr, data, rs);
  }
  if (!args.json.empty()) {
    if (args.json == "-")
      std::printf("%s\n", report.dump(2).c_str());
    else
      octomesh::write_file(args.json, report.dump(2) + "\n");
  }
  if (!args.quiet && args.json != "-")
    std::printf("%s%s\n%s", args.mesh.c_str(), reference ? (" against " + args.reference).c_str() : "",
                octomesh::app::summary(report).c_str());
  return passed ? ok : requirement_failed;
}

}  // namespace

// glibc serves blocks above its mmap threshold (128 KB, growing to at most 32 MB) with fresh
// mappings and unmaps them on free, and gives the top of the heap back above 128 KB: each of
// the many large, short-lived vectors of a run (per-block crossings, per-slab cells, the
// octree's levels per refinement round) then pays its page faults again. Keeping blocks up
// to 32 MB on the heap and the freed heap mapped removes most of them (fandisk N = 1024:
// page faults 12% of the run; bench/RESULTS.md has the before/after figures).
static void tune_allocator() {
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
}

int main(int argc, char** argv) {
  tune_allocator();
  CLI::App app{"octomesh: watertight surface meshes from triangle-mesh CAD models by dual contouring"};
  app.require_subcommand(1);
  MeshArgs m;
  CLI::App* mesh = app.add_subcommand("mesh", "mesh a model (STL, OBJ, PLY, OFF)");
  mesh->add_option("input", m.input, "input mesh")->required();
  mesh->add_option("-o,--output", m.output, "output mesh (.obj, .ply, .stl, .off)")->required();
  auto* res = mesh->add_option("--resolution", m.resolution, "cells along the longest side")
                  ->capture_default_str()
                  ->check(CLI::Range(1, 1 << 20));
  auto* vox = mesh->add_option("--voxel-size", m.voxel_size, "cell size (instead of --resolution)")
                  ->check(CLI::PositiveNumber);
  auto* lines = mesh->add_option("--mesh-lines", m.mesh_lines, "JSON file with x, y, z arrays of grid planes");
  res->excludes(vox);
  lines->excludes(res)->excludes(vox);
  mesh->add_option("--method", m.method,
                   "dc (dual contouring: sharp edges), dmc (dual marching cubes: sharp edges and thin walls) or mc "
                   "(marching cubes, uniform)")
      ->capture_default_str()
      ->check(CLI::IsMember({"dc", "dmc", "mc"}));
  mesh->add_option("--threads", m.threads, "worker threads (0: all cores)")->check(CLI::NonNegativeNumber);
  mesh->add_option("--memory-limit", m.memory_limit_gb,
                   "GB the run may use (default: 80% of physical memory); a run predicted to need more stops first "
                   "(exit 5)")
      ->check(CLI::PositiveNumber);
  mesh->add_option("--sign", m.sign,
                   "inside/outside of grid vertices (inside where the winding number is >= 1/2): crossings (along "
                   "the grid lines; lines that do not pair up vote), winding (generalized winding number), auto "
                   "(crossings, and the winding number where a line's crossings do not pair up)")
      ->transform(CLI::CheckedTransformer(sign_methods))
      ->default_str("auto");
  mesh->add_option("--eigen-threshold", m.eigen_threshold, "QEF: relative eigenvalue cut-off")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1.0));
  auto* depth = mesh->add_option("--max-depth", m.max_depth, "octree depth: a grid of 2^D cells per axis (instead of --resolution)")
                    ->check(CLI::Range(2, 19));
  depth->excludes(res)->excludes(vox)->excludes(lines);
  mesh->add_option("--min-depth", m.octree.min_depth, "octree levels above this are always split")
      ->capture_default_str()
      ->check(CLI::Range(0, 19));
  mesh->add_option("--angle", m.octree.angle, "split while crossing normals diverge more than this (degrees) ...")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 180.0));
  mesh->add_option("--error", m.octree.error, "... and the RMS QEF residual exceeds this fraction of the domain diagonal")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  mesh->add_option("--max-error", m.refine.max_error,
                   "dc: split coarse leaves while a triangle strays farther than this from the input (finest cells; 0: off)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  mesh->add_option("--fix-intersections", m.fix_intersections,
                   "dc: remove self-intersecting triangles (split the coarse leaves at them, move clamped vertices)")
      ->capture_default_str();
  mesh->add_option("--snap", m.dmc.snap, "dmc: a dual vertex this close to the input (in finest cells) is on it")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 0.5));
  mesh->add_option("--near", m.dmc.near, "dmc: a leaf's vertex this close to the input (in finest cells) is on it")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1.0));
  mesh->add_option("--max-leaf", m.dmc.max_leaf_cells, "dmc: widest leaf, in finest cells (0: no limit)")
      ->capture_default_str()
      ->check(CLI::IsMember({0, 1, 2, 4, 8, 16, 32, 64, 128, 256, 512, 1024}));
  mesh->add_option("--dmc-rounds", m.dmc.max_rounds, "dmc: rounds of splitting leaves whose dual edges disagree with the input")
      ->capture_default_str()
      ->check(CLI::Range(0, 64));
  mesh->add_option("--dmc-max-error", m.dmc.max_error,
                   "dmc: split the leaves of dual cells with a triangle farther than this from the input "
                   "(finest cells; 0: off)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1e6));
  mesh->add_flag("--uniform", m.uniform, "no adaptivity: dc on the uniform grid, dmc with every leaf at the grid level");
  mesh->add_option("--stats", m.stats_file, "write statistics as JSON");
  mesh->add_option("--vdb", m.vdb, "also write the input's level set (narrow band of signed distances) to a .vdb file");
  mesh->add_option("--band", m.band, "with --vdb: half-width of the band, in voxels")
      ->capture_default_str()
      ->check(CLI::Range(1.0, 64.0));
  mesh->add_option("--report", m.report, "write an HTML report (and its JSON beside it); implies --check");
  mesh->add_flag("--check", m.check, "check the output against the input (as `octomesh check`), into the statistics");
  mesh->add_option("--require", m.require, "with the check: exit 4 unless these hold (see `octomesh check --help`)")
      ->delimiter(',');
  mesh->add_flag("-v,--verbose", m.verbose, "print the full statistics");
  mesh->add_flag("-q,--quiet", m.quiet, "print nothing but errors");

  CheckArgs c;
  CLI::App* check = app.add_subcommand("check", "check a mesh (any triangle soup): topology, self-intersections, "
                                                 "triangle quality, and distances to a reference");
  check->add_option("mesh", c.mesh, "mesh to check (STL, OBJ, PLY, OFF)")->required();
  check->add_option("--ref", c.reference, "reference: Hausdorff, mean, feature and normal errors against it");
  check->add_option("--json", c.json, "write the report as JSON (- for standard output)");
  check->add_option("--cell", c.settings.cell, "finest cell size of the run that made the mesh: distances in cells too")
      ->check(CLI::PositiveNumber);
  check->add_option("--accuracy", c.settings.accuracy,
                    "distance sample spacing (default: cell / 4, else diagonal / 2000); true distances exceed the "
                    "reported ones by at most this")
      ->check(CLI::PositiveNumber);
  check->add_option("--feature-angle", c.settings.feature_angle, "reference edges sharper than this are features (degrees)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 180.0));
  check->add_flag("--no-self-intersections", c.no_self_intersections, "skip the self-intersection test");
  check->add_option("--require", c.require,
                    "exit 4 unless all hold, comma-separated: closed, manifold, orientable, oriented, "
                    "no-self-intersections, no-degenerate-faces, or NAME<=X / >= / < / > / == with NAME one of "
                    "triangles, components, genus, euler, boundary_edges, nonmanifold_edges, "
                    "self_intersecting_pairs, min_angle, normal_mean, normal_p95, hausdorff, mesh_to_ref, "
                    "ref_to_mesh, mean, feature_max, feature_mean (lengths absolute, or with _cells or _rel)")
      ->delimiter(',');
  check->add_flag("-q,--quiet", c.quiet, "print nothing but errors");
  // `octomesh report MESH --ref INPUT -o FILE.html`: the same checks, as a page.
  CheckArgs rep;
  CLI::App* report = app.add_subcommand("report", "an HTML report of a mesh against its input: images, tables, charts");
  report->add_option("mesh", rep.mesh, "mesh to report on (STL, OBJ, PLY, OFF)")->required();
  report->add_option("--ref", rep.reference, "the input it was made from: distances and distance colours");
  report->add_option("-o,--output", rep.report, "the HTML file (its JSON goes beside it)")->required();
  report->add_option("--cell", rep.settings.cell, "finest cell size of the run that made the mesh")->check(CLI::PositiveNumber);
  report->add_option("--accuracy", rep.settings.accuracy, "distance sample spacing")->check(CLI::PositiveNumber);
  report->add_option("--require", rep.require, "as for check: exit 4 unless these hold")->delimiter(',');
  report->add_option("--image-size", rep.image_size, "pixels per rendered view")
      ->capture_default_str()
      ->check(CLI::Range(64, 4096));
  report->add_flag("-q,--quiet", rep.quiet, "print nothing but errors");

  VdbArgs v;
  CLI::App* vdb = app.add_subcommand("vdb", "write a model's level set: an OpenVDB narrow band of exact signed distances");
  vdb->add_option("input", v.input, "input mesh (STL, OBJ, PLY, OFF)")->required();
  vdb->add_option("-o,--output", v.output, "output .vdb file")->required();
  auto* vres = vdb->add_option("--resolution", v.resolution, "voxels along the longest side")
                   ->capture_default_str()
                   ->check(CLI::Range(1, 1 << 20));
  vdb->add_option("--voxel-size", v.voxel_size, "voxel size (instead of --resolution)")
      ->check(CLI::PositiveNumber)
      ->excludes(vres);
  vdb->add_option("--band", v.band, "half-width of the narrow band, in voxels")
      ->capture_default_str()
      ->check(CLI::Range(1.0, 64.0));
  vdb->add_option("--threads", v.threads, "worker threads (0: all cores)")->check(CLI::NonNegativeNumber);
  vdb->add_option("--memory-limit", v.memory_limit_gb, "GB the run may use (default: 80% of physical memory)")
      ->check(CLI::PositiveNumber);
  vdb->add_option("--sign", v.sign, "inside/outside of voxels: crossings, winding or auto (as for mesh)")
      ->transform(CLI::CheckedTransformer(sign_methods))
      ->default_str("auto");
  vdb->add_option("--stats", v.stats_file, "write statistics as JSON");
  vdb->add_flag("-q,--quiet", v.quiet, "print nothing but errors");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? ok : usage;
  }
  const std::string input_of_run = *mesh ? m.input : (*vdb ? v.input : std::string());
  try {
    if (*mesh) return run_mesh(m);
    if (*check) return run_check(c);
    if (*report) return run_check(rep);
    if (*vdb) return run_vdb(v);
  } catch (const octomesh::VdbError& e) {
    std::fprintf(stderr, "octomesh: %s\n", e.what());
    return bad_output;
  } catch (const octomesh::app::RequirementError& e) {
    std::fprintf(stderr, "octomesh: %s\n", e.what());
    return usage;
  } catch (const octomesh::InputError& e) {
    std::fprintf(stderr, "octomesh: %s\n", e.what());
    return bad_input;
  } catch (const octomesh::OutputError& e) {
    std::fprintf(stderr, "octomesh: cannot write %s\n", e.what());
    return bad_output;
  } catch (const octomesh::GridError& e) {
    std::fprintf(stderr, "octomesh: %s\n", e.what());
    return usage;
  } catch (const octomesh::app::MemoryLimitError& e) {
    std::fprintf(stderr, "octomesh: %s: %s\n", input_of_run.c_str(), e.what());
    return internal;
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "octomesh: out of memory (an allocation failed; try --memory-limit or a lower resolution)\n");
    return internal;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "octomesh: internal error: %s\n", e.what());
    return internal;
  }
  return usage;
}
