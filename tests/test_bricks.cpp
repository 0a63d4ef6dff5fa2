// Runs in bricks (plan_bricks, mesh_brick, stitch_bricks): the stitched mesh is the mesh
// one process makes, to the byte, for 1, 8 and 64 bricks; parts that are missing, repeated
// or of another run are refused.
#include <gtest/gtest.h>

#include <algorithm>
#include <sstream>
#include <tuple>

#include "octomesh/check.h"
#include "octomesh/error.h"
#include "octomesh/mesher.h"
#include "shapes.h"

namespace octomesh {
namespace {

struct Bricked {
  MeshResult result;
  std::size_t bricks = 0;
};

/// Plans, meshes every brick from its share of the prepared input (as bytes and back, as
/// a brick on another machine reads it; the parts handed over in reverse order: order
/// does not matter) and stitches: from the prepared input where it is the input (as the
/// command line does), else from the input.
Bricked in_bricks(const TriangleMesh& m, const MeshOptions& o, int level) {
  BrickInput prepared;
  const std::vector<std::uint64_t> codes = plan_bricks(m, o, level, {}, &prepared);
  const std::string bytes = brick_input_bytes(prepared);
  std::vector<std::string> parts;
  for (const std::uint64_t c : codes) parts.push_back(mesh_brick(read_brick_input(bytes), o, level, c));
  std::reverse(parts.begin(), parts.end());
  BrickInput read = read_brick_input(bytes);
  if (read.is_input) return {stitch_bricks(std::move(read), o, level, parts), codes.size()};
  return {stitch_bricks(m, o, level, parts), codes.size()};
}

void expect_same_mesh(const MeshResult& one, const MeshResult& stitched) {
  ASSERT_GT(one.mesh.triangle_count(), 0u);
  EXPECT_EQ(one.mesh.xyz, stitched.mesh.xyz);
  EXPECT_EQ(one.mesh.tri, stitched.mesh.tri);
  EXPECT_EQ(one.stats["octree"]["leaves"], stitched.stats["octree"]["leaves"]);
  EXPECT_EQ(one.stats["octree"]["build"]["target_nodes"], stitched.stats["octree"]["build"]["target_nodes"]);
  EXPECT_EQ(one.stats["octree"]["build"]["fine_nodes"], stitched.stats["octree"]["build"]["fine_nodes"]);
  EXPECT_EQ(one.stats["octree"]["build"]["blind_finest_cells"], stitched.stats["octree"]["build"]["blind_finest_cells"]);
  EXPECT_EQ(one.stats["octree"]["build"]["fine_budget_stopped_nodes"],
            stitched.stats["octree"]["build"]["fine_budget_stopped_nodes"]);
  EXPECT_EQ(one.stats["octree"]["refinement"]["rounds"], stitched.stats["octree"]["refinement"]["rounds"]);
  // The regions' rounds (in the bricks) and the rest's (in the stitch) as in one process.
  const auto passes = [](const MeshResult& r) { return r.stats["octree"]["refinement"].value("passes", nlohmann::json()); };
  EXPECT_EQ(passes(one), passes(stitched));
  // What the input was and what the output covers of it, as in one process (from the
  // prepared input too).
  EXPECT_EQ(one.stats["input"], stitched.stats["input"]);
  EXPECT_EQ(one.stats["coverage"], stitched.stats["coverage"]);
}

void expect_bricks_make_the_same_mesh(const TriangleMesh& m, int n, const char* what,
                                      MeshOptions::Rounds rounds = MeshOptions::Rounds::global) {
  MeshOptions o;
  o.frame.resolution = n;
  o.rounds = rounds;
  const MeshResult one = mesh(m, o);
  std::size_t last = 0;
  for (const int level : {0, 1, 2}) {
    SCOPED_TRACE(std::string(what) + ", bricks at level " + std::to_string(level) +
                 (rounds == MeshOptions::Rounds::regions ? ", rounds per region" : ""));
    const Bricked b = in_bricks(m, o, level);
    EXPECT_GE(b.bricks, level == 0 ? 1u : last + 1) << "a finer level has more bricks";
    EXPECT_LE(b.bricks, std::size_t(1) << (3 * level));
    last = b.bricks;
    expect_same_mesh(one, b.result);
  }
}

TEST(Bricks, TheStitchedMeshIsTheMeshOfOneProcess) {
  expect_bricks_make_the_same_mesh(test::model("sphere.stl"), 32, "sphere");
  expect_bricks_make_the_same_mesh(test::model("bracket.stl"), 48, "bracket");
  expect_bricks_make_the_same_mesh(test::model("nested_spheres.stl"), 32, "nested spheres");
  // The rounds in two passes: the regions' in the bricks, the rest in the stitch.
  for (const char* name : {"sphere.stl", "bracket.stl", "nested_spheres.stl", "rocket.stl"})
    expect_bricks_make_the_same_mesh(test::model(name), 64, name, MeshOptions::Rounds::regions);
}

TEST(Bricks, ThinWallsWhereTheFineBudgetStopsAreBuiltAsInOneProcess) {
  // Walls of a tenth of a cell over a whole box: the fine budget stops in its regions
  // (the build is cut no deeper than they are), a quarter of a cell: kept whole.
  for (const double f : {0.25, 0.1}) {
    const double w = f / 16;
    const TriangleMesh box =
        test::joined(test::make_box({0, 0, 0}, {1, 1, 1}), test::reversed(test::make_box({w, w, w}, {1 - w, 1 - w, 1 - w})));
    MeshOptions o;
    o.frame.resolution = 16;
    o.thicken = false;  // the budget's leaves as they come
    const MeshResult one = mesh(box, o);
    if (f < 0.2) EXPECT_GT(one.stats["octree"]["build"]["fine_budget_stopped_nodes"].get<std::size_t>(), 0u);
    for (const int level : {1, 2}) {
      SCOPED_TRACE("walls " + std::to_string(f) + " cell, level " + std::to_string(level));
      expect_same_mesh(one, in_bricks(box, o, level).result);
    }
  }
}

// Walls and gaps thinner than the finest cell the budget allows, thickened and widened
// (MeshOptions::thicken, the default): the bricks make the first build, the stitch judges
// the triangles their budget left unresolved and builds again, as one process does: the
// same mesh, with both kinds of rounds.
TEST(Bricks, ThinWallsAndGapsAreThickenedAsInOneProcess) {
  const double w = 0.1 / 16;
  const TriangleMesh box =
      test::joined(test::make_box({0, 0, 0}, {1, 1, 1}), test::reversed(test::make_box({w, w, w}, {1 - w, 1 - w, 1 - w})));
  // A block with a slot a tenth of a cell wide (N = 64: a cell is 1/64).
  const TriangleMesh slot = test::slotted_block(0.1 / 64);
  for (const auto& [shape, n, what] : {std::tuple(&box, 16, "thin-walled box"), std::tuple(&slot, 64, "slotted block")})
    for (const auto rounds : {MeshOptions::Rounds::global, MeshOptions::Rounds::regions}) {
      MeshOptions o;
      o.frame.resolution = n;
      o.rounds = rounds;
      const MeshResult one = mesh(*shape, o);
      ASSERT_TRUE(one.stats.contains("thickening")) << what;
      for (const int level : {1, 2}) {
        SCOPED_TRACE(std::string(what) + ", level " + std::to_string(level) +
                     (rounds == MeshOptions::Rounds::regions ? ", rounds per region" : ""));
        const MeshResult stitched = in_bricks(*shape, o, level).result;
        expect_same_mesh(one, stitched);
        ASSERT_TRUE(stitched.stats.contains("thickening"));
        for (const char* key : {"triangles", "area"}) {
          EXPECT_EQ(one.stats["thickening"][key], stitched.stats["thickening"][key]);
          EXPECT_EQ(one.stats["thickening"]["gaps"][key], stitched.stats["thickening"]["gaps"][key]);
        }
        EXPECT_EQ(one.stats["thickening"]["builds"], stitched.stats["thickening"]["builds"]);
        EXPECT_EQ(stitched.stats["thickening"]["builds_in_stitch"].get<int>(),
                  one.stats["thickening"]["builds"].get<int>() - 1);
      }
    }
}

TEST(Bricks, FacesOnTheBricksPlanesAndOpenInput) {
  // Two cubes fix the bounds; a third has faces on the planes between bricks of level 2
  // and 3 (the frame is the pipeline's: 16 times finer than the cell, padding 16; the
  // octree's root covers the next power of two of its cells, so the plane between the
  // bricks of level 1 lies beyond the model here).
  const int n = 32;
  TriangleMesh m = test::joined(test::make_box({0, 0, 0}, {0.3, 0.3, 0.3}), test::make_box({0.7, 0.7, 0.7}, {1, 1, 1}));
  FrameOptions fine;
  fine.voxel_size = 1.0 / n / 16;
  fine.padding = 16;
  const Frame frame = Frame::uniform(bounds_of(m), fine);
  const int depth = octree_depth(frame);
  const double quarter = frame.plane(0, 1u << (depth - 2)), eighth = frame.plane(1, 1u << (depth - 3));
  ASSERT_GT(quarter, 0.35);
  ASSERT_LT(quarter, 0.6);
  ASSERT_GT(eighth, 0.05);
  ASSERT_LT(eighth, 0.3);
  m = test::joined(m, test::make_box({quarter, eighth, 0.4}, {0.62, 0.6, 0.6}));
  for (const auto rounds : {MeshOptions::Rounds::global, MeshOptions::Rounds::regions}) {
    MeshOptions o;
    o.frame.resolution = n;
    o.rounds = rounds;
    const MeshResult one = mesh(m, o);
    EXPECT_EQ(one.stats["grid"]["min_spacing"].get<double>(), frame.min_spacing()) << "the test's frame is the run's";
    for (const int level : {1, 2, 3}) {
      SCOPED_TRACE("faces on brick planes, level " + std::to_string(level) +
                   (rounds == MeshOptions::Rounds::regions ? ", rounds per region" : ""));
      expect_same_mesh(one, in_bricks(m, o, level).result);
    }
  }
  MeshOptions o;
  o.frame.resolution = n;
  // An open part: a box without its top, its hole filled from its own vertices.
  TriangleMesh open = test::make_box({0, 0, 0}, {1, 0.7, 0.4});
  open.tri.resize(open.tri.size() - 6);  // the last face's two triangles
  const MeshResult open_one = mesh(open, o);
  ASSERT_TRUE(open_one.stats["input"].contains("holes"));
  {
    // Its patch is not the input: the stitch reads the input (in_bricks), and refuses to
    // stand the prepared input for it.
    BrickInput prepared;
    plan_bricks(open, o, 1, {}, &prepared);
    EXPECT_FALSE(prepared.is_input);
    EXPECT_THROW(stitch_bricks(prepared, o, 1, {}), Error);
    BrickInput closed;
    plan_bricks(m, o, 1, {}, &closed);
    EXPECT_TRUE(closed.is_input);
    EXPECT_EQ(read_brick_input(brick_input_bytes(closed)).input_stats, mesh(m, o).stats["input"]);
    MeshOptions tagged = o;
    tagged.sources = true;  // they name the input's triangles as given
    EXPECT_THROW(stitch_bricks(closed, tagged, 1, {}), Error);
  }
  for (const int level : {1, 2}) {
    SCOPED_TRACE("open box, level " + std::to_string(level));
    expect_same_mesh(open_one, in_bricks(open, o, level).result);
  }
  MeshOptions regions = o;
  regions.rounds = MeshOptions::Rounds::regions;
  expect_same_mesh(mesh(open, regions), in_bricks(open, regions, 2).result);
}

// A brick keeps the triangles whose bounds meet the slabs through its box, and no other:
// on the bracket at level 2 every share is smaller than the input, and holds every
// triangle whose bounds meet its box grown by a cell.
TEST(Bricks, TheRegionsRoundsRunInTheBricksAndTheStitchTestsOnlyWhatTheyDidNotJudge) {
  // The bracket at 256: its first check finds intersecting pairs inside the regions.
  const TriangleMesh bracket = test::model("bracket.stl");
  MeshOptions o;
  o.frame.resolution = 256;
  o.rounds = MeshOptions::Rounds::regions;
  const MeshResult one = mesh(bracket, o);
  const Bricked b = in_bricks(bracket, o, 2);
  expect_same_mesh(one, b.result);
  const auto& passes = b.result.stats["octree"]["refinement"]["passes"];
  EXPECT_EQ(passes["region_level"].get<int>(), 3);
  const auto& regions = passes["regions"];
  const auto& rest = passes["rest"];
  EXPECT_GT(regions["first_intersecting_pairs"].get<std::size_t>(), 0u);
  EXPECT_GT(regions["triangles"].get<std::size_t>(), 0u);
  EXPECT_EQ(regions["fresh_triangles"], regions["triangles"]);  // every triangle new at its first check
  // The stitch tests a small part of the mesh afresh: the triangles across regions and at
  // their boundaries.
  EXPECT_GT(rest["fresh_triangles"].get<std::size_t>(), 0u);
  EXPECT_LT(4 * rest["fresh_triangles"].get<std::size_t>(), rest["triangles"].get<std::size_t>());
  EXPECT_EQ(b.result.stats["octree"]["refinement"]["intersecting_pairs"].get<std::size_t>(), 0u);
  EXPECT_EQ(b.result.stats["output"]["nonmanifold_vertices"].get<std::size_t>(), 0u);
  // The stitch's rounds ran on a band around those triangles, then checked the whole mesh.
  EXPECT_GT(rest["band_rounds"].get<int>(), 0);
  EXPECT_GE(rest["band_triangles"].get<std::size_t>(), rest["fresh_triangles"].get<std::size_t>());
  EXPECT_LT(2 * rest["band_triangles"].get<std::size_t>(), rest["triangles"].get<std::size_t>());
  // Without the band (every round on the whole mesh) the mesh is as clean: the band's
  // result does not rest on what the band left out.
  MeshOptions whole = o;
  whole.refine.second_pass_band = false;
  const MeshResult w = mesh(bracket, whole);
  EXPECT_EQ(w.stats["octree"]["refinement"]["passes"]["rest"]["band_rounds"].get<int>(), 0);
  for (const MeshResult* r : {&one, &w}) {
    const MeshCheck c = check_mesh(r->mesh);  // welded by position
    EXPECT_TRUE(c.closed);
    EXPECT_TRUE(c.manifold);
    EXPECT_EQ(c.self_intersecting_pairs, 0u);
    EXPECT_EQ(c.euler, 2 - 2 * 3);  // the bracket's genus: 3
  }
}

TEST(Bricks, EachBrickKeepsItsShareOfTheInput) {
  const TriangleMesh bracket = test::model("bracket.stl");
  MeshOptions o;
  o.frame.resolution = 48;
  BrickInput prepared;
  const int level = 2;
  const std::vector<std::uint64_t> codes = plan_bricks(bracket, o, level, {}, &prepared);
  ASSERT_GT(codes.size(), 8u);
  const std::size_t all = prepared.solid.triangle_count();
  std::size_t largest = 0, total = 0;
  const std::vector<BrickShare> planned = brick_shares(prepared, o, level, codes);
  ASSERT_EQ(planned.size(), codes.size());
  for (std::size_t i = 0; i < codes.size(); ++i) {
    const std::uint64_t c = codes[i];
    const TriangleMesh share = brick_share(prepared, o, level, c);
    // The plan's count is the brick's; its bytes hold at least the input it reads and
    // the share's arrays.
    EXPECT_EQ(planned[i].triangles, share.triangle_count()) << c;
    // Taken from the bytes where they lie: the same share, also from bytes that are not
    // aligned for the vertices' and triangles' types (then copied first).
    const std::string bytes = brick_input_bytes(prepared);
    const BrickInput read = read_brick_share(bytes, o, level, c);
    const std::string shifted = " " + bytes;
    const BrickInput unaligned = read_brick_share(std::string_view(shifted).substr(1), o, level, c);
    EXPECT_EQ(unaligned.solid.tri, share.tri) << c;
    EXPECT_EQ(unaligned.solid.xyz, share.xyz) << c;
    EXPECT_EQ(read.solid.tri, share.tri) << c;
    EXPECT_EQ(read.solid.xyz, share.xyz) << c;
    EXPECT_EQ(read.bounds.hi, prepared.bounds.hi);
    // Tagged as the share of its brick's box, so mesh_brick takes it as it is.
    ASSERT_TRUE(read.share_box.has_value());
    for (int a = 0; a < 3; ++a) EXPECT_LT(read.share_box->lo[a], read.share_box->hi[a]);
    EXPECT_GT(planned[i].bytes, 12.0 * all + 24.0 * share.triangle_count()) << c;
    ASSERT_GT(share.triangle_count(), 0u);
    EXPECT_LT(share.triangle_count(), all) << c;
    for (const std::uint32_t v : share.tri) ASSERT_LT(v, share.vertex_count());
    largest = std::max(largest, share.triangle_count());
    total += share.triangle_count();
  }
  // The slabs of 4x4 bricks per axis: a share is far less than the whole on average.
  EXPECT_LT(total, all * codes.size() * 3 / 4);
  EXPECT_LT(largest, all);
  // A brick checks its share's bytes against the memory limit before it takes them.
  MeshOptions tight = o;
  tight.memory_limit = 1e6;
  try {
    mesh_brick(prepared, tight, level, codes[0]);
    ADD_FAILURE() << "a brick ran in 1 MB";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::resource_limit) << e.what();
    EXPECT_NE(std::string(e.what()).find("share of the input"), std::string::npos) << e.what();
  }
  // The whole at level 0; bytes that are not a brick input are refused.
  EXPECT_EQ(brick_share(prepared, o, 0, 0).tri, prepared.solid.tri);
  const std::string bytes = brick_input_bytes(prepared);
  const BrickInput back = read_brick_input(bytes);
  EXPECT_EQ(back.solid.xyz, prepared.solid.xyz);
  EXPECT_EQ(back.solid.tri, prepared.solid.tri);
  EXPECT_EQ(back.bounds.lo, prepared.bounds.lo);
  constexpr char junk[] = "octomesh-brick1\0 not an input";  // another magic, an inner NUL
  for (const std::string& bad : {bytes.substr(0, bytes.size() - 4), std::string(junk, sizeof junk - 1), bytes + "x"}) {
    try {
      read_brick_input(bad);
      ADD_FAILURE() << "accepted bytes that are not a brick input";
    } catch (const Error& e) {
      EXPECT_EQ(e.kind(), ErrorKind::invalid_input) << e.what();
    }
    try {
      read_brick_share(bad, o, level, codes[0]);
      ADD_FAILURE() << "took a share of bytes that are not a brick input";
    } catch (const Error& e) {
      EXPECT_EQ(e.kind(), ErrorKind::invalid_input) << e.what();
    }
  }
}

TEST(Bricks, PartsMissingRepeatedOrOfAnotherRunAreRefused) {
  const TriangleMesh sphere = test::model("sphere.stl");
  MeshOptions o;
  o.frame.resolution = 24;
  const std::vector<std::uint64_t> codes = plan_bricks(sphere, o, 1);
  ASSERT_EQ(codes.size(), 8u);  // the sphere reaches into every octant
  std::vector<std::string> parts;
  BrickInput prepared;
  plan_bricks(sphere, o, 1, {}, &prepared);
  for (const std::uint64_t c : codes) parts.push_back(mesh_brick(prepared, o, 1, c));
  auto refused = [&](const std::vector<std::string>& p, int level, const char* says) {
    try {
      stitch_bricks(sphere, o, level, p);
      ADD_FAILURE() << "accepted; expected: " << says;
    } catch (const Error& e) {
      EXPECT_EQ(e.kind(), ErrorKind::invalid_input) << e.what();
      EXPECT_NE(std::string(e.what()).find(says), std::string::npos) << e.what();
    }
  };
  refused({parts.begin(), parts.end() - 1}, 1, "is missing");
  std::vector<std::string> twice = parts;
  twice.push_back(parts[3]);
  refused(twice, 1, "has two parts");
  std::vector<std::string> cut = parts;
  cut[2].resize(cut[2].size() / 2);
  refused(cut, 1, "ends early");
  std::vector<std::string> junk = parts;
  junk[0] = "not a part at all, but long enough to hold a header";
  refused(junk, 1, "not an octree part");
  // Parts of level 1 handed to a stitch of level 2.
  refused(parts, 2, "another octree");
  // Levels out of range are the options' fault.
  EXPECT_THROW(plan_bricks(sphere, o, 4), Error);
  EXPECT_THROW(plan_bricks(sphere, o, -1), Error);
  MeshOptions dmc = o;
  dmc.method = Method::dmc;
  EXPECT_THROW(plan_bricks(sphere, dmc, 1), Error);
}

}  // namespace
}  // namespace octomesh
