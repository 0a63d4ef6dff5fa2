// octomesh: triangle-mesh CAD models to dual-contoured surface meshes. Option parsing,
// the pipeline call (mesher/), writing and printing; exit codes from the error's kind
// (octomesh::exit_code): 0 ok, 1 usage, 2 unreadable or invalid input, 3 output not
// written, 4 a --require failed, 5 out of memory or internal error, 130 interrupted.
#include <fcntl.h>
#include <malloc.h>
#include <sys/mman.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "octomesh/io.h"
#include "octomesh/mesher.h"
#include "progress.h"
#include "report_page.h"

namespace {

using octomesh::Error;
using octomesh::ErrorKind;
using octomesh::Json;

enum Exit { ok = 0, usage = 1, requirement_failed = 4 };

const std::map<std::string, octomesh::SignMethod> sign_methods = {{"auto", octomesh::SignMethod::automatic},
                                                                  {"crossings", octomesh::SignMethod::crossings},
                                                                  {"winding", octomesh::SignMethod::winding}};

// Ctrl-C: the first SIGINT (or SIGTERM) asks the run to stop (it polls this flag a few
// times a second and throws Error(cancelled) before any output is written); a second one
// ends the process at once.
std::atomic<bool> interrupted{false};
extern "C" void on_interrupt(int sig) {
  interrupted.store(true);
  std::signal(sig, SIG_DFL);
}

/// Hooks that print progress and stop on Ctrl-C.
octomesh::RunHooks cli_hooks(octomesh::app::ProgressPrinter& printer) {
  octomesh::RunHooks hooks;
  hooks.progress = [&printer](std::string_view stage, std::size_t done, std::size_t total) {
    printer.report(stage, done, total);
  };
  hooks.cancelled = [] { return interrupted.load(); };
  return hooks;
}

/// Runs a pipeline call; its errors about the input (a mesh in memory there) name the file.
template <class F>
auto naming_the_input(const std::string& input, F&& call) {
  try {
    return call();
  } catch (const Error& e) {
    if ((e.kind() != ErrorKind::invalid_input && e.kind() != ErrorKind::resource_limit) || !e.file().empty()) throw;
    throw Error(e.kind(), e.what(), input);
  }
}

/// Input files are read as they are: the pipeline drops degenerate and duplicate
/// triangles (once) and counts them in its stats.
const octomesh::ReadOptions as_read = [] {
  octomesh::ReadOptions r;
  r.keep_all = true;
  return r;
}();

void throw_if_interrupted() {
  if (interrupted.load()) throw Error(ErrorKind::cancelled, "interrupted");
}

struct MeshArgs {
  std::string input, output, mesh_lines, stats_file, method = "dc", progress = "auto";
  octomesh::MeshOptions options;  // filled by the parser, except what needs a file (mesh lines)
  bool check = false;
  std::string report, vdb, tessellation;
  double band = 3;
  std::vector<std::string> require;
  double memory_limit_gb = 0;  // 0: 80% of the machine's (or the cgroup's) memory
  bool verbose = false, quiet = false;
  // `stitch`: the run's tree from the bricks' parts (level -1: one process).
  int brick_level = -1;
  std::vector<std::string> brick_parts;
  /// The stitch's input as the plan prepared it, where it stands for the input (then the
  /// input is not read and prepared again).
  std::optional<octomesh::BrickInput> stitch_input;
};

struct CheckArgs {
  std::string mesh, reference, json, report;
  int image_size = 480;
  std::vector<std::string> require;
  octomesh::CheckSettings settings;
  bool no_self_intersections = false;
  bool quiet = false;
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

/// A length in cells ("0.5"), or absolute in the model's units with the suffix 'abs'
/// ("2e-6abs"): sets one of the two and leaves the other.
void cells_or_absolute(const char* option, const std::string& text, double& cells, double& absolute_value) {
  const bool absolute = text.size() > 3 && text.compare(text.size() - 3, 3, "abs") == 0;
  const std::string number = absolute ? text.substr(0, text.size() - 3) : text;
  std::size_t used = 0;
  double t = 0;
  try {
    t = std::stod(number, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != number.size() || !std::isfinite(t) || t <= 0)
    throw CLI::ValidationError(option, "a positive number of cells, or a length followed by 'abs' (got '" + text + "')");
  (absolute ? absolute_value : cells) = t;
}

/// Where each output triangle came from, as the output formats hold it: CAD input's B-rep
/// face and body (PLY properties; OBJ groups named by body and face), else the input
/// triangle (PLY); -1 where there is none (a patch over a hole).
std::optional<octomesh::FaceData> face_data(const octomesh::MeshResult& r, const octomesh::CadModel* cad) {
  auto column = [](const std::vector<std::uint32_t>& v) {
    std::vector<std::int32_t> c(v.size());
    for (std::size_t i = 0; i < v.size(); ++i)
      c[i] = v[i] == octomesh::MeshResult::no_source ? -1 : static_cast<std::int32_t>(v[i]);
    return c;
  };
  octomesh::FaceData fd;
  if (cad && !r.source_face.empty()) {
    fd.properties = {{"cad_face", column(r.source_face)}, {"cad_body", column(r.source_body)}};
    const std::size_t nf = cad->face_count();
    for (std::size_t f = 0; f < nf; ++f)
      fd.group_names.push_back(cad->bodies()[cad->body_of_face(f)].name + ":face_" + std::to_string(f));
    fd.group_names.push_back("patch");
    fd.group.resize(r.source_face.size());
    for (std::size_t i = 0; i < r.source_face.size(); ++i)
      fd.group[i] = r.source_face[i] == octomesh::MeshResult::no_source ? static_cast<std::uint32_t>(nf) : r.source_face[i];
    return fd;
  }
  if (r.source_triangle.empty()) return std::nullopt;
  fd.properties = {{"source_triangle", column(r.source_triangle)}};
  return fd;
}

bool same_file(const std::string& a, const std::string& b) {
  std::error_code ec;
  return std::filesystem::exists(b, ec) && std::filesystem::equivalent(a, b, ec);
}

/// The mesh options of a run from its arguments (mesh, plan, brick and stitch alike);
/// `check` also when requirements or a report ask for it.
void settle_options(MeshArgs& a, bool check = false) {
  octomesh::MeshOptions& o = a.options;
  o.method = a.method == "dmc" ? octomesh::Method::dmc : a.method == "mc" ? octomesh::Method::mc : octomesh::Method::dc;
  o.memory_limit = a.memory_limit_gb * 1e9;
  o.check = a.check || check || !a.report.empty();
  o.level_set_band = a.vdb.empty() ? 0 : a.band;
  octomesh::validate(o);
}

int run_mesh(MeshArgs& args) {
  for (const std::string& out : {args.output, args.stats_file, args.vdb, args.report, args.tessellation,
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
  if (!args.vdb.empty() && std::filesystem::path(args.vdb).extension() != ".vdb") {
    std::fprintf(stderr, "octomesh: %s: the level set goes to a .vdb file\n", args.vdb.c_str());
    return usage;
  }
  // Requirements and options are checked before any work, so a typo costs nothing.
  const bool vdb_input = std::filesystem::path(args.input).extension() == ".vdb";
  const bool cad_input = octomesh::is_cad_path(args.input);
  if (!args.tessellation.empty()) {
    if (!cad_input) {
      std::fprintf(stderr, "octomesh: --tessellation writes a CAD input's tessellation; %s is not a CAD file\n",
                   args.input.c_str());
      return usage;
    }
    try {
      octomesh::format_of(args.tessellation);
    } catch (const octomesh::InputError&) {
      std::fprintf(stderr, "octomesh: %s: unknown format for the tessellation (use .obj, .ply, .stl or .off)\n",
                   args.tessellation.c_str());
      return usage;
    }
  }
  const auto requirements = octomesh::parse_requirements(args.require, !vdb_input, true);
  settle_options(args, !requirements.empty());
  octomesh::MeshOptions& o = args.options;

  octomesh::app::ProgressPrinter printer(octomesh::app::progress_style(args.progress, args.quiet, isatty(STDERR_FILENO)),
                                         stderr);
  const octomesh::RunHooks hooks = cli_hooks(printer);
  auto lap = [clock = std::chrono::steady_clock::now()]() mutable {
    const auto now = std::chrono::steady_clock::now();
    const double s = std::chrono::duration<double>(now - clock).count();
    clock = now;
    return s;
  };
  // The input: a mesh, or a level set whose zero crossings are the Hermite data (no
  // triangles, so no distance checks).
  printer.report("read", 0, 1);
  octomesh::ReadResult in;
  std::optional<octomesh::LevelSet> level_set;
  std::optional<octomesh::CadModel> cad;
  if (vdb_input)
    level_set = octomesh::LevelSet::read(args.input);
  else if (cad_input)
    cad = octomesh::CadModel::read(args.input);
  else if (!args.stitch_input)
    in = octomesh::read_mesh(args.input, as_read);
  if (!args.mesh_lines.empty()) {
    o.mesh_lines = read_mesh_lines(args.mesh_lines);
    // The planes must enclose the model: said of the mesh-lines file, before any work
    // (a level set has its own voxels: the pipeline refuses the lines then).
    if (!vdb_input) try {
        octomesh::Frame::from_planes(o.mesh_lines, cad ? cad->bounds() : octomesh::bounds_of(in.mesh));
      } catch (const octomesh::GridError& e) {
        throw octomesh::InputError(args.mesh_lines, 0, e.what());
      }
  }
  const double read_seconds = lap();
  printer.report("read", 1, 1);
  throw_if_interrupted();

  octomesh::MeshResult result = naming_the_input(args.input, [&] {
    return vdb_input ? octomesh::mesh_level_set(*level_set, o, hooks)
           : cad     ? octomesh::mesh_cad(*cad, o, hooks)
           : args.stitch_input
               ? octomesh::stitch_bricks(std::move(*args.stitch_input), o, args.brick_level,
                                         std::exchange(args.brick_parts, {}), hooks)
           : args.brick_level >= 0
               ? octomesh::stitch_bricks(in.mesh, o, args.brick_level, std::exchange(args.brick_parts, {}), hooks)
           : args.report.empty()
               ? octomesh::mesh(std::move(in.mesh), o, hooks)  // nothing after needs it: no copy
               : octomesh::mesh(in.mesh, o, hooks);
  });
  // CAD input: the tessellation is the input the report shows and the checks measured.
  if (result.tessellation) in.mesh = std::move(*result.tessellation);
  lap();
  Json& stats = result.stats;
  stats["input"]["file"] = args.input;
  stats["output"]["file"] = args.output;
  throw_if_interrupted();  // the last moment to stop with nothing written
  if (result.level_set) {
    printer.report("write vdb", 0, 1);
    result.level_set->write(args.vdb);
    stats["vdb"]["file"] = args.vdb;
  }
  printer.report("write", 0, 1);
  const std::optional<octomesh::FaceData> tags = face_data(result, cad ? &*cad : nullptr);
  // The tessellation first: a failure there leaves the output as it was too.
  if (!args.tessellation.empty()) {
    octomesh::write_mesh(args.tessellation, in.mesh);
    stats["tessellation"]["file"] = args.tessellation;
  }
  octomesh::write_mesh(args.output, result.mesh, tags ? &*tags : nullptr);
  const double write_seconds = lap();
  printer.report("write", 1, 1);
  Json times = {{"read", read_seconds}};
  for (const auto& [k, v] : stats["seconds"].items()) times[k] = v;
  times["write"] = write_seconds;
  times["total"] = times["total"].get<double>() + read_seconds + write_seconds;
  stats["seconds"] = times;
  stats["peak_memory_mb"] = octomesh::peak_memory_mb();
  stats["threads"] = o.threads;
  bool passed = true;
  if (stats.contains("check")) passed = octomesh::evaluate_requirements(stats["check"], requirements);
  if (!args.stats_file.empty()) octomesh::write_file(args.stats_file, stats.dump(2) + "\n");
  if (!args.report.empty()) {
    printer.report("report", 0, 1);
    const Json& grid = stats["grid"];
    Json settings = {{"input", args.input},       {"output", args.output},
                     {"method", args.method},     {"adaptive", stats["output"]["adaptive"]},
                     {"grid cells", std::to_string(grid["cells"][0].get<int>()) + " x " +
                                        std::to_string(grid["cells"][1].get<int>()) + " x " +
                                        std::to_string(grid["cells"][2].get<int>())},
                     {"finest cell", result.cell}, {"input triangles", stats["input"]["triangles"]},
                     {"threads", o.threads > 0 ? std::to_string(o.threads) : std::string("all cores")}};
    if (stats["output"]["adaptive"].get<bool>()) {
      const Json& octree = stats["octree"];
      if (octree.contains("tolerance_cells")) {  // the top-down build's rule
        settings["tolerance (cells)"] = octree["tolerance_cells"];
      } else {
        settings["angle"] = o.octree.angle;
        settings["error"] = o.octree.error;
      }
      settings["min depth"] = o.octree.min_depth;
    }
    if (stats.contains("offset")) {
      char text[96];
      std::snprintf(text, sizeof text, "%.4g (%.3g cells)%s", stats["offset"]["distance"].get<double>(),
                    stats["offset"]["distance_cells"].get<double>(), o.offset_inward ? ", inward" : "");
      settings["offset"] = text;
    }
    if (o.method == octomesh::Method::dmc) {
      settings["near"] = o.dmc.near;
      settings["snap"] = o.dmc.snap;
      settings["max leaf"] = o.dmc.max_leaf_cells;
      settings["max error"] = o.dmc.max_error;
    }
    Json data = {{"title", "octomesh " + args.method + ": " + std::filesystem::path(args.output).filename().string()},
                 {"subtitle", args.input + " → " + args.output},
                 {"settings", settings},
                 {"stats", stats},
                 {"check", stats["check"]}};
    octomesh::app::ReportSettings rs;
    rs.cell = result.cell;
    if (!result.source_face.empty()) rs.source_face = &result.source_face;
    // The input as the pipeline meshed it (read as it is, it may hold degenerate faces).
    octomesh::ReadStats dropped;
    octomesh::detail::clean_triangles(in.mesh, dropped);
    octomesh::app::write_report(args.report, result.mesh, vdb_input ? nullptr : &in.mesh, data, rs);
  }
  printer.clear();
  // What the output lost is said even with -q: nothing is lost silently.
  if (stats.contains("coverage") && stats["coverage"]["lost_places"].get<std::size_t>() > 0) {
    const Json& c = stats["coverage"];
    const Json& at = c["places"][0]["farthest"];
    std::fprintf(stderr,
                 "octomesh: warning: %s: %zu place%s of the input lie%s farther than %g cell%s from the output "
                 "(the farthest %s%.2f cells, at %.6g %.6g %.6g): parts thinner than a cell or lost walls; a finer "
                 "--resolution%s may keep them (stats: coverage)\n",
                 args.input.c_str(), c["lost_places"].get<std::size_t>(), c["lost_places"].get<std::size_t>() == 1 ? "" : "s",
                 c["lost_places"].get<std::size_t>() == 1 ? "s" : "", o.lost_distance, o.lost_distance == 1 ? "" : "s",
                 c["places"][0]["at_least"].get<bool>() ? "at least " : "", c["max_distance_cells"].get<double>(),
                 at[0].get<double>(), at[1].get<double>(), at[2].get<double>(),
                 o.method == octomesh::Method::dmc ? "" : " or --method dmc");
  }
  // Walls meshed thicker than they are: the output leaves the input there, said even when
  // quiet.
  if (stats.contains("thickening")) {
    const Json& th = stats["thickening"];
    const std::size_t walls = th["triangles"].get<std::size_t>(), gaps = th["gaps"]["triangles"].get<std::size_t>();
    if (walls > 0)
      std::fprintf(stderr,
                   "octomesh: warning: %s: parts thinner than the finest cell the fine budget allows (%zu input "
                   "triangles, area %.6g) were meshed thickened, joined with their offset at %.2g cells: the output "
                   "lies up to that far from the input there (--no-thicken: leave them as they come out; stats: "
                   "thickening)\n",
                   args.input.c_str(), walls, th["area"].get<double>(), th["distance_cells"].get<double>());
    if (gaps > 0)
      std::fprintf(stderr,
                   "octomesh: warning: %s: gaps thinner than the finest cell the fine budget allows (slots, cracks; "
                   "walls of %zu input triangles, area %.6g) were meshed widened, the solid within %.2g cells of their "
                   "walls taken out: the output lies up to that far from the input there (--no-thicken: leave them as "
                   "they come out, filled; stats: thickening.gaps)\n",
                   args.input.c_str(), gaps, th["gaps"]["area"].get<double>(), th["distance_cells"].get<double>());
  }
  // Tips cut off as fragments and left out: within the tolerance, said unless quiet.
  if (!args.quiet && stats.contains("output") && stats["output"].contains("fragments_dropped") &&
      stats["output"]["fragments_dropped"]["components"].get<std::size_t>() > 0) {
    const Json& f = stats["output"]["fragments_dropped"];
    const std::size_t n = f["components"].get<std::size_t>();
    std::fprintf(stderr,
                 "octomesh: note: %s: %zu fragment%s (%zu triangles, at most %.2g cells wide, every vertex within "
                 "%.2g cells of the rest) left out: tips of parts thinner than the finest cell, cut off where a grid "
                 "corner fell inside them (stats: output.fragments_dropped)\n",
                 args.output.c_str(), n, n == 1 ? "" : "s", f["triangles"].get<std::size_t>(),
                 f["widest_cells"].get<double>(), f["farthest_cells"].get<double>());
  }
  // Surface the output has where the input has none, said unless quiet.
  if (!args.quiet && stats["input"].contains("holes") && stats["input"]["holes"]["filled"].get<std::size_t>() > 0) {
    const Json& h = stats["input"]["holes"];
    std::fprintf(stderr,
                 "octomesh: note: %s: %zu hole%s of the input (%zu boundary edges, area %.6g) closed by patches of its "
                 "own vertices; %zu boundary edges left to the winding number (--no-fill-holes: leave them all to "
                 "it; stats: input.holes)\n",
                 args.input.c_str(), h["filled"].get<std::size_t>(), h["filled"].get<std::size_t>() == 1 ? "" : "s",
                 h["filled_edges"].get<std::size_t>(), h["filled_area"].get<double>(),
                 h["unfilled_edges"].get<std::size_t>());
  }
  // Solids of an assembly fused into their union (said unless quiet), or meshed as they
  // are where the union failed (said even when quiet).
  if (stats["input"].contains("cad") && stats["input"]["cad"].contains("fusion") &&
      stats["input"]["cad"]["fusion"]["solids"].get<std::size_t>() > 0) {
    const Json& fu = stats["input"]["cad"]["fusion"];
    if (fu["failed"].get<bool>())
      std::fprintf(stderr,
                   "octomesh: warning: %s: the union of its %zu touching solids failed (%s): they are meshed as they "
                   "are, and where they meet the output may not be 2-manifold (stats: input.cad.fusion)\n",
                   args.input.c_str(), fu["solids"].get<std::size_t>(), fu["message"].get<std::string>().c_str());
    else if (!args.quiet)
      std::fprintf(stderr,
                   "octomesh: note: %s: %zu solids that touch or overlap were fused into their union (%zu faces -> "
                   "%zu: where they meet is inside it); each face left keeps its body (stats: input.cad.fusion)\n",
                   args.input.c_str(), fu["solids"].get<std::size_t>(), fu["faces_before"].get<std::size_t>(),
                   fu["faces_after"].get<std::size_t>());
  }
  // Parts left out as open sheets: lost input, said even when quiet.
  if (stats["input"].contains("holes") && stats["input"]["holes"].contains("sheets_left_out") &&
      stats["input"]["holes"]["sheets_left_out"]["parts"].get<std::size_t>() > 0) {
    const Json& sh = stats["input"]["holes"]["sheets_left_out"];
    const std::size_t parts = sh["parts"].get<std::size_t>();
    std::fprintf(stderr,
                 "octomesh: warning: %s: %zu open sheet%s (%zu triangles, %.3g%% of the input's area) bound%s no solid "
                 "and %s left out of the output: the loops of their boundary edges span at least half their area "
                 "(stats: input.holes.sheets_left_out)\n",
                 args.input.c_str(), parts, parts == 1 ? "" : "s", sh["triangles"].get<std::size_t>(),
                 100 * sh["area_fraction"].get<double>(), parts == 1 ? "s" : "", parts == 1 ? "was" : "were");
  }
  // Guarantees the output does not meet, said as plainly.
  const std::size_t coincident = stats["output"]["coincident_vertices"].get<std::size_t>();
  const std::size_t nonmanifold = stats["output"].value("nonmanifold_vertices", std::size_t(0));
  if (coincident > 0)
    std::fprintf(stderr,
                 "octomesh: warning: %s: %zu output vertices lie at the position of another: welded by position (as "
                 "other tools weld them) the mesh is not 2-manifold there (stats: output.coincident_vertices)\n",
                 args.output.c_str(), coincident);
  else if (nonmanifold > 0)
    std::fprintf(stderr,
                 "octomesh: warning: %s: at %zu output vertices the mesh is not a closed 2-manifold (an edge without "
                 "exactly two triangles, or triangles around a vertex in more than one fan; stats: "
                 "output.nonmanifold_vertices)\n",
                 args.output.c_str(), nonmanifold);
  // More pieces out than in: a part came apart, said even when quiet.
  if (stats.contains("coverage") && stats["coverage"].contains("output_components") &&
      stats["coverage"]["output_components"].get<std::size_t>() > stats["coverage"]["input_components"].get<std::size_t>()) {
    const Json& c = stats["coverage"];
    std::string blind, hint = "a finer --resolution";
    if (stats.contains("octree") && stats["octree"].contains("build") &&
        stats["octree"]["build"].contains("blind_finest_cells") &&
        stats["octree"]["build"]["blind_finest_cells"].get<std::size_t>() > 0) {
      char b[200];
      const double finest = stats["octree"]["build"]["finest_cells"].get<double>();
      char size[48];
      if (finest < 1)
        std::snprintf(size, sizeof size, "1/%g of a cell", 1 / finest);
      else
        std::snprintf(size, sizeof size, "a cell");
      std::snprintf(b, sizeof b, "; %zu finest cells (%s) hold input their corners cannot see",
                    stats["octree"]["build"]["blind_finest_cells"].get<std::size_t>(), size);
      blind = b;
      hint = "a smaller --finest";
    }
    std::fprintf(stderr,
                 "octomesh: warning: %s: the output has %zu components where the input has %zu: parts thinner than the "
                 "finest cell, or where the input crosses itself, came apart or left small pieces%s; %s%s may "
                 "keep them whole (stats: coverage.output_components)\n",
                 args.output.c_str(), c["output_components"].get<std::size_t>(), c["input_components"].get<std::size_t>(),
                 blind.c_str(), hint.c_str(), o.method == octomesh::Method::dmc ? "" : " or --method dmc");
  }
  if (stats.contains("octree") && stats["octree"].contains("refinement") &&
      stats["octree"]["refinement"]["intersections_checked"].get<bool>()) {
    const Json& r = stats["octree"]["refinement"];
    const std::size_t pairs = r["intersecting_pairs"].get<std::size_t>();
    if (pairs > 0)
      std::fprintf(stderr,
                   "octomesh: warning: %s: %zu pairs of output triangles still intersect after %d repair rounds "
                   "(stats: octree.refinement.intersecting_pairs)\n",
                   args.output.c_str(), pairs, r["rounds"].get<int>());
  }
  if (stats.contains("dmc") && stats["dmc"]["repair"]["intersections_checked"].get<bool>()) {
    const std::size_t pairs = stats["dmc"]["repair"]["intersecting_pairs"].get<std::size_t>();
    if (pairs > 0)
      std::fprintf(stderr,
                   "octomesh: warning: %s: %zu pairs of output triangles still intersect after the repair "
                   "(stats: dmc.repair.intersecting_pairs)\n",
                   args.output.c_str(), pairs);
  }
  if (!args.quiet) {
    const Json& t = stats["seconds"];
    const Json& sm = stats["sampling"];
    const Json& grid = stats["grid"]["cells"];
    std::fprintf(stderr,
                 "octomesh %s: %zu input triangles -> %zu vertices, %zu triangles (%s)\n"
                 "  grid %d x %d x %d cells, %zu rays, %zu crossings, %zu inconsistent lines\n"
                 "  seconds: read %.3f, bvh %.3f, sample %.3f, octree %.3f, contour %.3f, write %.3f, total %.3f\n"
                 "  peak memory %.1f MB\n",
                 args.method.c_str(), stats["input"]["triangles"].get<std::size_t>(), result.mesh.vertex_count(),
                 result.mesh.triangle_count(), args.output.c_str(), grid[0].get<int>(), grid[1].get<int>(),
                 grid[2].get<int>(), sm["rays"].get<std::size_t>(), sm["crossings"].get<std::size_t>(),
                 sm["inconsistent_lines"].get<std::size_t>(), t.value("read", 0.0), t.value("bvh", 0.0),
                 t.value("sample", 0.0), t.value("octree", 0.0), t.value("contour", 0.0), t.value("write", 0.0),
                 t.value("total", 0.0), stats["peak_memory_mb"].get<double>());
    if (stats.contains("octree"))
      std::fprintf(stderr, "  octree depth %d, leaves per level %s\n", stats["octree"]["depth"].get<int>(),
                   stats["octree"]["leaves_per_level"].dump().c_str());
    if (stats.contains("check")) std::fprintf(stderr, "check:\n%s", octomesh::summary(stats["check"]).c_str());
    if (args.verbose) std::fprintf(stderr, "%s\n", stats.dump(2).c_str());
  }
  return passed ? ok : requirement_failed;
}


// ---- Runs in bricks: plan, brick, stitch ----
//
// The plan (JSON) holds the input's path and hash, the plan's own arguments (parsed again
// by every brick and by the stitch, with the plan's parser, so each step runs with the
// same options), the level and the bricks' octree codes. Beside it the plan writes the
// input as the run samples it (octomesh::BrickInput): the bricks read that, not the
// input, and each keeps its share. Each brick writes its part atomically (a temporary
// file renamed) beside the plan. Both files are headed by the plan's hash, so a file of
// another plan, or of the same plan before its input changed, is refused; the stitch
// reads the input again and refuses it when it changed since the plan.

void add_mesh_options(CLI::App* cmd, MeshArgs& m);

struct PlanArgs {
  MeshArgs mesh;
  std::string plan, slurm;
  int level = 1;
};

struct BrickArgs {
  std::string plan, output, stats_file;
  int id = -1, threads = -1;
  bool quiet = false;
};

constexpr char part_magic[16] = "octomesh-brick1";
constexpr char prepared_magic[16] = "octomesh-prep-1";

// FNV-1a, 64 bits: the input's bytes and the plan's text.
constexpr std::uint64_t fnv_basis = 0xcbf29ce484222325ull;
std::uint64_t fnv(std::uint64_t h, unsigned char byte) { return (h ^ byte) * 0x100000001b3ull; }

std::uint64_t file_hash(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw Error(ErrorKind::invalid_input, "cannot be read", path);
  std::uint64_t h = fnv_basis;
  std::vector<char> buf(1 << 20);
  while (f) {
    f.read(buf.data(), static_cast<std::streamsize>(buf.size()));
    for (std::streamsize i = 0; i < f.gcount(); ++i) h = fnv(h, static_cast<unsigned char>(buf[i]));
  }
  return h;
}

std::uint64_t text_hash(std::uint64_t h, const std::string& text) {
  for (const char c : text) h = fnv(h, static_cast<unsigned char>(c));
  return fnv(h, 0xff);  // a separator, so "ab","c" differs from "a","bc"
}

std::string hex(std::uint64_t v) {
  char b[17];
  std::snprintf(b, sizeof b, "%016llx", static_cast<unsigned long long>(v));
  return b;
}

/// A step's file's head: its magic, the plan's hash and the length of what follows.
std::string step_head(const char (&magic)[16], const std::string& hash, std::uint64_t length) {
  std::string bytes(magic, sizeof magic);
  bytes += hash;
  bytes.append(reinterpret_cast<const char*>(&length), sizeof length);
  return bytes;
}

/// A step's file (the prepared input, a brick's part), mapped read-only (or read, where
/// it cannot be mapped): a brick takes its share of the prepared input from it without a
/// copy of the whole. The steps write their files by renaming a new one over the old, so
/// a mapping stays whole.
class FileBytes {
 public:
  explicit FileBytes(const std::filesystem::path& f) {
    const int fd = ::open(f.c_str(), O_RDONLY | O_CLOEXEC);
    missing_ = fd < 0;
    struct stat st {};
    if (fd >= 0 && ::fstat(fd, &st) == 0 && st.st_size > 0) {
      void* p = ::mmap(nullptr, static_cast<std::size_t>(st.st_size), PROT_READ, MAP_PRIVATE, fd, 0);
      if (p != MAP_FAILED) map_ = p, size_ = static_cast<std::size_t>(st.st_size);
    }
    if (fd >= 0) ::close(fd);
    if (!map_) {
      std::ifstream in(f, std::ios::binary);
      copy_.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    }
  }
  ~FileBytes() {
    if (map_) ::munmap(map_, size_);
  }
  FileBytes(const FileBytes&) = delete;
  FileBytes& operator=(const FileBytes&) = delete;
  std::string_view view() const { return map_ ? std::string_view(static_cast<const char*>(map_), size_) : copy_; }
  bool missing() const { return missing_; }
  /// What follows the file's head (step_head: this magic, the plan's hash, the length of
  /// the rest); nullopt where it is missing or not of this plan (another plan's, damaged or
  /// cut short).
  std::optional<std::string_view> payload(const char (&magic)[16], const std::string& hash) const {
    const std::string_view all = view();
    const std::size_t header = sizeof magic + hash.size() + sizeof(std::uint64_t);
    if (all.size() < header || all.compare(0, sizeof magic, std::string_view(magic, sizeof magic)) != 0 ||
        all.compare(sizeof magic, hash.size(), hash) != 0)
      return std::nullopt;
    std::uint64_t length = 0;
    std::memcpy(&length, all.data() + header - sizeof length, sizeof length);
    if (length != all.size() - header) return std::nullopt;
    return all.substr(header);
  }
  /// Lets the pages wholly inside bytes [offset, offset + length) go from this process
  /// (they are the file's: read again from it if touched).
  void release(std::size_t offset, std::size_t length) const {
    if (!map_) return;
    const auto page = static_cast<std::size_t>(::sysconf(_SC_PAGESIZE));
    const std::size_t lo = (offset + page - 1) / page * page, hi = (offset + length) / page * page;
    if (hi > lo) ::madvise(static_cast<char*>(map_) + lo, hi - lo, MADV_DONTNEED);
  }

 private:
  void* map_ = nullptr;
  std::size_t size_ = 0;
  bool missing_ = false;
  std::string copy_;
};

void add_plan_options(CLI::App* cmd, PlanArgs& p) {
  cmd->add_option("input", p.mesh.input, "input mesh (STL, OBJ, PLY, OFF)")->required();
  cmd->add_option("-o,--output", p.plan, "the plan (JSON); the bricks' parts go to PLAN.parts/ beside it")->required();
  cmd->add_option("--bricks", p.level, "octree level of the bricks: at most 8^L bricks, the nodes there that hold input")
      ->capture_default_str()
      ->check(CLI::Range(0, 3));
  cmd->add_option("--emit-slurm", p.slurm,
                  "also write a script that submits the bricks as a Slurm job array and the stitch after them "
                  "(sh FILE OUTPUT_MESH)");
  add_mesh_options(cmd, p.mesh);
}

Json read_plan(const std::string& path) {
  std::ifstream f(path);
  if (!f) throw Error(ErrorKind::invalid_input, "cannot be read", path);
  Json plan = Json::parse(f, nullptr, false);
  bool whole = !plan.is_discarded() && plan.is_object() && plan.value("octomesh_plan", 0) == 2;
  for (const char* key : {"bricks", "args", "input_hash", "hash", "cwd", "level", "parts", "prepared"})
    whole = whole && plan.contains(key);
  if (!whole)
    throw Error(ErrorKind::invalid_input, "not an octomesh plan of this version (write one with `octomesh plan`)", path);
  return plan;
}

/// The plan's own arguments parsed again, relative paths taken from the plan's directory
/// of work; with `check_input`, refuses a plan whose input changed since.
PlanArgs plan_args(const Json& plan, const std::string& path, bool check_input) {
  PlanArgs p;
  CLI::App app;
  add_plan_options(&app, p);
  std::vector<std::string> args = plan["args"].get<std::vector<std::string>>();
  std::reverse(args.begin(), args.end());  // CLI11 takes them last first
  try {
    app.parse(args);
  } catch (const CLI::ParseError& e) {
    throw Error(ErrorKind::invalid_input, std::string("its arguments do not parse: ") + e.what(), path);
  }
  const std::filesystem::path cwd = plan["cwd"].get<std::string>();
  for (std::string* f : {&p.mesh.input, &p.mesh.mesh_lines, &p.mesh.stats_file, &p.mesh.report, &p.mesh.vdb})
    if (!f->empty()) *f = (cwd / *f).lexically_normal().string();
  if (check_input && hex(file_hash(p.mesh.input)) != plan["input_hash"].get<std::string>())
    throw Error(ErrorKind::invalid_input,
                "the input " + p.mesh.input + " changed since the plan was made: make the plan again", path);
  p.level = plan["level"].get<int>();
  return p;
}

std::filesystem::path part_path(const Json& plan, const std::string& plan_path, std::size_t id) {
  return std::filesystem::path(plan_path).parent_path() / plan["bricks"][id]["part"].get<std::string>();
}

/// The job array and the stitch. With a memory limit (--memory-limit: what every step
/// checks its predicted work against), each job asks Slurm for that much and the
/// process's own memory (`base_mb`, as the plan's process had before the input: Slurm
/// counts all of it), so a step that the limit lets run is not killed for its memory.
std::string slurm_script(const Json& plan, const std::string& plan_path, const std::string& script_path,
                         double memory_limit_bytes, double base_mb) {
  const std::string exe = std::filesystem::read_symlink("/proc/self/exe").string();
  const std::string abs = std::filesystem::absolute(plan_path).lexically_normal().string();
  const std::string logs = (std::filesystem::path(abs).parent_path() / plan["parts"].get<std::string>()).string();
  const std::size_t n = plan["bricks"].size();
  std::string s;
  s += "#!/bin/sh\n";
  s += "# octomesh: the " + std::to_string(n) + " bricks of " + abs + " as a Slurm job array, then the stitch\n";
  s += "# once every brick has succeeded. Submit with: sh " + script_path + " OUTPUT_MESH\n";
  s += "# A brick that failed can be run again alone: " + exe + " brick " + abs + " --id K\n";
  s += "set -eu\n";
  s += "out=${1:?usage: sh $0 OUTPUT_MESH}\n";
  s += "case $out in /*) ;; *) out=$PWD/$out ;; esac\n";
  s += "mkdir -p '" + logs + "'\n";
  // Slurm's M is MiB.
  const std::string mem =
      memory_limit_bytes > 0
          ? " --mem=" + std::to_string(static_cast<long long>(std::ceil(memory_limit_bytes / 1048576 + base_mb))) + "M"
          : "";
  s += "bricks=$(sbatch --parsable --job-name=octomesh-bricks --array=0-" + std::to_string(n - 1) +
       " --ntasks=1 --cpus-per-task=1" + mem + " --output='" + logs + "/brick-%a.log' --wrap \"exec '" + exe + "' brick '" + abs +
       "' --id \\$SLURM_ARRAY_TASK_ID --threads 1 -q\")\n";
  s += "bricks=${bricks%%;*}  # --parsable prints JOBID[;CLUSTER]\n";
  s += "sbatch --parsable --job-name=octomesh-stitch --dependency=afterok:$bricks --ntasks=1" + mem + " --output='" + logs +
       "/stitch.log' --wrap \"exec '" + exe + "' stitch '" + abs + "' -o '$out'\"\n";
  return s;
}

int run_plan(PlanArgs& p, const std::vector<std::string>& raw_args) {
  MeshArgs& a = p.mesh;
  if (std::filesystem::path(a.input).extension() == ".vdb" || octomesh::is_cad_path(a.input)) {
    std::fprintf(stderr, "octomesh: %s: runs in bricks take mesh input (STL, OBJ, PLY, OFF)\n", a.input.c_str());
    return usage;
  }
  // The steps write the plan's parts directory (the prepared input, the parts, the logs):
  // the input must not be in it.
  const std::string stem = std::filesystem::path(p.plan).filename().replace_extension("").string();
  const std::string parts = stem + ".parts";
  std::error_code in_parts;
  const bool input_in_parts =
      std::filesystem::equivalent(std::filesystem::path(a.input).parent_path().empty() ? "." : std::filesystem::path(a.input).parent_path(),
                                  std::filesystem::path(p.plan).parent_path() / parts, in_parts);
  if (same_file(a.input, p.plan) || (!p.slurm.empty() && same_file(a.input, p.slurm)) || input_in_parts) {
    std::fprintf(stderr, "octomesh: the plan would overwrite the input %s; refusing\n", a.input.c_str());
    return usage;
  }
  settle_options(a);
  octomesh::app::ProgressPrinter printer(octomesh::app::progress_style(a.progress, a.quiet, isatty(STDERR_FILENO)), stderr);
  const octomesh::RunHooks hooks = cli_hooks(printer);
  const double base_mb = octomesh::resident_memory_mb();
  const std::uint64_t input_hash = file_hash(a.input);
  octomesh::ReadResult in = octomesh::read_mesh(a.input, as_read);
  octomesh::BrickInput prepared;
  const std::vector<std::uint64_t> codes =
      naming_the_input(a.input, [&] { return octomesh::plan_bricks(in.mesh, a.options, p.level, hooks, &prepared); });
  in = {};
  printer.clear();
  Json plan = {{"octomesh_plan", 2},
               {"input", std::filesystem::absolute(a.input).lexically_normal().string()},
               {"input_hash", hex(input_hash)},
               {"cwd", std::filesystem::current_path().string()},
               {"args", raw_args},
               {"level", p.level},
               {"parts", parts},
               {"prepared", parts + "/input.prepared"}};
  std::uint64_t h = text_hash(fnv_basis, hex(input_hash));
  for (const std::string& arg : raw_args) h = text_hash(h, arg);
  h = text_hash(h, plan["cwd"].get<std::string>());
  const std::vector<octomesh::BrickShare> shares = octomesh::brick_shares(prepared, a.options, p.level, codes);
  Json bricks = Json::array();
  for (std::size_t i = 0; i < codes.size(); ++i) {
    h = text_hash(h, std::to_string(codes[i]));
    bricks.push_back({{"id", i},
                      {"code", codes[i]},
                      {"part", parts + "/brick-" + std::to_string(i) + ".part"},
                      {"share_triangles", shares[i].triangles},
                      // The process's own memory (this one's before the input) and what the
                      // brick takes before its tree.
                      {"memory_before_tree_mb", std::round(10 * (base_mb + shares[i].bytes / 1048576.0)) / 10}});
  }
  plan["bricks"] = bricks;
  // The grid every step samples (information: each step derives it again from the
  // prepared input's bounds and the options).
  const octomesh::Frame frame = octomesh::brick_frame(prepared, a.options);
  plan["frame"] = {{"bounds", {prepared.bounds.lo, prepared.bounds.hi}},
                   {"origin", {frame.plane(0, 0), frame.plane(1, 0), frame.plane(2, 0)}},
                   {"spacing", frame.min_spacing()},
                   {"cells", {frame.cells(0), frame.cells(1), frame.cells(2)}},
                   {"octree_depth", octomesh::octree_depth(frame)}};
  plan["hash"] = hex(h);
  const std::filesystem::path prepared_path = std::filesystem::path(p.plan).parent_path() / plan["prepared"].get<std::string>();
  std::error_code ec;
  std::filesystem::create_directories(prepared_path.parent_path(), ec);
  {
    const std::string bytes = octomesh::brick_input_bytes(prepared);
    octomesh::write_file(prepared_path, step_head(prepared_magic, plan["hash"].get<std::string>(), bytes.size()), bytes);
  }
  octomesh::write_file(p.plan, plan.dump(2) + "\n");
  if (!p.slurm.empty()) octomesh::write_file(p.slurm, slurm_script(plan, p.plan, p.slurm, a.options.memory_limit, base_mb));
  if (!a.quiet)
    std::fprintf(stderr, "octomesh plan: %zu bricks at octree level %d (of %d nodes there) -> %s\n", codes.size(),
                 p.level, 1 << (3 * p.level), p.plan.c_str());
  return ok;
}

int run_brick(const BrickArgs& b) {
  const Json plan = read_plan(b.plan);
  if (b.id < 0 || static_cast<std::size_t>(b.id) >= plan["bricks"].size()) {
    std::fprintf(stderr, "octomesh: %s: brick %d is not in the plan (it has %zu: 0 to %zu)\n", b.plan.c_str(), b.id,
                 plan["bricks"].size(), plan["bricks"].size() - 1);
    return usage;
  }
  // The brick reads the input as the plan prepared it, not the input (the stitch checks
  // that the input did not change).
  PlanArgs p = plan_args(plan, b.plan, false);
  MeshArgs& a = p.mesh;
  if (b.threads >= 0) a.options.threads = b.threads;
  a.quiet = a.quiet || b.quiet;
  settle_options(a);
  octomesh::app::ProgressPrinter printer(octomesh::app::progress_style(a.progress, a.quiet, isatty(STDERR_FILENO)), stderr);
  const octomesh::RunHooks hooks = cli_hooks(printer);
  const auto clock = std::chrono::steady_clock::now();
  const std::filesystem::path prepared_path =
      std::filesystem::path(b.plan).parent_path() / plan["prepared"].get<std::string>();
  const std::uint64_t code = plan["bricks"][b.id]["code"].get<std::uint64_t>();
  octomesh::BrickInput prepared = naming_the_input(prepared_path.string(), [&] {
    const FileBytes bytes(prepared_path);
    const auto payload = bytes.payload(prepared_magic, plan["hash"].get<std::string>());
    if (!payload)
      throw Error(ErrorKind::invalid_input,
                  std::string(bytes.missing() ? "is missing" : "is not of this plan (another plan's, or damaged)") +
                      ": make the plan again",
                  prepared_path.string());
    const std::size_t header = bytes.view().size() - payload->size();
    return octomesh::read_brick_share(*payload, a.options, p.level, code,
                                      [&](std::size_t at, std::size_t n) { bytes.release(header + at, n); });
  });
  std::string part = naming_the_input(
      prepared_path.string(), [&] { return octomesh::mesh_brick(std::move(prepared), a.options, p.level, code, hooks); });
  throw_if_interrupted();
  printer.clear();
  // Atomically: a temporary file beside the part, renamed over it once whole.
  const std::filesystem::path out = part_path(plan, b.plan, b.id);
  std::error_code ec;
  std::filesystem::create_directories(out.parent_path(), ec);
  // Headed by the plan's hash and the part's length (a part cut short is refused by name).
  const std::string head = step_head(part_magic, plan["hash"].get<std::string>(), part.size());
  octomesh::write_file(out, head, part);
  if (!a.quiet)
    std::fprintf(stderr, "octomesh brick %d: %zu bytes -> %s in %.2f s, peak memory %.1f MB\n", b.id, head.size() + part.size(),
                 out.c_str(), std::chrono::duration<double>(std::chrono::steady_clock::now() - clock).count(),
                 octomesh::peak_memory_mb());
  return ok;
}

int run_stitch(const BrickArgs& b) {
  const Json plan = read_plan(b.plan);
  PlanArgs p = plan_args(plan, b.plan, true);
  MeshArgs& a = p.mesh;
  std::vector<std::string> parts;
  std::vector<std::string> missing, stale;
  const std::string hash = plan["hash"].get<std::string>();
  for (std::size_t i = 0; i < plan["bricks"].size(); ++i) {
    const std::filesystem::path f = part_path(plan, b.plan, i);
    const FileBytes bytes(f);
    if (const auto payload = bytes.payload(part_magic, hash)) parts.emplace_back(*payload);
    else (bytes.missing() ? missing : stale).push_back(f.string());
  }
  if (!missing.empty() || !stale.empty()) {
    std::string what;
    auto list = [](const std::vector<std::string>& v) {
      std::string s;
      for (std::size_t i = 0; i < v.size() && i < 8; ++i) s += (i ? ", " : "") + v[i];
      if (v.size() > 8) s += ", ... (" + std::to_string(v.size()) + " in all)";
      return s;
    };
    if (!missing.empty()) what += std::to_string(missing.size()) + " brick parts are missing (run their bricks): " + list(missing);
    if (!stale.empty())
      what += std::string(what.empty() ? "" : "; ") + std::to_string(stale.size()) +
              " are not of this plan (stale or damaged; run their bricks again): " + list(stale);
    throw Error(ErrorKind::invalid_input, what, b.plan);
  }
  a.output = b.output;
  if (!b.stats_file.empty()) a.stats_file = b.stats_file;
  if (b.threads >= 0) a.options.threads = b.threads;
  a.quiet = a.quiet || b.quiet;
  a.brick_level = p.level;
  a.brick_parts = std::move(parts);
  // The input as the plan prepared it stands for the input where it is the input itself
  // (no patch closed a hole, no sheet was left out) and nothing needs the input as given
  // (the triangles' sources, the report's view of it): the input was hashed above (a
  // changed one is refused), and is not read and prepared again. Otherwise, or where the
  // prepared input is gone, the input is read.
  if (!a.options.sources && a.report.empty()) {
    const std::filesystem::path prepared_path =
        std::filesystem::path(b.plan).parent_path() / plan["prepared"].get<std::string>();
    const FileBytes bytes(prepared_path);
    if (const auto payload = bytes.payload(prepared_magic, hash)) try {
        octomesh::BrickInput prepared = octomesh::read_brick_input(*payload);
        if (prepared.is_input) a.stitch_input = std::move(prepared);
      } catch (const Error&) {
        // Damaged: the input is read instead.
      }
  }
  return run_mesh(a);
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
  if (std::filesystem::path(args.output).extension() != ".vdb") {
    std::fprintf(stderr, "octomesh: %s: the level set goes to a .vdb file\n", args.output.c_str());
    return usage;
  }
  for (const std::string& out : {args.output, args.stats_file})
    if (!out.empty() && same_file(args.input, out)) {
      std::fprintf(stderr, "octomesh: the output %s is the input file; refusing to overwrite it\n", out.c_str());
      return usage;
    }
  octomesh::MeshOptions o;
  o.frame = {args.resolution, args.voxel_size, 1};
  o.threads = args.threads;
  o.sampling.sign = args.sign;
  o.memory_limit = args.memory_limit_gb * 1e9;
  octomesh::LevelSetOptions lo;
  lo.band = args.band;
  octomesh::app::ProgressPrinter printer(octomesh::app::progress_style("auto", args.quiet, isatty(STDERR_FILENO)),
                                         stderr);
  const auto start = std::chrono::steady_clock::now();
  printer.report("read", 0, 1);
  octomesh::ReadResult in = octomesh::read_mesh(args.input, as_read);
  const double read_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  octomesh::LevelSetResult r =
      naming_the_input(args.input, [&] { return octomesh::level_set(in.mesh, o, lo, cli_hooks(printer)); });
  throw_if_interrupted();
  printer.report("write", 0, 1);
  auto clock = std::chrono::steady_clock::now();
  r.level_set.write(args.output);
  Json& stats = r.stats;
  stats["input"]["file"] = args.input;
  stats["level_set"]["file"] = args.output;
  stats["seconds"]["read"] = read_seconds;
  stats["seconds"]["write"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - clock).count();
  stats["peak_memory_mb"] = octomesh::peak_memory_mb();
  if (!args.stats_file.empty()) octomesh::write_file(args.stats_file, stats.dump(2) + "\n");
  printer.clear();
  if (!args.quiet) {
    const Json& ls = stats["level_set"];
    std::fprintf(stderr,
                 "octomesh vdb: %zu input triangles -> %zu band voxels (%zu inside, %zu uncertain signs), voxel %g, "
                 "band %g voxels (%s)\n  seconds: sample %.3f, distances %.3f, write %.3f; peak memory %.1f MB\n",
                 stats["input"]["triangles"].get<std::size_t>(), ls["active_voxels"].get<std::size_t>(),
                 ls["inside_voxels"].get<std::size_t>(), ls["uncertain_sign_voxels"].get<std::size_t>(),
                 ls["voxel_size"].get<double>(), args.band, args.output.c_str(), stats["seconds"]["sample"].get<double>(),
                 stats["seconds"]["distances"].get<double>(), stats["seconds"]["write"].get<double>(),
                 stats["peak_memory_mb"].get<double>());
  }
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
      octomesh::parse_requirements(args.require, !args.reference.empty(), args.settings.cell > 0);
  octomesh::ReadOptions keep;
  keep.keep_all = true;  // degenerate and duplicate faces are findings, not noise
  const octomesh::ReadResult mesh = octomesh::read_mesh(args.mesh, keep);
  std::optional<octomesh::ReadResult> reference;
  // A CAD reference: distances against its exact B-rep, guided by a fine tessellation (a
  // twentieth of the cell, or 1/4000 of the diagonal without a cell).
  std::optional<octomesh::CadModel> cad;
  std::optional<octomesh::Tessellation> tessellation;
  std::optional<octomesh::CadSurface> exact;
  if (!args.reference.empty() && octomesh::is_cad_path(args.reference)) {
    cad = octomesh::CadModel::read(args.reference);
    octomesh::TessellationOptions to;
    to.deflection = args.settings.cell > 0 ? args.settings.cell / 20 : cad->bounds().diagonal() / 4000;
    tessellation = cad->tessellate(to);
    reference.emplace();
    reference->mesh = tessellation->mesh;
    exact.emplace(*cad, *tessellation);
  } else if (!args.reference.empty()) {
    reference = octomesh::read_mesh(args.reference);
  }
  octomesh::CheckSettings settings = args.settings;
  settings.self_intersections = !args.no_self_intersections;
  if (exact) settings.exact = &*exact;
  Json report = octomesh::check_report(mesh.mesh, reference ? &reference->mesh : nullptr, settings);
  report["mesh"]["file"] = args.mesh;
  if (reference) report["distance"]["reference"] = args.reference;
  const bool passed = octomesh::evaluate_requirements(report, requirements);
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
                octomesh::summary(report).c_str());
  return passed ? ok : requirement_failed;
}

}  // namespace

// glibc serves blocks above its mmap threshold (128 KB, growing to at most 32 MB) with fresh
// mappings and unmaps them on free, and gives the top of the heap back above 128 KB: each of
// the many large, short-lived vectors of a run (per-block crossings, per-slab cells, the
// octree's levels per refinement round) then pays its page faults again. Keeping blocks up
// to 32 MB on the heap and the freed heap mapped removes most of them (fandisk N = 1024:
// page faults 12% of the run; bench/RESULTS.md has the before/after figures).
namespace {

/// The options of a mesh run (all but the input and the output), on `mesh` and on `plan`.
void add_mesh_options(CLI::App* cmd, MeshArgs& m) {
  auto* res = cmd->add_option("--resolution", m.options.frame.resolution, "cells along the longest side")
                  ->capture_default_str()
                  ->check(CLI::Range(1, 1 << 20));
  auto* vox = cmd->add_option("--voxel-size", m.options.frame.voxel_size, "cell size (instead of --resolution)")
                  ->check(CLI::PositiveNumber);
  auto* lines = cmd->add_option("--mesh-lines", m.mesh_lines, "JSON file with x, y, z arrays of grid planes");
  res->excludes(vox);
  lines->excludes(res)->excludes(vox);
  cmd->add_option("--method", m.method,
                   "dc (dual contouring: sharp edges), dmc (dual marching cubes: sharp edges and thin walls) or mc "
                   "(marching cubes, uniform)")
      ->capture_default_str()
      ->check(CLI::IsMember({"dc", "dmc", "mc"}));
  cmd->add_option("--threads", m.options.threads, "worker threads (0: all cores)")->check(CLI::NonNegativeNumber);
  cmd->add_option("--memory-limit", m.memory_limit_gb,
                   "GB the run may use (default: 80% of physical memory); a run predicted to need more stops first "
                   "(exit 5)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--sign", m.options.sampling.sign,
                   "inside/outside of grid vertices (inside where the winding number is >= 1/2): crossings (along "
                   "the grid lines; lines that do not pair up vote), winding (generalized winding number), auto "
                   "(crossings, and the winding number where a line's crossings do not pair up)")
      ->transform(CLI::CheckedTransformer(sign_methods))
      ->default_str("auto");
  cmd->add_option("--eigen-threshold", m.options.octree.qef.eigen_threshold, "QEF: relative eigenvalue cut-off")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1.0));
  auto* depth = cmd->add_option("--max-depth", m.options.max_depth, "octree depth: a grid of 2^D cells per axis (instead of --resolution)")
                    ->check(CLI::Range(2, 19));
  depth->excludes(res)->excludes(vox)->excludes(lines);
  cmd->add_option("--min-depth", m.options.octree.min_depth, "octree levels above this are always split")
      ->capture_default_str()
      ->check(CLI::Range(0, 19));
  cmd->add_option("--angle", m.options.octree.angle, "split while crossing normals diverge more than this (degrees) ...")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 180.0));
  cmd->add_option("--error", m.options.octree.error, "... and the RMS QEF residual exceeds this fraction of the domain diagonal")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--max-error", m.options.refine.max_error,
                   "dc: split coarse leaves while a triangle strays farther than this from the input (finest cells; 0: off; "
                   "top-down: the bound is --tolerance, 0 still turns it off)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--fix-intersections", m.options.fix_intersections,
                   "dc: remove self-intersecting triangles (split the coarse leaves at them, move clamped vertices)")
      ->capture_default_str();
  cmd->add_option("--rounds", m.options.rounds,
                   "dc top-down: the repair rounds on the whole tree (global), or each octree region's first, then "
                   "what crosses their boundaries (regions: runs in bricks do the first in the bricks)")
      ->transform(CLI::CheckedTransformer(std::map<std::string, octomesh::MeshOptions::Rounds>{
                      {"global", octomesh::MeshOptions::Rounds::global}, {"regions", octomesh::MeshOptions::Rounds::regions}}))
      ->default_str("global");
  cmd->add_option("--snap", m.options.dmc.snap, "dmc: a dual vertex this close to the input (in finest cells) is on it")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 0.5));
  cmd->add_option("--near", m.options.dmc.near, "dmc: a leaf's vertex this close to the input (in finest cells) is on it")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1.0));
  cmd->add_option("--max-leaf", m.options.dmc.max_leaf_cells, "dmc: widest leaf, in finest cells (0: no limit)")
      ->capture_default_str()
      ->check(CLI::IsMember({0, 1, 2, 4, 8, 16, 32, 64, 128, 256, 512, 1024}));
  cmd->add_option("--dmc-rounds", m.options.dmc.max_rounds, "dmc: rounds of splitting leaves whose dual edges disagree with the input")
      ->capture_default_str()
      ->check(CLI::Range(0, 64));
  cmd->add_option("--dmc-max-error", m.options.dmc.max_error,
                   "dmc: split the leaves of dual cells with a triangle farther than this from the input "
                   "(finest cells; 0: off)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1e6));
  cmd->add_option("--lost-distance", m.options.lost_distance,
                   "input farther than this (finest cells) from the output is reported lost (stderr, stats; 0: off)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  cmd->add_flag("!--no-fill-holes", m.options.fill_holes,
                 "open input: leave its holes to the winding number instead of closing each loop of boundary "
                 "edges with a patch of its own vertices");
  cmd->add_flag("!--no-thicken", m.options.thicken,
                 "closed input: leave walls and gaps thinner than the finest cell the fine budget allows as they "
                 "come out (walls lost or in pieces, reported; gaps filled) instead of meshing the walls thickened "
                 "and the gaps widened to about a cell");
  cmd->add_flag("--keep-fragments", m.options.keep_fragments,
                 "dc: keep the output's fragments (components at most a cell wide, every vertex within the tolerance "
                 "of the rest: tips of parts thinner than the finest cell, cut off) instead of leaving them out");
  cmd->add_flag("--uniform", m.options.uniform, "no adaptivity: dc on the uniform grid, dmc with every leaf at the grid level");
  const std::map<std::string, octomesh::MeshOptions::Build> builds{{"auto", octomesh::MeshOptions::Build::automatic},
                                                                    {"top-down", octomesh::MeshOptions::Build::top_down},
                                                                    {"bottom-up", octomesh::MeshOptions::Build::bottom_up}};
  cmd->add_option("--build", m.options.build,
                   "dc: top-down (the octree from the root, only the lines its nodes need, refined below the cell "
                   "where parts are thinner), bottom-up (from every line of the uniform grid) or auto (top-down on "
                   "closed input and on open input whose holes were patched, bottom-up on input left open)")
      ->transform(CLI::CheckedTransformer(builds))
      ->default_str("auto");
  cmd->add_option("--finest", m.options.finest,
                   "top-down: the finest cell, in cells (1/2^k): thinner parts refine down to it")
      ->capture_default_str()
      ->check(CLI::Range(1e-3, 1.0));
  cmd->add_option_function<std::string>(
          "--tolerance",
          [&m](const std::string& text) {
            cells_or_absolute("--tolerance", text, m.options.tolerance, m.options.tolerance_absolute);
          },
          "top-down and --offset: the Hausdorff distance the output may have, in cells (default 0.5), or in the "
          "model's units with the suffix 'abs' (e.g. 2e-6abs); leaves refine until the input's (the offset's) "
          "planes pass within half of it")
      ->type_name("T");
  cmd->add_option_function<std::string>(
          "--offset",
          [&m](const std::string& text) {
            cells_or_absolute("--offset", text, m.options.offset, m.options.offset_absolute);
          },
          "mesh the input's outer offset instead: every point within D of its triangles (sheets, soups, open or "
          "self-intersecting parts alike), D in cells, or in the model's units with the suffix 'abs'")
      ->type_name("D");
  cmd->add_flag("--inward", m.options.offset_inward,
                 "with --offset D: a closed solid's inner offset instead (its points farther than D from its surface)");
  cmd->add_option_function<std::string>(
          "--deflection",
          [&m](const std::string& text) {
            cells_or_absolute("--deflection", text, m.options.cad.deflection, m.options.cad.deflection_absolute);
          },
          "CAD input: the tessellation's largest distance from the B-rep, in cells (default 0.05), or in the "
          "model's units with the suffix 'abs'")
      ->type_name("D");
  cmd->add_option("--cad-angle", m.options.cad.angle,
                   "CAD input: the tessellation's largest angle between neighbouring normals, in degrees")
      ->capture_default_str()
      ->check(CLI::Range(0.5, 90.0));
  cmd->add_flag("--sources", m.options.sources,
                 "tag each output triangle with the input triangle it lies on (PLY face property source_triangle); "
                 "CAD input is always tagged with its B-rep face and body (PLY cad_face, cad_body; OBJ groups)");
  cmd->add_option("--stats", m.stats_file, "write statistics as JSON");
  cmd->add_option("--vdb", m.vdb, "also write the input's level set (narrow band of signed distances) to a .vdb file");
  cmd->add_option("--band", m.band, "with --vdb: half-width of the band, in voxels")
      ->capture_default_str()
      ->check(CLI::Range(1.0, 64.0));
  cmd->add_option("--report", m.report, "write an HTML report (and its JSON beside it); implies --check");
  cmd->add_option("--tessellation", m.tessellation,
                   "CAD input: also write the tessellation that was meshed (.obj, .ply, .stl or .off)");
  cmd->add_flag("--check", m.check, "check the output against the input (as `octomesh check`), into the statistics");
  cmd->add_option("--require", m.require, "with the check: exit 4 unless these hold (see `octomesh check --help`)")
      ->delimiter(',');
  cmd->add_flag("-v,--verbose", m.verbose, "print the full statistics");
  cmd->add_flag("-q,--quiet", m.quiet, "print nothing but errors");
  cmd->add_option("--progress", m.progress,
                   "progress on stderr: auto (a bar per stage on a terminal, a line per stage elsewhere), bar, lines, "
                   "json (one event a line) or none")
      ->capture_default_str()
      ->check(CLI::IsMember({"auto", "bar", "lines", "json", "none"}));
}

}  // namespace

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
  add_mesh_options(mesh, m);

  PlanArgs pl;
  CLI::App* plan = app.add_subcommand("plan", "plan a run in bricks: the octree nodes at a level that the bricks build "
                                              "(any process or machine), then `octomesh stitch` joins them");
  add_plan_options(plan, pl);
  // What `brick` and `stitch` share: the plan, the threads and quiet.
  auto step_options = [](CLI::App* cmd, BrickArgs& b) {
    cmd->add_option("plan", b.plan, "the plan (JSON) from `octomesh plan`")->required();
    cmd->add_option("--threads", b.threads, "worker threads (0: all cores; default: the plan's)")
        ->check(CLI::NonNegativeNumber);
    cmd->add_flag("-q,--quiet", b.quiet, "print nothing but errors");
  };
  BrickArgs br;
  CLI::App* brick = app.add_subcommand("brick", "build one brick of a plan: its part of the octree, beside the plan");
  step_options(brick, br);
  brick->add_option("--id", br.id, "the brick (0 to the plan's count - 1)")->required();
  BrickArgs st;
  CLI::App* stitch = app.add_subcommand("stitch", "join a plan's bricks into the mesh `octomesh mesh` makes with the "
                                                  "plan's options (the same bytes)");
  step_options(stitch, st);
  stitch->add_option("-o,--output", st.output, "output mesh (.obj, .ply, .stl, .off)")->required();
  stitch->add_option("--stats", st.stats_file, "write statistics as JSON (default: the plan's --stats, if any)");

  CheckArgs c;
  CLI::App* check = app.add_subcommand("check", "check a mesh (any triangle soup): topology, self-intersections, "
                                                 "triangle quality, and distances to a reference");
  check->add_option("mesh", c.mesh, "mesh to check (STL, OBJ, PLY, OFF)")->required();
  check->add_option("--ref", c.reference,
                    "reference: Hausdorff, mean, feature and normal errors against it (a STEP, IGES or BREP file: "
                    "against its exact B-rep)");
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
  std::signal(SIGINT, on_interrupt);
  std::signal(SIGTERM, on_interrupt);
  try {
    if (*mesh) return run_mesh(m);
    if (*plan) {
      // The plan's arguments as given (after the subcommand's name): the bricks and the
      // stitch parse them again.
      std::vector<std::string> raw;
      int at = 1;
      while (at < argc && std::string(argv[at]) != "plan") ++at;
      for (int i = at + 1; i < argc; ++i) raw.emplace_back(argv[i]);
      return run_plan(pl, raw);
    }
    if (*brick) return run_brick(br);
    if (*stitch) return run_stitch(st);
    if (*check) return run_check(c);
    if (*report) return run_check(rep);
    if (*vdb) return run_vdb(v);
  } catch (const Error& e) {
    if (e.kind() == ErrorKind::cancelled)
      std::fprintf(stderr, "octomesh: interrupted; no output was written\n");
    else
      std::fprintf(stderr, "octomesh: %s%s\n", e.kind() == ErrorKind::internal ? "internal error: " : "", e.what());
    return octomesh::exit_code(e.kind());
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "octomesh: out of memory (an allocation failed; try --memory-limit or a lower resolution)\n");
    return octomesh::exit_code(ErrorKind::resource_limit);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "octomesh: internal error: %s\n", e.what());
    return octomesh::exit_code(ErrorKind::internal);
  }
  return usage;
}
