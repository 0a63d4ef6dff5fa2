// The pipeline call (mesher/): the same mesh as the stages wired by hand, progress for
// every stage, cancellation, options and input refused before any work.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <numbers>
#include <map>
#include <mutex>
#include <thread>

#include "box_checks.h"
#include "mesh_checks.h"
#include "octomesh/check.h"
#include "octomesh/mesher.h"
#include "octomesh/solid.h"
#include "octomesh/verify.h"
#include "shapes.h"

namespace octomesh {
namespace {

/// What the default run meshes a model from at resolution n, wired by hand: a frame 16
/// times finer than the cell (padding 16), the input oriented, its scene and the lazy
/// Hermite data over it.
struct TopDownInput {
  TopDownInput(const TriangleMesh& model, int n)
      : frame(frame_for(model, n)), oriented(oriented_copy(model)), scene(oriented, frame.centre()), lazy(scene, frame) {}
  static Frame frame_for(const TriangleMesh& model, int n) {
    const Bounds b = bounds_of(model);
    FrameOptions fine;
    fine.voxel_size = b.longest_side() / n / 16;
    fine.padding = 16;
    return Frame::uniform(b, fine);
  }
  static TriangleMesh oriented_copy(TriangleMesh m) {
    orient_shells(m);
    return m;
  }
  const Frame frame;
  const TriangleMesh oriented;
  const Scene scene;
  const LazyHermite lazy;
};

TEST(Mesher, MatchesTheStagesWiredByHand) {
  // The default run is adaptive DC, refined to half a cell, self-intersections removed,
  // on an octree built top-down over a grid 16 times finer than the cell.
  const TriangleMesh bracket = test::model("bracket.stl");
  MeshOptions o;
  o.frame.resolution = 64;
  const MeshResult r = mesh(bracket, o);
  DcRefineOptions refine;
  refine.intersections = [](const TriangleMesh& m, const std::vector<std::uint8_t>& only) {
    return self_intersecting_pairs(m, &only);
  };
  {
    const double h = bounds_of(bracket).longest_side() / 64;
    const TopDownInput in(bracket, 64);
    const Frame& frame = in.frame;
    const Scene& scene = in.scene;
    const LazyHermite& lazy = in.lazy;
    OctreeOptions oo;
    oo.fine_levels = 4;
    Octree tree = build_octree(lazy, oo);
    const TriangleMesh by_hand = refined_dual_contour(tree, lazy, scene, oo, refine);
    EXPECT_EQ(r.mesh.xyz, by_hand.xyz);
    EXPECT_EQ(r.mesh.tri, by_hand.tri);
    EXPECT_EQ(r.cell, h);
    EXPECT_EQ(r.stats["output"]["triangles"].get<std::size_t>(), by_hand.triangle_count());
    EXPECT_EQ(r.stats["grid"]["cells"][0].get<std::uint32_t>(), frame.cells(0));
    EXPECT_EQ(r.stats["octree"]["build"]["method"].get<std::string>(), "top-down");
    EXPECT_TRUE(test::topology(r.mesh).closed_manifold());
  }
  // The bottom-up build from the uniform grid of lines.
  o.build = MeshOptions::Build::bottom_up;
  const MeshResult u = mesh(bracket, o);
  test::Sampled s = test::sample(bracket, FrameOptions{64, 0, 1});
  Octree tree = build_octree(s.grid, {});
  const TriangleMesh by_hand = refined_dual_contour(tree, s.grid, *s.scene, {}, refine);
  EXPECT_EQ(u.mesh.xyz, by_hand.xyz);
  EXPECT_EQ(u.mesh.tri, by_hand.tri);
  EXPECT_EQ(u.cell, s.frame.min_spacing());
  EXPECT_EQ(u.stats["grid"]["cells"][0].get<std::uint32_t>(), s.frame.cells(0));
  EXPECT_TRUE(test::topology(u.mesh).closed_manifold());
}

TEST(Mesher, RepairRoundsUpdateTheQuadsAsAFullContouringWould) {
  // Each round of the refinement contours only where leaves split; check_updates compares
  // that with a full contouring of every round's tree. Both builds, on models whose rounds
  // split leaves (the bracket at 64, the rocket at 128).
  DcRefineOptions refine;
  refine.intersections = [](const TriangleMesh& m, const std::vector<std::uint8_t>& only) {
    return self_intersecting_pairs(m, &only);
  };
  DcRefineOptions checked = refine;
  checked.check_updates = true;
  for (const auto& [name, n] : {std::pair<const char*, int>{"bracket.stl", 64}, {"rocket.stl", 128}}) {
    SCOPED_TRACE(name);
    const TriangleMesh model = test::model(name);
    const TopDownInput in(model, n);
    const Scene& scene = in.scene;
    const LazyHermite& lazy = in.lazy;
    OctreeOptions oo;
    oo.fine_levels = 4;
    Octree tree = build_octree(lazy, oo), again = build_octree(lazy, oo);
    DcRefineStats rs;
    const TriangleMesh updated = refined_dual_contour(tree, lazy, scene, oo, refine, nullptr, &rs);
    TriangleMesh full;
    EXPECT_NO_THROW(full = refined_dual_contour(again, lazy, scene, oo, checked));
    EXPECT_GE(rs.rounds, 1);
    EXPECT_GT(rs.split_leaves, 0u);
    EXPECT_EQ(updated.xyz, full.xyz);
    EXPECT_EQ(updated.tri, full.tri);

    test::Sampled s = test::sample(model, FrameOptions{n, 0, 1});
    Octree up = build_octree(s.grid, {}), up_again = build_octree(s.grid, {});
    DcRefineStats us;
    const TriangleMesh up_updated = refined_dual_contour(up, s.grid, *s.scene, {}, refine, nullptr, &us);
    TriangleMesh up_full;
    EXPECT_NO_THROW(up_full = refined_dual_contour(up_again, s.grid, *s.scene, {}, checked));
    EXPECT_GE(us.rounds, 1);
    EXPECT_GT(us.split_leaves, 0u);
    EXPECT_EQ(up_updated.tri, up_full.tri);
    EXPECT_TRUE(test::topology(updated).closed_manifold());
  }
}

TEST(Mesher, ReportsEveryStageInOrderFromZeroToTotal) {
  std::vector<std::string> stages;
  std::map<std::string, std::pair<std::size_t, std::size_t>> last;
  bool monotone = true;
  std::mutex m;
  int concurrent = 0, most = 0;
  RunHooks hooks;
  hooks.progress = [&](std::string_view stage, std::size_t done, std::size_t total) {
    std::lock_guard lock(m);  // the pipeline promises one call at a time; count overlaps
    most = std::max(most, ++concurrent);
    const std::string name(stage);
    if (stages.empty() || stages.back() != name) {
      stages.push_back(name);
      EXPECT_EQ(done, 0u) << name;
    } else if (done < last[name].first) {
      monotone = false;
    }
    EXPECT_LE(done, total) << name;
    last[name] = {done, total};
    --concurrent;
  };
  // Cancellation is polled inside the long loops too, not only between stages.
  std::map<std::string, int> polls;
  hooks.cancelled = [&] {
    std::lock_guard lock(m);
    ++polls[stages.empty() ? std::string() : stages.back()];
    return false;
  };
  // The top-down build casts lines as its nodes ask: no sampling stage of its own.
  for (const auto build : {MeshOptions::Build::top_down, MeshOptions::Build::bottom_up}) {
    const bool top_down = build == MeshOptions::Build::top_down;
    stages.clear();
    last.clear();
    polls.clear();
    MeshOptions o;
    o.frame.resolution = 48;
    o.check = true;
    o.build = build;
    const MeshResult r = mesh(test::model("rocket.stl"), o, hooks);
    const std::vector<std::string> expected =
        top_down ? std::vector<std::string>{"prepare", "bvh", "octree", "contour", "coverage", "check"}
                 : std::vector<std::string>{"prepare", "bvh", "sample", "octree", "contour", "coverage", "check"};
    EXPECT_EQ(stages, expected);
    EXPECT_TRUE(monotone);
    EXPECT_EQ(most, 1);
    for (const auto& [name, dt] : last) EXPECT_EQ(dt.first, dt.second) << name << " did not end at its total";
    for (const std::string& s : expected) EXPECT_TRUE(r.stats["seconds"].contains(s)) << s;
    // Beyond the one poll at each stage's start: once per block of lines, per subtree or
    // level, per round.
    if (!top_down) EXPECT_GT(polls["sample"], 3);
    EXPECT_GT(polls["octree"], 3);
    EXPECT_GT(polls["contour"], 1);
    EXPECT_TRUE(r.stats["check"]["mesh"]["manifold"].get<bool>());
  }
}

TEST(Mesher, CancelStopsTheRunWithTheCancelledKind) {
  for (const char* at : {"prepare", "sample", "octree", "contour"}) {
    std::atomic<bool> cancel{false};
    std::string stage_at_stop;
    RunHooks hooks;
    hooks.progress = [&](std::string_view stage, std::size_t, std::size_t) {
      if (stage == at) cancel = true;
      stage_at_stop = stage;
    };
    hooks.cancelled = [&] { return cancel.load(); };
    MeshOptions o;
    o.frame.resolution = 96;
    if (std::string(at) == "sample") o.build = MeshOptions::Build::bottom_up;  // the stage of that build
    try {
      mesh(test::model("bracket.stl"), o, hooks);
      ADD_FAILURE() << "not cancelled at " << at;
    } catch (const Error& e) {
      EXPECT_EQ(e.kind(), ErrorKind::cancelled) << e.what();
      EXPECT_EQ(stage_at_stop, at);  // stopped in the stage where it was asked to
    }
  }
}

TEST(Mesher, InvalidOptionsAreRefusedBeforeAnyWork) {
  const TriangleMesh cube = test::make_box({0, 0, 0}, {1, 1, 1});
  auto kind_of = [&](const MeshOptions& o) {
    bool started = false;
    RunHooks hooks;
    hooks.progress = [&](std::string_view, std::size_t, std::size_t) { started = true; };
    try {
      mesh(cube, o, hooks);
    } catch (const Error& e) {
      EXPECT_FALSE(started) << e.what();
      return e.kind();
    }
    return ErrorKind::internal;
  };
  MeshOptions o;
  o.octree.error = std::nan("");
  EXPECT_EQ(kind_of(o), ErrorKind::invalid_options);
  o = {};
  o.octree.angle = -1;
  EXPECT_EQ(kind_of(o), ErrorKind::invalid_options);
  o = {};
  o.refine.max_error = INFINITY;
  EXPECT_EQ(kind_of(o), ErrorKind::invalid_options);
  o = {};
  o.dmc.max_leaf_cells = 3;
  EXPECT_EQ(kind_of(o), ErrorKind::invalid_options);
  o = {};
  o.frame.resolution = 0;
  EXPECT_EQ(kind_of(o), ErrorKind::invalid_options);
  o = {};
  o.mesh_lines[0] = {0, 1};
  EXPECT_EQ(kind_of(o), ErrorKind::invalid_options);  // y and z missing
  try {
    validate(MeshOptions{});
  } catch (const Error& e) {
    ADD_FAILURE() << "the defaults are invalid: " << e.what();
  }
}

TEST(Mesher, InvalidInputNamesWhatIsWrong) {
  auto message_of = [](const TriangleMesh& m) {
    try {
      mesh(m, {});
    } catch (const Error& e) {
      EXPECT_EQ(e.kind(), ErrorKind::invalid_input) << e.what();
      return std::string(e.what());
    }
    return std::string("no error");
  };
  TriangleMesh bad = test::make_box({0, 0, 0}, {1, 1, 1});
  bad.tri[4] = 8;  // past the 8 vertices
  EXPECT_NE(message_of(bad).find("triangle 1 uses vertex 8 of 8"), std::string::npos) << message_of(bad);
  bad = test::make_box({0, 0, 0}, {1, 1, 1});
  bad.xyz[5] = std::nan("");
  EXPECT_NE(message_of(bad).find("vertex 1"), std::string::npos);
  EXPECT_NE(message_of(TriangleMesh{}).find("no triangles"), std::string::npos);
  TriangleMesh plane;  // one square: bounds no solid
  plane.xyz = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0};
  plane.tri = {0, 1, 2, 0, 2, 3};
  EXPECT_NE(message_of(plane).find("encloses no solid"), std::string::npos);
}

TEST(Mesher, TwoRunsAtOnceGiveTheBytesOfOne) {
  MeshOptions o;
  o.frame.resolution = 64;
  const TriangleMesh rocket = test::model("rocket.stl");
  const MeshResult alone = mesh(rocket, o);
  MeshResult a, b;
  MeshOptions two = o;
  two.threads = 1;
  std::thread ta([&] { a = mesh(rocket, o); });
  std::thread tb([&] { b = mesh(rocket, two); });
  ta.join();
  tb.join();
  for (const MeshResult* r : {&a, &b}) {
    EXPECT_EQ(r->mesh.xyz, alone.mesh.xyz);
    EXPECT_EQ(r->mesh.tri, alone.mesh.tri);
  }
}

TEST(Mesher, LevelSetRoundTripMeshesClosed) {
  const TriangleMesh sphere = test::make_sphere({0, 0, 0}, 1.0);
  MeshOptions o;
  o.frame.resolution = 32;
  const LevelSetResult ls = level_set(sphere, o, {});
  EXPECT_GT(ls.stats["level_set"]["active_voxels"].get<std::size_t>(), 0u);
  MeshOptions back;
  const MeshResult r = mesh_level_set(ls.level_set, back);
  EXPECT_TRUE(test::topology(r.mesh).closed_manifold());
  back.frame.voxel_size = 0.1;  // the level set has its own voxels
  EXPECT_THROW(mesh_level_set(ls.level_set, back), Error);
}

}  // namespace
}  // namespace octomesh

namespace octomesh {
namespace {

/// A closed box [0, 1]^3 with a cavity, its walls `w` thick (the cavity faces inward).
TriangleMesh hollow_box(double w) {
  return test::joined(test::make_box({0, 0, 0}, {1, 1, 1}), test::reversed(test::make_box({w, w, w}, {1 - w, 1 - w, 1 - w})));
}

/// The spacing of the samples that distances to the input are measured at, in cells: a
/// quarter of a cell; half in the sanitized build (scripts/sanitize), whose point is the
/// memory and undefined behaviour of the same runs, where CGAL's sampling of the
/// thin-wall and gap tests was most of their time (134 s of one).
#if defined(__SANITIZE_ADDRESS__)
constexpr double distance_spacing = 0.5;
#else
constexpr double distance_spacing = 0.25;
#endif

/// A run meshed thickened (MeshOptions::thicken), judged as a user's tools judge it: the
/// stats say so, the output is closed and 2-manifold after welding by position, free of
/// intersecting pairs, in `components` pieces of Euler characteristic `euler`, within a
/// cell of the input both ways; returns its distances to the input (sampled
/// distance_spacing cells apart).
DistanceReport expect_thickened_solid(const MeshResult& r, const TriangleMesh& input, std::size_t components, int euler) {
  EXPECT_TRUE(r.stats.contains("thickening"));
  if (r.stats.contains("thickening")) EXPECT_DOUBLE_EQ(r.stats["thickening"]["distance_cells"].get<double>(), 0.5);
  EXPECT_EQ(r.stats["coverage"]["lost_places"].get<std::size_t>(), 0u);
  const MeshCheck c = check_mesh(r.mesh);
  EXPECT_TRUE(c.closed && c.manifold);
  EXPECT_EQ(c.welded_vertices, 0u);
  EXPECT_EQ(c.self_intersecting_pairs, 0u);
  EXPECT_EQ(c.components, components);
  EXPECT_EQ(test::topology(r.mesh).euler(), euler);
  DistanceOptions d;
  d.sample_spacing = r.cell * distance_spacing;
  const DistanceReport dr = measure_distance(r.mesh, input, d);
  EXPECT_LE(dr.mesh_to_ref, r.cell);
  EXPECT_LE(dr.ref_to_mesh, r.cell);
  return dr;
}

// A plate a tenth of a cell thick, tilted against the axes: the top-down build refines
// below the cell until its vertices see both faces, and where its budget stops it (here
// at N = 16 and 20, where the plate's area is large against the count of nodes at the
// cell) the node becomes a leaf with one vertex. Before, such a node whose corners agreed
// was dropped, and the quads of the finer leaves beside it that needed its vertex were
// missing: the output was open (at N = 64 too: 2.5M triangles, not closed).
TEST(Mesher, ATiltedPlateATenthOfACellThickIsOneClosedSolid) {
  const Eigen::Matrix3d turn = (Eigen::AngleAxisd(0.2, Vec3::UnitZ()) * Eigen::AngleAxisd(0.3, Vec3::UnitY()) *
                                Eigen::AngleAxisd(0.5, Vec3::UnitX()))
                                   .toRotationMatrix();
  for (const int n : {16, 20}) {
    SCOPED_TRACE(n);
    const TriangleMesh plate = test::rotated(test::make_box({0, 0, 0}, {1, 0.6, 0.1 / n}), turn, Vec3::Zero());
    MeshOptions o;
    o.frame.resolution = n;
    o.thicken = false;  // the budget's leaves (what runs in bricks do); thickened below
    const MeshResult r = mesh(plate, o);
    EXPECT_GT(r.stats["octree"]["build"]["fine_budget_stopped_nodes"].get<std::size_t>(), 0u);
    const MeshCheck c = check_mesh(r.mesh);
    EXPECT_TRUE(c.closed) << c.boundary_edges << " boundary edges";
    EXPECT_TRUE(c.manifold);
    EXPECT_EQ(c.components, 1u);
    EXPECT_EQ(c.self_intersecting_pairs, 0u);
    EXPECT_EQ(r.stats["coverage"]["lost_places"].get<std::size_t>(), 0u);
    DistanceOptions d;
    d.sample_spacing = r.cell / 4;
    EXPECT_LE(measure_distance(r.mesh, plate, d).hausdorff, r.cell);
  }
  // By default (MeshOptions::thicken) the plate the budget stops on is meshed thickened:
  // its offset at half a cell joined to it, one closed solid within a cell, in a few
  // thousand triangles where the budget's leaves took 160K (and 2.5M at N = 64).
  for (const int n : {16, 64}) {
    SCOPED_TRACE(n);
    const TriangleMesh plate = test::rotated(test::make_box({0, 0, 0}, {1, 0.6, 0.1 / n}), turn, Vec3::Zero());
    MeshOptions o;
    o.frame.resolution = n;
    const MeshResult r = mesh(plate, o);
    expect_thickened_solid(r, plate, 1, 2);
    ASSERT_TRUE(r.stats.contains("thickening"));
    EXPECT_GT(r.stats["thickening"]["first_build"]["fine_budget_stopped_nodes"].get<std::size_t>(), 0u);
    EXPECT_EQ(r.stats["octree"]["build"]["fine_budget_stopped_nodes"].get<std::size_t>(), 0u);
    EXPECT_LT(r.mesh.triangle_count(), n == 16 ? 5000u : 40000u);
  }
}

// A slot a tenth of a cell wide, cut into a block (N = 64), straight and tilted: its two
// walls lie closer than the finest cell the fine budget allows, so the nodes between them
// see the solid at every corner. By default the solid within half a cell of the slot's
// walls is taken out (a carving, the thickening's dual): the slot comes out about a cell
// wide, open (a point on its mid-plane outside the output), one closed solid within a
// cell of the input both ways (tilted: 11K triangles, 0.8 s; as it comes 1.3M, 12 s).
// Without it the straight slot is filled, and that is reported.
TEST(Mesher, GapsThinnerThanTheFinestCellAreMeshedWidened) {
  const double h = 1.0 / 64;
  const Eigen::Matrix3d turn = (Eigen::AngleAxisd(0.3, Vec3::UnitX()) * Eigen::AngleAxisd(0.3, Vec3::UnitZ())).toRotationMatrix();
  const double at = 0.4537, width = 0.1 * h;
  for (const bool tilted : {false, true}) {
    SCOPED_TRACE(tilted);
    const Eigen::Matrix3d r_of = tilted ? turn : Eigen::Matrix3d::Identity();
    const TriangleMesh block = test::rotated(test::slotted_block(width, at), r_of, Vec3::Zero());
    // On the slot's mid-plane, half way down it, and at a quarter of its depth.
    const std::array<Vec3, 2> in_slot = {r_of * Vec3(at + width / 2, 0.5, 0.65), r_of * Vec3(at + width / 2, 0.3, 0.4)};
    MeshOptions o;
    o.frame.resolution = 64;
    const MeshResult r = mesh(block, o);
    expect_thickened_solid(r, block, 1, 2);
    ASSERT_TRUE(r.stats.contains("thickening"));
    const Json& th = r.stats["thickening"];
    EXPECT_EQ(th["triangles"].get<std::size_t>(), 0u);  // nothing thickened
    EXPECT_GE(th["gaps"]["triangles"].get<std::size_t>(), 4u);  // the slot's walls (and bottom)
    EXPECT_LE(th["gaps"]["triangles"].get<std::size_t>(), 6u);
    EXPECT_NEAR(th["gaps"]["area"].get<double>(), 2 * 0.7 + (th["gaps"]["triangles"].get<std::size_t>() == 6 ? width : 0), 1e-9);
    const WindingNumber w(r.mesh, Vec3::Zero());
    for (const Vec3& p : in_slot) EXPECT_LT(w.exact(p), 0.5) << p.transpose();
    // The block's inside stays inside: half a cell and more from the slot's walls.
    for (const double dx : {-1.5 * h, 1.5 * h + width}) EXPECT_GT(w.exact(r_of * Vec3(at + dx, 0.5, 0.65)), 0.5) << dx;
    if (tilted) continue;  // as it comes, the tilted slot takes the budget's 1.3M triangles
    MeshOptions as_they_come = o;
    as_they_come.thicken = false;
    const MeshResult filled = mesh(block, as_they_come);
    EXPECT_FALSE(filled.stats.contains("thickening"));
    EXPECT_GE(filled.stats["coverage"]["lost_places"].get<std::size_t>(), 1u);
    const WindingNumber wf(filled.mesh, Vec3::Zero());
    EXPECT_GT(wf.exact(in_slot[0]), 0.5);
  }
  // A plate a tenth of a cell thick between two slots as wide, tilted: the plate's sides
  // have a thin part behind and a thin gap before them, so they are neither thickened nor
  // carved, and its top and ends (a thin part behind) lie within twice the distance of
  // the gaps' walls, where the carving wins; the slots' outer walls are carved and take
  // the plate in (one gap about 1.3 cells wide). Thickening the plate (the carving's
  // slivers beside its slab) gave 2.1M triangles in 250 pieces; its top alone, a bridge
  // across the gap (genus 1).
  {
    const TriangleMesh comb = test::rotated(test::comb_block(0.1 * h), turn, Vec3::Zero());
    MeshOptions o;
    o.frame.resolution = 64;
    const MeshResult r = mesh(comb, o);
    const MeshCheck c = check_mesh(r.mesh);
    EXPECT_TRUE(c.closed && c.manifold);
    EXPECT_EQ(c.welded_vertices, 0u);
    EXPECT_EQ(c.components, 1u);
    EXPECT_EQ(c.self_intersecting_pairs, 0u);
    EXPECT_EQ(test::topology(r.mesh).euler(), 2);
    ASSERT_TRUE(r.stats.contains("thickening"));
    EXPECT_EQ(r.stats["thickening"]["triangles"].get<std::size_t>(), 0u);
    EXPECT_EQ(r.stats["thickening"]["gaps"]["triangles"].get<std::size_t>(), 8u);  // outer walls, bottoms
    EXPECT_LT(r.mesh.triangle_count(), 20000u);
    DistanceOptions d;
    d.sample_spacing = r.cell * distance_spacing;
    const DistanceReport dr = measure_distance(r.mesh, comb, d);
    EXPECT_LE(dr.ref_to_mesh, r.cell);
    EXPECT_LE(dr.mesh_to_ref, r.cell);
  }
  // Faces inside the solid where two solids overlap (each cube's faces within the other)
  // bound no gap: nothing is carved, the output is their union.
  const TriangleMesh two = test::joined(test::make_box({0, 0, 0}, {0.6, 0.6, 0.6}), test::make_box({0.3, 0.3, 0.3}, {1, 1, 1}));
  MeshOptions o;
  o.frame.resolution = 64;
  const MeshResult r = mesh(two, o);
  EXPECT_FALSE(r.stats.contains("thickening"));
  const MeshCheck c = check_mesh(r.mesh);
  EXPECT_TRUE(c.closed && c.manifold);
  EXPECT_EQ(c.components, 1u);
  EXPECT_EQ(c.self_intersecting_pairs, 0u);
}

/// An offset's guarantees as a user's tools see them: closed, 2-manifold after welding
/// vertices by position, no intersecting pairs (exact predicates), and its components when
/// given. The check, for what a test asserts beyond that.
MeshCheck expect_closed_solid(const TriangleMesh& m, std::optional<std::size_t> components = std::nullopt) {
  const MeshCheck c = check_mesh(m);
  EXPECT_TRUE(c.closed) << c.boundary_edges << " boundary edges";
  EXPECT_TRUE(c.manifold);
  if (components) EXPECT_EQ(c.components, *components);
  EXPECT_EQ(c.self_intersecting_pairs, 0u);
  return c;
}

// The outer offset of a square sheet is a rounded slab: every output vertex within a cell
// of distance D from the square (exact distances), the square inside the output and
// within D plus a cell of it; closed, 2-manifold, one component, no intersecting pairs.
TEST(Offset, ASquareSheetBecomesARoundedSlabAtTheDistance) {
  TriangleMesh sheet;
  sheet.xyz = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0};
  sheet.tri = {0, 1, 2, 0, 2, 3};
  const double h = 1.0 / 32;
  for (const double cells : {1.0, 2.0}) {
    SCOPED_TRACE(cells);
    MeshOptions o;
    o.frame.resolution = 32;
    o.offset = cells;
    const MeshResult r = mesh(sheet, o);
    EXPECT_NEAR(r.stats["offset"]["distance"].get<double>(), cells * h, 1e-15);
    EXPECT_EQ(expect_closed_solid(r.mesh, 1).degenerate_faces, 0u);
    double worst = 0;
    for (std::size_t v = 0; v < r.mesh.vertex_count(); ++v) {
      const Vec3 p(r.mesh.xyz[3 * v], r.mesh.xyz[3 * v + 1], r.mesh.xyz[3 * v + 2]);
      const Vec3 q(std::clamp(p.x(), 0.0, 1.0), std::clamp(p.y(), 0.0, 1.0), 0.0);
      worst = std::max(worst, std::abs((p - q).norm() - cells * h));
    }
    EXPECT_LE(worst, h);
    // The square inside: the output's winding number is 1 at its points.
    const WindingNumber w(r.mesh, Vec3::Zero());
    for (double x = 0; x <= 1.0; x += 0.125)
      for (double y = 0; y <= 1.0; y += 0.125) EXPECT_NEAR(w.exact(Vec3(x, y, 0)), 1.0, 1e-9) << x << " " << y;
    DistanceOptions d;
    d.sample_spacing = h / 4;
    EXPECT_LE(measure_distance(r.mesh, sheet, d).ref_to_mesh, (cells + 1) * h);
  }
}

// An offset follows --tolerance as a mesh does: the offset of a tiny triangle is a ball of
// radius D, its vertices on the ball and its triangles' centroids within the tolerance
// inside it (a chord's depth); a looser tolerance takes fewer triangles.
TEST(Offset, TheTolerancePlacesTheOffsetWithinItOfTheExactOffset) {
  TriangleMesh dot;
  dot.xyz = {0, 0, 0, 1e-6, 0, 0, 0, 1e-6, 0};
  dot.tri = {0, 1, 2};
  const double h = 0.05, D = 0.5;  // ten cells
  std::size_t triangles[2] = {0, 0};
  for (int k = 0; k < 2; ++k) {
    const double t = k == 0 ? 0.1 : 0.5;  // in cells
    SCOPED_TRACE(t);
    MeshOptions o;
    o.frame.voxel_size = h;
    o.offset_absolute = D;
    o.tolerance = t;
    const MeshResult r = mesh(dot, o);
    expect_closed_solid(r.mesh, 1);
    triangles[k] = r.mesh.triangle_count();
    const Vec3 c(1e-6 / 3, 1e-6 / 3, 0);
    double vertex_off = 0, deepest = 0;
    for (std::size_t v = 0; v < r.mesh.vertex_count(); ++v)
      vertex_off = std::max(vertex_off, std::abs((Vec3(&r.mesh.xyz[3 * v]) - c).norm() - D));
    for (std::size_t f = 0; f < r.mesh.triangle_count(); ++f) {
      Vec3 m = Vec3::Zero();
      for (int j = 0; j < 3; ++j) m += Vec3(&r.mesh.xyz[3 * r.mesh.tri[3 * f + j]]) / 3;
      deepest = std::max(deepest, D - (m - c).norm());
    }
    EXPECT_LE(vertex_off, 1e-3 * h);  // on the ball, to the dot's size
    EXPECT_LE(deepest, t * h);
  }
  EXPECT_LT(triangles[1], triangles[0]);
}

// A closed cube's offset is the rounded cube about it, one surface: the shell's inside is
// filled before contouring. Its volume is the Minkowski sum's, a^3 + 6 a^2 D + 3 pi a D^2 +
// 4/3 pi D^3, and every vertex lies within a cell of distance D from the cube.
TEST(Offset, AClosedCubeBecomesOneRoundedCube) {
  const TriangleMesh cube = test::make_box({0, 0, 0}, {1, 1, 1});
  MeshOptions o;
  o.frame.resolution = 32;
  o.offset = 3;
  const MeshResult r = mesh(cube, o);
  const double h = 1.0 / 32, D = 3 * h;
  EXPECT_TRUE(r.stats["offset"]["input_closed"].get<bool>());
  EXPECT_GT(r.stats["offset"]["gaps_filled"].get<std::size_t>(), 0u);
  expect_closed_solid(r.mesh, 1);
  const double pi = 3.14159265358979323846;
  EXPECT_NEAR(test::volume(r.mesh), 1 + 6 * D + 3 * pi * D * D + 4.0 / 3 * pi * D * D * D, 0.01);
  for (std::size_t v = 0; v < r.mesh.vertex_count(); ++v) {
    const Vec3 p(r.mesh.xyz[3 * v], r.mesh.xyz[3 * v + 1], r.mesh.xyz[3 * v + 2]);
    const Vec3 q = p.cwiseMax(Vec3::Zero()).cwiseMin(Vec3::Ones());
    EXPECT_NEAR((p - q).norm(), D, h) << v;
  }
}

// A closed solid's inner offset (--inward) keeps the points farther than D from its
// surface: a cube's is the smaller cube, its edges and corners sharp (DC's QEF on the exact
// normals), every vertex at distance D inside; a hollow box's is two surfaces (the wall
// thinned from both sides); a part thinner than 2D has none, and open input is refused.
TEST(Offset, InwardGivesAClosedSolidsInnerOffsetWithSharpEdges) {
  const double h = 1.0 / 32;
  {
    const TriangleMesh cube = test::make_box({0, 0, 0}, {1, 1, 1});
    MeshOptions o;
    o.frame.resolution = 32;
    o.offset = 3;
    o.offset_inward = true;
    const MeshResult r = mesh(cube, o);
    const double D = 3 * h;
    EXPECT_TRUE(r.stats["offset"]["inward"].get<bool>());
    EXPECT_EQ(expect_closed_solid(r.mesh, 1).degenerate_faces, 0u);
    EXPECT_NEAR(test::volume(r.mesh), std::pow(1 - 2 * D, 3), 1e-6);
    for (std::size_t v = 0; v < r.mesh.vertex_count(); ++v) {
      const Vec3 p(r.mesh.xyz[3 * v], r.mesh.xyz[3 * v + 1], r.mesh.xyz[3 * v + 2]);
      // Inside the cube, at distance D from its nearest face.
      const double inside = std::min(p.minCoeff(), 1 - p.maxCoeff());
      EXPECT_NEAR(inside, D, 1e-6 * h) << v;
    }
  }
  {
    const double w = 0.25, D = 0.05;
    MeshOptions o;
    o.frame.resolution = 32;
    o.offset_absolute = D;
    o.offset_inward = true;
    const MeshResult r = mesh(hollow_box(w), o);
    const test::Topology t = test::topology(r.mesh);
    EXPECT_TRUE(t.closed_manifold());
    EXPECT_EQ(t.euler(), 4);
    EXPECT_EQ(check_mesh(r.mesh).self_intersecting_pairs, 0u);
    // The outer cube shrunk by D, less the cavity's Minkowski sum with a ball of radius D
    // (rounded: a concave side of the solid), within the rounded area (12 quarter
    // cylinders and 8 eighths of a sphere) times a quarter cell: the triangles are chords
    // of the rounds between vertices on them.
    const double pi = 3.14159265358979323846, a = 1 - 2 * w;
    const double rounded = 12 * a * pi / 2 * D + 4 * pi * D * D;
    EXPECT_NEAR(test::volume(r.mesh),
                std::pow(1 - 2 * D, 3) - (a * a * a + 6 * a * a * D + 3 * pi * a * D * D + 4.0 / 3 * pi * D * D * D),
                rounded * h / 4);
    // Every vertex on the inner offset: D from the nearer of the two surfaces.
    for (std::size_t v = 0; v < r.mesh.vertex_count(); ++v) {
      const Vec3 p(r.mesh.xyz[3 * v], r.mesh.xyz[3 * v + 1], r.mesh.xyz[3 * v + 2]);
      const double outer = std::min(p.minCoeff(), 1 - p.maxCoeff());
      const double cavity = (Vec3::Constant(w) - p).cwiseMax(p - Vec3::Constant(1 - w)).cwiseMax(0.0).norm();
      EXPECT_NEAR(std::min(outer, cavity), D, 1e-9) << v;
    }
    // No point of the wall is farther than 0.159 from its surface (at its corners, where
    // t = sqrt(3) (w - t)): nothing is left, and the run says so.
    o.offset_absolute = 0.17;
    try {
      mesh(hollow_box(w), o);
      ADD_FAILURE() << "an empty inner offset was meshed";
    } catch (const Error& e) {
      EXPECT_EQ(e.kind(), ErrorKind::invalid_input);
      EXPECT_NE(std::string(e.what()).find("inner offset is empty"), std::string::npos) << e.what();
    }
  }
  TriangleMesh sheet;
  sheet.xyz = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0};
  sheet.tri = {0, 1, 2, 0, 2, 3};
  MeshOptions o;
  o.frame.resolution = 32;
  o.offset = 1;
  o.offset_inward = true;
  try {
    mesh(sheet, o);
    ADD_FAILURE() << "the inner offset of an open sheet was meshed";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::invalid_input);
    EXPECT_NE(std::string(e.what()).find("closed solid"), std::string::npos) << e.what();
  }
  o.offset = 0;
  EXPECT_THROW(mesh(sheet, o), Error);  // --inward without --offset
}

// Every kind of input that bounds no solid, or not only a solid, at D = 1 and 2 cells:
// open curved sheets, one triangle, a polyline-like strip of slivers, a soup of disjoint
// triangles, a self-intersecting part (two boxes through each other) and an open CAD part
// with holes (the bracket with its top and a patch of its side cut away). Each offset is
// closed, 2-manifold and free of intersecting pairs; every output vertex lies within D of
// the input give or take a cell (exact distances); every input vertex and centroid is
// inside the output (its exact winding number) and within D + 1 cell of it.
TEST(Offset, EveryKindOfInputAtOneAndTwoCells) {
  // Each input, and for one that encloses parts of itself, which points it encloses.
  struct Input {
    const char* name;
    TriangleMesh mesh;
    std::function<bool(const Vec3&)> enclosed;
    /// 1 / sin(a / 2) for the sharpest concave crease a the input has (1: none): there
    /// the exact offset itself lies that many D from the crease.
    double crease = 1;
  };
  std::vector<Input> inputs;
  {
    // Two curved sheets: half a cylinder and a saddle beside it.
    TriangleMesh sheets;
    const int n = 16;
    for (int part = 0; part < 2; ++part)
      for (int i = 0; i <= n; ++i)
        for (int j = 0; j <= n; ++j) {
          const double u = static_cast<double>(i) / n, v = static_cast<double>(j) / n;
          if (part == 0) {
            const double a = 3.14159265358979 * u;
            sheets.xyz.insert(sheets.xyz.end(), {0.4 * std::cos(a), 0.4 * std::sin(a), v});
          } else {
            sheets.xyz.insert(sheets.xyz.end(), {0.8 + 0.8 * u, 0.8 * v - 0.4, 0.5 + 0.3 * (u - 0.5) * (v - 0.5)});
          }
        }
    for (int part = 0; part < 2; ++part) {
      const std::uint32_t base = part * (n + 1) * (n + 1);
      for (int i = 0; i < n; ++i)
        for (int j = 0; j < n; ++j) {
          const std::uint32_t a = base + i * (n + 1) + j, b = a + n + 1;
          sheets.tri.insert(sheets.tri.end(), {a, b, b + 1, a, b + 1, a + 1});
        }
    }
    inputs.push_back({"open sheets", sheets, {}});
  }
  {
    TriangleMesh one;
    one.xyz = {0, 0, 0, 1, 0.2, 0, 0.3, 0.9, 0.4};
    one.tri = {0, 1, 2};
    inputs.push_back({"one triangle", one, {}});
  }
  {
    // A helix as a strip of slivers a millionth wide.
    TriangleMesh strip;
    const int n = 60;
    for (int i = 0; i <= n; ++i) {
      const double a = 0.15 * i;
      const Vec3 p(0.5 * std::cos(a), 0.5 * std::sin(a), 0.02 * i);
      strip.xyz.insert(strip.xyz.end(), {p.x(), p.y(), p.z(), p.x(), p.y(), p.z() + 1e-6});
    }
    for (std::uint32_t i = 0; i < n; ++i)
      strip.tri.insert(strip.tri.end(), {2 * i, 2 * i + 2, 2 * i + 1, 2 * i + 1, 2 * i + 2, 2 * i + 3});
    inputs.push_back({"strip of slivers", strip, {}});
  }
  {
    TriangleMesh soup;
    soup.xyz = {0, 0, 0, 1, 0, 0, 0, 1, 0, 3, 0, 0, 4, 0, 1, 3, 1, 0.5, 0, 3, 0, 1, 3, 1, 2, 3, 2};
    soup.tri = {0, 1, 2, 3, 4, 5, 6, 7, 8};
    inputs.push_back({"soup", soup, {}});
  }
  {
    const Vec3 a0(0, 0, 0), a1(1, 0.6, 0.4), b0(0.3, 0.2, -0.2), b1(0.7, 1.0, 0.3);
    auto strictly = [](const Vec3& p, const Vec3& lo, const Vec3& hi) {
      return (p.array() > lo.array() + 1e-9).all() && (p.array() < hi.array() - 1e-9).all();
    };
    inputs.push_back({"self-intersecting part", test::joined(test::make_box(a0, a1), test::make_box(b0, b1)),
                      [=](const Vec3& p) { return strictly(p, a0, a1) || strictly(p, b0, b1); }, std::sqrt(2.0)});
  }
  {
    // The bracket, open: its top slab of triangles and a ball's worth of its side gone.
    const TriangleMesh bracket = test::model("bracket.stl");
    const Bounds b = bounds_of(bracket);
    const Vec3 lo(b.lo[0], b.lo[1], b.lo[2]), hi(b.hi[0], b.hi[1], b.hi[2]);
    const Vec3 ball = lo + Vec3(0.5, 0.0, 0.5).cwiseProduct(hi - lo);
    TriangleMesh open = bracket;
    open.tri.clear();
    for (std::size_t t = 0; t < bracket.triangle_count(); ++t) {
      Vec3 c = Vec3::Zero();
      for (int k = 0; k < 3; ++k) {
        const std::uint32_t v = bracket.tri[3 * t + k];
        c += Vec3(bracket.xyz[3 * v], bracket.xyz[3 * v + 1], bracket.xyz[3 * v + 2]) / 3;
      }
      if (c.z() > hi.z() - 0.05 * (hi.z() - lo.z())) continue;
      if ((c - ball).norm() < 0.2 * b.longest_side()) continue;
      open.tri.insert(open.tri.end(), bracket.tri.begin() + 3 * t, bracket.tri.begin() + 3 * t + 3);
    }
    ASSERT_LT(open.triangle_count(), bracket.triangle_count());
    TriangleMesh oriented = open;
    ASSERT_GT(orient_shells(oriented).open_edges, 0u);
    inputs.push_back({"open CAD part with holes", open, {}});
  }
  for (const auto& [name, input, enclosed, crease] : inputs)
    for (const double cells : {1.0, 2.0}) {
      SCOPED_TRACE(std::string(name) + ", D = " + std::to_string(cells) + " cells");
      MeshOptions o;
      o.frame.resolution = 40;
      o.offset = cells;
      const MeshResult r = mesh(input, o);
      const double h = r.cell, D = cells * h;
      EXPECT_EQ(expect_closed_solid(r.mesh).degenerate_faces, 0u);
      auto point = [](const TriangleMesh& m, std::uint32_t v) {
        return Vec3(m.xyz[3 * v], m.xyz[3 * v + 1], m.xyz[3 * v + 2]);
      };
      // Every output vertex D from the input, give or take a cell (Embree's point query,
      // in double).
      const Scene in_scene(input, Vec3::Zero());
      std::size_t off = 0;
      for (std::uint32_t v = 0; v < r.mesh.vertex_count(); ++v) {
        const double dist = in_scene.distance_within(point(r.mesh, v), D + 2 * h);
        off += !(dist >= D - h && dist <= D + h);
      }
      EXPECT_EQ(off, 0u) << "of " << r.mesh.vertex_count() << " vertices";
      // Every input vertex and centroid inside the output.
      const WindingNumber w(r.mesh, Vec3::Zero());
      std::size_t outside = 0;
      for (std::uint32_t v = 0; v < input.vertex_count(); ++v) outside += std::abs(w.exact(point(input, v)) - 1) > 1e-6;
      for (std::size_t t = 0; t < input.triangle_count(); ++t) {
        const Vec3 centroid =
            (point(input, input.tri[3 * t]) + point(input, input.tri[3 * t + 1]) + point(input, input.tri[3 * t + 2])) / 3;
        outside += std::abs(w.exact(centroid) - 1) > 1e-6;
      }
      EXPECT_EQ(outside, 0u);
      // Every point of the input within D + 1 cell of the output (sampled a quarter cell
      // apart; D / sin(a / 2) + 1 cell where the input has a concave crease of angle a),
      // but for those the input encloses by another of its parts: inside the offset's
      // envelope, not on it.
      const Scene out_scene(r.mesh, Vec3::Zero());
      std::size_t far = 0, samples = 0;
      for (std::size_t t = 0; t < input.triangle_count(); ++t) {
        const Vec3 a = point(input, input.tri[3 * t]), b = point(input, input.tri[3 * t + 1]),
                   c = point(input, input.tri[3 * t + 2]);
        const double longest = std::max({(b - a).norm(), (c - b).norm(), (a - c).norm()});
        const int n = std::max(1, static_cast<int>(std::ceil(longest / (h / 4))));
        for (int i = 0; i <= n; ++i)
          for (int j = 0; i + j <= n; ++j) {
            const Vec3 p = a + (b - a) * (double(i) / n) + (c - a) * (double(j) / n);
            if (enclosed && enclosed(p)) continue;
            ++samples;
            far += !out_scene.any_within(p, crease * D + h);
          }
      }
      EXPECT_EQ(far, 0u) << "of " << samples << " samples";
    }
}

// Whatever the input: one triangle, three disjoint ones (a soup), a degenerate one (three
// points on a line: its offset is a capsule), two crossing triangles. Closed, 2-manifold,
// no pairs, a component per part; absolute distances as cells.
TEST(Offset, SoupsDegenerateAndCrossingTrianglesHaveClosedOffsets) {
  TriangleMesh soup;
  soup.xyz = {0, 0, 0, 1, 0, 0, 0, 1, 0,  3, 0, 0, 4, 0, 1, 3, 1, 0.5,  0, 3, 0, 1, 3, 1, 2, 3, 2};
  soup.tri = {0, 1, 2, 3, 4, 5, 6, 7, 8};
  TriangleMesh crossing;
  crossing.xyz = {0, 0, 0, 1, 0, 0, 0, 1, 0, 0.2, 0.2, -0.5, 0.3, 0.3, 0.5, 0.8, -0.2, 0};
  crossing.tri = {0, 1, 2, 3, 4, 5};
  struct Case {
    const char* name;
    TriangleMesh mesh;
    std::size_t components;
  };
  TriangleMesh one = soup;
  one.tri.resize(3);
  one.xyz.resize(9);
  for (const Case& k : {Case{"one", one, 1}, Case{"soup", soup, 3}, Case{"crossing", crossing, 1}}) {
    SCOPED_TRACE(k.name);
    MeshOptions o;
    o.frame.resolution = 40;
    const double h = bounds_of(k.mesh).longest_side() / 40;
    o.offset_absolute = 1.5 * h;
    const MeshResult r = mesh(k.mesh, o);
    EXPECT_NEAR(r.stats["offset"]["distance_cells"].get<double>(), 1.5, 1e-9);
    expect_closed_solid(r.mesh, k.components);
    DistanceOptions d;
    d.sample_spacing = h / 4;
    const DistanceReport dr = measure_distance(r.mesh, k.mesh, d);
    EXPECT_LE(dr.ref_to_mesh, 2.5 * h);
    EXPECT_LE(dr.mesh_to_ref, 2.5 * h);
    EXPECT_GE(dr.mesh_to_ref, 0.5 * h);
  }
  // A segment (a triangle of no area) by itself is a capsule about it.
  MeshResult capsule;
  {
    TriangleMesh seg;
    seg.xyz = {0, 0, 0, 0.5, 0, 0, 1, 0, 0};
    seg.tri = {0, 1, 2};
    MeshOptions o;
    o.frame.resolution = 40;
    o.offset = 2;
    capsule = mesh(seg, o);
  }
  expect_closed_solid(capsule.mesh, 1);
  const double h = 1.0 / 40;
  for (std::size_t v = 0; v < capsule.mesh.vertex_count(); ++v) {
    const Vec3 p(capsule.mesh.xyz[3 * v], capsule.mesh.xyz[3 * v + 1], capsule.mesh.xyz[3 * v + 2]);
    const Vec3 q(std::clamp(p.x(), 0.0, 1.0), 0, 0);
    EXPECT_NEAR((p - q).norm(), 2 * h, h) << v;
  }
}

// What DC loses DMC keeps, with its default options: the boxes with walls of 1/4, 1/10
// and 1/20 of a cell at N = 64 come out as two closed sheets (Euler 4), 2-manifold welded by
// position, without intersecting pairs, every vertex within a cell of the input and the
// input within a cell of the output.
TEST(Mesher, DmcKeepsWallsATwentiethOfACellThick) {
  const double h = 1.0 / 64;
  MeshOptions o;
  o.frame.resolution = 64;
  o.method = Method::dmc;
  for (const double f : {0.25, 0.1, 0.05}) {
    const double w = f * h;
    const MeshResult r = mesh(hollow_box(w), o);
    const MeshCheck c = check_mesh(r.mesh);
    EXPECT_TRUE(c.closed && c.manifold && c.oriented) << f;
    EXPECT_EQ(c.welded_vertices, 0u) << f;
    EXPECT_EQ(c.components, 2u) << f;
    EXPECT_EQ(c.euler, 4) << f;
    EXPECT_EQ(c.self_intersecting_pairs, 0u) << f;
    EXPECT_EQ(r.stats["coverage"]["lost_places"].get<std::size_t>(), 0u) << f;
    EXPECT_LE(r.stats["coverage"]["max_distance_cells"].get<double>(), 1.0) << f;
    double worst = 0;
    for (std::size_t v = 0; v < r.mesh.vertex_count(); ++v) {
      const auto p = r.mesh.vertex(v);
      const Vec3 q(p[0], p[1], p[2]);
      worst = std::max(worst, std::min(test::distance_to_box_surface(q, Vec3::Zero(), Vec3::Ones()),
                                       test::distance_to_box_surface(q, Vec3::Constant(w), Vec3::Constant(1 - w))));
    }
    EXPECT_LT(worst, h) << f;
  }
}

// DMC on the octree built top-down (`--build top-down`, no cap on the leaves): the leaves
// follow the tolerance as DC's do, so a cube is its 12 triangles and the parts come out
// with fewer triangles than the bottom-up build's, with the same guarantees: closed,
// 2-manifold welded by position, the input's Euler characteristic, no intersecting pairs,
// within a cell of the input both ways.
TEST(Mesher, DmcOnTheTopDownOctreeFollowsTheTolerance) {
  struct Case {
    const char* file;
    int resolution;
    int euler;
  };
  // Small sizes: the sanitized suite runs this too (the rocket at 128 took 2 minutes there).
  for (const Case c : {Case{"cube.stl", 64, 2}, Case{"bracket.stl", 48, -4}, Case{"sphere.stl", 48, 2},
                       Case{"rocket.stl", 64, 2}}) {
    const TriangleMesh input = test::model(c.file);
    MeshOptions o;
    o.frame.resolution = c.resolution;
    o.method = Method::dmc;
    const MeshResult bottom_up = mesh(input, o);
    o.build = MeshOptions::Build::top_down;
    o.dmc.max_leaf_cells = 0;
    const MeshResult r = mesh(input, o);
    EXPECT_EQ(r.stats["octree"]["build"]["method"], "top-down") << c.file;
    const MeshCheck k = check_mesh(r.mesh);
    EXPECT_TRUE(k.closed && k.manifold && k.oriented) << c.file;
    EXPECT_EQ(k.welded_vertices, 0u) << c.file;
    EXPECT_EQ(k.degenerate_faces, 0u) << c.file;
    EXPECT_EQ(k.euler, c.euler) << c.file;
    EXPECT_EQ(k.self_intersecting_pairs, 0u) << c.file;
    EXPECT_LT(r.mesh.triangle_count(), bottom_up.mesh.triangle_count()) << c.file;
    if (std::string(c.file) == "cube.stl") EXPECT_LE(r.mesh.triangle_count(), 100u);
    DistanceOptions d;
    d.sample_spacing = r.cell / 2;
    const DistanceReport dr = measure_distance(r.mesh, input, d);
    EXPECT_LT(dr.hausdorff, r.cell) << c.file;
  }
}

TEST(Mesher, PartsTheOutputLostAreReported) {
  const double h = 1.0 / 64;
  MeshOptions o;
  o.frame.resolution = 64;
  // Walls thinner than a cell. The top-down build refines below the cell to keep them,
  // within its budget (OctreeOptions::fine_budget nodes per node at the cell's level): a
  // wall a quarter cell thick is kept whole, cavity and all.
  {
    const MeshResult r = mesh(hollow_box(0.25 * h), o);
    EXPECT_EQ(r.stats["coverage"]["lost_places"].get<std::size_t>(), 0u);
    const test::Topology t = test::topology(r.mesh);
    EXPECT_TRUE(t.closed_manifold());
    EXPECT_EQ(t.euler(), 4);
    EXPECT_EQ(r.stats["octree"]["build"]["fine_budget_stopped_level"].get<int>(), -1);
  }
  // Walls of 1/10 and 1/20 of a cell over the whole box need more than the budget. By
  // default they are meshed thickened (MeshOptions::thicken): joined with their offset at
  // half a cell, they come out as two closed sheets (Euler 4), within a cell both ways.
  for (const double f : {0.1, 0.05}) {
    SCOPED_TRACE(f);
    const TriangleMesh box = hollow_box(f * h);
    const MeshResult r = mesh(box, o);
    expect_thickened_solid(r, box, 2, 4);
    ASSERT_TRUE(r.stats.contains("thickening"));
    const Json& th = r.stats["thickening"];
    EXPECT_GE(th["triangles"].get<std::size_t>(), 12u);  // the faces of one box or both
    EXPECT_LE(th["triangles"].get<std::size_t>(), 24u);
    EXPECT_GT(th["first_build"]["fine_budget_stopped_nodes"].get<std::size_t>(), 0u);
    // Without it DC fuses the walls' two sides (the cavity is gone, Euler 2 instead of
    // 4), so the cavity's faces lie far from any output sheet facing their way, and that
    // is reported.
    MeshOptions as_they_come = o;
    as_they_come.thicken = false;
    const MeshResult lost = mesh(box, as_they_come);
    EXPECT_FALSE(lost.stats.contains("thickening"));
    const Json& cov = lost.stats["coverage"];
    EXPECT_GE(cov["lost_places"].get<std::size_t>(), 1u);
    EXPECT_GT(cov["max_distance_cells"].get<double>(), 8.0);
    EXPECT_EQ(test::topology(lost.mesh).euler(), 2);
    EXPECT_GE(lost.stats["octree"]["build"]["fine_budget_stopped_level"].get<int>(), 0);
  }
  // A wall of four cells is kept: nothing lost.
  const MeshResult thick = mesh(hollow_box(4 * h), o);
  EXPECT_EQ(thick.stats["coverage"]["lost_places"].get<std::size_t>(), 0u);
  EXPECT_EQ(test::topology(thick.mesh).euler(), 4);
  // The rocket at N = 64: the top-down build keeps its fin tips (thinner than a cell);
  // the bottom-up build loses one, reported as far as CGAL's distances say.
  const TriangleMesh rocket = test::model("rocket.stl");
  {
    const MeshResult r = mesh(rocket, o);
    EXPECT_EQ(r.stats["coverage"]["lost_places"].get<std::size_t>(), 0u);
    DistanceOptions d;
    d.sample_spacing = r.cell / 4;
    EXPECT_LT(measure_distance(r.mesh, rocket, d).hausdorff, r.cell);
  }
  MeshOptions bottom_up = o;
  bottom_up.build = MeshOptions::Build::bottom_up;
  const MeshResult r = mesh(rocket, bottom_up);
  const Json& c = r.stats["coverage"];
  EXPECT_GE(c["lost_places"].get<std::size_t>(), 1u);
  DistanceOptions d;
  d.sample_spacing = r.cell / 4;
  const DistanceReport dist = measure_distance(r.mesh, rocket, d);
  EXPECT_GT(dist.ref_to_mesh, 4 * r.cell);
  EXPECT_NEAR(c["max_distance_cells"].get<double>(), dist.ref_to_mesh / r.cell, 0.5);
  // No false alarms where the output is right.
  for (const char* name : {"bracket.stl", "torus.stl", "nested_spheres.stl", "cube.stl"})
    for (const int n : {64, 128}) {
      MeshOptions on;
      on.frame.resolution = n;
      EXPECT_EQ(mesh(test::model(name), on).stats["coverage"]["lost_places"].get<std::size_t>(), 0u) << name << " " << n;
    }
  o.lost_distance = 0;  // off
  EXPECT_FALSE(mesh(rocket, o).stats.contains("coverage"));
}

}  // namespace
}  // namespace octomesh

namespace octomesh {
namespace {

// A plate thinner than the finest cell (1/40 of a cell, finest 1/16): its corners see it
// only where a grid vertex falls inside it, so it comes out in pieces. The pieces are
// closed and 2-manifold after welding (the repair splits where sheets touch), and the
// stats say what came apart: more components out than in, and the finest cells whose
// corners could not see the input in them. Where the output is whole, they agree.
TEST(Mesher, PartsThatComeApartBelowTheFinestCellAreReported) {
  const Eigen::Matrix3d turn = (Eigen::AngleAxisd(0.2, Vec3::UnitZ()) * Eigen::AngleAxisd(0.3, Vec3::UnitY()) *
                                Eigen::AngleAxisd(0.5, Vec3::UnitX()))
                                   .toRotationMatrix();
  const int n = 16;
  const TriangleMesh plate = test::rotated(test::make_box({0, 0, 0}, {1, 0.6, 0.025 / n}), turn, Vec3::Zero());
  MeshOptions o;
  o.frame.resolution = n;
  // By default such a plate is meshed thickened: one closed solid half a cell from it.
  {
    const MeshResult r = mesh(plate, o);
    const DistanceReport dr = expect_thickened_solid(r, plate, 1, 2);
    ASSERT_TRUE(r.stats.contains("thickening"));
    EXPECT_EQ(r.stats["thickening"]["triangles"].get<std::size_t>(), 12u);
    EXPECT_GE(dr.ref_to_mesh, 0.4 * r.cell);  // the plate's faces: half a cell inside
    EXPECT_LT(r.mesh.triangle_count(), 10000u);
  }
  o.thicken = false;
  const MeshResult r = mesh(plate, o);
  const MeshCheck c = check_mesh(r.mesh);
  EXPECT_TRUE(c.closed) << c.boundary_edges << " boundary edges";
  EXPECT_TRUE(c.manifold) << c.nonmanifold_edges << " edges, " << c.nonmanifold_vertices << " vertices";
  EXPECT_EQ(c.self_intersecting_pairs, 0u);
  EXPECT_EQ(r.stats["output"]["nonmanifold_vertices"].get<std::size_t>(), 0u);
  const Json& cov = r.stats["coverage"];
  EXPECT_EQ(cov["input_components"].get<std::size_t>(), 1u);
  EXPECT_EQ(cov["output_components"].get<std::size_t>(), c.components);
  EXPECT_GT(c.components, 100u);
  EXPECT_GT(r.stats["octree"]["build"]["blind_finest_cells"].get<std::size_t>(), 1000u);
  for (const char* name : {"bracket.stl", "torus.stl", "nested_spheres.stl", "rocket.stl"}) {
    MeshOptions on;
    on.frame.resolution = 64;
    const MeshResult w = mesh(test::model(name), on);
    EXPECT_EQ(w.stats["coverage"]["output_components"].get<std::size_t>(),
              w.stats["coverage"]["input_components"].get<std::size_t>())
        << name;
    EXPECT_EQ(w.stats["output"]["nonmanifold_vertices"].get<std::size_t>(), 0u) << name;
  }
}

// A prism whose section is a wedge of 20 degrees (a knife's edge, a blade's trailing
// edge), tilted against the axes, at N = 64. Near its edge the wedge is thinner than the
// finest cell; where a grid corner falls inside it there, the corner's leaves close round
// it: a fragment of a dozen triangles, cut off the edge (the output came out in dozens of
// pieces). They are left out: one closed solid, within half a cell of the input both
// ways, the fragments counted. With keep_fragments they stay, the rest the same. A small
// part of its own, farther than the tolerance from the rest, is no fragment.
TEST(Mesher, TipsCutOffBelowTheFinestCellAreLeftOut) {
  const Eigen::Matrix3d turn = (Eigen::AngleAxisd(0.3, Vec3::UnitZ()) * Eigen::AngleAxisd(0.5, Vec3::UnitY()) *
                                Eigen::AngleAxisd(0.7, Vec3::UnitX()))
                                   .toRotationMatrix();
  const double c = std::cos(10 * M_PI / 180), s = std::sin(10 * M_PI / 180);
  const TriangleMesh wedge = test::rotated(test::prism({{0, 0}, {c, -s}, {c, s}}, {{{0, 1, 2}}}), turn, Vec3::Zero());
  MeshOptions o;
  o.frame.resolution = 64;
  const MeshResult r = mesh(wedge, o);
  const MeshCheck mc = check_mesh(r.mesh);
  EXPECT_TRUE(mc.closed) << mc.boundary_edges << " boundary edges";
  EXPECT_TRUE(mc.manifold);
  EXPECT_EQ(mc.components, 1u);
  EXPECT_EQ(mc.self_intersecting_pairs, 0u);
  EXPECT_EQ(r.stats["coverage"]["output_components"].get<std::size_t>(), 1u);
  const Json& f = r.stats["output"]["fragments_dropped"];
  const std::size_t dropped = f["components"].get<std::size_t>();
  EXPECT_GE(dropped, 10u);
  EXPECT_LE(f["widest_cells"].get<double>(), 1.0);
  EXPECT_LE(f["farthest_cells"].get<double>(), 0.5);
  DistanceOptions d;
  d.sample_spacing = r.cell / 4;
  const DistanceReport dr = measure_distance(r.mesh, wedge, d);
  EXPECT_LE(dr.mesh_to_ref, 0.5 * r.cell);
  EXPECT_LE(dr.ref_to_mesh, 0.5 * r.cell);
  // Kept: the same mesh and the fragments beside it.
  MeshOptions keep = o;
  keep.keep_fragments = true;
  const MeshResult k = mesh(wedge, keep);
  EXPECT_EQ(check_mesh(k.mesh).components, 1 + dropped);
  EXPECT_EQ(k.mesh.triangle_count(), r.mesh.triangle_count() + f["triangles"].get<std::size_t>());
  EXPECT_EQ(k.stats["output"]["fragments_dropped"]["components"].get<std::size_t>(), 0u);
  // A box and a cube 0.6 cells wide, 2 cells from it: two parts, both kept.
  const double h = 1.0 / 32;
  const TriangleMesh two = test::joined(test::make_box({0, 0, 0}, {1, 0.6, 0.4}),
                                        test::make_box({1 + 2 * h, 0.3, 0.2}, {1 + 2.6 * h, 0.3 + 0.6 * h, 0.2 + 0.6 * h}));
  MeshOptions o2;
  o2.frame.resolution = 32;
  const MeshResult t = mesh(two, o2);
  EXPECT_EQ(check_mesh(t.mesh).components, 2u);
  EXPECT_EQ(t.stats["output"]["fragments_dropped"]["components"].get<std::size_t>(), 0u);
}

// One closed, 2-manifold piece free of intersecting pairs, within `out_cells` of the
// input (output -> input) and `in_cells` (input -> output), sampled every `spacing` cells.
void expect_one_closed_piece_within(const MeshResult& m, const TriangleMesh& input, double out_cells, double in_cells,
                                    double spacing = 0.25) {
  const MeshCheck c = check_mesh(m.mesh);
  EXPECT_TRUE(c.closed);
  EXPECT_TRUE(c.manifold);
  EXPECT_EQ(c.components, 1u);
  EXPECT_EQ(c.self_intersecting_pairs, 0u);
  DistanceOptions d;
  d.sample_spacing = spacing * m.cell;
  const DistanceReport dr = measure_distance(m.mesh, input, d);
  EXPECT_LE(dr.mesh_to_ref, out_cells * m.cell);
  EXPECT_LE(dr.ref_to_mesh, in_cells * m.cell);
}

// A regular tetrahedron with two of its 70-degree edges in the frame's lowest and
// highest planes (CGAL's tetra_intersected_by_triangle less its stray triangle). The quads
// along such an edge were split by their vertices' tangent planes under the edge: 8.7
// cells off at N = 64 out of the build, which the error rounds then split their way out
// of. Split along the diagonal nearer the input, the build alone is within half a cell.
TEST(Mesher, LongQuadsAreSplitAlongTheDiagonalNearerTheInput) {
  TriangleMesh tet;
  const double r = std::sqrt(0.5);
  tet.xyz = {0, 0, r, 1, 1, r, 0, 1, 0, 1, 0, 0};
  tet.tri = {1, 3, 0, 2, 1, 0, 3, 2, 0, 2, 3, 1};
  MeshOptions o;
  o.frame.resolution = 64;
  o.refine.max_error = 0;  // the build's own mesh, no error rounds
  const MeshResult m = mesh(tet, o);
  expect_one_closed_piece_within(m, tet, 0.5, 0.5);
}

TEST(Mesher, AnAcuteEdgeOnAGridLineRefinesNoLeafWithSignsBelowTheCell) {
  // A 30-degree ramp lying on its base: the frame puts the bounds on grid planes, so its
  // tip lies on a grid line. The perturbation cuts a sliver off the tip there, crossed
  // twice within the perturbation of a corner: no split shows it (each child's edge
  // holds the same two crossings). Every leaf along the tip used to split down to the
  // finest cell for it: 7,076 triangles at N = 64 (1,308 now), 28,216 at N = 256 (5,168).
  TriangleMesh ramp;
  const double t = std::tan(std::numbers::pi / 6);
  ramp.xyz = {0, 0, 0, 1, 0, 0, 1, 0, t, 0, 1, 0, 1, 1, 0, 1, 1, t};
  ramp.tri = {0, 4, 1, 0, 3, 4, 1, 5, 2, 1, 4, 5, 2, 3, 0, 2, 5, 3, 0, 1, 2, 3, 5, 4};
  MeshOptions o;
  o.frame.resolution = 64;
  const MeshResult m = mesh(ramp, o);
  expect_one_closed_piece_within(m, ramp, 0.5, 0.5);
  // Below the target cell only the finest leaves that hold the sliver, with no sign.
  const auto& tree = m.stats["octree"];
  const int depth = tree["depth"].get<int>();
  const int fine = tree["build"]["fine_levels"].get<int>();
  const auto per_level = tree["leaves_per_level"].get<std::vector<std::size_t>>();
  ASSERT_EQ(per_level.size(), static_cast<std::size_t>(depth + 1));
  std::size_t below = 0;
  for (int level = depth - fine + 1; level <= depth; ++level) below += per_level[level];
  EXPECT_EQ(below, tree["build"]["blind_finest_cells"].get<std::size_t>());
}

TEST(Mesher, AnAcuteApexOnAGridVertexIsKept) {
  // A square pyramid twice as tall as wide: the frame puts its apex (the top of the bounds,
  // the middle of the base) on a grid vertex. No leaf holds it: the four below each hold
  // two of its faces, a QEF of rank 2 whose vertex went to the mass point on the edge,
  // 0.65 cells below the apex. The leaves whose vertex cuts such a corner now split.
  TriangleMesh pyramid;
  pyramid.xyz = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0, 0.5, 0.5, 2};
  pyramid.tri = {0, 2, 1, 0, 3, 2, 0, 1, 4, 1, 2, 4, 2, 3, 4, 3, 0, 4};
  MeshOptions o;
  o.frame.resolution = 64;
  const MeshResult m = mesh(pyramid, o);
  expect_one_closed_piece_within(m, pyramid, 0.5, 0.25, 0.125);
}

TEST(Mesher, CoincidentOutputVerticesAreCountedAsTheCheckWeldsThem) {
  MeshOptions o;
  o.frame.resolution = 128;
  // DMC used to leave vertices at one position under two indices (issue 19); its repair
  // now moves them apart, so the output is the same 2-manifold welded by position.
  CheckOptions topology_only;
  topology_only.self_intersections = false;
  for (Method m : {Method::dmc, Method::dc}) {
    o.method = m;
    const MeshResult r = mesh(test::model("bracket.stl"), o);
    const std::size_t coincident = r.stats["output"]["coincident_vertices"].get<std::size_t>();
    const MeshCheck c = check_mesh(r.mesh, topology_only);
    EXPECT_EQ(coincident, c.welded_vertices);
    EXPECT_EQ(coincident, 0u);
    EXPECT_TRUE(c.manifold && c.closed);
  }
}

}  // namespace
}  // namespace octomesh

namespace octomesh {
namespace {

/// A slab [0, 1]^2 x [0, t] with a blind square hole of width w and depth d in the middle
/// of its top face; closed, outward-facing, no T-junctions (the top face is an annulus of
/// four trapezoids).
TriangleMesh slab_with_hole(double t, double w, double d) {
  TriangleMesh m;
  auto add = [&](double x, double y, double z) {
    m.xyz.insert(m.xyz.end(), {x, y, z});
    return static_cast<std::uint32_t>(m.vertex_count() - 1);
  };
  auto quad = [&](std::uint32_t a, std::uint32_t b, std::uint32_t c, std::uint32_t e) {
    m.tri.insert(m.tri.end(), {a, b, c, a, c, e});
  };
  const double lo = 0.5 - w / 2, hi = 0.5 + w / 2, b = t - d;
  const std::uint32_t o[4] = {add(0, 0, t), add(1, 0, t), add(1, 1, t), add(0, 1, t)};
  const std::uint32_t u[4] = {add(0, 0, 0), add(1, 0, 0), add(1, 1, 0), add(0, 1, 0)};
  const std::uint32_t h[4] = {add(lo, lo, t), add(hi, lo, t), add(hi, hi, t), add(lo, hi, t)};
  const std::uint32_t f[4] = {add(lo, lo, b), add(hi, lo, b), add(hi, hi, b), add(lo, hi, b)};
  for (int k = 0; k < 4; ++k) {
    const int n = (k + 1) % 4;
    quad(o[k], o[n], h[n], h[k]);  // top annulus
    quad(h[k], h[n], f[n], f[k]);  // hole wall, facing the hole
    quad(u[k], u[n], o[n], o[k]);  // the slab's side
  }
  quad(f[0], f[1], f[2], f[3]);  // the hole's bottom
  quad(u[3], u[2], u[1], u[0]);  // the slab's bottom
  return m;
}

TEST(Mesher, TopDownLeavesFollowTheTolerance) {
  // A blind hole 4 cells wide and 3 deep in a large flat face, turned against the axes: its
  // area is a small part of the face, so a residual averaged over the face does not see it;
  // the pieces' planes do. At the default tolerance (half a cell) it is kept within it; at
  // a tolerance of 8 cells (in the model's units) the leaves may ignore it, and do, with
  // fewer triangles.
  const double h = 1.0 / 64;
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.3, Vec3(1, 2, 3).normalized()).toRotationMatrix();
  const TriangleMesh input = test::rotated(slab_with_hole(0.25, 4 * h, 3 * h), R, Vec3(0.5, 0.5, 0.125));
  ASSERT_TRUE(test::topology(input).closed_manifold());
  MeshOptions o;
  o.frame.resolution = 64;
  const MeshResult fine = mesh(input, o);
  EXPECT_DOUBLE_EQ(fine.stats["octree"]["tolerance_cells"].get<double>(), 0.5);
  const test::Topology t = test::topology(fine.mesh);
  EXPECT_TRUE(t.closed_manifold());
  EXPECT_EQ(t.euler(), 2);
  DistanceOptions d;
  d.sample_spacing = fine.cell / 4;
  const DistanceReport near = measure_distance(fine.mesh, input, d);
  EXPECT_LT(near.hausdorff, 0.5 * fine.cell);
  EXPECT_EQ(fine.stats["coverage"]["lost_places"].get<std::size_t>(), 0u);
  EXPECT_EQ(check_mesh(fine.mesh).self_intersecting_pairs, 0u);

  o.tolerance_absolute = 8 * fine.cell;
  const MeshResult coarse = mesh(input, o);
  EXPECT_DOUBLE_EQ(coarse.stats["octree"]["tolerance_cells"].get<double>(), 8);
  EXPECT_LT(coarse.mesh.triangle_count(), fine.mesh.triangle_count());
  EXPECT_TRUE(test::topology(coarse.mesh).closed_manifold());
  const DistanceReport far = measure_distance(coarse.mesh, input, d);
  EXPECT_GT(far.ref_to_mesh, 2 * fine.cell);  // the hole's bottom, 3 cells down
  EXPECT_LT(far.hausdorff, 8 * fine.cell);
}

TEST(Mesher, DeepTopDownRunsCostWhatTheirOutputCosts) {
  // A cube turned against the axes at 2^17 cells per side (one cell = 1/131072 of it): a
  // few thousand triangles; the coverage check's samples follow the output (its spacing
  // grows past 2^20 samples), and a resolution past the octree's 19 levels is refused.
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.3, Vec3(1, 2, 3).normalized()).toRotationMatrix();
  const TriangleMesh cube = test::rotated(test::make_box({0, 0, 0}, {1, 1, 1}), R, Vec3(0.5, 0.5, 0.5));
  MeshOptions o;
  o.frame.resolution = 131072;
  o.finest = 1;
  const MeshResult r = mesh(cube, o);
  EXPECT_TRUE(test::topology(r.mesh).closed_manifold());
  EXPECT_LT(r.mesh.triangle_count(), 20000u);
  const Json& c = r.stats["coverage"];
  EXPECT_EQ(c["lost_places"].get<std::size_t>(), 0u);
  EXPECT_GT(c["spacing_cells"].get<double>(), 2.0);
  EXPECT_LT(c["samples"].get<double>(), 4.0 * (1 << 20));
  DistanceOptions d;
  d.max_samples = 1'000'000;
  EXPECT_LT(measure_distance(r.mesh, cube, d).hausdorff, 1e-3);
  o.frame.resolution = 600000;
  try {
    mesh(cube, o);
    ADD_FAILURE() << "a resolution past 2^19 cells was accepted";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::invalid_options);
    EXPECT_NE(std::string(e.what()).find("2^19"), std::string::npos) << e.what();
  }
}

// At the octree's deepest (2^19 cells per side) a cell is 30 float steps of a coordinate
// at the frame's radius: the lines, cast a few float steps off the planes so that no ray
// runs in a face that lies on one, must stay a small part of a cell off them, or the
// leaves' vertices, kept in boxes on the planes, no longer fit their lines' crossings
// (they were cast 2 cells off: the mesh folded and opened around the cube, 125K
// triangles with 92 boundary edges and 1,193 intersecting pairs).
TEST(Mesher, TheDeepestOctreeStaysClosedAndFree) {
  // A 1 m x 0.5 m x 50 mm plate and a 10 um cube 100 um above it, turned against the axes.
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.3, Vec3(1, 2, 3).normalized()).toRotationMatrix();
  const Vec3 lo(0.11, 0.07, 0.0501);
  const TriangleMesh model = test::rotated(
      test::joined(test::make_box({0, 0, 0}, {1, 0.5, 0.05}), test::make_box(lo, lo + Vec3::Constant(10e-6))), R,
      Vec3(0.5, 0.25, 0.025));
  MeshOptions o;
  o.frame.resolution = (1 << 19) - 3;
  o.finest = 1;
  const MeshResult r = mesh(model, o);
  EXPECT_EQ(r.stats["octree"]["depth"].get<int>(), 19);
  const MeshCheck c = check_mesh(r.mesh);
  EXPECT_TRUE(c.closed) << c.boundary_edges << " boundary edges";
  EXPECT_TRUE(c.manifold);
  EXPECT_EQ(c.welded_vertices, 0u);
  EXPECT_EQ(c.self_intersecting_pairs, 0u);
  EXPECT_EQ(c.degenerate_faces, 0u);
  EXPECT_EQ(c.components, 2u);
  EXPECT_EQ(c.euler, 4);
  EXPECT_LT(r.mesh.triangle_count(), 5000u);
  EXPECT_EQ(r.stats["coverage"]["lost_places"].get<std::size_t>(), 0u);
  // Every output vertex within a cell of the input: turned back, its distance to the
  // nearer box's surface.
  double far = 0;
  for (std::size_t v = 0; v < r.mesh.vertex_count(); ++v) {
    const Vec3 p = R.transpose() * (Vec3(r.mesh.xyz[3 * v], r.mesh.xyz[3 * v + 1], r.mesh.xyz[3 * v + 2]) -
                                    Vec3(0.5, 0.25, 0.025)) +
                   Vec3(0.5, 0.25, 0.025);
    far = std::max(far, std::min(test::distance_to_box_surface(p, Vec3::Zero(), Vec3(1, 0.5, 0.05)),
                                 test::distance_to_box_surface(p, lo, lo + Vec3::Constant(10e-6))));
  }
  EXPECT_LE(far, r.cell);
}

}  // namespace
}  // namespace octomesh

namespace octomesh {
namespace {

// DC's refinement rounds remove its intersections by splitting leaves and moving
// vertices; what they leave (here all of it: no rounds) the local repair removes, and the
// stats say how many were left to it.
TEST(Mesher, IntersectionsTheRoundsLeaveAreRepairedLocally) {
  MeshOptions o;
  o.frame.resolution = 128;
  o.build = MeshOptions::Build::bottom_up;
  o.refine.max_rounds = 0;
  const MeshResult r = mesh(test::model("rocket.stl"), o);
  const Json& rf = r.stats["octree"]["refinement"];
  EXPECT_GT(rf["repair"]["pairs_after_rounds"].get<std::size_t>(), 0u) << rf.dump();
  EXPECT_EQ(rf["intersecting_pairs"].get<std::size_t>(), 0u) << rf.dump();
  const MeshCheck c = check_mesh(r.mesh);
  EXPECT_EQ(c.self_intersecting_pairs, 0u);
  EXPECT_TRUE(c.closed && c.manifold && c.oriented);
  EXPECT_EQ(c.welded_vertices, 0u);
  EXPECT_EQ(c.euler, 2);
  EXPECT_EQ(c.components, 1u);
}

}  // namespace
}  // namespace octomesh
