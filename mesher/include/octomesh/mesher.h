// The pipeline: one call from a triangle mesh (or a level set) to the output mesh and its
// statistics. This is the only place where the stages are wired together; the command
// line, the Python package, the tests and the benchmarks call it.
//
//   mesh            TriangleMesh -> cleaned, shells oriented -> frame, Embree scene ->
//                   Hermite data -> octree -> DC (refined, self-intersections removed),
//                   DMC or MC -> MeshResult (mesh and the `--stats` JSON)
//   mesh_level_set  a level set's zero crossings as the Hermite data, then the same
//   mesh_cad        a B-rep (STEP, IGES, BREP): tessellated at a deflection tied to the
//                   cell, then as mesh, each output triangle tagged with its B-rep face
//   level_set       the input's narrow band of exact signed distances (OpenVDB)
//   check_report    the `octomesh check` report of any mesh, with distances to a reference
//
// Errors: octomesh::Error (error.h) with its kind; invalid options are found before any
// work. Progress and cancellation: RunHooks.
#pragma once

#include <array>
#include <cstdint>
#include <cstddef>
#include <functional>
#include <iosfwd>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "octomesh/cad.h"
#include "octomesh/contour.h"
#include "octomesh/error.h"
#include "octomesh/mesh.h"
#include "octomesh/octree.h"
#include "octomesh/vdb.h"
#include "octomesh/verify.h"

namespace octomesh {

using Json = nlohmann::ordered_json;

enum class Method { dc, dmc, mc };
/// "dc", "dmc", "mc".
const char* method_name(Method m);

/// Every option of a run. The modules' own option structs, one copy each (the QEF's are
/// octree.qef); the defaults are the command line's.
struct MeshOptions {
  Method method = Method::dc;
  /// Cells along the longest side (resolution), or the cell size (voxel_size > 0); padding
  /// empty cells on every side.
  FrameOptions frame;
  /// A non-uniform rectilinear grid instead (all three non-empty): strictly increasing
  /// plane coordinates enclosing the model with a cell to spare.
  std::array<std::vector<double>, 3> mesh_lines;
  /// > 0: the octree's depth; the grid then has 2^max_depth cells per axis.
  int max_depth = 0;
  /// No adaptivity: DC on the uniform grid, DMC with every leaf at the grid level.
  bool uniform = false;
  /// How adaptive DC builds its octree: top-down from the root, casting only the lines its
  /// nodes need and refining below the cell where the surface is thinner; or bottom-up from
  /// every line of the uniform grid (the build before it). automatic: top-down on closed
  /// input (and on open input whose holes fill_holes closed), bottom-up on input left open
  /// (top-down there, with the winding number's signs, is not yet reliable: CGAL's
  /// elephant-with-holes breaks). top_down forces it on open input too. DMC, uniform runs, mesh lines and level sets always use the bottom-up build.
  enum class Build { automatic, top_down, bottom_up } build = Build::automatic;
  /// Top-down: the finest cell, in cells (rounded down to 1/2^k): parts thinner than a
  /// cell refine down to it; what is thinner still is reported lost.
  double finest = 1.0 / 16;
  /// Top-down: the Hausdorff distance the output may have, in cells (tolerance_absolute > 0:
  /// in the model's units instead). A node is a leaf once every input piece's plane passes
  /// within half of it of the leaf's vertex, and the contouring's rounds split leaves whose
  /// triangles stray farther than it (refine.max_error = 0 turns those off). An offset's
  /// leaves follow it too (the offset's tangent planes within half of it). The
  /// bottom-up build of a mesh keeps its own rule (octree.angle, octree.error,
  /// refine.max_error).
  double tolerance = 0.5;
  double tolerance_absolute = 0;
  /// Open input: close each simple loop of boundary edges with a patch of the input's own
  /// vertices (CGAL's hole filling) and mesh the closed solid; only what stays open (loops
  /// through shared vertices, sheets, loops no patch fits) is closed by the winding number.
  /// The checks still measure against the input as it was.
  bool fill_holes = true;
  /// Top-down DC on closed input: where the octree cannot show what a leaf holds (a wall
  /// or plate thinner than the finest cell, or than the fine budget lets it refine to, or
  /// a slot or crack as thin: Octree::unresolved_triangles), the tree is built again with
  /// the thin parts' triangles' outer offset at half a cell joined to the solid and the
  /// points within half a cell of the thin gaps' walls taken out (Thickening), so a part
  /// comes out as a slab and a gap as a slot about a cell across, within half a cell of
  /// the input, instead of lost, in pieces or filled. Reported in the stats ("thickening")
  /// and on stderr. Not in runs in bricks yet.
  bool thicken = true;
  /// Adaptive DC from a mesh: keep the output's fragments (detail::drop_fragments) rather
  /// than leave them out. A fragment is a component at most a cell wide whose every vertex
  /// lies within the tolerance of the rest of the output: the tip of a part thinner than
  /// the finest cell (a wedge's edge, a finger), cut off where a grid corner fell inside
  /// it. Those left out are counted in the stats (output.fragments_dropped).
  bool keep_fragments = false;
  SamplingOptions sampling;
  OctreeOptions octree;
  DcRefineOptions refine;  ///< refine.intersections is set by the pipeline (fix_intersections)
  bool fix_intersections = true;
  /// The top-down build's repair rounds: on the whole tree (global, the fastest in one
  /// process), or in two passes (regions): each octree region's own triangles (the nodes
  /// at octree_brick_levels), then only what crosses or touches a region's boundary
  /// (RoundsSeed). Runs in bricks do the first pass in the bricks and the stitch only the
  /// second; the mesh differs between the two (each is the same in one process and in
  /// bricks).
  enum class Rounds { global, regions } rounds = Rounds::global;
  DmcOptions dmc;
  /// Bytes the run may use (0: 80% of physical memory or of the cgroup's limit); a run
  /// predicted to need more stops with ErrorKind::resource_limit before the work.
  double memory_limit = 0;
  /// Worker threads (0: all cores); the output is the same for any count.
  int threads = 0;
  /// Also check the output against the input (the check report goes to stats["check"]).
  bool check = false;
  /// In finest cells: input farther than this from the output is reported as lost
  /// (stats["coverage"]: how many places, how far; the CLI warns on stderr): parts thinner
  /// than a cell that the grid did not see, walls the contouring dropped. 0: not checked.
  double lost_distance = 1;
  /// > 0: also make the input's level set with this half-width in voxels (MeshResult::level_set).
  double level_set_band = 0;
  /// Tag every output triangle with the input triangle it lies on (MeshResult::source_triangle:
  /// the input triangle nearest to its centroid, an Embree point query). Always on for CAD input.
  bool sources = false;
  /// > 0: mesh the outer offset of the input instead (the points within this distance of
  /// any of its triangles, whatever they are: sheets, soups, open or self-intersecting
  /// parts), in cells; offset_absolute > 0: in the model's units instead. Adaptive DC only.
  double offset = 0;
  double offset_absolute = 0;
  /// With offset: the inner offset of a closed solid instead (its points farther than the
  /// distance from its surface; parts thinner than twice the distance vanish).
  bool offset_inward = false;
  /// CAD input (mesh_cad): the tessellation that stands in for the B-rep.
  struct Cad {
    /// Largest distance of a tessellation triangle from its face, in cells (deflection_absolute
    /// > 0: in the model's coordinates instead): well inside the mesher's own tolerance, so
    /// the tessellation adds little to the output's error.
    double deflection = 0.05;
    double deflection_absolute = 0;
    /// Largest angle between neighbouring tessellation normals, in degrees.
    double angle = 20;
  } cad;
};

/// Throws Error(invalid_options) naming the first option that is out of range or not finite.
void validate(const MeshOptions& options);

/// What a run reports as it goes. `progress(stage, done, total)` is called from the
/// calling thread of mesh() or from a worker thread, never from two at once; a stage
/// starts with done = 0 and ends with done = total. `cancelled()` is polled at least a few
/// times a second; once it returns true the run stops with Error(cancelled) and returns
/// nothing. Either may be empty.
struct RunHooks {
  std::function<void(std::string_view stage, std::size_t done, std::size_t total)> progress;
  std::function<bool()> cancelled;
};

struct MeshResult {
  TriangleMesh mesh;
  /// The `--stats` JSON: input, grid, sampling, octree, output, seconds, memory (and
  /// check, vdb, dmc where they ran). The caller adds file names.
  Json stats;
  double cell = 0;                    ///< the cell of the target resolution (the grid spacing of bottom-up runs)
  std::optional<LevelSet> level_set;  ///< with MeshOptions::level_set_band > 0
  /// Where each output triangle came from (MeshOptions::sources, CAD input): the index of
  /// its input triangle (the input as given, before degenerate faces were dropped), or
  /// no_source where it is nearest to a patch that closed a hole.
  std::vector<std::uint32_t> source_triangle;
  /// CAD input: the B-rep face and body (CadModel's indices) of each output triangle.
  std::vector<std::uint32_t> source_face, source_body;
  /// CAD input: the tessellation that was meshed (and that the checks measured against).
  std::optional<TriangleMesh> tessellation;
  static constexpr std::uint32_t no_source = 0xFFFFFFFFu;
};

/// Meshes a triangle soup: degenerate and duplicate triangles dropped, shells oriented,
/// then the run the options describe. Throws Error: invalid_input (no triangle, or a
/// surface that encloses no solid), invalid_options, resource_limit, cancelled, internal.
MeshResult mesh(const TriangleMesh& input, const MeshOptions& options = {}, const RunHooks& hooks = {});
/// The same, taking the caller's mesh over instead of copying it (31 MB on 1.3M
/// triangles); `input` is left in a valid but unspecified state (an offset reads it as it
/// is).
MeshResult mesh(TriangleMesh&& input, const MeshOptions& options = {}, const RunHooks& hooks = {});

/// This process's memory (MiB): resident now, and its peak since this program started
/// (/proc's VmHWM: getrusage's ru_maxrss would start at what a parent held when it forked).
double resident_memory_mb();
double peak_memory_mb();

// ---- Runs in bricks: plan -> brick -> stitch, each step in any process ----
//
// The top-down octree decides each node from its own box, so its build can be cut at an
// octree level (at most 3, where its fine budget's regions are) into bricks, the nodes
// there that may hold surface; each brick's subtree is built on its own (any process, any
// machine) and the parts are joined into the tree one process builds. Everything after
// the build (the contouring, its repair rounds, the local repair, the checks) runs once,
// in the stitch. The plan and the stitch read the input; every step runs with the same
// options. A brick reads only the input as the plan prepared it (BrickInput) and keeps
// its share of it: the triangles whose bounds meet the three slabs through its box (every
// grid line a brick casts runs in them, from end to end, so its signs and crossings are
// the one process's).

/// The input as a run samples it: cleaned, oriented, its holes closed (what every brick
/// takes its share of), with the bounds of the whole.
struct BrickInput {
  TriangleMesh solid;
  Bounds bounds;
  /// Boundary edges left open: signs from the winding number, which needs all of the
  /// input (a brick then keeps all of it).
  bool open = false;
  /// Whether `solid` is the input itself as the run cleaned and oriented it (no patch
  /// closed a hole, no open sheet was left out): then it is also what the run's checks
  /// measure against, and the stitch can take it for the input (stitch_bricks from a
  /// BrickInput, without reading and preparing the input again).
  bool is_input = false;
  /// The run's stats of its input (the stats' "input" section), as the plan found them.
  Json input_stats;
  /// Set by read_brick_share: `solid` is already the share of a brick whose box (grown
  /// by what its steps look at beyond it) is this one; mesh_brick does not cut it again
  /// where its brick's box is the same. Not part of brick_input_bytes.
  std::optional<Bounds> share_box;
  /// With share_box: the prepared input's index of each of the share's triangles (empty
  /// where the share is all of it). Not part of brick_input_bytes.
  std::vector<std::uint32_t> share_triangles;
};
/// BrickInput as bytes (host byte order, for the machines of one cluster), and back
/// (from bytes where they lie: a mapped file, a Python bytes object); read_brick_input
/// throws Error(invalid_input) on bytes that are not one.
std::string brick_input_bytes(const BrickInput& input);
BrickInput read_brick_input(std::string_view bytes);
/// The same, keeping only a brick's share (brick_share), taken from the bytes where they
/// lie (a mapped file, a Python bytes object): the share is all it holds beyond them.
/// `passed(offset, length)`, where given, is told of each range of the bytes it has read
/// for the last time (the triangles, a block at a time: a mapping's pages can go).
BrickInput read_brick_share(std::string_view bytes, const MeshOptions& options, int level, std::uint64_t code,
                            const std::function<void(std::size_t, std::size_t)>& passed = {});

/// The bricks of a run (octree codes at `level`, in code order), and with `prepared` the
/// input every brick takes its share of. Throws Error: invalid_options for a level out of
/// range or a run that does not build its octree top-down (DMC, uniform, mesh lines, level
/// sets, offsets, open input left to the bottom-up build).
std::vector<std::uint64_t> plan_bricks(const TriangleMesh& input, const MeshOptions& options, int level,
                                       const RunHooks& hooks = {}, BrickInput* prepared = nullptr);
/// The triangles of `input` a brick keeps (its share, in their order, with the vertices
/// they use), for options as plan_bricks was given; with `triangles` their indices in
/// `input` (left empty where the share is all of it).
TriangleMesh brick_share(const BrickInput& input, const MeshOptions& options, int level, std::uint64_t code,
                         std::vector<std::uint32_t>* triangles = nullptr);
/// What the plan knows of a brick before it runs: the triangles of its share, and the
/// bytes the brick takes before its tree (the prepared input as read, its share with the
/// share's BVH, the frame's planes; beyond the process's own). The tree is not predicted:
/// each of its levels is checked against the memory limit before it is built, as in one
/// process; mesh_brick checks its share's bytes before it takes them.
struct BrickShare {
  std::size_t triangles = 0;
  double bytes = 0;
};
/// The grid every step of the run samples (the top-down build's, 2^finest finer than
/// the cell); its octree's depth is octree_depth(frame).
Frame brick_frame(const BrickInput& input, const MeshOptions& options);
/// Each brick's share, in one pass over the input.
std::vector<BrickShare> brick_shares(const BrickInput& input, const MeshOptions& options, int level,
                                     const std::vector<std::uint64_t>& codes);
/// One brick's part of the octree (bytes for stitch_bricks), from its share of the
/// prepared input (taken over: the rest is freed before the brick's BVH is built).
std::string mesh_brick(BrickInput input, const MeshOptions& options, int level, std::uint64_t code,
                       const RunHooks& hooks = {});
/// The result of mesh(input, options) from the parts of every brick plan_bricks named:
/// the same mesh, to the byte (the stats' sampling counts are the stitch's own). Throws
/// Error(invalid_input) when a part is missing, repeated, malformed or of another run.
/// The same from the prepared input (read_brick_input) where it is the input
/// (BrickInput::is_input): the same mesh and stats. Throws Error(invalid_options) where it
/// is not, or where the run tags its triangles' sources (MeshOptions::sources: they name
/// the input's triangles as given, which the prepared input does not keep).
MeshResult stitch_bricks(BrickInput prepared, const MeshOptions& options, int level, std::vector<std::string> parts,
                         const RunHooks& hooks = {});
MeshResult stitch_bricks(const TriangleMesh& input, const MeshOptions& options, int level,
                         std::vector<std::string> parts, const RunHooks& hooks = {});

namespace detail {
/// Which step of a run in bricks mesh_top_down takes (internal).
struct BrickStep {
  enum class Step { plan, brick, stitch } step = Step::plan;
  int level = 0;
  std::uint64_t code = 0;
  std::vector<std::uint64_t> bricks;  // plan's result
  BrickInput* prepared = nullptr;     // plan's result, when asked for
  std::string part;                   // brick's result
  std::vector<std::string> parts;     // stitch's input
  // brick's: the prepared input's index of each triangle of its share (empty: all of it)
  const std::vector<std::uint32_t>* share_triangles = nullptr;
};
}  // namespace detail

/// The options of repair_surface with verify/'s exact tests (CGAL): intersecting pairs of
/// triangles and collinear corners. What the mesher repairs DMC and DC with.
RepairOptions exact_repair_options();

/// Meshes a B-rep (CadModel, cad/): tessellated (stage "tessellate") at options.cad's
/// deflection, then meshed as mesh() meshes a soup, every output triangle tagged with its
/// B-rep face and body (source_face, source_body; stats "input.cad" and "sources").
/// Throws as mesh() does; InputError when the tessellation fails.
MeshResult mesh_cad(const CadModel& model, const MeshOptions& options = {}, const RunHooks& hooks = {});

/// Meshes the zero level of a level set (its zero crossings are the Hermite data; DMC
/// meshes its zero surface at voxel resolution again). The grid is the level set's own:
/// frame, mesh_lines, max_depth and level_set_band must be left at their defaults.
MeshResult mesh_level_set(const LevelSet& level_set, const MeshOptions& options = {}, const RunHooks& hooks = {});

struct LevelSetResult {
  LevelSet level_set;
  Json stats;  ///< input, level_set, vertex_signs, grid, seconds, peak memory
};
/// The input's narrow band of exact signed distances on the grid `octomesh mesh` would
/// use (options.frame, options.sampling.sign, options.memory_limit, options.threads), signed
/// by the mesher's own inside/outside rule.
LevelSetResult level_set(const TriangleMesh& input, const MeshOptions& options, const LevelSetOptions& band,
                         const RunHooks& hooks = {});

// ---- Checks (CGAL, in verify/): the report of `octomesh check` ----

struct CheckSettings {
  double cell = 0;            ///< finest cell size: distances also in cells (0: unknown)
  double accuracy = 0;        ///< distance sample spacing (0: cell / 4, or diagonal / 2000)
  double feature_angle = 30;  ///< reference edges sharper than this are features
  bool self_intersections = true;
  /// The exact surface the reference tessellates (CAD input: a CadSurface): distances,
  /// the reference's samples and its sharp edges are then taken from it.
  const ExactSurface* exact = nullptr;
};

/// The report of a mesh (topology after welding vertices by position, self-intersections,
/// angles), with distances to the reference when there is one.
Json check_report(const TriangleMesh& mesh, const TriangleMesh* reference, const CheckSettings& settings);

/// One parsed `--require` item: a verdict ("closed") or a comparison ("hausdorff_cells<=1").
struct Requirement {
  std::string text;
  std::string pointer;  ///< JSON pointer into the report
  std::string op;       ///< empty for verdicts, else <=, <, >=, >, ==
  double value = 0;
  bool needs_reference = false, needs_cell = false;
};

/// Parses a comma-separated list; throws Error(invalid_options) naming the bad item and
/// the names it knows.
std::vector<Requirement> parse_requirements(const std::vector<std::string>& items, bool have_reference,
                                            bool have_cell);

/// Adds "requirements" (each with its verdict and value) and "passed" to the report;
/// returns whether every requirement holds.
bool evaluate_requirements(Json& report, const std::vector<Requirement>& requirements);

/// A short human-readable summary of the report.
std::string summary(const Json& report);

}  // namespace octomesh
